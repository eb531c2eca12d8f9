/*
 * Joint limits and validation of kinematic settings.
 */
#include "kin.h"

#include "ciqr_fcmp.h"
#include "ciqr_le.h"

#include <math.h>
#include <stddef.h>

/* One leg's limits, repeated for the four legs (see kin.h for the reasons). */
#define LEG_MIN_DEG -60.0f, -90.0f, -140.0f
#define LEG_MAX_DEG 60.0f, 90.0f, 90.0f

const kin_limits_t kin_limits_default = {
    .min_deg = {LEG_MIN_DEG, LEG_MIN_DEG, LEG_MIN_DEG, LEG_MIN_DEG},
    .max_deg = {LEG_MAX_DEG, LEG_MAX_DEG, LEG_MAX_DEG, LEG_MAX_DEG},
};

ciqr_err_t kin_geom_check(const kin_geom_t *geom)
{
    if (geom == NULL) {
        return CIQR_ERR_ARG;
    }
    const float len[3] = {geom->a1_m, geom->a2_m, geom->a3_m};
    for (int i = 0; i < 3; ++i) {
        if (!isfinite(len[i]) || !(len[i] > 0.0f)) {
            return CIQR_ERR_RANGE;
        }
    }
    if (!isfinite(geom->hip_keepout_m) || !(geom->hip_keepout_m >= 0.0f)) {
        return CIQR_ERR_RANGE;
    }
    return CIQR_OK;
}

ciqr_err_t kin_limits_check(const kin_limits_t *lim)
{
    if (lim == NULL) {
        return CIQR_ERR_ARG;
    }
    for (int i = 0; i < CIQR_NUM_JOINTS; ++i) {
        const float lo = lim->min_deg[i];
        const float hi = lim->max_deg[i];
        /* written so that NaN fails every comparison */
        if (!(lo >= KIN_SERVO_MIN_DEG && hi <= KIN_SERVO_MAX_DEG && lo <= hi)) {
            return CIQR_ERR_RANGE;
        }
    }
    return CIQR_OK;
}

uint16_t kin_clamp_deg(const kin_limits_t *lim, float q_deg[CIQR_NUM_JOINTS])
{
    if (lim == NULL || q_deg == NULL) {
        return 0u;
    }
    /* Every tick, every joint: the compares through ciqr_fcmp.h (a limit is
     * never NaN: kin_limits_check), no soft-float call each on the M3. */
    uint16_t clamped = 0u;
    for (unsigned i = 0u; i < CIQR_NUM_JOINTS; ++i) {
        const float v = q_deg[i];
        const float out = kin_clamp_joint_deg(lim, i, v);
        /* Changed: NaN, or moved to a limit (strictly beyond it, so other bits). */
        if (ciqr_f32_is_nan(v) || ciqr_le_f32_bits(out) != ciqr_le_f32_bits(v)) {
            clamped |= (uint16_t)(1u << i);
        }
        q_deg[i] = out;
    }
    return clamped;
}
