#include "ciqr_le.h"
#include "params.h"

#include <string.h>

#include "ciqr_crc.h"

#define FNV1A_OFFSET 0x811C9DC5u
#define FNV1A_PRIME 0x01000193u

/* The value as its 32 stored bits, whatever the type. */
static uint32_t value_bits(params_value_t v)
{
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    return bits;
}

static params_value_t value_from_bits(uint32_t bits)
{
    params_value_t v;
    memcpy(&v, &bits, sizeof v);
    return v;
}

/* Exponent all ones is an infinity or a NaN. Bit test, so no libm and no
 * -ffast-math surprises. */
static bool f32_finite(float f)
{
    uint32_t bits;
    memcpy(&bits, &f, sizeof bits);
    return ((bits >> 23) & 0xFFu) != 0xFFu;
}

/* Length of @p s if it is at most @p max chars, else max + 1 (reads <= max + 1 bytes). */
static size_t bounded_len(const char *s, size_t max)
{
    size_t n = 0u;
    while (n <= max && s[n] != '\0') {
        n++;
    }
    return n;
}

uint32_t params_name_hash(const char *name)
{
    uint32_t h = FNV1A_OFFSET;
    if (name == NULL) {
        return h;
    }
    for (const char *c = name; *c != '\0'; c++) {
        h ^= (uint8_t)*c;
        h *= FNV1A_PRIME;
    }
    return h;
}

static bool name_ok(const char *name)
{
    if (name == NULL) {
        return false;
    }
    const size_t n = bounded_len(name, PARAMS_NAME_LEN_MAX);
    if (n == 0u || n > PARAMS_NAME_LEN_MAX || name[0] < 'a' || name[0] > 'z') {
        return false;
    }
    for (size_t i = 1u; i < n; i++) {
        const char c = name[i];
        const bool ok = (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '.';
        if (!ok) {
            return false;
        }
    }
    return true;
}

static bool string_ok(const char *s, size_t max)
{
    return s != NULL && bounded_len(s, max) <= max;
}

/* Largest value of an unsigned type (bool, u8, u16, u32). */
static uint32_t unsigned_limit(uint8_t type)
{
    switch (type) {
    case PARAMS_TYPE_BOOL:
        return 1u;
    case PARAMS_TYPE_U8:
        return 0xFFu;
    case PARAMS_TYPE_U16:
        return 0xFFFFu;
    default:
        return 0xFFFFFFFFu;
    }
}

/*
 * True if @p v is within [min, max] of a validated descriptor (whose max fits
 * its type, so a u8 cannot take 0x104). NaN and infinities fail the
 * comparisons anyway; the explicit test keeps that true under -ffast-math.
 */
static bool in_bounds(const params_desc_t *d, params_value_t v)
{
    switch (d->type) {
    case PARAMS_TYPE_F32:
        return f32_finite(v.f) && v.f >= d->min.f && v.f <= d->max.f;
    case PARAMS_TYPE_I32:
        return v.i >= d->min.i && v.i <= d->max.i;
    default:
        return v.u >= d->min.u && v.u <= d->max.u;
    }
}

static ciqr_err_t check_desc(const params_desc_t *d)
{
    if (!name_ok(d->name) || !string_ok(d->unit, PARAMS_UNIT_LEN_MAX) ||
        !string_ok(d->description, PARAMS_DESC_LEN_MAX) || (d->flags & ~PARAMS_FLAGS_KNOWN) != 0u) {
        return CIQR_ERR_FORMAT;
    }
    if (d->type >= PARAMS_TYPE_COUNT) {
        return CIQR_ERR_TYPE;
    }
    bool bounds_ok;
    switch (d->type) {
    case PARAMS_TYPE_F32:
        bounds_ok = f32_finite(d->min.f) && f32_finite(d->max.f) && d->min.f <= d->max.f;
        break;
    case PARAMS_TYPE_I32:
        bounds_ok = d->min.i <= d->max.i;
        break;
    default:
        bounds_ok = d->min.u <= d->max.u && d->max.u <= unsigned_limit(d->type);
        break;
    }
    if (!bounds_ok || !in_bounds(d, d->def)) {
        return CIQR_ERR_RANGE;
    }
    return CIQR_OK;
}

ciqr_err_t params_validate_table(const params_desc_t *desc, size_t count, size_t *bad_index)
{
    if (desc == NULL || count > PARAMS_COUNT_MAX) {
        return CIQR_ERR_ARG;
    }
    for (size_t i = 0; i < count; i++) {
        ciqr_err_t err = check_desc(&desc[i]);
        if (err == CIQR_OK) {
            /* Distinct hashes imply distinct names; the blob needs the former. */
            const uint32_t h = params_name_hash(desc[i].name);
            for (size_t j = 0; j < i && err == CIQR_OK; j++) {
                if (params_name_hash(desc[j].name) == h) {
                    err = CIQR_ERR_FORMAT;
                }
            }
        }
        if (err != CIQR_OK) {
            if (bad_index != NULL) {
                *bad_index = i;
            }
            return err;
        }
    }
    return CIQR_OK;
}

static uint32_t table_hash(const params_desc_t *desc, size_t count)
{
    uint32_t crc = CIQR_CRC32_INIT;
    for (size_t i = 0; i < count; i++) {
        const params_desc_t *d = &desc[i];
        uint8_t rest[15]; /* NUL, type, flags, min, max, default */
        rest[0] = 0u;
        rest[1] = d->type;
        rest[2] = d->flags;
        ciqr_le_put_u32(&rest[3], value_bits(d->min));
        ciqr_le_put_u32(&rest[7], value_bits(d->max));
        ciqr_le_put_u32(&rest[11], value_bits(d->def));
        crc = ciqr_crc32_update(crc, (const uint8_t *)d->name, strlen(d->name));
        crc = ciqr_crc32_update(crc, rest, sizeof rest);
    }
    return crc;
}

/* Defaults into every value; true if any value changed. */
static bool apply_defaults(params_t *p)
{
    bool changed = false;
    for (size_t i = 0; i < p->count; i++) {
        changed = changed || value_bits(p->values[i]) != value_bits(p->desc[i].def);
        p->values[i] = p->desc[i].def;
    }
    return changed;
}

ciqr_err_t params_init(params_t *p, const params_desc_t *desc, size_t count, params_value_t *values)
{
    if (p == NULL || desc == NULL || values == NULL) {
        return CIQR_ERR_ARG;
    }
    const ciqr_err_t err = params_validate_table(desc, count, NULL);
    if (err != CIQR_OK) {
        return err;
    }
    p->desc = desc;
    p->values = values;
    p->count = count;
    p->table_hash = table_hash(desc, count);
    p->generation = 0u;
    p->armed = false;
    (void)apply_defaults(p);
    return CIQR_OK;
}

size_t params_count(const params_t *p)
{
    return p != NULL ? p->count : 0u;
}

const params_desc_t *params_desc(const params_t *p, size_t index)
{
    if (p == NULL || index >= p->count) {
        return NULL;
    }
    return &p->desc[index];
}

/* strcmp(a, b) == 0 as a byte loop: the only strcmp a board image would
 * link, and newlib's (word-wise, for long strings) costs 732 B of flash for
 * names of at most PARAMS_NAME_LEN_MAX bytes looked up on a host request. */
static bool names_equal(const char *a, const char *b)
{
    while (*a != '\0' && *a == *b) {
        a++;
        b++;
    }
    return *a == *b;
}

ciqr_err_t params_find(const params_t *p, const char *name, size_t *index)
{
    if (p == NULL || name == NULL || index == NULL) {
        return CIQR_ERR_ARG;
    }
    const size_t n = bounded_len(name, PARAMS_NAME_LEN_MAX);
    if (n > PARAMS_NAME_LEN_MAX) {
        return CIQR_ERR_NOT_FOUND;
    }
    for (size_t i = 0; i < p->count; i++) {
        /* Both are terminated now (the query within n + 1 bytes, as checked),
         * and the compare stops at the first difference: no read past either. */
        if (names_equal(p->desc[i].name, name)) {
            *index = i;
            return CIQR_OK;
        }
    }
    return CIQR_ERR_NOT_FOUND;
}

ciqr_err_t params_find_hash(const params_t *p, uint32_t hash, size_t *index)
{
    if (p == NULL || index == NULL) {
        return CIQR_ERR_ARG;
    }
    for (size_t i = 0; i < p->count; i++) {
        if (params_name_hash(p->desc[i].name) == hash) {
            *index = i;
            return CIQR_OK;
        }
    }
    return CIQR_ERR_NOT_FOUND;
}

uint32_t params_table_hash(const params_t *p)
{
    return p != NULL ? p->table_hash : 0u;
}

uint32_t params_generation(const params_t *p)
{
    return p != NULL ? p->generation : 0u;
}

ciqr_err_t params_get(const params_t *p, size_t index, params_value_t *value)
{
    if (p == NULL || value == NULL) {
        return CIQR_ERR_ARG;
    }
    if (index >= p->count) {
        return CIQR_ERR_NOT_FOUND;
    }
    *value = p->values[index];
    return CIQR_OK;
}

static bool is_unsigned(uint8_t type)
{
    return type == PARAMS_TYPE_BOOL || type == PARAMS_TYPE_U8 || type == PARAMS_TYPE_U16 || type == PARAMS_TYPE_U32;
}

/* Common front of the typed getters: the value if its type passes @p type_ok. */
static ciqr_err_t get_checked(const params_t *p, size_t index, bool (*type_ok)(uint8_t), params_value_t *v)
{
    const ciqr_err_t err = params_get(p, index, v);
    if (err != CIQR_OK) {
        return err;
    }
    return type_ok(p->desc[index].type) ? CIQR_OK : CIQR_ERR_TYPE;
}

static bool is_f32(uint8_t type)
{
    return type == PARAMS_TYPE_F32;
}

static bool is_i32(uint8_t type)
{
    return type == PARAMS_TYPE_I32;
}

static bool is_bool(uint8_t type)
{
    return type == PARAMS_TYPE_BOOL;
}

ciqr_err_t params_get_f32(const params_t *p, size_t index, float *value)
{
    params_value_t v;
    if (value == NULL) {
        return CIQR_ERR_ARG;
    }
    const ciqr_err_t err = get_checked(p, index, is_f32, &v);
    if (err == CIQR_OK) {
        *value = v.f;
    }
    return err;
}

ciqr_err_t params_get_i32(const params_t *p, size_t index, int32_t *value)
{
    params_value_t v;
    if (value == NULL) {
        return CIQR_ERR_ARG;
    }
    const ciqr_err_t err = get_checked(p, index, is_i32, &v);
    if (err == CIQR_OK) {
        *value = v.i;
    }
    return err;
}

ciqr_err_t params_get_u32(const params_t *p, size_t index, uint32_t *value)
{
    params_value_t v;
    if (value == NULL) {
        return CIQR_ERR_ARG;
    }
    const ciqr_err_t err = get_checked(p, index, is_unsigned, &v);
    if (err == CIQR_OK) {
        *value = v.u;
    }
    return err;
}

ciqr_err_t params_get_bool(const params_t *p, size_t index, bool *value)
{
    params_value_t v;
    if (value == NULL) {
        return CIQR_ERR_ARG;
    }
    const ciqr_err_t err = get_checked(p, index, is_bool, &v);
    if (err == CIQR_OK) {
        *value = v.u != 0u;
    }
    return err;
}

ciqr_err_t params_set(params_t *p, size_t index, params_type_t type, params_value_t value)
{
    if (p == NULL) {
        return CIQR_ERR_ARG;
    }
    if (index >= p->count) {
        return CIQR_ERR_NOT_FOUND;
    }
    const params_desc_t *d = &p->desc[index];
    if ((uint8_t)type != d->type) {
        return CIQR_ERR_TYPE;
    }
    if ((d->flags & PARAMS_FLAG_READ_ONLY) != 0u || ((d->flags & PARAMS_FLAG_DISARMED) != 0u && p->armed)) {
        return CIQR_ERR_STATE;
    }
    if (!in_bounds(d, value)) {
        return CIQR_ERR_RANGE;
    }
    if (value_bits(value) != value_bits(p->values[index])) {
        p->values[index] = value;
        p->generation++;
    }
    return CIQR_OK;
}

ciqr_err_t params_set_f32(params_t *p, size_t index, float value)
{
    params_value_t v;
    v.f = value;
    return params_set(p, index, PARAMS_TYPE_F32, v);
}

ciqr_err_t params_set_i32(params_t *p, size_t index, int32_t value)
{
    params_value_t v;
    v.i = value;
    return params_set(p, index, PARAMS_TYPE_I32, v);
}

ciqr_err_t params_set_u32(params_t *p, size_t index, uint32_t value)
{
    if (p == NULL) {
        return CIQR_ERR_ARG;
    }
    if (index >= p->count) {
        return CIQR_ERR_NOT_FOUND;
    }
    const uint8_t type = p->desc[index].type;
    if (!is_unsigned(type)) {
        return CIQR_ERR_TYPE;
    }
    params_value_t v;
    v.u = value;
    return params_set(p, index, (params_type_t)type, v);
}

void params_set_armed(params_t *p, bool armed)
{
    if (p != NULL) {
        p->armed = armed;
    }
}

ciqr_err_t params_reset(params_t *p)
{
    if (p == NULL) {
        return CIQR_ERR_ARG;
    }
    if (p->armed) {
        return CIQR_ERR_STATE;
    }
    if (apply_defaults(p)) {
        p->generation++;
    }
    return CIQR_OK;
}

static bool is_stored(const params_desc_t *d)
{
    return (d->flags & PARAMS_FLAG_READ_ONLY) == 0u;
}

ciqr_err_t params_serialize(const params_t *p, uint8_t *buf, size_t cap, size_t *len)
{
    if (p == NULL || len == NULL || (buf == NULL && cap > 0u)) {
        return CIQR_ERR_ARG;
    }
    size_t stored = 0u;
    for (size_t i = 0; i < p->count; i++) {
        stored += is_stored(&p->desc[i]) ? 1u : 0u;
    }
    const size_t need = PARAMS_BLOB_SIZE_MAX(stored);
    *len = need;
    if (cap < need) {
        return CIQR_ERR_NO_SPACE;
    }
    ciqr_le_put_u32(&buf[0], PARAMS_BLOB_MAGIC);
    buf[4] = (uint8_t)PARAMS_BLOB_VERSION;
    buf[5] = (uint8_t)PARAMS_BLOB_ENTRY_BYTES;
    ciqr_le_put_u16(&buf[6], (uint32_t)stored);
    ciqr_le_put_u32(&buf[8], p->table_hash);
    uint8_t *e = &buf[PARAMS_BLOB_HEADER_BYTES];
    for (size_t i = 0; i < p->count; i++) {
        const params_desc_t *d = &p->desc[i];
        if (!is_stored(d)) {
            continue;
        }
        ciqr_le_put_u32(&e[0], params_name_hash(d->name));
        e[4] = d->type;
        ciqr_le_put_u32(&e[5], value_bits(p->values[i]));
        e += PARAMS_BLOB_ENTRY_BYTES;
    }
    return CIQR_OK;
}

ciqr_err_t params_deserialize(params_t *p, const uint8_t *blob, size_t len, params_load_report_t *report)
{
    if (p == NULL || blob == NULL) {
        return CIQR_ERR_ARG;
    }
    if (len < PARAMS_BLOB_HEADER_BYTES) {
        return CIQR_ERR_TRUNCATED;
    }
    if (ciqr_le_get_u32(&blob[0]) != PARAMS_BLOB_MAGIC) {
        return CIQR_ERR_FORMAT;
    }
    if (blob[4] != PARAMS_BLOB_VERSION) {
        return CIQR_ERR_VERSION;
    }
    const size_t entry_size = blob[5];
    const size_t entries = ciqr_le_get_u16(&blob[6]);
    if (entry_size < PARAMS_BLOB_ENTRY_BYTES) {
        return CIQR_ERR_FORMAT;
    }
    const size_t need = PARAMS_BLOB_HEADER_BYTES + entries * entry_size;
    if (len < need) {
        return CIQR_ERR_TRUNCATED;
    }
    if (len > need) {
        return CIQR_ERR_FORMAT;
    }
    if (p->armed) {
        return CIQR_ERR_STATE;
    }
    /* Parameter-major: the first entry with a parameter's hash decides it, and
     * no per-entry bookkeeping memory is needed. */
    params_load_report_t r = {0u, 0u, 0u};
    bool changed = false;
    for (size_t i = 0; i < p->count; i++) {
        const params_desc_t *d = &p->desc[i];
        const uint32_t h = params_name_hash(d->name);
        params_value_t v = d->def;
        bool taken = false;
        for (size_t k = 0; k < entries; k++) {
            const uint8_t *e = &blob[PARAMS_BLOB_HEADER_BYTES + k * entry_size];
            if (ciqr_le_get_u32(&e[0]) != h) {
                continue;
            }
            const params_value_t stored = value_from_bits(ciqr_le_get_u32(&e[5]));
            if (e[4] == d->type && is_stored(d) && in_bounds(d, stored)) {
                v = stored;
                taken = true;
            }
            break;
        }
        if (taken) {
            r.loaded++;
        } else {
            r.defaulted++;
        }
        changed = changed || value_bits(v) != value_bits(p->values[i]);
        p->values[i] = v;
    }
    r.skipped = entries - r.loaded;
    if (changed) {
        p->generation++;
    }
    if (report != NULL) {
        *report = r;
    }
    return CIQR_OK;
}
