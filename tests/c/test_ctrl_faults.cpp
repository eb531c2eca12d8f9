// Servo fault detection: silence (with the sync-read chain rule), hardware
// errors, over temperature, tracking, jams, intermittent answers; what a fault does (mask, exclusion,
// events, telemetry, auto recovery); servos absent at boot and recovered.
#include <gtest/gtest.h>

#include "ctrl_test_rig.hpp"

namespace {

constexpr int kGoal = 30;
constexpr int kPresent = 37;

std::vector<uint8_t> last_read_ids(const std::vector<ctrl_test_packet_t> &log)
{
    auto reads = ctrl_test_filter(log, DXL_INST_SYNC_READ, kPresent);
    return reads.empty() ? std::vector<uint8_t>{} : ctrl_test_sync_ids(reads.back(), 0);
}

std::vector<uint8_t> last_goal_ids(const std::vector<ctrl_test_packet_t> &log)
{
    auto w = ctrl_test_filter(log, DXL_INST_SYNC_WRITE, kGoal);
    return w.empty() ? std::vector<uint8_t>{} : ctrl_test_sync_ids(w.back(), 2);
}

bool contains(const std::vector<uint8_t> &v, uint8_t id)
{
    for (uint8_t x : v) {
        if (x == id) {
            return true;
        }
    }
    return false;
}

void armed_in(ctrl_test_rig &r, uint8_t mode)
{
    r.boot();
    ASSERT_EQ(r.mode(mode).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.ticks(5);
    r.clear();
}

TEST(CtrlFaults, a_silent_servo_is_detected_after_n_polls_and_only_it)
{
    ctrl_test_rig r;
    armed_in(r, LINK_MODE_TROT);
    const unsigned n = r.c->pval[CTRL_P_F_NOREPLY].u; // fault.no_reply_n
    ctrl_test_servo(5).no_reply = true;              // FR hip pitch; 6..12 become its victims
    r.ticks(n - 1u);
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    EXPECT_TRUE(r.events(LINK_EVENT_SERVO_FAULT).empty());
    r.ticks(1); // the n-th poll
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 4);
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].arg, 5u);
    EXPECT_EQ(ev[0].detail & 0xFFu, LINK_SERVO_FAULT_NO_RESPONSE);
    auto dc = r.events(LINK_EVENT_DAMAGE_CHANGED);
    ASSERT_EQ(dc.size(), 1u);
    EXPECT_EQ(dc[0].arg, 1u << CIQR_LEG_FR);
    EXPECT_EQ(dc[0].detail, 1u << 4);
    // Left out of every later read and write; the victims answer again.
    (void)ctrl_test_bus_take();
    r.ticks(10);
    auto log = ctrl_test_bus_take();
    auto reads = last_read_ids(log);
    EXPECT_EQ(reads.size(), 11u);
    EXPECT_FALSE(contains(reads, 5));
    auto goals = last_goal_ids(log);
    EXPECT_EQ(goals.size(), 11u);
    EXPECT_FALSE(contains(goals, 5));
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 4);
    link_telemetry_t t{};
    ASSERT_TRUE(r.last_telemetry(&t));
    EXPECT_EQ(t.servo_fault, 1u << 4);
    EXPECT_EQ(t.servo_responding, LINK_JOINT_MASK_ALL & ~(1u << 4));
    EXPECT_EQ(t.damaged_legs, 1u << CIQR_LEG_FR);
    EXPECT_EQ(t.present_cdeg[4], LINK_CDEG_INVALID);
    link_info_t i = r.info();
    EXPECT_EQ(i.servo_fault, 1u << 4);
    EXPECT_EQ(i.damaged_joints, 1u << 4);
    EXPECT_EQ(i.mode, LINK_MODE_TROT); // no auto recovery by default
}

TEST(CtrlFaults, auto_recover_switches_to_the_recover_mode)
{
    ctrl_test_rig r;
    r.boot();
    r.settle_heading();
    ASSERT_EQ(r.set_bool("fault.auto_recover", true).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_TROT).err, CIQR_OK);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    r.ticks(5);
    for (unsigned id = 10; id <= 12; id++) {
        ctrl_test_servo(id).on_bus = false; // leg RR gone (damage case A)
    }
    r.ticks(3u * r.c->pval[CTRL_P_F_NOREPLY].u + 3u); // one suspect at a time (the chain rule)
    EXPECT_EQ(r.c->sv.fault_mask, 0x7u << 9);
    EXPECT_EQ(r.c->mode, LINK_MODE_SLMIC);
    auto mc = r.events(LINK_EVENT_MODE_CHANGED);
    ASSERT_FALSE(mc.empty());
    EXPECT_EQ(mc.back().arg, LINK_MODE_SLMIC);
    EXPECT_EQ(mc.back().detail, (uint32_t)LINK_MODE_TROT);
    // The fins: the front pair; the learner runs on them.
    r.ticks(60);
    EXPECT_EQ(r.c->fin.fins.leg[0], CIQR_LEG_FL);
    EXPECT_EQ(r.c->fin.fins.leg[1], CIQR_LEG_FR);
    EXPECT_GE(r.c->fin.ql.table.steps, 1u);
}

TEST(CtrlFaults, a_jammed_joint_fails_within_100_ms_of_its_goal_moving)
{
    ctrl_test_rig r;
    r.boot();
    ctrl_test_servo(3).stuck = true; // FL knee stays at 0 deg
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_STAND).err, CIQR_OK); // knee goal -> -90 deg at 240 deg/s
    r.ticks(1);
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    r.ticks(4); // 100 ms at 50 Hz: 4.8 deg away after one tick, then fault.jam_ms = 40
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 2);
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].arg, 3u);
    EXPECT_EQ(ev[0].detail & 0xFFu, LINK_SERVO_FAULT_JAMMED);
    EXPECT_FALSE(ctrl_test_servo(3).torque());
    EXPECT_TRUE(ctrl_test_servo(2).torque());
}

TEST(CtrlFaults, a_joint_held_off_a_goal_that_holds_still_is_not_jammed)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_STAND).err, CIQR_OK);
    r.ticks(40); // standing: every goal reached and still
    ASSERT_EQ(r.c->sv.fault_mask, 0u);
    // The knee stalls 10 deg short (a leg under the body's weight): below
    // fault.track_deg, and the goal does not move, so no jam either.
    ctrl_test_servo_t &s = ctrl_test_servo(3);
    s.stuck = true;
    uint16_t off = (uint16_t)(s.present_ticks() + 34); // ~10 deg
    s.mem[37] = (uint8_t)off;
    s.mem[38] = (uint8_t)(off >> 8);
    r.ticks(200);
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    EXPECT_TRUE(r.events(LINK_EVENT_SERVO_FAULT).empty());
}

TEST(CtrlFaults, a_still_joint_pushing_at_its_torque_limit_is_stalled_not_jammed)
{
    ctrl_test_rig r;
    r.boot();
    ctrl_test_servo_t &s = ctrl_test_servo(3);
    s.stuck = true;
    s.mem[41] = (uint8_t)(900 & 0xFF); // Present Load 900 of 1023: pushing hard
    s.mem[42] = (uint8_t)(900 >> 8);
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_STAND).err, CIQR_OK);
    r.ticks(20);
    EXPECT_EQ(r.c->sv.fault_mask, 0u); // no jam: a leg held by the body's weight
    r.ticks(15);                        // the tracking rule still takes it (500 ms beyond 20 deg)
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].detail & 0xFFu, LINK_SERVO_FAULT_TRACKING);
}

TEST(CtrlFaults, an_intermittent_servo_fails_though_it_never_misses_n_in_a_row)
{
    ctrl_test_rig r;
    armed_in(r, LINK_MODE_TROT);
    unsigned ticks = 0;
    while (r.c->sv.fault_mask == 0u && ticks < 32u) {
        ctrl_test_servo(7).no_reply = ticks % 2u == 0u; // every other answer lost
        r.ticks(1);
        ticks++;
    }
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 6);
    // The second miss (fault.flaky_n = 2) that a servo before it in the poll
    // witnessed: a poll in which it comes first (the order rotates) says nothing.
    EXPECT_LE(ticks, 5u);
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].arg, 7u);
    EXPECT_EQ(ev[0].detail & 0xFFu, LINK_SERVO_FAULT_INTERMITTENT);
}

TEST(CtrlFaults, a_stalled_bus_is_not_taken_for_an_intermittent_first_servo)
{
    ctrl_test_rig r;
    armed_in(r, LINK_MODE_TROT);
    // Every other poll nothing answers at all (a stalled bus or host): the
    // first servo of each of those polls is silent, but nobody witnessed it.
    for (unsigned t = 0; t < 48u; t++) {
        for (unsigned id = 1; id <= 12; id++) {
            ctrl_test_servo(id).no_reply = t % 2u == 0u;
        }
        r.ticks(1);
    }
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    EXPECT_TRUE(r.events(LINK_EVENT_SERVO_FAULT).empty());
}

TEST(CtrlFaults, at_the_default_rate_an_intermittent_servo_fails_within_100_ms)
{
    // Half the answers lost at random (a loose connector), on every servo
    // in turn and at every phase of the poll's rotation: at 200 Hz the rule
    // sees 20 polls in 100 ms, where 50 Hz gave it 5 (ctrl.rate_hz default).
    uint32_t lcg = 12345u;
    auto coin = [&lcg]() {
        lcg = lcg * 1664525u + 1013904223u;
        return (lcg >> 16) & 1u;
    };
    unsigned named_silent = 0;
    for (unsigned trial = 0; trial < 36u; trial++) {
        ctrl_test_rig r;
        r.rate_hz = 0;
        armed_in(r, LINK_MODE_TROT);
        r.ticks(trial % 12u); // another servo first in the poll's order
        r.clear();
        const uint8_t id = (uint8_t)(1u + trial % 12u);
        unsigned ticks = 0, first_run = 0;
        bool answered = false;
        while (r.c->sv.fault_mask == 0u && ticks < 40u) {
            bool lost = coin() != 0u;
            answered = answered || !lost;
            first_run += answered ? 0u : 1u;
            ctrl_test_servo(id).no_reply = lost;
            r.ticks(1);
            ticks++;
        }
        EXPECT_EQ(r.c->sv.fault_mask, 1u << (id - 1u)) << "trial " << trial;
        EXPECT_LE(ticks * r.period_us(), 100000u) << "trial " << trial;
        auto ev = r.events(LINK_EVENT_SERVO_FAULT);
        ASSERT_EQ(ev.size(), 1u);
        // Named intermittent, unless its first fault.no_reply_n polls were all
        // lost: then it went silent before it ever answered again (reason 1).
        const bool silent_first = first_run >= r.c->pval[CTRL_P_F_NOREPLY].u;
        EXPECT_EQ(ev[0].detail & 0xFFu, silent_first ? LINK_SERVO_FAULT_NO_RESPONSE : LINK_SERVO_FAULT_INTERMITTENT)
            << "trial " << trial;
        named_silent += silent_first ? 1u : 0u;
    }
    EXPECT_LE(named_silent, 2u); // about one in 256 starts with that run
}

TEST(CtrlFaults, one_miss_in_sixteen_polls_is_tolerated_two_are_not)
{
    ctrl_test_rig r;
    armed_in(r, LINK_MODE_TROT);
    for (unsigned t = 0; t < 200u; t++) {
        ctrl_test_servo(7).no_reply = t % 16u == 0u;
        r.ticks(1);
    }
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    for (unsigned t = 0; t < 16u && r.c->sv.fault_mask == 0u; t++) {
        ctrl_test_servo(7).no_reply = t % 8u == 0u;
        r.ticks(1);
    }
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 6); // two in sixteen fail it (fault.flaky_n = 2)
}

TEST(CtrlFaults, answers_lost_to_bus_noise_are_not_an_intermittent_servo)
{
    ctrl_test_rig r;
    armed_in(r, LINK_MODE_TROT);
    // Every other status packet of servo 7 arrives with a bad CRC: it
    // answered, into the noise. Misses of a noisy poll say nothing about
    // the servo (the chain after it answers, so the bus is fine otherwise).
    for (unsigned t = 0; t < 64u; t++) {
        ctrl_test_servo(7).garbled = t % 2u == 0u;
        r.ticks(1);
    }
    ctrl_test_servo(7).garbled = false;
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    EXPECT_TRUE(r.events(LINK_EVENT_SERVO_FAULT).empty());
    // The same pattern of silence (nothing sent) fails it within a few polls.
    unsigned ticks = 0;
    while (r.c->sv.fault_mask == 0u && ticks < 16u) {
        ctrl_test_servo(7).no_reply = ticks % 2u == 0u;
        r.ticks(1);
        ticks++;
    }
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 6);
    EXPECT_LE(ticks, 5u);
}

TEST(CtrlFaults, a_stuck_joint_fails_by_tracking_when_the_jam_rule_is_slower)
{
    ctrl_test_rig r;
    r.boot();
    ASSERT_EQ(r.set_u16("fault.jam_ms", 60000).err, CIQR_OK);
    ctrl_test_servo(3).stuck = true; // FL knee stays at 0 deg
    ASSERT_EQ(r.ack_empty(LINK_MSG_ARM).err, CIQR_OK);
    ASSERT_EQ(r.mode(LINK_MODE_STAND).err, CIQR_OK); // knee goal -> -90 deg
    // 20 deg of error after ~5 ticks, then fault.track_ms = 500 ms.
    r.ticks(20);
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    r.ticks(15);
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 2);
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].arg, 3u);
    EXPECT_EQ(ev[0].detail & 0xFFu, LINK_SERVO_FAULT_TRACKING);
    // Torqued off.
    EXPECT_FALSE(ctrl_test_servo(3).torque());
    EXPECT_TRUE(ctrl_test_servo(2).torque());
}

TEST(CtrlFaults, a_hardware_error_fails_at_once)
{
    ctrl_test_rig r;
    armed_in(r, LINK_MODE_STAND);
    ctrl_test_servo(7).hw_error = 0x01; // overload
    r.ticks(1);
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 6);
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].arg, 7u);
    EXPECT_EQ(ev[0].detail, LINK_SERVO_FAULT_HARDWARE | (0x01u << 8));
}

TEST(CtrlFaults, overheating_fails_at_the_parameter)
{
    ctrl_test_rig r;
    armed_in(r, LINK_MODE_STAND);
    ctrl_test_servo(8).temperature = 60; // at the limit: fine
    r.ticks(2);
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    ctrl_test_servo(8).temperature = 61;
    r.ticks(1);
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 7);
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].detail, LINK_SERVO_FAULT_HARDWARE | (0x02u << 8));
}

TEST(CtrlFaults, a_servo_missing_at_boot_is_failed_and_recovered_while_disarmed)
{
    ctrl_test_reset();
    ctrl_test_servo(10).on_bus = false;
    ctrl_test_rig r;
    r.reinit();
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 9);
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].arg, 10u);
    link_info_t i = r.info();
    EXPECT_EQ(i.servo_fault, 1u << 9);
    EXPECT_EQ(i.damaged_legs, 1u << CIQR_LEG_RR);
    // It comes back (a late power-up): found within a few 0.2 s re-probe periods.
    ctrl_test_servo(10).on_bus = true;
    r.ticks(30);
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    auto rec = r.events(LINK_EVENT_SERVO_RECOVERED);
    ASSERT_EQ(rec.size(), 1u);
    EXPECT_EQ(rec[0].arg, 10u);
    EXPECT_EQ(ctrl_test_servo(10).mem[5], 10u); // made ours again
}

TEST(CtrlFaults, a_hot_servo_is_taken_back_only_once_it_has_cooled)
{
    ctrl_test_rig r;
    armed_in(r, LINK_MODE_STAND);
    ctrl_test_servo(8).temperature = 75;
    r.ticks(1);
    ASSERT_EQ(r.c->sv.fault_mask, 1u << 7);
    ASSERT_EQ(r.ack_empty(LINK_MSG_DISARM).err, CIQR_OK);
    r.ticks(50); // re-probed several times: still hot
    EXPECT_EQ(r.c->sv.fault_mask, 1u << 7);
    EXPECT_EQ(r.events(LINK_EVENT_SERVO_FAULT).size(), 1u);
    EXPECT_TRUE(r.events(LINK_EVENT_SERVO_RECOVERED).empty());
    ctrl_test_servo(8).temperature = 40;
    r.ticks(50);
    EXPECT_EQ(r.c->sv.fault_mask, 0u);
    EXPECT_EQ(r.events(LINK_EVENT_SERVO_RECOVERED).size(), 1u);
}

TEST(CtrlFaults, another_model_is_not_driven)
{
    ctrl_test_reset();
    ctrl_test_servo(1).model = 1060; // an XL430 on a joint
    ctrl_test_rig r;
    r.reinit();
    EXPECT_EQ(r.c->sv.fault_mask, 1u);
    auto ev = r.events(LINK_EVENT_SERVO_FAULT);
    ASSERT_EQ(ev.size(), 1u);
    EXPECT_EQ(ev[0].detail & 0xFFu, LINK_SERVO_FAULT_COMM);
}

TEST(CtrlFaults, arm_needs_a_servo)
{
    ctrl_test_reset();
    for (unsigned id = 1; id <= 12; id++) {
        ctrl_test_servo(id).on_bus = false;
    }
    ctrl_test_rig r;
    r.reinit();
    EXPECT_EQ(r.c->sv.fault_mask, LINK_JOINT_MASK_ALL);
    link_ack_t a = r.ack_empty(LINK_MSG_ARM);
    EXPECT_EQ(a.err, CIQR_ERR_STATE);
    EXPECT_FALSE(r.info().armed);
    r.ticks(5); // keeps running with nothing on the bus
    EXPECT_EQ(r.c->ticks, 5u);
}

} // namespace
