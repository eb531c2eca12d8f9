/*
 * link_frames: batch framing of the bridge's stream frames (link_frames.h).
 */
#include "link_frames.h"

#include <stdbool.h>

/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, MSB first, no xor-out), a
 * nibble at a time: 16 entries, two lookups per byte. */
static const uint16_t crc_nibble[16] = {
    0x0000u, 0x1021u, 0x2042u, 0x3063u, 0x4084u, 0x50A5u, 0x60C6u, 0x70E7u,
    0x8108u, 0x9129u, 0xA14Au, 0xB16Bu, 0xC18Cu, 0xD1ADu, 0xE1CEu, 0xF1EFu,
};

static uint16_t crc16_ccitt(const uint8_t *data, size_t len)
{
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0u; i < len; i++) {
        crc = (uint16_t)((crc << 4) ^ crc_nibble[(crc >> 12) ^ (data[i] >> 4)]);
        crc = (uint16_t)((crc << 4) ^ crc_nibble[(crc >> 12) ^ (data[i] & 0x0Fu)]);
    }
    return crc;
}

/* The COBS encoder of one frame, writing into out (room already checked).
 * Canonical as the firmware and the Python codec write it: a block of 254
 * non-zero bytes at the very end is not followed by an empty block. */
typedef struct {
    uint8_t *out;
    size_t at;      /* next byte to write */
    size_t code_at; /* where the open block's code byte goes */
    uint8_t code;   /* 1 + bytes in the open block */
    bool open;
} cobs_t;

static void cobs_begin(cobs_t *c, uint8_t *out)
{
    c->out = out;
    c->code_at = 0u;
    c->at = 1u;
    c->code = 1u;
    c->open = true;
}

static void cobs_put(cobs_t *c, uint8_t byte)
{
    if (!c->open) { /* the last block was full: the next byte opens one */
        c->code_at = c->at++;
        c->code = 1u;
        c->open = true;
    }
    if (byte == 0u) {
        c->out[c->code_at] = c->code;
        c->code_at = c->at++;
        c->code = 1u;
        return;
    }
    c->out[c->at++] = byte;
    if (++c->code == 0xFFu) {
        c->out[c->code_at] = c->code;
        c->open = false;
    }
}

static size_t cobs_end(cobs_t *c)
{
    if (c->open) {
        c->out[c->code_at] = c->code;
    }
    return c->at;
}

size_t xlf_encode_records(const uint8_t *records, size_t len, uint8_t *out, size_t cap)
{
    if ((records == NULL && len > 0u) || (out == NULL && cap > 0u)) {
        return 0u;
    }
    size_t done = 0u;
    size_t i = 0u;
    while (i < len) {
        size_t n = records[i];
        if (n < XLF_HEADER_LEN || n > len - i - 1u) {
            return 0u;
        }
        const uint8_t *raw = records + i + 1u;
        if (XLF_ENCODED_MAX(n) > cap - done) {
            return 0u;
        }
        uint16_t crc = crc16_ccitt(raw, n);
        cobs_t c;
        cobs_begin(&c, out + done);
        for (size_t k = 0u; k < n; k++) {
            cobs_put(&c, raw[k]);
        }
        cobs_put(&c, (uint8_t)(crc & 0xFFu)); /* little-endian on the wire */
        cobs_put(&c, (uint8_t)(crc >> 8));
        done += cobs_end(&c);
        out[done++] = 0x00u;
        i += 1u + n;
    }
    return done;
}
