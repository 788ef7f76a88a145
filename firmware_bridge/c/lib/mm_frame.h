/* mm_frame.h: frame layer of the micromouse protocol (SPEC.md section 2), C99, no allocation.
 *
 * Decoder: fed one byte at a time (from the main loop, out of the UART receive ring); it keeps
 * at most MM_MAX_ENCODED bytes of a piece and COBS-decodes in place at the delimiter.
 * Encoder: header + payload -> CRC -> COBS between two 0x00 delimiters.
 */
#ifndef MM_FRAME_H
#define MM_FRAME_H

#include <stddef.h>
#include <stdint.h>

#include "micromouse_protocol.h"

/* What mm_decoder_push() says about the byte it was given. */
typedef enum {
    MM_DEC_MORE = 0,     /* nothing complete yet (or an empty piece between two delimiters) */
    MM_DEC_FRAME = 1,    /* a valid frame: mm_decoder_body() / mm_decoder_length() */
    MM_DEC_BAD = 2       /* a bad frame ended here (COBS, length, CRC or over-long) */
} mm_dec_result;

typedef struct {
    uint8_t buf[MM_MAX_ENCODED]; /* encoded piece, decoded in place at the delimiter */
    uint16_t fill;               /* bytes of the current piece */
    uint16_t body_len;           /* length of the decoded body after MM_DEC_FRAME */
    uint8_t overlong;            /* the piece passed MM_MAX_ENCODED: skip to the next 0x00 */
} mm_decoder;

void mm_decoder_reset(mm_decoder *d);
/* Feed one received byte. After MM_DEC_FRAME the body (header, payload, CRC) is valid until
 * the next call. */
mm_dec_result mm_decoder_push(mm_decoder *d, uint8_t byte);
static inline const uint8_t *mm_decoder_body(const mm_decoder *d) { return d->buf; }
static inline uint16_t mm_decoder_length(const mm_decoder *d) { return d->body_len; }

/* COBS-decode `n` bytes of `buf` in place; returns the decoded length or -1 when malformed
 * (a zero byte, or a code running past the end). */
int mm_cobs_decode_in_place(uint8_t *buf, size_t n);

/* Check a decoded body: LEN matches, CRC matches. Returns 1 when valid. */
int mm_body_valid(const uint8_t *body, size_t n);

/* Encode a frame onto `out` (room for MM_MAX_WIRE bytes): 00 COBS(header payload crc) 00.
 * Returns the bytes written, or 0 when `len` exceeds MM_MAX_PAYLOAD. */
size_t mm_encode_frame(uint8_t *out, uint8_t msg, uint8_t seq, uint8_t session,
                       const uint8_t *payload, size_t len);

/* Wire length of a frame with a payload of `len` bytes (both delimiters included). */
static inline size_t mm_wire_length(size_t len)
{
    size_t body = len + MM_FRAME_OVERHEAD;
    return body + (body / 254u) + 1u + 2u;
}

#endif /* MM_FRAME_H */
