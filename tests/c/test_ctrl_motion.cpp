// Modes, arming, the lockstep scheduler, the goal stream on the bus, fins.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <map>
#include <set>

#include "ctrl_test_rig.hpp"

namespace {

constexpr int kGoal = 30;
constexpr int kTorque = 24;
constexpr int kPresent = 37;

float ticks_to_deg(int t) { return dxl_ticks_to_deg(&dxl_model_xl320, t); }

std::vector<ctrl_test_packet_t> goal_writes(const std::vector<ctrl_test_packet_t> &log)
{
    return ctrl_test_filter(log, DXL_INST_SYNC_WRITE, kGoal);
}

TEST(CtrlMotion, startup_pings_every_servo_and_leaves_torque_off)
{
    ctrl_test_rig r;
    ctrl_test_reset();
    r.reinit();
    auto log = ctrl_test_bus_take();
    ASSERT_FALSE(log.empty());
    EXPECT_EQ(log[0].id, DXL_BROADCAST_ID);
    EXPECT_EQ(log[0].inst, DXL_INST_WRITE);
    EXPECT_EQ(log[0].params, (std::vector<uint8_t>{kTorque, 0, 0}));
    std::set<uint8_t> pinged;
    for (auto &p : ctrl_test_filter(log, DXL_INST_PING)) {
        pinged.insert(p.id);
    }
    EXPECT_EQ(pinged.size(), 12u);
    // Return Delay Time 20 us = 10 units on every servo.
    for (unsigned id = 1; id <= 12; id++) {
        EXPECT_EQ(ctrl_test_servo(id).mem[5], 10u) << id;
        EXPECT_FALSE(ctrl_test_servo(id).torque());
    }
}

TEST(CtrlMotion, torque_comes_on_only_after_arm_and_goes_off_at_disarm)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.mode(LINK_MODE_STAND).err, CIQR_OK);
    r.clear();
    r.ticks(10);
    auto log = ctrl_test_bus_take();
    EXPECT_TRUE(goal_writes(log).empty());
    EXPECT_TRUE(ctrl_test_filter(log, DXL_INST_SYNC_WRITE, kTorque).empty());
    EXPECT_EQ(ctrl_test_filter(log, DXL_INST_SYNC_READ, kPresent).size(), 10u);
    for (unsigned id = 1; id <= 12; id++) {
        EXPECT_FALSE(ctrl_test_servo(id).torque());
    }

    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    log = ctrl_test_bus_take();
    auto torque = ctrl_test_filter(log, DXL_INST_SYNC_WRITE, kTorque);
    ASSERT_EQ(torque.size(), 1u);
    EXPECT_EQ(ctrl_test_sync_ids(torque[0], 1).size(), 12u);
    EXPECT_EQ(torque[0].params[5], 1u); // value of the first servo
    // The goal went out before the torque, at the present position.
    auto goals = goal_writes(log);
    ASSERT_EQ(goals.size(), 1u);
    for (auto &g : ctrl_test_goals(goals[0])) {
        EXPECT_EQ(g.second, 512);
    }
    for (unsigned id = 1; id <= 12; id++) {
        EXPECT_TRUE(ctrl_test_servo(id).torque());
    }
    EXPECT_EQ(r.events(LINK_EVENT_ARMED_CHANGED).size(), 1u);
    r.ticks(3);
    EXPECT_EQ(goal_writes(ctrl_test_bus_take()).size(), 3u);

    ASSERT_EQ(r.ack_empty(LINK_MSG_DISARM).err, CIQR_OK);
    log = ctrl_test_bus_take();
    auto off = ctrl_test_filter(log, DXL_INST_WRITE, kTorque);
    ASSERT_EQ(off.size(), 1u);
    EXPECT_EQ(off[0].id, DXL_BROADCAST_ID);
    for (unsigned id = 1; id <= 12; id++) {
        EXPECT_FALSE(ctrl_test_servo(id).torque());
    }
    r.ticks(3);
    EXPECT_TRUE(goal_writes(ctrl_test_bus_take()).empty());
    EXPECT_EQ(r.events(LINK_EVENT_ARMED_CHANGED).size(), 2u);
}

TEST(CtrlMotion, arm_before_the_first_tick_starts_from_the_present_positions)
{
    ctrl_test_rig r;
    ctrl_test_reset();
    ctrl_test_servo(2).mem[37] = 0x58; // 600 ticks: hip pitch at +25.8 deg
    ctrl_test_servo(2).mem[38] = 0x02;
    r.reinit();
    ASSERT_EQ(r.c->ticks, 0u);
    (void)ctrl_test_bus_take();
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    auto goals = goal_writes(ctrl_test_bus_take());
    ASSERT_EQ(goals.size(), 1u);
    auto g = ctrl_test_goals(goals[0]);
    EXPECT_EQ(g[1].first, 2u);
    EXPECT_EQ(g[1].second, 600);
    EXPECT_EQ(g[0].second, 512);
    EXPECT_EQ(ctrl_test_servo(2).present_ticks(), 600u); // did not move
}

TEST(CtrlMotion, trot_sends_time_varying_goals_inside_the_joint_limits)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.mode(LINK_MODE_TROT).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.clear();
    r.ticks(120); // 2.4 s: three trot periods
    auto goals = goal_writes(ctrl_test_bus_take());
    ASSERT_EQ(goals.size(), 120u);
    std::set<int> distinct_hip_yaw;
    for (auto &p : goals) {
        auto g = ctrl_test_goals(p);
        ASSERT_EQ(g.size(), 12u);
        for (auto &[id, t] : g) {
            unsigned j = id - 1u;
            float deg = ticks_to_deg(t);
            EXPECT_GE(deg, kin_limits_default.min_deg[j] - 0.3f);
            EXPECT_LE(deg, kin_limits_default.max_deg[j] + 0.3f);
            if (id == 1) {
                distinct_hip_yaw.insert(t);
            }
        }
    }
    EXPECT_GT(distinct_hip_yaw.size(), 10u);
    EXPECT_EQ(ctrl_test_bus_garbage(), 0u); // every byte on the bus was a valid Protocol 2.0 packet
}

TEST(CtrlMotion, commands_are_slew_rate_limited)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.set_f32("safety.max_speed_dps", 100.0f).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_STAND).err, CIQR_OK); // knees 0 -> -90 deg
    r.clear();
    r.ticks(60);
    auto goals = goal_writes(ctrl_test_bus_take());
    ASSERT_EQ(goals.size(), 60u);
    int prev = 512;
    for (auto &p : goals) {
        int knee = ctrl_test_goals(p)[2].second; // ID 3: FL knee
        EXPECT_LE(std::abs(knee - prev), 8);     // 2 deg per 20 ms = 6.8 ticks
        prev = knee;
    }
    EXPECT_NEAR(ticks_to_deg(prev), -90.0f, 0.3f);
}

TEST(CtrlMotion, the_default_rate_is_200_hz_and_a_time_step_runs_its_ticks)
{
    ctrl_test_rig r;
    r.rate_hz = 0; // the firmware's own default
    r.boot();
    EXPECT_EQ(r.get_param("ctrl.rate_hz").value.as.u16, 200u);
    EXPECT_EQ(r.period_us(), 5000u);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.clear();
    (void)ctrl_test_bus_take();
    EXPECT_EQ(r.step(100000).err, CIQR_OK);
    EXPECT_EQ(r.c->ticks, 20u); // a tick every 5 ms, the first 5 ms after boot
    EXPECT_EQ(goal_writes(ctrl_test_bus_take()).size(), 20u);
    EXPECT_EQ(r.c->overruns, 0u);
}

TEST(CtrlMotion, lockstep_time_step_runs_exactly_the_due_ticks)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.clear();
    EXPECT_EQ(r.c->ticks, 0u); // nothing runs before time moves
    link_ack_t a = r.step(100000);
    EXPECT_EQ(a.err, CIQR_OK);
    EXPECT_EQ(a.detail, 100000u);
    EXPECT_EQ(r.c->ticks, 5u);
    EXPECT_EQ(goal_writes(ctrl_test_bus_take()).size(), 5u);
    // 10 ms steps: a tick every other step.
    r.step(10000);
    r.step(10000);
    r.step(10000);
    EXPECT_EQ(r.c->ticks, 6u);
    // A retry (same seq) is acknowledged without advancing.
    link_msg_t m{};
    m.type = LINK_MSG_TIME_STEP;
    m.as.time_step.advance_us = 100000;
    ctrl_test_send(m, r.seq, LINK_FLAG_ACK_REQ);
    r.poll();
    link_ack_t again = ctrl_test_rig::ack_of(r.of(LINK_MSG_ACK).back());
    EXPECT_EQ(again.err, CIQR_OK);
    EXPECT_EQ(again.detail, 130000u);
    EXPECT_EQ(r.c->ticks, 6u);
    EXPECT_EQ(r.c->overruns, 0u);
    // More than the work bound of one message is refused with RANGE, and nothing runs.
    link_ack_t big = r.step(LINK_TIME_STEP_MAX_US + 1u);
    EXPECT_EQ(big.err, CIQR_ERR_RANGE);
    EXPECT_EQ(r.c->ticks, 6u);
    EXPECT_EQ(r.step(0x7FFFFFFFu).err, CIQR_ERR_RANGE);
    EXPECT_EQ(r.c->ticks, 6u);
    EXPECT_EQ(r.step(LINK_TIME_STEP_MAX_US).err, CIQR_OK); // the bound itself: 50 ticks
    EXPECT_EQ(r.c->ticks, 56u);
    // A real clock refuses time steps.
    ctrl_test_rig w;
    w.boot(/*lockstep=*/false);
    EXPECT_EQ(w.step(1000).err, CIQR_ERR_STATE);
}

TEST(CtrlMotion, wall_clock_ticks_follow_time_and_count_overruns)
{
    ctrl_test_rig r;
    r.boot(false);
    for (uint32_t t = 0; t <= 200000; t += 1000) {
        ctrl_test_set_time_us(t);
        r.poll();
    }
    EXPECT_EQ(r.c->ticks, 10u);
    EXPECT_EQ(r.c->overruns, 0u);
    ctrl_test_set_time_us(300000); // five periods late
    r.poll();
    EXPECT_EQ(r.c->ticks, 11u);
    EXPECT_EQ(r.c->overruns, 1u);
    EXPECT_EQ(ctrl_next_due_us(r.c.get()) - 300000u, 20000u);
}

TEST(CtrlMotion, link_silence_stops_the_gait_and_holds)
{
    ctrl_test_rig r;
    r.boot(false);
    ASSERT_EQ(r.set_u16("link.timeout_ms", 300).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_TROT).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    uint32_t t = 0;
    for (; t <= 250000; t += 5000) {
        ctrl_test_set_time_us(t);
        r.poll();
    }
    EXPECT_EQ(r.c->mode, LINK_MODE_TROT);
    for (; t <= 400000; t += 5000) {
        ctrl_test_set_time_us(t);
        r.poll();
    }
    EXPECT_EQ(r.c->mode, LINK_MODE_IDLE);
    EXPECT_TRUE(r.c->armed);
    auto mc = r.events(LINK_EVENT_MODE_CHANGED);
    ASSERT_FALSE(mc.empty());
    EXPECT_EQ(mc.back().arg, LINK_MODE_IDLE);
    EXPECT_EQ(mc.back().detail, (uint32_t)LINK_MODE_TROT);
    // Holding: the goals stop changing.
    (void)ctrl_test_bus_take();
    for (int k = 0; k < 10; k++) {
        t += 20000;
        ctrl_test_set_time_us(t);
        r.poll();
    }
    auto goals = goal_writes(ctrl_test_bus_take());
    ASSERT_GE(goals.size(), 5u);
    for (auto &p : goals) {
        EXPECT_EQ(p.params, goals.front().params);
    }
}

TEST(CtrlMotion, link_silence_can_disarm)
{
    ctrl_test_rig r;
    r.boot(false);
    ASSERT_EQ(r.set_u16("link.timeout_ms", 100).err, CIQR_OK);
    ASSERT_EQ(r.set_u8("link.on_silence", 2).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    for (uint32_t t = 0; t <= 300000; t += 10000) {
        ctrl_test_set_time_us(t);
        r.poll();
    }
    EXPECT_FALSE(r.c->armed);
    auto ac = r.events(LINK_EVENT_ARMED_CHANGED);
    ASSERT_EQ(ac.size(), 2u);
    EXPECT_EQ(ac.back().detail, LINK_ARM_CAUSE_LINK_SILENT);
}

TEST(CtrlMotion, lost_legs_fold_and_failed_joints_get_no_goal)
{
    ctrl_test_rig r;
    r.boot();
    // Leg RR lost, FL knee (ID 3) failed.
    ASSERT_EQ(r.damage(1u << CIQR_LEG_RR, 1u << 2).err, CIQR_OK);
    auto dc = r.events(LINK_EVENT_DAMAGE_CHANGED);
    ASSERT_EQ(dc.size(), 1u);
    EXPECT_EQ(dc[0].arg, (1u << CIQR_LEG_RR) | (1u << CIQR_LEG_FL));
    ASSERT_EQ(r.mode(LINK_MODE_STAND).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.ticks(100);
    auto goals = goal_writes(ctrl_test_bus_take());
    ASSERT_FALSE(goals.empty());
    auto last = ctrl_test_goals(goals.back());
    std::map<int, float> deg;
    for (auto &[id, t] : last) {
        deg[id] = ticks_to_deg(t);
    }
    EXPECT_EQ(deg.count(3), 0u); // failed: never driven
    EXPECT_EQ(deg.size(), 11u);
    // FL (incomplete) and RR folded: (0, 80, -130); FR standing (0, 0, -90).
    EXPECT_NEAR(deg[2], 80.0f, 0.3f);
    EXPECT_NEAR(deg[11], 80.0f, 0.3f);
    EXPECT_NEAR(deg[12], -130.0f, 0.3f);
    EXPECT_NEAR(deg[5], 0.0f, 0.3f);
    EXPECT_NEAR(deg[6], -90.0f, 0.3f);
    link_info_t i = r.info();
    EXPECT_EQ(i.damaged_legs, (1u << CIQR_LEG_RR) | (1u << CIQR_LEG_FL));
    EXPECT_EQ(i.damaged_joints, 1u << 2);
}

TEST(CtrlMotion, declared_failed_joints_go_limp_and_a_knee_less_leg_is_still_a_fin)
{
    ctrl_test_rig r;
    r.boot();
    r.settle_heading();
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    EXPECT_TRUE(ctrl_test_servo(6).torque());
    // Damage case D: RL and RR lost, and FR's shank (its knee, ID 6).
    ASSERT_EQ(r.damage((1u << CIQR_LEG_RL) | (1u << CIQR_LEG_RR), 1u << 5).err, CIQR_OK);
    EXPECT_FALSE(ctrl_test_servo(6).torque());
    ASSERT_EQ(r.mode(LINK_MODE_MUD).err, CIQR_OK);
    r.clear();
    r.ticks(5);
    EXPECT_EQ(r.c->fin.fins.leg[0], CIQR_LEG_FL);
    EXPECT_EQ(r.c->fin.fins.leg[1], CIQR_LEG_FR);
    EXPECT_EQ(r.c->fin.fin_count, 2u);
    auto goals = goal_writes(ctrl_test_bus_take());
    ASSERT_FALSE(goals.empty());
    for (auto &[id, t] : ctrl_test_goals(goals.back())) {
        (void)t;
        EXPECT_NE(id, 6u);
    }
}

TEST(CtrlMotion, crawl_needs_its_leg)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.set_u8("crawl.leg", CIQR_LEG_FR).err, CIQR_OK);
    ASSERT_EQ(r.damage(1u << CIQR_LEG_FR, 0).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_MUD).err, CIQR_OK);
    link_ack_t a = r.mode(LINK_MODE_CRAWL);
    EXPECT_EQ(a.err, CIQR_ERR_STATE);
    EXPECT_EQ(a.detail, (uint32_t)LINK_MODE_MUD);
    ASSERT_EQ(r.set_u8("crawl.leg", 255).err, CIQR_OK);
    EXPECT_EQ(r.mode(LINK_MODE_CRAWL).err, CIQR_OK);
    // No fin leg at all: MUD and SLMIC refused.
    ASSERT_EQ(r.damage(0x0F, 0).err, CIQR_OK);
    EXPECT_EQ(r.mode(LINK_MODE_SLMIC).err, CIQR_ERR_STATE);
}

TEST(CtrlMotion, sequence_set_is_checked_and_played)
{
    ctrl_test_rig r;
    r.boot();
    link_msg_t m{};
    m.type = LINK_MSG_SEQUENCE_SET;
    m.as.sequence_set.step_ms = 100;
    for (int k = 0; k < 5; k++) {
        for (int j = 0; j < 12; j++) {
            m.as.sequence_set.angle_cdeg[k][j] = (int16_t)(k * 500); // 0, 5, ..., 20 deg
        }
    }
    m.as.sequence_set.angle_cdeg[2][0] = 9000; // hip yaw 90 deg: beyond +-60
    EXPECT_EQ(r.ack(m).err, CIQR_ERR_RANGE);
    m.as.sequence_set.angle_cdeg[2][0] = 1000;
    ASSERT_EQ(r.ack(m).err, CIQR_OK);
    EXPECT_FLOAT_EQ(r.get_param("seq.hold_s").value.as.f32, 0.1f);
    ASSERT_EQ(r.set_f32("safety.max_speed_dps", 1000.0f).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_SEQUENCE).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.clear();
    r.ticks(25); // 0.5 s = one round of five 0.1 s actions
    auto goals = goal_writes(ctrl_test_bus_take());
    ASSERT_EQ(goals.size(), 25u);
    // Tick k runs at 20 ms * (k+1): action floor(t / 0.1) mod 5.
    EXPECT_NEAR(ticks_to_deg(ctrl_test_goals(goals[3])[1].second), 0.0f, 0.3f);   // t = 0.08
    EXPECT_NEAR(ticks_to_deg(ctrl_test_goals(goals[12])[1].second), 10.0f, 0.3f); // t = 0.26: action 2
    EXPECT_NEAR(ticks_to_deg(ctrl_test_goals(goals[18])[1].second), 15.0f, 0.3f); // t = 0.38: action 3
}

TEST(CtrlMotion, fin_choice_follows_the_documented_rule)
{
    ciqr_leg_t f[2];
    EXPECT_EQ(ctrl_choose_fins(0x0F, f), 2u);
    EXPECT_EQ(f[0], CIQR_LEG_FL);
    EXPECT_EQ(f[1], CIQR_LEG_FR);
    EXPECT_EQ(ctrl_choose_fins(0x0E, f), 2u); // FL lost: the rear pair
    EXPECT_EQ(f[0], CIQR_LEG_RL);
    EXPECT_EQ(f[1], CIQR_LEG_RR);
    EXPECT_EQ(ctrl_choose_fins(0x09, f), 2u); // case C: FL + RR, L1 the left one
    EXPECT_EQ(f[0], CIQR_LEG_FL);
    EXPECT_EQ(f[1], CIQR_LEG_RR);
    EXPECT_EQ(ctrl_choose_fins(0x06, f), 2u); // FR + RL: L1 = RL (left)
    EXPECT_EQ(f[0], CIQR_LEG_RL);
    EXPECT_EQ(f[1], CIQR_LEG_FR);
    EXPECT_EQ(ctrl_choose_fins(0x0A, f), 2u); // FR + RR: same side, L1 front
    EXPECT_EQ(f[0], CIQR_LEG_FR);
    EXPECT_EQ(f[1], CIQR_LEG_RR);
    EXPECT_EQ(ctrl_choose_fins(0x04, f), 1u); // one leg: both fins
    EXPECT_EQ(f[0], CIQR_LEG_RL);
    EXPECT_EQ(f[1], CIQR_LEG_RL);
    EXPECT_EQ(ctrl_choose_fins(0x00, f), 0u);
}

TEST(CtrlMotion, mud_feedback_widens_the_left_fin_after_a_left_turn)
{
    // yaw_err > 0: turned left (CCW); L1 (left) wider, L2 (right) narrower.
    EXPECT_FLOAT_EQ(ctrl_mud_width_deg(CIQR_LEG_FL, 6.0f, 0.2f, 10.0f, 12.0f), 8.0f);
    EXPECT_FLOAT_EQ(ctrl_mud_width_deg(CIQR_LEG_FR, 6.0f, 0.2f, 10.0f, 12.0f), 4.0f);
    EXPECT_FLOAT_EQ(ctrl_mud_width_deg(CIQR_LEG_RL, 6.0f, 0.2f, -10.0f, 12.0f), 4.0f);
    EXPECT_FLOAT_EQ(ctrl_mud_width_deg(CIQR_LEG_FL, 6.0f, 0.2f, 100.0f, 12.0f), 12.0f);
    EXPECT_FLOAT_EQ(ctrl_mud_width_deg(CIQR_LEG_FR, 6.0f, 0.2f, 100.0f, 12.0f), 0.0f);
    EXPECT_FLOAT_EQ(ctrl_mud_width_deg(CIQR_LEG_FR, 6.0f, 0.2f, NAN, 12.0f), 6.0f);
}

/* Inject still samples, then a left turn, in lockstep with the ticks. */
void inject(ctrl_test_rig &r, uint32_t &t_us, float gyro_z_dps, unsigned samples)
{
    link_msg_t m{};
    m.type = LINK_MSG_SENSOR_INJECT;
    for (unsigned k = 0; k < samples; k++) {
        t_us += 10000;
        m.as.sensor_inject.time_us = t_us;
        m.as.sensor_inject.gyro_dps[2] = gyro_z_dps;
        m.as.sensor_inject.accel_g[2] = 1.0f;
        ctrl_test_send(m, (uint16_t)(t_us / 10000));
        r.poll();
        r.step(10000);
    }
}

TEST(CtrlMotion, mud_mode_steers_against_the_yaw_error)
{
    ctrl_test_rig r;
    r.boot();
    r.settle_heading(); // AHRS levelled, past its initialisation, bias known
    uint32_t t = r.imu_t_us;
    // Widths that no yaw error here can clamp: the test is about the sign and
    // the symmetry of the feedback, w = w0 +- k * error.
    ASSERT_EQ(r.set_f32("mud.w0_deg", 6.0f).err, CIQR_OK);
    ASSERT_EQ(r.set_f32("mud.k", 0.2f).err, CIQR_OK);
    ASSERT_EQ(r.set_f32("mud.w_max_deg", 12.0f).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_MUD).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    inject(r, t, 20.0f, 50); // +10 deg in 0.5 s: turned left
    inject(r, t, 0.0f, 60);  // past a fin boundary (1 s period)
    link_telemetry_t tm{};
    ASSERT_TRUE(r.last_telemetry(&tm));
    EXPECT_GT(tm.yaw_deg, 5.0f);
    EXPECT_EQ(tm.mode, LINK_MODE_MUD);
    EXPECT_GT(tm.wm1_deg, tm.wm2_deg); // L1 = FL (left) wider
    EXPECT_NEAR(tm.wm1_deg + tm.wm2_deg, 12.0f, 1e-3f);
}

TEST(CtrlMotion, slmic_learns_once_per_fin_cycle_and_saves_when_done)
{
    ctrl_test_rig r;
    r.boot();
    r.settle_heading();
    ASSERT_EQ(r.set_u32("slmic.steps", 3).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_SLMIC).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.ticks(51); // one fin cycle (1 s) and the tick that opens the next
    EXPECT_EQ(r.c->fin.ql.table.steps, 1u);
    link_telemetry_t tm{};
    r.ticks(5);
    ASSERT_TRUE(r.last_telemetry(&tm));
    EXPECT_NE(tm.slmic_state, LINK_SLMIC_NONE);
    EXPECT_NE(tm.slmic_action, LINK_SLMIC_NONE);
    EXPECT_EQ(tm.slmic_step, 1u);
    EXPECT_EQ(tm.pos_source, LINK_POS_ODOMETRY); // no fix: dead reckoning
    EXPECT_GT(tm.wm1_deg, 0.0f);
    EXPECT_TRUE(r.events(LINK_EVENT_LEARNING_FINISHED).empty());
    r.ticks(100);
    EXPECT_EQ(r.c->fin.ql.table.steps, 3u); // learning ended at 3
    auto lf = r.events(LINK_EVENT_LEARNING_FINISHED);
    ASSERT_EQ(lf.size(), 1u);
    EXPECT_EQ(lf[0].detail, 3u);
    // Saved (lockstep: at once): a restart finds the table.
    r.boot(true, true);
    EXPECT_FALSE(r.info().board_flags & CTRL_FLAG_QTABLE_DEFAULT);
    EXPECT_EQ(r.c->fin.ql.table.steps, 3u);
    EXPECT_EQ(r.c->fin.ql.table.origin, QL_ORIGIN_SIM);
}

TEST(CtrlMotion, slmic_learning_end_on_a_real_clock_saves_at_disarm)
{
    ctrl_test_rig r;
    r.boot(false);
    ASSERT_EQ(r.set_u32("slmic.steps", 1).err, CIQR_OK);
    ASSERT_EQ(r.set_u16("link.timeout_ms", 0).err, CIQR_OK);
    // 3 s still on the board's own IMU: the heading becomes ready.
    uint32_t t = 0;
    for (; t < 3000000; t += 10000) {
        ctrl_test_set_time_us(t);
        hal_imu_sample_t s{};
        s.time_us = t;
        s.accel_g[2] = 1.0f;
        ctrl_test_push_imu(s);
        r.poll();
    }
    ASSERT_TRUE(r.info().board_flags & CTRL_FLAG_HEADING_READY);
    ASSERT_EQ(r.mode(LINK_MODE_SLMIC).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    for (uint32_t end = t + 1100000; t <= end; t += 10000) {
        ctrl_test_set_time_us(t);
        r.poll();
    }
    ASSERT_EQ(r.events(LINK_EVENT_LEARNING_FINISHED).size(), 1u);
    EXPECT_TRUE(r.c->fin.save_pending);
    ASSERT_EQ(r.ack_empty(LINK_MSG_DISARM).err, CIQR_OK);
    EXPECT_FALSE(r.c->fin.save_pending);
    r.boot(false, true);
    EXPECT_EQ(r.c->fin.ql.table.steps, 1u);
    EXPECT_EQ(r.c->fin.ql.table.origin, QL_ORIGIN_ROBOT);
}

TEST(CtrlMotion, slmic_progress_comes_from_position_fixes)
{
    ctrl_test_rig r;
    r.boot();
    r.settle_heading();
    ASSERT_EQ(r.mode(LINK_MODE_SLMIC).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    link_msg_t m{};
    m.type = LINK_MSG_POSITION_FIX;
    m.as.position_fix.quality = 90;
    m.as.position_fix.source = LINK_POS_SIMULATOR;
    ASSERT_EQ(r.set_f32("slmic.target_cm", 3.0f).err, CIQR_OK);
    ASSERT_EQ(r.set_bool("slmic.reward_linear", false).err, CIQR_OK); // Eq. 24's step rule
    // 4 cm forward per second: above the 3 cm target, so every step earns +10 (+ R_s 0).
    for (int k = 0; k <= 102; k++) {
        m.as.position_fix.x_m = 0.04f * (float)k * 0.02f;
        ctrl_test_send(m, (uint16_t)(1000 + k));
        r.poll();
        r.step(20000);
    }
    EXPECT_EQ(r.c->fin.ql.table.steps, 2u);
    EXPECT_FLOAT_EQ(r.c->fin.reward, 10.0f);
    link_telemetry_t tm{};
    ASSERT_TRUE(r.last_telemetry(&tm));
    EXPECT_EQ(tm.pos_source, LINK_POS_SIMULATOR);
    EXPECT_NEAR(tm.pos_x_m, 0.04f * 100 * 0.02f, 0.01f);
}

// slmic.target_auto (ctrl_fins.c): the R_a target follows the factor times the
// mean progress of the table's learning cycles, slmic.target_cm / factor
// weighing as 4 of them; 0 keeps slmic.target_cm.
TEST(CtrlMotion, slmic_target_follows_the_robots_own_progress)
{
    for (float factor : {2.0f, 0.0f}) {
        ctrl_test_rig r;
        r.boot();
        r.settle_heading();
        ASSERT_EQ(r.mode(LINK_MODE_SLMIC).err, CIQR_OK);
        ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
        ASSERT_EQ(r.set_f32("slmic.target_cm", 20.0f).err, CIQR_OK);
        ASSERT_EQ(r.set_f32("slmic.target_auto", factor).err, CIQR_OK);
        link_msg_t m{};
        m.type = LINK_MSG_POSITION_FIX;
        m.as.position_fix.quality = 90;
        m.as.position_fix.source = LINK_POS_SIMULATOR;
        // 4 cm forward per second, one fin cycle per second: 4 cm a cycle.
        for (int k = 0; k <= 153; k++) {
            m.as.position_fix.x_m = 0.04f * (float)k * 0.02f;
            ctrl_test_send(m, (uint16_t)(1000 + k));
            r.poll();
            r.step(20000);
        }
        ASSERT_EQ(r.c->fin.ql.table.steps, 3u);
        const float target = r.c->fin.ql.table.settings.distance_target_cm;
        if (factor == 0.0f) {
            EXPECT_FLOAT_EQ(target, 20.0f);
            EXPECT_EQ(r.c->fin.progress_cycles, 0u);
            continue;
        }
        ASSERT_EQ(r.c->fin.progress_cycles, 3u);
        EXPECT_NEAR(r.c->fin.progress_sum_cm, 12.0f, 0.3f);
        EXPECT_FLOAT_EQ(target, factor * (20.0f / factor * 4.0f + r.c->fin.progress_sum_cm) / 7.0f);
        EXPECT_NEAR(target, 2.0f * (40.0f + 12.0f) / 7.0f, 0.1f); // 14.9 cm, on its way to 8
        // A parameter change restarts the mean from slmic.target_cm.
        ASSERT_EQ(r.set_f32("slmic.target_cm", 10.0f).err, CIQR_OK);
        EXPECT_FLOAT_EQ(r.c->fin.ql.table.settings.distance_target_cm, 10.0f);
        EXPECT_EQ(r.c->fin.progress_cycles, 0u);
    }
}

TEST(CtrlMotion, mode_change_cancels_the_open_step_and_qtable_set_is_refused_while_learning)
{
    ctrl_test_rig r;
    r.boot();
    r.settle_heading();
    ASSERT_EQ(r.mode(LINK_MODE_SLMIC).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.ticks(10);
    EXPECT_TRUE(r.c->fin.cycle_open);
    link_msg_t q{};
    q.type = LINK_MSG_QTABLE_SET;
    q.as.qtable.len = 0;
    EXPECT_EQ(r.ack(q).err, CIQR_ERR_STATE);
    ASSERT_EQ(r.mode(LINK_MODE_STAND).err, CIQR_OK);
    EXPECT_FALSE(r.c->fin.cycle_open);
    r.ticks(60);
    EXPECT_EQ(r.c->fin.ql.table.steps, 0u);
    EXPECT_EQ(r.ack(q).err, CIQR_ERR_TRUNCATED); // not learning: the import's own verdict
}

} // namespace

// A slow turn (1 deg/s: below the AHRS's stationary threshold) with a quiet
// accelerometer looks like a robot standing still with a gyro bias. While a
// gait runs the controller must not let the filter learn it away, or the yaw
// stops following the robot and the heading feedback and the Q-states go
// blind (seen in the simulator: true yaw -23 deg, fused 0).
static float yaw_after_slow_turn(uint8_t mode, bool armed)
{
    ctrl_test_rig r;
    r.boot();
    uint32_t t = 0;
    inject(r, t, 0.0f, 150); // levelled, initialised
    if (mode != LINK_MODE_IDLE) {
        EXPECT_EQ(r.mode(mode).err, CIQR_OK);
    }
    if (armed) {
        EXPECT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    }
    inject(r, t, 1.0f, 1000); // 10 s at 1 deg/s
    link_telemetry_t tm{};
    EXPECT_TRUE(r.last_telemetry(&tm));
    return tm.yaw_deg;
}

TEST(CtrlMotion, a_slow_turn_while_walking_is_not_learned_as_gyro_bias)
{
    EXPECT_NEAR(yaw_after_slow_turn(LINK_MODE_TROT, true), 10.0f, 1.0f);
    // Disarmed and idle the same samples are a still robot with a 1 deg/s
    // bias: the filter learns it, and the yaw stays well short of 10 deg.
    EXPECT_LT(yaw_after_slow_turn(LINK_MODE_IDLE, false), 6.0f);
}

TEST(CtrlMotion, a_heading_steered_mode_stands_until_the_heading_is_ready)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_MUD).err, CIQR_OK); // accepted at once, started later
    r.ticks(60);                                   // no IMU at all: never ready
    link_info_t i = r.info();
    EXPECT_EQ(i.mode, LINK_MODE_MUD);
    EXPECT_TRUE(i.board_flags & CTRL_FLAG_HEADING_WAIT);
    EXPECT_FALSE(i.board_flags & CTRL_FLAG_HEADING_READY);
    link_telemetry_t tm{};
    ASSERT_TRUE(r.last_telemetry(&tm));
    EXPECT_TRUE(tm.heading_wait);
    EXPECT_FALSE(tm.heading_ready);
    EXPECT_EQ(tm.wm1_deg, 0.0f); // no fin cycle ran
    // The stand pose, not the fins: FR's hip pitch (ID 5) at the stand's 45 deg.
    EXPECT_NEAR(r.c->sv.target_deg[4], gait_stand_default.q_deg[1], 1e-3f);
    // Still samples: the AHRS levels and learns its bias, then MUD starts by itself.
    r.settle_heading();
    r.ticks(60);
    i = r.info();
    EXPECT_FALSE(i.board_flags & CTRL_FLAG_HEADING_WAIT);
    ASSERT_TRUE(r.last_telemetry(&tm));
    EXPECT_TRUE(tm.heading_ready);
    EXPECT_FALSE(tm.heading_wait);
    EXPECT_GT(tm.wm1_deg, 0.0f);
}

TEST(CtrlMotion, trot_does_not_wait_for_the_heading)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_TROT).err, CIQR_OK);
    r.ticks(5);
    EXPECT_FALSE(r.info().board_flags & CTRL_FLAG_HEADING_WAIT);
    EXPECT_FALSE(r.c->heading_wait);
}

TEST(CtrlMotion, slmic_steers_the_travel_direction_measured_from_fixes)
{
    ctrl_test_rig r;
    r.boot();
    r.settle_heading(); // yaw 0, held: the body faces +x all along
    ASSERT_EQ(r.set_u32("slmic.steps", 0).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_SLMIC).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    link_msg_t m{};
    m.type = LINK_MSG_POSITION_FIX;
    m.as.position_fix.quality = 90;
    m.as.position_fix.source = LINK_POS_SIMULATOR;
    // 5 cm per second along +20 deg (left of the heading): a body slipping sideways.
    const float dir = 20.0f * 3.14159265f / 180.0f;
    link_telemetry_t tm{};
    bool seen_without = false;
    for (int k = 0; k <= 300; k++) {
        const float d_m = 0.05f * (float)k * 0.02f;
        m.as.position_fix.x_m = d_m * std::cos(dir);
        m.as.position_fix.y_m = d_m * std::sin(dir);
        ctrl_test_send(m, (uint16_t)(2000 + k));
        r.poll();
        r.step(20000);
        if (k == 120 && r.last_telemetry(&tm)) {
            seen_without = !tm.course_fix; // fewer than 3 measured cycles yet
        }
    }
    EXPECT_TRUE(seen_without);
    ASSERT_TRUE(r.last_telemetry(&tm));
    EXPECT_TRUE(tm.course_fix);
    EXPECT_NEAR(r.c->fin.slip_deg, 20.0f, 0.5f);
    EXPECT_EQ(tm.slmic_state, (uint8_t)QL_STATE_S5); // course error +20: S5, though the yaw is 0
    // Without slip compensation the same motion is on course (S3): only the yaw counts.
    ASSERT_EQ(r.set_bool("slmic.slip_comp", false).err, CIQR_OK);
    r.ticks(60);
    ASSERT_TRUE(r.last_telemetry(&tm));
    EXPECT_FALSE(tm.course_fix);
    EXPECT_EQ(tm.slmic_state, (uint8_t)QL_STATE_S3);
}
