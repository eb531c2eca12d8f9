"""Native stepping: World.step() in C (sim/native/bullet_world.c), for a
world with the native servo bus and the native IMU, in DIRECT mode.

The C loop calls PyBullet's own C API (the b3* functions pybullet's Python
functions call, exported by pybullet's extension module), so a physics step
costs Bullet's work and little else: no Python object per joint, per step
or per call. It needs two things pybullet does not hand out:

- the addresses of the b3* functions: ctypes finds them in the loaded module;
- the handle of the world's physics client: pybullet keeps it in a static
  array (sPhysicsClients1 in examples/pybullet/pybullet.c), which the
  module's symbol table locates (its offset from an exported function's).

Where either is missing (a stripped or changed pybullet), or the handle does
not answer as the world's client, native stepping is unavailable and World
steps in Python; nothing else changes (the two loops give the same bits:
tests/python/test_native_world.py).
"""

from __future__ import annotations

import ctypes
import mmap
import struct
from functools import lru_cache
from pathlib import Path

import numpy as np

from ciqr_host.errors import CiqrError

from .imu import ImuSample
from .native_bus import _lib
from .native_imu import MAX_SAMPLES_PER_STEP, SAMPLE_DOUBLES, NativeImuEmulator

#: pybullet.c's MAX_PHYSICS_CLIENTS: the length of sPhysicsClients1.
MAX_PHYSICS_CLIENTS = 1024
#: Where samples collect between the Python calls (several steps' worth).
SAMPLE_CAPACITY = 4 * MAX_SAMPLES_PER_STEP
#: xlw_bullet_api_t's members: (field, exported pybullet function).
API = (("can_submit_command", "b3CanSubmitCommand"), ("get_num_joints", "b3GetNumJoints"),
       ("init_step_simulation", "b3InitStepSimulationCommand"),
       ("request_actual_state", "b3RequestActualStateCommandInit"),
       ("submit_and_wait", "b3SubmitClientCommandAndWaitStatus"), ("status_type", "b3GetStatusType"),
       ("status_actual_state", "b3GetStatusActualState"), ("status_actual_state2", "b3GetStatusActualState2"),
       ("joint_control_init", "b3JointControlCommandInit2"),
       ("set_desired_position", "b3JointControlSetDesiredPosition"), ("set_kp", "b3JointControlSetKp"),
       ("set_desired_velocity", "b3JointControlSetDesiredVelocity"), ("set_kd", "b3JointControlSetKd"),
       ("set_maximum_force", "b3JointControlSetMaximumForce"), ("multiply_transforms", "b3MultiplyTransforms"))
#: The exported functions whose symbol-table values locate the module's base (two, to cross-check).
ANCHORS = ("b3GetStatusActualState", "b3SubmitClientCommandAndWaitStatus")
CLIENTS_SYMBOL = "sPhysicsClients1"


class _Api(ctypes.Structure):
    _fields_ = [(name, ctypes.c_void_p) for name, _ in API]


def elf_symbols(path: Path, names: tuple[str, ...]) -> dict[str, tuple[int, int]]:
    """{name: (value, size)} of the named symbols in an ELF64 little-endian
    file's .symtab (the full symbol table, statics included); absent names
    are left out, and a file without one gives {}."""
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
        if m[:4] != b"\x7fELF" or m[4] != 2 or m[5] != 1:
            return {}
        shoff, = struct.unpack_from("<Q", m, 0x28)
        shentsize, shnum = struct.unpack_from("<HH", m, 0x3A)
        sections = [struct.unpack_from("<IIQQQQIIQQ", m, shoff + i * shentsize) for i in range(shnum)]
        symtab = next((s for s in sections if s[1] == 2), None)  # SHT_SYMTAB
        if symtab is None:
            return {}
        strtab = sections[symtab[6]]
        strings = m[strtab[4]:strtab[4] + strtab[5]]
        wanted = {}
        for name in names:
            at = strings.find(b"\0" + name.encode() + b"\0")
            if at >= 0:
                wanted[at + 1] = name
        table = np.frombuffer(m[symtab[4]:symtab[4] + symtab[5]], dtype=np.dtype(
            [("name", "<u4"), ("info", "u1"), ("other", "u1"), ("shndx", "<u2"), ("value", "<u8"), ("size", "<u8")]))
        found = {}
        for i in np.nonzero(np.isin(table["name"], list(wanted)))[0]:
            entry = table[i]
            if entry["shndx"] != 0:  # defined here
                found[wanted[int(entry["name"])]] = (int(entry["value"]), int(entry["size"]))
        return found


@lru_cache(maxsize=None)
def _pybullet_access() -> tuple[_Api, int] | str:
    """(the API table, the address of sPhysicsClients1), or why not."""
    try:
        return _find_pybullet_access()
    except (OSError, ValueError, KeyError, struct.error) as exc:  # an unreadable or unexpected module file
        return f"pybullet's module could not be read for native stepping: {exc}"


def _find_pybullet_access() -> tuple[_Api, int] | str:
    import pybullet

    path = Path(pybullet.__file__)
    try:
        module = ctypes.CDLL(str(path))  # already loaded: the same handle
        addresses = {symbol: ctypes.cast(getattr(module, symbol), ctypes.c_void_p).value for _, symbol in API}
    except (OSError, AttributeError) as exc:
        return f"pybullet's C API is not exported by {path.name}: {exc}"
    symbols = elf_symbols(path, (CLIENTS_SYMBOL, *ANCHORS))
    if CLIENTS_SYMBOL not in symbols or any(a not in symbols for a in ANCHORS):
        return f"{path.name} has no symbol table entry for {CLIENTS_SYMBOL}"
    bases = {addresses[a] - symbols[a][0] for a in ANCHORS}
    if len(bases) != 1:
        return f"{path.name}'s symbol table does not match the loaded module"
    value, size = symbols[CLIENTS_SYMBOL]
    if size != MAX_PHYSICS_CLIENTS * ctypes.sizeof(ctypes.c_void_p):
        return f"{path.name}'s {CLIENTS_SYMBOL} is {size} bytes, not pybullet.c's {MAX_PHYSICS_CLIENTS} handles"
    return _Api(**{field: addresses[symbol] for field, symbol in API}), bases.pop() + value


@lru_cache(maxsize=None)
def _world_lib() -> ctypes.CDLL:
    lib = _lib()
    vp, sz, i64 = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int64
    signatures = {"xlw_world_size": ([], sz),
                  "xlw_attach": ([vp, vp, vp, ctypes.c_int, ctypes.c_int, ctypes.c_int, sz, vp, vp, vp, vp, vp, vp],
                                 ctypes.c_int),
                  "xlw_step": ([vp, i64, ctypes.c_double, vp, vp, sz, vp, sz], i64),
                  "xlw_sense": ([vp], ctypes.c_int), "xlw_time_bullet": ([vp, ctypes.c_int], None),
                  "xlw_bullet_cpu_s": ([vp], ctypes.c_double), "xlw_clock_pair_s": ([vp], ctypes.c_double)}
    for name, (argtypes, restype) in signatures.items():
        fn = getattr(lib, name, None)
        if fn is None:
            raise CiqrError(f"the native simulator library has no {name}: rebuild it with `make core`")
        fn.argtypes, fn.restype = argtypes, restype
    return lib


def native_stepping_unavailable_reason() -> str | None:
    """Why native stepping cannot run in this process (None: it can)."""
    try:
        _world_lib()
    except CiqrError as exc:
        return str(exc)
    access = _pybullet_access()
    return access if isinstance(access, str) else None


class NativeStepper:
    """Steps one World in C. Built by World once its native bus and IMU exist."""

    def __init__(self, world, imu: NativeImuEmulator) -> None:
        from .native_bus import _Memory

        access = _pybullet_access()
        if isinstance(access, str):
            raise CiqrError(f"native stepping: {access}")
        api, clients = access
        lib = _world_lib()
        client_id = world.client._client
        if not 0 <= client_id < MAX_PHYSICS_CLIENTS:
            raise CiqrError(f"native stepping: physics client id {client_id} out of range")
        handle = ctypes.c_void_p.from_address(clients + client_id * ctypes.sizeof(ctypes.c_void_p)).value
        if not handle:
            raise CiqrError("native stepping: the world's physics client has no handle")
        joints = world.joints
        indices = joints._indices
        n = len(indices)
        infos = [world.client.getJointInfo(world.robot, index) for index in indices]
        int_array = ctypes.c_int * max(1, n)
        self._arrays = (int_array(*indices), int_array(*(info[3] for info in infos)),
                        int_array(*(info[4] for info in infos)),
                        (ctypes.c_double * 7)(*world._com_to_body[0], *world._com_to_body[1]))
        self._api = api
        self._memory = _Memory(lib.xlw_world_size())
        self.handle = self._memory.address
        import pybullet

        err = lib.xlw_attach(self.handle, ctypes.addressof(api), handle, world.robot, pybullet.POSITION_CONTROL,
                             pybullet.VELOCITY_CONTROL, n, *(ctypes.addressof(a) for a in self._arrays),
                             world.bus.handle, imu.state_address)
        if err != 0:
            raise CiqrError(f"native stepping: the world's physics client did not answer as expected (error {err})")
        self._imu = imu
        self._step = lib.xlw_step
        self._time = ctypes.c_double()
        self._time_address = ctypes.addressof(self._time)
        self._count = ctypes.c_size_t()
        self._count_address = ctypes.addressof(self._count)
        self._samples = (ctypes.c_double * (SAMPLE_DOUBLES * SAMPLE_CAPACITY))()
        self._samples_address = ctypes.addressof(self._samples)
        self._lib = lib

    def step(self, time_s: float, n: int, dt_s: float, samples: list) -> float:
        """`n` physics steps from `time_s`; the IMU samples are appended to
        `samples`. Returns the time after them."""
        self._time.value = time_s
        while n > 0:
            done = self._step(self.handle, n, dt_s, self._time_address, self._samples_address, SAMPLE_CAPACITY,
                              self._count_address, MAX_SAMPLES_PER_STEP)
            if done < 0:
                raise CiqrError(f"native stepping failed (error {done}): "
                                + ("more IMU samples in one physics step than "
                                   f"{MAX_SAMPLES_PER_STEP}" if done == -3 else "a Bullet command did not complete"))
            if self._count.value:
                self._take_samples(samples)
            n -= done
            if n > 0:
                self._imu.ensure_noise(MAX_SAMPLES_PER_STEP)
        return self._time.value

    def _take_samples(self, samples: list) -> None:
        n = self._count.value
        block = np.frombuffer(self._samples, count=SAMPLE_DOUBLES * n).reshape(n, SAMPLE_DOUBLES).copy()
        samples += ImuSample.many(block)
        self._count.value = 0

    def ensure_noise(self) -> None:
        """Noise for one more step in the IMU (the C fil loop asks, XFL_NEED_NOISE)."""
        self._imu.ensure_noise(MAX_SAMPLES_PER_STEP)

    def sense(self) -> None:
        """The joints' present states to the servos (after a reset)."""
        if self._lib.xlw_sense(self.handle) != 0:
            raise CiqrError("native stepping: the joints' states could not be read")

    def time_bullet(self, on: bool = True) -> None:
        """Time the stepSimulation calls from now on (the bench's split)."""
        self._lib.xlw_time_bullet(self.handle, int(on))

    @property
    def clock_pair_s(self) -> float:
        """What the timer's two clock reads add to each timed step (left out of bullet_cpu_s)."""
        return self._lib.xlw_clock_pair_s(self.handle)

    @property
    def bullet_cpu_s(self) -> float:
        """CPU seconds inside stepSimulation while timed."""
        return self._lib.xlw_bullet_cpu_s(self.handle)
