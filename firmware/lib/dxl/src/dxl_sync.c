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

dxl_encoded_t dxl_sync_read_encode_known(const dxl_sync_read_t *sr, uint8_t *dst, size_t dst_cap, uint16_t crc)
{
    dxl_encoded_t r = {0u, CIQR_ERR_ARG};
    if (sr != NULL && dst != NULL) {
        const size_t len = DXL_SYNC_READ_SIZE_PLAIN(sr->n_ids);
        r.err = CIQR_ERR_NO_SPACE;
        if (dst_cap >= len) {
            dxl_encode_sync_read_layout(dst, sr->address, sr->length, sr->ids, sr->n_ids);
            ciqr_le_put_u16(dst + len - DXL_CRC_SIZE, crc);
            r.len = len;
            r.err = CIQR_OK;
        }
    }
    return r;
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

void dxl_sync_read_rotate(dxl_sync_read_t *sr)
{
    if (sr == NULL) {
        return;
    }
    if (sr->n_ids > 1u) {
        const uint8_t first = sr->ids[0];
        memmove(sr->ids, sr->ids + 1, sr->n_ids - 1u);
        sr->ids[sr->n_ids - 1u] = first;
    }
    dxl_sync_read_restart(sr);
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

typedef uint64_t word_t; /* the word copy_finds_fd() works in: two cover the XL-320 block of 14 bytes */

/* The bytes of @p w (a word read from memory) that are 0xFD, as the top bit
 * of each: the classic "has a zero byte" of w ^ FDFD..FD, (x - 0101..01) &
 * ~x & 8080..80, which is non-zero exactly when some byte of x is zero. */
static inline word_t fd_bytes(word_t w)
{
    const word_t ones = (word_t)-1 / 0xFFu;
    w ^= ones * 0xFDu;
    return (w - ones) & ~w & (ones << 7);
}

/* The word at @p src + @p k copied to @p dst + @p k; its FD bytes. */
static inline word_t copy_word(uint8_t *dst, const uint8_t *src, size_t k)
{
    word_t w;
    memcpy(&w, src + k, sizeof w);
    memcpy(dst + k, &w, sizeof w);
    return fd_bytes(w);
}

/* copy_finds_fd() of a block that is not one or two words long: byte by byte. */
static bool copy_bytes_finds_fd(uint8_t *dst, const uint8_t *src, size_t n)
{
    bool fd = false;
    for (size_t k = 0u; k < n; k++) {
        dst[k] = src[k];
        fd = fd || src[k] == 0xFDu;
    }
    return fd;
}

/*
 * Copy @p n bytes from @p src to @p dst, and say whether one of them is 0xFD,
 * the byte a stuffing pattern FF FF FD needs (then dxl_has_stuffing_pattern()
 * tells). A block of one to two words goes as its first and its last word
 * (they may overlap); no byte past @p n is read or written.
 */
static inline bool copy_finds_fd(uint8_t *dst, const uint8_t *src, size_t n)
{
    if (n >= sizeof(word_t) && n <= 2u * sizeof(word_t)) {
        return (copy_word(dst, src, 0u) | copy_word(dst, src, n - sizeof(word_t))) != 0u;
    }
    return copy_bytes_finds_fd(dst, src, n);
}

/*
 * The usual case of a healthy bus: the answers expected next, whole and plain,
 * one after the other from the start of @p d (@p n bytes), with nothing
 * buffered in @p p. Each is counted as dxl_parser_feed() would count it (the
 * same parser stats, nothing left to release) and recorded as
 * dxl_sync_read_accept() would record it, but without the parser's general
 * search: only the packet ids[next] sends is looked for. The parser's state
 * does not change within the run, so it is checked once. Returns the bytes
 * taken (whole answers); it stops at the first bytes that are anything else
 * (an echo, noise, a servo out of turn, an error answer of another length, a
 * cut packet, a stuffed one), which dxl_parser_feed() then sees as before.
 * The data row of an answer it stops at, or of an error answer, may have been
 * written: rows are read only under their valid bit.
 */
/* Not inlined into dxl_sync_read_feed: on its own the per-answer loops keep
 * their state in registers (inlined, the parser's fallback around them made
 * the compiler spill it to the stack on every answer). */
__attribute__((noinline)) static size_t take_expected(dxl_sync_read_t *sr, dxl_parser_t *p, const uint8_t *d, size_t n)
{
    const size_t n_data = sr->length;
    const size_t length = 2u + n_data + DXL_CRC_SIZE; /* INST, ERR, the data, the CRC */
    const size_t need = DXL_HEADER_SIZE + length;
    if (p->len != 0u || p->release != 0u || length > dxl_parser_max_length(p) ||
        !(p->settings.accept & DXL_ACCEPT_STATUS)) {
        return 0u;
    }
    /* Bytes 4-7 of the status expected: ID, LEN (2, LE), INST; the ID goes in per answer. */
    const uint32_t id_len_inst = ((uint32_t)length << 8) | ((uint32_t)DXL_INST_STATUS << 24);
    const unsigned first = sr->next;
    const size_t fit = n / need; /* whole answers in d */
    const unsigned stop = sr->n_ids - first < fit ? sr->n_ids : (unsigned)(first + fit);
    /* Two passes, each with few values live, which then stay in registers:
     * the headers and the CRCs (a call each), then the data and the error
     * bytes; the masks follow, at once unless an answer has an error. */
    unsigned good = first;
    for (const uint8_t *a = d; good < stop; good++, a += need) {
        if (ciqr_le_get_u32(a) != 0x00FDFFFFu || ciqr_le_get_u32(a + 4) != (id_len_inst | sr->ids[good]) ||
            (uint16_t)dxl_crc_run(DXL_CRC_AFTER_HEADER, a + DXL_HEADER_START_SIZE,
                                  need - DXL_CRC_SIZE - DXL_HEADER_START_SIZE) != ciqr_le_get_u16(a + need - DXL_CRC_SIZE)) {
            break;
        }
    }
    unsigned i = first;
    unsigned errors = 0u; /* the error bytes or'ed: zero on a healthy bus */
    for (const uint8_t *a = d; i < good; i++, a += need) {
        /* A stuffing pattern needs an FD after FF FF inside INST..PARAM; INST
         * is 0x55, so the FD is in the data. */
        if (copy_finds_fd(sr->data[i], a + DXL_HEADER_SIZE + 2u, n_data) &&
            dxl_has_stuffing_pattern(a + DXL_HEADER_SIZE, length - DXL_CRC_SIZE)) {
            break;
        }
        sr->error[i] = a[DXL_HEADER_SIZE + 1u];
        errors |= a[DXL_HEADER_SIZE + 1u];
    }
    /* dxl_sync_read_accept() of each status taken, from ids[k] of the requested length. */
    const uint32_t taken = (uint32_t)(((uint64_t)1u << i) - ((uint64_t)1u << first));
    sr->answered |= taken;
    if (errors == 0u) {
        sr->valid |= taken;
        sr->alerts &= ~taken;
    } else {
        for (unsigned k = first; k < i; k++) {
            const uint32_t bit = 1u << k;
            const uint8_t error = sr->error[k];
            sr->alerts = DXL_ERROR_IS_ALERT(error) ? sr->alerts | bit : sr->alerts & ~bit;
            sr->valid = DXL_ERROR_NUMBER(error) != 0u ? sr->valid & ~bit : sr->valid | bit;
        }
    }
    sr->next = (uint8_t)i;
    const size_t off = (size_t)(i - first) * need;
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
        if (off == len && p->len == 0u && p->release == 0u) {
            return CIQR_OK; /* all taken, nothing held: dxl_parser_feed() would find nothing */
        }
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
    /* Nothing held (the usual end of a healthy read): no flush to try. */
    while ((p->len != 0u || p->release != 0u) && dxl_parser_flush(p, &pkt) == CIQR_OK) {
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
