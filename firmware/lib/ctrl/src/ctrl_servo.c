/*
 * The servo bus: discovery, torque on/off, the tick's one sync write and one
 * sync read, and fault detection (rules in ctrl.h). Every packet is built in
 * c->tx_buf and every reply read back into it: once hal_bus_write() has
 * returned the instruction bytes are no longer needed.
 */
#include <math.h>

#include "ciqr_le.h"
#include "ctrl_private.h"

#define CTRL_BUS_BAUD 1000000u
/* Offsets in the 14-byte block read from Present Position(37). */
#define OFF_SPEED (39u - CTRL_READ_ADDR)
#define OFF_LOAD (41u - CTRL_READ_ADDR)
#define OFF_TEMPERATURE (46u - CTRL_READ_ADDR)
#define OFF_HW_ERROR (50u - CTRL_READ_ADDR)
/* Wire size of one servo's status in the tick's sync read (no stuffing). */
#define STATUS_BYTES(n_params) (DXL_HEADER_SIZE + 2u + (n_params) + DXL_CRC_SIZE)
#define REPROBE_PERIOD_US 200000u
/* Movement that counts for the jam rule (deg): about 3 XL-320 ticks, above
 * the encoder's one-tick jitter. */
#define CTRL_JAM_MOVE_DEG 1.0f
/* Present Speed (0.111 rpm units) below which the servo says it stands still: 1.1 rpm, 6.7 deg/s. */
#define CTRL_JAM_STILL_SPEED 10
/* Polls of the intermittent rule's window (bits of miss_history). */
#define FLAKY_WINDOW 16u
/* XL-320 Hardware Error Status bit used to report the firmware's own over-temperature trip. */
#define XL320_HW_OVERHEATING 0x02u

static const dxl_model_t *const k_model = &dxl_model_xl320;

static void poll(ctrl_t *c, uint16_t mask, uint32_t now_us);

static uint8_t servo_id(unsigned joint) { return (uint8_t)(joint + 1u); }

uint16_t ctrl_drive_mask(const ctrl_t *c)
{
    return (uint16_t)(CTRL_ALL_JOINTS & ~c->sv.fault_mask & ~c->damage_joints);
}

static size_t tx_cap(const ctrl_t *c) { return sizeof c->tx_buf; }

static const dxl_item_t *item(dxl_item_id_t id) { return dxl_model_item(k_model, id); }

/* Sync write of one @p size-byte value per servo in @p mask (goal or torque). */
static void sync_write(ctrl_t *c, dxl_item_id_t what, uint16_t mask, const int32_t *per_joint, int32_t same)
{
    uint8_t ids[CIQR_NUM_JOINTS];
    int32_t values[CIQR_NUM_JOINTS];
    size_t n = 0u;
    for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
        if ((mask & (1u << j)) != 0u) {
            ids[n] = servo_id(j);
            values[n] = per_joint != NULL ? per_joint[j] : same;
            n++;
        }
    }
    if (n == 0u) {
        return;
    }
    const dxl_item_t *it = item(what);
    dxl_encoded_t e = dxl_encode_sync_write_values(c->tx_buf, tx_cap(c), it->address, it->size, ids, values, n);
    if (e.err == CIQR_OK) {
        hal_bus_write(c->tx_buf, e.len);
    }
}

/*
 * The tick's goals (@p ticks per joint) to the servos in @p mask: the
 * packet sync_write() would send, from the layout kept for this mask (laid
 * out again when the mask changes), with only the values and the CRC
 * written. A packet that would need stuffing or a goal that does not fit
 * goes through sync_write(), as before.
 */
static void write_goals(ctrl_t *c, uint16_t mask, const int32_t *ticks)
{
    const dxl_item_t *it = item(DXL_ITEM_GOAL_POSITION);
    int32_t driven[CIQR_NUM_JOINTS];
    const int32_t *values = ticks; /* every joint: the goals as they are */
    size_t n = CIQR_NUM_JOINTS;
    if (mask != CTRL_ALL_JOINTS) {
        n = 0u;
        for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
            if ((mask & (1u << j)) != 0u) {
                driven[n++] = ticks[j];
            }
        }
        values = driven;
    }
    if (c->sv.goal_pkt_mask != mask) {
        uint8_t ids[CIQR_NUM_JOINTS];
        size_t k = 0u;
        for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
            if ((mask & (1u << j)) != 0u) {
                ids[k++] = servo_id(j);
            }
        }
        dxl_encoded_t h = dxl_encode_sync_write_head(c->sv.goal_pkt, sizeof c->sv.goal_pkt, it->address, it->size,
                                                     ids, n);
        c->sv.goal_pkt_mask = h.err == CIQR_OK ? mask : 0u;
        c->sv.goal_pkt_len = (uint8_t)h.len;
    }
    dxl_encoded_t e = c->sv.goal_pkt_mask == mask
                          ? dxl_encode_sync_write_fill(c->sv.goal_pkt, c->sv.goal_pkt_len, it->size, values, n)
                          : (dxl_encoded_t){0u, CIQR_ERR_ARG};
    if (e.err == CIQR_OK) {
        hal_bus_write(c->sv.goal_pkt, e.len);
    } else {
        sync_write(c, DXL_ITEM_GOAL_POSITION, mask, ticks, 0);
    }
}

/*
 * Send the packet in tx_buf and wait for the status of @p id carrying
 * @p n_params parameters. CIQR_OK with *pkt (valid until the next parser
 * call), CIQR_ERR_TIMEOUT when it does not come.
 */
static ciqr_err_t request(ctrl_t *c, dxl_encoded_t e, uint8_t id, size_t n_params, dxl_packet_t *pkt)
{
    if (e.err != CIQR_OK) {
        return e.err;
    }
    hal_bus_write(c->tx_buf, e.len);
    dxl_parser_reset(&c->parser);
    uint32_t timeout_us = CTRL_PU(c, CTRL_P_BUS_TIMEOUT);
    size_t expected = STATUS_BYTES(n_params);
    for (unsigned rounds = 0u; rounds < 4u; rounds++) {
        size_t pending = dxl_parser_pending(&c->parser);
        size_t want = expected > pending ? expected - pending : 1u;
        size_t got = hal_bus_read(c->tx_buf, want < tx_cap(c) ? want : tx_cap(c), timeout_us);
        if (got == 0u) {
            break;
        }
        size_t off = 0u;
        while (off < got) {
            size_t used = 0u;
            ciqr_err_t err = dxl_parser_feed(&c->parser, c->tx_buf + off, got - off, &used, pkt);
            off += used;
            if (err != CIQR_OK) {
                break;
            }
            if (pkt->id == id && pkt->instruction == DXL_INST_STATUS) {
                return CIQR_OK;
            }
        }
    }
    return CIQR_ERR_TIMEOUT;
}

/*
 * Ping @p joint's servo, check its health and make it ours (Return Delay
 * Time). Returns 0 when it is a healthy XL-320, else the LINK_SERVO_FAULT_*
 * reason, with its Hardware Error Status in *hw for hardware faults.
 */
static uint32_t probe(ctrl_t *c, unsigned joint, uint8_t *hw)
{
    dxl_packet_t pkt;
    uint8_t id = servo_id(joint);
    *hw = 0u;
    if (request(c, dxl_encode_ping(c->tx_buf, tx_cap(c), id), id, 3u, &pkt) != CIQR_OK) {
        return LINK_SERVO_FAULT_NO_RESPONSE;
    }
    bool alert = DXL_ERROR_IS_ALERT(pkt.error);
    if (DXL_ERROR_NUMBER(pkt.error) != 0u || pkt.param_len < 3u ||
        (uint16_t)(pkt.params[0] | (pkt.params[1] << 8)) != DXL_MODEL_NUMBER_XL320) {
        return LINK_SERVO_FAULT_COMM; /* another model, or garbled: not a joint we can drive */
    }
    /* A servo that latched an error or is hot is not taken (no flapping). */
    if (request(c, dxl_encode_read(c->tx_buf, tx_cap(c), id, CTRL_READ_ADDR, CTRL_READ_LEN), id, CTRL_READ_LEN,
                &pkt) == CIQR_OK &&
        pkt.param_len == CTRL_READ_LEN) {
        alert = alert || DXL_ERROR_IS_ALERT(pkt.error);
        *hw = pkt.params[OFF_HW_ERROR];
        if (pkt.params[OFF_TEMPERATURE] > CTRL_PU(c, CTRL_P_F_TEMP)) {
            *hw = (uint8_t)(*hw | XL320_HW_OVERHEATING);
        }
    }
    if (alert || *hw != 0u) {
        return LINK_SERVO_FAULT_HARDWARE;
    }
    /* EEPROM item: written with torque off, which it is until ARM. */
    uint8_t delay = (uint8_t)(CTRL_PU(c, CTRL_P_BUS_DELAY) / k_model->return_delay_us_per_lsb);
    const dxl_item_t *rd = item(DXL_ITEM_RETURN_DELAY_TIME);
    (void)request(c, dxl_encode_write(c->tx_buf, tx_cap(c), id, rd->address, &delay, 1u), id, 0u, &pkt);
    return 0u;
}

static void auto_recover(ctrl_t *c)
{
    if (CTRL_PU(c, CTRL_P_F_AUTO) == 0u || !c->armed || c->mode == LINK_MODE_IDLE) {
        return;
    }
    uint8_t want = (uint8_t)CTRL_PU(c, CTRL_P_F_MODE);
    if (!ctrl_mode_allowed(c, want)) {
        want = LINK_MODE_IDLE;
    }
    if (want != c->mode) {
        /* The robot was going somewhere: the new gait keeps that course (the
         * heading the old one was given) and never re-centres it. */
        float course_deg = c->heading_ref_deg;
        bool moving = ctrl_gait_running(c);
        ctrl_set_mode(c, want);
        if (moving) {
            c->heading_ref_deg = course_deg;
            c->fin.hold_course = true;
        }
        if (c->mode == LINK_MODE_SLMIC) {
            (void)ctrl_library_load_for_damage(c); /* the damage library's table, if it has one (ctrl.h) */
        }
    }
}

/* Mark @p joint's servo failed: excluded, limp, reported. */
static void fail(ctrl_t *c, unsigned joint, uint32_t reason, uint8_t hw)
{
    uint16_t bit = (uint16_t)(1u << joint);
    if ((c->sv.fault_mask & bit) != 0u) {
        return;
    }
    c->sv.fault_mask |= bit;
    c->sv.bad_polls[joint] = 0u;
    c->sv.miss_history[joint] = 0u;
    c->sv.jam_mask &= (uint16_t)~bit;
    c->sv.tracking_mask &= (uint16_t)~bit;
    c->sv.present_mask &= (uint16_t)~bit;
    /* Limp: a jammed or hot servo must not keep pushing. Not a goal. */
    sync_write(c, DXL_ITEM_TORQUE_ENABLE, bit, NULL, 0);
    ctrl_send_event(c, LINK_EVENT_SERVO_FAULT, servo_id(joint), reason | ((uint32_t)hw << 8), "");
    auto_recover(c);
}

void ctrl_servo_limp(ctrl_t *c, uint16_t mask)
{
    sync_write(c, DXL_ITEM_TORQUE_ENABLE, (uint16_t)(mask & CTRL_ALL_JOINTS), NULL, 0);
}

static void recover(ctrl_t *c, unsigned joint)
{
    uint16_t bit = (uint16_t)(1u << joint);
    c->sv.fault_mask &= (uint16_t)~bit;
    c->sv.bad_polls[joint] = 0u;
    c->sv.miss_history[joint] = 0u;
    ctrl_send_event(c, LINK_EVENT_SERVO_RECOVERED, servo_id(joint), 0u, "");
}

void ctrl_servo_startup(ctrl_t *c)
{
    dxl_parser_settings_t ps = dxl_parser_settings_default;
    ps.accept = DXL_ACCEPT_STATUS; /* our own echo on the half-duplex line is not an answer */
    (void)hal_bus_set_baud(CTRL_BUS_BAUD);
    (void)dxl_parser_init(&c->parser, &ps, c->parser_buf, sizeof c->parser_buf);
    uint8_t off = 0u;
    const dxl_item_t *te = item(DXL_ITEM_TORQUE_ENABLE);
    dxl_encoded_t e = dxl_encode_write(c->tx_buf, tx_cap(c), DXL_BROADCAST_ID, te->address, &off, 1u);
    if (e.err == CIQR_OK) {
        hal_bus_write(c->tx_buf, e.len);
    }
    uint16_t before = ctrl_damaged_joints(c);
    for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
        uint8_t hw = 0u;
        uint32_t reason = probe(c, j, &hw);
        if (reason != 0u) {
            fail(c, j, reason, hw);
        }
    }
    if (ctrl_damaged_joints(c) != before) {
        ctrl_damage_changed(c);
    }
    c->sv.probe_due_us = hal_time_us() + REPROBE_PERIOD_US;
}

void ctrl_servo_reprobe(ctrl_t *c, uint32_t now_us)
{
    uint16_t candidates = (uint16_t)(c->sv.fault_mask & ~c->damage_joints);
    if (c->armed || candidates == 0u || !CTRL_TIME_REACHED(now_us, c->sv.probe_due_us)) {
        return;
    }
    c->sv.probe_due_us = now_us + REPROBE_PERIOD_US;
    for (unsigned k = 0u; k < CIQR_NUM_JOINTS; k++) {
        unsigned j = (c->sv.probe_next + k) % CIQR_NUM_JOINTS;
        if ((candidates & (1u << j)) != 0u) {
            c->sv.probe_next = (uint8_t)((j + 1u) % CIQR_NUM_JOINTS);
            uint8_t hw = 0u;
            if (probe(c, j, &hw) == 0u) {
                recover(c, j);
                ctrl_damage_changed(c);
            }
            return;
        }
    }
}

ciqr_err_t ctrl_arm(ctrl_t *c)
{
    if (c->armed) {
        return CIQR_OK;
    }
    /* Start where the joints are, read now (ARM may come before the first
     * tick): goal first, torque second, so nothing jumps. A servo that has
     * never given a position is not torqued: where it would go is unknown. */
    poll(c, ctrl_drive_mask(c), hal_time_us());
    uint16_t arm = (uint16_t)(ctrl_drive_mask(c) & c->sv.seen_mask);
    if (arm == 0u) {
        return CIQR_ERR_STATE; /* nothing on the bus to drive */
    }
    int32_t ticks[CIQR_NUM_JOINTS];
    for (unsigned j = 0u; j < CIQR_NUM_JOINTS; j++) {
        if ((arm & (1u << j)) != 0u) {
            c->sv.cmd_deg[j] = c->sv.present_deg[j]; /* the last reading */
        }
    }
    (void)kin_clamp_deg(&kin_limits_default, c->sv.cmd_deg);
    dxl_degs_to_ticks(k_model, c->sv.cmd_deg, ticks, CIQR_NUM_JOINTS);
    sync_write(c, DXL_ITEM_GOAL_POSITION, arm, ticks, 0);
    sync_write(c, DXL_ITEM_TORQUE_ENABLE, arm, NULL, 1);
    c->armed = true;
    params_set_armed(&c->params, true);
    ctrl_ahrs_refresh(c);
    c->sv.tracking_mask = 0u;
    c->sv.jam_mask = 0u;
    ctrl_send_event(c, LINK_EVENT_ARMED_CHANGED, 1u, LINK_ARM_CAUSE_COMMAND, "");
    return CIQR_OK;
}

void ctrl_disarm(ctrl_t *c, uint32_t cause)
{
    /* Broadcast: every servo, failed ones included, whatever the masks say. */
    uint8_t off = 0u;
    const dxl_item_t *te = item(DXL_ITEM_TORQUE_ENABLE);
    dxl_encoded_t e = dxl_encode_write(c->tx_buf, tx_cap(c), DXL_BROADCAST_ID, te->address, &off, 1u);
    if (e.err == CIQR_OK) {
        hal_bus_write(c->tx_buf, e.len);
    }
    if (!c->armed) {
        return;
    }
    c->armed = false;
    params_set_armed(&c->params, false);
    ctrl_ahrs_refresh(c);
    c->sv.goal_mask = 0u;
    c->sv.tracking_mask = 0u;
    c->sv.jam_mask = 0u;
    if (c->fin.cycle_open) {
        ctrl_fins_cancel(c);
    }
    ctrl_send_event(c, LINK_EVENT_ARMED_CHANGED, 0u, cause, "");
}

/* Run the tick's sync read over @p sr and collect what comes back. */
/*
 * The tick's sync read; true when the bus was clean: every byte that came
 * back was part of a valid packet (no CRC error, no garbage). A servo missing
 * from a clean read sent nothing at all; one missing from a noisy read may
 * have answered into the noise (the intermittent rule tells them apart).
 */
static bool sync_read(ctrl_t *c, int all_from)
{
    /* The read of all twelve from joint @p all_from (-1: another list) is one of
     * twelve fixed packets: its CRC is kept once known. */
    const uint16_t known = all_from >= 0 ? (uint16_t)(c->sv.poll_crc_known & (1u << all_from)) : 0u;
    dxl_encoded_t e = known != 0u ? dxl_sync_read_encode_known(&c->sr, c->tx_buf, tx_cap(c), c->sv.poll_crc[all_from])
                                  : dxl_sync_read_encode(&c->sr, c->tx_buf, tx_cap(c));
    if (e.err != CIQR_OK) {
        return false;
    }
    if (all_from >= 0 && known == 0u && e.len == DXL_SYNC_READ_SIZE_PLAIN(c->sr.n_ids)) {
        c->sv.poll_crc[all_from] = ciqr_le_get_u16(c->tx_buf + e.len - DXL_CRC_SIZE);
        c->sv.poll_crc_known |= (uint16_t)(1u << all_from);
    }
    hal_bus_write(c->tx_buf, e.len); /* the read was restarted by its init or rotation (poll) */
    dxl_parser_reset(&c->parser);
    const dxl_parser_stats_t before = dxl_parser_get_stats(&c->parser);
    uint32_t timeout_us = CTRL_PU(c, CTRL_P_BUS_TIMEOUT);
    for (unsigned rounds = 0u; rounds < 2u * CIQR_NUM_JOINTS; rounds++) {
        uint32_t missing = dxl_sync_read_missing(&c->sr);
        if (missing == 0u) {
            break;
        }
        /* Ask for exactly what is still due, so the read returns as soon as it
         * is in instead of waiting out the idle timeout. */
        size_t due = 0u;
        if (rounds == 0u) {
            due = (size_t)c->sr.n_ids * STATUS_BYTES(CTRL_READ_LEN); /* all are missing before the first read */
        } else {
            for (uint32_t m = missing; m != 0u; m &= m - 1u) {
                due += STATUS_BYTES(CTRL_READ_LEN);
            }
        }
        size_t pending = dxl_parser_pending(&c->parser);
        size_t want = due > pending ? due - pending : 1u;
        size_t got = hal_bus_read(c->tx_buf, want < tx_cap(c) ? want : tx_cap(c), timeout_us);
        if (got == 0u) {
            break;
        }
        (void)dxl_sync_read_feed(&c->sr, &c->parser, c->tx_buf, got);
    }
    (void)dxl_sync_read_finish(&c->sr, &c->parser);
    const dxl_parser_stats_t after = dxl_parser_get_stats(&c->parser);
    return after.dropped_bytes == before.dropped_bytes && after.crc_errors == before.crc_errors;
}

/* The XL-320's Present Speed and Present Load (2 bytes each, DXL_FORMAT_SIGN_BIT10:
 * bit 10 the direction, bits 0-9 the magnitude) as their magnitude: what
 * dxl_item_decode() gives for k_model's items, without the item lookup per servo. */
static uint32_t b10_magnitude(const uint8_t *le) { return ciqr_le_get_u16(le) & 0x3FFu; }

/*
 * The jam rule (ctrl.h) for joint @p j, armed and sent a goal, with its block
 * @p d, @p present and @p cmd its reading and goal, @p gap the distance between
 * them, above fault.jam_deg: true when the goal has moved on for fault.jam_ms
 * while the joint stayed put, saying it stands still, without pushing hard.
 * (A joint within fault.jam_deg of its goal is healthy: check_motion clears
 * its excursion without coming here, the usual case.)
 */
static bool jammed(ctrl_t *c, unsigned j, const uint8_t *d, float present, float cmd, float gap, uint32_t now_us)
{
    const int32_t speed = (int32_t)b10_magnitude(d + OFF_SPEED);
    const uint32_t load_pct = b10_magnitude(d + OFF_LOAD) * 100u / 1023u; /* % of the maximum */
    uint16_t bit = (uint16_t)(1u << j);
    if (load_pct >= CTRL_PU(c, CTRL_P_F_JAM_LOAD) || speed >= CTRL_JAM_STILL_SPEED) {
        /* A stall at its torque limit (a leg under the body), or a reading
         * of a joint in motion: not a jam; the clock runs on. */
        return false;
    }
    if ((c->sv.jam_mask & bit) == 0u || fabsf(present - c->sv.jam_present_deg[j]) >= CTRL_JAM_MOVE_DEG) {
        /* A new excursion, or the joint moves: (re)start it from here. */
        c->sv.jam_mask |= bit;
        c->sv.jam_present_deg[j] = present;
        c->sv.jam_cmd_deg[j] = cmd;
        c->sv.jam_since_us[j] = now_us;
        return false;
    }
    /* The goal must have gone further away (a joint pushed past its goal and
     * resting there is not jammed), for long enough. */
    float gap0 = fabsf(c->sv.jam_cmd_deg[j] - c->sv.jam_present_deg[j]);
    return gap - gap0 >= CTRL_JAM_MOVE_DEG &&
           now_us - c->sv.jam_since_us[j] >= CTRL_PU(c, CTRL_P_F_JAM_MS) * 1000u;
}

/* The tracking and jam rules of a servo that answered with block @p d and
 * position @p present, while armed. */
static void check_motion(ctrl_t *c, unsigned j, const uint8_t *d, float present, uint32_t now_us)
{
    uint16_t bit = (uint16_t)(1u << j);
    if (!c->armed || (c->sv.goal_mask & bit) == 0u) {
        c->sv.tracking_mask &= (uint16_t)~bit;
        c->sv.jam_mask &= (uint16_t)~bit;
        return;
    }
    const float cmd = c->sv.cmd_deg[j];
    const float gap = fabsf(cmd - present); /* == fabsf(present - cmd): IEEE subtraction is exact under negation */
    /* gap is >= 0 or NaN, and the thresholds are finite and positive (their
     * bounds): the bits of such floats, as unsigned integers, order as the
     * floats compare, with NaN above everything (never within). The same
     * decisions as gap <= threshold, without a soft-float call on the M3. */
    const uint32_t gap_bits = ciqr_le_f32_bits(gap);
    if (gap_bits <= ciqr_le_f32_bits(CTRL_PF(c, CTRL_P_F_JAM_DEG))) {
        c->sv.jam_mask &= (uint16_t)~bit; /* close to its goal: healthy */
    } else if (jammed(c, j, d, present, cmd, gap, now_us)) {
        fail(c, j, LINK_SERVO_FAULT_JAMMED, d[OFF_HW_ERROR]);
        return;
    }
    if (gap_bits <= ciqr_le_f32_bits(CTRL_PF(c, CTRL_P_F_TRACK_DEG))) {
        c->sv.tracking_mask &= (uint16_t)~bit;
    } else if ((c->sv.tracking_mask & bit) == 0u) {
        c->sv.tracking_mask |= bit;
        c->sv.track_since_us[j] = now_us;
    } else if (now_us - c->sv.track_since_us[j] >= CTRL_PU(c, CTRL_P_F_TRACK_MS) * 1000u) {
        fail(c, j, LINK_SERVO_FAULT_TRACKING, d[OFF_HW_ERROR]);
    }
}

/*
 * Present Position (2 bytes, unsigned) of block @p d in degrees:
 * dxl_ticks_to_deg(k_model, ticks) without the call per servo. The same
 * value, since (float)ticks - (float)centre is exact (both integers below
 * 2^24) and so equals (float)(ticks - centre), a subtraction in integers,
 * and the quotient by ticks_per_deg equals the product by the exact
 * DXL_XL320_DEG_PER_TICK for every 16-bit reading (dxl.h).
 */
static float present_deg(const uint8_t *d)
{
    return (float)((int32_t)ciqr_le_get_u16(d) - k_model->position_center_ticks) * DXL_XL320_DEG_PER_TICK;
}

/* Hardware, temperature, tracking and jam checks of a servo that answered
 * with data, @p present its Present Position. */
static void check_answer(ctrl_t *c, unsigned j, const uint8_t *d, float present, uint8_t error_byte, uint32_t now_us)
{
    uint16_t bit = (uint16_t)(1u << j);
    c->sv.present_deg[j] = present;
    c->sv.present_mask |= bit;
    c->sv.seen_mask |= bit;
    uint8_t hw = d[OFF_HW_ERROR];
    if (DXL_ERROR_IS_ALERT(error_byte) || hw != 0u) {
        fail(c, j, LINK_SERVO_FAULT_HARDWARE, hw);
        return;
    }
    if (d[OFF_TEMPERATURE] > CTRL_PU(c, CTRL_P_F_TEMP)) {
        fail(c, j, LINK_SERVO_FAULT_HARDWARE, (uint8_t)(hw | XL320_HW_OVERHEATING));
        return;
    }
    check_motion(c, j, d, present, now_us);
}

/*
 * True when the answer of joint @p j (block @p d, Present Position
 * @p present, error byte @p error_byte) is the usual one, after which
 * check_answer() changes no state but the reading and the joint's bits:
 * no alert, no hardware error, not hot, and not driven (disarmed, or sent
 * no goal) or within both fault.jam_deg and fault.track_deg of its goal.
 * check_answer() would then record the reading and clear the joint's jam
 * and tracking bits (the distance compared on the bits of the floats, as
 * check_motion() does).
 */
static bool usual_answer(const ctrl_t *c, unsigned j, const uint8_t *d, float present, uint8_t error_byte)
{
    if (DXL_ERROR_IS_ALERT(error_byte) || d[OFF_HW_ERROR] != 0u || d[OFF_TEMPERATURE] > CTRL_PU(c, CTRL_P_F_TEMP)) {
        return false;
    }
    if (!c->armed || (c->sv.goal_mask & (1u << j)) == 0u) {
        return true;
    }
    const uint32_t gap_bits = ciqr_le_f32_bits(fabsf(c->sv.cmd_deg[j] - present));
    return gap_bits <= ciqr_le_f32_bits(CTRL_PF(c, CTRL_P_F_JAM_DEG)) &&
           gap_bits <= ciqr_le_f32_bits(CTRL_PF(c, CTRL_P_F_TRACK_DEG));
}

/* The mask bits of the joints in @p usual (usual_answer()): what check_poll()
 * and check_answer() set one by one, set at once. Returns 0 (none left). */
static uint16_t settle_usual(ctrl_t *c, uint16_t usual)
{
    c->sv.responding |= usual;
    c->sv.present_mask |= usual;
    c->sv.seen_mask |= usual;
    c->sv.jam_mask &= (uint16_t)~usual;
    c->sv.tracking_mask &= (uint16_t)~usual;
    return 0u;
}

/*
 * Record one poll of joint @p j as the suspect (@p missed) or as answering;
 * true when fault.flaky_n of the last FLAKY_WINDOW polls were missed and it
 * answered in between: misses that are all one run are a servo that has
 * just gone silent, which the no-answer rule names (reason 1, not 6).
 */
static bool flaky(ctrl_t *c, unsigned j, bool missed)
{
    uint16_t h = (uint16_t)((c->sv.miss_history[j] << 1) | (missed ? 1u : 0u));
    c->sv.miss_history[j] = h;
    if (!missed) {
        return false; /* an answer is never the intermittent fault (the rule below) */
    }
    uint32_t n = CTRL_PU(c, CTRL_P_F_FLAKY_N);
    unsigned misses = 0u, run = 0u;
    for (unsigned b = 0u; b < FLAKY_WINDOW; b++) {
        misses += (h >> b) & 1u;
    }
    while (run < FLAKY_WINDOW && ((h >> run) & 1u) != 0u) {
        run++;
    }
    return n != 0u && missed && misses >= n && misses > run;
}

/*
 * Fault bookkeeping of one poll, in request order (the chain rule in ctrl.h);
 * @p clean: no noise on the bus in this poll (sync_read). A usual answer
 * (usual_answer()) stores its joint's reading and counters at once and its
 * mask bits are gathered; they are set before any other servo is looked at,
 * so every rule (and fail()) sees the state it saw when each servo's bits were
 * set as it came.
 */
static void check_poll(ctrl_t *c, uint32_t now_us, bool clean)
{
    bool suspect_seen = false;
    bool bus_alive = false; /* a servo before this one answered: the bus and the host were there */
    uint16_t usual = 0u;    /* joints with a usual answer, their mask bits not set yet */
    uint32_t limit = CTRL_PU(c, CTRL_P_F_NOREPLY);
    for (unsigned k = 0u; k < c->sr.n_ids; k++) {
        unsigned j = (unsigned)c->sr.ids[k] - 1u;
        uint16_t bit = (uint16_t)(1u << j);
        /* By request index: the IDs are unique (dxl_sync_read_init), so this is
         * dxl_sync_read_error()/dxl_sync_read_data() of ids[k] without the search. */
        bool answered = dxl_sync_read_answered_at(&c->sr, k);
        uint8_t eb = answered ? c->sr.error[k] : 0u;
        const uint8_t *d = dxl_sync_read_data_at(&c->sr, k);
        if (d != NULL) {
            const float present = present_deg(d);
            bus_alive = true;
            if (usual_answer(c, j, d, present, eb)) {
                /* What the path below does for it, but the mask bits. */
                c->sv.bad_polls[j] = 0u;
                c->sv.miss_history[j] = (uint16_t)(c->sv.miss_history[j] << 1); /* flaky(c, j, false) */
                c->sv.present_deg[j] = present;
                usual |= bit;
                continue;
            }
            usual = settle_usual(c, usual);
            c->sv.responding |= bit;
            c->sv.bad_polls[j] = 0u;
            (void)flaky(c, j, false);
            check_answer(c, j, d, present, eb, now_us);
            continue;
        }
        usual = settle_usual(c, usual);
        /* A miss says something about this servo alone only when the bus
         * and the host were there (a servo before it answered) and no noise
         * could have eaten its answer. */
        bool evidence = bus_alive && clean;
        if (answered) {
            c->sv.responding |= bit;
            bus_alive = true;
        }
        uint32_t reason;
        if (answered) {
            if (DXL_ERROR_IS_ALERT(eb)) {
                fail(c, j, LINK_SERVO_FAULT_HARDWARE, 0u);
                continue;
            }
            reason = LINK_SERVO_FAULT_COMM; /* an error number or a short answer */
        } else if (!suspect_seen) {
            suspect_seen = true; /* the first silent servo broke the chain */
            reason = LINK_SERVO_FAULT_NO_RESPONSE;
        } else {
            continue; /* a victim of the suspect: says nothing about itself */
        }
        if (c->sv.bad_polls[j] < 255u) {
            c->sv.bad_polls[j]++;
        }
        if (c->sv.bad_polls[j] >= limit) {
            fail(c, j, reason, 0u);
        } else if (evidence && flaky(c, j, true)) {
            fail(c, j, LINK_SERVO_FAULT_INTERMITTENT, 0u);
        }
    }
    (void)settle_usual(c, usual);
}

/* The one sync read of the servos in @p mask, and its fault bookkeeping. */
static void poll(ctrl_t *c, uint16_t mask, uint32_t now_us)
{
    c->sv.responding = 0u;
    c->sv.present_mask = 0u;
    if (mask == 0u) {
        return;
    }
    const unsigned first = c->sv.poll_first % CIQR_NUM_JOINTS;
    c->sv.poll_first = (uint8_t)(first + 1u < CIQR_NUM_JOINTS ? first + 1u : 0u);
    /* The order rotates by one joint a poll: no servo is always the first,
     * whose silence cannot be told from a stalled bus (the intermittent rule).
     * All twelve in the read (only this poll sets it, and only the full list
     * has twelve) from the joint before this one: the same list turned round
     * by one. Else it is set up again (the list follows the faults). */
    const unsigned before = first > 0u ? first - 1u : CIQR_NUM_JOINTS - 1u;
    if (mask == CTRL_ALL_JOINTS && c->sr.n_ids == CIQR_NUM_JOINTS && c->sr.ids[0] == servo_id(before)) {
        dxl_sync_read_rotate(&c->sr);
    } else {
        uint8_t ids[CIQR_NUM_JOINTS];
        size_t n = 0u;
        for (unsigned k = 0u, j = first; k < CIQR_NUM_JOINTS; k++) {
            if ((mask & (1u << j)) != 0u) {
                ids[n++] = servo_id(j);
            }
            j = j + 1u < CIQR_NUM_JOINTS ? j + 1u : 0u;
        }
        if (dxl_sync_read_init(&c->sr, CTRL_READ_ADDR, CTRL_READ_LEN, ids, n) != CIQR_OK) {
            return;
        }
    }
    bool clean = sync_read(c, mask == CTRL_ALL_JOINTS ? (int)first : -1);
    check_poll(c, now_us, clean);
}

void ctrl_servo_io(ctrl_t *c, uint32_t now_us)
{
    uint16_t drive = ctrl_drive_mask(c);
    uint16_t damage_before = ctrl_damaged_joints(c);
    c->sv.goal_mask = 0u;
    if (c->armed && drive != 0u) {
        int32_t ticks[CIQR_NUM_JOINTS];
        dxl_degs_to_ticks(k_model, c->sv.cmd_deg, ticks, CIQR_NUM_JOINTS);
        write_goals(c, drive, ticks);
        c->sv.goal_mask = drive;
    }
    poll(c, drive, now_us);
    if (ctrl_damaged_joints(c) != damage_before) {
        ctrl_damage_changed(c);
    }
}
