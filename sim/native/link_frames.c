/*
 * link_frames: batch framing of the bridge's stream frames (link_frames.h),
 * through the firmware's own framing (firmware/lib/link/src/link_frame.c:
 * its CRC-16 and its COBS), so the project has one of each in C.
 */
#include "link_frames.h"

#include <string.h>

#include "link.h"

_Static_assert(XLF_ENCODED_MAX(XLF_RECORD_MAX_RAW) == LINK_FRAME_BUF_LEN(XLF_RECORD_MAX_RAW - LINK_HEADER_LEN),
               "XLF_ENCODED_MAX is the room link_frame_encode_raw stages a frame in");
_Static_assert(XLF_HEADER_LEN == LINK_HEADER_LEN, "a record starts with the link header");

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
        const link_result_t r = link_frame_encode_raw(records + i + 1u, n, out + done, cap - done);
        if (r.err != CIQR_OK) {
            return 0u;
        }
        done += r.len;
        i += 1u + n;
    }
    return done;
}

struct xlf_decoder {
    link_decoder_t dec;
    uint8_t buf[LINK_FRAME_MAX_RAW_LEN];
};

_Static_assert(XLF_DECODED_MAX == 8u + LINK_MAX_PAYLOAD_LEN, "a frame's record: 8 bytes and the payload");

size_t xlf_decoder_size(void) { return sizeof(xlf_decoder_t); }

int xlf_decoder_init(xlf_decoder_t *d, size_t max_frame_len)
{
    if (d == NULL) {
        return -1;
    }
    size_t len = max_frame_len < sizeof d->buf ? max_frame_len : sizeof d->buf;
    return link_decoder_init(&d->dec, d->buf, len) == CIQR_OK ? 0 : -1;
}

void xlf_decoder_reset(xlf_decoder_t *d)
{
    if (d != NULL) {
        link_decoder_reset(&d->dec);
    }
}

size_t xlf_decode(xlf_decoder_t *d, const uint8_t *data, size_t len, uint8_t *out, size_t cap, size_t *consumed)
{
    size_t used = 0u, written = 0u;
    if (d != NULL && (data != NULL || len == 0u) && out != NULL) {
        while (used < len && cap - written >= XLF_DECODED_MAX) {
            link_frame_t frame;
            const link_feed_result_t r = link_decoder_feed(&d->dec, data + used, len - used, &frame);
            if (r.consumed == 0u) {
                break;
            }
            used += r.consumed;
            if (r.rx == LINK_RX_FRAME) {
                uint8_t *p = out + written;
                p[0] = (uint8_t)LINK_RX_FRAME;
                p[1] = frame.version;
                p[2] = frame.type;
                p[3] = frame.flags;
                p[4] = (uint8_t)frame.seq;
                p[5] = (uint8_t)(frame.seq >> 8);
                p[6] = (uint8_t)frame.payload_len;
                p[7] = (uint8_t)(frame.payload_len >> 8);
                memcpy(p + 8, frame.payload, frame.payload_len);
                written += 8u + frame.payload_len;
            } else if (r.rx != LINK_RX_NONE) {
                out[written++] = (uint8_t)r.rx;
            }
        }
    }
    if (consumed != NULL) {
        *consumed = used;
    }
    return written;
}

void xlf_decoder_stats(const xlf_decoder_t *d, uint32_t out[6])
{
    const link_stats_t s = link_decoder_stats(d != NULL ? &d->dec : NULL);
    out[0] = s.frames;
    out[1] = s.oversize;
    out[2] = s.cobs;
    out[3] = s.too_short;
    out[4] = s.crc;
    out[5] = s.version;
}
