"""The native XL-320 bus: ctypes binding to libciqr_simbus.so (sim/native).

The library is a C twin of sim/xl320.py, sim/servo_bus.py and
LockstepBusPort (sim/fil.py), bit for bit: the same status bytes, reply
times and motor commands, so a whole run gives the same trajectory with
either (tests/python/test_native_bus.py holds them together). The Python
emulator stays the reference and the only one with bus noise: a noisy
NativeServoBus is refused.

    bus = NativeServoBus(BusSettings())
    bus.add_first_order(1)                 # a physics-free joint (FirstOrderJoint)
    bus.transact(dxl.build_instruction(1, dxl.INST_PING))
    port = NativeLockstepPort(bus)         # the firmware master's end
    fn, user = port.c_bus_fn()             # fil_bus_fn for fil_set_bus(): no Python per byte

`make core` builds the library and installs it into the package
(ciqr_host/_native/); CIQR_SIM_LIB points to another build.
"""

from __future__ import annotations

import ctypes
import struct
from functools import lru_cache
from pathlib import Path

from ciqr_host.core import built_library_path, load_built_library
from ciqr_host.errors import CiqrError
from ciqr_host.link.framing import FRAME_MAX_RAW_LEN, FRAME_MIN_RAW_LEN, DecoderStats, Drop, Frame

from .joint_backend import JointState
from .servo_bus import BusSettings
from .xl320 import ITEMS, TABLE_SIZE, ControlTableItems, Xl320Model

#: xl320_bank.h XLB_API_VERSION this binding speaks.
API_VERSION = 1
MAX_SERVOS = 32
#: Status bytes the bus holds for the master (XLB_REPLY_CAPACITY).
REPLY_CAPACITY = 128 * 1024
SIM_LIB_ENV = "CIQR_SIM_LIB"

_c = ctypes
#: A frame's record in xlf_decode's output, after its outcome byte: version, type, flags, seq, payload length.
_DECODED_HEADER = struct.Struct("<BBBHH")


class _Model(ctypes.Structure):
    """xlb_model_t."""

    _fields_ = [("stall_torque_nm", _c.c_double), ("no_load_speed_rad_s", _c.c_double),
                ("deg_per_tick", _c.c_double), ("min_torque_fraction", _c.c_double),
                ("center_tick", _c.c_int32), ("voltage_code", _c.c_int32), ("temperature_code", _c.c_int32),
                ("firmware_version", _c.c_int32)]


class NativeFaults(ctypes.Structure):
    """ServoFaults of a native servo, read and written in the C state
    (no_reply, hardware_error_bits, stuck: the same meaning)."""

    _fields_ = [("hardware_error_bits", _c.c_int32), ("no_reply", _c.c_bool), ("stuck", _c.c_bool)]

    def __repr__(self) -> str:
        return (f"NativeFaults(no_reply={self.no_reply}, hardware_error_bits={self.hardware_error_bits}, "
                f"stuck={self.stuck})")


class _PortStats(ctypes.Structure):
    """xlb_port_stats_t, the fields of fil.BusStats."""

    _fields_ = [("writes", _c.c_uint64), ("reads", _c.c_uint64), ("bytes_written", _c.c_uint64),
                ("bytes_read", _c.c_uint64), ("idle_timeouts", _c.c_uint64)]


def sim_library_path() -> Path:
    """Where the library is expected: $CIQR_SIM_LIB, else the package's _native/."""
    return built_library_path(SIM_LIB_ENV, "libciqr_simbus.so")


@lru_cache(maxsize=None)
def _lib() -> ctypes.CDLL:
    path = sim_library_path()
    lib = load_built_library(path, "native servo emulator", SIM_LIB_ENV)
    if not hasattr(lib, "xlb_api_version"):
        raise CiqrError(f"{path} is not the native servo emulator (no xlb_api_version)")
    lib.xlb_api_version.restype = _c.c_uint32
    if lib.xlb_api_version() != API_VERSION:
        raise CiqrError(f"the native servo emulator at {path} speaks API {lib.xlb_api_version()}, "
                        f"this binding {API_VERSION}: rebuild it with `make core`")
    vp, sz, dbl, u32, i64 = _c.c_void_p, _c.c_size_t, _c.c_double, _c.c_uint32, _c.c_int64
    signatures = {
        "xlb_bank_size": ([], sz), "xlb_port_size": ([], sz), "xlb_faults_size": ([], sz),
        "xlb_model_size": ([], sz),
        "xlb_bank_init": ([vp, u32], _c.c_int),
        "xlb_set_master_baud": ([vp, u32], _c.c_int),
        "xlb_add_first_order": ([vp, u32, vp, dbl, dbl, dbl], _c.c_int),
        "xlb_add_external": ([vp, u32, vp, dbl, dbl, dbl, dbl, dbl, dbl], _c.c_int),
        "xlb_servo_count": ([vp], sz), "xlb_external_count": ([vp], sz),
        "xlb_servo_table": ([vp, sz], vp), "xlb_servo_faults": ([vp, sz], vp),
        "xlb_servo_power_on": ([vp, sz], _c.c_int),
        "xlb_servo_joint_state": ([vp, sz, vp], _c.c_int),
        "xlb_write": ([vp, _c.c_char_p, sz, dbl], None),
        "xlb_read": ([vp, _c.c_bool, dbl, vp, sz], sz),
        "xlb_next_reply_time": ([vp, vp], _c.c_bool),
        "xlb_wire_free_s": ([vp], dbl), "xlb_max_return_delay_s": ([vp], dbl),
        "xlb_replies_dropped": ([vp], u32),
        "xlb_update": ([vp, dbl], None),
        "xlb_set_joint_states": ([vp, vp, sz], _c.c_int),
        "xlb_take_commands": ([vp, vp], _c.c_uint64),
        "xlb_step": ([vp, dbl, vp], _c.c_uint64),
        "xlb_external_params": ([vp, sz, vp], _c.c_int),
        "xlb_port_init": ([vp, vp], _c.c_int),
        "xlb_port_set_origin": ([vp, dbl], None), "xlb_port_origin": ([vp], dbl),
        "xlb_port_stats": ([vp], vp),
        "xlb_port_write": ([vp, i64, _c.c_char_p, sz], None),
        "xlb_port_read": ([vp, i64, sz, i64, vp, sz], sz),
        "xlf_encode_records": ([_c.c_char_p, sz, vp, sz], sz),
        "xlf_decoder_size": ([], sz), "xlf_decoder_init": ([vp, sz], _c.c_int), "xlf_decoder_reset": ([vp], None),
        "xlf_decode": ([vp, _c.c_char_p, sz, vp, sz, vp], sz), "xlf_decoder_stats": ([vp, vp], None),
    }
    for name, (argtypes, restype) in signatures.items():
        fn = getattr(lib, name, None)
        if fn is None:
            raise CiqrError(f"the native servo emulator at {path} has no {name}: rebuild it with `make core`")
        fn.argtypes = argtypes
        fn.restype = restype
    for name, struct in (("xlb_faults_size", NativeFaults), ("xlb_model_size", _Model)):
        if getattr(lib, name)() != ctypes.sizeof(struct):
            raise CiqrError(f"{path}: {name} disagrees with this binding: rebuild it with `make core`")
    return lib


def native_available() -> bool:
    """Whether the native emulator library is built and speaks this binding's API."""
    try:
        _lib()
    except CiqrError:
        return False
    return True


def native_unavailable_reason() -> str | None:
    """Why native_available() is False, in one line (None when it is True)."""
    try:
        _lib()
    except CiqrError as exc:
        return str(exc)
    return None


def _check(err: int, what: str) -> int:
    if err < 0:
        raise CiqrError(f"{what} refused by the native servo emulator (error {err})")
    return err


class _Memory:
    """Caller-provided memory for a C object: 8-byte aligned inside a bytearray
    (so memoryviews and ctypes views into it keep it alive)."""

    def __init__(self, size: int) -> None:
        self.raw = bytearray(size + 8)
        base = ctypes.addressof(ctypes.c_char.from_buffer(self.raw))
        self.offset = (-base) % 8
        self.address = base + self.offset

    def view(self, address: int, size: int) -> memoryview:
        start = address - self.address + self.offset
        return memoryview(self.raw)[start:start + size]

    def struct_at(self, struct_type, address: int):
        return struct_type.from_buffer(self.raw, address - self.address + self.offset)


class _LiveBusSettings(BusSettings):
    """BusSettings whose baud rate is the bank's own: setting it (as
    ciqr_sim.pty_bus does) takes effect in C at once, also for a port
    served without Python in between."""

    def __init__(self, bank: int, settings: BusSettings) -> None:
        object.__setattr__(self, "_bank", bank)
        super().__init__(settings.baud_rate_bps, settings.noise_byte_error_probability, settings.noise_seed)

    def __setattr__(self, name, value) -> None:
        if name == "baud_rate_bps":
            if not isinstance(value, int) or not 0 < value < 2 ** 32:
                raise CiqrError(f"bus baud rate {value!r}: a positive whole number of bps")
            _lib().xlb_set_master_baud(self._bank, value)
        elif name == "noise_byte_error_probability" and value > 0.0:
            raise CiqrError("the native servo emulator has no bus noise: use servo_emulator='python'")
        object.__setattr__(self, name, value)


def model_struct(model: Xl320Model) -> _Model:
    """The C form of a servo model; the derived values are Python's own."""
    voltage, temperature = round(model.supply_voltage_v * 10), round(model.temperature_c)
    for what, value in (("supply voltage code", voltage), ("temperature", temperature),
                        ("firmware version", model.firmware_version)):
        if not 0 <= value <= 255:
            raise CiqrError(f"servo model {what} {value} does not fit the control table's byte")
    return _Model(model.stall_torque_nm, model.no_load_speed_rad_s, model.deg_per_tick, model.min_torque_fraction,
                  model.center_tick, voltage, temperature, model.firmware_version)


class NativeJoint:
    """The joint a native servo drives, as far as one can look at it."""

    __slots__ = ("_servo",)

    def __init__(self, servo: "NativeServo") -> None:
        self._servo = servo

    def state(self) -> JointState:
        out = (_c.c_double * 3)()
        bus = self._servo._bus
        _lib().xlb_servo_joint_state(bus.handle, self._servo._index, out)
        return JointState(out[0], out[1], out[2])


class NativeServo(ControlTableItems):
    """One servo of a NativeServoBus (the interface of Xl320Servo that the
    world, the bridges and the tests use)."""

    def __init__(self, bus: "NativeServoBus", index: int, model: Xl320Model) -> None:
        lib, handle = _lib(), bus.handle
        self._bus = bus
        self._index = index
        self.model = model
        #: The control table (53 bytes) in C, always up to date; writable in place.
        self.memory: memoryview = bus._memory.view(lib.xlb_servo_table(handle, index), TABLE_SIZE)
        self._table = self.memory
        self.faults: NativeFaults = bus._memory.struct_at(NativeFaults, lib.xlb_servo_faults(handle, index))
        self.joint = NativeJoint(self)

    def get(self, name: str) -> int:
        """A control-table value by item name."""
        item = ITEMS[name]
        return int.from_bytes(self.memory[item.address:item.address + item.size], "little")

    def power_on(self) -> None:
        """Power-up (or reboot): RAM to its initial values, EEPROM kept, errors cleared."""
        _lib().xlb_servo_power_on(self._bus.handle, self._index)


class NativeServoBus:
    """XL-320 servos sharing one bus, in C (the interface of ServoBus)."""

    def __init__(self, settings: BusSettings | None = None) -> None:
        settings = settings if settings is not None else BusSettings()
        if settings.noise_byte_error_probability > 0.0:
            raise CiqrError("the native servo emulator has no bus noise "
                            f"(noise_byte_error_probability {settings.noise_byte_error_probability}): "
                            "use servo_emulator='python'")
        lib = _lib()
        self._memory = _Memory(lib.xlb_bank_size())
        #: Address of the C bank (xlb_bank_t *).
        self.handle = self._memory.address
        _check(lib.xlb_bank_init(self.handle, 1), "the bus")
        self.settings = _LiveBusSettings(self.handle, settings)
        self.servos: list[NativeServo] = []
        self._scratch = ctypes.create_string_buffer(REPLY_CAPACITY)
        self._scratch_address = ctypes.addressof(self._scratch)
        self._time = _c.c_double()
        self._time_ref = ctypes.byref(self._time)

    # -------------------------------------------------------------- servos
    def add_first_order(self, servo_id: int, model: Xl320Model = Xl320Model(), position_rad: float = 0.0,
                        time_constant_s: float = 0.02, stiffness_nm_per_rad: float = 2.0) -> NativeServo:
        """A servo on a physics-free joint (joint_backend.FirstOrderJoint), powered on."""
        index = _check(_lib().xlb_add_first_order(self.handle, servo_id, ctypes.byref(model_struct(model)),
                                                  position_rad, time_constant_s, stiffness_nm_per_rad),
                       f"servo {servo_id}")
        return self._added(index, model)

    def add_unloaded(self, servo_id: int, model: Xl320Model = Xl320Model(), position_rad: float = 0.0) -> NativeServo:
        """A servo whose horn turns nothing (joint_backend.UnloadedJoint)."""
        return self.add_first_order(servo_id, model, position_rad, time_constant_s=0.005, stiffness_nm_per_rad=0.0)

    def add_external(self, servo_id: int, model: Xl320Model, friction_nm: float, position_gain: float,
                     velocity_gain: float, state: JointState) -> NativeServo:
        """A servo on a physics engine's joint (world.PyBulletJoint): its state
        comes by set_joint_states(), its commands go by take_commands()."""
        index = _check(_lib().xlb_add_external(self.handle, servo_id, ctypes.byref(model_struct(model)),
                                               friction_nm, position_gain, velocity_gain, state.position_rad,
                                               state.velocity_rad_s, state.effort_nm), f"servo {servo_id}")
        return self._added(index, model)

    def _added(self, index: int, model: Xl320Model) -> NativeServo:
        servo = NativeServo(self, index, model)
        self.servos.append(servo)
        return servo

    def external_count(self) -> int:
        return _lib().xlb_external_count(self.handle)

    def servo(self, servo_id: int) -> NativeServo | None:
        """The servo that currently has `servo_id`, or None."""
        for servo in self.servos:
            if servo.servo_id == servo_id:
                return servo
        return None

    # ------------------------------------------------------------ the wire
    @property
    def byte_time_s(self) -> float:
        """One byte on the wire: start bit, 8 data bits, stop bit."""
        return 10.0 / self.settings.baud_rate_bps

    @property
    def _wire_free_s(self) -> float:
        """When the master's last byte has been clocked in (ServoBus._wire_free_s)."""
        return _lib().xlb_wire_free_s(self.handle)

    @property
    def replies_dropped(self) -> int:
        """Status packets that found the reply queue full (see xl320_bank.h)."""
        return _lib().xlb_replies_dropped(self.handle)

    def max_return_delay_s(self) -> float:
        return _lib().xlb_max_return_delay_s(self.handle)

    def write(self, data: bytes, now_s: float = 0.0) -> None:
        """The master puts `data` on the bus at bus time `now_s`."""
        data = bytes(data)
        _lib().xlb_write(self.handle, data, len(data), now_s)

    def read(self, now_s: float | None = None) -> bytes:
        """Status bytes that have reached the master by `now_s` (None: all of them)."""
        n = _lib().xlb_read(self.handle, now_s is None, 0.0 if now_s is None else now_s, self._scratch_address,
                            REPLY_CAPACITY)
        return ctypes.string_at(self._scratch_address, n) if n else b""

    def next_reply_time_s(self) -> float | None:
        """When the next undelivered byte arrives at the master, or None."""
        return self._time.value if _lib().xlb_next_reply_time(self.handle, self._time_ref) else None

    def transact(self, data: bytes) -> bytes:
        """Write and collect every reply (no timing): for tests and tools."""
        self.write(data, self._wire_free_s)
        return self.read()

    def update(self, dt_s: float) -> None:
        """Advance every servo's motor by one control period."""
        _lib().xlb_update(self.handle, dt_s)


class NativeLockstepPort:
    """LockstepBusPort (sim/fil.py) in C: the firmware's master end of a
    NativeServoBus in firmware time, with the same bytes, times and stats."""

    def __init__(self, bus: NativeServoBus, origin_s: float = 0.0) -> None:
        lib = _lib()
        self.bus = bus
        self._memory = _Memory(lib.xlb_port_size())
        #: Address of the C port (xlb_port_t *), the `user` of its bus function.
        self.handle = self._memory.address
        _check(lib.xlb_port_init(self.handle, bus.handle), "the port")
        self._stats = self._memory.struct_at(_PortStats, lib.xlb_port_stats(self.handle))
        self.origin_s = origin_s
        self._scratch = ctypes.create_string_buffer(REPLY_CAPACITY)

    @property
    def origin_s(self) -> float:
        """Bus time of firmware time 0."""
        return _lib().xlb_port_origin(self.handle)

    @origin_s.setter
    def origin_s(self, value: float) -> None:
        _lib().xlb_port_set_origin(self.handle, value)

    @property
    def stats(self):
        """The traffic so far, as a fil.BusStats (a snapshot)."""
        from .fil import BusStats  # fil imports the world, which imports this module

        s = self._stats
        return BusStats(s.writes, s.reads, s.bytes_written, s.bytes_read, s.idle_timeouts)

    def write(self, now_us: int, data: bytes) -> None:
        data = bytes(data)
        _lib().xlb_port_write(self.handle, now_us, data, len(data))

    def read(self, now_us: int, cap: int, idle_timeout_us: int) -> bytes:
        if cap > len(self._scratch):  # a read returns at most max(cap, REPLY_CAPACITY) bytes
            self._scratch = ctypes.create_string_buffer(cap)
        n = _lib().xlb_port_read(self.handle, now_us, cap, idle_timeout_us, self._scratch, len(self._scratch))
        return ctypes.string_at(self._scratch, n) if n else b""

    def c_bus_fn(self) -> tuple[int, int]:
        """(address of a C fil_bus_fn, its user pointer) for fil_set_bus():
        the firmware's bus traffic then never enters Python. Keep this port
        (and its bus) alive while the firmware may call it."""
        return ctypes.cast(_lib().xlb_port_bus_fn, ctypes.c_void_p).value, self.handle


__all__ = ["NativeServoBus", "NativeServo", "NativeFaults", "NativeLockstepPort", "native_available",
           "native_unavailable_reason", "sim_library_path", "model_struct", "API_VERSION"]


class NativeFrameEncoder:
    """Frames batches of link records in C (sim/native/link_frames.c): each
    record is one length byte and that many raw message bytes (header, then
    payload); the result is their frames, as encode_frame() writes them."""

    def __init__(self) -> None:
        self._encode = _lib().xlf_encode_records
        self._buf = ctypes.create_string_buffer(4096)

    def __call__(self, records: bytes) -> bytes:
        need = len(records) * 2 + 16  # a record of n bytes: at most n + 5 out, and n >= 5
        if need > len(self._buf):
            self._buf = ctypes.create_string_buffer(need)
        n = self._encode(records, len(records), self._buf, len(self._buf))
        if n == 0 and records:
            raise CiqrError("malformed link records for the native frame encoder")
        return ctypes.string_at(self._buf, n)  # (.raw would copy the whole buffer first)


class NativeFrameDecoder:
    """framing.FrameDecoder in C: the firmware's own streaming decoder
    (link_decoder_t, through sim/native/link_frames.c), which FrameDecoder
    is the twin of (same outcomes, same counters), behind FrameDecoder's
    interface (feed, feed_events, reset, stats). The simulators' link client
    decodes the firmware's output with it: no Python per byte."""

    #: xlf_decode's output room (a multiple of XLF_DECODED_MAX).
    OUT_BYTES = 16 * (8 + 512)

    def __init__(self, max_frame_len: int = FRAME_MAX_RAW_LEN) -> None:
        if max_frame_len < FRAME_MIN_RAW_LEN:
            raise ValueError(f"max_frame_len must be at least {FRAME_MIN_RAW_LEN}")
        lib = _lib()
        self.limit = min(max_frame_len, FRAME_MAX_RAW_LEN)
        self._memory = _Memory(lib.xlf_decoder_size())
        self._handle = self._memory.address
        if lib.xlf_decoder_init(self._handle, self.limit) != 0:
            raise CiqrError("the native frame decoder refused its limit")
        self._decode, self._stats_of, self._reset = lib.xlf_decode, lib.xlf_decoder_stats, lib.xlf_decoder_reset
        self._out = ctypes.create_string_buffer(self.OUT_BYTES)
        self._consumed = ctypes.c_size_t()
        self._consumed_address = ctypes.addressof(self._consumed)
        self._counters = (ctypes.c_uint32 * 6)()

    @property
    def stats(self) -> DecoderStats:
        """The C decoder's counters (a fresh DecoderStats each time)."""
        self._stats_of(self._handle, self._counters)
        return DecoderStats(*self._counters)

    def reset(self) -> None:
        """Forget a partly received frame; counters are kept."""
        self._reset(self._handle)

    def feed(self, data: bytes) -> list[Frame]:
        """Feed bytes; returns the frames they completed (drops only counted)."""
        return [e for e in self.feed_events(data) if isinstance(e, Frame)]

    def feed_events(self, data: bytes) -> list[Frame | Drop]:
        """Feed bytes; returns every outcome they completed, frames and drops, in order."""
        data = bytes(data)
        events: list[Frame | Drop] = []
        out, header = self._out, _DECODED_HEADER
        while data:
            n = self._decode(self._handle, data, len(data), out, self.OUT_BYTES, self._consumed_address)
            raw = ctypes.string_at(out, n)
            i = 0
            while i < n:
                rx = raw[i]
                if rx == 1:
                    version, msg_type, flags, seq, length = header.unpack_from(raw, i + 1)
                    events.append(Frame(version, msg_type, flags, seq, raw[i + 8:i + 8 + length]))
                    i += 8 + length
                else:
                    events.append(Drop(rx))
                    i += 1
            data = data[self._consumed.value:]
        return events
