/**
 * @file kin.h
 * @brief Leg kinematics: DH forward kinematics (paper Table 1, Eq. 1-3),
 *        geometric inverse kinematics (Eq. 4-9, corrected), the mounting of
 *        the legs on the body, and joint limits.
 *
 * Conventions (the simulator and every other module rely on these):
 *
 * Joint angles. A joint angle is the DH angle theta_i of Table 1, so
 * q = (0, 0, 0) is the leg stretched straight out horizontally along its
 * neutral direction. Joint 0 deg is the XL-320 centre (150 deg of its
 * 0..300 deg range); the servo's own sign and any horn trim are the servo
 * driver's business, not this module's. Maths functions take radians
 * (q_rad); limits and clamping work in degrees, because gait outputs are
 * degrees.
 *
 * Leg frame. Origin on the hip-yaw axis at the height of the hip-pitch axis
 * (DH frame 0; d_1 = 0). z up along the hip-yaw axis, x along the leg's
 * neutral direction, y = z cross x. So:
 *   - q0 > 0 (hip yaw) turns the leg counter-clockwise seen from above;
 *   - q1 > 0 (hip pitch) raises link2: the foot goes UP (+z);
 *   - q2 > 0 (knee) turns link3 the same way (shank up relative to the thigh).
 * With alpha_1 = +90 deg the DH product gives
 *   x = cos(q0) (a1 + a2 cos(q1) + a3 cos(q1 + q2))          (Eq. 1)
 *   y = sin(q0) (a1 + a2 cos(q1) + a3 cos(q1 + q2))          (Eq. 2)
 *   z = a2 sin(q1) + a3 sin(q1 + q2)                         (Eq. 3 corrected)
 * The paper's printed Eq. 3 has a2 sin(q2) in place of a2 sin(q1); the DH
 * table is authoritative and this module follows it.
 *
 * Branch. The robot stands knee-up: the knee sits above the line from the
 * hip-pitch axis to the foot, which is q2 <= 0 (default stance
 * q = (0, 0, -90 deg): thigh horizontal, shank vertical, foot 0.110 m out and
 * 0.090 m below the hip). kin_ik() always returns this branch, with the foot
 * on the leg's own side of the hip-yaw axis (q0 = atan2(y, x)); a pose with
 * the foot tucked behind that axis reaches the same point as hip yaw
 * +-180 deg and is never returned.
 *
 * Body frame (ciqr_robot.h): x forward, y left, z up, origin at the centre of
 * the rectangle of hip-yaw axes at hip-pitch height. Leg i's frame is the body
 * frame turned by mount->yaw_rad[i] about z and moved to mount->hip_m[i].
 * Defaults: hips at (+-0.080, +-0.060, 0) m, neutral directions FL +45,
 * FR -45, RL +135, RR -135 deg. Hence hip yaw moves a foot fore/aft, and the
 * same q0 sign moves left and right feet in opposite x directions:
 * q0 > 0 moves FL/RL feet backward (-x) and FR/RR feet forward (+x).
 */
#ifndef KIN_H
#define KIN_H

#include <stdint.h>

#include "ciqr_err.h"
#include "ciqr_fcmp.h"
#include "ciqr_robot.h"

#define KIN_PI 3.14159265358979f
#define KIN_DEG2RAD (KIN_PI / 180.0f)
#define KIN_RAD2DEG (180.0f / KIN_PI)

/** Travel of the XL-320 about its centre: 0..300 deg with 150 deg = joint 0. */
#define KIN_SERVO_MIN_DEG (-150.0f)
#define KIN_SERVO_MAX_DEG (150.0f)

/**
 * How far (cos of the knee angle) a target may lie beyond the reach limits
 * and still be solved as the limit itself. It absorbs float rounding of a
 * stretched or folded leg (about 0.4 um of reach), nothing more.
 */
#define KIN_REACH_TOL 1e-5f

/** Leg geometry (DH link lengths of Table 1), the same for all four legs. */
typedef struct {
    float a1_m;          /**< link1: hip-yaw axis to hip-pitch axis (alpha_1 = +90 deg) */
    float a2_m;          /**< link2: hip pitch to knee (thigh) */
    float a3_m;          /**< link3: knee to foot (shank) */
    float hip_keepout_m; /**< IK refuses targets nearer than this to the hip-yaw axis:
                              hip yaw is undefined on the axis, and the hip servo is there */
} kin_geom_t;

/** a1 0.045 m, a2 0.065 m, a3 0.090 m (project values; the paper gives none), keep-out 0.010 m. */
extern const kin_geom_t kin_geom_default;

/** Where each leg's frame sits on the body. Index: ciqr_leg_t. */
typedef struct {
    float hip_m[CIQR_NUM_LEGS][3]; /**< leg frame origin (hip-yaw axis) in the body frame, m */
    float yaw_rad[CIQR_NUM_LEGS];  /**< leg frame x (neutral direction) from body x, CCW + */
} kin_mount_t;

/** Hips at the body corners (+-0.080, +-0.060, 0) m; FL +45, FR -45, RL +135, RR -135 deg. */
extern const kin_mount_t kin_mount_default;

/** Joint limits, inclusive, in degrees. Index: CIQR_JOINT_INDEX(leg, joint). */
typedef struct {
    float min_deg[CIQR_NUM_JOINTS];
    float max_deg[CIQR_NUM_JOINTS];
} kin_limits_t;

/**
 * Every leg: hip yaw [-60, 60] (the coxa stays clear of the body side and of
 * the neighbouring leg), hip pitch [-90, 90] (thigh straight down to straight
 * up), knee [-140, 90] (-140: thigh and shank brackets touch; +90: enough
 * for the caterpillar crawl, which swings the knee to +70).
 */
extern const kin_limits_t kin_limits_default;

/**
 * Validate a geometry: link lengths finite and > 0, keep-out finite and >= 0.
 * @return CIQR_OK, CIQR_ERR_ARG for NULL, CIQR_ERR_RANGE otherwise.
 */
ciqr_err_t kin_geom_check(const kin_geom_t *geom);

/**
 * Validate limits: finite, min <= max, inside the XL-320 travel
 * [KIN_SERVO_MIN_DEG, KIN_SERVO_MAX_DEG].
 * @return CIQR_OK, CIQR_ERR_ARG for NULL, CIQR_ERR_RANGE otherwise.
 */
ciqr_err_t kin_limits_check(const kin_limits_t *lim);

/**
 * One standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha), row-major 4x4.
 * Angles in rad, lengths in m. NULL @p t does nothing.
 */
void kin_dh(float theta_rad, float d_m, float a_m, float alpha_rad, float t[16]);

/**
 * Forward kinematics: foot position in the leg frame, m, from joint angles in
 * rad (the product of the three DH transforms of Table 1 applied to the
 * origin). NULL arguments do nothing; non-finite angles give non-finite output.
 */
void kin_fk(const kin_geom_t *geom, const float q_rad[CIQR_JOINTS_PER_LEG], float p_m[3]);

/**
 * Inverse kinematics, knee-up branch (q2 <= 0): joint angles in rad that put
 * the foot at @p p_m (leg frame, m). Geometric, after Eq. 4-9 with these
 * corrections: L1 = a1 (not a1 cos q0: L_leg is measured in the leg's own
 * vertical plane), atan2 in place of atan for the quadrants, and the knee
 * q2 = gamma - 180 deg where gamma = acos(B) is the knee's interior angle
 * (the paper's 90 - gamma counts from a right-angled knee, in the other
 * sense). Results are in (-pi, pi].
 *
 * @p lim may be NULL: no joint-limit check. On any error @p q_rad is untouched.
 * @return CIQR_OK;
 *         CIQR_ERR_ARG for NULL @p geom/@p p_m/@p q_rad, a bad geometry or leg;
 *         CIQR_ERR_UNREACHABLE for a non-finite target, one within
 *           hip_keepout_m of the hip-yaw axis, or one farther than a2 + a3 or
 *           nearer than |a2 - a3| from the hip-pitch axis;
 *         CIQR_ERR_RANGE if the solution breaks @p lim for leg @p leg.
 */
ciqr_err_t kin_ik(const kin_geom_t *geom, const kin_limits_t *lim, ciqr_leg_t leg,
                  const float p_m[3], float q_rad[CIQR_JOINTS_PER_LEG]);

/**
 * Leg frame -> body frame for leg @p leg (m). NULL arguments or a bad leg do
 * nothing. @p p_body_m may alias @p p_leg_m.
 */
void kin_leg_to_body(const kin_mount_t *mount, ciqr_leg_t leg, const float p_leg_m[3],
                     float p_body_m[3]);

/**
 * Body frame -> leg frame for leg @p leg (m); the inverse of
 * kin_leg_to_body(). NULL arguments or a bad leg do nothing. May alias.
 */
void kin_body_to_leg(const kin_mount_t *mount, ciqr_leg_t leg, const float p_body_m[3],
                     float p_leg_m[3]);

/**
 * Foot position of leg @p leg in the body frame, m, from its joint angles in
 * rad. NULL arguments or a bad leg do nothing.
 */
void kin_fk_body(const kin_geom_t *geom, const kin_mount_t *mount, ciqr_leg_t leg,
                 const float q_rad[CIQR_JOINTS_PER_LEG], float p_body_m[3]);

/**
 * kin_ik() for a foot target given in the body frame.
 * @return as kin_ik(); CIQR_ERR_ARG also for NULL @p mount. @p q_rad is
 *         untouched on error.
 */
ciqr_err_t kin_ik_body(const kin_geom_t *geom, const kin_mount_t *mount, const kin_limits_t *lim,
                       ciqr_leg_t leg, const float p_body_m[3], float q_rad[CIQR_JOINTS_PER_LEG]);

/**
 * Clamp 12 joint targets (degrees, index CIQR_JOINT_INDEX) into @p lim in
 * place. A NaN target becomes 0 deg (the servo centre) clamped into its
 * limits, so a bad gait value never reaches a servo. @p lim is one that
 * kin_limits_check() accepts (no NaN limit).
 * @return bit i set for each joint i that was changed (0: nothing clamped);
 *         0 and nothing done for NULL arguments.
 */
uint16_t kin_clamp_deg(const kin_limits_t *lim, float q_deg[CIQR_NUM_JOINTS]);

/**
 * kin_clamp_deg() of joint @p i alone: @p v (deg) into @p lim's range, a NaN
 * as 0 deg. For a loop that makes the targets one by one (the firmware's
 * slew limit) and clamps each as it goes; kin_clamp_deg() runs it per joint.
 */
static inline float kin_clamp_joint_deg(const kin_limits_t *lim, unsigned i, float v)
{
    if (ciqr_f32_is_nan(v)) {
        v = 0.0f; /* the servo centre, then into the limits like any other value */
    }
    if (ciqr_f32_lt(v, lim->min_deg[i])) {
        return lim->min_deg[i];
    }
    return ciqr_f32_gt(v, lim->max_deg[i]) ? lim->max_deg[i] : v;
}

#endif /* KIN_H */
