/*
 * Modes and the joint targets of one tick: which legs work, the gait of the
 * mode, the fold of lost legs, then slew-rate limit and joint-limit clamp.
 */
#include <math.h>
#include <string.h>

#include "ciqr_fcmp.h"
#include "ctrl_private.h"

uint16_t ctrl_damaged_joints(const ctrl_t *c)
{
    return (uint16_t)((c->damage_joints | c->sv.fault_mask) & CTRL_ALL_JOINTS);
}

uint8_t ctrl_complete_legs(const ctrl_t *c)
{
    uint16_t bad = ctrl_damaged_joints(c);
    uint8_t legs = 0u;
    for (unsigned leg = 0u; leg < CIQR_NUM_LEGS; leg++) {
        if ((c->damage_legs & GAIT_LEG_BIT(leg)) == 0u && (bad & CTRL_LEG_JOINTS(leg)) == 0u) {
            legs |= (uint8_t)GAIT_LEG_BIT(leg);
        }
    }
    return legs;
}

uint8_t ctrl_fin_legs(const ctrl_t *c)
{
    uint16_t bad = ctrl_damaged_joints(c);
    uint8_t legs = 0u;
    for (unsigned leg = 0u; leg < CIQR_NUM_LEGS; leg++) {
        /* Eq. 17-18 move the hip yaw and hip pitch; the knee only keeps the shank level. */
        uint16_t hip = (uint16_t)(0x3u << (CIQR_JOINTS_PER_LEG * leg));
        if ((c->damage_legs & GAIT_LEG_BIT(leg)) == 0u && (bad & hip) == 0u) {
            legs |= (uint8_t)GAIT_LEG_BIT(leg);
        }
    }
    return legs;
}

uint8_t ctrl_lost_legs(const ctrl_t *c) { return (uint8_t)(~ctrl_complete_legs(c) & GAIT_ALL_LEGS); }

float ctrl_yaw_err_deg(const ctrl_t *c) { return ql_wrap_deg(ahrs_get_yaw_deg(&c->ahrs) - c->heading_ref_deg); }

bool ctrl_mode_needs_heading(uint8_t mode) { return mode == LINK_MODE_MUD || mode == LINK_MODE_SLMIC; }

bool ctrl_heading_ready(const ctrl_t *c)
{
    uint32_t f = ahrs_get_flags(&c->ahrs);
    return c->imu_valid && (f & AHRS_FLAG_INITIALISING) == 0u && (f & AHRS_FLAG_BIAS_VALID) != 0u;
}

/* The crawling leg: crawl.leg if it is complete, else the first complete leg; -1 if none. */
static int crawl_leg(const ctrl_t *c, uint8_t complete)
{
    uint32_t want = CTRL_PU(c, CTRL_P_CRAWL_LEG);
    if (want < CIQR_NUM_LEGS && (complete & GAIT_LEG_BIT(want)) != 0u) {
        return (int)want;
    }
    for (unsigned leg = 0u; leg < CIQR_NUM_LEGS; leg++) {
        if ((complete & GAIT_LEG_BIT(leg)) != 0u) {
            return (int)leg;
        }
    }
    return -1;
}

bool ctrl_mode_allowed(const ctrl_t *c, uint8_t mode)
{
    switch (mode) {
    case LINK_MODE_CRAWL: {
        uint32_t want = CTRL_PU(c, CTRL_P_CRAWL_LEG);
        uint8_t complete = ctrl_complete_legs(c);
        return want < CIQR_NUM_LEGS ? (complete & GAIT_LEG_BIT(want)) != 0u : complete != 0u;
    }
    case LINK_MODE_MUD:
    case LINK_MODE_SLMIC:
        return ctrl_fin_legs(c) != 0u;
    case LINK_MODE_IDLE:
    case LINK_MODE_STAND:
    case LINK_MODE_TROT:     /* the damaged robot's baseline of Fig. 20 */
    case LINK_MODE_SEQUENCE:
        return true;
    default:
        return false;
    }
}

/* The gait of the mode starts now: phase 0, the desired heading where the robot faces. */
static void start_gait(ctrl_t *c)
{
    c->phase_us = 0u;
    c->phase_period_us = 0u;
    c->mode_time_s = 0.0f;
    c->heading_ref_deg = ahrs_get_yaw_deg(&c->ahrs);
    ctrl_fins_cancel(c);
    ctrl_ahrs_refresh(c);
}

void ctrl_set_mode(ctrl_t *c, uint8_t mode)
{
    uint8_t prev = c->mode;
    c->mode = mode;
    /* A heading-steered gait waits, standing, until the heading can be
     * trusted (ctrl.h); bias learning goes on meanwhile. */
    c->heading_wait = ctrl_mode_needs_heading(mode) && !ctrl_heading_ready(c);
    start_gait(c);
    ctrl_send_event(c, LINK_EVENT_MODE_CHANGED, mode, prev, "");
}

void ctrl_damage_changed(ctrl_t *c)
{
    ctrl_send_event(c, LINK_EVENT_DAMAGE_CHANGED, ctrl_lost_legs(c), ctrl_damaged_joints(c), "");
}

static float mode_period_s(const ctrl_t *c)
{
    switch (c->mode) {
    case LINK_MODE_TROT: return CTRL_PF(c, CTRL_P_TROT_PERIOD);
    case LINK_MODE_CRAWL: return CTRL_PF(c, CTRL_P_CRAWL_PERIOD);
    case LINK_MODE_MUD:
    case LINK_MODE_SLMIC: return CTRL_PF(c, CTRL_P_MUD_PERIOD);
    case LINK_MODE_SEQUENCE: return (float)GAIT_SEQ_ACTIONS * CTRL_PF(c, CTRL_P_SEQ_HOLD);
    default: return 0.0f;
    }
}

static void fold_others(uint8_t keep, float q[CIQR_NUM_JOINTS])
{
    for (unsigned leg = 0u; leg < CIQR_NUM_LEGS; leg++) {
        if ((keep & GAIT_LEG_BIT(leg)) == 0u) {
            gait_pose_leg(&gait_fold_default, (ciqr_leg_t)leg, q);
        }
    }
}

static void trot_targets(const ctrl_t *c, float period, float t, float q[CIQR_NUM_JOINTS])
{
    gait_trot_t s = gait_trot_default;
    /* Ramp the amplitudes over the first cycle: at t = 0 the pairs sit at the
     * ends of their strokes (gait.h). */
    float ramp = c->mode_time_s < period ? c->mode_time_s / period : 1.0f;
    s.period_s = period;
    s.stride_deg = CTRL_PF(c, CTRL_P_TROT_STRIDE) * ramp;
    s.lift_deg = CTRL_PF(c, CTRL_P_TROT_LIFT) * ramp;
    s.turn_deg = CTRL_PF(c, CTRL_P_TROT_TURN) * ramp;
    gait_trot(&s, t, q);
    fold_others(ctrl_complete_legs(c), q);
}

static void crawl_targets(const ctrl_t *c, float period, float t, float q[CIQR_NUM_JOINTS])
{
    int leg = crawl_leg(c, ctrl_complete_legs(c));
    if (leg < 0) {
        gait_fold(&gait_fold_default, q);
        return;
    }
    gait_crawl_t s = gait_crawl_default;
    s.period_s = period;
    s.link2_amp_deg = CTRL_PF(c, CTRL_P_CRAWL_AMP2);
    s.link3_amp_deg = CTRL_PF(c, CTRL_P_CRAWL_AMP3);
    s.link3_offset_deg = CTRL_PF(c, CTRL_P_CRAWL_OFF3);
    gait_crawl(&s, (ciqr_leg_t)leg, t, q);
}

static void fin_targets(ctrl_t *c, float period, float t, bool boundary, float q[CIQR_NUM_JOINTS])
{
    ctrl_fins_tick(c, boundary);
    gait_mud_t s = gait_mud_default;
    s.period_s = period;
    s.h_m_deg = CTRL_PF(c, CTRL_P_MUD_HM);
    gait_mud(&s, &c->fin.fins, ctrl_fin_legs(c), t, q);
}

/* Move each command toward its target by at most max_speed * dt, then clamp. */
static void slew_and_clamp(ctrl_t *c, const float q[CIQR_NUM_JOINTS], float dt_s)
{
    float tick_s = 1.0f / (float)CTRL_PU(c, CTRL_P_CTRL_RATE);
    float step = CTRL_PF(c, CTRL_P_MAX_SPEED) * (dt_s < 2.0f * tick_s ? dt_s : 2.0f * tick_s);
    /* The compares through ciqr_fcmp.h (no soft-float call each on the M3);
     * step is never NaN (a product of bounded parameters). Each command goes
     * into the joint limits as it is made (kin_clamp_deg(), joint by joint). */
    for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
        float cmd;
        if (!c->armed) {
            /* Limp: the command follows the joint, so ARM starts from here. */
            cmd = (c->sv.present_mask & (1u << j)) != 0u ? c->sv.present_deg[j] : q[j];
        } else {
            float d = q[j] - c->sv.cmd_deg[j];
            if (!ciqr_le_f32_bits_finite(ciqr_le_f32_bits(d))) {
                d = 0.0f;
            }
            d = ciqr_f32_gt(d, step) ? step : (ciqr_f32_lt(d, -step) ? -step : d);
            cmd = c->sv.cmd_deg[j] + d;
        }
        c->sv.cmd_deg[j] = kin_clamp_joint_deg(&kin_limits_default, j, cmd);
    }
}

void ctrl_motion_tick(ctrl_t *c, uint32_t dt_us)
{
    if (c->heading_wait && ctrl_heading_ready(c)) {
        c->heading_wait = false;
        start_gait(c);
    }
    float period = c->heading_wait ? 0.0f : mode_period_s(c);
    float dt_s = (float)dt_us * 1e-6f;
    bool boundary = false;
    uint32_t period_us = (uint32_t)(period * 1e6f + 0.5f);
    if (period_us > 0u) {
        /* The gait clock is the phase, counted in whole microseconds so that a
         * cycle is exactly period/tick ticks long. A period changed live
         * rescales it: the legs stay where they are in their cycle. */
        if (c->phase_period_us != 0u && c->phase_period_us != period_us) {
            c->phase_us = (uint32_t)((float)c->phase_us * ((float)period_us / (float)c->phase_period_us));
        }
        c->phase_period_us = period_us;
        c->phase_us += dt_us;
        if (c->phase_us >= period_us) {
            c->phase_us %= period_us;
            boundary = true;
        }
    }
    if (c->mode_time_s < 1.0e4f) {
        c->mode_time_s += dt_s; /* only the first cycle's ramp reads it */
    }
    float t = (float)c->phase_us * 1e-6f;
    float q[CIQR_NUM_JOINTS];
    switch (c->heading_wait ? (uint8_t)LINK_MODE_STAND : c->mode) {
    case LINK_MODE_STAND:
        gait_stand(&gait_stand_default, &gait_fold_default, ctrl_complete_legs(c), q);
        break;
    case LINK_MODE_TROT:
        trot_targets(c, period, t, q);
        break;
    case LINK_MODE_CRAWL:
        crawl_targets(c, period, t, q);
        break;
    case LINK_MODE_MUD:
    case LINK_MODE_SLMIC:
        fin_targets(c, period, t, boundary, q);
        break;
    case LINK_MODE_SEQUENCE:
        c->seq.hold_s = CTRL_PF(c, CTRL_P_SEQ_HOLD);
        gait_seq(&c->seq, t, q);
        fold_others(ctrl_complete_legs(c), q);
        break;
    default: /* IDLE: hold the commands where they are */
        memcpy(q, c->sv.cmd_deg, sizeof q);
        break;
    }
    memcpy(c->sv.target_deg, q, sizeof q);
    slew_and_clamp(c, q, dt_s);
}
