/* Sync read transaction: one request, one status packet per servo.
 *
 * The servos answer in the order of the request (e-manual, Sync Read), so the
 * answer expected next is tried first and the lookup is O(1) on a healthy bus;
 * a linear search covers a servo that stayed silent. Our own instruction
 * packet, heard back on the half-duplex line, arrives through the same parser
 * and is simply not a status packet.
 */
#include <string.h>

#include "ciqr_le.h"
#include "dxl.h"
#include "dxl_private.h"

/*
 * True when @p ids (@p n > 0) is a strictly rising list turned round (a
 * rotation, as the tick's poll order is: ctrl_servo.c), which alone makes
 * the IDs unique: rising but for at most one step down, past which the list
 * stays below its first ID. *top is then the largest ID. Anything else is
 * left to the general check.
 */
static bool rotated_rising(const uint8_t *ids, size_t n, uint8_t *top)
{
    size_t descents = 0u;
    *top = ids[n - 1u];
    for (size_t i = 1u; i < n; i++) {
        if (ids[i] <= ids[i - 1u]) {
            descents++;
            *top = ids[i - 1u];
        }
    }
    return descents == 0u || (descents == 1u && ids[n - 1u] < ids[0]);
}

ciqr_err_t dxl_sync_read_init(dxl_sync_read_t *sr, uint16_t address, uint16_t length, const uint8_t *ids,
                              size_t n_ids)
{
    if (sr == NULL || ids == NULL || n_ids == 0u || length == 0u ||
        (size_t)length > 0x10000u - (size_t)address) {
        return CIQR_ERR_ARG;
    }
    if (n_ids > DXL_SYNC_IDS_MAX || length > DXL_SYNC_DATA_MAX) {
        return CIQR_ERR_RANGE;
    }
    uint8_t top;
    if (!rotated_rising(ids, n_ids, &top) || top > DXL_ID_MAX) {
        uint32_t seen[(DXL_ID_MAX + 32u) / 32u] = {0u}; /* each ID once: one bit per ID, not a search */
        for (size_t i = 0; i < n_ids; i++) {
            const uint8_t id = ids[i];
            const uint32_t bit = 1u << (id & 31u);
            if (id > DXL_ID_MAX || (seen[id >> 5] & bit) != 0u) {
                return CIQR_ERR_ARG;
            }
            seen[id >> 5] |= bit;
        }
    }
    /* Set up per tick (the caller's list follows the faults): the answers
     * (error[], data[]) are not cleared, since they are read only under their
     * answered/valid bits, which are; nor are the IDs past n_ids. */
    sr->address = address;
    sr->length = length;
    sr->n_ids = (uint8_t)n_ids;
    memcpy(sr->ids, ids, n_ids);
    dxl_sync_read_restart(sr);
    return CIQR_OK;
}

dxl_encoded_t dxl_sync_read_encode(const dxl_sync_read_t *sr, uint8_t *dst, size_t dst_cap)
{
    if (sr == NULL || dst == NULL) {
        dxl_encoded_t r = {0u, CIQR_ERR_ARG};
        return r;
    }
    /* The IDs and the range were checked by dxl_sync_read_init(). */
    return dxl_encode_sync_read_checked(dst, dst_cap, sr->address, sr->length, sr->ids, sr->n_ids);
}

void dxl_sync_read_restart(dxl_sync_read_t *sr)
{
    if (sr == NULL) {
        return;
    }
    sr->next = 0;
    sr->unexpected = 0;
    sr->answered = 0;
    sr->valid = 0;
    sr->alerts = 0;
}

static int index_of(const dxl_sync_read_t *sr, uint8_t id)
{
    if (sr->next < sr->n_ids && sr->ids[sr->next] == id) {
        return sr->next;
    }
    for (int i = 0; i < (int)sr->n_ids; i++) {
        if (sr->ids[i] == id) {
            return i;
        }
    }
    return -1;
}

ciqr_err_t dxl_sync_read_accept(dxl_sync_read_t *sr, const dxl_packet_t *pkt)
{
    if (sr == NULL || pkt == NULL) {
        return CIQR_ERR_ARG;
    }
    if (pkt->instruction != (uint8_t)DXL_INST_STATUS) {
        return CIQR_ERR_TYPE;
    }
    const int i = index_of(sr, pkt->id);
    if (i < 0) {
        if (sr->unexpected < UINT16_MAX) {
            sr->unexpected++;
        }
        return CIQR_ERR_NOT_FOUND;
    }
    const uint32_t bit = 1u << i;
    sr->next = (uint8_t)(i + 1);
    sr->answered |= bit;
    sr->error[i] = pkt->error;
    if (DXL_ERROR_IS_ALERT(pkt->error)) {
        sr->alerts |= bit;
    } else {
        sr->alerts &= ~bit;
    }
    if (DXL_ERROR_NUMBER(pkt->error) != 0u) {
        sr->valid &= ~bit;
        return CIQR_ERR_DEVICE;
    }
    if (pkt->param_len != sr->length || pkt->params == NULL) {
        sr->valid &= ~bit;
        return CIQR_ERR_FORMAT;
    }
    /* The alert bit alone still comes with the data read: keep it. */
    memcpy(sr->data[i], pkt->params, sr->length);
    sr->valid |= bit;
    return CIQR_OK;
}

/* True when @p r (@p n bytes of INST..PARAM as received) holds an FD after
 * FF FF: a stuffing byte or a pattern lacking one, so not a plain region. */
static bool has_stuffing_pattern(const uint8_t *r, size_t n)
{
    const uint8_t *end = r + n;
    for (const uint8_t *fd = memchr(r, 0xFD, n); fd != NULL; fd = memchr(fd + 1, 0xFD, (size_t)(end - fd - 1))) {
        if (fd - r >= 2 && fd[-1] == 0xFFu && fd[-2] == 0xFFu) {
            return true;
        }
    }
    return false;
}

/*
 * The usual case of a healthy bus: the answers expected next, whole and plain,
 * one after the other from the start of @p d (@p n bytes), with nothing
 * buffered in @p p. Each is counted as dxl_parser_feed() would count it (the
 * same parser stats, nothing left to release) and recorded as
 * dxl_sync_read_accept() would record it, but without the parser's general
 * search: only the packet ids[next] sends is looked for. The parser's state
 * does not change within the run, so it is checked once; each answer costs
 * its header compare, its CRC and its copy. Returns the bytes taken (whole
 * answers); it stops at the first bytes that are anything else (an echo,
 * noise, a servo out of turn, an error answer of another length, a cut
 * packet), which dxl_parser_feed() then sees as before.
 */
/* Not inlined into dxl_sync_read_feed: on its own the per-answer loop keeps
 * its state in registers (inlined, the parser's fallback around it made the
 * compiler spill it to the stack on every answer). */
__attribute__((noinline)) static size_t take_expected(dxl_sync_read_t *sr, dxl_parser_t *p, const uint8_t *d, size_t n)
{
    const size_t length = 2u + (size_t)sr->length + DXL_CRC_SIZE; /* INST, ERR, the data, the CRC */
    const size_t need = DXL_HEADER_SIZE + length;
    if (p->len != 0u || p->release != 0u || length > dxl_parser_max_length(p) ||
        !(p->settings.accept & DXL_ACCEPT_STATUS)) {
        return 0u;
    }
    const unsigned first = sr->next;
    size_t off = 0u;
    unsigned i = first;
    for (; i < sr->n_ids && n - off >= need; i++, off += need) {
        const uint8_t *a = d + off;
        if (ciqr_le_get_u32(a) != 0x00FDFFFFu || a[4] != sr->ids[i] || ciqr_le_get_u16(a + 5) != length ||
            a[7] != (uint8_t)DXL_INST_STATUS) {
            break;
        }
        const uint32_t crc =
            dxl_crc_run(DXL_CRC_AFTER_HEADER, a + DXL_HEADER_START_SIZE, need - DXL_CRC_SIZE - DXL_HEADER_START_SIZE);
        if ((uint16_t)crc != ciqr_le_get_u16(a + need - DXL_CRC_SIZE) ||
            has_stuffing_pattern(a + DXL_HEADER_SIZE, length - DXL_CRC_SIZE)) {
            break;
        }
        /* dxl_sync_read_accept() of this status from ids[i] of the requested length. */
        const uint32_t bit = 1u << i;
        const uint8_t error = a[DXL_HEADER_SIZE + 1u];
        sr->answered |= bit;
        sr->error[i] = error;
        if (DXL_ERROR_IS_ALERT(error)) {
            sr->alerts |= bit;
        } else {
            sr->alerts &= ~bit;
        }
        if (DXL_ERROR_NUMBER(error) != 0u) {
            sr->valid &= ~bit;
        } else {
            memcpy(sr->data[i], a + DXL_HEADER_SIZE + 2u, sr->length);
            sr->valid |= bit;
        }
    }
    sr->next = (uint8_t)i;
    p->stats.rx_bytes += (uint32_t)off;
    p->stats.packets += i - first;
    return off;
}

ciqr_err_t dxl_sync_read_feed(dxl_sync_read_t *sr, dxl_parser_t *p, const uint8_t *data, size_t len)
{
    if (sr == NULL || p == NULL || (data == NULL && len > 0u)) {
        return CIQR_ERR_ARG;
    }
    dxl_packet_t pkt;
    size_t off = 0;
    for (;;) {
        size_t used = take_expected(sr, p, data + off, len - off);
        off += used;
        if (dxl_parser_feed(p, data + off, len - off, &used, &pkt) != CIQR_OK) {
            return CIQR_OK;
        }
        (void)dxl_sync_read_accept(sr, &pkt); /* outcome is recorded in the masks */
        off += used;
    }
}

static uint32_t all_mask(const dxl_sync_read_t *sr)
{
    return (sr->n_ids >= 32u) ? 0xFFFFFFFFu : ((1u << sr->n_ids) - 1u);
}

ciqr_err_t dxl_sync_read_finish(dxl_sync_read_t *sr, dxl_parser_t *p)
{
    if (sr == NULL || p == NULL) {
        return CIQR_ERR_ARG;
    }
    dxl_packet_t pkt;
    while (dxl_parser_flush(p, &pkt) == CIQR_OK) {
        (void)dxl_sync_read_accept(sr, &pkt);
    }
    const uint32_t all = all_mask(sr);
    if ((sr->valid & all) == all) {
        return CIQR_OK;
    }
    return ((sr->answered & all) == all) ? CIQR_ERR_DEVICE : CIQR_ERR_TIMEOUT;
}

uint32_t dxl_sync_read_missing(const dxl_sync_read_t *sr)
{
    return (sr != NULL) ? (all_mask(sr) & ~sr->valid) : 0u;
}

uint32_t dxl_sync_read_alerts(const dxl_sync_read_t *sr)
{
    return (sr != NULL) ? sr->alerts : 0u;
}

size_t dxl_sync_read_missing_ids(const dxl_sync_read_t *sr, uint8_t *ids_out, size_t cap)
{
    if (sr == NULL) {
        return 0;
    }
    const uint32_t missing = dxl_sync_read_missing(sr);
    size_t n = 0;
    for (size_t i = 0; i < sr->n_ids; i++) {
        if (missing & (1u << i)) {
            if (ids_out != NULL && n < cap) {
                ids_out[n] = sr->ids[i];
            }
            n++;
        }
    }
    return n;
}

ciqr_err_t dxl_sync_read_error(const dxl_sync_read_t *sr, uint8_t id, uint8_t *error)
{
    if (sr == NULL || error == NULL) {
        return CIQR_ERR_ARG;
    }
    for (size_t i = 0; i < sr->n_ids; i++) {
        if (sr->ids[i] == id) {
            if (!(sr->answered & (1u << i))) {
                return CIQR_ERR_NOT_FOUND;
            }
            *error = sr->error[i];
            return CIQR_OK;
        }
    }
    return CIQR_ERR_NOT_FOUND;
}

ciqr_err_t dxl_sync_read_data(const dxl_sync_read_t *sr, uint8_t id, const uint8_t **data)
{
    if (sr == NULL || data == NULL) {
        return CIQR_ERR_ARG;
    }
    for (size_t i = 0; i < sr->n_ids; i++) {
        if (sr->ids[i] == id) {
            if (!(sr->valid & (1u << i))) {
                return CIQR_ERR_NOT_FOUND;
            }
            *data = sr->data[i];
            return CIQR_OK;
        }
    }
    return CIQR_ERR_NOT_FOUND;
}

ciqr_err_t dxl_sync_read_item(const dxl_sync_read_t *sr, uint8_t id, const dxl_item_t *item, int32_t *value)
{
    if (sr == NULL || item == NULL || value == NULL || item->size == 0u) {
        return CIQR_ERR_ARG;
    }
    const uint8_t *data = NULL;
    const ciqr_err_t err = dxl_sync_read_data(sr, id, &data);
    if (err != CIQR_OK) {
        return err;
    }
    if (item->address < sr->address || (size_t)item->address + item->size > (size_t)sr->address + sr->length) {
        return CIQR_ERR_RANGE;
    }
    *value = dxl_item_decode(item, data + (item->address - sr->address));
    return CIQR_OK;
}
