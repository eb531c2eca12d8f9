/*
 * The application's parameter table and how a change takes effect.
 *
 * The table is indexed by ctrl_param_t (designated initialisers), so code
 * reads a value as c->pval[CTRL_P_...] without a lookup. Bounds are the
 * domain of each module that consumes the value (qlearn's settings ranges,
 * gait's "period > 0"), so a value the table accepts never makes a module
 * refuse its settings; the few cross-parameter rules (eps_min <= epsilon,
 * crawl.leg 0..3 or 255) are checked in ctrl_param_apply(), which can veto.
 */
#include "ctrl_private.h"

#define F PARAMS_FLAG_DISARMED
#define R PARAMS_FLAG_REBOOT

const params_desc_t ctrl_param_table[CTRL_PARAM_COUNT] = {
    [CTRL_P_CTRL_RATE] = PARAMS_DESC_U16("ctrl.rate_hz", "Hz", 10u, 200u, 200u, 0u, "Control tick rate: gait, servo write and read"),
    [CTRL_P_TELEM_RATE] = PARAMS_DESC_U16("telem.rate_hz", "Hz", 0u, CTRL_TELEM_RATE_MAX_HZ, 10u, 0u, "Telemetry rate, 0 = off (TELEMETRY_CONFIG sets it)"),
    [CTRL_P_TROT_PERIOD] = PARAMS_DESC_F32("trot.period_s", "s", 0.2f, 5.0f, 0.8f, 0u, "Trot cycle period"),
    [CTRL_P_TROT_STRIDE] = PARAMS_DESC_F32("trot.stride_deg", "deg", -40.0f, 40.0f, 15.0f, 0u, "Trot hip-yaw stride, forward-positive"),
    [CTRL_P_TROT_LIFT] = PARAMS_DESC_F32("trot.lift_deg", "deg", 0.0f, 45.0f, 20.0f, 0u, "Trot swing lift (hip pitch)"),
    [CTRL_P_TROT_TURN] = PARAMS_DESC_F32("trot.turn_deg", "deg", -30.0f, 30.0f, 0.0f, 0u, "Trot steering, + turns left (CCW)"),
    [CTRL_P_CRAWL_PERIOD] = PARAMS_DESC_F32("crawl.period_s", "s", 0.2f, 5.0f, 0.8f, 0u, "Caterpillar crawl period"),
    [CTRL_P_CRAWL_LEG] = PARAMS_DESC_U8("crawl.leg", "", 0u, 255u, 255u, 0u, "Crawling leg 0 FL..3 RR, 255 = first working leg"),
    [CTRL_P_CRAWL_AMP2] = PARAMS_DESC_F32("crawl.amp2_deg", "deg", 0.0f, 90.0f, 40.0f, 0u, "Crawl hip-pitch amplitude (paper: 40)"),
    [CTRL_P_CRAWL_AMP3] = PARAMS_DESC_F32("crawl.amp3_deg", "deg", 0.0f, 90.0f, 40.0f, 0u, "Crawl knee amplitude (paper: 40)"),
    [CTRL_P_CRAWL_OFF3] = PARAMS_DESC_F32("crawl.off3_deg", "deg", -90.0f, 90.0f, 30.0f, 0u, "Crawl knee offset (paper: 30)"),
    [CTRL_P_MUD_PERIOD] = PARAMS_DESC_F32("mud.period_s", "s", 0.2f, 5.0f, 1.0f, 0u, "Fin cycle period T (MUD and SLMIC)"),
    [CTRL_P_MUD_HM] = PARAMS_DESC_F32("mud.h_m_deg", "deg", 0.0f, 45.0f, 25.0f, 0u, "Fin loop height h_m (MUD and SLMIC)"),
    [CTRL_P_MUD_W0] = PARAMS_DESC_F32("mud.w0_deg", "deg", 0.0f, 45.0f, 24.0f, 0u, "MUD fin width at zero yaw error"),
    [CTRL_P_MUD_K] = PARAMS_DESC_F32("mud.k", "deg/deg", 0.0f, 2.0f, 1.0f, 0u, "MUD heading gain: width change per degree of yaw error"),
    [CTRL_P_MUD_WMAX] = PARAMS_DESC_F32("mud.w_max_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "Fin width limit (MUD and SLMIC)"),
    [CTRL_P_SL_ALPHA] = PARAMS_DESC_F32("slmic.alpha", "", 0.0f, 1.0f, 0.5f, 0u, "Q-learning rate (Eq. 20)"),
    [CTRL_P_SL_GAMMA] = PARAMS_DESC_F32("slmic.gamma", "", 0.0f, 0.999f, 0.9f, 0u, "Q-learning discount per fin cycle"),
    [CTRL_P_SL_EPS] = PARAMS_DESC_F32("slmic.epsilon", "", 0.0f, 1.0f, 0.3f, 0u, "Exploration probability at step 0"),
    [CTRL_P_SL_DECAY] = PARAMS_DESC_F32("slmic.decay", "", 0.5f, 1.0f, 0.98f, 0u, "Epsilon factor per step"),
    [CTRL_P_SL_EPS_MIN] = PARAMS_DESC_F32("slmic.eps_min", "", 0.0f, 1.0f, 0.02f, 0u, "Epsilon floor (<= slmic.epsilon)"),
    [CTRL_P_SL_BASE] = PARAMS_DESC_F32("slmic.base_deg", "deg", 0.0f, 90.0f, 0.0f, 0u, "Fin width base of Eq. 21-22 (paper: 5)"),
    [CTRL_P_SL_TARGET] = PARAMS_DESC_F32("slmic.target_cm", "cm", 0.1f, 100.0f, 20.0f, 0u, "Per-cycle progress rewarded +10 (Eq. 24; <= 10 unless linear)"),
    [CTRL_P_SL_DEADBAND] = PARAMS_DESC_F32("slmic.deadband_cm", "cm", 0.0f, 9.9f, 0.0f, 0u, "Backward progress tolerated before -10"),
    [CTRL_P_SL_SEED] = PARAMS_DESC_U32("slmic.seed", "", 0u, 0xFFFFFFFFu, 1u, 0u, "Exploration seed of a fresh table"),
    [CTRL_P_SL_STEPS] = PARAMS_DESC_U32("slmic.steps", "", 0u, 10000000u, 0u, 0u, "Learning steps, then greedy and saved; 0 = never ends"),
    [CTRL_P_SL_WGAIN] = PARAMS_DESC_F32("slmic.w_gain", "", 0.1f, 10.0f, 1.0f, 0u, "Gain on the learner's fin widths (paper preset: 1)"),
    [CTRL_P_SL_STRIDE] = PARAMS_DESC_F32("slmic.stride_cm", "cm", 0.0f, 20.0f, 5.0f, 0u, "Nominal progress per fin cycle when no position fix"),
    [CTRL_P_SEQ_HOLD] = PARAMS_DESC_F32("seq.hold_s", "s", 0.001f, 65.535f, 0.2f, 0u, "Hold of each sequence action (SEQUENCE_SET sets it)"),
    [CTRL_P_F_NOREPLY] = PARAMS_DESC_U8("fault.no_reply_n", "", 1u, 255u, 8u, 0u, "Polls without a usable answer before a servo fails"),
    [CTRL_P_F_TRACK_DEG] = PARAMS_DESC_F32("fault.track_deg", "deg", 1.0f, 300.0f, 20.0f, 0u, "Tracking error that starts a tracking fault"),
    [CTRL_P_F_TRACK_MS] = PARAMS_DESC_U16("fault.track_ms", "ms", 20u, 60000u, 500u, 0u, "How long the tracking error must last"),
    [CTRL_P_F_TEMP] = PARAMS_DESC_U8("fault.temp_c", "degC", 30u, 100u, 60u, 0u, "Present temperature above which a servo fails"),
    [CTRL_P_F_AUTO] = PARAMS_DESC_BOOL("fault.auto_recover", 0u, 0u, "On a servo fault switch to fault.recover_mode"),
    [CTRL_P_F_MODE] = PARAMS_DESC_U8("fault.recover_mode", "", 0u, 6u, 5u, 0u, "Mode after a fault (link mode number, 5 = SLMIC)"),
    [CTRL_P_LINK_TIMEOUT] = PARAMS_DESC_U16("link.timeout_ms", "ms", 0u, 60000u, 2000u, 0u, "Host silence that triggers link.on_silence, 0 = never"),
    [CTRL_P_LINK_SILENCE] = PARAMS_DESC_U8("link.on_silence", "", 0u, 2u, 1u, 0u, "0 keep going, 1 stop and hold (IDLE), 2 stop and disarm"),
    [CTRL_P_MAX_SPEED] = PARAMS_DESC_F32("safety.max_speed_dps", "deg/s", 1.0f, 1000.0f, 240.0f, 0u, "Slew-rate limit of every joint command"),
    [CTRL_P_AHRS_GAIN] = PARAMS_DESC_F32("ahrs.gain", "rad/s", 0.0f, 10.0f, 0.5f, 0u, "AHRS feedback gain"),
    [CTRL_P_AHRS_REJ_G] = PARAMS_DESC_F32("ahrs.rej_g", "g", 0.0f, 2.0f, 0.15f, 0u, "AHRS accel rejection: norm error, 0 = off"),
    [CTRL_P_AHRS_REJ_DEG] = PARAMS_DESC_F32("ahrs.rej_deg", "deg", 0.0f, 180.0f, 10.0f, 0u, "AHRS accel rejection: angle to gravity, 0 = off"),
    [CTRL_P_BUS_DELAY] = PARAMS_DESC_U16("bus.return_delay_us", "us", 0u, 508u, 20u, R, "Servo Return Delay Time set at start-up"),
    [CTRL_P_BUS_TIMEOUT] = PARAMS_DESC_U16("bus.timeout_us", "us", 100u, 50000u, 3000u, 0u, "Servo bus silence that ends a read"),
    [CTRL_P_GEOMETRY] = PARAMS_DESC_U32("robot.geometry_id", "", 0u, 0xFFFFFFFFu, 0u, F, "Robot geometry id a Q-table must match (host hash)"),
    [CTRL_P_POS_TIMEOUT] = PARAMS_DESC_U16("pos.fix_timeout_ms", "ms", 50u, 60000u, 1000u, 0u, "Age after which a position fix is stale"),
    [CTRL_P_SL_A0_W1] = PARAMS_DESC_F32("slmic.a0_w1_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "SLMIC action A0: fin width term of L1 (left)"),
    [CTRL_P_SL_A0_W2] = PARAMS_DESC_F32("slmic.a0_w2_deg", "deg", 0.0f, 45.0f, 5.0f, 0u, "SLMIC action A0: fin width term of L2 (right)"),
    [CTRL_P_SL_A1_W1] = PARAMS_DESC_F32("slmic.a1_w1_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "SLMIC action A1: fin width term of L1 (left)"),
    [CTRL_P_SL_A1_W2] = PARAMS_DESC_F32("slmic.a1_w2_deg", "deg", 0.0f, 45.0f, 15.0f, 0u, "SLMIC action A1: fin width term of L2 (right)"),
    [CTRL_P_SL_A2_W1] = PARAMS_DESC_F32("slmic.a2_w1_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "SLMIC action A2: fin width term of L1 (left)"),
    [CTRL_P_SL_A2_W2] = PARAMS_DESC_F32("slmic.a2_w2_deg", "deg", 0.0f, 45.0f, 25.0f, 0u, "SLMIC action A2: fin width term of L2 (right)"),
    [CTRL_P_SL_A3_W1] = PARAMS_DESC_F32("slmic.a3_w1_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "SLMIC action A3: fin width term of L1 (left)"),
    [CTRL_P_SL_A3_W2] = PARAMS_DESC_F32("slmic.a3_w2_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "SLMIC action A3: fin width term of L2 (right)"),
    [CTRL_P_SL_A4_W1] = PARAMS_DESC_F32("slmic.a4_w1_deg", "deg", 0.0f, 45.0f, 25.0f, 0u, "SLMIC action A4: fin width term of L1 (left)"),
    [CTRL_P_SL_A4_W2] = PARAMS_DESC_F32("slmic.a4_w2_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "SLMIC action A4: fin width term of L2 (right)"),
    [CTRL_P_SL_A5_W1] = PARAMS_DESC_F32("slmic.a5_w1_deg", "deg", 0.0f, 45.0f, 15.0f, 0u, "SLMIC action A5: fin width term of L1 (left)"),
    [CTRL_P_SL_A5_W2] = PARAMS_DESC_F32("slmic.a5_w2_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "SLMIC action A5: fin width term of L2 (right)"),
    [CTRL_P_SL_A6_W1] = PARAMS_DESC_F32("slmic.a6_w1_deg", "deg", 0.0f, 45.0f, 5.0f, 0u, "SLMIC action A6: fin width term of L1 (left)"),
    [CTRL_P_SL_A6_W2] = PARAMS_DESC_F32("slmic.a6_w2_deg", "deg", 0.0f, 45.0f, 30.0f, 0u, "SLMIC action A6: fin width term of L2 (right)"),
    [CTRL_P_SL_LINEAR] = PARAMS_DESC_BOOL("slmic.reward_linear", 1u, 0u, "R_a = 10 d / slmic.target_cm, clipped (0: Eq. 24's step)"),
    [CTRL_P_SL_EPISODES] = PARAMS_DESC_BOOL("slmic.episodes", 1u, 0u, "S0/S6 end a learning episode; the heading is re-centred"),
    [CTRL_P_SL_QINIT] = PARAMS_DESC_F32("slmic.q_init", "", -100.0f, 100.0f, 20.0f, 0u, "Q-value every entry of a fresh table starts at"),
    [CTRL_P_SL_SLIP] = PARAMS_DESC_BOOL("slmic.slip_comp", 1u, 0u, "Steer the travel direction from position fixes, not the yaw"),
    [CTRL_P_AHRS_STILL_G] = PARAMS_DESC_F32("ahrs.still_g", "g", 0.0f, 1.0f, 0.1f, 0u, "AHRS still (bias learned) within this of 1 g, 0 = gyro only"),
    [CTRL_P_SL_START_OFF] = PARAMS_DESC_F32("slmic.start_off_deg", "deg", 0.0f, 24.0f, 18.0f, 0u, "Course error a new episode starts with, + and - in turn"),
    [CTRL_P_SL_EPISODE_LEN] = PARAMS_DESC_U16("slmic.episode_len", "", 0u, 10000u, 8u, 0u, "Q steps after which an episode ends anyway, 0 = at S0/S6 only"),
    [CTRL_P_MAG_HARD_X] = PARAMS_DESC_F32("mag.hard_x_ut", "uT", -1000.0f, 1000.0f, 0.0f, 0u, "Magnetometer hard-iron offset x (ciqr imu calibrate)"),
    [CTRL_P_MAG_HARD_Y] = PARAMS_DESC_F32("mag.hard_y_ut", "uT", -1000.0f, 1000.0f, 0.0f, 0u, "Magnetometer hard-iron offset y"),
    [CTRL_P_MAG_HARD_Z] = PARAMS_DESC_F32("mag.hard_z_ut", "uT", -1000.0f, 1000.0f, 0.0f, 0u, "Magnetometer hard-iron offset z"),
    [CTRL_P_MAG_SOFT_XX] = PARAMS_DESC_F32("mag.soft_xx", "", -10.0f, 10.0f, 1.0f, 0u, "Magnetometer soft-iron matrix xx (symmetric)"),
    [CTRL_P_MAG_SOFT_XY] = PARAMS_DESC_F32("mag.soft_xy", "", -10.0f, 10.0f, 0.0f, 0u, "Magnetometer soft-iron matrix xy = yx"),
    [CTRL_P_MAG_SOFT_XZ] = PARAMS_DESC_F32("mag.soft_xz", "", -10.0f, 10.0f, 0.0f, 0u, "Magnetometer soft-iron matrix xz = zx"),
    [CTRL_P_MAG_SOFT_YY] = PARAMS_DESC_F32("mag.soft_yy", "", -10.0f, 10.0f, 1.0f, 0u, "Magnetometer soft-iron matrix yy"),
    [CTRL_P_MAG_SOFT_YZ] = PARAMS_DESC_F32("mag.soft_yz", "", -10.0f, 10.0f, 0.0f, 0u, "Magnetometer soft-iron matrix yz = zy"),
    [CTRL_P_MAG_SOFT_ZZ] = PARAMS_DESC_F32("mag.soft_zz", "", -10.0f, 10.0f, 1.0f, 0u, "Magnetometer soft-iron matrix zz"),
    [CTRL_P_AHRS_MAG_REJ] = PARAMS_DESC_F32("ahrs.mag_rej_deg", "deg", 0.0f, 180.0f, 10.0f, 0u, "AHRS mag rejection: heading off the gyro's, 0 = off"),
    [CTRL_P_AHRS_MAG_FIELD] = PARAMS_DESC_F32("ahrs.mag_field", "", 0.0f, 1.0f, 0.1f, 0u, "AHRS mag disturbed: |m| off the reference by this share, 0=off"),
    [CTRL_P_AHRS_MAG_DIP] = PARAMS_DESC_F32("ahrs.mag_dip_deg", "deg", 0.0f, 180.0f, 5.0f, 0u, "AHRS mag disturbed: dip off the reference, 0 = off"),
    [CTRL_P_AHRS_MAG_RATE] = PARAMS_DESC_F32("ahrs.mag_rate_dps", "deg/s", 0.0f, 180.0f, 1.0f, 0u, "AHRS heading return rate after a mag rejection, 0 = no limit"),
    [CTRL_P_AHRS_MAG_RELEARN] = PARAMS_DESC_F32("ahrs.mag_relearn_s", "s", 0.0f, 3600.0f, 20.0f, 0u, "AHRS mag reference re-learnt after this long disturbed, 0=never"),
    [CTRL_P_F_JAM_DEG] = PARAMS_DESC_F32("fault.jam_deg", "deg", 0.5f, 90.0f, 4.0f, 0u, "Goal-present gap that starts a jam check"),
    [CTRL_P_F_JAM_MS] = PARAMS_DESC_U16("fault.jam_ms", "ms", 10u, 60000u, 40u, 0u, "How long the goal moves and the joint not"),
    [CTRL_P_F_FLAKY_N] = PARAMS_DESC_U8("fault.flaky_n", "", 0u, 16u, 2u, 0u, "Missed polls of the last 16 that fail a servo, 0 = off"),
    [CTRL_P_F_JAM_LOAD] = PARAMS_DESC_U8("fault.jam_load_pct", "%", 1u, 101u, 50u, 0u, "Present Load at which a still joint is stalled, not jammed"),
    [CTRL_P_SL_HEADING_LINEAR] = PARAMS_DESC_BOOL("slmic.heading_linear", 1u, 0u, "R_s = -10 abs(course error) / 25 deg (0: Table 3's steps)"),
    [CTRL_P_SL_EDGE_REFLEX] = PARAMS_DESC_BOOL("slmic.edge_reflex", 1u, 0u, "Past S0/S6 take the widest turn back, not the S1/S5 row"),
    [CTRL_P_LINK_BAUD] = PARAMS_DESC_U32("link.baud", "baud", 9600u, 2000000u, 115200u, R, "Host link UART rate at start-up (1000000: 200 Hz telemetry)"),
    [CTRL_P_SL_TARGET_AUTO] = PARAMS_DESC_F32("slmic.target_auto", "", 0.0f, 10.0f, 2.0f, 0u, "R_a target: this x mean cycle progress (0: slmic.target_cm)"),
};

#undef F
#undef R

uint32_t ctrl_period_us(uint32_t rate_hz)
{
    return rate_hz == 0u ? 0u : (1000000u + rate_hz / 2u) / rate_hz;
}

ciqr_err_t ctrl_params_init(ctrl_t *c)
{
    return params_init(&c->params, ctrl_param_table, CTRL_PARAM_COUNT, c->pval);
}

ahrs_settings_t ctrl_ahrs_settings(const ctrl_t *c)
{
    ahrs_settings_t s = ahrs_default_settings;
    s.gain = CTRL_PF(c, CTRL_P_AHRS_GAIN);
    s.accel_rejection_g = CTRL_PF(c, CTRL_P_AHRS_REJ_G);
    s.accel_rejection_deg = CTRL_PF(c, CTRL_P_AHRS_REJ_DEG);
    /* Standing servos hum: the simulated robot's |a| strays 0.05-0.08 g from
     * 1 g while it stands still, which the filter's 0.05 g default would take
     * for motion, so the bias would never be learned (and the heading never
     * become ready). */
    s.stationary_accel_g = CTRL_PF(c, CTRL_P_AHRS_STILL_G);
    s.mag_rejection_deg = CTRL_PF(c, CTRL_P_AHRS_MAG_REJ);
    s.mag_field_tolerance = CTRL_PF(c, CTRL_P_AHRS_MAG_FIELD);
    s.mag_dip_tolerance_deg = CTRL_PF(c, CTRL_P_AHRS_MAG_DIP);
    s.mag_recovery_dps = CTRL_PF(c, CTRL_P_AHRS_MAG_RATE);
    s.mag_relearn_s = CTRL_PF(c, CTRL_P_AHRS_MAG_RELEARN);
    /* While a gait runs the body is never still, yet a slow turn (below the
     * stationary threshold, the accelerometer quiet between footfalls) looks
     * stationary and would be learned as gyro bias: the yaw would stop following
     * the robot (seen in the simulator, case C: true yaw -23 deg, fused 0). So
     * the bias is learned only while the robot is not walking. */
    if (ctrl_gait_running(c)) {
        s.stationary_threshold_dps = 0.0f;
    }
    return s;
}

ahrs_mag_calibration_t ctrl_mag_calibration(const ctrl_t *c)
{
    const float xy = CTRL_PF(c, CTRL_P_MAG_SOFT_XY), xz = CTRL_PF(c, CTRL_P_MAG_SOFT_XZ);
    const float yz = CTRL_PF(c, CTRL_P_MAG_SOFT_YZ);
    const ahrs_mag_calibration_t cal = {
        .hard_iron_ut = {CTRL_PF(c, CTRL_P_MAG_HARD_X), CTRL_PF(c, CTRL_P_MAG_HARD_Y), CTRL_PF(c, CTRL_P_MAG_HARD_Z)},
        .soft_iron = {{CTRL_PF(c, CTRL_P_MAG_SOFT_XX), xy, xz},
                      {xy, CTRL_PF(c, CTRL_P_MAG_SOFT_YY), yz},
                      {xz, yz, CTRL_PF(c, CTRL_P_MAG_SOFT_ZZ)}},
    };
    return cal;
}

void ctrl_ahrs_refresh(ctrl_t *c)
{
    ahrs_settings_t s = ctrl_ahrs_settings(c);
    (void)ahrs_set_settings(&c->ahrs, &s); /* the parameters' bounds keep these valid */
}

bool ctrl_gait_running(const ctrl_t *c)
{
    return c->armed && c->mode != LINK_MODE_IDLE && c->mode != LINK_MODE_STAND && !c->heading_wait;
}

ql_settings_t ctrl_ql_settings(const ctrl_t *c)
{
    ql_settings_t s;
    s.alpha = CTRL_PF(c, CTRL_P_SL_ALPHA);
    s.gamma = CTRL_PF(c, CTRL_P_SL_GAMMA);
    s.epsilon = CTRL_PF(c, CTRL_P_SL_EPS);
    s.epsilon_decay = CTRL_PF(c, CTRL_P_SL_DECAY);
    s.epsilon_min = CTRL_PF(c, CTRL_P_SL_EPS_MIN);
    s.action_base_deg = CTRL_PF(c, CTRL_P_SL_BASE);
    s.distance_target_cm = CTRL_PF(c, CTRL_P_SL_TARGET);
    s.backward_deadband_cm = CTRL_PF(c, CTRL_P_SL_DEADBAND);
    s.seed = CTRL_PU(c, CTRL_P_SL_SEED);
    s.rules = (uint8_t)((CTRL_PU(c, CTRL_P_SL_LINEAR) != 0u ? QL_RULE_LINEAR_REWARD : 0u) |
                        (CTRL_PU(c, CTRL_P_SL_EPISODES) != 0u ? QL_RULE_TERMINAL_EDGES : 0u) |
                        (CTRL_PU(c, CTRL_P_SL_HEADING_LINEAR) != 0u ? QL_RULE_LINEAR_HEADING : 0u));
    return s;
}

/*
 * Make parameter @p index take effect. Returns CIQR_OK, or CIQR_ERR_RANGE to
 * veto the value (the caller restores the old one).
 */
ciqr_err_t ctrl_param_apply(ctrl_t *c, size_t index)
{
    switch (index) {
    case CTRL_P_CRAWL_LEG: {
        uint32_t leg = CTRL_PU(c, CTRL_P_CRAWL_LEG);
        return (leg < CIQR_NUM_LEGS || leg == 255u) ? CIQR_OK : CIQR_ERR_RANGE;
    }
    case CTRL_P_AHRS_GAIN:
    case CTRL_P_AHRS_REJ_G:
    case CTRL_P_AHRS_REJ_DEG:
    case CTRL_P_AHRS_STILL_G:
    case CTRL_P_AHRS_MAG_REJ:
    case CTRL_P_AHRS_MAG_FIELD:
    case CTRL_P_AHRS_MAG_DIP:
    case CTRL_P_AHRS_MAG_RATE:
    case CTRL_P_AHRS_MAG_RELEARN: {
        ahrs_settings_t s = ctrl_ahrs_settings(c);
        return ahrs_set_settings(&c->ahrs, &s) == CIQR_OK ? CIQR_OK : CIQR_ERR_RANGE;
    }
    case CTRL_P_MAG_HARD_X:
    case CTRL_P_MAG_HARD_Y:
    case CTRL_P_MAG_HARD_Z:
    case CTRL_P_MAG_SOFT_XX:
    case CTRL_P_MAG_SOFT_XY:
    case CTRL_P_MAG_SOFT_XZ:
    case CTRL_P_MAG_SOFT_YY:
    case CTRL_P_MAG_SOFT_YZ:
    case CTRL_P_MAG_SOFT_ZZ:
        /* a new calibration changes the field the AHRS sees: its reference and
         * the heading are found again from the corrected field */
        ahrs_mag_reset(&c->ahrs);
        ahrs_restart(&c->ahrs);
        return CIQR_OK;
    case CTRL_P_SL_ALPHA:
    case CTRL_P_SL_GAMMA:
    case CTRL_P_SL_EPS:
    case CTRL_P_SL_DECAY:
    case CTRL_P_SL_EPS_MIN:
    case CTRL_P_SL_BASE:
    case CTRL_P_SL_TARGET:
    case CTRL_P_SL_DEADBAND:
    case CTRL_P_SL_SEED:
    case CTRL_P_SL_LINEAR:
    case CTRL_P_SL_EPISODES:
        return ctrl_fins_apply_settings(c);
    case CTRL_P_SL_STEPS:
        /* A new goal may end learning now, or reopen it. */
        c->fin.learning_done = CTRL_PU(c, CTRL_P_SL_STEPS) != 0u &&
                               c->fin.ql.table.steps >= CTRL_PU(c, CTRL_P_SL_STEPS);
        return CIQR_OK;
    case CTRL_P_GEOMETRY:
        ctrl_fins_geometry_changed(c);
        return CIQR_OK;
    case CTRL_P_TELEM_RATE:
        ctrl_reschedule_telemetry(c);
        return CIQR_OK;
    case CTRL_P_CTRL_RATE:
        /* The next tick keeps its slot; the ones after follow the new period. */
        return CIQR_OK;
    default:
        return CIQR_OK;
    }
}

void ctrl_param_apply_all(ctrl_t *c)
{
    /* Values came through params_set/deserialize, so they are in bounds; a
     * cross-parameter veto here (a stored eps_min above epsilon written by an
     * older firmware) falls back to the defaults of the learner settings. */
    if (ctrl_param_apply(c, CTRL_P_CRAWL_LEG) != CIQR_OK) {
        (void)params_set_u32(&c->params, CTRL_P_CRAWL_LEG, ctrl_param_table[CTRL_P_CRAWL_LEG].def.u);
    }
    (void)ctrl_param_apply(c, CTRL_P_AHRS_GAIN);
    if (ctrl_fins_apply_settings(c) != CIQR_OK) {
        (void)params_set_f32(&c->params, CTRL_P_SL_EPS, ctrl_param_table[CTRL_P_SL_EPS].def.f);
        (void)params_set_f32(&c->params, CTRL_P_SL_EPS_MIN, ctrl_param_table[CTRL_P_SL_EPS_MIN].def.f);
        (void)ctrl_fins_apply_settings(c);
    }
    (void)ctrl_param_apply(c, CTRL_P_SL_STEPS);
    ctrl_fins_geometry_changed(c);
    ctrl_reschedule_telemetry(c);
}
