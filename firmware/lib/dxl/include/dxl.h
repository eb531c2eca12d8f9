/**
 * @file dxl.h
 * @brief Dynamixel Protocol 2.0 master for the servo bus (ROBOTIS e-manual,
 *        "DYNAMIXEL Protocol 2.0"): packet encoders, the CRC-16, byte
 *        stuffing, an incremental parser, sync read/write transactions and
 *        the control tables of the servos the robot uses.
 *
 * Packet layout (both directions; status packets add the error byte):
 *
 *     FF FF FD 00 | ID | LEN_L LEN_H | INST | [ERR] | PARAM... | CRC_L CRC_H
 *
 * LEN counts INST, ERR, the parameters and the CRC, after byte stuffing: in
 * INST..PARAM every "FF FF FD" is followed by an extra FD on the wire. The
 * CRC covers everything from the header to the last (stuffed) parameter.
 *
 * Rules of the module:
 * - The caller owns every buffer and every state struct; nothing allocates.
 *   Size macros give the worst case, so buffers can be static arrays.
 * - Encoders return a dxl_encoded_t {len, err}; parsers and transactions
 *   return ciqr_err_t. Pure arithmetic returns its value and never fails.
 * - Values at the wire are int32_t/uint32_t ticks; degrees are float and
 *   appear only in dxl_deg_to_ticks()/dxl_ticks_to_deg().
 *
 * Hot path per control tick: dxl_encode_sync_write_values() for the goal
 * positions, then dxl_sync_read_restart() + dxl_sync_read_feed() +
 * dxl_sync_read_finish() for the feedback.
 */
#ifndef DXL_H
#define DXL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "ciqr_err.h"

/* ---- compile-time options (override with -D) ----------------------------- */

/** Servos one sync read transaction can address (at most 32: the answer masks are uint32_t). */
#ifndef DXL_SYNC_IDS_MAX
#define DXL_SYNC_IDS_MAX 16
#endif

/** Bytes one sync read transaction can read from each servo. */
#ifndef DXL_SYNC_DATA_MAX
#define DXL_SYNC_DATA_MAX 32
#endif

#if DXL_SYNC_IDS_MAX < 1 || DXL_SYNC_IDS_MAX > 32
#error "DXL_SYNC_IDS_MAX must be 1..32"
#endif
#if DXL_SYNC_DATA_MAX < 1 || DXL_SYNC_DATA_MAX > 255
#error "DXL_SYNC_DATA_MAX must be 1..255"
#endif

/* ---- protocol constants --------------------------------------------------- */

#define DXL_BROADCAST_ID 0xFEu /**< every servo executes; only ping/sync read/bulk read answer */
#define DXL_ID_MAX 0xFCu       /**< highest unicast ID (0xFD and 0xFF are never IDs) */
#define DXL_HEADER_SIZE 7u     /**< FF FF FD 00 ID LEN_L LEN_H */
#define DXL_CRC_SIZE 2u
#define DXL_CRC_INIT 0u        /**< initial value of dxl_crc16() */

/** Instruction byte (e-manual, Protocol 2.0, "Instruction"). */
typedef enum {
    DXL_INST_PING = 0x01,
    DXL_INST_READ = 0x02,
    DXL_INST_WRITE = 0x03,
    DXL_INST_REG_WRITE = 0x04,
    DXL_INST_ACTION = 0x05,
    DXL_INST_FACTORY_RESET = 0x06,
    DXL_INST_REBOOT = 0x08,
    DXL_INST_CLEAR = 0x10,
    DXL_INST_CONTROL_TABLE_BACKUP = 0x20,
    DXL_INST_STATUS = 0x55, /**< the instruction byte of every status packet */
    DXL_INST_SYNC_READ = 0x82,
    DXL_INST_SYNC_WRITE = 0x83,
    DXL_INST_FAST_SYNC_READ = 0x8A,
    DXL_INST_BULK_READ = 0x92,
    DXL_INST_BULK_WRITE = 0x93,
    DXL_INST_FAST_BULK_READ = 0x9A
} dxl_inst_t;

/** Options of the Factory Reset instruction (its only parameter). */
#define DXL_RESET_ALL 0xFFu
#define DXL_RESET_EXCEPT_ID 0x01u
#define DXL_RESET_EXCEPT_ID_BAUD 0x02u

/* Status packet error byte: bit 7 = hardware alert (read the servo's Hardware
 * Error Status register), bits 6..0 = what went wrong with the instruction. */
#define DXL_ERROR_ALERT 0x80u
#define DXL_ERROR_NUMBER_MASK 0x7Fu
#define DXL_ERROR_NUMBER(error_byte) ((uint8_t)((error_byte) & DXL_ERROR_NUMBER_MASK))
#define DXL_ERROR_IS_ALERT(error_byte) (((error_byte) & DXL_ERROR_ALERT) != 0u)

/** Error number (low 7 bits of the status error byte). */
typedef enum {
    DXL_ERRNUM_NONE = 0,
    DXL_ERRNUM_RESULT_FAIL = 1, /**< failed to process the instruction */
    DXL_ERRNUM_INSTRUCTION = 2, /**< undefined instruction, or Action without Reg Write */
    DXL_ERRNUM_CRC = 3,         /**< the servo received our packet with a bad CRC */
    DXL_ERRNUM_DATA_RANGE = 4,  /**< value outside the item's min/max */
    DXL_ERRNUM_DATA_LENGTH = 5, /**< wrote fewer bytes than the item holds */
    DXL_ERRNUM_DATA_LIMIT = 6,  /**< value outside the configured limit */
    DXL_ERRNUM_ACCESS = 7       /**< read-only/undefined address, or EEPROM while torque is on */
} dxl_errnum_t;

/* ---- worst-case sizes ------------------------------------------------------- */

/** Worst case of @p n bytes after stuffing: at most one FD per 3 bytes ("FF FF FD"). */
#define DXL_STUFFED_SIZE_MAX(n) ((size_t)(n) + (size_t)(n) / 3u)
/** Worst-case wire size of an instruction packet with @p param_len parameter bytes. */
#define DXL_INSTRUCTION_SIZE_MAX(param_len) \
    (DXL_HEADER_SIZE + DXL_STUFFED_SIZE_MAX(1u + (size_t)(param_len)) + DXL_CRC_SIZE)
/** Worst-case wire size of a status packet with @p param_len parameter bytes. */
#define DXL_STATUS_SIZE_MAX(param_len) \
    (DXL_HEADER_SIZE + DXL_STUFFED_SIZE_MAX(2u + (size_t)(param_len)) + DXL_CRC_SIZE)

#define DXL_PING_SIZE 10u /**< ping, action, reboot: no parameters, never stuffed */
#define DXL_READ_SIZE_MAX DXL_INSTRUCTION_SIZE_MAX(4u)
#define DXL_WRITE_SIZE_MAX(data_len) DXL_INSTRUCTION_SIZE_MAX(2u + (size_t)(data_len))
#define DXL_FACTORY_RESET_SIZE_MAX DXL_INSTRUCTION_SIZE_MAX(1u)
#define DXL_SYNC_READ_SIZE_MAX(n_ids) DXL_INSTRUCTION_SIZE_MAX(4u + (size_t)(n_ids))
#define DXL_SYNC_WRITE_SIZE_MAX(n_ids, data_len) \
    DXL_INSTRUCTION_SIZE_MAX(4u + (size_t)(n_ids) * (1u + (size_t)(data_len)))
#define DXL_BULK_READ_SIZE_MAX(n_entries) DXL_INSTRUCTION_SIZE_MAX(5u * (size_t)(n_entries))
/**
 * Parser buffer that holds any packet (instruction or status) with up to
 * @p param_len parameter bytes before stuffing.
 */
#define DXL_RX_BUFFER_SIZE(param_len) DXL_STATUS_SIZE_MAX(param_len)

/* ---- CRC -------------------------------------------------------------------- */

/**
 * The e-manual's CRC-16 (update_crc: polynomial 0x8005, MSB first, no
 * reflection, no final xor; the catalogue's CRC-16/UMTS, check value 0xFEE8
 * for "123456789"). Start with DXL_CRC_INIT; feed the previous result to
 * continue. NULL @p data or @p len 0 returns @p crc unchanged.
 */
uint16_t dxl_crc16(uint16_t crc, const uint8_t *data, size_t len);

/* ---- encoders (master and servo side) ------------------------------------------ */

/** What an encoder produced: @p len bytes in the caller's buffer when err is CIQR_OK, else len 0. */
typedef struct {
    size_t len;
    ciqr_err_t err;
} dxl_encoded_t;

/**
 * Any instruction packet: header, @p id, @p instruction, @p params (stuffed),
 * length and CRC into @p dst. Errors: CIQR_ERR_ARG for NULL @p dst, NULL
 * @p params with @p param_len > 0, an ID that is neither 0..252 nor 254, or
 * instruction 0x55 (use dxl_encode_status); CIQR_ERR_NO_SPACE when @p dst_cap
 * is too small (DXL_INSTRUCTION_SIZE_MAX(param_len) always suffices);
 * CIQR_ERR_RANGE when the packet would exceed the 16-bit length field.
 */
dxl_encoded_t dxl_encode_instruction(uint8_t *dst, size_t dst_cap, uint8_t id, uint8_t instruction,
                                     const uint8_t *params, size_t param_len);

/** Ping @p id (0..252, or 254 to ping every servo). DXL_PING_SIZE bytes. Errors as dxl_encode_instruction(). */
dxl_encoded_t dxl_encode_ping(uint8_t *dst, size_t dst_cap, uint8_t id);

/**
 * Read @p length bytes from control-table @p address of servo @p id.
 * CIQR_ERR_ARG for the broadcast ID (Read is never answered to broadcast),
 * @p length 0, or an address range past 0xFFFF; otherwise as dxl_encode_instruction().
 */
dxl_encoded_t dxl_encode_read(uint8_t *dst, size_t dst_cap, uint8_t id, uint16_t address, uint16_t length);

/**
 * Write @p data_len bytes of @p data at @p address of servo @p id (or all
 * servos with the broadcast ID, which do not answer). CIQR_ERR_ARG for NULL
 * @p data, @p data_len 0 or a range past 0xFFFF; otherwise as dxl_encode_instruction().
 */
dxl_encoded_t dxl_encode_write(uint8_t *dst, size_t dst_cap, uint8_t id, uint16_t address,
                               const uint8_t *data, size_t data_len);

/** As dxl_encode_write() but Reg Write: the servo holds the write until an Action. */
dxl_encoded_t dxl_encode_reg_write(uint8_t *dst, size_t dst_cap, uint8_t id, uint16_t address,
                                   const uint8_t *data, size_t data_len);

/** Action: run the registered Reg Write(s) of @p id (254: all at once). Errors as dxl_encode_instruction(). */
dxl_encoded_t dxl_encode_action(uint8_t *dst, size_t dst_cap, uint8_t id);

/** Reboot servo @p id (clears a hardware-error shutdown). Errors as dxl_encode_instruction(). */
dxl_encoded_t dxl_encode_reboot(uint8_t *dst, size_t dst_cap, uint8_t id);

/**
 * Factory reset servo @p id with @p option (DXL_RESET_ALL, _EXCEPT_ID,
 * _EXCEPT_ID_BAUD). CIQR_ERR_ARG for any other option and for broadcast with
 * DXL_RESET_ALL: that would give every servo on the bus ID 1 (servos from
 * firmware 42 refuse it; older ones do not).
 */
dxl_encoded_t dxl_encode_factory_reset(uint8_t *dst, size_t dst_cap, uint8_t id, uint8_t option);

/**
 * Sync read: every servo in @p ids (in this order) answers with @p length
 * bytes from @p address. CIQR_ERR_ARG for NULL @p ids, @p n_ids 0, an ID
 * outside 0..252, a repeated ID, @p length 0 or a range past 0xFFFF.
 */
dxl_encoded_t dxl_encode_sync_read(uint8_t *dst, size_t dst_cap, uint16_t address, uint16_t length,
                                   const uint8_t *ids, size_t n_ids);

/**
 * Sync write: servo ids[i] gets the @p length bytes at data + i * length,
 * written at @p address (no servo answers). CIQR_ERR_ARG as
 * dxl_encode_sync_read() and for NULL @p data.
 */
dxl_encoded_t dxl_encode_sync_write(uint8_t *dst, size_t dst_cap, uint16_t address, uint16_t length,
                                    const uint8_t *ids, size_t n_ids, const uint8_t *data);

/**
 * Sync write of one integer per servo (the per-tick goal positions): values[i]
 * little-endian in @p size bytes (1, 2 or 4) to ids[i] at @p address.
 * CIQR_ERR_RANGE when a value does not fit @p size bytes as either a signed or
 * an unsigned integer (the packet is not built: a wrapped goal would move the
 * joint somewhere else); CIQR_ERR_ARG as dxl_encode_sync_write() and for a bad @p size.
 */
dxl_encoded_t dxl_encode_sync_write_values(uint8_t *dst, size_t dst_cap, uint16_t address, uint8_t size,
                                           const uint8_t *ids, const int32_t *values, size_t n_ids);

/**
 * The per-tick goal write in two steps, for a list of servos that stays put
 * from tick to tick. dxl_encode_sync_write_head() lays out, once, what
 * dxl_encode_sync_write_values() builds for these arguments with every value
 * 0 (its errors; .len the packet's length, no stuffing in it). Then each tick
 * dxl_encode_sync_write_fill() stores @p values (@p n of @p size bytes, as
 * given to the head) into that layout and seals it: @p dst then holds, byte
 * for byte, what dxl_encode_sync_write_values() gives for the same values,
 * without laying out the header and the IDs again. @p dst must hold what the
 * head (or the last fill, whatever it returned) left there, @p len the head's
 * length; after an error it holds no packet, but its layout stays.
 * CIQR_ERR_RANGE as dxl_encode_sync_write_values(); CIQR_ERR_FORMAT when these
 * values need byte stuffing (rare: build the packet with
 * dxl_encode_sync_write_values() instead); CIQR_ERR_ARG for NULL pointers, a
 * bad @p size or a @p len that is not the head's for @p n and @p size.
 */
dxl_encoded_t dxl_encode_sync_write_head(uint8_t *dst, size_t dst_cap, uint16_t address, uint8_t size,
                                         const uint8_t *ids, size_t n_ids);
dxl_encoded_t dxl_encode_sync_write_fill(uint8_t *dst, size_t len, uint8_t size, const int32_t *values, size_t n);

/** One servo's part of a bulk read. */
typedef struct {
    uint8_t id;
    uint16_t address;
    uint16_t length;
} dxl_bulk_read_entry_t;

/**
 * Bulk read: each entry's servo answers with its own address and length, in
 * entry order. CIQR_ERR_ARG for NULL @p entries, @p n_entries 0, a bad or
 * repeated ID, a length 0 or a range past 0xFFFF.
 */
dxl_encoded_t dxl_encode_bulk_read(uint8_t *dst, size_t dst_cap, const dxl_bulk_read_entry_t *entries,
                                   size_t n_entries);

/**
 * Status packet, as a servo (or the servo emulator) sends it: @p id (0..252),
 * the @p error byte and @p params. Errors as dxl_encode_instruction(), with
 * DXL_STATUS_SIZE_MAX(param_len) as the size that always suffices.
 */
dxl_encoded_t dxl_encode_status(uint8_t *dst, size_t dst_cap, uint8_t id, uint8_t error,
                                const uint8_t *params, size_t param_len);

/* ---- incremental parser ------------------------------------------------------ */

/* Which valid packets dxl_parser_feed() returns (others are counted in stats.skipped). */
#define DXL_ACCEPT_STATUS 0x01u
#define DXL_ACCEPT_INSTRUCTION 0x02u
/**
 * Without this bit a packet whose CRC matches but which carries an "FF FF FD"
 * without its stuffing FD is rejected (stats.stuffing_errors), as the
 * e-manual requires. With it such a pattern is taken as plain data (still
 * counted). A servo emulator serving ROBOTIS's Python dynamixel-sdk needs it:
 * 4.1.0's txPacket() drops the result of its own addStuffing() and sends
 * packets unstuffed.
 */
#define DXL_ACCEPT_UNSTUFFED 0x04u

/** Parser settings (copy dxl_parser_settings_default and change what differs). */
typedef struct {
    uint8_t accept; /**< DXL_ACCEPT_* mask; a master that hears its own echo may keep only STATUS */
} dxl_parser_settings_t;

/** Accepts status and instruction packets, requires correct stuffing. */
extern const dxl_parser_settings_t dxl_parser_settings_default;

/**
 * Counters since dxl_parser_init(). Every byte fed ends up in exactly one of:
 * a returned or skipped packet, dropped_bytes, or dxl_parser_pending().
 */
typedef struct {
    uint32_t rx_bytes;        /**< bytes fed */
    uint32_t packets;         /**< valid packets returned */
    uint32_t skipped;         /**< valid packets not returned (settings.accept) */
    uint32_t dropped_bytes;   /**< bytes that were not part of a valid packet */
    uint32_t crc_errors;      /**< complete candidates whose CRC did not match */
    uint32_t format_errors;   /**< header found but reserved, ID, length or instruction invalid */
    uint32_t stuffing_errors; /**< CRC matched, an "FF FF FD" lacked its FD (rejected unless DXL_ACCEPT_UNSTUFFED) */
    uint32_t overflows;       /**< length field larger than the parser's buffer (or than 64 KiB) */
    uint32_t truncated;       /**< candidates cut short, discarded by dxl_parser_flush() */
} dxl_parser_stats_t;

/** Parser state, owned by the caller; members are private except through the functions below. */
typedef struct {
    dxl_parser_settings_t settings;
    dxl_parser_stats_t stats;
    uint8_t *buf;   /* raw bytes of the candidate packet, from its header on */
    size_t cap;     /* size of buf */
    size_t len;     /* bytes held in buf */
    size_t need;    /* wire size of the candidate once its length field is in, else 0 */
    size_t checked; /* leading bytes of buf already validated */
    size_t release; /* size of the packet last returned; dropped from buf on the next call */
} dxl_parser_t;

/**
 * A decoded packet. params points into the parser's buffer, or (a packet that
 * came whole in one dxl_parser_feed() and needed no destuffing) into the
 * bytes that call was given: valid until the next parser call, and while
 * those bytes are unchanged.
 */
typedef struct {
    const uint8_t *params; /**< parameters, stuffing removed (status: after the error byte) */
    uint16_t param_len;
    uint16_t wire_len;   /**< bytes the packet took on the wire, header to CRC */
    uint8_t id;
    uint8_t instruction; /**< DXL_INST_STATUS for a status packet */
    uint8_t error;       /**< status packets: the error byte; 0 for instruction packets */
} dxl_packet_t;

/**
 * Start a parser on the caller's buffer @p buf of @p cap bytes: the largest
 * packet it can hold (at most 64 KiB are used); DXL_RX_BUFFER_SIZE(params)
 * sizes it. Size it for the largest packet expected, not more: a false header
 * in noise holds back the packets behind it until as many bytes as it
 * announces (at most @p cap) have arrived, or until dxl_parser_flush().
 * @p settings NULL means dxl_parser_settings_default. CIQR_ERR_ARG for NULL
 * @p p or @p buf, or @p cap below the smallest status packet (11 bytes).
 */
ciqr_err_t dxl_parser_init(dxl_parser_t *p, const dxl_parser_settings_t *settings, uint8_t *buf, size_t cap);

/** Forget buffered bytes (counted as dropped), keep settings and counters. NULL @p p is ignored. */
void dxl_parser_reset(dxl_parser_t *p);

/**
 * Feed @p len bytes (any split: a byte, a chunk, several packets). Returns
 * CIQR_OK as soon as a packet is complete: *out holds it and *consumed tells
 * how many of the @p len bytes were used, so call again with the rest (a
 * call with no bytes may still return packets recovered from the buffer).
 * Returns CIQR_ERR_TRUNCATED when all bytes are consumed and no packet is
 * complete yet. Garbage, bad CRC, bad length and bad stuffing are dropped and
 * the bytes after the false start are searched again, so a valid packet that
 * began inside a corrupted one is still found. CIQR_ERR_ARG for NULL @p p,
 * @p consumed or @p out, or NULL @p data with @p len > 0.
 */
ciqr_err_t dxl_parser_feed(dxl_parser_t *p, const uint8_t *data, size_t len, size_t *consumed,
                           dxl_packet_t *out);

/**
 * The line went quiet (transaction timeout): what is buffered will never be
 * completed. Returns CIQR_OK with a packet found in the buffered bytes (call
 * again), then CIQR_ERR_EMPTY once the buffer is empty; discarded partial
 * packets are counted in stats.truncated and dropped_bytes. CIQR_ERR_ARG for NULL.
 */
ciqr_err_t dxl_parser_flush(dxl_parser_t *p, dxl_packet_t *out);

/** Bytes held waiting for the rest of a packet (0 for NULL). */
size_t dxl_parser_pending(const dxl_parser_t *p);

/** Copy of the counters (all zero for NULL). */
dxl_parser_stats_t dxl_parser_get_stats(const dxl_parser_t *p);

/* ---- sync read transaction ------------------------------------------------------ */

/**
 * One sync read of the same @p length bytes at @p address from up to
 * DXL_SYNC_IDS_MAX servos, and what came back. Owned by the caller; set up
 * once with dxl_sync_read_init(), then per tick: dxl_sync_read_encode() (or
 * keep the encoded bytes), dxl_sync_read_restart(), dxl_sync_read_feed() with
 * what the bus returned, dxl_sync_read_finish(). Bit i of the masks stands
 * for ids[i].
 */
typedef struct {
    uint16_t address;
    uint16_t length;
    uint8_t n_ids;
    uint8_t next;       /* index of the answer expected next (servos answer in request order) */
    uint16_t unexpected; /* status packets from servos not in the request, since restart */
    uint32_t answered;  /* a status packet arrived */
    uint32_t valid;     /* ... without an error number and with the requested length */
    uint32_t alerts;    /* ... with the hardware alert bit set */
    uint8_t ids[DXL_SYNC_IDS_MAX];
    uint8_t error[DXL_SYNC_IDS_MAX];
    uint8_t data[DXL_SYNC_IDS_MAX][DXL_SYNC_DATA_MAX];
} dxl_sync_read_t;

/**
 * Set up a sync read of @p length bytes at @p address from @p ids. CIQR_ERR_ARG
 * for NULL pointers, @p n_ids 0, a bad or repeated ID, @p length 0 or a range
 * past 0xFFFF; CIQR_ERR_RANGE for more than DXL_SYNC_IDS_MAX servos or more
 * than DXL_SYNC_DATA_MAX bytes.
 */
ciqr_err_t dxl_sync_read_init(dxl_sync_read_t *sr, uint16_t address, uint16_t length, const uint8_t *ids,
                              size_t n_ids);

/** The instruction packet of @p sr (DXL_SYNC_READ_SIZE_MAX(n_ids) bytes suffice). CIQR_ERR_ARG for NULL. */
dxl_encoded_t dxl_sync_read_encode(const dxl_sync_read_t *sr, uint8_t *dst, size_t dst_cap);

/** Bytes of the instruction packet of a sync read of @p n_ids servos that needs no stuffing. */
#define DXL_SYNC_READ_SIZE_PLAIN(n_ids) (DXL_HEADER_SIZE + 5u + (size_t)(n_ids) + DXL_CRC_SIZE)

/**
 * dxl_sync_read_encode() of a request encoded before: @p crc is the CRC (the
 * last two bytes, little-endian) of an earlier dxl_sync_read_encode() of the
 * same IDs, address and length that came out plain
 * (DXL_SYNC_READ_SIZE_PLAIN(n_ids) bytes). The same bytes, without computing
 * the CRC again: for a poller that asks a few requests in turn and keeps
 * their CRCs. A wrong @p crc gives a packet the servos drop. CIQR_ERR_ARG for
 * NULL, CIQR_ERR_NO_SPACE when @p dst_cap is short.
 */
dxl_encoded_t dxl_sync_read_encode_known(const dxl_sync_read_t *sr, uint8_t *dst, size_t dst_cap, uint16_t crc);

/** Forget the previous answers before the next transaction. NULL is ignored. */
void dxl_sync_read_restart(dxl_sync_read_t *sr);

/**
 * The request of @p sr turned round by one (its first ID asked last, the
 * others one place earlier), the previous answers forgotten: what
 * dxl_sync_read_init() of that list does, without checking the IDs again
 * (a turn keeps them unique). For a poll order that rotates. NULL is ignored.
 */
void dxl_sync_read_rotate(dxl_sync_read_t *sr);

/**
 * Take one parsed packet. CIQR_OK: stored. CIQR_ERR_TYPE: not a status packet
 * (our own echo on the half-duplex line), ignored. CIQR_ERR_NOT_FOUND: from a
 * servo not in the request, ignored. CIQR_ERR_DEVICE: the servo answered with
 * an error number (recorded, no data). CIQR_ERR_FORMAT: the answer's length is
 * not the requested one (recorded, no data). CIQR_ERR_ARG for NULL.
 */
ciqr_err_t dxl_sync_read_accept(dxl_sync_read_t *sr, const dxl_packet_t *pkt);

/**
 * Run @p len received bytes through parser @p p and take every packet.
 * Returns CIQR_OK (bad packets and bad answers are counted, not returned) or
 * CIQR_ERR_ARG for NULL pointers.
 */
ciqr_err_t dxl_sync_read_feed(dxl_sync_read_t *sr, dxl_parser_t *p, const uint8_t *data, size_t len);

/**
 * End the transaction (the bus timed out or every answer is in): flush @p p
 * into @p sr. Returns CIQR_OK when every servo answered with data,
 * CIQR_ERR_TIMEOUT when some did not answer (dxl_sync_read_missing()),
 * CIQR_ERR_DEVICE when all answered but some with an error or a bad length,
 * CIQR_ERR_ARG for NULL.
 */
ciqr_err_t dxl_sync_read_finish(dxl_sync_read_t *sr, dxl_parser_t *p);

/** Mask of requested servos without usable data (no answer, error or bad length); 0 for NULL. */
uint32_t dxl_sync_read_missing(const dxl_sync_read_t *sr);

/** Mask of servos whose answer carried the hardware alert bit; 0 for NULL. */
uint32_t dxl_sync_read_alerts(const dxl_sync_read_t *sr);

/**
 * Write the IDs without usable data into @p ids_out (request order, at most
 * @p cap) and return how many there are (may exceed @p cap); 0 for NULL @p sr.
 */
size_t dxl_sync_read_missing_ids(const dxl_sync_read_t *sr, uint8_t *ids_out, size_t cap);

/**
 * The status error byte servo @p id answered with (bit 7 alert, low bits the
 * error number). CIQR_ERR_NOT_FOUND when @p id was not requested or did not
 * answer; CIQR_ERR_ARG for NULL.
 */
ciqr_err_t dxl_sync_read_error(const dxl_sync_read_t *sr, uint8_t id, uint8_t *error);

/**
 * The answer of servo @p id: *data points at its @p length bytes (first byte =
 * the request's address). CIQR_ERR_NOT_FOUND when @p id was not requested or
 * gave no usable data; CIQR_ERR_ARG for NULL.
 */
ciqr_err_t dxl_sync_read_data(const dxl_sync_read_t *sr, uint8_t id, const uint8_t **data);

/*
 * The same two answers by request index @p k (the servo ids[k]), for the
 * per-tick loop over a finished sync read: O(1), no ID search and no checks
 * (@p sr not NULL, @p k < n_ids). The error byte is meaningful only when
 * dxl_sync_read_answered_at() is true; the data pointer is NULL when the
 * servo gave no usable data.
 */
static inline bool dxl_sync_read_answered_at(const dxl_sync_read_t *sr, size_t k)
{
    return ((sr->answered >> k) & 1u) != 0u;
}

static inline const uint8_t *dxl_sync_read_data_at(const dxl_sync_read_t *sr, size_t k)
{
    return ((sr->valid >> k) & 1u) != 0u ? sr->data[k] : NULL;
}

/* ---- servo models ---------------------------------------------------------------- */

/** Control-table items the firmware uses; each model maps them to its own addresses. */
typedef enum {
    DXL_ITEM_MODEL_NUMBER = 0,
    DXL_ITEM_FIRMWARE_VERSION,
    DXL_ITEM_ID,
    DXL_ITEM_BAUD_RATE,
    DXL_ITEM_RETURN_DELAY_TIME,
    DXL_ITEM_OPERATING_MODE,     /**< XL-320: Control Mode (1 wheel, 2 joint) */
    DXL_ITEM_TEMPERATURE_LIMIT,
    DXL_ITEM_MIN_VOLTAGE_LIMIT,
    DXL_ITEM_MAX_VOLTAGE_LIMIT,
    DXL_ITEM_MIN_POSITION_LIMIT, /**< XL-320: CW Angle Limit */
    DXL_ITEM_MAX_POSITION_LIMIT, /**< XL-320: CCW Angle Limit */
    DXL_ITEM_STATUS_RETURN_LEVEL,
    DXL_ITEM_SHUTDOWN,
    DXL_ITEM_TORQUE_ENABLE,
    DXL_ITEM_LED,
    DXL_ITEM_GOAL_POSITION,
    DXL_ITEM_GOAL_VELOCITY,      /**< XL-320: Moving Speed */
    DXL_ITEM_PRESENT_POSITION,
    DXL_ITEM_PRESENT_VELOCITY,   /**< XL-320: Present Speed */
    DXL_ITEM_PRESENT_LOAD,       /**< absent on XM430 (it reports current) */
    DXL_ITEM_PRESENT_CURRENT,    /**< XM430 only */
    DXL_ITEM_PRESENT_VOLTAGE,    /**< X: Present Input Voltage */
    DXL_ITEM_PRESENT_TEMPERATURE,
    DXL_ITEM_REGISTERED_INSTRUCTION,
    DXL_ITEM_MOVING,
    DXL_ITEM_HARDWARE_ERROR_STATUS,
    DXL_ITEM_COUNT
} dxl_item_id_t;

/** How an item's bytes (little-endian) encode an integer. */
typedef enum {
    DXL_FORMAT_UNSIGNED = 0,
    DXL_FORMAT_SIGNED = 1,       /**< two's complement over the item's size */
    DXL_FORMAT_SIGN_BIT10 = 2    /**< XL-320 speed/load: bits 0..9 magnitude, bit 10 set = CW (negative) */
} dxl_format_t;

/** Where an item lives in a model's control table. size 0: the model lacks it. */
typedef struct {
    uint16_t address;
    uint8_t size;   /**< bytes: 1, 2 or 4 */
    uint8_t format; /**< dxl_format_t */
} dxl_item_t;

/* Hardware Error Status bits, normalised over the models (dxl_hw_error_decode). */
#define DXL_HW_INPUT_VOLTAGE (1u << 0)
#define DXL_HW_OVERHEATING (1u << 1)
#define DXL_HW_MOTOR_ENCODER (1u << 2)    /**< X series only */
#define DXL_HW_ELECTRICAL_SHOCK (1u << 3) /**< X series only */
#define DXL_HW_OVERLOAD (1u << 4)
#define DXL_HW_UNKNOWN (1u << 7)          /**< a bit the model does not define */

/** A servo model: const data from the ROBOTIS e-manual. */
typedef struct {
    uint16_t model_number;
    const char *name;
    dxl_item_t items[DXL_ITEM_COUNT];
    int32_t position_min_ticks;    /**< position (joint) mode range of Goal Position */
    int32_t position_max_ticks;
    int32_t position_center_ticks; /**< the tick of 0 degrees */
    float ticks_per_deg;
    float velocity_rpm_per_lsb;    /**< Goal/Present Velocity unit */
    float load_percent_per_lsb;    /**< Present Load unit, 0 when absent */
    float current_ma_per_lsb;      /**< Present Current unit, 0 when absent */
    float voltage_v_per_lsb;       /**< Present Voltage unit */
    uint16_t return_delay_us_per_lsb;
    /* raw Hardware Error Status bit of each DXL_HW_* condition, 0 when the model has none */
    uint8_t hw_input_voltage;
    uint8_t hw_overheating;
    uint8_t hw_motor_encoder;
    uint8_t hw_electrical_shock;
    uint8_t hw_overload;
    uint8_t n_baud_rates;
    uint32_t baud_rates_bps[8];    /**< Baud Rate register value -> bit/s */
} dxl_model_t;

#define DXL_MODEL_NUMBER_XL320 350u
#define DXL_MODEL_NUMBER_XL430_W250 1060u
#define DXL_MODEL_NUMBER_XM430_W350 1020u

extern const dxl_model_t dxl_model_xl320;
/**
 * The XL-320's degrees a tick, 300/1024 = 75/256, exact in binary: for every
 * 16-bit reading t, (float)(t - 512) * DXL_XL320_DEG_PER_TICK is the same
 * float as dxl_ticks_to_deg(&dxl_model_xl320, t)'s quotient (the tests check
 * all 65,536), and a multiply costs far less than a divide in soft float.
 */
#define DXL_XL320_DEG_PER_TICK (300.0f / 1024.0f)
extern const dxl_model_t dxl_model_xl430_w250;
extern const dxl_model_t dxl_model_xm430_w350;

/** The model with @p model_number (as a ping returns it), or NULL if this module does not know it. */
const dxl_model_t *dxl_model_find(uint16_t model_number);

/** Item @p item of model @p m, or NULL when the model lacks it (or for NULL @p m / bad @p item). */
const dxl_item_t *dxl_model_item(const dxl_model_t *m, dxl_item_id_t item);

/**
 * Joint angle @p deg (0 = centre tick, positive = increasing ticks) to a goal
 * in ticks, rounded to nearest and clamped to the model's position range.
 * NaN gives the centre tick; NULL @p m gives 0.
 */
int32_t dxl_deg_to_ticks(const dxl_model_t *m, float deg);

/** dxl_deg_to_ticks() of the @p n angles @p deg into @p ticks (the per-tick goals, in one call). */
void dxl_degs_to_ticks(const dxl_model_t *m, const float *deg, int32_t *ticks, size_t n);

/**
 * Ticks read from the servo to degrees from the centre. Not clamped: a
 * reading outside the range (multi-turn, a fault) is reported as it is.
 * NULL @p m gives 0.
 */
float dxl_ticks_to_deg(const dxl_model_t *m, int32_t ticks);

/** @p ticks clamped to the model's position range (unchanged for NULL @p m). */
int32_t dxl_clamp_ticks(const dxl_model_t *m, int32_t ticks);

/**
 * Normalise a raw Hardware Error Status byte of model @p m into DXL_HW_* bits;
 * bits the model does not define come out as DXL_HW_UNKNOWN. NULL @p m: any
 * nonzero @p raw is DXL_HW_UNKNOWN.
 */
uint8_t dxl_hw_error_decode(const dxl_model_t *m, uint8_t raw);

/**
 * Baud Rate register value of @p baud_bps on model @p m. CIQR_ERR_NOT_FOUND
 * when the model cannot run at that rate; CIQR_ERR_ARG for NULL.
 */
ciqr_err_t dxl_baud_to_value(const dxl_model_t *m, uint32_t baud_bps, uint8_t *value);

/**
 * Integer held by an item's little-endian bytes @p le (item->size of them),
 * per its format. NULL pointers or a size other than 1, 2, 4 give 0.
 */
int32_t dxl_item_decode(const dxl_item_t *item, const uint8_t *le);

/**
 * @p value into the item's item->size little-endian bytes at @p le.
 * CIQR_ERR_RANGE when it does not fit the item's size and format (nothing
 * written); CIQR_ERR_ARG for NULL pointers or an absent item.
 */
ciqr_err_t dxl_item_encode(const dxl_item_t *item, int32_t value, uint8_t *le);

/**
 * Item @p item of servo @p id from a finished sync read (the item must lie
 * inside the block read). CIQR_ERR_NOT_FOUND when the servo gave no usable
 * data; CIQR_ERR_RANGE when the item is outside the block; CIQR_ERR_ARG for
 * NULL pointers or an absent item.
 */
ciqr_err_t dxl_sync_read_item(const dxl_sync_read_t *sr, uint8_t id, const dxl_item_t *item, int32_t *value);

/* ---- bus timing ------------------------------------------------------------------- */

/** Time @p bytes take on the wire at @p baud_bps (8N1: 10 bits a byte), in microseconds rounded up; 0 for baud 0. */
uint32_t dxl_wire_time_us(size_t bytes, uint32_t baud_bps);

#endif /* DXL_H */
