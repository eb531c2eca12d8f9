/*
 * Message codec (README sections 4 and 5): the field rules, by hand, and the
 * codecs that are not one fixed layout (QTABLE, EVENT). The fixed-layout
 * codecs and the dispatch by type are generated from link_schema.json into
 * link_msgs.inc (tools/gen_link.py), included at the end: every decoder checks
 * the length first, then the fields in payload order, so the first offending
 * field decides the error; every encoder applies the same rules, so a peer
 * never receives what it would reject. The Python messages
 * (host/ciqr_host/link/messages.py) are generated from the same schema.
 */
#include <string.h>

#include "link.h"
#include "ciqr_fcmp.h"
#include "ciqr_le.h"

#define OK CIQR_OK

static link_result_t result(size_t len, ciqr_err_t err)
{
    link_result_t r;
    r.len = err == OK ? len : 0u;
    r.err = err;
    return r;
}

/* ---- field rules --------------------------------------------------------- */

static ciqr_err_t check_mode(uint8_t mode)
{
    return mode < (uint8_t)LINK_MODE_COUNT ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t check_legs(uint8_t legs)
{
    return (legs & (uint8_t)~LINK_LEG_MASK_ALL) == 0u ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t check_joints(uint32_t joints)
{
    return (joints & ~(uint32_t)LINK_JOINT_MASK_ALL) == 0u ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t check_reset_reason(uint8_t reason)
{
    return reason <= (uint8_t)LINK_RESET_UNKNOWN ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t check_pos_source(uint8_t source)
{
    return source <= (uint8_t)LINK_POS_SIMULATOR ? OK : CIQR_ERR_RANGE;
}

static int printable(uint8_t c)
{
    return c >= 0x20u && c <= 0x7Eu;
}

/*
 * string[n] on the wire from a C string in a char[n + 1] field. The scan stops
 * at n + 1 characters, so an unterminated field is an error, never an overread.
 */
static ciqr_err_t put_str(uint8_t *dst, const char *src, size_t n)
{
    size_t len = 0;
    while (len <= n && src[len] != '\0') {
        if (!printable((uint8_t)src[len])) {
            return CIQR_ERR_FORMAT;
        }
        len++;
    }
    if (len > n) {
        return CIQR_ERR_FORMAT;
    }
    memcpy(dst, src, len);
    memset(dst + len, 0, n - len);
    return OK;
}

/* string[n] from the wire into a char[n + 1] field, always NUL-terminated. */
static ciqr_err_t get_str(char *dst, const uint8_t *src, size_t n)
{
    size_t len = 0;
    while (len < n && src[len] != 0u) {
        if (!printable(src[len])) {
            return CIQR_ERR_FORMAT;
        }
        len++;
    }
    for (size_t i = len; i < n; i++) {
        if (src[i] != 0u) {
            return CIQR_ERR_FORMAT; /* text after the terminator: a drifted layout */
        }
    }
    memcpy(dst, src, len);
    dst[len] = '\0';
    return OK;
}

/* ---- typed values ---------------------------------------------------------- */

static int value_type_valid(uint8_t type)
{
    return type < (uint8_t)LINK_VALUE_COUNT;
}

/* The data word of a value of @p type, RANGE if it cannot be that type. */
static ciqr_err_t word_to_wire(uint8_t type, link_word_t w, uint32_t *out)
{
    switch (type) {
    case LINK_VALUE_BOOL: *out = w.b ? 1u : 0u; return OK;
    case LINK_VALUE_U8: *out = w.u8; return OK;
    case LINK_VALUE_U16: *out = w.u16; return OK;
    case LINK_VALUE_U32: *out = w.u32; return OK;
    case LINK_VALUE_I32: *out = (uint32_t)w.i32; return OK;
    case LINK_VALUE_F32:
        *out = ciqr_le_f32_bits(w.f32);
        return ciqr_le_f32_bits_finite(*out) ? OK : CIQR_ERR_RANGE;
    default: return CIQR_ERR_TYPE;
    }
}

static ciqr_err_t word_from_wire(uint8_t type, uint32_t u, link_word_t *w)
{
    switch (type) {
    case LINK_VALUE_BOOL:
        if (u > 1u) {
            return CIQR_ERR_RANGE;
        }
        w->b = u != 0u;
        return OK;
    case LINK_VALUE_U8:
        if (u > 0xFFu) {
            return CIQR_ERR_RANGE;
        }
        w->u8 = (uint8_t)u;
        return OK;
    case LINK_VALUE_U16:
        if (u > 0xFFFFu) {
            return CIQR_ERR_RANGE;
        }
        w->u16 = (uint16_t)u;
        return OK;
    case LINK_VALUE_U32: w->u32 = u; return OK;
    case LINK_VALUE_I32: w->i32 = ciqr_le_i32_from_u32(u); return OK;
    case LINK_VALUE_F32:
        if (!ciqr_le_f32_bits_finite(u)) {
            return CIQR_ERR_RANGE;
        }
        w->f32 = ciqr_le_f32_from_bits(u);
        return OK;
    default: return CIQR_ERR_TYPE;
    }
}

/* a <= b for two valid words of @p type. */
static int word_le(uint8_t type, link_word_t a, link_word_t b)
{
    switch (type) {
    case LINK_VALUE_BOOL: return (a.b ? 1 : 0) <= (b.b ? 1 : 0);
    case LINK_VALUE_U8: return a.u8 <= b.u8;
    case LINK_VALUE_U16: return a.u16 <= b.u16;
    case LINK_VALUE_U32: return a.u32 <= b.u32;
    case LINK_VALUE_I32: return a.i32 <= b.i32;
    default: return a.f32 <= b.f32;
    }
}

static ciqr_err_t put_value(uint8_t *p, const link_value_t *v)
{
    if (!value_type_valid(v->type)) {
        return CIQR_ERR_TYPE;
    }
    uint32_t u = 0;
    const ciqr_err_t err = word_to_wire(v->type, v->as, &u);
    p[0] = v->type;
    ciqr_le_put_u32(p + 1, u);
    return err;
}

static ciqr_err_t get_value(const uint8_t *p, link_value_t *v)
{
    if (!value_type_valid(p[0])) {
        return CIQR_ERR_TYPE;
    }
    v->type = p[0];
    return word_from_wire(p[0], ciqr_le_get_u32(p + 1), &v->as);
}

static ciqr_err_t check_value_type(uint8_t type)
{
    return value_type_valid(type) ? OK : CIQR_ERR_TYPE;
}

/* The data word of a value of @p type onto the wire (written even when RANGE). */
static ciqr_err_t put_word(uint8_t *p, uint8_t type, link_word_t w)
{
    uint32_t u = 0;
    const ciqr_err_t err = word_to_wire(type, w, &u);
    ciqr_le_put_u32(p, u);
    return err;
}

/* ---- the schema's generic checks ('min', 'max', 'not', reserved bits) -------- */

static ciqr_err_t check_min(uint32_t v, uint32_t min)
{
    return v >= min ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t check_max(uint32_t v, uint32_t max)
{
    return v <= max ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t check_not(int32_t v, int32_t forbidden)
{
    return v != forbidden ? OK : CIQR_ERR_RANGE;
}

/* Reserved bits (outside @p mask) set: FORMAT. */
static ciqr_err_t check_mask(uint32_t v, uint32_t mask)
{
    return (v & ~mask) == 0u ? OK : CIQR_ERR_FORMAT;
}

/* ---- rules between fields (the schema's 'then'), run at the later field ------- */

/* The index/name selector of PARAM_GET and PARAM_SET. */
static ciqr_err_t rule_selector(uint16_t index, const char *name)
{
    const int by_name = index == LINK_PARAM_BY_NAME;
    const int has_name = name[0] != '\0';
    return by_name == has_name ? OK : CIQR_ERR_FORMAT;
}

static ciqr_err_t rule_index_below_count(uint16_t index, uint16_t count)
{
    return index < count ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t rule_min_le_max(uint8_t type, link_word_t lo, link_word_t hi)
{
    return word_le(type, lo, hi) ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t rule_default_within(uint8_t type, link_word_t lo, link_word_t hi, link_word_t def)
{
    return word_le(type, lo, def) && word_le(type, def, hi) ? OK : CIQR_ERR_RANGE;
}

/* Shorthands that keep each codec readable: stop at the first error. */
#define TRY(expr)                    \
    do {                             \
        const ciqr_err_t e_ = (expr); \
        if (e_ != OK) {              \
            return e_;               \
        }                            \
    } while (0)

#define TRY_ENC(expr)                  \
    do {                               \
        const ciqr_err_t e_ = (expr);  \
        if (e_ != OK) {                \
            return result(0u, e_);     \
        }                              \
    } while (0)

/* NULL and buffer checks shared by the fixed-length encoders. */
#define ENC_PROLOGUE(msg, buf, cap, need)                        \
    do {                                                         \
        if ((msg) == NULL || (buf) == NULL) {                    \
            return result(0u, CIQR_ERR_ARG);                     \
        }                                                        \
        if ((cap) < (need)) {                                    \
            return result(0u, CIQR_ERR_NO_SPACE);                \
        }                                                        \
    } while (0)

#define DEC_PROLOGUE(payload, len, out, need)                    \
    do {                                                         \
        if ((out) == NULL || ((payload) == NULL && (len) > 0u)) { \
            return CIQR_ERR_ARG;                                 \
        }                                                        \
        if ((len) != (need)) {                                   \
            return CIQR_ERR_FORMAT;                              \
        }                                                        \
    } while (0)

/* ---- Q-table ---------------------------------------------------------------------- */

link_result_t link_qtable_encode(const link_qtable_t *m, uint8_t *buf, size_t cap)
{
    if (m == NULL || buf == NULL) {
        return result(0u, CIQR_ERR_ARG);
    }
    if (m->len > LINK_QTABLE_MAX_LEN) {
        return result(0u, CIQR_ERR_FORMAT);
    }
    const size_t need = 2u + (size_t)m->len;
    if (cap < need) {
        return result(0u, CIQR_ERR_NO_SPACE);
    }
    ciqr_le_put_u16(buf, m->len);
    memcpy(buf + 2, m->blob, m->len);
    return result(need, OK);
}

ciqr_err_t link_qtable_decode(const uint8_t *p, size_t len, link_qtable_t *m)
{
    if (m == NULL || (p == NULL && len > 0u)) {
        return CIQR_ERR_ARG;
    }
    if (len < 2u) {
        return CIQR_ERR_FORMAT;
    }
    const uint16_t n = ciqr_le_get_u16(p);
    if ((size_t)n + 2u != len || n > LINK_QTABLE_MAX_LEN) {
        return CIQR_ERR_FORMAT;
    }
    m->len = n;
    memcpy(m->blob, p + 2, n);
    return OK;
}

/* ---- damage library: LIBRARY and LIBRARY_SET (a key byte, then a blob like QTABLE's) ---- */

link_result_t link_library_encode(const link_library_t *m, uint8_t *buf, size_t cap)
{
    if (m == NULL || buf == NULL) {
        return result(0u, CIQR_ERR_ARG);
    }
    if (m->len > LINK_LIBRARY_MAX_LEN) {
        return result(0u, CIQR_ERR_FORMAT);
    }
    const size_t need = 3u + (size_t)m->len;
    if (cap < need) {
        return result(0u, CIQR_ERR_NO_SPACE);
    }
    buf[0] = m->key;
    ciqr_le_put_u16(buf + 1, m->len);
    memcpy(buf + 3, m->blob, m->len);
    return result(need, OK);
}

ciqr_err_t link_library_decode(const uint8_t *p, size_t len, link_library_t *m)
{
    if (m == NULL || (p == NULL && len > 0u)) {
        return CIQR_ERR_ARG;
    }
    if (len < 3u) {
        return CIQR_ERR_FORMAT;
    }
    const uint16_t n = ciqr_le_get_u16(p + 1);
    if ((size_t)n + 3u != len || n > LINK_LIBRARY_MAX_LEN) {
        return CIQR_ERR_FORMAT;
    }
    m->key = p[0];
    m->len = n;
    memcpy(m->blob, p + 3, n);
    return OK;
}

/* ---- stream messages -------------------------------------------------------------------- */

/* A finite float onto the wire; RANGE for Inf/NaN. */
static ciqr_err_t put_finite(uint8_t *p, float f)
{
    const uint32_t u = ciqr_le_f32_bits(f);
    ciqr_le_put_u32(p, u);
    return ciqr_le_f32_bits_finite(u) ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t get_finite(const uint8_t *p, float *f)
{
    const uint32_t u = ciqr_le_get_u32(p);
    *f = ciqr_le_f32_from_bits(u);
    return ciqr_le_f32_bits_finite(u) ? OK : CIQR_ERR_RANGE;
}

static ciqr_err_t check_fix_source(uint8_t source)
{
    return source == (uint8_t)LINK_POS_EXTERNAL || source == (uint8_t)LINK_POS_SIMULATOR ? OK : CIQR_ERR_RANGE;
}

/* ---- firmware -> host ---------------------------------------------------------------------- */

/* The arg and detail rules of each event code (README 4.16). */
static ciqr_err_t check_event(uint8_t code, uint8_t arg, uint32_t detail)
{
    switch (code) {
    case LINK_EVENT_BOOT: return check_reset_reason(arg);
    case LINK_EVENT_MODE_CHANGED: return check_mode(arg);
    case LINK_EVENT_ARMED_CHANGED: return arg <= 1u ? OK : CIQR_ERR_RANGE;
    case LINK_EVENT_SERVO_FAULT:
    case LINK_EVENT_SERVO_RECOVERED: return arg >= 1u && arg <= CIQR_NUM_JOINTS ? OK : CIQR_ERR_RANGE;
    case LINK_EVENT_DAMAGE_CHANGED:
        TRY(check_legs(arg));
        return check_joints(detail);
    case LINK_EVENT_LEARNING_FINISHED:
    case LINK_EVENT_PARAMS_LOADED: return OK;
    case LINK_EVENT_LOG: return arg <= LINK_LOG_ERROR ? OK : CIQR_ERR_RANGE;
    case LINK_EVENT_LIBRARY_TABLE: return OK; /* arg a damage key, detail a slot: ctrl's to check */
    default: return CIQR_ERR_RANGE;
    }
}

link_result_t link_event_encode(const link_event_t *m, uint8_t *buf, size_t cap)
{
    if (m == NULL || buf == NULL) {
        return result(0u, CIQR_ERR_ARG);
    }
    TRY_ENC(check_event(m->code, m->arg, m->detail));
    size_t n = 0;
    while (n <= LINK_EVENT_TEXT_MAX_LEN && m->text[n] != '\0') {
        if (!printable((uint8_t)m->text[n])) {
            return result(0u, CIQR_ERR_FORMAT);
        }
        n++;
    }
    if (n > LINK_EVENT_TEXT_MAX_LEN) {
        return result(0u, CIQR_ERR_FORMAT);
    }
    if (cap < LINK_EVENT_MIN_LEN + n) {
        return result(0u, CIQR_ERR_NO_SPACE);
    }
    ciqr_le_put_u32(buf, m->time_ms);
    buf[4] = m->code;
    buf[5] = m->arg;
    ciqr_le_put_u32(buf + 6, m->detail);
    memcpy(buf + LINK_EVENT_MIN_LEN, m->text, n);
    return result(LINK_EVENT_MIN_LEN + n, OK);
}

ciqr_err_t link_event_decode(const uint8_t *p, size_t len, link_event_t *m)
{
    if (m == NULL || (p == NULL && len > 0u)) {
        return CIQR_ERR_ARG;
    }
    if (len < LINK_EVENT_MIN_LEN || len > LINK_EVENT_MIN_LEN + LINK_EVENT_TEXT_MAX_LEN) {
        return CIQR_ERR_FORMAT;
    }
    m->time_ms = ciqr_le_get_u32(p);
    m->code = p[4];
    m->arg = p[5];
    m->detail = ciqr_le_get_u32(p + 6);
    TRY(check_event(m->code, m->arg, m->detail));
    const size_t n = len - LINK_EVENT_MIN_LEN;
    for (size_t i = 0; i < n; i++) {
        if (!printable(p[LINK_EVENT_MIN_LEN + i])) {
            return CIQR_ERR_FORMAT;
        }
    }
    memcpy(m->text, p + LINK_EVENT_MIN_LEN, n);
    m->text[n] = '\0';
    return OK;
}

/* ---- the generated codecs and dispatch --------------------------------------------------------- */

#include "link_msgs.inc"

/* ---- units -------------------------------------------------------------------------------------- */

int16_t link_cdeg_from_deg(float deg)
{
    /* The compares through ciqr_fcmp.h: no soft-float call each on the
     * Cortex-M3 (24 of these per telemetry frame). */
    if (ciqr_f32_is_nan(deg)) {
        return LINK_CDEG_INVALID;
    }
    const float c = deg * 100.0f;
    if (ciqr_f32_ge(c, 32766.5f)) {
        return INT16_MAX;
    }
    if (ciqr_f32_le(c, -32766.5f)) {
        return (int16_t)-INT16_MAX;
    }
    /* Truncation of c +- 0.5 rounds half away from zero; c is in int16 range here. */
    return (int16_t)(ciqr_f32_ge(c, 0.0f) ? c + 0.5f : c - 0.5f);
}

float link_deg_from_cdeg(int16_t cdeg)
{
    if (cdeg == LINK_CDEG_INVALID) {
        return ciqr_le_f32_from_bits(0x7FC00000u); /* quiet NaN */
    }
    return (float)cdeg / 100.0f;
}
