/*
 * The host link: frames in, one answer per request (README 3.2), stream
 * messages acknowledged only on ACK_REQ or error (3.3), and the unsolicited
 * TELEMETRY and EVENT frames. Every frame is built in place in c->tx_buf
 * (payload at LINK_FRAME_PAYLOAD_OFFSET, zero copy). A request's decoded
 * fields live in c->scratch.msg: handlers copy what they need before they
 * send anything, because a TIME_STEP or a save may reuse the scratch.
 */
#include <string.h>

#include "ciqr_config.h"
#include "ctrl_private.h"

/* Link bytes handled per poll at most, so a flood cannot starve the ticks. */
#define LINK_BYTES_PER_POLL 1024u

#define PAYLOAD(c) ((c)->tx_buf + LINK_FRAME_PAYLOAD_OFFSET)
#define PAYLOAD_CAP (CTRL_TX_BUF_LEN - LINK_FRAME_PAYLOAD_OFFSET - LINK_CRC_LEN - 1u)

/*
 * Firmware time in ms (TELEMETRY/EVENT time_ms, the base of POSITION_FIX):
 * hal_time_us() / 1000 from boot, carried on past the microsecond counter's
 * 71.6-minute wrap (every poll calls this, far more often than that).
 */
uint32_t ctrl_time_ms(ctrl_t *c)
{
    uint32_t now = hal_time_us();
    uint32_t d = now - c->clock_us;
    if (d >= 1000u) { /* else nothing changes: a second call in the same millisecond */
        c->clock_ms += d / 1000u;
        c->clock_us = now - d % 1000u;
    }
    return c->clock_ms;
}

/* Frame the payload already in place and queue it. */
static void send_frame(ctrl_t *c, uint8_t type, uint16_t seq, uint8_t flags, link_result_t payload)
{
    if (payload.err != CIQR_OK) {
        return;
    }
    link_result_t r = link_frame_encode(type, seq, flags, PAYLOAD(c), payload.len, c->tx_buf, sizeof c->tx_buf);
    if (r.err != CIQR_OK) {
        return;
    }
    if (c->tx_broken) {
        /* The last frame went out cut short: end it so this one is not glued on. */
        static const uint8_t delimiter = 0u;
        if (hal_link_write(&delimiter, 1u) != 1u) {
            c->tx_dropped++;
            return;
        }
        c->tx_broken = false;
    }
    size_t n = hal_link_write(c->tx_buf, r.len);
    if (n < r.len) {
        c->tx_dropped++;
        c->tx_broken = n > 0u;
    }
}

static void send_ack(ctrl_t *c, uint8_t type, uint16_t seq, ciqr_err_t err, uint32_t detail)
{
    link_ack_t a;
    a.type = type;
    a.err = (uint8_t)err;
    a.detail = detail;
    send_frame(c, LINK_MSG_ACK, seq, 0u, link_ack_encode(&a, PAYLOAD(c), PAYLOAD_CAP));
}

static void copy_text(char *dst, size_t cap, const char *src)
{
    size_t n = 0u;
    if (src != NULL) {
        while (n + 1u < cap && src[n] != '\0') {
            dst[n] = src[n];
            n++;
        }
    }
    dst[n] = '\0';
}

void ctrl_send_event(ctrl_t *c, uint8_t code, uint8_t arg, uint32_t detail, const char *text)
{
    link_event_t e;
    e.time_ms = ctrl_time_ms(c);
    e.code = code;
    e.arg = arg;
    e.detail = detail;
    copy_text(e.text, sizeof e.text, text);
    send_frame(c, LINK_MSG_EVENT, c->event_seq++, 0u, link_event_encode(&e, PAYLOAD(c), PAYLOAD_CAP));
}

void ctrl_send_log(ctrl_t *c, uint8_t level, const char *text) { ctrl_send_event(c, LINK_EVENT_LOG, level, 0u, text); }

static uint32_t board_flags(const ctrl_t *c)
{
    return hal_board_flags() | c->flags | (ctrl_heading_ready(c) ? CTRL_FLAG_HEADING_READY : 0u) |
           (c->heading_wait ? CTRL_FLAG_HEADING_WAIT : 0u);
}

void ctrl_send_telemetry(ctrl_t *c)
{
    link_telemetry_t t;
    memset(&t, 0, sizeof t);
    /* Frames that catch up (ctrl_run_due) may leave in the same millisecond:
     * the later is stamped one ms on, so every frame's time_ms is its own and
     * the log's times rise (at most a few ms ahead while a catch-up lasts). */
    const uint32_t now_ms = ctrl_time_ms(c);
    t.time_ms = (int32_t)(now_ms - c->telem_last_ms) > 0 ? now_ms : c->telem_last_ms + 1u;
    c->telem_last_ms = t.time_ms;
    t.imu_time_us = c->imu.time_us;
    t.mode = c->mode;
    t.armed = c->armed;
    t.mag_valid = c->imu_valid && c->imu.has_mag;
    t.lockstep = (hal_board_flags() & HAL_FLAG_LOCKSTEP) != 0u;
    t.imu_injected = c->imu_injected;
    t.heading_ready = ctrl_heading_ready(c);
    t.heading_wait = c->heading_wait;
    t.course_fix = ctrl_course_from_fixes(c);
    t.damaged_legs = ctrl_lost_legs(c);
    t.pos_source = c->pos.source;
    t.damaged_joints = ctrl_damaged_joints(c);
    t.servo_responding = c->sv.responding;
    t.servo_fault = c->sv.fault_mask;
    for (unsigned i = 0u; i < 3u; i++) {
        t.gyro_dps[i] = c->imu.gyro_dps[i];
        t.accel_g[i] = c->imu.accel_g[i];
        t.mag_ut[i] = c->imu.mag_ut[i];
    }
    ahrs_euler_t e = ahrs_get_euler(&c->ahrs);
    t.roll_deg = e.roll_deg;
    t.ahrs_flags = ahrs_get_flags(&c->ahrs);
    ahrs_get_bias_dps(&c->ahrs, t.gyro_bias_dps);
    t.bias_confidence = ahrs_get_bias_confidence(&c->ahrs);
    t.mag_state = (uint8_t)ahrs_get_mag_state(&c->ahrs);
    t.pitch_deg = e.pitch_deg;
    t.yaw_deg = e.yaw_deg;
    t.pos_x_m = c->pos.x_m;
    t.pos_y_m = c->pos.y_m;
    bool fins = c->mode == LINK_MODE_MUD || c->mode == LINK_MODE_SLMIC;
    t.slmic_state = c->mode == LINK_MODE_SLMIC ? c->fin.state : LINK_SLMIC_NONE;
    t.slmic_action = c->mode == LINK_MODE_SLMIC ? c->fin.action : LINK_SLMIC_NONE;
    t.slmic_reward = c->fin.reward;
    t.slmic_step = c->fin.ql.table.steps;
    t.wm1_deg = fins ? c->fin.fins.w_m_deg[0] : 0.0f;
    t.wm2_deg = fins ? c->fin.fins.w_m_deg[1] : 0.0f;
    for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
        uint16_t bit = (uint16_t)(1u << j);
        t.goal_cdeg[j] = (c->sv.goal_mask & bit) != 0u ? link_cdeg_from_deg(c->sv.cmd_deg[j]) : LINK_CDEG_INVALID;
        t.present_cdeg[j] =
            (c->sv.present_mask & bit) != 0u ? link_cdeg_from_deg(c->sv.present_deg[j]) : LINK_CDEG_INVALID;
    }
    link_stats_t st = link_decoder_stats(&c->dec);
    t.loop_overruns = (uint16_t)c->overruns;
    t.rx_crc = (uint16_t)st.crc;
    t.rx_cobs = (uint16_t)st.cobs;
    t.rx_oversize = (uint16_t)st.oversize;
    t.rx_short = (uint16_t)st.too_short;
    t.rx_version = (uint16_t)st.version;
    t.tx_dropped = (uint16_t)c->tx_dropped;
    send_frame(c, LINK_MSG_TELEMETRY, c->telem_seq++, 0u, link_telemetry_encode(&t, PAYLOAD(c), PAYLOAD_CAP));
}

/* ---- parameter values <-> link words ---------------------------------------------- */

static link_word_t to_word(uint8_t type, params_value_t v)
{
    link_word_t w;
    memset(&w, 0, sizeof w);
    switch (type) {
    case PARAMS_TYPE_BOOL: w.b = v.u != 0u; break;
    case PARAMS_TYPE_U8: w.u8 = (uint8_t)v.u; break;
    case PARAMS_TYPE_U16: w.u16 = (uint16_t)v.u; break;
    case PARAMS_TYPE_I32: w.i32 = v.i; break;
    case PARAMS_TYPE_F32: w.f32 = v.f; break;
    default: w.u32 = v.u; break;
    }
    return w;
}

static params_value_t from_value(const link_value_t *lv)
{
    params_value_t v;
    switch (lv->type) {
    case LINK_VALUE_BOOL: v.u = lv->as.b ? 1u : 0u; break;
    case LINK_VALUE_U8: v.u = lv->as.u8; break;
    case LINK_VALUE_U16: v.u = lv->as.u16; break;
    case LINK_VALUE_I32: v.i = lv->as.i32; break;
    case LINK_VALUE_F32: v.f = lv->as.f32; break;
    default: v.u = lv->as.u32; break;
    }
    return v;
}

/* Table index of a PARAM_GET/PARAM_SET reference. */
static ciqr_err_t find_param(const ctrl_t *c, const link_param_ref_t *ref, size_t *index)
{
    if (ref->index != LINK_PARAM_BY_NAME) {
        *index = ref->index;
        return ref->index < CTRL_PARAM_COUNT ? CIQR_OK : CIQR_ERR_NOT_FOUND;
    }
    return params_find(&c->params, ref->name, index);
}

/* ---- requests ------------------------------------------------------------------- */

/* What a handler decided: an ACK with err/detail, unless it answered itself. */
typedef struct {
    ciqr_err_t err;
    uint32_t detail;
    bool answered;
} reply_t;

static reply_t ok(void)
{
    reply_t r = {CIQR_OK, 0u, false};
    return r;
}

static reply_t refuse(ciqr_err_t err, uint32_t detail)
{
    reply_t r = {err, detail, false};
    return r;
}

static reply_t answered(void)
{
    reply_t r = {CIQR_OK, 0u, true};
    return r;
}

static reply_t on_info(ctrl_t *c, uint16_t seq)
{
    link_info_t m;
    memset(&m, 0, sizeof m);
    m.protocol_version = LINK_PROTOCOL_VERSION;
    m.fw_major = CIQR_FW_VERSION_MAJOR;
    m.fw_minor = CIQR_FW_VERSION_MINOR;
    m.fw_patch = CIQR_FW_VERSION_PATCH;
    copy_text(m.board, sizeof m.board, hal_board_name());
    m.uptime_ms = ctrl_time_ms(c) - c->boot_ms;
    m.mode = c->mode;
    m.armed = c->armed;
    m.damaged_legs = ctrl_lost_legs(c);
    m.reset_reason = (uint8_t)hal_reset_reason();
    m.damaged_joints = ctrl_damaged_joints(c);
    m.servo_responding = c->sv.responding;
    m.servo_fault = c->sv.fault_mask;
    m.param_count = CTRL_PARAM_COUNT;
    m.param_hash = params_table_hash(&c->params);
    m.reset_detail = hal_fault_detail();
    m.board_flags = board_flags(c);
    m.telemetry_rate_hz = (uint16_t)CTRL_PU(c, CTRL_P_TELEM_RATE);
    send_frame(c, LINK_MSG_INFO, seq, 0u, link_info_encode(&m, PAYLOAD(c), PAYLOAD_CAP));
    return answered();
}

static reply_t on_param_desc(ctrl_t *c, uint16_t seq)
{
    uint16_t index = c->scratch.msg.as.param_desc_req.index;
    const params_desc_t *d = params_desc(&c->params, index);
    if (d == NULL) {
        return refuse(CIQR_ERR_NOT_FOUND, 0u);
    }
    link_param_desc_t m;
    memset(&m, 0, sizeof m);
    m.index = index;
    m.count = CTRL_PARAM_COUNT;
    m.type = d->type;
    m.flags = d->flags;
    m.min_value = to_word(d->type, d->min);
    m.max_value = to_word(d->type, d->max);
    m.default_value = to_word(d->type, d->def);
    copy_text(m.name, sizeof m.name, d->name);
    copy_text(m.unit, sizeof m.unit, d->unit);
    copy_text(m.description, sizeof m.description, d->description);
    send_frame(c, LINK_MSG_PARAM_DESC, seq, 0u, link_param_desc_encode(&m, PAYLOAD(c), PAYLOAD_CAP));
    return answered();
}

static reply_t on_param_get(ctrl_t *c, uint16_t seq)
{
    size_t index = 0u;
    if (find_param(c, &c->scratch.msg.as.param_get, &index) != CIQR_OK) {
        return refuse(CIQR_ERR_NOT_FOUND, 0u);
    }
    link_param_value_t m;
    m.index = (uint16_t)index;
    m.value.type = ctrl_param_table[index].type;
    m.value.as = to_word(m.value.type, c->pval[index]);
    send_frame(c, LINK_MSG_PARAM_VALUE, seq, 0u, link_param_value_encode(&m, PAYLOAD(c), PAYLOAD_CAP));
    return answered();
}

static reply_t on_param_set(ctrl_t *c)
{
    link_param_set_t m = c->scratch.msg.as.param_set;
    link_param_ref_t ref;
    ref.index = m.index;
    memcpy(ref.name, m.name, sizeof ref.name);
    size_t index = 0u;
    if (find_param(c, &ref, &index) != CIQR_OK) {
        return refuse(CIQR_ERR_NOT_FOUND, LINK_PARAM_BY_NAME);
    }
    params_value_t old = c->pval[index];
    ciqr_err_t err = params_set(&c->params, index, (params_type_t)m.value.type, from_value(&m.value));
    if (err == CIQR_OK && ctrl_param_apply(c, index) != CIQR_OK) {
        /* Vetoed by a rule across parameters: the old value stays, and applies again. */
        (void)params_set(&c->params, index, (params_type_t)m.value.type, old);
        (void)ctrl_param_apply(c, index);
        err = CIQR_ERR_RANGE;
    }
    return refuse(err, (uint32_t)index);
}

static reply_t on_param_save(ctrl_t *c)
{
    if (c->armed) {
        return refuse(CIQR_ERR_STATE, 0u);
    }
    ciqr_err_t err = ctrl_params_save(c);
    if (err == CIQR_OK) {
        c->flags &= ~CTRL_FLAG_PARAMS_DEFAULT; /* what runs is now what flash holds */
    }
    return refuse(err, 0u);
}

static reply_t on_param_reset(ctrl_t *c)
{
    ciqr_err_t err = params_reset(&c->params);
    if (err == CIQR_OK) {
        ctrl_param_apply_all(c);
    }
    return refuse(err, 0u);
}

static reply_t on_qtable_get(ctrl_t *c, uint16_t seq)
{
    link_qtable_t *m = &c->scratch.msg.as.qtable; /* QTABLE_GET had no payload: the scratch is free */
    size_t len = 0u;
    ciqr_err_t err = ql_export(&c->fin.ql.table, m->blob, sizeof m->blob, &len);
    if (err != CIQR_OK) {
        return refuse(err, 0u);
    }
    m->len = (uint16_t)len;
    send_frame(c, LINK_MSG_QTABLE, seq, 0u, link_qtable_encode(m, PAYLOAD(c), PAYLOAD_CAP));
    return answered();
}

static reply_t on_qtable_set(ctrl_t *c)
{
    if (ctrl_fins_learning(c)) {
        return refuse(CIQR_ERR_STATE, 0u);
    }
    const link_qtable_t *m = &c->scratch.msg.as.qtable;
    return refuse(ctrl_fins_import(c, m->blob, m->len), 0u);
}

static reply_t on_library_get(ctrl_t *c, uint16_t seq)
{
    const uint8_t key = c->scratch.msg.as.library_get.key;
    link_library_t *m = &c->scratch.msg.as.library; /* the key is read: the scratch is free */
    size_t len = 0u;
    ciqr_err_t err = key == LINK_LIBRARY_KEY_INDEX ? ctrl_library_index(c, m->blob, sizeof m->blob, &len)
                                                   : ctrl_library_get(c, key, m->blob, sizeof m->blob, &len);
    if (err != CIQR_OK) {
        return refuse(err, 0u);
    }
    m->key = key;
    m->len = (uint16_t)len;
    send_frame(c, LINK_MSG_LIBRARY, seq, 0u, link_library_encode(m, PAYLOAD(c), PAYLOAD_CAP));
    return answered();
}

static reply_t on_library_set(ctrl_t *c)
{
    if (c->armed) {
        return refuse(CIQR_ERR_STATE, 0u); /* a flash erase stalls the CPU (store.h) */
    }
    const link_library_t *m = &c->scratch.msg.as.library;
    return refuse(ctrl_library_set(c, m->key, m->blob, m->len), 0u);
}

static reply_t on_qtable_save(ctrl_t *c)
{
    if (c->armed) {
        return refuse(CIQR_ERR_STATE, 0u);
    }
    c->fin.save_pending = false;
    ciqr_err_t err = ctrl_qtable_save(c);
    if (err == CIQR_OK) {
        c->flags &= ~CTRL_FLAG_QTABLE_DEFAULT;
    }
    return refuse(err == CIQR_OK ? CIQR_OK : CIQR_ERR_FLASH, 0u);
}

static reply_t on_mode_set(ctrl_t *c)
{
    uint8_t mode = c->scratch.msg.as.mode_set.mode;
    if (!ctrl_mode_allowed(c, mode)) {
        return refuse(CIQR_ERR_STATE, c->mode);
    }
    ctrl_set_mode(c, mode); /* the same mode again restarts it */
    return ok();
}

static reply_t on_damage_set(ctrl_t *c)
{
    link_damage_t m = c->scratch.msg.as.damage_set;
    if (m.legs != c->damage_legs || m.joints != c->damage_joints) {
        /* A joint the host declares failed is left limp, like a detected fault. */
        ctrl_servo_limp(c, (uint16_t)(m.joints & ~c->damage_joints));
        c->damage_legs = m.legs;
        c->damage_joints = m.joints;
        ctrl_damage_changed(c);
    }
    return ok();
}

static reply_t on_sequence_set(ctrl_t *c)
{
    const link_sequence_t *m = &c->scratch.msg.as.sequence_set;
    for (unsigned k = 0u; k < LINK_SEQUENCE_STEPS; k++) {
        for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
            float deg = link_deg_from_cdeg(m->angle_cdeg[k][j]);
            if (!(deg >= kin_limits_default.min_deg[j] && deg <= kin_limits_default.max_deg[j])) {
                return refuse(CIQR_ERR_RANGE, 0u);
            }
        }
    }
    for (unsigned k = 0u; k < LINK_SEQUENCE_STEPS; k++) {
        for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
            c->seq.ang_deg[j][k] = link_deg_from_cdeg(m->angle_cdeg[k][j]);
        }
    }
    /* step_ms is 1..65535 (the decoder checked): always inside seq.hold_s. */
    (void)params_set_f32(&c->params, CTRL_P_SEQ_HOLD, (float)m->step_ms * 0.001f);
    return ok();
}

static reply_t on_telemetry_config(ctrl_t *c)
{
    uint16_t rate = c->scratch.msg.as.telemetry_config.rate_hz;
    if (rate > CTRL_TELEM_RATE_MAX_HZ) {
        return refuse(CIQR_ERR_RANGE, CTRL_TELEM_RATE_MAX_HZ);
    }
    (void)params_set_u32(&c->params, CTRL_P_TELEM_RATE, rate);
    ctrl_reschedule_telemetry(c);
    return ok();
}

static reply_t on_position_fix(ctrl_t *c)
{
    link_position_fix_t m = c->scratch.msg.as.position_fix;
    if (m.quality == 0u) {
        return ok(); /* tracking lost: keep the last position */
    }
    c->pos.x_m = m.x_m;
    c->pos.y_m = m.y_m;
    c->pos.source = m.source;
    c->pos.have_fix = true;
    c->pos.fix_rx_us = hal_time_us();
    if (m.heading_valid) {
        c->pos.yaw_offset_deg = ql_wrap_deg(m.heading_deg - ahrs_get_yaw_deg(&c->ahrs));
    }
    return ok();
}

static reply_t on_sensor_inject(ctrl_t *c)
{
    const link_sensor_inject_t *m = &c->scratch.msg.as.sensor_inject;
    if (c->imu_valid && c->imu_injected && (int32_t)(m->time_us - c->imu.time_us) <= 0) {
        return ok(); /* not newer: a retried frame */
    }
    hal_imu_sample_t s;
    s.time_us = m->time_us;
    s.has_mag = m->mag_valid;
    for (unsigned i = 0u; i < 3u; i++) {
        s.gyro_dps[i] = m->gyro_dps[i];
        s.accel_g[i] = m->accel_g[i];
        s.mag_ut[i] = m->mag_ut[i];
    }
    ctrl_feed_imu(c, &s, true);
    return ok();
}

static reply_t on_time_step(ctrl_t *c, uint16_t seq)
{
    uint32_t advance = c->scratch.msg.as.time_step.advance_us;
    if (c->have_step_seq && seq == c->step_seq) {
        return refuse(hal_time_advance(0u), hal_time_us()); /* a retry: acknowledged, not repeated */
    }
    ciqr_err_t err = ctrl_time_step(c, advance);
    if (err == CIQR_OK) {
        c->have_step_seq = true;
        c->step_seq = seq;
    }
    return refuse(err, hal_time_us());
}

static reply_t dispatch(ctrl_t *c, uint8_t type, uint16_t seq)
{
    switch (type) {
    case LINK_MSG_INFO_REQ: return on_info(c, seq);
    case LINK_MSG_PARAM_DESC_REQ: return on_param_desc(c, seq);
    case LINK_MSG_PARAM_GET: return on_param_get(c, seq);
    case LINK_MSG_PARAM_SET: return on_param_set(c);
    case LINK_MSG_PARAM_SAVE: return on_param_save(c);
    case LINK_MSG_PARAM_RESET: return on_param_reset(c);
    case LINK_MSG_QTABLE_GET: return on_qtable_get(c, seq);
    case LINK_MSG_QTABLE_SET: return on_qtable_set(c);
    case LINK_MSG_QTABLE_SAVE: return on_qtable_save(c);
    case LINK_MSG_LIBRARY_GET: return on_library_get(c, seq);
    case LINK_MSG_LIBRARY_SET: return on_library_set(c);
    case LINK_MSG_MODE_SET: return on_mode_set(c);
    case LINK_MSG_ARM: {
        ciqr_err_t err = ctrl_arm(c);
        return refuse(err, err == CIQR_OK ? 0u : c->mode);
    }
    case LINK_MSG_DISARM: ctrl_disarm(c, LINK_ARM_CAUSE_COMMAND); return ok();
    case LINK_MSG_DAMAGE_SET: return on_damage_set(c);
    case LINK_MSG_SEQUENCE_SET: return on_sequence_set(c);
    case LINK_MSG_TELEMETRY_CONFIG: return on_telemetry_config(c);
    case LINK_MSG_POSITION_FIX: return on_position_fix(c);
    case LINK_MSG_SENSOR_INJECT: return on_sensor_inject(c);
    case LINK_MSG_TIME_STEP: return on_time_step(c, seq);
    default: return refuse(CIQR_ERR_UNKNOWN, 0u);
    }
}

static bool is_stream(uint8_t type) { return type >= 0x20u && type <= 0x2Fu; }

static void handle_frame(ctrl_t *c, const link_frame_t *f)
{
    uint8_t type = f->type;
    uint16_t seq = f->seq;
    bool ack_req = (f->flags & LINK_FLAG_ACK_REQ) != 0u;
    c->last_rx_us = hal_time_us();
    c->silent = false;
    /* Firmware -> host types are not requests, whatever they carry (CIQR_ERR_UNKNOWN). */
    ciqr_err_t err = link_request_decode(type, f->payload, f->payload_len, &c->scratch.msg);
    if (err != CIQR_OK) {
        send_ack(c, type, seq, err, type == LINK_MSG_PARAM_SET ? LINK_PARAM_BY_NAME : 0u);
        return;
    }
    reply_t r = dispatch(c, type, seq);
    if (r.answered) {
        return;
    }
    if (!is_stream(type) || ack_req || r.err != CIQR_OK) {
        send_ack(c, type, seq, r.err, r.detail);
    }
}

void ctrl_link_service(ctrl_t *c)
{
    uint8_t chunk[64];
    size_t budget = LINK_BYTES_PER_POLL;
    while (budget > 0u) {
        size_t n = hal_link_read(chunk, budget < sizeof chunk ? budget : sizeof chunk);
        if (n == 0u) {
            return;
        }
        budget -= n;
        size_t off = 0u;
        while (off < n) {
            link_frame_t f;
            link_feed_result_t r = link_decoder_feed(&c->dec, chunk + off, n - off, &f);
            if (r.consumed == 0u) {
                break;
            }
            off += r.consumed;
            if (r.rx == LINK_RX_FRAME) {
                handle_frame(c, &f);
            }
        }
    }
}
