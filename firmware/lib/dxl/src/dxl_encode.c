/* Instruction and status packet encoders.
 *
 * Every encoder streams its fields through one small writer that applies the
 * byte stuffing and updates the CRC as it goes: one pass, no temporary copy.
 * The length field is written up front from the unstuffed size; in the rare
 * packet that needs stuffing the writer patches it at the end and computes
 * the CRC again. The writer never stores past the caller's capacity but keeps
 * counting, so a too-small buffer costs one compare per byte and is reported
 * once, at the end, as CIQR_ERR_NO_SPACE.
 */
#include <string.h>

#include "dxl.h"
#include "dxl_private.h"

typedef struct {
    uint8_t *dst;
    size_t cap;
    size_t pos;     /* bytes produced so far, may run past cap */
    size_t stuffed; /* stuffing bytes inserted */
    uint32_t crc;   /* running CRC, valid while stuffed == 0 */
    uint8_t ff_run; /* consecutive 0xFF just written in the stuffed region, saturating at 2 */
} writer_t;

static void w_raw(writer_t *w, uint8_t b)
{
    if (w->pos < w->cap) {
        w->dst[w->pos] = b;
    }
    w->pos++;
    w->crc = dxl_crc_step(w->crc, b);
}

/* One byte of the stuffed region (INST..PARAM): after "FF FF FD" insert an FD. */
static void w_put(writer_t *w, uint8_t b)
{
    w_raw(w, b);
    if (b == 0xFFu) {
        w->ff_run = (uint8_t)(w->ff_run < 2u ? w->ff_run + 1u : 2u);
    } else {
        if (b == 0xFDu && w->ff_run >= 2u) {
            w_raw(w, 0xFDu);
            w->stuffed++;
        }
        w->ff_run = 0u;
    }
}

static void w_put16(writer_t *w, uint16_t v)
{
    w_put(w, (uint8_t)(v & 0xFFu));
    w_put(w, (uint8_t)(v >> 8));
}

static void w_put_bytes(writer_t *w, const uint8_t *data, size_t len)
{
    for (size_t i = 0; i < len; i++) {
        w_put(w, data[i]);
    }
}

/* Header with the length of @p body_len unstuffed INST..PARAM bytes, then the
 * instruction byte. */
static void w_begin(writer_t *w, uint8_t *dst, size_t cap, uint8_t id, uint8_t instruction, size_t body_len)
{
    const size_t length = body_len + DXL_CRC_SIZE; /* truncated here if huge; w_end rejects > 0xFFFF */
    w->dst = dst;
    w->cap = cap;
    w->stuffed = 0;
    w->ff_run = 0;
    static const uint8_t start[DXL_HEADER_START_SIZE] = {0xFFu, 0xFFu, 0xFDu, 0x00u};
    for (size_t i = 0; i < DXL_HEADER_START_SIZE; i++) {
        if (i < cap) {
            dst[i] = start[i];
        }
    }
    w->pos = DXL_HEADER_START_SIZE;
    w->crc = DXL_CRC_AFTER_HEADER; /* the CRC of those four bytes */
    w_raw(w, id);
    w_raw(w, (uint8_t)(length & 0xFFu));
    w_raw(w, (uint8_t)((length >> 8) & 0xFFu));
    w_put(w, instruction);
}

static dxl_encoded_t result(size_t len, ciqr_err_t err)
{
    dxl_encoded_t r;
    r.len = (err == CIQR_OK) ? len : 0u;
    r.err = err;
    return r;
}

static dxl_encoded_t w_end(writer_t *w)
{
    /* The length field counts the stuffed INST..PARAM bytes plus the CRC. */
    const size_t length = w->pos - DXL_HEADER_SIZE + DXL_CRC_SIZE;
    if (length > 0xFFFFu) {
        return result(0, CIQR_ERR_RANGE);
    }
    if (w->pos + DXL_CRC_SIZE > w->cap) {
        return result(0, CIQR_ERR_NO_SPACE);
    }
    uint16_t crc = (uint16_t)w->crc;
    if (w->stuffed > 0u) {
        w->dst[5] = (uint8_t)(length & 0xFFu);
        w->dst[6] = (uint8_t)(length >> 8);
        crc = dxl_crc16(DXL_CRC_INIT, w->dst, w->pos);
    }
    w->dst[w->pos] = (uint8_t)(crc & 0xFFu);
    w->dst[w->pos + 1u] = (uint8_t)(crc >> 8);
    return result(w->pos + DXL_CRC_SIZE, CIQR_OK);
}

static bool instruction_id_ok(uint8_t id)
{
    return id <= DXL_ID_MAX || id == DXL_BROADCAST_ID;
}

/* A control-table range must end inside the 16-bit address space. */
static bool range_ok(uint16_t address, size_t length)
{
    return length > 0u && length <= 0x10000u - (size_t)address;
}

/* IDs of a sync/bulk list: unicast and each once (a repeated ID would make a
 * servo answer twice into the next servo's time slot). */
typedef struct {
    uint32_t seen[8];
} id_set_t;

static bool id_set_add(id_set_t *s, uint8_t id)
{
    if (id > DXL_ID_MAX) {
        return false;
    }
    const uint32_t bit = 1u << (id & 31u);
    if (s->seen[id >> 5] & bit) {
        return false;
    }
    s->seen[id >> 5] |= bit;
    return true;
}

static bool ids_ok(const uint8_t *ids, size_t n_ids)
{
    if (ids == NULL || n_ids == 0u || n_ids > (size_t)DXL_ID_MAX + 1u) {
        return false;
    }
    /* The usual list is in ascending order, which alone makes it unique. */
    size_t rising = 1u;
    while (rising < n_ids && ids[rising] > ids[rising - 1u]) {
        rising++;
    }
    if (rising == n_ids) {
        return ids[n_ids - 1u] <= DXL_ID_MAX;
    }
    id_set_t set = {{0u}};
    for (size_t i = 0; i < n_ids; i++) {
        if (!id_set_add(&set, ids[i])) {
            return false;
        }
    }
    return true;
}

dxl_encoded_t dxl_encode_instruction(uint8_t *dst, size_t dst_cap, uint8_t id, uint8_t instruction,
                                     const uint8_t *params, size_t param_len)
{
    if (dst == NULL || (params == NULL && param_len > 0u) || !instruction_id_ok(id) ||
        instruction == (uint8_t)DXL_INST_STATUS) {
        return result(0, CIQR_ERR_ARG);
    }
    writer_t w;
    w_begin(&w, dst, dst_cap, id, instruction, 1u + param_len);
    w_put_bytes(&w, params, param_len);
    return w_end(&w);
}

dxl_encoded_t dxl_encode_ping(uint8_t *dst, size_t dst_cap, uint8_t id)
{
    return dxl_encode_instruction(dst, dst_cap, id, (uint8_t)DXL_INST_PING, NULL, 0);
}

dxl_encoded_t dxl_encode_action(uint8_t *dst, size_t dst_cap, uint8_t id)
{
    return dxl_encode_instruction(dst, dst_cap, id, (uint8_t)DXL_INST_ACTION, NULL, 0);
}

dxl_encoded_t dxl_encode_reboot(uint8_t *dst, size_t dst_cap, uint8_t id)
{
    return dxl_encode_instruction(dst, dst_cap, id, (uint8_t)DXL_INST_REBOOT, NULL, 0);
}

dxl_encoded_t dxl_encode_factory_reset(uint8_t *dst, size_t dst_cap, uint8_t id, uint8_t option)
{
    if (option != DXL_RESET_ALL && option != DXL_RESET_EXCEPT_ID && option != DXL_RESET_EXCEPT_ID_BAUD) {
        return result(0, CIQR_ERR_ARG);
    }
    if (id == DXL_BROADCAST_ID && option == DXL_RESET_ALL) {
        return result(0, CIQR_ERR_ARG);
    }
    return dxl_encode_instruction(dst, dst_cap, id, (uint8_t)DXL_INST_FACTORY_RESET, &option, 1);
}

dxl_encoded_t dxl_encode_read(uint8_t *dst, size_t dst_cap, uint8_t id, uint16_t address, uint16_t length)
{
    if (dst == NULL || id > DXL_ID_MAX || !range_ok(address, length)) {
        return result(0, CIQR_ERR_ARG);
    }
    writer_t w;
    w_begin(&w, dst, dst_cap, id, (uint8_t)DXL_INST_READ, 5u);
    w_put16(&w, address);
    w_put16(&w, length);
    return w_end(&w);
}

static dxl_encoded_t encode_write(uint8_t *dst, size_t dst_cap, uint8_t id, uint8_t instruction,
                                  uint16_t address, const uint8_t *data, size_t data_len)
{
    if (dst == NULL || data == NULL || !instruction_id_ok(id) || !range_ok(address, data_len)) {
        return result(0, CIQR_ERR_ARG);
    }
    writer_t w;
    w_begin(&w, dst, dst_cap, id, instruction, 3u + data_len);
    w_put16(&w, address);
    w_put_bytes(&w, data, data_len);
    return w_end(&w);
}

dxl_encoded_t dxl_encode_write(uint8_t *dst, size_t dst_cap, uint8_t id, uint16_t address,
                               const uint8_t *data, size_t data_len)
{
    return encode_write(dst, dst_cap, id, (uint8_t)DXL_INST_WRITE, address, data, data_len);
}

dxl_encoded_t dxl_encode_reg_write(uint8_t *dst, size_t dst_cap, uint8_t id, uint16_t address,
                                   const uint8_t *data, size_t data_len)
{
    return encode_write(dst, dst_cap, id, (uint8_t)DXL_INST_REG_WRITE, address, data, data_len);
}

/*
 * The per-tick instructions laid out unstuffed in dst[0..plain) with their
 * header, INST..PARAM already in place: true and the CRC appended when no
 * stuffing is needed (an FD after FF FF inside INST..PARAM; FD is rare in
 * them, so it is looked for first), false when the packet must be built
 * again through the writer.
 */
bool dxl_has_stuffing_pattern(const uint8_t *r, size_t n)
{
    const uint8_t *end = r + n;
    for (const uint8_t *fd = memchr(r, 0xFD, n); fd != NULL; fd = memchr(fd + 1, 0xFD, (size_t)(end - fd - 1))) {
        if (fd - r >= 2 && fd[-1] == 0xFFu && fd[-2] == 0xFFu) {
            return true;
        }
    }
    return false;
}

static bool seal_plain(uint8_t *dst, size_t plain)
{
    if (dxl_has_stuffing_pattern(dst + DXL_HEADER_SIZE, plain - DXL_HEADER_SIZE - DXL_CRC_SIZE)) {
        return false;
    }
    const uint32_t crc = dxl_crc_run(DXL_CRC_AFTER_HEADER, dst + DXL_HEADER_START_SIZE,
                                     plain - DXL_CRC_SIZE - DXL_HEADER_START_SIZE);
    dst[plain - 2u] = (uint8_t)(crc & 0xFFu);
    dst[plain - 1u] = (uint8_t)((crc >> 8) & 0xFFu);
    return true;
}

/* Header, instruction and the two 16-bit fields of a sync instruction, plain
 * (seal_plain() decides about stuffing). */
static void plain_sync_head(uint8_t *dst, size_t length, uint8_t instruction, uint16_t address, uint16_t field)
{
    dst[0] = 0xFFu;
    dst[1] = 0xFFu;
    dst[2] = 0xFDu;
    dst[3] = 0x00u;
    dst[4] = (uint8_t)DXL_BROADCAST_ID;
    dst[5] = (uint8_t)(length & 0xFFu);
    dst[6] = (uint8_t)(length >> 8);
    dst[7] = instruction;
    dst[8] = (uint8_t)(address & 0xFFu);
    dst[9] = (uint8_t)(address >> 8);
    dst[10] = (uint8_t)(field & 0xFFu);
    dst[11] = (uint8_t)(field >> 8);
}

dxl_encoded_t dxl_encode_sync_read(uint8_t *dst, size_t dst_cap, uint16_t address, uint16_t length,
                                   const uint8_t *ids, size_t n_ids)
{
    if (dst == NULL || !range_ok(address, length) || !ids_ok(ids, n_ids)) {
        return result(0, CIQR_ERR_ARG);
    }
    return dxl_encode_sync_read_checked(dst, dst_cap, address, length, ids, n_ids);
}

void dxl_encode_sync_read_layout(uint8_t *dst, uint16_t address, uint16_t length, const uint8_t *ids, size_t n_ids)
{
    plain_sync_head(dst, DXL_SYNC_READ_SIZE_PLAIN(n_ids) - DXL_HEADER_SIZE, (uint8_t)DXL_INST_SYNC_READ, address,
                    length);
    memcpy(dst + 12, ids, n_ids);
}

dxl_encoded_t dxl_encode_sync_read_checked(uint8_t *dst, size_t dst_cap, uint16_t address, uint16_t length,
                                           const uint8_t *ids, size_t n_ids)
{
    /* Per tick: plain stores first, as dxl_encode_sync_write_values(). */
    const size_t plain = DXL_SYNC_READ_SIZE_PLAIN(n_ids);
    if (dst_cap >= plain) {
        dxl_encode_sync_read_layout(dst, address, length, ids, n_ids);
        if (seal_plain(dst, plain)) {
            return result(plain, CIQR_OK);
        }
    }
    writer_t w;
    w_begin(&w, dst, dst_cap, (uint8_t)DXL_BROADCAST_ID, (uint8_t)DXL_INST_SYNC_READ, 5u + n_ids);
    w_put16(&w, address);
    w_put16(&w, length);
    w_put_bytes(&w, ids, n_ids);
    return w_end(&w);
}

dxl_encoded_t dxl_encode_sync_write(uint8_t *dst, size_t dst_cap, uint16_t address, uint16_t length,
                                    const uint8_t *ids, size_t n_ids, const uint8_t *data)
{
    if (dst == NULL || data == NULL || !range_ok(address, length) || !ids_ok(ids, n_ids)) {
        return result(0, CIQR_ERR_ARG);
    }
    writer_t w;
    w_begin(&w, dst, dst_cap, (uint8_t)DXL_BROADCAST_ID, (uint8_t)DXL_INST_SYNC_WRITE,
            5u + n_ids * (1u + (size_t)length));
    w_put16(&w, address);
    w_put16(&w, length);
    for (size_t i = 0; i < n_ids; i++) {
        w_put(&w, ids[i]);
        w_put_bytes(&w, data + i * (size_t)length, length);
    }
    return w_end(&w);
}

/* Whether @p v is representable in @p size bytes as a signed or an unsigned integer. */
static bool value_fits(int32_t v, uint8_t size)
{
    switch (size) {
    case 1:
        return v >= -128 && v <= 255;
    case 2:
        return v >= -32768 && v <= 65535;
    default:
        return true;
    }
}

/* The general path of dxl_encode_sync_write_values(): through the stuffing writer. */
static dxl_encoded_t sync_write_values_stuffed(uint8_t *dst, size_t dst_cap, uint16_t address, uint8_t size,
                                               const uint8_t *ids, const int32_t *values, size_t n_ids)
{
    writer_t w;
    w_begin(&w, dst, dst_cap, (uint8_t)DXL_BROADCAST_ID, (uint8_t)DXL_INST_SYNC_WRITE, 5u + n_ids * (1u + size));
    w_put16(&w, address);
    w_put16(&w, size);
    for (size_t i = 0; i < n_ids; i++) {
        uint32_t v = (uint32_t)values[i]; /* two's complement on the wire */
        w_put(&w, ids[i]);
        for (uint8_t b = 0; b < size; b++) {
            w_put(&w, (uint8_t)(v & 0xFFu));
            v >>= 8;
        }
    }
    return w_end(&w);
}

/* The per-tick call. Goal positions almost never contain FF FF FD, so the
 * packet is first laid out unstuffed with plain stores, then checked for the
 * pattern and given its CRC in tight read-only loops; only a packet that
 * needs stuffing is built again through the writer. Keeping the state in locals
 * (not behind a pointer that byte stores could alias) is what makes this
 * cheaper than the writer. */
dxl_encoded_t dxl_encode_sync_write_values(uint8_t *dst, size_t dst_cap, uint16_t address, uint8_t size,
                                           const uint8_t *ids, const int32_t *values, size_t n_ids)
{
    if (dst == NULL || values == NULL || (size != 1u && size != 2u && size != 4u) || !range_ok(address, size) ||
        !ids_ok(ids, n_ids)) {
        return result(0, CIQR_ERR_ARG);
    }
    for (size_t i = 0; i < n_ids; i++) {
        if (!value_fits(values[i], size)) {
            return result(0, CIQR_ERR_RANGE);
        }
    }
    const size_t length = 5u + n_ids * (1u + (size_t)size) + DXL_CRC_SIZE; /* at most 1272: 253 IDs */
    const size_t plain = DXL_HEADER_SIZE + length;
    if (dst_cap < plain) {
        return result(0, CIQR_ERR_NO_SPACE); /* stuffing only makes it longer */
    }
    plain_sync_head(dst, length, (uint8_t)DXL_INST_SYNC_WRITE, address, size);
    uint8_t *o = dst + 12;
    for (size_t i = 0; i < n_ids; i++) {
        const uint32_t v = (uint32_t)values[i];
        *o++ = ids[i];
        *o++ = (uint8_t)(v & 0xFFu);
        if (size >= 2u) {
            *o++ = (uint8_t)((v >> 8) & 0xFFu);
            if (size == 4u) {
                *o++ = (uint8_t)((v >> 16) & 0xFFu);
                *o++ = (uint8_t)(v >> 24);
            }
        }
    }
    if (!seal_plain(dst, plain)) {
        return sync_write_values_stuffed(dst, dst_cap, address, size, ids, values, n_ids);
    }
    return result(plain, CIQR_OK);
}

dxl_encoded_t dxl_encode_sync_write_head(uint8_t *dst, size_t dst_cap, uint16_t address, uint8_t size,
                                         const uint8_t *ids, size_t n_ids)
{
    if (dst == NULL || (size != 1u && size != 2u && size != 4u) || !range_ok(address, size) || !ids_ok(ids, n_ids)) {
        return result(0, CIQR_ERR_ARG);
    }
    const size_t length = 5u + n_ids * (1u + (size_t)size) + DXL_CRC_SIZE;
    const size_t plain = DXL_HEADER_SIZE + length;
    if (dst_cap < plain) {
        return result(0, CIQR_ERR_NO_SPACE);
    }
    /* Plain: with every value 0 nothing in INST..PARAM can read FF FF FD (an ID is at most 252). */
    plain_sync_head(dst, length, (uint8_t)DXL_INST_SYNC_WRITE, address, size);
    memset(dst + 12, 0, plain - 12u);
    for (size_t i = 0; i < n_ids; i++) {
        dst[12u + i * (1u + (size_t)size)] = ids[i];
    }
    return result(plain, CIQR_OK);
}

dxl_encoded_t dxl_encode_sync_write_fill(uint8_t *dst, size_t len, uint8_t size, const int32_t *values, size_t n)
{
    if (dst == NULL || values == NULL || n == 0u || n > (size_t)DXL_ID_MAX + 1u ||
        (size != 1u && size != 2u && size != 4u) || len != DXL_HEADER_SIZE + 5u + n * (1u + (size_t)size) + DXL_CRC_SIZE) {
        return result(0, CIQR_ERR_ARG);
    }
    /* Checked and stored in one pass, a loop per size: a value that does not
     * fit leaves a layout whose values the next fill overwrites (IDs intact). */
    uint8_t *o = dst + 12;
    if (size == 2u) {
        for (size_t i = 0; i < n; i++, o += 3) {
            const int32_t v = values[i];
            if (v < -32768 || v > 65535) {
                return result(0, CIQR_ERR_RANGE);
            }
            o[1] = (uint8_t)((uint32_t)v & 0xFFu);
            o[2] = (uint8_t)(((uint32_t)v >> 8) & 0xFFu);
        }
    } else {
        for (size_t i = 0; i < n; i++, o += 1u + size) {
            const uint32_t v = (uint32_t)values[i];
            if (!value_fits(values[i], size)) {
                return result(0, CIQR_ERR_RANGE);
            }
            for (uint8_t b = 0; b < size; b++) {
                o[1u + b] = (uint8_t)((v >> (8u * b)) & 0xFFu);
            }
        }
    }
    if (!seal_plain(dst, len)) {
        return result(0, CIQR_ERR_FORMAT);
    }
    return result(len, CIQR_OK);
}

dxl_encoded_t dxl_encode_bulk_read(uint8_t *dst, size_t dst_cap, const dxl_bulk_read_entry_t *entries,
                                   size_t n_entries)
{
    if (dst == NULL || entries == NULL || n_entries == 0u || n_entries > (size_t)DXL_ID_MAX + 1u) {
        return result(0, CIQR_ERR_ARG);
    }
    id_set_t set = {{0u}};
    for (size_t i = 0; i < n_entries; i++) {
        if (!id_set_add(&set, entries[i].id) || !range_ok(entries[i].address, entries[i].length)) {
            return result(0, CIQR_ERR_ARG);
        }
    }
    writer_t w;
    w_begin(&w, dst, dst_cap, (uint8_t)DXL_BROADCAST_ID, (uint8_t)DXL_INST_BULK_READ, 1u + 5u * n_entries);
    for (size_t i = 0; i < n_entries; i++) {
        w_put(&w, entries[i].id);
        w_put16(&w, entries[i].address);
        w_put16(&w, entries[i].length);
    }
    return w_end(&w);
}

dxl_encoded_t dxl_encode_status(uint8_t *dst, size_t dst_cap, uint8_t id, uint8_t error,
                                const uint8_t *params, size_t param_len)
{
    if (dst == NULL || (params == NULL && param_len > 0u) || id > DXL_ID_MAX) {
        return result(0, CIQR_ERR_ARG);
    }
    writer_t w;
    w_begin(&w, dst, dst_cap, id, (uint8_t)DXL_INST_STATUS, 2u + param_len);
    w_put(&w, error);
    w_put_bytes(&w, params, param_len);
    return w_end(&w);
}

uint32_t dxl_wire_time_us(size_t bytes, uint32_t baud_bps)
{
    if (baud_bps == 0u) {
        return 0u;
    }
    if (bytes > UINT32_MAX / 10u) {
        return UINT32_MAX;
    }
    if (baud_bps > 40000000u) { /* far beyond any servo bus: whole microseconds per MHz will do */
        const uint32_t mhz = baud_bps / 1000000u;
        return (uint32_t)(((uint32_t)bytes * 10u + mhz - 1u) / mhz);
    }
    /* 10 bits per byte (start, 8 data, stop). ceil(bits * 1e6 / baud) in 32-bit
     * arithmetic (no 64-bit division helper on the M4): whole seconds first,
     * then the remainder by long division in three steps of 100 (100^3 = 1e6),
     * which keeps every product below 100 * baud. */
    const uint32_t bits = (uint32_t)bytes * 10u;
    const uint32_t whole_s = bits / baud_bps;
    if (whole_s >= 4294u) {
        return UINT32_MAX;
    }
    uint32_t us = whole_s * 1000000u;
    uint32_t rem = bits % baud_bps;
    uint32_t scale = 10000u;
    for (int step = 0; step < 3; step++) {
        rem *= 100u;
        us += (rem / baud_bps) * scale;
        rem %= baud_bps;
        scale /= 100u;
    }
    return us + ((rem != 0u) ? 1u : 0u);
}
