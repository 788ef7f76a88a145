/* vectors.c: checks protocol/vectors/vectors.jsonl (generated from the Python codec and
 * protocol/mcu.py) against the C library, byte for byte. Usage: mm_vectors FILE.
 * The file has one JSON object a line in a fixed layout (protocol/gen_vectors.py); this reader
 * only takes out the string, integer and string-array values it needs. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mm_mcu.h"

#define MAX_LINE 65536
#define MAX_BYTES 16384

static char line[MAX_LINE];
static int failures, checked;

/* The string value of "key" in the line, copied to out; returns 0 when absent. */
static int get_string(const char *text, const char *key, char *out, size_t room)
{
    char pattern[64];
    const char *at, *end;
    sprintf(pattern, "\"%s\": \"", key);
    at = strstr(text, pattern);
    if (!at) {
        return 0;
    }
    at += strlen(pattern);
    end = strchr(at, '"');
    if (!end || (size_t)(end - at) >= room) {
        return 0;
    }
    memcpy(out, at, (size_t)(end - at));
    out[end - at] = '\0';
    return 1;
}

static long get_int(const char *text, const char *key)
{
    char pattern[64];
    const char *at;
    sprintf(pattern, "\"%s\": ", key);
    at = strstr(text, pattern);
    return at ? strtol(at + strlen(pattern), NULL, 10) : -1;
}

static size_t unhex(const char *hex, uint8_t *out, size_t room)
{
    size_t n = 0;
    while (hex[0] && hex[1] && n < room) {
        unsigned v;
        if (sscanf(hex, "%2x", &v) != 1) {
            break;
        }
        out[n++] = (uint8_t)v;
        hex += 2;
    }
    return n;
}

static void fail(const char *what, const char *name)
{
    failures++;
    fprintf(stderr, "FAIL %s: %s\n", what, name);
}

static void dump(const char *label, const uint8_t *b, size_t n)
{
    size_t i;
    fprintf(stderr, "  %s (%u bytes):", label, (unsigned)n);
    for (i = 0; i < n; i++) {
        fprintf(stderr, " %02x", b[i]);
    }
    fputc('\n', stderr);
}

/* ---- frame and decode vectors ---------------------------------------------------------- */

static char hexbuf[2 * MAX_BYTES + 1];
static uint8_t wire[MAX_BYTES], body[MAX_BYTES], out[MAX_BYTES];

static void check_frame(const char *name)
{
    size_t nwire, nbody, n, i;
    mm_decoder d;
    int frames = 0;
    get_string(line, "wire", hexbuf, sizeof hexbuf);
    nwire = unhex(hexbuf, wire, sizeof wire);
    get_string(line, "body", hexbuf, sizeof hexbuf);
    nbody = unhex(hexbuf, body, sizeof body);
    mm_decoder_reset(&d);
    for (i = 0; i < nwire; i++) {
        mm_dec_result r = mm_decoder_push(&d, wire[i]);
        if (r == MM_DEC_FRAME) {
            frames++;
            if (mm_decoder_length(&d) != nbody || memcmp(mm_decoder_body(&d), body, nbody) != 0) {
                fail("frame decodes to another body", name);
            }
        } else if (r == MM_DEC_BAD) {
            fail("frame decodes as bad", name);
        }
    }
    if (frames != 1) {
        fail("frame is not exactly one frame", name);
    }
    n = mm_encode_frame(out, body[MM_HDR_MSG], body[MM_HDR_SEQ], body[MM_HDR_SESSION],
                        body + MM_HEADER_SIZE, body[MM_HDR_LEN]);
    if (n != nwire || memcmp(out, wire, n) != 0) {
        fail("frame encodes to other bytes", name);
        dump("expected", wire, nwire);
        dump("got", out, n);
    }
    if (mm_wire_length(body[MM_HDR_LEN]) < n) {
        fail("mm_wire_length is short", name);
    }
    checked++;
}

static void check_decode(const char *name)
{
    size_t nwire, i;
    mm_decoder d;
    long bad = 0, want_bad = get_int(line, "bad");
    const char *frames = strstr(line, "\"frames\": [");
    mm_decoder_reset(&d);
    get_string(line, "wire", hexbuf, sizeof hexbuf);
    nwire = unhex(hexbuf, wire, sizeof wire);
    frames = frames ? frames + strlen("\"frames\": [") : "";
    for (i = 0; i < nwire; i++) {
        mm_dec_result r = mm_decoder_push(&d, wire[i]);
        if (r == MM_DEC_BAD) {
            bad++;
        } else if (r == MM_DEC_FRAME) {
            const char *end;
            size_t n;
            if (*frames != '"' || !(end = strchr(frames + 1, '"'))) {
                fail("decode finds a frame it should not", name);
                continue;
            }
            memcpy(hexbuf, frames + 1, (size_t)(end - frames - 1));
            hexbuf[end - frames - 1] = '\0';
            n = unhex(hexbuf, body, sizeof body);
            if (n != mm_decoder_length(&d) || memcmp(body, mm_decoder_body(&d), n) != 0) {
                fail("decode finds another frame", name);
            }
            frames = end + 1;
            while (*frames == ',' || *frames == ' ') {
                frames++;
            }
        }
    }
    if (*frames == '"') {
        fail("decode misses a frame", name);
    }
    if (bad != want_bad) {
        fprintf(stderr, "  bad frames: expected %ld, got %ld\n", want_bad, bad);
        fail("decode counts other bad frames", name);
    }
    checked++;
}

/* ---- scenarios: a fake board at 0 ms ------------------------------------------------------ */

static mm_mcu mcu;
static mm_retained retained;
static uint8_t flash[2][MM_SLOT_SIZE];
static uint8_t sent[MAX_BYTES];
static size_t sent_len;

static uint32_t tick(void *ctx) { (void)ctx; return 0u; }

static size_t uart(void *ctx, const uint8_t *data, size_t n)
{
    (void)ctx;
    if (sent_len + n > sizeof sent) {
        n = sizeof sent - sent_len;
    }
    memcpy(sent + sent_len, data, n);
    sent_len += n;
    return n;
}

static int erase(void *ctx, uint8_t slot) { (void)ctx; memset(flash[slot], 0xFF, MM_SLOT_SIZE); return 0; }

static int fwrite_(void *ctx, uint8_t slot, uint32_t offset, const uint8_t *data, size_t n)
{
    (void)ctx;
    if (offset + n > MM_SLOT_SIZE) {
        return -1;
    }
    memcpy(flash[slot] + offset, data, n);
    return 0;
}

static int fread_(void *ctx, uint8_t slot, uint32_t offset, uint8_t *data, size_t n)
{
    (void)ctx;
    if (offset + n > MM_SLOT_SIZE) {
        return -1;
    }
    memcpy(data, flash[slot] + offset, n);
    return 0;
}

/* The scenario's fake board (its line names it, protocol/gen_vectors.py): every command takes
 * `ms` and ends at one pose, except that the opcode `crash_opcode` drives into a wall. */
static long board[11];
static const char *const BOARD_KEYS[11] = {"ms", "x", "y", "heading", "walls", "crash_opcode", "crash_ms",
                                           "crash_x", "crash_y", "crash_heading", "crash_walls"};

static void motion(void *ctx, const uint8_t *c, uint8_t len, uint8_t source, uint32_t index, mm_motion *done)
{
    int at = (long)c[0] == board[5] ? 6 : 0;
    (void)ctx; (void)len; (void)source; (void)index;
    done->ms = (uint32_t)board[at];
    done->x = (uint8_t)board[at + 1];
    done->y = (uint8_t)board[at + 2];
    done->heading = (uint8_t)board[at + 3];
    done->walls = (uint8_t)board[at + 4];
    done->crashed = (uint8_t)(at != 0);
}

static const mm_port port = {NULL, tick, uart, erase, fwrite_, fread_, motion, NULL};

static void start_scenario(void)
{
    int k;
    for (k = 0; k < 11; k++) {
        board[k] = get_int(line, BOARD_KEYS[k]);
    }
    memset(&retained, 0, sizeof retained);           /* a cold boot */
    memset(flash, 0xFF, sizeof flash);
    mm_init(&mcu, &port, &retained, 0);
}

static void check_step(const char *scenario, const char *name)
{
    size_t nhost, nwant, i;
    char label[512];
    get_string(line, "host", hexbuf, sizeof hexbuf);
    nhost = unhex(hexbuf, wire, sizeof wire);
    get_string(line, "mcu", hexbuf, sizeof hexbuf);
    nwant = unhex(hexbuf, out, sizeof out);
    sent_len = 0;
    if (get_int(line, "reset") == 1) {
        mm_init(&mcu, &port, &retained, 1);   /* warm: the retained block and flash survive */
    }
    for (i = 0; i < nhost; i++) {
        mm_rx_isr(&mcu, wire[i]);
        if (i % 256u == 255u) {
            mm_poll(&mcu);                    /* the main loop keeps up with the ring */
        }
    }
    mm_poll(&mcu);
    if (sent_len != nwant || memcmp(sent, out, nwant) != 0) {
        sprintf(label, "%.200s / %.200s", scenario, name);
        fail("the MCU sends other bytes", label);
        dump("expected", out, nwant);
        dump("got", sent, sent_len);
    }
    checked++;
}

static void check_retained(const char *name)
{
    uint8_t image[17];
    mm_retained block;
    uint32_t boot_count = (uint32_t)strtoul(strstr(line, "\"boot_count\": ") + 14, NULL, 10);
    uint32_t executed = (uint32_t)strtoul(strstr(line, "\"executed\": ") + 12, NULL, 10);
    uint8_t session = (uint8_t)get_int(line, "session");
    get_string(line, "image", hexbuf, sizeof hexbuf);
    if (unhex(hexbuf, block.bytes, sizeof block.bytes) != 17u) {
        fail("retained image is not 17 bytes", name);
        return;
    }
    mm_retained_image(image, boot_count, executed, session);
    if (memcmp(image, block.bytes, 17u) != 0) {
        fail("retained image differs", name);
        dump("expected", block.bytes, 17u);
        dump("got", image, 17u);
    }
    memset(flash, 0xFF, sizeof flash);
    mm_init(&mcu, &port, &block, 1);          /* a warm boot from it counts one more boot */
    if (mcu.boot_count != boot_count + 1u || mcu.executed != executed || mcu.counted_for != session) {
        fail("a boot from the retained block reads other values", name);
    }
    block.bytes[5] ^= 0x01u;                  /* a stray write: the CRC no longer matches */
    mm_init(&mcu, &port, &block, 1);
    if (mcu.boot_count != 1u || mcu.executed != 0u || mcu.counted_for != 0u) {
        fail("a corrupted retained block is not a cold boot", name);
    }
    checked++;
}

int main(int argc, char **argv)
{
    FILE *f;
    char type[32], name[256], scenario[256] = "";
    if (argc != 2 || !(f = fopen(argv[1], "r"))) {
        fprintf(stderr, "usage: mm_vectors protocol/vectors/vectors.jsonl\n");
        return 2;
    }
    while (fgets(line, sizeof line, f)) {
        if (!get_string(line, "type", type, sizeof type) || !get_string(line, "name", name, sizeof name)) {
            continue;
        }
        if (!strcmp(type, "frame")) {
            check_frame(name);
        } else if (!strcmp(type, "decode")) {
            check_decode(name);
        } else if (!strcmp(type, "retained")) {
            check_retained(name);
        } else if (!strcmp(type, "scenario")) {
            strcpy(scenario, name);
            start_scenario();
        } else if (!strcmp(type, "step")) {
            check_step(scenario, name);
        }
    }
    fclose(f);
    printf("%d vectors checked, %d failed\n", checked, failures);
    return failures ? 1 : 0;
}
