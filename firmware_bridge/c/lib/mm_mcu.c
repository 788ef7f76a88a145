/* mm_mcu.c: the MCU side of the micromouse protocol, written from protocol/SPEC.md.
 * Section numbers (§) refer to SPEC.md. */
#include "mm_mcu.h"

#include <string.h>

#define RX_RING (MM_CFG_RX_CAPACITY + 1u)      /* one slot free tells full from empty */
#define WINDOW (MM_MAX_WINDOW < MM_SEQ_MOD / 2u ? MM_MAX_WINDOW : MM_SEQ_MOD / 2u)
#define REACH_RAW (MM_SEQ_MOD / 2u - WINDOW)
#define REACH (MM_REORDER_FRAMES < REACH_RAW ? MM_REORDER_FRAMES : REACH_RAW)
#define SLOT_MAGIC 0x5350384Du                  /* "M8PS": a committed program slot */
#define NO_SLOT 0xFFu
#define ACK_QUARTER (MM_CFG_STREAM_CAPACITY / 4u ? MM_CFG_STREAM_CAPACITY / 4u : 1u)

typedef char mm_check_tx_capacity[(MM_CFG_TX_CAPACITY >= 64u) ? 1 : -1];
typedef char mm_check_stream_capacity[(MM_CFG_STREAM_CAPACITY >= 1u && MM_CFG_STREAM_CAPACITY <= 0xFFFFu) ? 1 : -1];
typedef char mm_check_rx_capacity[(MM_CFG_RX_CAPACITY >= 64u && MM_CFG_RX_CAPACITY < 0xFFFFu) ? 1 : -1];
typedef char mm_check_reach[(REACH <= 16u) ? 1 : -1];

static uint32_t now_ms(const mm_mcu *m) { return m->port->tick_ms(m->port->ctx); }

/* ---- retained block (§3) ----------------------------------------------------------- */

void mm_retained_image(uint8_t out[17], uint32_t boot_count, uint32_t executed, uint8_t session)
{
    mm_put_u32(out, MM_RETAINED_MAGIC);
    mm_put_u32(out + 4, boot_count);
    mm_put_u32(out + 8, executed);
    out[12] = session;
    mm_put_u32(out + 13, mm_crc32_update(0u, out, 13u));
}

static void retain(mm_mcu *m)
{
    mm_retained_image(m->retained->bytes, m->boot_count, m->executed, m->retained_session);
}

/* ---- transmit queue (§5 "Transmit queue") ---------------------------------------------- */

static void tx_remove(mm_mcu *m, uint8_t i)
{
    m->tx_bytes = (uint16_t)(m->tx_bytes - m->tx[i].len);
    m->tx_count--;
    if (i < m->tx_count) {
        memmove(&m->tx[i], &m->tx[i + 1u], (size_t)(m->tx_count - i) * sizeof m->tx[0]);
    }
}

static int tx_full_for(const mm_mcu *m, size_t wire)
{
    return m->tx_count >= MM_CFG_TX_SLOTS || (size_t)m->tx_bytes + wire > MM_CFG_TX_CAPACITY;
}

/* Transmit classes: telemetry (dropped when full), control (first out), and in order with
 * telemetry but never dropped (a motion fault's error, so it arrives just before the failed
 * command's telemetry and after the telemetry of the commands before it). */
#define TX_TELEMETRY 0u
#define TX_CONTROL 1u
#define TX_ORDERED 2u

static void queue_frame(mm_mcu *m, uint8_t msg, uint8_t session, const uint8_t *payload,
                        uint8_t len, uint8_t control)
{
    uint8_t wire[MM_TX_SLOT_BYTES];
    size_t n = mm_encode_frame(wire, msg, 0u, session, payload, len);
    uint8_t i;
    if (n == 0u || n > MM_TX_SLOT_BYTES) {
        return;                               /* cannot happen: MCU frames are small */
    }
    if (control == TX_TELEMETRY) {
        if (tx_full_for(m, n)) {
            m->telemetry_dropped++;
            return;
        }
    } else {
        if (msg == MM_MSG_ACK || msg == MM_MSG_STATUS) {   /* the newest one says everything */
            for (i = 0; i < m->tx_count; i++) {
                if (m->tx[i].msg == msg) {
                    tx_remove(m, i);
                    break;
                }
            }
        }
        while (tx_full_for(m, n)) {           /* evict the newest telemetry first */
            uint8_t victim = NO_SLOT;
            for (i = 0; i < m->tx_count; i++) {
                if (m->tx[i].control == TX_TELEMETRY) {
                    victim = i;
                }
            }
            if (victim == NO_SLOT) {
                m->control_dropped++;
                return;
            }
            tx_remove(m, victim);
            m->telemetry_dropped++;
        }
    }
    i = m->tx_count++;
    m->tx[i].len = (uint8_t)n;
    m->tx[i].msg = msg;
    m->tx[i].control = control;
    memcpy(m->tx[i].wire, wire, n);
    m->tx_bytes = (uint16_t)(m->tx_bytes + n);
}

static void send(mm_mcu *m, uint8_t msg, uint8_t session, const uint8_t *payload, uint8_t len)
{
    queue_frame(m, msg, session, payload, len, (uint8_t)(msg == MM_MSG_TELEMETRY ? TX_TELEMETRY : TX_CONTROL));
}

static void tx_flush(mm_mcu *m)
{
    for (;;) {
        uint8_t i, pick = NO_SLOT;
        if (m->tx_cur_off < m->tx_cur_len) {
            size_t took = m->port->uart_write(m->port->ctx, m->tx_cur + m->tx_cur_off,
                                              (size_t)(m->tx_cur_len - m->tx_cur_off));
            m->tx_cur_off = (uint8_t)(m->tx_cur_off + took);
            if (m->tx_cur_off < m->tx_cur_len) {
                return;                       /* the UART is full; more at the next poll */
            }
        }
        for (i = 0; i < m->tx_count && pick == NO_SLOT; i++) {
            if (m->tx[i].control == TX_CONTROL) {
                pick = i;
            }
        }
        if (pick == NO_SLOT) {
            if (m->tx_count == 0u) {
                return;
            }
            pick = 0;
        }
        memcpy(m->tx_cur, m->tx[pick].wire, m->tx[pick].len);
        m->tx_cur_len = m->tx[pick].len;
        m->tx_cur_off = 0;
        tx_remove(m, pick);
    }
}

/* ---- the MCU's messages (§4) ------------------------------------------------------------- */

static uint16_t held_mask(const mm_mcu *m)
{
    uint16_t mask = 0;
    unsigned i;
    for (i = 0; i < MM_REORDER_FRAMES; i++) {
        if (m->held[i].used) {
            unsigned d = (unsigned)(uint8_t)(m->held[i].seq - m->expected);
            if (d >= 1u && d <= 16u) {
                mask = (uint16_t)(mask | (1u << (d - 1u)));
            }
        }
    }
    return mask;
}

static uint32_t stored_crc(const mm_mcu *m) { return m->active_slot == NO_SLOT ? 0u : m->program_crc; }

static void send_status(mm_mcu *m, uint32_t now)
{
    uint8_t p[MM_STATUS_SIZE];
    m->last_status = now;
    m->reported_executed = m->executed;
    p[MM_STATUS_STATE_OFFSET] = m->state;
    p[MM_STATUS_ACK_SEQ_OFFSET] = m->expected;
    p[MM_STATUS_LAST_STOP_ID_OFFSET] = m->last_stop_id;
    mm_put_u32(p + MM_STATUS_BOOT_COUNT_OFFSET, m->boot_count);
    mm_put_u32(p + MM_STATUS_RECEIVED_OFFSET, m->received);
    mm_put_u32(p + MM_STATUS_EXECUTED_OFFSET, m->executed);
    mm_put_u32(p + MM_STATUS_TICK_OFFSET, now - m->boot_tick);
    mm_put_u32(p + MM_STATUS_STAMP_OFFSET, m->stamp);
    mm_put_u32(p + MM_STATUS_PROGRAM_CRC_OFFSET, stored_crc(m));
    mm_put_u32(p + MM_STATUS_TELEMETRY_DROPPED_OFFSET, m->telemetry_dropped);
    send(m, MM_MSG_STATUS, m->session, p, MM_STATUS_SIZE);
}

static void send_ack(mm_mcu *m)
{
    uint8_t p[MM_ACK_SIZE];
    m->reported_executed = m->executed;
    p[MM_ACK_ACK_SEQ_OFFSET] = m->expected;
    mm_put_u32(p + MM_ACK_RECEIVED_OFFSET, m->received);
    mm_put_u32(p + MM_ACK_EXECUTED_OFFSET, m->executed);
    mm_put_u16(p + MM_ACK_HELD_OFFSET, held_mask(m));
    send(m, MM_MSG_ACK, m->session, p, MM_ACK_SIZE);
}

static void send_nak(mm_mcu *m, uint8_t code)
{
    uint8_t p[MM_NAK_SIZE];
    p[MM_NAK_EXPECTED_SEQ_OFFSET] = m->expected;
    p[MM_NAK_CODE_OFFSET] = code;
    mm_put_u16(p + MM_NAK_HELD_OFFSET, held_mask(m));
    send(m, MM_MSG_NAK, m->session, p, MM_NAK_SIZE);
}

static void send_error(mm_mcu *m, uint8_t code, uint8_t ref, uint32_t detail)
{
    uint8_t p[MM_ERROR_SIZE];
    p[MM_ERROR_CODE_OFFSET] = code;
    p[MM_ERROR_REF_MSG_OFFSET] = ref;
    mm_put_u32(p + MM_ERROR_DETAIL_OFFSET, detail);
    send(m, MM_MSG_ERROR, m->session, p, MM_ERROR_SIZE);
}

static void send_identify(mm_mcu *m, uint8_t session)
{
    uint8_t p[MM_IDENTIFY_SIZE];
    m->reported_executed = m->executed;       /* window acks count from what identify says */
    mm_put_u32(p + MM_IDENTIFY_VERSION_OFFSET, MM_PROTOCOL_VERSION);
    p[MM_IDENTIFY_PROTOCOL_MAJOR_OFFSET] = MM_PROTOCOL_MAJOR;
    p[MM_IDENTIFY_SESSION_OFFSET] = session;
    mm_put_u16(p + MM_IDENTIFY_FIRMWARE_VERSION_OFFSET, MM_CFG_FIRMWARE_VERSION);
    mm_put_u32(p + MM_IDENTIFY_BOOT_COUNT_OFFSET, m->boot_count);
    mm_put_u16(p + MM_IDENTIFY_STREAM_CAPACITY_OFFSET, MM_CFG_STREAM_CAPACITY);
    mm_put_u16(p + MM_IDENTIFY_RX_CAPACITY_OFFSET, MM_CFG_RX_CAPACITY);
    mm_put_u32(p + MM_IDENTIFY_PROGRAM_CAPACITY_OFFSET, MM_CFG_PROGRAM_CAPACITY);
    mm_put_u16(p + MM_IDENTIFY_HOST_TIMEOUT_MS_OFFSET, MM_CFG_HOST_TIMEOUT_MS);
    mm_put_u32(p + MM_IDENTIFY_EXECUTED_OFFSET, m->executed);
    p[MM_IDENTIFY_RETAINED_SESSION_OFFSET] = m->counted_for;
    send(m, MM_MSG_IDENTIFY, session, p, MM_IDENTIFY_SIZE);
}

static void send_reset_notice(mm_mcu *m)
{
    uint8_t p[MM_RESET_NOTICE_SIZE];
    mm_put_u32(p + MM_RESET_NOTICE_BOOT_COUNT_OFFSET, m->boot_count);
    p[MM_RESET_NOTICE_CAUSE_OFFSET] = m->cause;
    mm_put_u32(p + MM_RESET_NOTICE_EXECUTED_OFFSET, m->executed);
    p[MM_RESET_NOTICE_RETAINED_SESSION_OFFSET] = m->retained_session;
    send(m, MM_MSG_RESET_NOTICE, m->session, p, MM_RESET_NOTICE_SIZE);
}

static void send_program_stored(mm_mcu *m)
{
    uint8_t p[MM_PROGRAM_STORED_SIZE];
    mm_put_u32(p + MM_PROGRAM_STORED_LENGTH_OFFSET, m->program_length);
    mm_put_u32(p + MM_PROGRAM_STORED_CRC_OFFSET, m->program_crc);
    send(m, MM_MSG_PROGRAM_STORED, m->session, p, MM_PROGRAM_STORED_SIZE);
}

static void send_telemetry(mm_mcu *m, uint32_t index, uint8_t opcode, uint8_t source,
                           uint32_t start, const mm_motion *done)
{
#if MM_CFG_TELEMETRY
    uint8_t p[MM_TELEMETRY_SIZE];
    mm_put_u32(p + MM_TELEMETRY_INDEX_OFFSET, index);
    p[MM_TELEMETRY_OPCODE_OFFSET] = opcode;
    p[MM_TELEMETRY_SOURCE_OFFSET] = source;
    mm_put_u32(p + MM_TELEMETRY_START_TICK_OFFSET, start);
    mm_put_u32(p + MM_TELEMETRY_DURATION_TICKS_OFFSET, done->ms);
    mm_put_u16(p + MM_TELEMETRY_SPEED_MM_S_OFFSET, 0u);
    mm_put_u16(p + MM_TELEMETRY_POSITION_ERROR_MM_OFFSET, 0u);
    p[MM_TELEMETRY_X_OFFSET] = done->x;
    p[MM_TELEMETRY_Y_OFFSET] = done->y;
    p[MM_TELEMETRY_HEADING_OFFSET] = done->heading;
    p[MM_TELEMETRY_WALLS_OFFSET] = done->walls;
    p[MM_TELEMETRY_FLAGS_OFFSET] = (uint8_t)(done->crashed ? MM_TELEMETRY_FLAG_CRASHED : 0u);
    send(m, MM_MSG_TELEMETRY, m->session, p, MM_TELEMETRY_SIZE);
#else
    (void)m; (void)index; (void)opcode; (void)source; (void)start; (void)done;
#endif
}

/* ---- motion opcodes (§6) ------------------------------------------------------------------ */

/* Length of the command starting at data[0] (n bytes available), or 0 when invalid. */
static uint8_t command_length(const uint8_t *data, size_t n)
{
    uint8_t op = data[0];
    if (op == MM_OP_F_EXT || op == MM_OP_D_EXT) {
        if (n < MM_OP_EXTENDED_SIZE || data[1] == 0u) {
            return 0;
        }
        return MM_OP_EXTENDED_SIZE;
    }
    if ((op & 0xC0u) == MM_OP_F_RUN || (op & 0xC0u) == MM_OP_D_RUN) {
        return (uint8_t)((op & MM_OP_RUN_MASK) ? 1u : 0u);
    }
    if (op >= MM_OP_L && op <= MM_OP_U) {
        return 1;
    }
    if (op >= MM_OP_FS90L && op <= MM_OP_FV90R) {
        return 1;
    }
    if (op >= MM_OP_STOP && op <= MM_OP_EXPLORE) {
        return 1;
    }
    return 0;
}

/* Commands in data[0..n), or -1 when a command is invalid or cut short. */
static int count_commands(const uint8_t *data, size_t n)
{
    size_t i = 0;
    int count = 0;
    while (i < n) {
        uint8_t len = command_length(data + i, n - i);
        if (len == 0u) {
            return -1;
        }
        i += len;
        count++;
    }
    return count;
}

/* ---- program store: two flash slots, atomic commit (§5 "Program upload") -------------------- */

static int slot_valid(mm_mcu *m, uint8_t slot, uint32_t *gen, uint32_t *length, uint32_t *crc)
{
    uint8_t header[MM_SLOT_HEADER], buf[32];
    uint32_t at, sum = 0;
    if (m->port->flash_read(m->port->ctx, slot, 0u, header, sizeof header) != 0) {
        return 0;
    }
    if (mm_get_u32(header) != SLOT_MAGIC) {
        return 0;
    }
    *gen = mm_get_u32(header + 4);
    *length = mm_get_u32(header + 8);
    *crc = mm_get_u32(header + 12);
    if (*length > MM_CFG_PROGRAM_CAPACITY) {
        return 0;
    }
    for (at = 0; at < *length; at += sizeof buf) {
        size_t n = *length - at < sizeof buf ? (size_t)(*length - at) : sizeof buf;
        if (m->port->flash_read(m->port->ctx, slot, MM_SLOT_HEADER + at, buf, n) != 0) {
            return 0;
        }
        sum = mm_crc32_update(sum, buf, n);
    }
    return sum == *crc;
}

static void scan_store(mm_mcu *m)
{
    uint32_t gen[2] = {0u, 0u}, len[2] = {0u, 0u}, crc[2] = {0u, 0u};
    int ok0 = slot_valid(m, 0u, &gen[0], &len[0], &crc[0]);
    int ok1 = slot_valid(m, 1u, &gen[1], &len[1], &crc[1]);
    uint8_t pick = NO_SLOT;
    if (ok0 && ok1) {
        pick = (int32_t)(gen[1] - gen[0]) > 0 ? 1u : 0u;
    } else if (ok0) {
        pick = 0u;
    } else if (ok1) {
        pick = 1u;
    }
    m->active_slot = pick;
    if (pick != NO_SLOT) {
        m->program_gen = gen[pick];
        m->program_length = len[pick];
        m->program_crc = crc[pick];
    }
}

/* 1 when the program in `slot` has an invalid command; its byte offset goes to *at. */
static int first_invalid(mm_mcu *m, uint8_t slot, uint32_t length, uint32_t *at)
{
    uint8_t cmd[MM_OP_EXTENDED_SIZE];
    uint32_t offset = 0;
    while (offset < length) {
        size_t want = length - offset < MM_OP_EXTENDED_SIZE ? (size_t)(length - offset) : MM_OP_EXTENDED_SIZE;
        uint8_t len;
        if (m->port->flash_read(m->port->ctx, slot, MM_SLOT_HEADER + offset, cmd, want) != 0
            || (len = command_length(cmd, want)) == 0u) {
            *at = offset;
            return 1;
        }
        offset += len;
    }
    return 0;
}

static uint8_t staging_slot(const mm_mcu *m) { return m->active_slot == 0u ? 1u : 0u; }

/* ---- sessions --------------------------------------------------------------------------------- */

static void flush_held(mm_mcu *m)
{
    unsigned i;
    for (i = 0; i < MM_REORDER_FRAMES; i++) {
        m->held[i].used = 0;
    }
}

static void flush_stream(mm_mcu *m)
{
    m->stream_head = 0;
    m->stream_count = 0;
    m->received = m->executed;
}

/* The session ends as for a stop: held frames and the stream flushed, the program ended, a
 * staged upload abandoned. The motion in progress goes on (a crash: to the wall). */
static void close_session(mm_mcu *m)
{
    flush_held(m);
    flush_stream(m);
    m->session = 0;
    m->state = MM_STATE_STOPPED;
    m->running = 0;
    m->staging = 0;
}

static void end_session(mm_mcu *m)
{
    close_session(m);
    if (m->moving && m->port->halt != NULL) {
        m->port->halt(m->port->ctx);
    }
    m->moving = 0;
}

static int executing(const mm_mcu *m)
{
    return m->moving || m->running || m->stream_count != 0u;
}

static void on_hello(mm_mcu *m, const uint8_t *p, uint32_t now)
{
    uint8_t session = p[MM_HELLO_SESSION_OFFSET];
    if (mm_get_u32(p + MM_HELLO_VERSION_OFFSET) != MM_PROTOCOL_VERSION
        || p[MM_HELLO_PROTOCOL_MAJOR_OFFSET] != MM_PROTOCOL_MAJOR || session == 0u) {
        send_identify(m, 0u);                 /* refused: changes nothing */
        return;
    }
    if (session != m->session) {
        if (p[MM_HELLO_FLAGS_OFFSET] & MM_HELLO_FLAG_RESUME) {
            m->counted_for = m->retained_session;
        } else {
            m->executed = 0;
            m->counted_for = session;
        }
        flush_held(m);
        flush_stream(m);
        m->session = session;
        m->retained_session = session;
        retain(m);
        m->expected = 0;
        m->nak_armed = 0;
        m->state = m->running ? MM_STATE_RUNNING : MM_STATE_IDLE;
    }
    m->last_host = now;
    send_identify(m, m->session);
}

/* ---- sequenced messages, acted on in order ------------------------------------------------ */

static void on_stream(mm_mcu *m, const uint8_t *p, size_t len)
{
    const uint8_t *cmds = p + MM_STREAM_COMMANDS_OFFSET;
    size_t n = len - MM_STREAM_COMMANDS_OFFSET, at = 0;
    uint32_t first = mm_get_u32(p + MM_STREAM_FIRST_INDEX_OFFSET), index, fresh_dropped = 0;
    int count = count_commands(cmds, n);
    if (count < 0) {
        send_error(m, MM_ERR_BAD_OPCODE, MM_MSG_STREAM, 0u);
        return;
    }
    if ((unsigned)count > MM_STREAM_BATCH_MAX) {
        send_error(m, MM_ERR_BAD_PAYLOAD, MM_MSG_STREAM, (uint32_t)count);
        return;
    }
    if (first > m->received) {
        send_error(m, MM_ERR_INDEX_GAP, MM_MSG_STREAM, first);
        return;
    }
    for (index = first; at < n; index++) {
        uint8_t clen = command_length(cmds + at, n - at);
        if (index >= m->received) {           /* below received: buffered or run already */
            if (m->stream_count < MM_CFG_STREAM_CAPACITY) {
                uint16_t slot = (uint16_t)((m->stream_head + m->stream_count) % MM_CFG_STREAM_CAPACITY);
                memset(m->stream[slot], 0, MM_OP_EXTENDED_SIZE);
                memcpy(m->stream[slot], cmds + at, clen);
                m->stream_count++;
                m->received++;
            } else {
                fresh_dropped++;
            }
        }
        at += clen;
    }
    if (fresh_dropped) {
        send_error(m, MM_ERR_STREAM_OVERFLOW, MM_MSG_STREAM, fresh_dropped);
    }
    if (!m->running) {
        m->state = MM_STATE_STREAMING;
    }
}

static void on_upload_begin(mm_mcu *m, const uint8_t *p)
{
    uint32_t total = mm_get_u32(p + MM_UPLOAD_BEGIN_TOTAL_LENGTH_OFFSET);
    if (total > MM_CFG_PROGRAM_CAPACITY) {
        send_error(m, MM_ERR_UPLOAD_TOO_LARGE, MM_MSG_UPLOAD_BEGIN, total);
        return;
    }
    m->staging = 0;
    if (m->port->flash_erase(m->port->ctx, staging_slot(m)) != 0) {
        send_error(m, MM_ERR_BUSY, MM_MSG_UPLOAD_BEGIN, 0u);  /* flash failed: try again */
        return;
    }
    m->staging = 1;
    m->stage_total = total;
    m->stage_crc = mm_get_u32(p + MM_UPLOAD_BEGIN_CRC_OFFSET);
    m->stage_fill = 0;
    m->stage_running_crc = 0;
}

static void on_upload_chunk(mm_mcu *m, const uint8_t *p, size_t len)
{
    uint32_t offset = mm_get_u32(p + MM_UPLOAD_CHUNK_OFFSET_OFFSET);
    const uint8_t *data = p + MM_UPLOAD_CHUNK_DATA_OFFSET;
    size_t n = len - MM_UPLOAD_CHUNK_DATA_OFFSET;
    if (!m->staging) {
        send_error(m, MM_ERR_UPLOAD_NOT_BEGUN, MM_MSG_UPLOAD_CHUNK, 0u);
        return;
    }
    if (offset != m->stage_fill) {
        send_error(m, MM_ERR_UPLOAD_BAD_OFFSET, MM_MSG_UPLOAD_CHUNK, offset);
        return;
    }
    if ((uint32_t)n > m->stage_total - m->stage_fill) {
        m->staging = 0;
        send_error(m, MM_ERR_UPLOAD_TOO_LARGE, MM_MSG_UPLOAD_CHUNK, m->stage_fill + (uint32_t)n);
        return;
    }
    if (n && m->port->flash_write(m->port->ctx, staging_slot(m), MM_SLOT_HEADER + m->stage_fill,
                                  data, n) != 0) {
        m->staging = 0;
        send_error(m, MM_ERR_BUSY, MM_MSG_UPLOAD_CHUNK, offset);
        return;
    }
    m->stage_running_crc = mm_crc32_update(m->stage_running_crc, data, n);
    m->stage_fill += (uint32_t)n;
}

static void on_upload_commit(mm_mcu *m, const uint8_t *p)
{
    uint32_t crc = mm_get_u32(p + MM_UPLOAD_COMMIT_CRC_OFFSET);
    uint8_t header[MM_SLOT_HEADER], slot;
    uint32_t gen, len, check;
    if (!m->staging) {
        if (m->active_slot != NO_SLOT && m->program_crc == crc) {
            send_program_stored(m);           /* a repeated commit of the stored program */
        } else {
            send_error(m, MM_ERR_UPLOAD_NOT_BEGUN, MM_MSG_UPLOAD_COMMIT, 0u);
        }
        return;
    }
    if (m->stage_fill != m->stage_total) {
        send_error(m, MM_ERR_UPLOAD_INCOMPLETE, MM_MSG_UPLOAD_COMMIT, m->stage_fill);
        return;
    }
    m->staging = 0;
    if (m->stage_running_crc != m->stage_crc || crc != m->stage_crc) {
        send_error(m, MM_ERR_UPLOAD_CRC_MISMATCH, MM_MSG_UPLOAD_COMMIT, m->stage_running_crc);
        return;
    }
    slot = staging_slot(m);
    if (first_invalid(m, slot, m->stage_total, &check)) {   /* a stored program always runs */
        send_error(m, MM_ERR_BAD_OPCODE, MM_MSG_UPLOAD_COMMIT, check);
        return;
    }
    /* the one step that makes it the stored program: the slot header, magic last */
    gen = m->active_slot == NO_SLOT ? 1u : m->program_gen + 1u;
    mm_put_u32(header, SLOT_MAGIC);
    mm_put_u32(header + 4, gen);
    mm_put_u32(header + 8, m->stage_total);
    mm_put_u32(header + 12, m->stage_crc);
    if (m->port->flash_write(m->port->ctx, slot, 4u, header + 4, MM_SLOT_HEADER - 4u) != 0
        || m->port->flash_write(m->port->ctx, slot, 0u, header, 4u) != 0
        || !slot_valid(m, slot, &gen, &len, &check)) {   /* read back: what flash really holds */
        send_error(m, MM_ERR_UPLOAD_CRC_MISMATCH, MM_MSG_UPLOAD_COMMIT, 0u);
        return;
    }
    m->active_slot = slot;
    m->program_gen = gen;
    m->program_length = len;
    m->program_crc = check;
    send_program_stored(m);
}

static void on_run(mm_mcu *m, const uint8_t *p)
{
    uint32_t crc = mm_get_u32(p + MM_RUN_PROGRAM_CRC_OFFSET);
    if (m->active_slot == NO_SLOT || crc != m->program_crc) {
        send_error(m, MM_ERR_NO_PROGRAM, MM_MSG_RUN, crc);
        return;
    }
    if (executing(m)) {
        send_error(m, MM_ERR_BUSY, MM_MSG_RUN, 0u);
        return;
    }
    m->running = 1;
    m->run_pc = 0;
    m->run_offset = 0;
    m->run_attended = (uint8_t)!(p[MM_RUN_FLAGS_OFFSET] & 0x01u);
    m->state = MM_STATE_RUNNING;
}

static void act(mm_mcu *m, const uint8_t *body)
{
    uint8_t msg = body[MM_HDR_MSG];
    const uint8_t *p = body + MM_HEADER_SIZE;
    size_t len = body[MM_HDR_LEN];
    if (msg == MM_MSG_STREAM) {
        on_stream(m, p, len);
        return;
    }
    if (msg != MM_MSG_RUN && executing(m)) {  /* single-bank flash: no erase or write now */
        send_error(m, MM_ERR_BUSY, msg, 0u);
        return;
    }
    switch (msg) {
    case MM_MSG_UPLOAD_BEGIN: on_upload_begin(m, p); break;
    case MM_MSG_UPLOAD_CHUNK: on_upload_chunk(m, p, len); break;
    case MM_MSG_UPLOAD_COMMIT: on_upload_commit(m, p); break;
    default: on_run(m, p); break;
    }
}

/* ---- receive (§2 header rules, §5 receive rule) ----------------------------------------------- */

/* 1: known host message with a payload that fits; 0: answered with an error; -1: ignore. */
static int check_layout(mm_mcu *m, uint8_t msg, size_t len, uint8_t *sequenced)
{
#define MM_LAYOUT(NAME, ID, SIZE, TAIL, SEQ, FROM_HOST) \
    if (msg == (ID)) { \
        if (!(FROM_HOST)) { return -1; } \
        *sequenced = (SEQ); \
        if ((TAIL) ? len < (SIZE) : len != (SIZE)) { \
            send_error(m, MM_ERR_BAD_PAYLOAD, msg, 0u); \
            return 0; \
        } \
        return 1; \
    }
    MM_MESSAGES(MM_LAYOUT)
#undef MM_LAYOUT
    send_error(m, MM_ERR_UNKNOWN_MESSAGE, msg, 0u);
    return 0;
}

static int nak_held_off(const mm_mcu *m, uint32_t now)
{
    return m->nak_armed && (uint32_t)(now - m->last_nak) < MM_NAK_HOLDOFF_MS;
}

static int held_index(const mm_mcu *m, uint8_t seq)
{
    unsigned i;
    for (i = 0; i < MM_REORDER_FRAMES; i++) {
        if (m->held[i].used && m->held[i].seq == seq) {
            return (int)i;
        }
    }
    return -1;
}

static int hold(mm_mcu *m, const uint8_t *body, size_t n)
{
    unsigned i;
    for (i = 0; i < MM_REORDER_FRAMES; i++) {
        if (!m->held[i].used) {
            m->held[i].used = 1;
            m->held[i].seq = body[MM_HDR_SEQ];
            m->held[i].len = (uint8_t)n;
            memcpy(m->held[i].body, body, n);
            return 1;
        }
    }
    return 0;
}

static void rebase_held(mm_mcu *m)
{
    unsigned i;
    for (i = 0; i < MM_REORDER_FRAMES; i++) {
        unsigned d = (unsigned)(uint8_t)(m->held[i].seq - m->expected);
        if (m->held[i].used && (d < 1u || d > REACH)) {
            m->held[i].used = 0;
        }
    }
}

static void on_sequenced(mm_mcu *m, const uint8_t *body, size_t n, uint32_t now)
{
    uint8_t seq = body[MM_HDR_SEQ];
    uint8_t ahead = (uint8_t)(seq - m->expected);
    int h;
    if (m->session == 0u || body[MM_HDR_SESSION] != m->session) {
        send_nak(m, MM_ERR_NO_SESSION);       /* not rate-limited */
        return;
    }
    m->last_host = now;
    if (ahead != 0u) {
        uint8_t behind = (uint8_t)(m->expected - seq);
        int newly = 0;
        if (behind <= MM_SEQ_MOD / 2u) {      /* a duplicate whose ack was lost */
            send_ack(m);
            return;
        }
        if (ahead <= REACH && held_index(m, seq) < 0) {
            newly = hold(m, body, n);
        }
        if (nak_held_off(m, now)) {
            if (newly) {
                send_ack(m);                  /* no nak yet, but the new held mask */
            }
            return;
        }
        m->nak_armed = 1;
        m->last_nak = now;
        send_nak(m, MM_ERR_OUT_OF_ORDER);
        return;
    }
    m->nak_armed = 0;                         /* an in-order frame ends the error burst */
    m->expected = MM_SEQ_NEXT(m->expected);
    act(m, body);
    while ((h = held_index(m, m->expected)) >= 0) {
        m->expected = MM_SEQ_NEXT(m->expected);
        act(m, m->held[h].body);
        m->held[h].used = 0;
    }
    rebase_held(m);
    send_ack(m);
}

static void on_frame(mm_mcu *m, const uint8_t *body, size_t n, uint32_t now)
{
    uint8_t msg = body[MM_HDR_MSG];
    const uint8_t *p = body + MM_HEADER_SIZE;
    uint8_t sequenced = 0;
    if (check_layout(m, msg, body[MM_HDR_LEN], &sequenced) != 1) {
        return;
    }
    if (sequenced) {
        on_sequenced(m, body, n, now);
        return;
    }
    if (msg == MM_MSG_STOP) {                 /* any session, even none */
        m->last_stop_id = p[MM_STOP_STOP_ID_OFFSET];
        end_session(m);
        send_status(m, now);
    } else if (msg == MM_MSG_HELLO) {
        on_hello(m, p, now);
    } else {                                  /* ping */
        m->stamp = mm_get_u32(p + MM_PING_STAMP_OFFSET);
        if (body[MM_HDR_SESSION] != 0u && body[MM_HDR_SESSION] == m->session) {
            m->last_host = now;
        }
        send_status(m, now);
    }
}

void mm_rx_isr(mm_mcu *m, uint8_t byte)
{
    uint16_t head = m->rx_head;
    uint16_t used = (uint16_t)((head + RX_RING - m->rx_tail) % RX_RING);
    uint16_t room = (uint16_t)(MM_CFG_RX_CAPACITY - used);
    if (room < (m->rx_gap ? 2u : 1u)) {
        m->rx_gap = 1;
        m->rx_dropped++;
        return;
    }
    if (m->rx_gap) {                          /* resynchronise: end the damaged piece */
        m->rx[head] = MM_FRAME_DELIMITER;
        head = (uint16_t)((head + 1u) % RX_RING);
        m->rx_gap = 0;
    }
    m->rx[head] = byte;
    m->rx_head = (uint16_t)((head + 1u) % RX_RING);
}

/* ---- execution ---------------------------------------------------------------------------------- */

static void send_fault(mm_mcu *m)
{
    uint8_t p[MM_ERROR_SIZE];
    p[MM_ERROR_CODE_OFFSET] = m->fault_code;
    p[MM_ERROR_REF_MSG_OFFSET] = m->motion_source ? MM_MSG_RUN : MM_MSG_STREAM;
    mm_put_u32(p + MM_ERROR_DETAIL_OFFSET, m->motion_index);
    m->fault_code = 0;
    queue_frame(m, MM_MSG_ERROR, m->session, p, MM_ERROR_SIZE, TX_ORDERED);
}

/* A crash into a wall (§5 "Crash"): error(crash) in the session it happened in (a control
 * frame: it leaves before the crashed command's telemetry), the session ends as for a stop
 * without changing last_stop_id, and a status says so. */
static void crash(mm_mcu *m, uint32_t now)
{
    m->fault_code = 0;
    send_error(m, MM_ERR_CRASH, m->motion_source ? MM_MSG_RUN : MM_MSG_STREAM, m->motion_index);
    close_session(m);
    send_status(m, now);
}

static void start_motion(mm_mcu *m, const uint8_t *cmd, uint8_t len, uint8_t source,
                         uint32_t index, uint32_t now)
{
    mm_motion done;
    done.ms = 0;
    done.x = done.y = done.heading = MM_POSE_UNKNOWN;
    done.walls = 0;
    done.crashed = 0;
    m->motion_source = source;
    m->motion_index = index;
    m->port->motion(m->port->ctx, cmd, len, source, index, &done);
    m->moving = 1;
    m->motion_start = now;
    m->motion_ms = done.ms;
    if (m->fault_code == MM_ERR_CRASH) {
        done.crashed = 1;
    }
    if (done.crashed) {                       /* the mouse drives on until it meets the wall */
        send_telemetry(m, index, cmd[0], source, now - m->boot_tick, &done);
        crash(m, now);
        return;
    }
    if (m->fault_code) {                      /* failed at once: error, its telemetry, stop */
        send_fault(m);
        send_telemetry(m, index, cmd[0], source, now - m->boot_tick, &done);
        end_session(m);
        return;
    }
    send_telemetry(m, index, cmd[0], source, now - m->boot_tick, &done);
}

static int next_program_command(mm_mcu *m, uint8_t cmd[MM_OP_EXTENDED_SIZE], uint8_t *len)
{
    uint32_t left = m->program_length - m->run_offset;
    size_t want = left < MM_OP_EXTENDED_SIZE ? (size_t)left : MM_OP_EXTENDED_SIZE;
    if (m->run_offset >= m->program_length
        || m->port->flash_read(m->port->ctx, m->active_slot, MM_SLOT_HEADER + m->run_offset,
                               cmd, want) != 0) {
        return 0;
    }
    *len = command_length(cmd, want);
    return *len != 0u;
}

static void run_commands(mm_mcu *m, uint32_t now)
{
    for (;;) {
        if (m->moving) {
            if ((uint32_t)(now - m->motion_start) < m->motion_ms) {
                return;
            }
            m->moving = 0;
        }
        if (m->running) {
            uint8_t cmd[MM_OP_EXTENDED_SIZE], len = 0;
            if (!next_program_command(m, cmd, &len)) {   /* the end (or a bad command) */
                if (m->run_offset < m->program_length) {
                    send_error(m, MM_ERR_BAD_OPCODE, MM_MSG_RUN, m->run_pc);
                }
                m->running = 0;
                m->state = m->session ? MM_STATE_IDLE : MM_STATE_STOPPED;
                continue;
            }
            m->run_offset += len;
            start_motion(m, cmd, len, 1u, m->run_pc++, now);
        } else if (m->stream_count) {
            uint8_t *cmd = m->stream[m->stream_head];
            uint8_t len = command_length(cmd, MM_OP_EXTENDED_SIZE);
            m->stream_head = (uint16_t)((m->stream_head + 1u) % MM_CFG_STREAM_CAPACITY);
            m->stream_count--;
            m->executed++;                    /* at most once: counted before the motion */
            retain(m);
            start_motion(m, cmd, len, 0u, m->executed - 1u, now);
        } else {
            return;
        }
    }
}

void mm_motion_fault(mm_mcu *m, uint8_t code)
{
    m->fault_code = (code == MM_ERR_CRASH || code >= MM_ERR_FIRMWARE_BASE) ? code : MM_ERR_FIRMWARE_BASE;
}

void mm_poll(mm_mcu *m)
{
    uint32_t now = now_ms(m), dropped;
    if (m->fault_code && m->moving) {         /* failed during the motion */
        if (m->fault_code == MM_ERR_CRASH) {
            crash(m, now);
            if (m->port->halt != NULL) {
                m->port->halt(m->port->ctx);
            }
            m->moving = 0;
        } else {
            send_fault(m);
            end_session(m);
        }
    }
    dropped = m->rx_dropped;
    if (dropped != m->rx_reported) {
        send_error(m, MM_ERR_RX_OVERFLOW, 0u, dropped - m->rx_reported);
        m->rx_reported = dropped;
    }
    while (m->rx_tail != m->rx_head) {
        uint8_t byte = m->rx[m->rx_tail];
        mm_dec_result r;
        m->rx_tail = (uint16_t)((m->rx_tail + 1u) % RX_RING);
        r = mm_decoder_push(&m->decoder, byte);
        if (r == MM_DEC_FRAME) {
            on_frame(m, mm_decoder_body(&m->decoder), mm_decoder_length(&m->decoder), now);
        } else if (r == MM_DEC_BAD && m->session != 0u && !nak_held_off(m, now)) {
            m->nak_armed = 1;
            m->last_nak = now;
            send_nak(m, MM_ERR_BAD_FRAME);
        }
    }
    if ((uint32_t)(now - m->last_host) > MM_CFG_HOST_TIMEOUT_MS
        && (m->state == MM_STATE_STREAMING || (m->state == MM_STATE_RUNNING && m->run_attended))) {
        end_session(m);
        send_error(m, MM_ERR_HOST_SILENT, 0u, 0u);
        send_status(m, now);
    }
    run_commands(m, now);
    if (m->session != 0u) {
        uint32_t freed = m->executed - m->reported_executed;
        if (freed >= ACK_QUARTER || (freed != 0u && m->stream_count == 0u)) {
            send_ack(m);                      /* a window update */
        }
    }
    if ((uint32_t)(now - m->last_status) >= MM_STATUS_INTERVAL_MS) {
        if (m->session == 0u && m->state == MM_STATE_NO_SESSION) {
            send_reset_notice(m);
        }
        send_status(m, now);
    }
    tx_flush(m);
}

void mm_init(mm_mcu *m, const mm_port *port, mm_retained *retained, uint8_t cause)
{
    const uint8_t *r = retained->bytes;
    uint32_t now;
    memset(m, 0, sizeof *m);
    m->port = port;
    m->retained = retained;
    if (mm_get_u32(r) == MM_RETAINED_MAGIC && mm_get_u32(r + 13) == mm_crc32_update(0u, r, 13u)) {
        m->boot_count = mm_get_u32(r + 4);
        m->executed = mm_get_u32(r + 8);
        m->retained_session = r[12];
    }                                         /* else a cold boot: every field 0 */
    m->boot_count++;
    retain(m);
    now = now_ms(m);
    m->counted_for = m->retained_session;
    m->cause = cause;
    m->state = MM_STATE_NO_SESSION;
    m->received = m->executed;
    m->reported_executed = m->executed;
    m->boot_tick = now;
    m->last_host = now;
    m->last_status = now - MM_STATUS_INTERVAL_MS;
    mm_decoder_reset(&m->decoder);
    scan_store(m);
    send_reset_notice(m);
}
