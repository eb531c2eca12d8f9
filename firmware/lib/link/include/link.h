/**
 * @file link.h
 * @brief The host <-> firmware protocol: COBS framing with CRC-16, a streaming
 *        decoder, and the codec of every message (protocol version 1).
 *
 * The specification is firmware/lib/link/README.md. Every message layout is
 * described once, in link_schema.json; tools/gen_link.py generates from it
 * link_msgs.h (message types, enums, limits, payload structs, codec
 * prototypes, included below) and the fixed-layout codecs (src/link_msgs.inc),
 * as well as the Python messages and the README's field tables. This header
 * holds what is not a layout: frame sizes, the framing and the dispatch.
 *
 * The module is pure: no I/O, no heap, no globals. The caller owns every
 * buffer and the decoder state; sizes for static allocation are macros.
 *
 * Typical firmware use:
 *
 *     static uint8_t rx_buf[LINK_FRAME_MAX_RAW_LEN];
 *     static link_decoder_t dec;
 *     link_decoder_init(&dec, rx_buf, sizeof rx_buf);
 *     ...
 *     link_feed_result_t r = link_decoder_feed(&dec, bytes, n, &frame);
 *     if (r.rx == LINK_RX_FRAME) {
 *         ciqr_err_t err = link_msg_decode(frame.type, frame.payload, frame.payload_len, &msg);
 *         ...answer with link_msg_encode_frame(&reply, frame.seq, 0, tx, sizeof tx)
 *     }
 */
#ifndef LINK_H
#define LINK_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "ciqr_err.h"
#include "ciqr_robot.h"

/* ==== sizes ============================================================= */

/** Header: version u8, type u8, flags u8, seq u16. */
#define LINK_HEADER_LEN 5u
/** CRC-16/CCITT-FALSE trailer, little-endian. */
#define LINK_CRC_LEN 2u
/** Largest payload of any frame. */
#define LINK_MAX_PAYLOAD_LEN 512u
/** Smallest decoded frame: header and CRC around an empty payload. */
#define LINK_FRAME_MIN_RAW_LEN (LINK_HEADER_LEN + LINK_CRC_LEN)
/** Largest decoded frame (header + payload + CRC): size of a decoder buffer that accepts every frame. */
#define LINK_FRAME_MAX_RAW_LEN (LINK_HEADER_LEN + LINK_MAX_PAYLOAD_LEN + LINK_CRC_LEN)
/** Worst-case COBS output for @p n (>= 1) input bytes, delimiter not included. */
#define LINK_COBS_MAX_LEN(n) ((n) + 1u + (n) / 254u)
/** Largest frame on the wire: COBS of the largest raw frame plus the 0x00 delimiter (523). */
#define LINK_FRAME_MAX_ENCODED_LEN (LINK_COBS_MAX_LEN(LINK_FRAME_MAX_RAW_LEN) + 1u)
/**
 * Where the encoder builds the raw frame inside the output buffer before it
 * COBS-stuffs it in place: the worst-case COBS overhead of any frame (3).
 */
#define LINK_FRAME_STAGE_OFFSET 3u
/**
 * Offset of the payload inside an encode buffer. A caller may build a payload
 * at out + LINK_FRAME_PAYLOAD_OFFSET and pass that pointer to
 * link_frame_encode(): then nothing is copied.
 */
#define LINK_FRAME_PAYLOAD_OFFSET (LINK_FRAME_STAGE_OFFSET + LINK_HEADER_LEN)
/** Output buffer size that link_frame_encode() needs for a payload of @p n bytes. */
#define LINK_FRAME_BUF_LEN(n) (LINK_FRAME_PAYLOAD_OFFSET + (n) + LINK_CRC_LEN + 1u)

/** Frame flag: the receiver acknowledges this stream message (README 3.3). */
#define LINK_FLAG_ACK_REQ 0x01u

/** Length of an encoded message, or the error that prevented it. */
typedef struct {
    size_t len;     /**< bytes written (0 on error) */
    ciqr_err_t err; /**< CIQR_OK or the reason */
} link_result_t;

/* ==== messages: types, field enums, limits, payload structs, per-message codecs ==== */

/* Generated from link_schema.json (tools/gen_link.py): the one source of every layout. */
#include "link_msgs.h"

/* ==== framing =========================================================== */

/**
 * Encode one frame: header, @p payload, CRC, COBS, the 0x00 delimiter.
 *
 * @p payload may lie anywhere, including at out + LINK_FRAME_PAYLOAD_OFFSET
 * (the zero-copy case) or elsewhere inside @p out (it is moved, not copied).
 * The header carries LINK_PROTOCOL_VERSION.
 *
 * @return the wire length (<= LINK_FRAME_BUF_LEN(payload_len)). CIQR_ERR_ARG
 *         if @p out is NULL, @p payload is NULL with a non-zero length, or
 *         @p payload_len > LINK_MAX_PAYLOAD_LEN; CIQR_ERR_NO_SPACE if
 *         @p out_cap < LINK_FRAME_BUF_LEN(payload_len).
 */
link_result_t link_frame_encode(uint8_t type, uint16_t seq, uint8_t flags, const uint8_t *payload,
                                size_t payload_len, uint8_t *out, size_t out_cap);

/**
 * Frame a raw message whose header is already packed (@p raw_len bytes:
 * version, type, flags, seq, payload), taken as it is: CRC, COBS, 0x00. For
 * a relay that packs messages itself (the simulator's bridge); the header is
 * not checked.
 *
 * @return the wire length (<= LINK_FRAME_BUF_LEN(raw_len - LINK_HEADER_LEN)).
 *         CIQR_ERR_ARG if @p raw or @p out is NULL or @p raw_len is outside
 *         LINK_HEADER_LEN..LINK_HEADER_LEN + LINK_MAX_PAYLOAD_LEN;
 *         CIQR_ERR_NO_SPACE if @p out_cap is below that buffer size.
 */
link_result_t link_frame_encode_raw(const uint8_t *raw, size_t raw_len, uint8_t *out, size_t out_cap);

/** Decoder counters, one per outcome (README 2.1); 32-bit, wrapping. */
typedef struct {
    uint32_t frames;    /**< valid frames delivered */
    uint32_t oversize;  /**< longer than the decoder's limit */
    uint32_t cobs;      /**< delimiter inside a COBS block */
    uint32_t too_short; /**< fewer than LINK_FRAME_MIN_RAW_LEN bytes */
    uint32_t crc;       /**< CRC mismatch */
    uint32_t version;   /**< protocol version not LINK_PROTOCOL_VERSION */
} link_stats_t;

/** What one input byte completed. */
typedef enum {
    LINK_RX_NONE = 0,          /**< nothing yet */
    LINK_RX_FRAME = 1,         /**< a valid frame */
    LINK_RX_DROP_OVERSIZE = 2, /**< frame dropped, see link_stats_t */
    LINK_RX_DROP_COBS = 3,
    LINK_RX_DROP_SHORT = 4,
    LINK_RX_DROP_CRC = 5,
    LINK_RX_DROP_VERSION = 6
} link_rx_t;

/** A received frame. payload points into the decoder's buffer. */
typedef struct {
    uint8_t version;        /**< LINK_PROTOCOL_VERSION, or the peer's for INFO_REQ/INFO */
    uint8_t type;           /**< link_msg_type_t (not checked by the decoder) */
    uint8_t flags;          /**< LINK_FLAG_* */
    uint16_t seq;
    const uint8_t *payload; /**< valid until the next byte is fed */
    size_t payload_len;
} link_frame_t;

/** Streaming decoder state. Owned by the caller; members are private. */
typedef struct {
    uint8_t *buf;        /**< decoded bytes of the current frame */
    size_t limit;        /**< min(buffer size, LINK_FRAME_MAX_RAW_LEN) */
    size_t len;          /**< decoded bytes so far */
    uint8_t block_left;  /**< data bytes still due in the current COBS block */
    bool zero_pending;   /**< the current block ends in an implied 0x00 */
    bool in_frame;       /**< a byte other than 0x00 came since the last delimiter */
    bool discarding;     /**< oversize: skipping to the next delimiter */
    link_stats_t stats;
} link_decoder_t;

/** Bytes a feed call used, and what the last of them completed. */
typedef struct {
    size_t consumed; /**< bytes of input used; the rest still has to be fed */
    link_rx_t rx;    /**< LINK_RX_NONE when all input was used without completing a frame */
} link_feed_result_t;

/**
 * Start a decoder on the caller's buffer, counters at zero. A buffer of
 * LINK_FRAME_MAX_RAW_LEN bytes accepts every frame; a smaller one makes the
 * decoder drop longer frames as oversize (useful where RAM is short).
 *
 * @return CIQR_ERR_ARG if @p dec or @p buf is NULL or @p buf_len <
 *         LINK_FRAME_MIN_RAW_LEN, else CIQR_OK.
 */
ciqr_err_t link_decoder_init(link_decoder_t *dec, uint8_t *buf, size_t buf_len);

/**
 * Forget a partly received frame (for example after the port was reopened),
 * keeping the counters. The next byte starts a new frame. NULL: no effect.
 */
void link_decoder_reset(link_decoder_t *dec);

/**
 * Feed one byte. On LINK_RX_FRAME *@p frame is filled; on a drop the
 * matching counter has been incremented. NULL @p dec or @p frame: returns
 * LINK_RX_NONE and consumes nothing.
 */
link_rx_t link_decoder_push(link_decoder_t *dec, uint8_t byte, link_frame_t *frame);

/**
 * Feed up to @p len bytes, stopping right after the first byte that
 * completes a frame or a drop, so the caller can handle it before the buffer
 * is reused. Call again with the remaining bytes.
 *
 * @return bytes consumed and the outcome. NULL @p dec or @p frame, or NULL
 *         @p data with @p len > 0: {0, LINK_RX_NONE}.
 */
link_feed_result_t link_decoder_feed(link_decoder_t *dec, const uint8_t *data, size_t len,
                                     link_frame_t *frame);

/** The decoder's counters (all zero for NULL). */
link_stats_t link_decoder_stats(const link_decoder_t *dec);

/* ==== message codec ===================================================== */
/*
 * Every encoder validates like the matching decoder, so a sender never emits
 * a payload its peer rejects. Encoders write at most the payload length
 * given for the type into @p buf; on error @p buf may hold a partial write.
 * Decoders accept one payload length per type (QTABLE: 2 + len, EVENT:
 * 10..58; README 4) and leave *@p out unspecified on error (except INFO). Errors (README 5): CIQR_ERR_ARG
 * for NULL pointers, CIQR_ERR_NO_SPACE when @p cap is too small,
 * CIQR_ERR_FORMAT for a wrong length, reserved bits or a bad string,
 * CIQR_ERR_RANGE for an enum, mask or number outside its domain,
 * CIQR_ERR_TYPE for a value type that is not a type. The first offending
 * field in payload order decides. INFO is read as its four version-independent
 * bytes first: a protocol_version other than LINK_PROTOCOL_VERSION gives
 * CIQR_ERR_VERSION with only those four fields filled, whatever the length.
 */

/**
 * The answer type of a host -> firmware message: INFO for INFO_REQ, PARAM_DESC,
 * PARAM_VALUE and QTABLE for their requests, ACK for the other requests and
 * stream messages; 0 for every other type (the firmware answers those with
 * ACK(CIQR_ERR_UNKNOWN)).
 */
uint8_t link_response_type(uint8_t request_type);

/** True if @p type is a message type of this protocol version. */
bool link_type_known(uint8_t type);

/**
 * Encode @p msg (tagged by msg->type) as a payload into @p buf.
 * @return the payload length; CIQR_ERR_UNKNOWN for an unknown type, else as
 *         the per-type encoder (empty-payload types always give length 0).
 */
link_result_t link_msg_encode(const link_msg_t *msg, uint8_t *buf, size_t cap);

/**
 * Decode a payload of message type @p type into @p out (out->type = type).
 * @return CIQR_OK; CIQR_ERR_UNKNOWN for an unknown type; CIQR_ERR_FORMAT for a
 *         non-empty payload of an empty-payload type; else as the per-type decoder.
 */
ciqr_err_t link_msg_decode(uint8_t type, const uint8_t *payload, size_t len, link_msg_t *out);

/**
 * link_msg_decode() of the host -> firmware types (below 0x80) only; the
 * others give CIQR_ERR_UNKNOWN. What a firmware calls: it links none of the
 * decoders of the messages it sends (about 1.2 KB of flash).
 */
ciqr_err_t link_request_decode(uint8_t type, const uint8_t *payload, size_t len, link_msg_t *out);

/**
 * Encode @p msg and frame it in one step, the payload built directly inside
 * @p out (no intermediate buffer).
 * @return the wire length; errors of link_msg_encode() and link_frame_encode().
 *         LINK_FRAME_BUF_LEN(LINK_MAX_PAYLOAD_LEN) bytes always suffice.
 */
link_result_t link_msg_encode_frame(const link_msg_t *msg, uint16_t seq, uint8_t flags, uint8_t *out,
                                    size_t out_cap);

/* ==== units ============================================================= */

/**
 * Degrees to wire centi-degrees: rounded half away from zero, saturated to
 * +-32767 (+-327.67 deg); NaN gives LINK_CDEG_INVALID.
 */
int16_t link_cdeg_from_deg(float deg);

/** Wire centi-degrees to degrees; LINK_CDEG_INVALID gives NaN. */
float link_deg_from_cdeg(int16_t cdeg);

#endif /* LINK_H */
