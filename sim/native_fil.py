"""The lockstep loop of the in-process firmware in the loop in C
(sim/native/fil_loop.c): FirmwareInTheLoop.step() for a natively stepped
world and the in-process firmware, with no Python between the firmware's
due times. sim/fil.py decides when it applies and handles what it hands back
(the firmware's output, a noise refill, the trajectory rows).
"""

from __future__ import annotations

import ctypes
from functools import lru_cache

import numpy as np

from ciqr_host.errors import CiqrError

from .imu import ImuSample
from .native_bus import _lib
from .native_imu import MAX_SAMPLES_PER_STEP, SAMPLE_DOUBLES

# fil_loop.h
QUEUE_BYTES = 65536
OUT_BYTES = 32768
TRAJ_ROWS = 256
TRAJ_DOUBLES = 5
DONE, OUTPUT, NEED_NOISE, TRAJ_FULL, LOST = range(5)
ERRORS = {-1: "bad arguments", -2: "a Bullet command did not complete",
          -3: f"more IMU samples in one physics step than {MAX_SAMPLES_PER_STEP}",
          -5: f"{QUEUE_BYTES} bytes of frames and no delivery due"}
ERR_FLOAT = -4

_vp, _f64, _u32, _i64, _int, _sz = (ctypes.c_void_p, ctypes.c_double, ctypes.c_uint32, ctypes.c_int64, ctypes.c_int,
                                     ctypes.c_size_t)


class _FirmwareApi(ctypes.Structure):
    _fields_ = [("exchange", _vp), ("next_due_us", _vp), ("time_us", _vp)]


class LoopState(ctypes.Structure):
    """xfl_loop_t, member for member (xfl_loop_size() checks the layout's size)."""

    _fields_ = [("world", _vp), ("fw_api", _FirmwareApi), ("fw", _vp),
                ("dt_s", _f64), ("boot_s", _f64), ("sample_period_s", _f64),
                ("send_fix", _int), ("stop_after_exchange", _int), ("step_flags", _u32),
                ("time_s", _f64), ("next_sample_s", _f64),
                ("seq", _u32), ("due_us", _u32), ("now_us", _u32), ("target_us", _u32), ("queued_target_us", _u32),
                ("physics_pending", _int),
                ("steps_done", _i64), ("imu_samples", _i64), ("fixes", _i64), ("time_steps", _i64),
                ("samples", _f64 * (SAMPLE_DOUBLES * MAX_SAMPLES_PER_STEP)), ("n_samples", _sz),
                ("traj", _f64 * (TRAJ_DOUBLES * TRAJ_ROWS)), ("n_traj", _sz),
                ("out", ctypes.c_uint8 * OUT_BYTES), ("out_len", _sz),
                ("timed", _int), ("world_cpu_s", _f64), ("exchange_cpu_s", _f64), ("deliveries", _i64),
                ("pose_valid", _int), ("pose_pos", _f64 * 3), ("pose_orn", _f64 * 4),
                ("queued", _sz), ("queue", ctypes.c_uint8 * QUEUE_BYTES)]


@lru_cache(maxsize=None)
def _loop_lib() -> ctypes.CDLL | None:
    lib = _lib()
    if not hasattr(lib, "xfl_run"):
        return None
    lib.xfl_loop_size.argtypes, lib.xfl_loop_size.restype = [], _sz
    lib.xfl_attach.argtypes, lib.xfl_attach.restype = [_vp, _vp, _vp, _vp], _int
    lib.xfl_run.argtypes, lib.xfl_run.restype = [_vp, _i64], _int
    if lib.xfl_loop_size() != ctypes.sizeof(LoopState):
        raise CiqrError(f"the native simulator library's fil loop is {lib.xfl_loop_size()} bytes, this binding's "
                        f"{ctypes.sizeof(LoopState)}: rebuild it with `make core`")
    return lib


def native_loop_available() -> bool:
    """Whether the native simulator library has the loop (a stale build may not)."""
    try:
        return _loop_lib() is not None
    except (CiqrError, OSError):
        return False


class NativeFilLoop:
    """The C loop bound to one world's native stepper and one firmware instance."""

    def __init__(self, stepper, firmware) -> None:
        lib = _loop_lib()
        if lib is None:
            raise CiqrError("the native simulator library has no fil loop: rebuild it with `make core`")
        self.stepper = stepper
        self.firmware = firmware
        fw, exchange, next_due, time_us = firmware.c_exchange_fns()
        self._api = _FirmwareApi(exchange, next_due, time_us)
        self.state = state = LoopState()
        self._address = ctypes.addressof(state)
        if lib.xfl_attach(self._address, stepper.handle, ctypes.addressof(self._api), fw) != 0:
            raise CiqrError("native fil loop: attach refused")
        self._run = lib.xfl_run
        self._samples = np.ctypeslib.as_array(state.samples).reshape(MAX_SAMPLES_PER_STEP, SAMPLE_DOUBLES)
        self._traj = np.ctypeslib.as_array(state.traj).reshape(TRAJ_ROWS, TRAJ_DOUBLES)
        self._out_address = ctypes.addressof(state.out)

    def run(self, n: int) -> int:
        """xfl_run: an XFL result (>= 0); CiqrError or OverflowError for a failure."""
        status = self._run(self._address, n)
        if status < 0:
            if status == ERR_FLOAT:
                raise OverflowError("float too large to pack with f format")
            raise CiqrError(f"native fil loop failed (error {status}): {ERRORS.get(status, 'unknown')}")
        return status

    def put_samples(self, samples: list) -> None:
        """IMU samples the loop is to queue first (at most MAX_SAMPLES_PER_STEP, no magnetometer)."""
        block = self._samples
        for i, sample in enumerate(samples):
            block[i, 0] = sample.time_s
            block[i, 1:4] = sample.gyro_dps
            block[i, 4:7] = sample.accel_g
        self.state.n_samples = len(samples)

    def take_samples(self) -> list:
        """The samples still in the loop (the last step's), as World keeps them."""
        n = self.state.n_samples
        if not n:
            return []
        self.state.n_samples = 0
        return ImuSample.many(self._samples[:n].copy())

    def take_traj(self) -> list[tuple[float, float, float, float, float]]:
        """The trajectory rows since the last call: t, x, y, yaw, tilt."""
        n = self.state.n_traj
        self.state.n_traj = 0
        return [tuple(row) for row in self._traj[:n].tolist()]

    def output(self) -> bytes:
        """What the firmware sent in the last delivery (and what a full buffer left in it)."""
        n = self.state.out_len
        out = ctypes.string_at(self._out_address, n)
        if n == OUT_BYTES:
            out += self.firmware.pull()
        return out
