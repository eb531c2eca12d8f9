"""The in-process port (firmware/src/fil) and its binding, without physics:
the firmware runs on emulated XL-320s with first-order joints, spoken to only
through its link, in lockstep time."""

import pytest

from ciqr_host.core.fil import NO_RESET, Firmware, flash_size
from ciqr_host.link.framing import FLAG_ACK_REQ, PROTOCOL_VERSION, FrameDecoder, encode_frame
from ciqr_host.link.messages import (Ack, Event, EventCode, Mode, MsgType, PositionFix, PosSource, ResetReason,
                                     SensorInject, ServoFaultReason, Telemetry, TimeStep, decode_message)
from ciqr_host.errors import CiqrError
from ciqr_sim.fil import (LockstepBusPort, boot_firmware, encode_records, lockstep_link, position_fix_record,
                          sensor_inject_record, time_step_record)
from ciqr_sim.native_bus import NativeFrameEncoder, native_available
from ciqr_sim.joint_backend import FirstOrderJoint
from ciqr_sim.servo_bus import ServoBus
from ciqr_sim.xl320 import Xl320Servo

HAL_FLAG_IMU_ABSENT = 1 << 1
HAL_FLAG_LOCKSTEP = 1 << 3
CTRL_FLAG_PARAMS_DEFAULT = 1 << 16
ALL_IDS = tuple(range(1, 13))


def servo_bus(ids=ALL_IDS):
    return ServoBus([Xl320Servo(i, FirstOrderJoint()) for i in ids])


def booted(ids=ALL_IDS, flash_image=None):
    """The link session (a LinkClient) with a booted firmware with servos `ids`
    on its bus, and the bus port."""
    port = LockstepBusPort(servo_bus(ids))
    link = lockstep_link(Firmware(port, flash_image))
    boot_firmware(link)
    return link, port


def time_step(link, advance_us):
    """One TIME_STEP, and the firmware's clock moved by it."""
    fw = link.transport.device
    target_us = (fw.time_us + advance_us) & 0xFFFFFFFF
    link.send_stream(TimeStep(advance_us))
    assert fw.time_us == target_us


def received(link, cls):
    """The unsolicited frames of one class (Event, Telemetry) the link has taken in since last asked."""
    link.receive_pending()
    return [u.message for u in link.poll(0) if isinstance(u.message, cls)]


def frames(data):
    return [decode_message(f.type, f.payload) for f in FrameDecoder().feed(data)]


def test_fil_boots_as_board_fil_in_lockstep_without_imu():
    link, _ = booted()
    info = link.get_info()
    assert info.board == "fil"
    assert info.board_flags & HAL_FLAG_LOCKSTEP and info.board_flags & HAL_FLAG_IMU_ABSENT
    assert info.reset_reason == ResetReason.POWER_ON
    assert info.servo_fault == 0  # every servo found at boot
    events = received(link, Event)
    assert events[0].code == EventCode.BOOT and events[0].arg == ResetReason.POWER_ON


def test_fil_time_moves_only_by_time_step_and_a_retry_does_not_advance():
    link, _ = booted()
    fw = link.transport.device
    assert fw.time_us == 0
    link.get_info()
    fw.exchange(b"")
    assert fw.time_us == 0
    step = encode_frame(MsgType.TIME_STEP, TimeStep(4167).encode(), seq=500, flags=FLAG_ACK_REQ)
    (ack,) = [m for m in frames(fw.exchange(step)) if isinstance(m, Ack)]
    assert (ack.type, ack.err, ack.detail) == (MsgType.TIME_STEP, 0, 4167) and fw.time_us == 4167
    (ack,) = [m for m in frames(fw.exchange(step)) if isinstance(m, Ack)]  # same seq: a retry
    assert ack.detail == 4167 and fw.time_us == 4167
    time_step(link, 4166)
    assert fw.time_us == 8333


def test_fil_servo_discovery_marks_the_servos_that_do_not_answer():
    link, port = booted(ids=[i for i in ALL_IDS if i not in (4, 5, 6)])  # FR gone
    info = link.get_info()
    assert info.servo_fault == 0b111 << 3
    faults = [e for e in received(link, Event) if e.code == EventCode.SERVO_FAULT]
    assert [e.arg for e in faults] == [4, 5, 6]
    assert all(e.detail & 0xFF == ServoFaultReason.NO_RESPONSE for e in faults)
    assert port.stats.idle_timeouts >= 3  # each silent ping waited out the timeout


def test_fil_ticks_drive_the_bus_at_the_control_rate_once_armed():
    link, port = booted()
    # No physics steps these servos: their joints never move, which the jam
    # rule would rightly call jammed (and torque off, one more write).
    link.param_set("fault.jam_ms", 60000)
    link.arm()
    link.set_mode(Mode.STAND)
    writes_before = port.stats.writes
    period_us = round(1e6 / link.param_value("ctrl.rate_hz"))
    for _ in range(50):  # 0.2 s in 4 ms steps: 40 ticks of 5 ms at the default 200 Hz
        time_step(link, 4000)
    # every tick: one sync write of the goals and one sync read
    assert port.stats.writes - writes_before == 2 * (200_000 // period_us)
    assert link.get_info().servo_responding == 0x0FFF
    assert all(s.torque_enabled for s in port.bus.servos)


def test_fil_injected_imu_samples_reach_telemetry():
    link, _ = booted()
    link.set_telemetry_rate(50)
    sample = SensorInject(1000, False, (1.5, -2.0, 3.25), (0.0, 0.0, 1.0))
    link.transport.write(encode_frame(MsgType.SENSOR_INJECT, sample.encode(), seq=9000))
    time_step(link, 20000)
    tlm = [m for m in received(link, Telemetry) if m.imu_time_us == 1000]
    assert tlm, "no telemetry carrying the injected sample"
    assert tlm[-1].imu_injected and tlm[-1].lockstep
    assert tlm[-1].gyro_dps == (1.5, -2.0, 3.25)


def _encoders():
    yield encode_records
    if native_available():
        yield NativeFrameEncoder()


def test_fil_stream_records_frame_as_the_codec_encodes_the_messages():
    # The bridge queues records and frames them per delivery, in Python or
    # in C (sim/native/link_frames.c): both must give encode_frame()'s bytes.
    cases = [(time_step_record(seq, flags, advance_us),
              encode_frame(MsgType.TIME_STEP, TimeStep(advance_us).encode(), seq, flags))
             for advance_us, seq, flags in ((0, 0, 0), (4167, 1, 1), (4166, 0xFFFF, 0), (1_000_000, 0x1234, 0))]
    for t, g, a in ((0, (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)), (0xFFFFFFFF, (1e-3, -250.5, 7.25), (0.1, -0.2, 0.98))):
        cases.append((sensor_inject_record(0xFD, t, g, a),
                      encode_frame(MsgType.SENSOR_INJECT, SensorInject(t, False, g, a).encode(), 0xFD)))
    for t, x, y, h in ((0, 0.0, 0.0, 0.0), (123456, -1.25, 3.0e-3, -179.9)):
        fix = PositionFix(t, x, y, h, 100, PosSource.SIMULATOR, True)
        cases.append((position_fix_record(0, t, x, y, h), encode_frame(MsgType.POSITION_FIX, fix.encode())))
    # Raw messages of every length up to the record's limit, with runs of
    # non-zero bytes across COBS's 254-byte blocks and zeros at the ends.
    for n in (0, 1, 200, 247, 248, 249, 250):  # 250: the header's zero flags, then a run of 254 to the CRC
        for fill in (b"\x00", b"\x07", b"\xff"):
            payload = fill * n
            header = bytes([PROTOCOL_VERSION, 0x7E, 0, 0x34, 0x12])
            cases.append((bytes([5 + n]) + header + payload, encode_frame(0x7E, payload, 0x1234)))
    records = b"".join(record for record, _ in cases)
    frames = b"".join(frame for _, frame in cases)
    for encode in _encoders():
        for record, frame in cases:
            assert encode(record) == frame
        assert encode(records) == frames  # a batch is its frames in order


def test_fil_stream_records_refuse_a_malformed_batch():
    good = time_step_record(1, 0, 4167)
    for encode in _encoders():
        for bad in (good[:-1], bytes([4, 1, 2, 3, 4]), good + b"\x09\x01"):
            with pytest.raises(CiqrError):
                encode(bad)


def test_fil_link_queue_takes_only_what_fits_and_exchange_delivers_everything():
    fw = Firmware(LockstepBusPort(servo_bus()))
    assert fw.push(b"\x00" * 100_000) < 100_000  # the receive queue is bounded
    link, _ = booted()
    # 3000 TIME_STEPs in one exchange: 30 KB, far more than the receive queue holds.
    steps = b"".join(encode_frame(MsgType.TIME_STEP, TimeStep(7).encode(), seq) for seq in range(1000, 4000))
    link.transport.write(steps)
    assert link.transport.device.time_us == 3000 * 7 and link.transport.device.rx_dropped == 0
    # Requests in a burst are answered in order.
    burst = b"".join(encode_frame(MsgType.INFO_REQ, b"", seq) for seq in range(100, 200))
    answers = [f.seq for f in FrameDecoder().feed(link.transport.device.exchange(burst)) if f.type == MsgType.INFO]
    assert answers == list(range(100, 200))


def test_fil_bus_errors_raised_in_the_callback_reach_the_caller():
    class BrokenBus:
        def write(self, now_us, data):
            raise RuntimeError("bus on fire")

        def read(self, now_us, cap, idle_timeout_us):
            return b""

    fw = Firmware(BrokenBus())
    with pytest.raises(RuntimeError, match="bus on fire"):
        fw.boot()


def test_fil_without_a_bus_boots_with_every_servo_failed():
    link = lockstep_link(Firmware(None))
    info = boot_firmware(link)
    assert link.get_info().servo_fault == 0x0FFF and info.board == "fil"


def test_fil_instances_are_independent():
    a, _ = booted()
    b, _ = booted()
    time_step(a, 10_000)
    assert a.transport.device.time_us == 10_000 and b.transport.device.time_us == 0
    a.param_set("trot.period_s", 1.5)
    assert b.param_value("trot.period_s") == pytest.approx(0.8)


def test_fil_parameters_persist_in_flash_across_a_reset_and_a_new_instance():
    link, _ = booted()
    assert link.get_info().board_flags & CTRL_FLAG_PARAMS_DEFAULT
    link.param_set("trot.period_s", 1.25)
    erases = link.transport.device.flash_erases
    link.param_save()
    assert link.transport.device.flash_erases > erases
    boot_firmware(link)  # the reset button: flash kept
    assert link.get_info().reset_reason == ResetReason.PIN
    assert link.param_value("trot.period_s") == 1.25
    image = link.transport.device.flash_image()
    assert len(image) == flash_size()
    again, _ = booted(flash_image=image)
    assert again.param_value("trot.period_s") == 1.25
    assert not again.get_info().board_flags & CTRL_FLAG_PARAMS_DEFAULT
    fresh, _ = booted()
    assert fresh.param_value("trot.period_s") == pytest.approx(0.8)


def test_fil_flash_image_round_trips_and_erase_blanks_it():
    fw = Firmware(None)
    assert fw.flash_image() == b"\xff" * flash_size()
    fw.load_flash(b"\x12\x34", offset=0x10000)
    image = fw.flash_image()
    assert image[0x10000:0x10002] == b"\x12\x34" and image.count(0xFF) == flash_size() - 2
    fw.erase_flash()
    assert fw.flash_image() == b"\xff" * flash_size()
    with pytest.raises(Exception):
        fw.load_flash(b"\x00" * 4, offset=flash_size() - 2)


def test_fil_no_reset_is_pending_after_boot():
    link, _ = booted()
    assert link.transport.device.reset_pending == NO_RESET
    assert link.transport.device.bus_baud == 1_000_000  # the XL-320 rate ctrl sets


def test_fil_next_due_us_is_the_next_tick_and_moves_only_when_the_firmware_runs():
    link, _ = booted()
    fw = link.transport.device
    link.set_telemetry_rate(0)  # ticks only
    rate = link.param_value("ctrl.rate_hz")
    period_us = round(1e6 / rate)
    assert fw.next_due_us == period_us
    time_step(link, period_us - 1)  # just short of the tick: nothing ran
    assert fw.next_due_us == period_us
    time_step(link, 1)  # the tick ran at its due time
    assert fw.next_due_us == 2 * period_us
    # A slower rate: the next tick keeps its slot, the ones after it are 20 ms apart.
    link.param_set("ctrl.rate_hz", 50)
    time_step(link, period_us)
    assert fw.next_due_us == 2 * period_us + 20_000
    link.set_telemetry_rate(100)  # telemetry every 10 ms comes first now
    assert fw.next_due_us == fw.time_us + 10_000
