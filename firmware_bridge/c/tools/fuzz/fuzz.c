/* fuzz.c: a libFuzzer target for the frame decoder and the message handler.
 *
 * The input is a list of operations, `op len data[len]` (kinds 0, 1) or `op len` (the others);
 * the kind is (op & 0x3F) % 6, bits 6 and 7 are flags:
 *   kind 0  raw bytes into the UART receive interrupt (the decoder sees them as they come);
 *                with bit 6 set the main loop does not run before the next operation, so the
 *                receive ring can overflow
 *   kind 1  a well-formed frame: data = msg seq session payload..., CRC and COBS added
 *                (a hello gets the right version, a session byte 0xFF means the current one),
 *                so the fuzzer reaches the handler behind the CRC
 *   kind 2  len main-loop passes 25 ms apart (motions run, programs end), or with bit 7
 *                set one jump of len * len ms (deadman, nak holdoff, status)
 *   kind 3  a warm reset (retained block and flash kept)
 *   kind 4  the running motion fails (mm_motion_fault): a crash found during it (len bit 2),
 *                or a firmware-defined fault; and every motion of an opcode ending in 0xD
 *                crashes into a wall as it starts
 *   kind 5  the UART stops taking bytes (len bit 0) or takes them again; flash erase and
 *           write fail (len bit 1: a worn sector, a driver error) or work again
 * After every operation the library's invariants are checked, and every byte the MCU sends must
 * decode as a valid frame. Build: make fuzz; run: make fuzz-run FUZZ_SECONDS=10. */
#include <stdlib.h>
#include <string.h>

#include "mm_mcu.h"

static mm_mcu mcu;
static mm_retained retained;
static uint8_t flash[2][MM_SLOT_SIZE];
static uint32_t now;
static int uart_blocked, flash_broken;
static mm_decoder out_decoder;

#define CHECK(cond) do { if (!(cond)) { abort(); } } while (0)

static uint32_t tick(void *ctx) { (void)ctx; return now; }

static size_t uart(void *ctx, const uint8_t *data, size_t n)
{
    size_t i;
    (void)ctx;
    if (uart_blocked) {
        return 0;
    }
    for (i = 0; i < n; i++) {                 /* the MCU never sends a bad frame */
        CHECK(mm_decoder_push(&out_decoder, data[i]) != MM_DEC_BAD);
    }
    return n;
}

/* Busy is a safety rule: no erase or write while anything executes (SPEC.md section 5). */
static void check_idle(void)
{
    CHECK(!mcu.moving && !mcu.running && mcu.stream_count == 0u);
}

static int erase(void *ctx, uint8_t slot)
{
    (void)ctx;
    CHECK(slot < 2u);
    check_idle();
    CHECK(slot != mcu.active_slot);           /* the stored program is never erased */
    if (flash_broken) {
        return -1;
    }
    memset(flash[slot], 0xFF, MM_SLOT_SIZE);
    return 0;
}

static int fwrite_(void *ctx, uint8_t slot, uint32_t offset, const uint8_t *data, size_t n)
{
    size_t i;
    (void)ctx;
    CHECK(slot < 2u && offset <= MM_SLOT_SIZE && n <= MM_SLOT_SIZE - offset);
    check_idle();
    CHECK(slot != mcu.active_slot);           /* the stored program is never written over */
    if (flash_broken) {
        return -1;
    }
    for (i = 0; i < n; i++) {
        flash[slot][offset + i] &= data[i];
    }
    return 0;
}

static int fread_(void *ctx, uint8_t slot, uint32_t offset, uint8_t *data, size_t n)
{
    (void)ctx;
    CHECK(slot < 2u && offset <= MM_SLOT_SIZE && n <= MM_SLOT_SIZE - offset);
    memcpy(data, flash[slot] + offset, n);
    return 0;
}

static void motion(void *ctx, const uint8_t *c, uint8_t len, uint8_t source, uint32_t index, mm_motion *out)
{
    (void)ctx; (void)source;
    CHECK(len == 1u || len == MM_OP_EXTENDED_SIZE);
    CHECK(out->x == MM_POSE_UNKNOWN && out->walls == 0u && !out->crashed);
    out->ms = (uint32_t)(c[0] & 0x0Fu) * 5u;
    out->x = (uint8_t)index;
    out->y = c[0];
    out->heading = (uint8_t)(index & 7u);
    out->walls = (uint8_t)(c[len - 1u] ^ index);
    out->crashed = (uint8_t)((c[0] & 0x0Fu) == 0x0Du);   /* F13, D13, FV90R, ...: into a wall */
}

static void halt(void *ctx)
{
    (void)ctx;
    CHECK(mcu.moving);                        /* only a moving mouse is halted */
}

static const mm_port port = {NULL, tick, uart, erase, fwrite_, fread_, motion, halt};

static void check_invariants(void)
{
    unsigned i;
    CHECK(mcu.stream_count <= MM_CFG_STREAM_CAPACITY);
    CHECK(mcu.received - mcu.executed == mcu.stream_count);
    CHECK(mcu.tx_bytes <= MM_CFG_TX_CAPACITY && mcu.tx_count <= MM_CFG_TX_SLOTS);
    CHECK(mcu.state <= MM_STATE_STOPPED);
    CHECK(mcu.session != 0u || mcu.state == MM_STATE_NO_SESSION || mcu.state == MM_STATE_STOPPED
          || mcu.state == MM_STATE_RUNNING);
    for (i = 0; i < MM_REORDER_FRAMES; i++) {
        if (mcu.held[i].used) {
            uint8_t d = (uint8_t)(mcu.held[i].seq - mcu.expected);
            CHECK(mcu.session != 0u && d >= 1u && d <= MM_REORDER_FRAMES);
        }
    }
    if (mcu.active_slot != 0xFFu) {
        CHECK(mcu.program_length <= MM_CFG_PROGRAM_CAPACITY);
        CHECK(mm_crc32_update(0u, flash[mcu.active_slot] + MM_SLOT_HEADER, mcu.program_length)
              == mcu.program_crc);
    }
    if (mcu.staging) {
        CHECK(mcu.stage_fill <= mcu.stage_total && mcu.stage_total <= MM_CFG_PROGRAM_CAPACITY);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t at = 0;
    now = 1000u;
    uart_blocked = 0;
    flash_broken = 0;
    memset(&retained, 0, sizeof retained);
    memset(flash, 0xFF, sizeof flash);
    mm_decoder_reset(&out_decoder);
    mm_init(&mcu, &port, &retained, 0);
    while (at + 2u <= size) {
        uint8_t op = data[at], len = data[at + 1];
        const uint8_t *chunk = data + at + 2;
        size_t i, n = size - at - 2u < len ? size - at - 2u : len;
        uint8_t kind = (uint8_t)((op & 0x3Fu) % 6u);
        if (kind >= 2u) {
            n = 0;                            /* len is the operation's parameter, no data */
        }
        at += 2u + n;
        switch (kind) {
        case 0:
            for (i = 0; i < n; i++) {
                mm_rx_isr(&mcu, chunk[i]);
            }
            break;
        case 1:
            if (n >= 3u) {
                uint8_t wire[MM_MAX_WIRE], payload[MM_MAX_PAYLOAD];
                size_t plen = n - 3u > MM_MAX_PAYLOAD ? MM_MAX_PAYLOAD : n - 3u, w;
                uint8_t session = chunk[2] == 0xFFu ? mcu.session : chunk[2];
                memcpy(payload, chunk + 3, plen);
                if (chunk[0] == MM_MSG_HELLO && plen >= MM_HELLO_SIZE) {
                    mm_put_u32(payload, MM_PROTOCOL_VERSION);
                    payload[MM_HELLO_PROTOCOL_MAJOR_OFFSET] = MM_PROTOCOL_MAJOR;
                }
                w = mm_encode_frame(wire, chunk[0], chunk[1], session, payload, plen);
                for (i = 0; i < w; i++) {
                    mm_rx_isr(&mcu, wire[i]);
                }
            }
            break;
        case 2:
            if (op & 0x80u) {
                now += (uint32_t)len * len;
                break;
            }
            for (i = 0; i < len; i++) {
                now += 25u;
                mm_poll(&mcu);
                check_invariants();
            }
            break;
        case 3:
            mm_init(&mcu, &port, &retained, 1);
            mm_decoder_reset(&out_decoder);   /* a frame cut off by the reset is not sent */
            break;
        case 4:
            mm_motion_fault(&mcu, (uint8_t)((len & 4u) ? MM_ERR_CRASH : MM_ERR_FIRMWARE_BASE + (len & 3u)));
            break;
        default:
            uart_blocked = len & 1u;
            flash_broken = (len >> 1) & 1u;
            break;
        }
        if (!(kind <= 1u && (op & 0x40u))) {
            mm_poll(&mcu);
        }
        check_invariants();
    }
    uart_blocked = 0;
    now += 5000u;
    mm_poll(&mcu);
    check_invariants();
    return 0;
}
