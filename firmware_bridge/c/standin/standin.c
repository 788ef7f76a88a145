/* standin.c: the protocol library built for the host as a stand-in firmware.
 *
 * Serves the protocol on stdin/stdout, or on a raw pty (--pty: prints the slave's path on
 * stdout, one line, then serves), so `micromouse flash/stream/run --port PATH` talk to it
 * exactly as to a board. Motion model: a duration per command (--ms-per-cell, --ms-per-turn),
 * optionally walked through a maze lattice (--maze FILE, written by the tests from the
 * planner's lattice: "NX NY X Y HEADING" then NX*NY '0'/'1' in x-major order); every
 * command reports the pose after it and the walls its front, left and right sensors saw, and a
 * motion into a wall stops there: a crash (error(crash), detail = index, the session ends), as
 * the Python emulator does. A fault model (--faults P --seed S: byte errors both ways, 60 %
 * bit flips, 20 % drops, 10 % duplicates, 10 % garbage inserted) and warm resets (--resets
 * MEAN_MS at random, or SIGUSR1) exercise the protocol's recovery. --log FILE records every
 * motion started ("X source index hex"), the pose after it ("P x y heading") or a crash
 * ("C source index"), boots ("B count"), the stream commands waiting when that changes
 * ("Q count") and the stored program's CRC when it changes ("S crc"), for tests to check
 * exactly-once.
 */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "mm_mcu.h"

#define OUT_BUFFER 65536u
#define MAX_LATTICE 129

static mm_mcu mcu;
static mm_retained retained_noinit;          /* survives mm_init: a warm reset keeps it */
static uint8_t flash[2][MM_SLOT_SIZE];
static int in_fd = 0, out_fd = 1;
static FILE *log_file;
static volatile sig_atomic_t reset_requested, stop_requested;
static struct timespec started;

/* options */
static unsigned ms_per_cell = 100, ms_per_turn = 150;
static double fault_rate;
static unsigned long mean_reset_ms;
static unsigned long baud = 115200;
static unsigned long long rng_state = 0x9E3779B97F4A7C15ULL;

/* the line out: bytes the UART has accepted, sent to the fd as it takes them */
static uint8_t out_buf[OUT_BUFFER];
static size_t out_len;
static double line_free_at;                  /* seconds: when the UART has sent what it took */

/* the maze lattice */
static int have_maze, nx, ny, start_x, start_y, start_h;
static unsigned char open_[MAX_LATTICE][MAX_LATTICE];
static int pose_x, pose_y, pose_h, crashed;

static double seconds(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - started.tv_sec) + (double)(t.tv_nsec - started.tv_nsec) * 1e-9;
}

static uint32_t tick_ms(void *ctx)
{
    (void)ctx;
    return (uint32_t)(unsigned long long)(seconds() * 1000.0);
}

static unsigned long long next_random(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return rng_state;
}

static double uniform(void) { return (double)(next_random() >> 11) * (1.0 / 9007199254740992.0); }

/* One byte through the faulty wire: appends 0, 1 or 2 bytes to out. */
static size_t wire(uint8_t byte, uint8_t out[2])
{
    double roll;
    if (fault_rate <= 0.0 || uniform() >= fault_rate) {
        out[0] = byte;
        return 1;
    }
    roll = uniform();
    if (roll < 0.6) {
        out[0] = (uint8_t)(byte ^ (1u << (next_random() % 8u)));
        return 1;
    }
    if (roll < 0.8) {
        return 0;
    }
    out[0] = byte;
    out[1] = roll < 0.9 ? byte : (uint8_t)next_random();
    return 2;
}

static size_t uart_write(void *ctx, const uint8_t *data, size_t n)
{
    double now = seconds(), byte_time = baud ? 10.0 / (double)baud : 0.0;
    size_t i;
    (void)ctx;
    if (line_free_at < now) {
        line_free_at = now;
    }
    for (i = 0; i < n; i++) {
        uint8_t w[2];
        size_t k, got;
        if (line_free_at - now > 0.002 || out_len + 2u > OUT_BUFFER) {
            break;                            /* the UART's FIFO/DMA holds ~2 ms of bytes */
        }
        got = wire(data[i], w);
        for (k = 0; k < got; k++) {
            out_buf[out_len++] = w[k];
        }
        line_free_at += byte_time;
    }
    return i;
}

static void drain_out(void)
{
    while (out_len) {
        ssize_t w = write(out_fd, out_buf, out_len);
        if (w <= 0) {
            return;                           /* EAGAIN: the host is slow; keep the bytes */
        }
        memmove(out_buf, out_buf + w, out_len - (size_t)w);
        out_len -= (size_t)w;
    }
}

static int flash_erase(void *ctx, uint8_t slot)
{
    (void)ctx;
    memset(flash[slot & 1u], 0xFF, MM_SLOT_SIZE);
    return 0;
}

static int flash_write(void *ctx, uint8_t slot, uint32_t offset, const uint8_t *data, size_t n)
{
    size_t i;
    (void)ctx;
    if (offset > MM_SLOT_SIZE || n > MM_SLOT_SIZE - offset) {
        return -1;
    }
    for (i = 0; i < n; i++) {
        flash[slot & 1u][offset + i] &= data[i];   /* NOR flash: writes only clear bits */
    }
    return 0;
}

static int flash_read(void *ctx, uint8_t slot, uint32_t offset, uint8_t *data, size_t n)
{
    (void)ctx;
    if (offset > MM_SLOT_SIZE || n > MM_SLOT_SIZE - offset) {
        return -1;
    }
    memcpy(data, flash[slot & 1u] + offset, n);
    return 0;
}

/* ---- the motion model: the planner's lattice walk (planner/maze/lattice.py command_steps) ---- */

static const int DX[8] = {0, 1, 1, 1, 0, -1, -1, -1};
static const int DY[8] = {1, 1, 0, -1, -1, -1, 0, 1};

typedef struct {
    int n;
    int dx[600], dy[600];
    int heading;
} walk_t;

static void add(walk_t *w, int dx, int dy)
{
    if (w->n < 600) {
        w->dx[w->n] = dx;
        w->dy[w->n] = dy;
        w->n++;
    }
}

static void diag_step(walk_t *w, int x, int d)
{
    if (x % 2 == 0) {
        add(w, DX[d], 0);
        add(w, 0, DY[d]);
    } else {
        add(w, 0, DY[d]);
        add(w, DX[d], 0);
    }
}

static int mod8(int v) { return ((v % 8) + 8) % 8; }

/* Returns 0 when the command cannot start at this pose. */
static int steps_of(const uint8_t *cmd, walk_t *w)
{
    uint8_t op = cmd[0];
    int d = pose_h, x = pose_x, y = pose_y, i, count, s;
    w->n = 0;
    w->heading = d;
    if (op >= MM_OP_STOP && op <= MM_OP_EXPLORE) {
        return 1;
    }
    s = (op & 1u) ? 1 : -1;                   /* smooth turns: D bit 1 = right */
    if (d % 2 == 0) {
        int cx, cy;
        if (op == MM_OP_F_EXT || (op & 0xC0u) == MM_OP_F_RUN) {
            count = op == MM_OP_F_EXT ? cmd[1] : (op & MM_OP_RUN_MASK);
            for (i = 0; i < 2 * count; i++) {
                add(w, DX[d], DY[d]);
            }
            return 1;
        }
        if (op == MM_OP_L || op == MM_OP_R || op == MM_OP_U) {
            w->heading = mod8(d + (op == MM_OP_L ? -2 : op == MM_OP_R ? 2 : 4));
            return 1;
        }
        cx = DX[mod8(d + 2 * s)];
        cy = DY[mod8(d + 2 * s)];
        switch (op & 0xFEu) {
        case MM_OP_FS90L:
            add(w, cx, cy); add(w, cx, cy);
            w->heading = mod8(d + 2 * s);
            return 1;
        case MM_OP_F90L:
            add(w, DX[d], DY[d]); add(w, DX[d], DY[d]); add(w, cx, cy); add(w, cx, cy);
            w->heading = mod8(d + 2 * s);
            return 1;
        case MM_OP_F180L:
            add(w, DX[d], DY[d]); add(w, DX[d], DY[d]); add(w, cx, cy); add(w, cx, cy);
            add(w, -DX[d], -DY[d]); add(w, -DX[d], -DY[d]);
            w->heading = mod8(d + 4);
            return 1;
        case MM_OP_F45L:
            add(w, DX[d], DY[d]); add(w, DX[d], DY[d]); add(w, cx, cy);
            w->heading = mod8(d + s);
            return 1;
        case MM_OP_F135L:
            add(w, DX[d], DY[d]); add(w, DX[d], DY[d]); add(w, cx, cy); add(w, cx, cy);
            add(w, -DX[d], -DY[d]);
            w->heading = mod8(d + 3 * s);
            return 1;
        default:
            return 0;
        }
    }
    if (op == MM_OP_D_EXT || (op & 0xC0u) == MM_OP_D_RUN) {
        int px = x, py = y;
        count = op == MM_OP_D_EXT ? cmd[1] : (op & MM_OP_RUN_MASK);
        for (i = 0; i < count; i++) {
            diag_step(w, px, d);
            px += DX[d];
            py += DY[d];
        }
        (void)py;
        return 1;
    }
    if ((op & 0xFEu) == MM_OP_F45L || (op & 0xFEu) == MM_OP_F135L) {
        walk_t first;
        int end, want = (op & 0xFEu) == MM_OP_F45L ? s : 3 * s, h1x, h1y, h2x, h2y, k;
        first.n = 0;
        diag_step(&first, x, d);
        h1x = first.dx[0]; h1y = first.dy[0]; h2x = first.dx[1]; h2y = first.dy[1];
        add(w, h1x, h1y);
        add(w, h2x, h2y);
        if ((op & 0xFEu) == MM_OP_F45L) {
            add(w, h2x, h2y);
            for (k = 0, end = -1; k < 8; k++) {
                if (DX[k] == h2x && DY[k] == h2y) {
                    end = k;
                }
            }
        } else {
            add(w, h2x, h2y); add(w, -h1x, -h1y); add(w, -h1x, -h1y);
            for (k = 0, end = -1; k < 8; k++) {
                if (DX[k] == -h1x && DY[k] == -h1y) {
                    end = k;
                }
            }
        }
        if (end < 0 || mod8(end - d) != mod8(want)) {
            return 0;
        }
        w->heading = end;
        return 1;
    }
    if ((op & 0xFEu) == MM_OP_FV90L) {       /* rounds the post: crosses the apex wall */
        int d2 = mod8(d + 2 * s);
        diag_step(w, x, d);
        diag_step(w, x + DX[d], d2);
        if (w->dx[2] != w->dx[1] || w->dy[2] != w->dy[1]) {
            return 0;
        }
        w->heading = d2;
        return 1;
    }
    return 0;
}

static unsigned duration_of(const uint8_t *cmd)
{
    uint8_t op = cmd[0];
    if (op == MM_OP_F_EXT || op == MM_OP_D_EXT) {
        return ms_per_cell * cmd[1];
    }
    if ((op & 0xC0u) == MM_OP_F_RUN || (op & 0xC0u) == MM_OP_D_RUN) {
        return ms_per_cell * (op & MM_OP_RUN_MASK);
    }
    if (op >= MM_OP_STOP) {
        return 0;
    }
    return ms_per_turn;
}

/* What the sensors see at the pose (SPEC.md section 5, telemetry walls): front, left and right
 * sensors read walls only at a cell centre on an orthogonal heading, as the Python emulator's. */
static uint8_t sensed_walls(void)
{
    static const int LOOKS[3] = {0, 6, 2};    /* front, left, right: eighths from the heading */
    uint8_t walls = 0;
    int k;
    if (pose_x % 2 == 0 || pose_y % 2 == 0 || pose_h % 2 != 0) {
        return 0;
    }
    for (k = 0; k < 3; k++) {
        int d = mod8(pose_h + LOOKS[k]), side = d / 2;  /* 0 N, 1 E, 2 S, 3 W */
        int wx = pose_x + DX[d], wy = pose_y + DY[d];
        walls = (uint8_t)(walls | (1u << (MM_SENSED_SHIFT + (unsigned)side)));
        if (wx < 0 || wy < 0 || wx >= nx || wy >= ny || !open_[wx][wy]) {
            walls = (uint8_t)(walls | (1u << (unsigned)side));
        }
    }
    return walls;
}

static void motion(void *ctx, const uint8_t *cmd, uint8_t len, uint8_t source, uint32_t index, mm_motion *out)
{
    unsigned total = duration_of(cmd);
    uint8_t i;
    (void)ctx;
    if (log_file) {
        fprintf(log_file, "X %u %lu ", (unsigned)source, (unsigned long)index);
        for (i = 0; i < len; i++) {
            fprintf(log_file, "%02x", cmd[i]);
        }
        fputc('\n', log_file);
    }
    if (have_maze) {
        walk_t w;
        int k, x, y;
        if (index == 0u) {                    /* a fresh stream or a run starts at the start */
            pose_x = start_x; pose_y = start_y; pose_h = start_h; crashed = 0;
        }
        if (cmd[0] >= MM_OP_STOP && cmd[0] <= MM_OP_EXPLORE) {
            total = 0;                        /* BEGIN / EXPLORE: no motion */
        } else if (crashed || !steps_of(cmd, &w)) {
            crashed = 1;                      /* against a wall already, or cannot start here */
            total = 0;
        } else {
            x = pose_x; y = pose_y;
            for (k = 0; k < w.n; k++) {
                int ax = x + w.dx[k], ay = y + w.dy[k];
                if (ax < 0 || ay < 0 || ax >= nx || ay >= ny || !open_[ax][ay]) {
                    crashed = 1;              /* it stops at the last open point, heading on */
                    total = (unsigned)((unsigned long)total * (unsigned long)k / (unsigned long)w.n);
                    break;
                }
                x = ax; y = ay;
            }
            pose_x = x; pose_y = y;
            if (!crashed) {
                pose_h = w.heading;
            }
        }
        if (pose_x < (int)MM_POSE_UNKNOWN && pose_y < (int)MM_POSE_UNKNOWN) {
            out->x = (uint8_t)pose_x;
            out->y = (uint8_t)pose_y;
            out->heading = (uint8_t)pose_h;
        }
        out->walls = sensed_walls();
        out->crashed = (uint8_t)crashed;
        if (crashed) {
            if (log_file) {
                fprintf(log_file, "C %u %lu\n", (unsigned)source, (unsigned long)index);
            }
        } else if (log_file) {
            fprintf(log_file, "P %d %d %d\n", pose_x, pose_y, pose_h);
        }
    }
    if (log_file) {
        fflush(log_file);
    }
    out->ms = total;
}

static const mm_port port = {NULL, tick_ms, uart_write, flash_erase, flash_write, flash_read,
                             motion, NULL};

static void boot(uint8_t cause)
{
    mm_init(&mcu, &port, &retained_noinit, cause);
    if (log_file) {
        fprintf(log_file, "B %lu\n", (unsigned long)mcu.boot_count);
        fflush(log_file);
    }
}

static void on_signal(int sig)
{
    if (sig == SIGUSR1) {
        reset_requested = 1;
    } else {
        stop_requested = 1;
    }
}

static int load_maze(const char *path)
{
    FILE *f = fopen(path, "r");
    int x = 0, y = 0, c;
    if (!f) {
        return -1;
    }
    if (fscanf(f, "%d %d %d %d %d", &nx, &ny, &start_x, &start_y, &start_h) != 5
        || nx <= 0 || ny <= 0 || nx > MAX_LATTICE || ny > MAX_LATTICE) {
        fclose(f);
        return -1;
    }
    while ((c = fgetc(f)) != EOF && x < nx) {
        if (c != '0' && c != '1') {
            continue;
        }
        open_[x][y] = (unsigned char)(c == '1');
        if (++y == ny) {
            y = 0;
            x++;
        }
    }
    fclose(f);
    if (x != nx) {
        return -1;
    }
    have_maze = 1;
    pose_x = start_x; pose_y = start_y; pose_h = start_h;
    return 0;
}

static int open_pty(void)
{
    int master = posix_openpt(O_RDWR | O_NOCTTY), slave;
    struct termios t;
    const char *name;
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0 || !(name = ptsname(master))) {
        return -1;
    }
    slave = open(name, O_RDWR | O_NOCTTY);    /* kept open: no hang-up when the host closes */
    if (slave < 0 || tcgetattr(slave, &t) != 0) {
        return -1;
    }
    t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL | IXON);
    t.c_oflag &= ~(tcflag_t)OPOST;
    t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB);
    t.c_cflag |= CS8;
    t.c_cc[VMIN] = 1;
    t.c_cc[VTIME] = 0;
    if (tcsetattr(slave, TCSANOW, &t) != 0) {
        return -1;
    }
    printf("%s\n", name);
    fflush(stdout);
    in_fd = out_fd = master;
    return 0;
}

static void usage(void)
{
    fprintf(stderr, "usage: mm_standin [--pty] [--log FILE] [--maze LATTICE] [--ms-per-cell N]"
                    " [--ms-per-turn N] [--baud N] [--faults P] [--resets MEAN_MS] [--seed N]\n");
}

int main(int argc, char **argv)
{
    int i, use_pty = 0;
    unsigned last_buffered = 0;
    double next_reset = 0.0;
    struct sigaction sa;
    clock_gettime(CLOCK_MONOTONIC, &started);
    for (i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--pty")) {
            use_pty = 1;
            continue;
        }
        if (!v) {
            usage();
            return 2;
        }
        i++;
        if (!strcmp(a, "--log")) {
            log_file = fopen(v, "w");
            if (!log_file) {
                perror(v);
                return 2;
            }
        } else if (!strcmp(a, "--maze")) {
            if (load_maze(v) != 0) {
                fprintf(stderr, "%s: not a lattice file\n", v);
                return 2;
            }
        } else if (!strcmp(a, "--ms-per-cell")) {
            ms_per_cell = (unsigned)strtoul(v, NULL, 10);
        } else if (!strcmp(a, "--ms-per-turn")) {
            ms_per_turn = (unsigned)strtoul(v, NULL, 10);
        } else if (!strcmp(a, "--baud")) {
            baud = strtoul(v, NULL, 10);
        } else if (!strcmp(a, "--faults")) {
            fault_rate = strtod(v, NULL);
        } else if (!strcmp(a, "--resets")) {
            mean_reset_ms = strtoul(v, NULL, 10);
        } else if (!strcmp(a, "--seed")) {
            rng_state ^= (unsigned long long)strtoull(v, NULL, 10) * 0x2545F4914F6CDD1DULL;
            if (!rng_state) {
                rng_state = 1;
            }
        } else {
            usage();
            return 2;
        }
    }
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGUSR1, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    if (use_pty && open_pty() != 0) {
        perror("pty");
        return 1;
    }
    fcntl(in_fd, F_SETFL, fcntl(in_fd, F_GETFL) | O_NONBLOCK);
    fcntl(out_fd, F_SETFL, fcntl(out_fd, F_GETFL) | O_NONBLOCK);
    memset(flash, 0xFF, sizeof flash);
    boot(0);
    if (mean_reset_ms) {
        next_reset = seconds() - (double)mean_reset_ms / 1000.0 * log(1.0 - uniform());
    }
    while (!stop_requested) {
        struct pollfd fds[2];
        int nfds = 1;
        uint8_t buf[256];
        uint32_t last_crc = mcu.active_slot == 0xFFu ? 0u : mcu.program_crc;
        fds[0].fd = in_fd;
        fds[0].events = POLLIN;
        if (out_len) {
            if (out_fd == in_fd) {
                fds[0].events |= POLLOUT;
            } else {
                fds[1].fd = out_fd;
                fds[1].events = POLLOUT;
                nfds = 2;
            }
        }
        poll(fds, (nfds_t)nfds, 1);
        if (reset_requested || (mean_reset_ms && seconds() >= next_reset)) {
            reset_requested = 0;
            if (mean_reset_ms) {
                next_reset = seconds() - (double)mean_reset_ms / 1000.0 * log(1.0 - uniform());
            }
            boot(1);
        }
        for (;;) {                            /* the UART interrupt, one byte at a time */
            uint16_t used = (uint16_t)((mcu.rx_head + MM_CFG_RX_CAPACITY + 1u - mcu.rx_tail)
                                       % (MM_CFG_RX_CAPACITY + 1u));
            size_t room = MM_CFG_RX_CAPACITY - used, want = room < sizeof buf ? room : sizeof buf;
            ssize_t got;
            size_t k;
            if (want == 0u) {
                break;
            }
            got = read(in_fd, buf, want);
            if (got == 0 && !use_pty) {
                stop_requested = 1;           /* stdin closed */
                break;
            }
            if (got <= 0) {
                break;
            }
            for (k = 0; k < (size_t)got; k++) {
                uint8_t w[2];
                size_t j, n = wire(buf[k], w);
                for (j = 0; j < n; j++) {
                    mm_rx_isr(&mcu, w[j]);
                }
            }
            mm_poll(&mcu);
        }
        mm_poll(&mcu);
        drain_out();
        if (log_file && mcu.stream_count != last_buffered) {
            last_buffered = mcu.stream_count;
            fprintf(log_file, "Q %u\n", (unsigned)last_buffered);
            fflush(log_file);
        }
        if (log_file && (mcu.active_slot == 0xFFu ? 0u : mcu.program_crc) != last_crc) {
            fprintf(log_file, "S %08lx\n", (unsigned long)mcu.program_crc);
            fflush(log_file);
        }
    }
    drain_out();
    if (log_file) {
        fclose(log_file);
    }
    return 0;
}
