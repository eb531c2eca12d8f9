"""The in-process firmware in the loop: the PyBullet world and the real
firmware (libciqr_core.so, the in-process port) stepped together.

    with FirmwareInTheLoop(FilSettings(world=WorldSettings(damage="B"))) as fil:
        fil.link.arm()            # fil.link: the link session (ciqr_host.link.client.LinkClient)
        fil.link.set_mode(Mode.MUD)
        fil.run(5.0)
        fil.trajectory()          # t, x, y, yaw of the body
        fil.telemetry             # TELEMETRY frames, each with the truth beside it

Only real protocols cross the seams:

- the servo bus is Protocol 2.0 bytes between the firmware's dxl master and
  the world's XL-320 emulator (LockstepBusPort places them on the bus's
  timeline at the firmware's time, so byte times and Return Delay Time count
  and a read ends at the firmware's idle timeout, as on the wire). With the
  native emulator (sim/native_bus.py) its C port does the same and the
  firmware calls it directly: no bus byte crosses into Python;
- everything else is the host link: IMU samples go in as SENSOR_INJECT, the
  simulator's ground truth as POSITION_FIX (source SIMULATOR), time as
  TIME_STEP, requests as requests; TELEMETRY and EVENT frames come out.

Lockstep: one TIME_STEP per physics step (1/240 s by default). The firmware
runs each of its tasks at its own due time inside the step, so the control
ticks (200 Hz by default) and telemetry keep their exact schedule although a tick period
is not a whole number of physics steps, and the servo commands of a step are
on the bus before the physics integrates it; a goal reaches the joints at
most one physics step after its tick, as on the robot (the XL-320's own
control period is about that). IMU samples are injected at the start of the
step after the one that produced them, stamped with their own sample time.
Firmware time is microseconds since boot, round(t_sim * 1e6): a step of
1/240 s is 4166 or 4167 us, never drifting. Each step has its
SENSOR_INJECT, POSITION_FIX (at sample_rate_hz) and TIME_STEP frames, which
go in together (below: with the next steps' until the firmware is due), and
whatever the firmware says comes back.
TIME_STEP goes without ACK_REQ: in process the firmware has run the whole
step when the call returns, so the bridge checks the firmware's clock
instead of decoding 240 ACKs a second; a refused frame is acknowledged
anyway and raises FilError (ack_time_steps=True waits for the ACKs as an
out-of-process simulator must).

Next-event delivery: a physics step may hold no work of the firmware's
own (physics runs at 240 Hz; a 200 Hz firmware ticks in five steps of six,
at 50 Hz in one of 4.8), and such a step's frames only hand it IMU samples
and move its clock. So the in-process bridge
queues each step's frames and delivers them, in one fil_exchange() call,
at the first step whose TIME_STEP reaches the firmware's next due time
(fil_next_due_us(): its next tick, telemetry frame or watchdog expiry) --
before that step's physics, as always -- and at the end of every step()
call and before any request. The firmware receives the very same bytes in
the same order and handles every frame at the same firmware time, so
the run is the one of delivering every step (a test holds them bit for bit
together), for a fifth of the calls.

The loop in C: with the world stepped natively (sim/native_world.py) and
the firmware in process, step() runs in sim/native/fil_loop.c: the frames
are built and framed there, handed to fil_exchange() at the firmware's due
times, and Python runs only when the firmware said something (its output
goes to the link client, which decodes it in C too: NativeFrameDecoder) or
the IMU needs noise. The Python loop below stays the reference and the path
for everything else (a wrapped World.step, acked time steps, a firmware in
another process); tests/python/test_fil_loop.py holds the two together.

Same settings, same trajectory, bit for bit: nothing here reads a clock or
an unseeded generator.
"""

from __future__ import annotations

import ctypes
import math
import struct
from dataclasses import dataclass, field

import numpy as np

from ciqr_host.core.fil import NO_RESET, Firmware, FirmwareReset
from ciqr_host.errors import CiqrError, error_name
from ciqr_host.link.client import UNSOLICITED_QUEUE_LEN, FirmwareRefused, LinkClient, NoAnswer
from ciqr_host.link.framing import FLAG_ACK_REQ, HEADER_LEN, PROTOCOL_VERSION, cobs_encode, crc16
from ciqr_host.link.messages import (Event, EventCode, Info, Mode, MsgType, PositionFix, PosSource, SensorInject,
                                     Telemetry, TimeStep)
from ciqr_host.link.transport import ExchangeTransport

from . import dxl_protocol as dxl
from .damage import JOINTS_PER_LEG
from .native_bus import NativeFrameDecoder, NativeFrameEncoder, NativeLockstepPort, NativeServoBus, native_available
from .native_fil import DONE, LOST, NEED_NOISE, OUTPUT, NativeFilLoop, native_loop_available
from .native_imu import MAX_SAMPLES_PER_STEP
from .servo_bus import ServoBus
from .world import World, WorldSettings
from .xl320 import ITEMS

_HEADER_LEN = 7  # FF FF FD 00 ID LEN_L LEN_H
_RETURN_DELAY_ADDR = ITEMS["return_delay_time"].address


# The queue of a lockstep step holds records, not frames: one length byte,
# then the raw message (header, payload); encode_records() frames a whole
# delivery in one go (in C when the simulator's native library is built).
# The three stream messages the simulators send, as records: header (record
# length byte, then version, type, flags, seq) and the payload layout the link
# schema gives (Message.WIRE, generated from firmware/lib/link/link_schema.json).
_RECORD_HEADER = "<BBBBH"
_TIME_STEP_RECORD = struct.Struct(_RECORD_HEADER + TimeStep.WIRE[1:])
_SENSOR_INJECT_RECORD = struct.Struct(_RECORD_HEADER + SensorInject.WIRE[1:])
_POSITION_FIX_RECORD = struct.Struct(_RECORD_HEADER + PositionFix.WIRE[1:])
# The record length byte: header and payload of the frame.
_TIME_STEP_LEN, _SENSOR_INJECT_LEN, _POSITION_FIX_LEN = (HEADER_LEN + m.LEN
                                                         for m in (TimeStep, SensorInject, PositionFix))


# Plain ints: an enum member's .value costs more than the pack (hundreds per simulated second).
_TYPE_TIME_STEP, _TYPE_SENSOR_INJECT, _TYPE_POSITION_FIX = (MsgType.TIME_STEP.value, MsgType.SENSOR_INJECT.value,
                                                             MsgType.POSITION_FIX.value)
_SOURCE_SIMULATOR = PosSource.SIMULATOR.value


def time_step_record(seq: int, flags: int, advance_us: int) -> bytes:
    """The record of a TIME_STEP frame."""
    return _TIME_STEP_RECORD.pack(_TIME_STEP_LEN, PROTOCOL_VERSION, _TYPE_TIME_STEP, flags, seq, advance_us)


def sensor_inject_record(seq: int, time_us: int, gyro_dps, accel_g, mag_ut=None) -> bytes:
    """The record of a SENSOR_INJECT frame of an IMU sample, with a
    magnetometer reading unless `mag_ut` is None. Non-finite values are the
    firmware's to refuse (RANGE)."""
    if mag_ut is None:
        return _SENSOR_INJECT_RECORD.pack(_SENSOR_INJECT_LEN, PROTOCOL_VERSION, _TYPE_SENSOR_INJECT, 0, seq,
                                          time_us & 0xFFFFFFFF, 0, gyro_dps[0], gyro_dps[1], gyro_dps[2],
                                          accel_g[0], accel_g[1], accel_g[2], 0.0, 0.0, 0.0)
    return _SENSOR_INJECT_RECORD.pack(_SENSOR_INJECT_LEN, PROTOCOL_VERSION, _TYPE_SENSOR_INJECT, 0, seq,
                                      time_us & 0xFFFFFFFF, 1, gyro_dps[0], gyro_dps[1], gyro_dps[2],
                                      accel_g[0], accel_g[1], accel_g[2], mag_ut[0], mag_ut[1], mag_ut[2])


def position_fix_record(seq: int, time_ms: int, x_m: float, y_m: float, heading_deg: float) -> bytes:
    """The record of a POSITION_FIX frame of the simulator's ground truth
    (quality 100, source SIMULATOR, heading valid)."""
    return _POSITION_FIX_RECORD.pack(_POSITION_FIX_LEN, PROTOCOL_VERSION, _TYPE_POSITION_FIX, 0, seq,
                                     time_ms & 0xFFFFFFFF, x_m, y_m, heading_deg, 100, _SOURCE_SIMULATOR, 1)


def record_encoder():
    """What frames batches of records here: NativeFrameEncoder (C) when the
    simulator's native library is built, else encode_records (the same bytes)."""
    return NativeFrameEncoder() if native_available() else encode_records


def encode_records(records: bytes) -> bytes:
    """The frames of a batch of records (Python; NativeFrameEncoder is its twin)."""
    out = []
    i, end = 0, len(records)
    while i < end:
        n = records[i]
        raw = records[i + 1:i + 1 + n]
        if n < 5 or len(raw) < n:
            raise CiqrError("malformed link records")
        raw += crc16(raw).to_bytes(2, "little")
        out.append(cobs_encode(raw) + b"\x00")
        i += 1 + n
    return b"".join(out)


class FilError(CiqrError):
    """The firmware in the loop broke the protocol (no answer, bad answer, lost step)."""


# ------------------------------------------------------------------ servo bus


@dataclass
class BusStats:
    """Traffic between the firmware and the emulated servos."""

    writes: int = 0
    reads: int = 0
    bytes_written: int = 0
    bytes_read: int = 0
    idle_timeouts: int = 0  # reads ended by a silence longer than the firmware's timeout


class LockstepBusPort:
    """The firmware's half-duplex master end of a ServoBus, in firmware time.

    Firmware time stands still during a bus transaction (only TIME_STEP moves
    it), so the port keeps the wire's own clock: a write starts when both the
    firmware's time has come and the line is free; the master listens from
    the end of its last byte; a read takes the status bytes in arrival order
    and stops at a silence longer than its idle timeout. Status packets
    arrive byte after byte, so a silence can only fall between two of them,
    and it lasts the next servo's Return Delay Time. When no servo's delay
    exceeds the timeout (the firmware sets 20 us against a 3 ms timeout) no
    answer can be missed and the port takes them all at once into its
    receive FIFO; otherwise it reads packet by packet, each header giving
    the packet's length, and checks the gap at every packet boundary.
    """

    def __init__(self, bus: ServoBus, origin_s: float = 0.0) -> None:
        self.bus = bus
        self.origin_s = origin_s  # bus time of firmware time 0
        self.stats = BusStats()
        self._wire_free_s = 0.0
        self._last_s = 0.0  # arrival of the last byte taken, or end of the write
        self._taken = 0  # bytes taken of the status packet being received
        self._total = 0  # its length, 0 until its header is in
        self._head = bytearray()  # its first bytes, up to the length field
        self._fifo = bytearray()  # received, not yet taken by the master (the UART's FIFO)

    def write(self, now_us: int, data: bytes) -> None:
        bus = self.bus
        bus.read(None)  # whatever is still on its way is not the answer to this
        self._fifo.clear()
        self._taken = self._total = 0
        self._head.clear()
        start_s = max(self.origin_s + now_us * 1e-6, self._wire_free_s)
        bus.write(data, start_s)
        self._wire_free_s = start_s + len(data) * bus.byte_time_s
        self._last_s = self._wire_free_s
        self.stats.writes += 1
        self.stats.bytes_written += len(data)

    def read(self, now_us: int, cap: int, idle_timeout_us: int) -> bytes:
        bus = self.bus
        self.stats.reads += 1
        timeout_s = idle_timeout_us * 1e-6
        if self._fifo or self._no_gap_longer_than(timeout_s):
            # No silence can outlast the timeout: every status packet of this
            # request reaches the master. Take them all into the receive FIFO.
            self._fifo += bus.read(None)
            out = bytes(self._fifo[:cap])
            del self._fifo[:cap]
            if len(out) < cap:
                self.stats.idle_timeouts += 1  # the master waited for more than came
            self.stats.bytes_read += len(out)
            return out
        return self._read_timed(cap, timeout_s)

    def _no_gap_longer_than(self, timeout_s: float) -> bool:
        """True if no silence on the line can exceed `timeout_s`: the gaps are
        each answering servo's Return Delay Time (before its first status
        packet and between the packets of a chain)."""
        return self._max_return_delay_s() <= timeout_s

    def _max_return_delay_s(self) -> float:
        # Straight from the control tables (Return Delay Time, 2 us units):
        # the property per servo would cost more than the rest of the read.
        return self.bus.max_return_delay_s()

    def _read_timed(self, cap: int, timeout_s: float) -> bytes:
        """Status bytes one packet at a time, checking the silence before each."""
        bus = self.bus
        byte_s = bus.byte_time_s
        out = bytearray()
        while len(out) < cap:
            next_s = bus.next_reply_time_s()
            if next_s is None:
                break
            if self._taken == 0 and next_s - self._last_s > timeout_s:
                self.stats.idle_timeouts += 1
                break
            want = (self._total or _HEADER_LEN) - self._taken
            n = min(want, cap - len(out))
            # Bytes of one packet are back to back: these n arrive by then.
            chunk = bus.read(next_s + (n - 0.5) * byte_s)
            if not chunk:
                break
            out += chunk
            self._last_s = next_s + (len(chunk) - 1) * byte_s
            self._taken += len(chunk)
            if self._total == 0:
                head = self._head
                head += chunk[:_HEADER_LEN - len(head)]
                if len(head) == _HEADER_LEN:
                    if head[:4] == dxl.HEADER:
                        self._total = _HEADER_LEN + (head[5] | head[6] << 8)
                    else:
                        self._total = self._taken  # noise: look for a packet at the next byte
            if self._total and self._taken >= self._total:
                self._taken = self._total = 0
                self._head.clear()
        self.stats.bytes_read += len(out)
        return bytes(out)


def lockstep_port(bus):
    """The master's end of `bus` in firmware time: for a native bus its C
    port, whose function the firmware calls directly (no Python on the bus)."""
    if isinstance(bus, NativeServoBus):
        return NativeLockstepPort(bus)
    return LockstepBusPort(bus)


# ------------------------------------------------------------------ the bridge


@dataclass
class FilSettings:
    """One firmware-in-the-loop simulation. Units are in the names."""

    world: WorldSettings = field(default_factory=WorldSettings)
    #: Ground truth sampled into the trajectory and sent as POSITION_FIX at this rate.
    sample_rate_hz: float = 50.0
    send_position_fix: bool = True
    #: TELEMETRY_CONFIG at start; None keeps the firmware's telem.rate_hz.
    telemetry_rate_hz: int | None = None
    #: PARAM_SET by name at start, before anything else is sent.
    params: dict[str, bool | int | float] = field(default_factory=dict)
    #: Then PARAM_SAVE and boot again, so that what is read only at start-up
    #: (a fresh Q-table's slmic.seed, REBOOT parameters) follows `params`.
    persist_params: bool = False
    #: TIME_STEP with ACK_REQ, waited for as an out-of-process simulator must.
    #: In process the firmware has finished the step when the call returns,
    #: so by default the bridge checks the firmware's clock instead (a
    #: refused step is acknowledged either way).
    ack_time_steps: bool = False
    #: Flash image to boot from (e.g. FirmwareInTheLoop.flash_image() of an earlier run).
    flash_image: bytes | None = None


@dataclass(frozen=True)
class TelemetryRecord:
    """One TELEMETRY frame and the simulator's truth while the firmware made it."""

    time_s: float  # firmware time of the frame (time_ms / 1000)
    sim_time_s: float  # physics time of the state the firmware was sensing
    msg: Telemetry
    true_x_m: float
    true_y_m: float
    true_yaw_deg: float


@dataclass(frozen=True)
class EventRecord:
    """One EVENT frame, with the physics time at which it came out."""

    sim_time_s: float
    msg: Event


@dataclass
class FilStats:
    """Counters of the bridge (besides the bus's)."""

    steps: int = 0
    frames_out: int = 0  # stream frames sent to the firmware (requests: link.stats.requests)
    imu_samples: int = 0
    position_fixes: int = 0


def _yaw_tilt_deg(q_xyzw) -> tuple[float, float]:
    """Yaw (Z-Y-X, CCW from +x) and tilt (body up axis from the vertical) of a quaternion."""
    x, y, z, w = q_xyzw
    yaw = math.degrees(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
    up_z = 1.0 - 2.0 * (x * x + y * y)
    return yaw, math.degrees(math.acos(max(-1.0, min(1.0, up_z))))


def in_process_backend(world: World, settings: FilSettings):
    """The firmware in process (libciqr_core.so) on the world's bus in firmware time."""
    bus_port = lockstep_port(world.bus)
    return bus_port, Firmware(bus_port, settings.flash_image), "fil://"


def lockstep_link(firmware, url: str = "fil://", before_write=None, on_unsolicited=None,
                  unsolicited_queue_len: int = UNSOLICITED_QUEUE_LEN) -> LinkClient:
    """The link session (the one client class) with a firmware that runs only
    when called: in process (core.fil.Firmware) or a lockstep program
    (sil.FirmwareProcess). Its seq counter starts at 0, so a run is the same
    run every time; nothing is retried, since such a firmware has answered
    when its exchange() returns (ExchangeTransport). With the simulator's
    native library it decodes in C (NativeFrameDecoder)."""
    client = LinkClient(transport=ExchangeTransport(firmware, url, before_write), first_seq=0, retries=0,
                        on_unsolicited=on_unsolicited, unsolicited_queue_len=unsolicited_queue_len)
    if native_available():
        client.decoder = NativeFrameDecoder()  # the firmware's own decoder, in C: the same frames and counters
    return client


def boot_firmware(link: LinkClient) -> Info:
    """Boot (or reset) the firmware behind a lockstep_link and start the session:
    a leading 0x00, then INFO with the version check (VersionMismatch)."""
    link.transport.device.boot()
    return link.connect()


class FirmwareInTheLoop:
    """A World whose robot is run by the real firmware, in lockstep.

    The firmware is spoken to through `link`, a LinkClient over an
    ExchangeTransport (requests: `fil.link.arm()`, `fil.link.set_mode(...)`);
    this class is that client's user: it steps the physics, sends the
    sensor, truth and time frames on the link's seq counter, and records
    the TELEMETRY and EVENT frames with the truth beside them. `firmware`
    (in process by default) can be any device with the in-process Firmware's
    boot / exchange / time_us / reset_pending / flash_image / close
    (sil.FirmwareProcess is the program's), served by `bus_port`.
    """

    def __init__(self, settings: FilSettings | None = None, backend=None, world: World | None = None) -> None:
        """`backend(world, settings) -> (bus_port, firmware, url)`: in_process_backend unless given.
        `world`: a World to run in instead of a new one of `settings.world`,
        fresh or just reset() (CiqrError otherwise): a run in a reset world is
        the run in a new one, bit for bit. It stays its owner's: close() ends
        the run in it (World.end_run) and leaves it open."""
        self.settings = s = settings if settings is not None else FilSettings()
        if world is not None and (world.client is None or world.steps_taken or world.time_s):
            raise CiqrError("FirmwareInTheLoop needs a new or just reset World")
        self._owns_world = world is None
        self.world = World(s.world) if world is None else world
        try:
            self._dt_s = self.world.settings.sim_time_step_s
            self.stats = FilStats()
            self.telemetry: list[TelemetryRecord] = []
            self.events: list[EventRecord] = []
            self._traj: list[tuple[float, float, float, float, float]] = []
            self._pose_cache: tuple[int, float, float, float, float] | None = None
            #: Stream messages not delivered yet, as records (next-event delivery,
            #: step()), and what frames them.
            self._queued: list[bytes] = []
            self._encode_records = record_encoder()
            self._queued_target_us = 0  # firmware time once they are delivered
            self.bus_port, self.firmware, url = (backend or in_process_backend)(self.world, s)
            self.link = lockstep_link(self.firmware, url, before_write=self._flush_queued,
                                      on_unsolicited=self._on_unsolicited, unsolicited_queue_len=0)
            self.transport: ExchangeTransport = self.link.transport
            self.boot()
        except BaseException:
            self.close()
            raise

    # The lockstep loop numbers its frames on the link's one counter, and sends
    # a step's frames when the firmware is due (the transport's due_us).
    @property
    def _seq(self) -> int:
        return self.link.last_seq

    @_seq.setter
    def _seq(self, seq: int) -> None:
        self.link.last_seq = seq

    @property
    def _due_us(self) -> int:
        return self.transport.due_us

    def boot(self) -> Info:
        """Boot (or reset) the firmware now: its time 0 is the present physics time."""
        self.deliver()  # what the last steps sent was on the wire before the reset
        self._boot_sim_s = self.world.time_s
        self.bus_port.origin_s = self._boot_sim_s
        self._next_sample_s = self.world.time_s
        link = self.link
        self.board_info = info = boot_firmware(link)
        for name, value in self.settings.params.items():
            link.param_set(name, value, what=f"set {name}")
        if self.settings.params and self.settings.persist_params:
            # Saved and booted again, as a robot is configured: parameters read
            # at start-up take effect (a fresh Q-table's slmic.seed, the
            # REBOOT-flagged ones). Flash costs no simulated time.
            link.param_save()
            self.board_info = info = boot_firmware(link)
        if self.settings.telemetry_rate_hz is not None:
            link.set_telemetry_rate(self.settings.telemetry_rate_hz)
        return info

    def close(self) -> None:
        """Free the firmware instance and disconnect the physics (a World
        passed in is left open: its run ends)."""
        firmware = self.__dict__.pop("firmware", None)
        if firmware is not None:
            firmware.close()
        world = self.__dict__.get("world")
        if world is not None:
            if self._owns_world:
                world.close()
            else:
                world.end_run()

    def __enter__(self) -> "FirmwareInTheLoop":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def flash_image(self) -> bytes:
        """The firmware's flash, to boot a later run from (FilSettings.flash_image)."""
        return self.firmware.flash_image()

    # ------------------------------------------------------------ the link
    def _on_unsolicited(self, item) -> None:
        """A TELEMETRY or EVENT frame from the link, recorded with the truth of now."""
        msg = item.message
        if isinstance(msg, Telemetry):
            x, y, yaw = self.pose()
            self.telemetry.append(TelemetryRecord(msg.time_ms / 1000.0, self.world.time_s, msg, x, y, yaw))
        else:
            self.events.append(EventRecord(self.world.time_s, msg))

    def deliver(self) -> None:
        """Hand the firmware the stream frames queued by the last steps (see
        the module docstring), check that its clock arrived, and take in what
        it said (FilError if it refused a frame: in process nothing garbles)."""
        if not self._queued:
            return
        self._flush_queued()
        self._take_answers()

    def _take_answers(self) -> None:
        """deliver()'s second half: what the firmware said, to the link client."""
        link = self.link
        stats = link.stats
        refused, undecodable = stats.stream_rejections, stats.undecodable
        link.receive_pending()
        if stats.undecodable != undecodable:
            raise FilError("the firmware sent a frame this host cannot decode")
        if stats.stream_rejections != refused:
            ack = stats.last_stream_rejection
            raise FilError(f"the firmware refused a {MsgType(ack.type).name}: {error_name(ack.err)}")

    def _flush_queued(self) -> None:
        """The queued frames to the firmware (its answers stay for the link's next read)."""
        if not self._queued:
            return
        data = self._encode_records(b"".join(self._queued))
        self._queued.clear()
        self.transport.exchange(data)
        if self.firmware.time_us != self._queued_target_us:
            self._lost_step()

    def _lost_step(self) -> None:
        fw = self.firmware
        if fw.reset_pending != NO_RESET:
            raise FirmwareReset(f"the firmware reset itself (reason {fw.reset_pending}) at {fw.time_us} us")
        raise FilError(f"a TIME_STEP did not advance the firmware (firmware time {fw.time_us} us)")

    @property
    def time_s(self) -> float:
        """Physics time."""
        return self.world.time_s

    def _fw_us(self, sim_s: float) -> int:
        return round((sim_s - self._boot_sim_s) * 1e6) & 0xFFFFFFFF

    def run(self, duration_s: float) -> None:
        """Step physics and firmware together for `duration_s` (whole physics steps)."""
        self.step(round(duration_s / self._dt_s))

    def step(self, n: int = 1) -> None:
        """`n` lockstep cycles: sensors and truth in, TIME_STEP, physics step.
        Frames reach the firmware by next-event delivery (module docstring)
        unless ack_time_steps is set or the firmware cannot say when it is
        due (a process): then each step's frames go at once."""
        loop = self._native_loop()
        if loop is not None:
            self._step_native(loop, n)
            return
        world, fw, s, stats = self.world, self.firmware, self.settings, self.stats
        sample_period_s = 1.0 / s.sample_rate_hz if s.sample_rate_hz > 0 else math.inf
        step_flags = FLAG_ACK_REQ if s.ack_time_steps else 0
        every_step = s.ack_time_steps or not hasattr(fw, "next_due_us")
        # This loop runs 240 times per simulated second: what it touches is
        # in locals, and the counters go back to self in the `finally`.
        queued, world_step, deliver = self._queued, world.step, self.deliver
        dt_s, boot_s, send_fix = self._dt_s, self._boot_sim_s, s.send_position_fix
        next_sample_s, seq = self._next_sample_s, self._seq
        steps = imu_samples = fixes = time_steps = 0
        now_us = round((world.time_s - boot_s) * 1e6) & 0xFFFFFFFF  # _fw_us(t)
        try:
            while steps < n:
                t = world.time_s
                if world.imu_samples:
                    for sample in world.take_imu_samples():
                        seq = (seq + 1) & 0xFFFF
                        queued.append(sensor_inject_record(seq, round((sample.time_s - boot_s) * 1e6),
                                                           sample.gyro_dps, sample.accel_g, sample.mag_ut))
                        imu_samples += 1
                if t + 1e-9 >= next_sample_s:
                    next_sample_s += sample_period_s
                    x, y, yaw, tilt = self._truth()
                    self._traj.append((t, x, y, yaw, tilt))
                    if send_fix:
                        seq = (seq + 1) & 0xFFFF
                        queued.append(position_fix_record(seq, now_us // 1000, x, y, yaw))
                        fixes += 1
                target_us = round((t + dt_s - boot_s) * 1e6) & 0xFFFFFFFF  # _fw_us(t + dt_s)
                seq = (seq + 1) & 0xFFFF
                queued.append(time_step_record(seq, step_flags, (target_us - now_us) & 0xFFFFFFFF))
                time_steps += 1
                self._queued_target_us = target_us
                # A step that reaches the firmware's due time is delivered before its physics.
                if every_step or (target_us - self._due_us) & 0xFFFFFFFF < 0x80000000:
                    if s.ack_time_steps:
                        self._deliver_acked(seq)
                    else:
                        deliver()
                # The steps after this one that need nothing of this loop (no
                # truth sample due, no delivery due) go to the world in one
                # call; their frames are queued afterwards, in the order and
                # with the seqs this loop would have given them one by one.
                batch = 1
                if not every_step:
                    due_us, t_next, targets = self._due_us, t, []
                    while steps + batch < n:
                        t_next += dt_s  # world.time_s after one more step, the same addition
                        target_next = round((t_next + dt_s - boot_s) * 1e6) & 0xFFFFFFFF
                        if t_next + 1e-9 >= next_sample_s or (target_next - due_us) & 0xFFFFFFFF < 0x80000000:
                            break
                        targets.append((t_next, target_next))
                        batch += 1
                world_step(batch)
                steps += batch
                now_us = target_us  # world.time_s is now t + dt_s
                if batch > 1:
                    # Step k's samples came out when the time became t_k: they go before TIME_STEP k.
                    samples, world.imu_samples, taken = world.imu_samples, [], 0
                    for t_k, target_k in targets:
                        while taken < len(samples) and samples[taken].time_s <= t_k + 1e-12:
                            sample = samples[taken]
                            seq = (seq + 1) & 0xFFFF
                            queued.append(sensor_inject_record(seq, round((sample.time_s - boot_s) * 1e6),
                                                               sample.gyro_dps, sample.accel_g, sample.mag_ut))
                            imu_samples += 1
                            taken += 1
                        seq = (seq + 1) & 0xFFFF
                        queued.append(time_step_record(seq, step_flags, (target_k - now_us) & 0xFFFFFFFF))
                        time_steps += 1
                        now_us = target_k
                    self._queued_target_us = now_us
                    world.imu_samples = samples[taken:]  # the last step's: the next loop queues them
        finally:
            self._seq, self._next_sample_s = seq, next_sample_s
            stats.steps += steps
            stats.imu_samples += imu_samples
            stats.position_fixes += fixes
            stats.frames_out += imu_samples + fixes + time_steps
        deliver()

    def _native_loop(self) -> NativeFilLoop | None:
        """The loop in C (sim/native/fil_loop.c) when this run can take it:
        the world stepped natively (native servos and IMU, no fault
        injector), a firmware with an exchange in C (the in-process one with
        next-event delivery, or sil's process, whose TIME_STEP ACKs its C end
        takes), and neither World.step nor the firmware's exchange wrapped
        (the bench's split wraps them); else None, and step() runs the loop
        in Python. The two give the same run, bit for bit
        (tests/python/test_fil_loop.py, test_sil.py)."""
        world, fw = self.world, self.firmware
        stepper = world.native_stepper
        if (stepper is None or world.fault_injector is not None or not hasattr(fw, "c_exchange_fns")
                or self.settings.ack_time_steps != getattr(fw, "takes_step_acks", False)
                or "exchange" in vars(fw) or "step" in vars(world)
                or self.settings.sample_rate_hz <= 0 or len(world.imu_samples) > MAX_SAMPLES_PER_STEP
                or not native_loop_available()):
            return None
        loop = self.__dict__.get("_c_loop")
        if loop is None or loop.stepper is not stepper or loop.firmware is not fw:
            if fw.c_exchange_fns() is None:  # a firmware process without the native servo bus
                return None
            loop = self._c_loop = NativeFilLoop(stepper, fw)  # a world.reset() builds a new stepper
        return loop

    def _step_native(self, loop: NativeFilLoop, n: int) -> None:
        """step(n) through the C loop; what it hands back is done here, as
        the Python loop does it at the same point of the run."""
        world, fw, s, stats, transport = self.world, self.firmware, self.settings, self.stats, self.transport
        L = loop.state
        L.dt_s, L.boot_s, L.sample_period_s = self._dt_s, self._boot_sim_s, 1.0 / s.sample_rate_hz
        L.send_fix, L.stop_after_exchange = int(s.send_position_fix), int(fw.calls_python)
        L.step_flags = FLAG_ACK_REQ if s.ack_time_steps else 0
        bind_clock = getattr(fw, "bind_physics_clock", None)
        if bind_clock is not None:
            bind_clock(ctypes.addressof(L) + type(L).time_s.offset)  # a process's bus timeline: the loop's time
        L.time_s, L.next_sample_s = world.time_s, self._next_sample_s
        L.now_us = self._fw_us(world.time_s)
        L.physics_pending = L.queued = 0
        if world.imu_samples:
            loop.put_samples(world.take_imu_samples())
        left = n
        steps = imu_samples = fixes = time_steps = 0
        try:
            while True:
                # What Python did since the last return (a request's seq, its due time) goes in.
                L.seq, L.due_us = self._seq, self._due_us
                status = loop.run(left)
                done = L.steps_done
                left -= done
                steps += done
                imu_samples += L.imu_samples
                fixes += L.fixes
                time_steps += L.time_steps
                world.time_s = L.time_s
                world.steps_taken += done
                self._seq, transport.due_us, self._queued_target_us = L.seq, L.due_us, L.queued_target_us
                if L.n_traj:
                    self._traj.extend(loop.take_traj())
                if status == DONE:
                    break
                if status == OUTPUT or status == LOST:
                    fw.raise_callback_error()  # where Firmware.exchange would raise it
                    out = loop.output()
                    if out:
                        transport.sink(out)
                    if status == LOST:
                        self._lost_step()
                    if s.ack_time_steps:
                        self.link.receive_pending()  # as _deliver_acked's wait for the ACK dispatches them
                    else:
                        self._take_answers()
                elif status == NEED_NOISE:
                    world.native_stepper.ensure_noise()
        finally:
            self._next_sample_s = L.next_sample_s
            if L.n_samples:
                world.imu_samples = loop.take_samples()
            stats.steps += steps
            stats.imu_samples += imu_samples
            stats.position_fixes += fixes
            stats.frames_out += imu_samples + fixes + time_steps

    def _deliver_acked(self, step_seq: int) -> None:
        """deliver(), the firmware's clock checked by the ACK of TIME_STEP `step_seq`."""
        self._seq = step_seq  # up to date while the answers come in: a HostLink numbers after it
        data = self._encode_records(b"".join(self._queued))
        self._queued.clear()
        try:
            self.link.send_frames(data, (step_seq, MsgType.TIME_STEP), what="time_step")
        except FirmwareRefused as exc:
            raise FilError(f"the firmware refused a TIME_STEP: {error_name(exc.err)}") from None
        except NoAnswer:
            raise FilError(f"a TIME_STEP was not acknowledged (firmware time {self.firmware.time_us} us)") from None

    # -------------------------------------------------------------- truth
    def pose(self) -> tuple[float, float, float]:
        """Body x, y (m) and yaw (deg) now."""
        return self._truth()[:3]

    def tilt_deg(self) -> float:
        """Angle of the body's up axis from the vertical now, deg (> 90: upside down)."""
        return self._truth()[3]

    def _truth(self) -> tuple[float, float, float, float]:
        key = self.world.time_s  # computed once per physics step
        if self._pose_cache is None or self._pose_cache[0] != key:
            pos, orn = self.world.body_pose_tuples()
            yaw, tilt = _yaw_tilt_deg(orn)
            self._pose_cache = (key, pos[0], pos[1], yaw, tilt)
        return self._pose_cache[1:]

    def trajectory(self) -> np.ndarray:
        """(N, 4) array of t_s, x_m, y_m, yaw_deg sampled at sample_rate_hz."""
        return np.array([row[:4] for row in self._traj], dtype=float).reshape(-1, 4)

    def keep_recent_truth(self, max_samples: int) -> None:
        """Forget the older half of the trajectory once it holds more than
        `max_samples` (a loop that serves for days keeps the recent truth only)."""
        if len(self._traj) > max_samples:
            del self._traj[:-max_samples // 2]

    def tilts_deg(self) -> np.ndarray:
        """Body tilt (deg) at the trajectory's samples."""
        return np.array([row[4] for row in self._traj], dtype=float)

    # ---------------------------------------------------------- the world
    def declare_damage(self) -> None:
        """Tell the firmware what the world's damage case took (DAMAGE_SET;
        nothing for an intact robot), as a host that knows it would."""
        legs, joints = damage_masks(self.world.damage)
        if legs or joints:
            self.link.set_damage(legs, joints)

    def kill_servo(self, servo_id: int, no_reply: bool = True) -> None:
        """Make a servo stop answering on the bus (it still executes), or heal it."""
        servo = self.world.bus.servo(servo_id)
        if servo is None:
            raise CiqrError(f"no servo {servo_id} on the bus (lost with its leg?)")
        servo.faults.no_reply = no_reply

    def events_of(self, code: int) -> list[Event]:
        """The EVENT frames of one code, in order."""
        return [e.msg for e in self.events if e.msg.code == code]


def lost_knee_joints(damage) -> int:
    """Joint mask of the knees whose link3 the damage case removed."""
    return sum(1 << (leg * JOINTS_PER_LEG + 2) for leg in damage.lost_link3)


def damage_masks(damage) -> tuple[int, int]:
    """(lost-leg mask, failed-joint mask) a host declares with DAMAGE_SET for a damage case."""
    return sum(1 << leg for leg in damage.lost_legs), lost_knee_joints(damage)


__all__ = ["FirmwareInTheLoop", "FilSettings", "FilError", "FirmwareRefused", "FirmwareReset", "LockstepBusPort",
           "BusStats", "FilStats", "TelemetryRecord", "EventRecord", "damage_masks", "lockstep_link", "boot_firmware",
           "in_process_backend", "Mode", "EventCode"]
