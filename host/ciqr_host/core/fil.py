"""ctypes binding to the in-process firmware (firmware/src/fil, fil.h).

libciqr_core.so holds the whole firmware (ctrl and every module) with the
in-process port as its hal: `Firmware` owns one instance in a Python buffer,
speaks to it only through its link (bytes in, bytes out) and serves its
servo bus through a `ServoBusPort` (Protocol 2.0 bytes, firmware time in
microseconds). Time moves only by the TIME_STEP frames the host sends.

    fw = Firmware(bus=my_bus)          # opened, flash erased
    fw.boot()                          # ctrl_init(): servo discovery over my_bus
    out = fw.exchange(frames)          # push, ctrl_poll() until used up, pull

Several instances can live in one process; drive them from one thread.
An exception raised by the bus inside a firmware call is re-raised when that
call returns (ctypes would otherwise print and swallow it).
"""

from __future__ import annotations

import ctypes
from functools import lru_cache
from typing import Protocol

from ..errors import CiqrError
from ._lib import load_core

#: fil.h FIL_API_VERSION this binding speaks.
API_VERSION = 2
#: fil_reset_pending() when no reset is pending.
NO_RESET = -1

_CIQR_OK = 0
_PULL_CHUNK = 4096

#: size_t fn(void *user, uint32_t now_us, const uint8_t *tx, size_t tx_len,
#:           uint8_t *rx, size_t rx_cap, uint32_t idle_timeout_us)
BUS_FN = ctypes.CFUNCTYPE(ctypes.c_size_t, ctypes.c_void_p, ctypes.c_uint32, ctypes.c_void_p, ctypes.c_size_t,
                          ctypes.c_void_p, ctypes.c_size_t, ctypes.c_uint32)


class AgentDecision(ctypes.Structure):
    """ctrl.h ctrl_agent_decision_t: what the fin controller knows at an SLMIC decision point."""

    _fields_ = [("yaw_err_deg", ctypes.c_float), ("progress_cm", ctypes.c_float), ("cycle_closed", ctypes.c_bool),
                ("state", ctypes.c_uint8), ("reward", ctypes.c_float), ("num_actions", ctypes.c_uint8),
                ("w_max_deg", ctypes.c_float), ("next_err_deg", ctypes.c_float), ("target_cm", ctypes.c_float)]


#: ctrl.h CTRL_AGENT_PASS / CTRL_AGENT_WIDTHS: the agent's answers besides an action index.
AGENT_PASS = -1
AGENT_WIDTHS = -2
#: int fn(void *user, const ctrl_agent_decision_t *d, float w_m_deg[2])
AGENT_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.POINTER(AgentDecision),
                            ctypes.POINTER(ctypes.c_float))


class ServoBusPort(Protocol):
    """The host's side of the firmware's servo bus (fil.h, fil_bus_fn)."""

    def write(self, now_us: int, data: bytes) -> None:
        """Instruction bytes put on the wire at firmware time `now_us`; unread
        status bytes of an earlier request are discarded first."""

    def read(self, now_us: int, cap: int, idle_timeout_us: int) -> bytes:
        """Up to `cap` status bytes that reach the master, continuing the
        previous read, until the line is idle for `idle_timeout_us`."""

    # A port implemented in C may also have c_bus_fn() -> (address of a
    # fil_bus_fn, its user pointer): the firmware then calls it directly and
    # no bus traffic crosses into Python (sim/native_bus.py's port does).


class FirmwareReset(CiqrError):
    """The firmware asked for a reset (hal_reboot, watchdog) and is stopped until booted."""


@lru_cache(maxsize=None)
def _core() -> ctypes.CDLL:
    lib = load_core()
    if not hasattr(lib, "fil_api_version"):
        raise CiqrError("the firmware core library has no in-process port (firmware/src/fil): "
                        "rebuild it with `make core`")
    vp, sz, u8p = ctypes.c_void_p, ctypes.c_size_t, ctypes.c_char_p
    signatures = {
        "fil_api_version": ([], ctypes.c_uint32),
        "fil_size": ([], sz),
        "fil_open": ([vp], ctypes.c_int),
        "fil_boot": ([vp], ctypes.c_int),
        "fil_close": ([vp], None),
        "fil_set_bus": ([vp, BUS_FN, vp], None),
        "fil_set_agent": ([vp, AGENT_FN, vp], None),
        "fil_link_push": ([vp, u8p, sz], sz),
        "fil_link_pull": ([vp, vp, sz], sz),
        "fil_link_pending": ([vp], sz),
        "fil_poll": ([vp], None),
        "fil_exchange": ([vp, u8p, sz, vp, sz], sz),
        "fil_link_rx_dropped": ([vp], ctypes.c_uint32),
        "fil_time_us": ([vp], ctypes.c_uint32),
        "fil_next_due_us": ([vp], ctypes.c_uint32),
        "fil_bus_baud": ([vp], ctypes.c_uint32),
        "fil_reset_pending": ([vp], ctypes.c_int),
        "fil_watchdog_timeout_ms": ([vp], ctypes.c_uint32),
        "fil_flash_size": ([], sz),
        "fil_flash_base": ([], ctypes.c_uint32),
        "fil_flash_erase": ([vp], ctypes.c_int),
        "fil_flash_read": ([vp, sz, vp, sz], ctypes.c_int),
        "fil_flash_write": ([vp, sz, u8p, sz], ctypes.c_int),
        "fil_flash_erases": ([vp], ctypes.c_uint32),
    }
    for name, (argtypes, restype) in signatures.items():
        fn = getattr(lib, name)
        fn.argtypes = argtypes
        fn.restype = restype
    if lib.fil_api_version() != API_VERSION:
        raise CiqrError(f"the core library's in-process port speaks API {lib.fil_api_version()}, "
                        f"this binding {API_VERSION}: rebuild the core or update core/fil.py")
    return lib


def flash_size() -> int:
    """Bytes of the emulated flash (the board's 1 MB STM32F4 part)."""
    return _core().fil_flash_size()


class Firmware:
    """One in-process firmware instance (a fil_t in memory this object owns)."""

    def __init__(self, bus: ServoBusPort | None = None, flash_image: bytes | None = None) -> None:
        lib = _core()
        self._lib = lib
        words = (lib.fil_size() + 7) // 8
        self._mem = (ctypes.c_uint64 * words)()  # 8-byte aligned
        self._f = ctypes.cast(self._mem, ctypes.c_void_p).value
        err = lib.fil_open(self._f)
        if err != _CIQR_OK:
            raise CiqrError(f"fil_open failed with error {err}")
        self._out = ctypes.create_string_buffer(_PULL_CHUNK)
        self._out_addr = ctypes.addressof(self._out)
        self._bus: ServoBusPort | None = None
        self._bus_error: BaseException | None = None
        # The C side keeps only the function pointer: this reference keeps it alive.
        self._bus_fn = BUS_FN(self._bus_call)
        self.set_bus(bus)
        if flash_image is not None:
            self.load_flash(flash_image)

    # ------------------------------------------------------------ servo bus
    def set_bus(self, bus: ServoBusPort | None) -> None:
        """Serve the firmware's servo bus with `bus` (None: nothing answers)."""
        self._bus = bus
        native = getattr(bus, "c_bus_fn", None)
        if bus is None:
            self._lib.fil_set_bus(self._f, BUS_FN(), None)  # a NULL function pointer
        elif native is not None:
            address, user = native()
            self._native_fn = BUS_FN(address)
            self._lib.fil_set_bus(self._f, self._native_fn, user)
        else:
            self._lib.fil_set_bus(self._f, self._bus_fn, None)

    def _bus_call(self, _user, now_us, tx, tx_len, rx, rx_cap, idle_timeout_us):
        try:
            if tx_len:
                self._bus.write(now_us, ctypes.string_at(tx, tx_len))
                return 0
            data = self._bus.read(now_us, rx_cap, idle_timeout_us)
            n = min(len(data), rx_cap)
            if n:
                ctypes.memmove(rx, data, n)
            return n
        except BaseException as exc:  # noqa: BLE001 - re-raised after the C call returns
            if self._bus_error is None:
                self._bus_error = exc
            return 0

    # -------------------------------------------------------------- agent
    def set_agent(self, agent) -> None:
        """Let `agent(decision: AgentDecision) -> int | (float, float)` choose
        SLMIC's fin cycles (fil_set_agent): an action index, a pair of fin
        widths in deg (L1, L2), or AGENT_PASS; None detaches it. An exception
        it raises is re-raised when the firmware call returns."""
        self._agent = agent
        if agent is None:
            self._lib.fil_set_agent(self._f, AGENT_FN(), None)
        else:
            self._agent_fn = AGENT_FN(self._agent_call)
            self._lib.fil_set_agent(self._f, self._agent_fn, None)

    def _agent_call(self, _user, decision, w_m_deg) -> int:
        try:
            answer = self._agent(decision.contents)
            if isinstance(answer, tuple):
                w_m_deg[0], w_m_deg[1] = float(answer[0]), float(answer[1])
                return AGENT_WIDTHS
            return int(answer)
        except BaseException as exc:  # noqa: BLE001 - re-raised after the C call returns
            if self._bus_error is None:
                self._bus_error = exc
            return AGENT_PASS

    def _raise_bus_error(self) -> None:
        if self._bus_error is not None:
            exc, self._bus_error = self._bus_error, None
            raise exc

    # ---------------------------------------------------------- lifecycle
    def boot(self) -> None:
        """Power on (or reset): time 0, empty link queues, ctrl_init()."""
        err = self._lib.fil_boot(self._f)
        self._raise_bus_error()
        if err != _CIQR_OK:
            raise CiqrError(f"the firmware did not start: ctrl_init returned error {err}")

    def close(self) -> None:
        """Leave the instance (its memory is freed with this object)."""
        if self._f is not None:
            self._lib.fil_close(self._f)
            self._f = None

    def __enter__(self) -> "Firmware":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def reset_pending(self) -> int:
        """hal_reset_reason_t value of a requested reset, or NO_RESET."""
        return self._lib.fil_reset_pending(self._f)

    # --------------------------------------------------------------- link
    def exchange(self, data: bytes = b"") -> bytes:
        """Push `data` to the firmware, let it run until it has used it up,
        and return everything it sent."""
        lib, f = self._lib, self._f
        n = lib.fil_exchange(f, data, len(data), self._out_addr, _PULL_CHUNK)
        if self._bus_error is not None:
            self._raise_bus_error()
        if n == 0:
            return b""
        out = ctypes.string_at(self._out_addr, n)
        if n == _PULL_CHUNK:
            out += self.pull()
        return out

    # ------------------------------------------------ for a loop in C
    def c_exchange_fns(self) -> tuple[int, int, int, int]:
        """(this instance's address, and those of fil_exchange, fil_next_due_us
        and fil_time_us), for a simulator's lockstep loop written in C
        (sim/native/fil_loop.c) that calls the firmware without Python. An
        exception a Python bus or agent raised in such a call waits for
        raise_callback_error()."""
        lib = self._lib
        return (self._f, *(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
                           for name in ("fil_exchange", "fil_next_due_us", "fil_time_us")))

    @property
    def calls_python(self) -> bool:
        """True if the firmware calls back into Python (a bus port without
        c_bus_fn, or an agent): a loop in C must then give raise_callback_error()
        its turn after every call."""
        bus = self._bus
        return (bus is not None and getattr(bus, "c_bus_fn", None) is None) or \
            getattr(self, "_agent", None) is not None

    def raise_callback_error(self) -> None:
        """Raise the exception a bus or agent callback raised in the last call, if any."""
        if self._bus_error is not None:
            self._raise_bus_error()

    def push(self, data: bytes) -> int:
        """Queue bytes for the firmware without running it; returns how many fit."""
        return self._lib.fil_link_push(self._f, data, len(data))

    def poll(self) -> None:
        """Run the firmware on what it has received."""
        self._lib.fil_poll(self._f)
        self._raise_bus_error()

    def pull(self) -> bytes:
        """Everything the firmware has sent and the host has not taken yet."""
        chunks = []
        while True:
            n = self._lib.fil_link_pull(self._f, self._out_addr, _PULL_CHUNK)
            chunks.append(ctypes.string_at(self._out_addr, n))
            if n < _PULL_CHUNK:
                return b"".join(chunks)

    @property
    def rx_dropped(self) -> int:
        """Host bytes the firmware did not take (it had stopped)."""
        return self._lib.fil_link_rx_dropped(self._f)

    # ----------------------------------------------------- time and board
    @property
    def time_us(self) -> int:
        """Firmware time since its last boot (hal_time_us)."""
        return self._lib.fil_time_us(self._f)

    @property
    def next_due_us(self) -> int:
        """Firmware time of its next own work (tick, telemetry, watchdog
        expiry): until then a TIME_STEP only moves its clock (fil.h)."""
        return self._lib.fil_next_due_us(self._f)

    @property
    def bus_baud(self) -> int:
        """The servo bus baud rate the firmware set (0: never set)."""
        return self._lib.fil_bus_baud(self._f)

    @property
    def watchdog_timeout_ms(self) -> int:
        """The watchdog timeout the firmware started (0: not started)."""
        return self._lib.fil_watchdog_timeout_ms(self._f)

    # -------------------------------------------------------------- flash
    def flash_image(self) -> bytes:
        """A copy of the whole emulated flash."""
        size = self._lib.fil_flash_size()
        buf = ctypes.create_string_buffer(size)
        self._check(self._lib.fil_flash_read(self._f, 0, buf, size), "reading the flash")
        return buf.raw

    def load_flash(self, image: bytes, offset: int = 0) -> None:
        """Write `image` into the flash at `offset` (seen by the next boot)."""
        self._check(self._lib.fil_flash_write(self._f, offset, bytes(image), len(image)), "writing the flash")

    def erase_flash(self) -> None:
        """A blank part (every byte 0xFF)."""
        self._check(self._lib.fil_flash_erase(self._f), "erasing the flash")

    @property
    def flash_erases(self) -> int:
        """Sector erases the firmware has done since this instance was opened."""
        return self._lib.fil_flash_erases(self._f)

    @staticmethod
    def _check(err: int, what: str) -> None:
        if err != _CIQR_OK:
            raise CiqrError(f"{what} failed with error {err}")
