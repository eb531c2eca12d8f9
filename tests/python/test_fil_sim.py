"""The firmware in the loop: the real firmware (ctrl, in process) runs the
PyBullet robot through the servo bus and the link, in lockstep. Each run is a
few simulated seconds."""

import numpy as np

from ciqr_host.link.messages import EventCode, Mode, PosSource, ServoFaultReason
from ciqr_sim.episode import EpisodeSettings, ServoFault, run_episode
from ciqr_sim.episode import stand_until_heading_ready
from ciqr_sim.fil import FilSettings, FirmwareInTheLoop
from ciqr_sim.world import WorldSettings


def wrap(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def test_fil_healthy_robot_trots_forward_in_a_straight_line():
    # Default trot: 15 deg hip-yaw stride about legs mounted at 45 deg, feet
    # 0.110 m from the hip-yaw axes, so each stance sweeps a foot
    # 0.110 (cos 30 - cos 60) = 0.040 m fore-aft; a pair stands for half of
    # the 0.8 s period: 0.10 m/s without slip. Ask for 40 % of that over 3 s
    # (0.12 m): a trot that shuffles or slides goes nowhere near it. The gait
    # is left-right symmetric, so drift comes only from the start and the
    # contacts: allow 3 cm and 5 deg, about what one foot's slip could do; a
    # steering or mirroring mistake on one side curves the path far more.
    r = run_episode(EpisodeSettings(mode="trot", duration_s=3.0))
    assert r.forward_m > 0.12
    assert abs(r.lateral_m) < 0.03
    assert abs(r.yaw_change_deg) < 5.0
    assert r.final_mode == Mode.TROT and r.servo_fault_mask == 0
    assert 0.0 < r.max_tilt_deg < 15.0 and not r.capsized


def test_fil_crawl_moves_the_one_legged_ciqr_forward():
    # Paper Sect. 4.1.3: CIQR crawls 13.34 cm in 20 s on one leg (0.67 cm/s).
    # Ask for a third of that pace ahead over 4 s. Not its direction: the one
    # working leg (FL) pulls the body forward and to the left while it turns
    # right, at 200 Hz about as far left as ahead in the first seconds (at
    # 50 Hz, whose coarser goals the servos followed less closely, a fifth).
    r = run_episode(EpisodeSettings(damage="lost3", mode="crawl", duration_s=4.0))
    assert r.final_mode == Mode.CRAWL
    assert r.forward_m > 0.009


def test_fil_lost_legs_servos_do_not_answer_and_are_marked_at_boot():
    with FirmwareInTheLoop(FilSettings(world=WorldSettings(damage="lost3"))) as fil:  # FL left
        assert sorted(s.servo_id for s in fil.world.bus.servos) == [1, 2, 3]
        info = fil.link.get_info()
        assert info.servo_fault == 0xFF8  # IDs 4..12
        faults = fil.events_of(EventCode.SERVO_FAULT)
        assert [e.arg for e in faults] == list(range(4, 13))
        assert {e.detail & 0xFF for e in faults} == {ServoFaultReason.NO_RESPONSE}
        fil.link.arm()
        fil.link.set_mode(Mode.STAND)
        fil.run(0.2)
        assert fil.link.get_info().servo_responding == 0b111


def _killed_servo_run(auto_recover):
    # Servo 5 (FR hip pitch) goes silent 0.5 s into a trot: it is in the
    # middle of the sync read, so the chain rule matters (6..12 are victims).
    return run_episode(EpisodeSettings(mode="trot", duration_s=1.5, faults=(ServoFault(0.5, 5),),
                                       params={"fault.auto_recover": auto_recover}, telemetry_rate_hz=50))


def _check_fault_detected(r):
    (fault,) = r.events_of(EventCode.SERVO_FAULT)
    assert fault.arg == 5 and fault.detail & 0xFF == ServoFaultReason.NO_RESPONSE
    killed_at_ms = 1000 * (r.mode_start_s + 0.5)
    # fault.no_reply_n = 3 silent polls at 50 Hz, plus the tick phase.
    assert killed_at_ms < fault.time_ms <= killed_at_ms + 4 * 20 + 1
    assert r.servo_fault_mask == 1 << 4  # only the suspect, not its victims
    late = r.telemetry_column("sim_time_s") > fault.time_ms / 1000 + 0.1
    assert set(r.telemetry_column("servo_responding")[late]) == {0x0FFF & ~(1 << 4)}
    assert set(r.telemetry_column("servo_fault")[late]) == {1 << 4}


def test_fil_servo_killed_during_a_trot_with_auto_recover_switches_to_the_recover_mode():
    r = _killed_servo_run(auto_recover=True)
    _check_fault_detected(r)
    changes = [(e.detail, e.arg) for e in r.events_of(EventCode.MODE_CHANGED)]
    assert changes[-1] == (Mode.TROT, Mode.SLMIC)  # fault.recover_mode's default
    assert r.final_mode == Mode.SLMIC


def test_fil_servo_killed_during_a_trot_without_auto_recover_keeps_the_mode_and_marks_the_servo():
    r = _killed_servo_run(auto_recover=False)
    _check_fault_detected(r)
    assert r.final_mode == Mode.TROT
    assert [e.arg for e in r.events_of(EventCode.MODE_CHANGED)][-1] == Mode.TROT


def test_fil_fused_yaw_follows_the_true_yaw_while_turning():
    # A trot steering left turns about 50 deg in 3 s. The IMU's turn-on gyro
    # bias (0.5 deg/s per axis, 1 sigma) cannot be learned while the robot
    # walks and integrates to ~1.75 deg over 3.5 s; samples reach the
    # firmware one physics step late (< 0.2 deg at this rate). So 3 deg.
    r = run_episode(EpisodeSettings(mode="trot", duration_s=3.0, params={"trot.turn_deg": 10.0},
                                    telemetry_rate_hz=50))
    assert r.yaw_change_deg > 30.0
    moving = r.telemetry_column("sim_time_s") >= r.mode_start_s
    err = wrap(r.telemetry_column("yaw_deg") - r.telemetry_column("true_yaw_deg"))[moving]
    assert len(err) >= 100
    assert np.abs(err).max() < 3.0
    # The simulator's ground truth reaches the firmware as POSITION_FIX (SLMIC's distance).
    assert set(r.telemetry_column("pos_source")[moving]) == {PosSource.SIMULATOR}
    pos_err = np.hypot(r.telemetry_column("pos_x_m") - r.telemetry_column("true_x_m"),
                       r.telemetry_column("pos_y_m") - r.telemetry_column("true_y_m"))
    assert pos_err[moving].max() < 0.01  # at most one 20 ms sample old


def _pushed_mud_yaw_deg(k):
    """Yaw of a case-B robot (front fins) 4 s after a counter-clockwise push
    in MUD mode with heading gain `k` (and right after the push)."""
    with FirmwareInTheLoop(FilSettings(world=WorldSettings(damage="B"), params={"mud.k": k})) as fil:
        fil.link.set_damage(0b1100)  # RL, RR lost
        fil.link.arm()
        fil.link.set_mode(Mode.STAND)
        fil.run(0.5)
        stand_until_heading_ready(fil, 10.0)  # MUD would stand until then anyway
        fil.link.set_mode(Mode.MUD)
        fil.run(1.0)
        world = fil.world
        # The stretched-out fins hold the body loosely: a small push turns it a lot.
        for _ in range(60):  # 0.25 s of 0.2 N m about +z
            world.client.applyExternalTorque(world.robot, -1, [0.0, 0.0, 0.2], world.client.WORLD_FRAME)
            fil.step(1)
        after_push = fil.pose()[2]
        fil.run(4.0)
        return after_push, fil.pose()[2]


def test_fil_mud_heading_feedback_turns_the_robot_back_after_a_push():
    # ctrl.h's sign: turned left (yaw error > 0) -> wider left fin -> turns
    # right. Without feedback the pushed robot keeps most of its error.
    pushed_open, end_open = _pushed_mud_yaw_deg(0.0)
    pushed_fb, end_fb = _pushed_mud_yaw_deg(1.0)  # the default mud.k
    assert pushed_open > 3.0 and pushed_fb > 3.0  # the push turned it left
    assert abs(end_fb) < pushed_fb - 2.0  # closed loop: back toward the heading
    assert abs(end_fb) < abs(end_open) - 5.0
    # The stretched-out fins settle back a little by themselves: the feedback
    # must take back clearly more of the push than the open loop does.
    assert pushed_fb - abs(end_fb) > pushed_open - abs(end_open) + 5.0


def _stand_trot_kill_run(ack_time_steps):
    """STAND, TROT and a servo killed mid-trot: ticks, telemetry, events and
    the servo-fault path all happen. Returns the run and how many calls
    into the firmware it took."""
    # At 50 Hz, where a tick falls on one physics step in 4.8, so queuing
    # pays; at the default 200 Hz the firmware is due on 5 steps in 6.
    with FirmwareInTheLoop(FilSettings(world=WorldSettings(damage="B"), ack_time_steps=ack_time_steps,
                                       params={"ctrl.rate_hz": 50})) as fil:
        calls = []
        exchange = fil.firmware.exchange
        fil.firmware.exchange = lambda data=b"": calls.append(len(data)) or exchange(data)
        fil.link.arm()
        fil.link.set_mode(Mode.STAND)
        fil.run(0.3)
        fil.link.set_mode(Mode.TROT)
        fil.run(0.5)
        fil.kill_servo(5)
        fil.run(0.4)
        run = (fil.trajectory().tobytes(), [(r.sim_time_s, r.msg) for r in fil.telemetry],
               [(e.sim_time_s, e.msg) for e in fil.events], fil.firmware.time_us, fil.link.get_info())
        return run, len(calls)


def test_fil_next_event_delivery_is_the_run_of_delivering_every_step():
    # The same frames, delivered at once every physics step (ACKed as the
    # out-of-process loop does) or queued until the firmware's next due time:
    # the same run, bit for bit, with several times fewer calls.
    every_step, every_step_calls = _stand_trot_kill_run(ack_time_steps=True)
    next_event, next_event_calls = _stand_trot_kill_run(ack_time_steps=False)
    assert any(e.code == EventCode.SERVO_FAULT for _, e in every_step[2])
    assert len(every_step[1]) >= 10
    assert next_event[0] == every_step[0]
    assert next_event[1] == every_step[1]
    assert next_event[2] == every_step[2]
    assert next_event[3:] == every_step[3:]
    assert next_event_calls * 3 < every_step_calls
