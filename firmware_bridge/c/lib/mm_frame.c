/* mm_frame.c: COBS framing, CRC check and frame encoding (SPEC.md section 2). */
#include "mm_frame.h"

#include <string.h>

void mm_decoder_reset(mm_decoder *d)
{
    d->fill = 0;
    d->body_len = 0;
    d->overlong = 0;
}

int mm_cobs_decode_in_place(uint8_t *buf, size_t n)
{
    size_t read = 0, write = 0, i;
    while (read < n) {
        uint8_t code = buf[read++];
        if (code == 0u || read + (size_t)code - 1u > n) {
            return -1;                     /* a zero, or a run past the end of the piece */
        }
        for (i = 1; i < code; i++) {
            uint8_t b = buf[read++];
            if (b == 0u) {
                return -1;
            }
            buf[write++] = b;              /* write < read always: in place is safe */
        }
        if (code != 0xFFu && read < n) {
            buf[write++] = 0u;
        }
    }
    return (int)write;
}

int mm_body_valid(const uint8_t *body, size_t n)
{
    uint32_t crc;
    if (n < MM_FRAME_OVERHEAD || n > MM_MAX_BODY) {
        return 0;
    }
    if ((size_t)body[MM_HDR_LEN] != n - MM_FRAME_OVERHEAD) {
        return 0;
    }
    crc = mm_crc32_update(0u, body, n - MM_CRC_SIZE);
    return crc == mm_get_u32(body + n - MM_CRC_SIZE);
}

mm_dec_result mm_decoder_push(mm_decoder *d, uint8_t byte)
{
    int n;
    if (byte != MM_FRAME_DELIMITER) {
        if (d->overlong) {
            return MM_DEC_MORE;
        }
        if (d->fill >= MM_MAX_ENCODED) {   /* the 250th byte without a delimiter */
            d->overlong = 1;
            d->fill = 0;
            return MM_DEC_MORE;
        }
        d->buf[d->fill++] = byte;
        return MM_DEC_MORE;
    }
    if (d->overlong) {                     /* exactly one bad frame, at this delimiter */
        d->overlong = 0;
        d->fill = 0;
        return MM_DEC_BAD;
    }
    if (d->fill == 0u) {                   /* empty piece: ignored */
        return MM_DEC_MORE;
    }
    n = mm_cobs_decode_in_place(d->buf, d->fill);
    d->fill = 0;
    if (n < 0 || !mm_body_valid(d->buf, (size_t)n)) {
        return MM_DEC_BAD;
    }
    d->body_len = (uint16_t)n;
    return MM_DEC_FRAME;
}

/* A COBS encoder fed one byte at a time, straight into the output (no copy of the body). */
typedef struct {
    uint8_t *out;
    size_t code_at;
    size_t write;
    uint8_t code;
} cobs_writer;

static void cobs_put(cobs_writer *w, uint8_t byte)
{
    if (byte == 0u) {
        w->out[w->code_at] = w->code;
        w->code_at = w->write++;
        w->code = 1;
        return;
    }
    w->out[w->write++] = byte;
    if (++w->code == 0xFFu) {
        w->out[w->code_at] = w->code;
        w->code_at = w->write++;
        w->code = 1;
    }
}

static void cobs_put_all(cobs_writer *w, const uint8_t *data, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        cobs_put(w, data[i]);
    }
}

size_t mm_encode_frame(uint8_t *out, uint8_t msg, uint8_t seq, uint8_t session,
                       const uint8_t *payload, size_t len)
{
    uint8_t header[MM_HEADER_SIZE], crc[MM_CRC_SIZE];
    cobs_writer w;
    if (len > MM_MAX_PAYLOAD) {
        return 0;
    }
    header[MM_HDR_LEN] = (uint8_t)len;
    header[MM_HDR_MSG] = msg;
    header[MM_HDR_SEQ] = seq;
    header[MM_HDR_SESSION] = session;
    mm_put_u32(crc, mm_crc32_update(mm_crc32_update(0u, header, sizeof header), payload, len));
    out[0] = MM_FRAME_DELIMITER;
    w.out = out;
    w.code_at = 1;
    w.write = 2;
    w.code = 1;
    cobs_put_all(&w, header, sizeof header);
    if (len) {
        cobs_put_all(&w, payload, len);
    }
    cobs_put_all(&w, crc, sizeof crc);
    out[w.code_at] = w.code;
    out[w.write++] = MM_FRAME_DELIMITER;
    return w.write;
}
