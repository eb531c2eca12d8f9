/*
 * link_frames: the host link's framing for the simulator's stream frames,
 * in C (sim/fil.py's bridge sends about 490 of them per simulated second).
 *
 * A frame on the wire is COBS(header | payload | CRC-16/CCITT-FALSE of
 * both) followed by 0x00 (firmware/lib/link/README.md). This encoder only
 * frames raw messages the bridge has already packed, in batches, with the
 * firmware's link_frame_encode_raw (one CRC-16 and one COBS in C); the
 * Python codec (host/ciqr_host/link/framing.py, encode_frame) is checked
 * against it and must give the same bytes
 * (tests/python/test_fil_core.py holds the two together).
 */
#ifndef LINK_FRAMES_H
#define LINK_FRAMES_H

#include <stddef.h>
#include <stdint.h>

/** Smallest raw message: version, type, flags, seq (the header). */
#define XLF_HEADER_LEN 5u
/** Largest raw message of a record (its length is one byte). */
#define XLF_RECORD_MAX_RAW 255u
/** Room one raw message of n bytes needs in the output: the frame is staged
 * there before it is stuffed in place (link.h's LINK_FRAME_BUF_LEN; at
 * least CRC, COBS and 0x00). The frame itself is shorter. */
#define XLF_ENCODED_MAX(n) ((n) + 6u)

/**
 * Frame a batch of records. Each record is one length byte n
 * (XLF_HEADER_LEN..XLF_RECORD_MAX_RAW) and n raw message bytes (header,
 * then payload); each becomes one frame in @p out, in order.
 *
 * Returns the bytes written, or 0 (nothing usable in @p out) when a record
 * is malformed (a length out of range, a record cut short) or the frames
 * do not fit in @p cap bytes. NULL with a non-zero length is malformed.
 */
size_t xlf_encode_records(const uint8_t *records, size_t len, uint8_t *out, size_t cap);

/*
 * The decoding side, for the host's end of a simulated link: the firmware's
 * own streaming decoder (link_decoder_t) behind the interface of
 * host/ciqr_host/link/framing.py's FrameDecoder, whose twin it is (same
 * outcomes, same counters), so the bridge's link client decodes the
 * firmware's output in C.
 */
/** One decoder (opaque; xlf_decoder_size() bytes, 8-byte aligned). */
typedef struct xlf_decoder xlf_decoder_t;
/** Room in xlf_decode()'s output for any one outcome: a frame's record. */
#define XLF_DECODED_MAX (8u + 512u)

size_t xlf_decoder_size(void);
/** Start a decoder that drops frames longer than min(@p max_frame_len, the
 * largest frame) as oversize. Returns 0, or -1 for NULL or a limit below
 * the shortest frame. */
int xlf_decoder_init(xlf_decoder_t *d, size_t max_frame_len);
/** Forget a partly received frame (the counters stay). */
void xlf_decoder_reset(xlf_decoder_t *d);
/**
 * Feed @p len bytes; write every outcome they complete to @p out, in order:
 * a frame as 1, version, type, flags, seq (2 bytes LE), payload length (2
 * bytes LE), payload; a drop as its link_rx_t code (2..6), one byte. Stops
 * early when less than XLF_DECODED_MAX bytes of @p out are left.
 * *@p consumed: the bytes used (the caller feeds the rest again). Returns
 * the bytes written to @p out.
 */
size_t xlf_decode(xlf_decoder_t *d, const uint8_t *data, size_t len, uint8_t *out, size_t cap, size_t *consumed);
/** The counters: frames, oversize, cobs, too_short, crc, version. */
void xlf_decoder_stats(const xlf_decoder_t *d, uint32_t out[6]);

#endif /* LINK_FRAMES_H */
