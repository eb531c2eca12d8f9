/**
 * @file ciqr_fcmp.h
 * @brief Float compares for the per-tick loops, cheap on every core.
 *
 * On a core without an FPU (__SOFTFP__: the OpenCM9.04's Cortex-M3, soft
 * float) every float compare is a call into the compiler's library, and a
 * control tick makes a few hundred of them (goal clamps, joint limits, slew,
 * fault thresholds, telemetry). There the compares are made on integer keys
 * that order floats exactly as IEEE 754 compares them (ciqr_f32_order), so
 * the decisions are the same, in a few integer instructions. Where an FPU
 * compares (every other core, the host) the plain float compare is used.
 * Operands must not be NaN; test for NaN first with ciqr_f32_is_nan().
 */
#ifndef CIQR_FCMP_H
#define CIQR_FCMP_H

#include <stdbool.h>
#include <stdint.h>

#include "ciqr_le.h"

/*
 * An integer that orders floats as IEEE 754 compares them, for any two that
 * are not NaN (-0 and +0 come out equal, as they compare): a < b exactly when
 * ciqr_f32_order(a) < ciqr_f32_order(b), and so for <=, ==, >=, >.
 */
static inline int32_t ciqr_f32_order(float f)
{
    const uint32_t u = ciqr_le_f32_bits(f);
    return (u & 0x80000000u) != 0u ? -(int32_t)(u & 0x7FFFFFFFu) : (int32_t)u;
}

/* NaN, on the bits (no soft-float compare on a core without an FPU). */
static inline bool ciqr_f32_is_nan(float f)
{
#if defined(__SOFTFP__)
    return (ciqr_le_f32_bits(f) & 0x7FFFFFFFu) > 0x7F800000u;
#else
    return f != f;
#endif
}

/* a < b and a > b of two floats that are not NaN (see the file comment). */
static inline bool ciqr_f32_lt(float a, float b)
{
#if defined(__SOFTFP__)
    return ciqr_f32_order(a) < ciqr_f32_order(b);
#else
    return a < b;
#endif
}

static inline bool ciqr_f32_gt(float a, float b) { return ciqr_f32_lt(b, a); }

/* a <= b and a >= b of two floats that are not NaN. */
static inline bool ciqr_f32_le(float a, float b) { return !ciqr_f32_lt(b, a); }

static inline bool ciqr_f32_ge(float a, float b) { return !ciqr_f32_lt(a, b); }

#endif /* CIQR_FCMP_H */
