"""The native XL-320 bus (sim/native, ciqr_sim.native_bus) against the Python
reference (ciqr_sim.xl320, servo_bus, fil.LockstepBusPort): the same status
bytes at the same times, the same control tables, the same joint motion and
the same world, bit for bit. Random sequences are derandomized (the same
examples on every run)."""

import ctypes
import dataclasses
import math
import os
import random

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ciqr_host.errors import CiqrError
from ciqr_sim import dxl_protocol as dxl
from ciqr_sim.fil import LockstepBusPort
from ciqr_sim.joint_backend import FirstOrderJoint
from ciqr_sim.native_bus import NativeLockstepPort, NativeServoBus, native_available, native_unavailable_reason
from ciqr_sim.servo_bus import BusSettings, ServoBus
from ciqr_sim.xl320 import BAUD_RATES_BPS, ITEMS, Xl320Model, Xl320Servo

# Without the library there is nothing to compare; with CIQR_SIM_LIB set (make
# pytest) a missing or stale library is a failure, not a skip.
if not native_available() and not os.environ.get("CIQR_SIM_LIB"):
    pytest.skip(f"native servo emulator not built: {native_unavailable_reason()}", allow_module_level=True)

DELAY = ITEMS["return_delay_time"].address
GOAL = ITEMS["goal_position"].address
TORQUE = ITEMS["torque_enable"].address
PRESENT = ITEMS["present_position"].address
RANDOM = settings(derandomize=True, database=None, deadline=None, max_examples=300,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: (ID, start angle, time constant, stiffness): two servos share ID 2, as after a careless ID write.
JOINTS = ((1, 0.0, 0.02, 2.0), (2, 0.3, 0.03, 1.5), (3, -0.2, 0.005, 0.0), (2, 1.0, 0.02, 2.0))
ODD_MODEL = Xl320Model(stall_torque_nm=0.5, no_load_speed_rpm=100.0, deg_per_tick=0.3, center_tick=500,
                       supply_voltage_v=7.0, temperature_c=40.4, firmware_version=31, min_torque_fraction=0.2)


def bus_pair(joints=JOINTS, model=Xl320Model(), baud=1_000_000):
    """The same bus twice: Python reference, native twin."""
    reference = ServoBus([Xl320Servo(i, FirstOrderJoint(q, tc, k), model) for i, q, tc, k in joints],
                         BusSettings(baud))
    native = NativeServoBus(BusSettings(baud))
    for i, q, tc, k in joints:
        native.add_first_order(i, model, q, tc, k)
    return reference, native


def assert_same_state(reference, native):
    assert reference._wire_free_s == native._wire_free_s
    assert reference.next_reply_time_s() == native.next_reply_time_s()
    assert reference.max_return_delay_s() == native.max_return_delay_s()
    for a, b in zip(reference.servos, native.servos, strict=True):
        assert bytes(a.memory) == bytes(b.memory)
        assert a.joint.state() == b.joint.state()
        assert a.servo_id == b.servo_id and a.torque_enabled == b.torque_enabled
        assert a.return_delay_s == b.return_delay_s


def read_both(reference, native, now_s):
    a, b = reference.read(now_s), native.read(now_s)
    assert a == b
    return a


def drain_timed(reference, native):
    """Take the replies byte-time by byte-time as a master would: the same
    arrival times (next_reply_time_s) and the same partial reads."""
    byte_s = reference.byte_time_s
    assert byte_s == native.byte_time_s
    for _ in range(10_000):
        t = reference.next_reply_time_s()
        assert t == native.next_reply_time_s()
        if t is None:
            return
        read_both(reference, native, t - 0.5 * byte_s)  # not there yet
        read_both(reference, native, t - 1e-7 * byte_s)  # just before: the rounding guard must not count it
        read_both(reference, native, t)
        read_both(reference, native, t + 2.3 * byte_s)
    raise AssertionError("replies never ended")


# ------------------------------------------------------------------ packets
u8 = st.integers(0, 255)
#: Mostly the items with rules of their own (ID, baud, delay, limits, modes,
#: return level, shutdown, torque, goal, speed, torque limit), any address else.
small_address = st.sampled_from([3, 4, 5, 6, 8, 11, 12, 13, 15, 17, 18, 24, 30, 32, 35, 37]) | st.integers(0, 60)
ids = st.sampled_from([0, 1, 2, 3, 4, 252, 253, dxl.BROADCAST_ID]) | u8
values = st.sampled_from([0, 1, 2, 3, 7, 32, 100, 200, 250, 254, 255]) | u8


def u16(value):
    return bytes([value & 0xFF, value >> 8 & 0xFF])


@st.composite
def write_params(draw):
    address = draw(small_address)
    data = draw(st.lists(values, max_size=8))
    if draw(st.booleans()) and address in (GOAL, 6, 8, 32, 35, 15):  # a 2-byte item: a valid-looking value
        data = list(u16(draw(st.integers(0, 1100)))) + data[:2]
    return u16(address) + bytes(data)


@st.composite
def sync_write_params(draw):
    address, length = draw(small_address), draw(st.integers(0, 4))
    groups = b"".join(bytes([draw(ids)]) + bytes(draw(st.lists(values, min_size=length, max_size=length)))
                      for _ in range(draw(st.integers(0, 4))))
    tail = bytes(draw(st.lists(u8, max_size=2)))  # a truncated group
    return u16(address) + u16(length) + groups + tail


@st.composite
def bulk_write_params(draw):
    out = b""
    for _ in range(draw(st.integers(0, 3))):
        length = draw(st.integers(0, 3))
        out += bytes([draw(ids)]) + u16(draw(small_address)) + u16(length) + bytes(
            draw(st.lists(values, min_size=length, max_size=length)))
    return out + bytes(draw(st.lists(u8, max_size=3)))


@st.composite
def bulk_read_params(draw):
    out = b"".join(bytes([draw(ids)]) + u16(draw(small_address)) + u16(draw(st.integers(0, 60)))
                   for _ in range(draw(st.integers(0, 4))))
    return out + bytes(draw(st.lists(u8, max_size=2)))


PARAMS = {
    dxl.INST_PING: st.just(b""),
    dxl.INST_READ: st.builds(lambda a, n: u16(a) + u16(n), small_address, st.integers(0, 60)) | st.binary(max_size=5),
    dxl.INST_WRITE: write_params() | st.binary(max_size=3),
    dxl.INST_REG_WRITE: write_params(),
    dxl.INST_ACTION: st.just(b""),
    dxl.INST_REBOOT: st.just(b""),
    dxl.INST_FACTORY_RESET: st.sampled_from([b"\x01", b"\x02", b"\xff", b"\x00", b"", b"\x01\x02"]),
    dxl.INST_SYNC_READ: st.builds(lambda a, n, i: u16(a) + u16(n) + bytes(i), small_address, st.integers(0, 60),
                                  st.lists(ids, max_size=6)),
    dxl.INST_SYNC_WRITE: sync_write_params(),
    dxl.INST_BULK_READ: bulk_read_params(),
    dxl.INST_BULK_WRITE: bulk_write_params(),
    dxl.INST_CLEAR: st.binary(max_size=5),
    0x7F: st.binary(max_size=4),
}


@st.composite
def packets(draw):
    inst = draw(st.sampled_from(sorted(PARAMS)))
    packet = bytearray(dxl.build_instruction(draw(ids), inst, draw(PARAMS[inst])))
    damage = draw(st.sampled_from(["none"] * 6 + ["crc", "byte", "truncate", "length"]))
    if damage == "crc":
        packet[-1] ^= 0x5A
    elif damage == "byte":
        packet[draw(st.integers(0, len(packet) - 1))] = draw(u8)
    elif damage == "truncate":
        del packet[draw(st.integers(1, len(packet))):]
    elif damage == "length":
        packet[5:7] = u16(draw(st.sampled_from([0, 2, 3, 1024, 1025, 0xFFFF])))
    return bytes(packet)


garbage = st.binary(max_size=12) | st.sampled_from([b"\xff", b"\xff\xff", b"\xff\xff\xfd", b"\xff\xff\xfd\xfd",
                                                     b"\xff\xff\xfd\x01", b"\x00\xff\xff\xfd\x00\x01"])

operations = st.one_of(
    st.tuples(st.just("packet"), st.lists(packets(), min_size=1, max_size=3), garbage,
              st.sampled_from([0.0, 0.0, 1e-5, -1e-3, 2e-3]), st.integers(1, 50)),
    st.tuples(st.just("update"), st.sampled_from([1 / 240, 0.001, 0.01, 0.0])),
    st.tuples(st.just("fault"), st.integers(0, len(JOINTS) - 1), st.sampled_from(["no_reply", "stuck", "hw"]),
              st.integers(0, 7)),
    st.tuples(st.just("baud"), st.sampled_from(sorted(BAUD_RATES_BPS.values()) + [1_000_000] * 3)),
    st.tuples(st.just("raw"), st.binary(max_size=40)),
)


def apply(op, reference, native):
    kind = op[0]
    if kind == "packet":
        _, pkts, noise, delta_s, chunk = op
        data = noise.join(pkts)
        now_s = reference._wire_free_s + delta_s
        for i in range(0, len(data), chunk):  # split across writes: the parser must reassemble
            reference.write(data[i:i + chunk], now_s)
            native.write(data[i:i + chunk], now_s)
        drain_timed(reference, native)
    elif kind == "update":
        reference.update(op[1])
        native.update(op[1])
    elif kind == "fault":
        _, index, fault, value = op
        for bus in (reference, native):
            faults = bus.servos[index].faults
            if fault == "hw":
                faults.hardware_error_bits = value
            else:
                setattr(faults, fault, bool(value & 1))
    elif kind == "baud":
        reference.settings.baud_rate_bps = native.settings.baud_rate_bps = op[1]
    elif kind == "raw":
        reference.write(op[1], reference._wire_free_s)
        native.write(op[1], native._wire_free_s)
        assert reference.read() == native.read()


@RANDOM
@given(st.lists(operations, min_size=1, max_size=25))
def test_native_bus_answers_random_instruction_streams_like_the_reference(ops):
    reference, native = bus_pair()
    for servo in (*reference.servos, *native.servos):
        servo.memory[DELAY] = 5  # 10 us, so timed reads see distinct packets
    for op in ops:
        apply(op, reference, native)
        assert_same_state(reference, native)
    assert native.replies_dropped == 0


@RANDOM
@given(st.lists(operations, min_size=1, max_size=10))
def test_native_bus_with_another_model_and_baud_matches_the_reference(ops):
    reference, native = bus_pair(model=ODD_MODEL, baud=57600)
    for op in ops:
        apply(op, reference, native)
        assert_same_state(reference, native)


def test_native_bus_differential_covers_the_interesting_cases():
    """Fixed sequences through the rules a random stream may rarely hit."""
    reference, native = bus_pair()
    b = dxl.build_instruction
    script = [
        b(1, dxl.INST_WRITE, bytes([6, 0]) + u16(200)),  # CW limit (EEPROM, torque off)
        b(1, dxl.INST_WRITE, u16(GOAL) + u16(100)),  # below the limit: Data Limit Error
        b(1, dxl.INST_WRITE, bytes([TORQUE, 0, 1])),
        b(1, dxl.INST_WRITE, bytes([3, 0, 9])),  # EEPROM with torque on: Access Error
        b(2, dxl.INST_WRITE, bytes([3, 0, 7])),  # both ID-2 servos become 7, the status says 7
        b(dxl.BROADCAST_ID, dxl.INST_PING),
        b(7, dxl.INST_REG_WRITE, bytes([25, 0, 3])),
        b(dxl.BROADCAST_ID, dxl.INST_ACTION),
        b(dxl.BROADCAST_ID, dxl.INST_SYNC_READ, bytes([25, 0, 1, 0, 7, 1, 3])),
        b(dxl.BROADCAST_ID, dxl.INST_SYNC_WRITE, bytes([3, 0, 1, 0, 7, 8, 8, 5])),  # renames in one packet
        b(dxl.BROADCAST_ID, dxl.INST_BULK_READ, bytes([1, 37, 0, 6, 0, 3, 0, 0, 53, 0, 5, 25, 0, 1, 0])),
        b(5, dxl.INST_FACTORY_RESET, b"\x02"),
        b(dxl.BROADCAST_ID, dxl.INST_FACTORY_RESET, b"\xff"),  # refused when broadcast
        b(1, dxl.INST_REBOOT),
        b(1, dxl.INST_READ, bytes([0, 0, 53, 0])),  # the whole table
        b(1, dxl.INST_READ, bytes([0, 0, 54, 0])),  # past the end
        b(3, dxl.INST_WRITE, bytes([17, 0, 1])),  # Status Return Level 1: ping and read only
        b(3, dxl.INST_WRITE, bytes([25, 0, 1])),
        b(3, dxl.INST_READ, bytes([25, 0, 1, 0])),
        b(3, dxl.INST_WRITE, bytes([17, 0, 0])),  # 0: ping only
        b(3, dxl.INST_READ, bytes([25, 0, 1, 0])),
        b(3, dxl.INST_PING),
        b(3, dxl.INST_WRITE, bytes([17, 0, 2])),  # back to answering everything (silently)
        b(1, dxl.INST_WRITE, bytes([4, 0, 2])),  # baud 115200: silent from now on at 1 Mbps
        b(1, dxl.INST_PING),
    ]
    for packet in script:
        reference.write(packet, reference._wire_free_s)
        native.write(packet, native._wire_free_s)
        drain_timed(reference, native)
        assert_same_state(reference, native)
    # Stuffing: a status whose parameters hold FF FF FD.
    for bus in (reference, native):
        bus.servos[2].memory[27:30] = b"\xff\xff\xfd"  # gains no master may write, as a test may
    stuffed = [b(dxl.BROADCAST_ID, dxl.INST_WRITE, bytes([4, 0, 3])),  # everyone back to 1 Mbps
               b(3, dxl.INST_WRITE, bytes([27, 0, 0xFF, 0xFF, 0xFD])),  # stuffed instruction: Data Range Error
               b(3, dxl.INST_READ, bytes([27, 0, 3, 0]))]
    for packet in stuffed:
        reference.settings.baud_rate_bps = native.settings.baud_rate_bps = 115200
        assert reference.transact(packet) == native.transact(packet)
        reference.settings.baud_rate_bps = native.settings.baud_rate_bps = 1_000_000
        assert reference.transact(packet) == native.transact(packet)
    got = native.transact(stuffed[-1])
    assert got == reference.transact(stuffed[-1]) and b"\xff\xff\xfd\xfd" in got
    assert_same_state(reference, native)


def test_native_bus_sync_read_chain_breaks_at_a_silent_servo_like_the_reference():
    reference, native = bus_pair(joints=[(i, 0.0, 0.02, 2.0) for i in (1, 2, 3, 4)])
    sync_read = dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_SYNC_READ, bytes([PRESENT, 0, 6, 0, 1, 2, 3, 4]))
    for silent in range(4):
        for bus in (reference, native):
            for k, servo in enumerate(bus.servos):
                servo.faults.no_reply = k == silent
                servo.faults.hardware_error_bits = 1 if k == 0 else 0
            bus.update(0.01)
        got = native.transact(sync_read)
        assert got == reference.transact(sync_read)
        assert [p.packet_id for p in dxl.parse_all(got)] == [1, 2, 3, 4][:silent]
    assert_same_state(reference, native)


def test_native_bus_full_reply_queue_keeps_the_largest_packet():
    """A Sync Read of the largest length listing one servo over and over
    (each answer a whole table) fits the native reply queue."""
    reference, native = bus_pair(joints=[(1, 0.0, 0.02, 2.0)])
    packet = dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_SYNC_READ, bytes([0, 0, 53, 0]) + b"\x01" * 1017)
    assert len(packet) == 7 + dxl.MAX_PACKET_LENGTH
    got = native.transact(packet)
    assert got == reference.transact(packet) and len(dxl.parse_all(got)) == 1017
    assert native.replies_dropped == 0


def test_native_bus_survives_arbitrary_bytes():
    rng = random.Random(7)
    _, native = bus_pair()
    header = b"\xff\xff\xfd\x00"
    for _ in range(3000):
        n = rng.randrange(0, 300)
        data = bytes(rng.randrange(256) for _ in range(n))
        if rng.random() < 0.5:
            data = header + bytes([rng.randrange(256)]) + data
        native.write(data, native._wire_free_s)
        native.read(rng.random() * 1e-3 + native._wire_free_s if rng.random() < 0.5 else None)
        native.update(0.004)
    assert len(native.servos) == len(JOINTS)


# ------------------------------------------------------------- the motor
def test_native_motor_model_moves_first_order_joints_bit_for_bit():
    rng = random.Random(1)
    reference, native = bus_pair()
    b = dxl.build_instruction
    for step in range(4000):
        if step % 97 == 0:  # a new target, speed, mode, torque state, limit...
            sid = rng.choice([1, 2, 3, dxl.BROADCAST_ID])
            choice = rng.randrange(8)
            if choice == 0:
                packet = b(sid, dxl.INST_WRITE, bytes([TORQUE, 0, rng.randrange(2)]))
            elif choice == 1:
                packet = b(sid, dxl.INST_WRITE, bytes([11, 0, rng.choice([1, 2])]))  # wheel / joint mode
            elif choice == 2:
                packet = b(sid, dxl.INST_WRITE, bytes([32, 0]) + u16(rng.randrange(2048)))
            elif choice == 3:
                packet = b(sid, dxl.INST_WRITE, bytes([35, 0]) + u16(rng.randrange(1024)))
            elif choice == 4:
                packet = b(sid, dxl.INST_REBOOT)
            else:
                packet = b(sid, dxl.INST_WRITE, u16(GOAL) + u16(rng.randrange(1024)))
            assert reference.transact(packet) == native.transact(packet)
        if step % 501 == 0:
            for bus in (reference, native):
                bus.servos[1].faults.stuck = not bus.servos[1].faults.stuck
        dt = rng.choice([1 / 240, 1 / 240, 0.001, 0.02])
        reference.update(dt)
        native.update(dt)
        for a, b_ in zip(reference.servos, native.servos):
            assert a.joint.state() == b_.joint.state()
        if step % 10 == 0:
            assert_same_state(reference, native)
    moved = [s.joint.state().position_rad for s in native.servos]
    assert moved != [q for _, q, _, _ in JOINTS]  # the joints did move


def test_native_motor_model_with_another_model_matches_the_reference():
    reference, native = bus_pair(model=ODD_MODEL)
    for bus in (reference, native):
        bus.transact(dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_WRITE, bytes([TORQUE, 0, 1])))
        bus.transact(dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_WRITE, u16(GOAL) + u16(900)))
    for _ in range(600):
        reference.update(1 / 240)
        native.update(1 / 240)
    assert_same_state(reference, native)
    assert native.servos[0].get("present_position") > 800


# ---------------------------------------------------------------- the port
def port_pair(delays):
    reference, native = bus_pair(joints=[(i, 0.1 * i, 0.02, 2.0) for i in range(1, len(delays) + 1)])
    for bus in (reference, native):
        for servo, delay in zip(bus.servos, delays):
            servo.memory[DELAY] = delay
    return LockstepBusPort(reference), NativeLockstepPort(native)


def assert_same_port(a, b):
    assert dataclasses.astuple(a.stats) == dataclasses.astuple(b.stats)
    assert a.origin_s == b.origin_s


def sync_read(ids, length=6):
    return dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_SYNC_READ, bytes([PRESENT, 0, length, 0, *ids]))


@pytest.mark.parametrize("delays, timeout_us", [((10, 10, 10), 3000), ((250, 10, 100), 300), ((100, 100, 200), 150),
                                                ((0, 0, 0), 0), ((254, 254, 254), 400)])
def test_native_port_reads_like_lockstep_bus_port(delays, timeout_us):
    rng = random.Random(sum(delays) + timeout_us)
    a, b = port_pair(delays)
    a.origin_s = b.origin_s = 0.125
    now_us = 0
    requests = [sync_read([1, 2, 3]), sync_read([3, 1]), sync_read([1, 2, 3], 14), sync_read([2, 9, 3]),
                dxl.build_instruction(2, dxl.INST_PING), dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_PING),
                dxl.build_instruction(1, dxl.INST_PING) * 2,  # two packets in one write: overlapping answers
                dxl.build_instruction(3, dxl.INST_WRITE, bytes([DELAY, 0, rng.randrange(255)]))]
    for _ in range(300):
        packet = rng.choice(requests)
        a.write(now_us, packet)
        b.write(now_us, packet)
        for _ in range(rng.randrange(0, 6)):
            cap, timeout = rng.choice([1, 3, 7, 14, 30, 100, 0]), rng.choice([timeout_us, timeout_us, 50, 10_000])
            assert a.read(now_us, cap, timeout) == b.read(now_us, cap, timeout)
        assert_same_port(a, b)
        now_us += rng.choice([0, 10, 4166, 4167, 100_000])
        if rng.random() < 0.1:
            a.bus.update(1 / 240)
            b.bus.update(1 / 240)
    assert_same_state(a.bus, b.bus)
    assert b.stats.writes == 300


def test_native_port_long_return_delay_takes_the_timed_path():
    a, b = port_pair((250, 250))  # 500 us before each status
    ping = dxl.build_instruction(1, dxl.INST_PING)
    for port in (a, b):
        port.write(0, ping)
    assert a.read(0, 14, 400) == b.read(0, 14, 400) == b""
    for port in (a, b):
        port.write(1000, sync_read([1, 2]))
    got = b.read(1000, 200, 600)
    assert got == a.read(1000, 200, 600) and len(dxl.parse_all(got)) == 2
    assert_same_port(a, b)
    assert b.stats.idle_timeouts == 2  # the silent ping, then the end of the chain


def test_native_port_c_bus_fn_is_the_port_without_python():
    bus_fn_type = ctypes.CFUNCTYPE(ctypes.c_size_t, ctypes.c_void_p, ctypes.c_uint32, ctypes.c_void_p,
                                   ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint32)
    for delays, timeout_us in (((10, 10, 10), 3000), ((100, 10, 200), 300)):
        a, b = port_pair(delays)
        address, user = b.c_bus_fn()
        fn = bus_fn_type(address)
        rx = ctypes.create_string_buffer(256)
        for now_us, packet in ((0, sync_read([1, 2, 3])), (5000, sync_read([3, 2])), (9000, sync_read([1]))):
            a.write(now_us, packet)
            assert fn(user, now_us, packet, len(packet), None, 0, 0) == 0
            for cap in (5, 9, 40, 256, 30):
                expected = a.read(now_us, cap, timeout_us)
                n = fn(user, now_us, None, 0, ctypes.addressof(rx), cap, timeout_us)
                assert rx.raw[:n] == expected
        assert_same_port(a, b)


# --------------------------------------------------------------- the world
def _world_run(emulator, damage, seconds):
    from ciqr_sim.world import STAND_POSE_DEG, World, WorldSettings

    stand = np.radians(np.tile(STAND_POSE_DEG, 4))
    replies = []
    with World(WorldSettings(servo_emulator=emulator, damage=damage)) as world:
        assert world.servo_emulator == emulator
        world.enable_torque()
        world.set_joint_targets_rad(stand)
        dt = world.settings.sim_time_step_s
        steps = round(seconds / dt)
        for k in range(steps):
            t = k * dt
            if k % 4 == 0:  # a 50-ish Hz master: goals, then the sync read of every present servo
                q = stand.copy()
                q[0::3] += np.radians(12.0) * math.sin(2 * math.pi * t / 0.5)
                q[1::3] += np.radians(15.0) * max(0.0, math.sin(2 * math.pi * t / 0.5))
                world.set_joint_targets_rad(q)
                ids = world.damage.present_servo_ids()
                replies.append([(p.packet_id, p.params) for p in world.bus_transact(
                    dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_SYNC_READ, bytes([PRESENT, 0, 6, 0, *ids])))])
            if k == steps // 3:  # a reboot between steps senses the joints as they are now
                world.bus_transact(dxl.build_instruction(2, dxl.INST_REBOOT))
                world.bus_transact(dxl.build_instruction(2, dxl.INST_WRITE, bytes([32, 0, 100, 0])))
                world.bus_transact(dxl.build_instruction(2, dxl.INST_WRITE, bytes([TORQUE, 0, 1])))
            if k == steps // 2:
                world.bus_transact(dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_WRITE, bytes([35, 0, 200, 1])))
            world.step(1)
        pose = np.concatenate(world.body_pose())
        q = world.joint_angles_rad()
        world.reset_joint_angles_rad(np.nan_to_num(q) * 0.5)
        world.step(10)
        after_reset = np.concatenate([world.body_pose()[0], world.joint_angles_rad()])
    return pose, q, replies, after_reset


@pytest.mark.parametrize("damage, seconds", [("none", 2.0), ("D", 1.0), ("C", 1.0)])
def test_native_world_runs_the_same_trajectory_bit_for_bit(damage, seconds):
    reference = _world_run("python", damage, seconds)
    native = _world_run("native", damage, seconds)
    assert np.array_equal(reference[0], native[0])
    assert np.array_equal(reference[1], native[1], equal_nan=True)
    assert reference[2] == native[2]
    assert np.array_equal(reference[3], native[3], equal_nan=True)
    assert len(native[2]) > 10 and all(native[2])


def test_native_world_keeps_baud_rate_and_lost_link3_knee():
    from ciqr_sim.world import World, WorldSettings

    with World(WorldSettings(servo_emulator="native", damage="D", servo_baud_rate_bps=57600)) as world:
        assert world.bus_transact(dxl.build_instruction(1, dxl.INST_PING)) == []
        world.bus.settings.baud_rate_bps = 57600
        replies = world.bus_transact(dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_PING))
        assert [p.packet_id for p in replies] == world.damage.present_servo_ids()
        assert world.bus.external_count() == len(world.joint_index) < len(world.bus.servos)


# ---------------------------------------------------------------- refusals
def test_native_bus_refuses_bus_noise():
    with pytest.raises(CiqrError, match="noise"):
        NativeServoBus(BusSettings(noise_byte_error_probability=0.01))
    _, native = bus_pair()
    with pytest.raises(CiqrError, match="noise"):
        native.settings.noise_byte_error_probability = 0.5


def test_native_world_refuses_noise_and_unknown_emulators():
    from ciqr_sim.world import World, WorldSettings

    noisy = BusSettings(noise_byte_error_probability=1e-4)
    with pytest.raises(CiqrError, match="noise"):
        World(WorldSettings(servo_emulator="native", bus=noisy))
    with pytest.raises(CiqrError, match="choose"):
        World(WorldSettings(servo_emulator="c"))
    with World(WorldSettings(bus=noisy)) as world:  # auto: the Python emulator does noise
        assert world.servo_emulator == "python"
    with World(WorldSettings()) as world:
        assert world.servo_emulator == "native"
