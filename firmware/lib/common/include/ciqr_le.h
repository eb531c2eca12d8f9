/**
 * @file ciqr_le.h
 * @brief Little-endian field access, byte by byte, for every format the
 *        firmware writes (link frames, stored records, table blobs), so no
 *        format depends on the compiler's struct layout, alignment or the
 *        target's byte order. Floats are IEEE-754 binary32.
 */
#ifndef CIQR_LE_H
#define CIQR_LE_H

#include <stdint.h>
#include <string.h>

static inline void ciqr_le_put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static inline void ciqr_le_put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static inline uint16_t ciqr_le_get_u16(const uint8_t *p)
{
    return (uint16_t)((uint16_t)p[0] | (uint16_t)((uint16_t)p[1] << 8));
}

static inline uint32_t ciqr_le_get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

/* Two's complement by value, not by cast, so it is defined for every input. */
static inline void ciqr_le_put_i16(uint8_t *p, int16_t v)
{
    ciqr_le_put_u16(p, (uint16_t)v);
}

static inline int16_t ciqr_le_get_i16(const uint8_t *p)
{
    const uint16_t u = ciqr_le_get_u16(p);
    return (u & 0x8000u) ? (int16_t)(-(int32_t)(uint16_t)(~u) - 1) : (int16_t)u;
}

static inline int32_t ciqr_le_i32_from_u32(uint32_t u)
{
    return (u & 0x80000000u) ? -(int32_t)(~u) - 1 : (int32_t)u;
}

/* memcpy is the one portable way to reinterpret float bits; it compiles to a move. */
static inline uint32_t ciqr_le_f32_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static inline float ciqr_le_f32_from_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static inline void ciqr_le_put_f32(uint8_t *p, float f)
{
    ciqr_le_put_u32(p, ciqr_le_f32_bits(f));
}

static inline float ciqr_le_get_f32(const uint8_t *p)
{
    return ciqr_le_f32_from_bits(ciqr_le_get_u32(p));
}

/* Exponent all ones is Inf or NaN; checked on the bits so no libm is needed. */
static inline int ciqr_le_f32_bits_finite(uint32_t u)
{
    return (u & 0x7F800000u) != 0x7F800000u;
}

#endif /* CIQR_LE_H */
