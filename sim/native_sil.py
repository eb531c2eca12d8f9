"""The simulator's end of sil's two sockets in C (sim/native/sil_link.c):
FirmwareProcess.exchange and BusServer for a world with the native servo
bus, and the firmware functions the fil loop in C (sim/native/fil_loop.c)
calls to drive the firmware process with no Python per step."""

from __future__ import annotations

import ctypes
from functools import lru_cache

from ciqr_host.errors import CiqrError

from .native_bus import NativeServoBus, _lib

# sil_link.h
RX_BYTES = 256 * 1024
MAX_OWED = 1024
REPLY_CAPACITY = 128 * 1024
XSL_OK, XSL_TIMEOUT, XSL_LINK_GONE, XSL_BUS_GONE, XSL_REFUSED, XSL_OVERFLOW, XSL_IO = range(7)
XSL_ERRORS = {XSL_TIMEOUT: "no answer in time", XSL_LINK_GONE: "the link closed", XSL_BUS_GONE: "the bus closed",
              XSL_REFUSED: "a TIME_STEP refused", XSL_OVERFLOW: "more frames than the buffers hold",
              XSL_IO: "a socket call failed"}
#: Longest wait for an owed answer (sil.ANSWER_TIMEOUT_S).
TIMEOUT_S = 5.0

_u8, _u16, _u32, _u64, _int, _sz, _f64, _vp = (ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32, ctypes.c_uint64,
                                                ctypes.c_int, ctypes.c_size_t, ctypes.c_double, ctypes.c_void_p)


class _Owed(ctypes.Structure):
    _fields_ = [("n", _sz), ("seq", _u16 * MAX_OWED), ("advance", _u32 * MAX_OWED)]


class SilEndState(ctypes.Structure):
    """xsl_process_t, member for member (xsl_process_size() checks the size)."""

    _fields_ = [("link_fd", _int), ("bus_fd", _int), ("bank", _vp), ("now_s", _vp), ("timeout_s", _f64),
                ("time_us", _u32), ("error", _int), ("refused_err", _int),
                ("bus_writes", _u64), ("bus_reads", _u64), ("bus_bytes_written", _u64), ("bus_bytes_read", _u64),
                ("owed", _Owed), ("steps", _Owed), ("rx_len", _sz), ("rx", _u8 * RX_BYTES),
                ("reply", _u8 * REPLY_CAPACITY), ("bus_in", _u8 * 65536)]


@lru_cache(maxsize=None)
def _sil_lib() -> ctypes.CDLL | None:
    try:
        lib = _lib()
    except CiqrError:
        return None
    if not hasattr(lib, "xsl_exchange"):
        return None
    lib.xsl_process_size.argtypes, lib.xsl_process_size.restype = [], _sz
    lib.xsl_exchange.argtypes = [_vp, ctypes.c_char_p, _sz, _vp, _sz, _int]
    lib.xsl_exchange.restype = _sz
    if lib.xsl_process_size() != ctypes.sizeof(SilEndState):
        raise CiqrError(f"the native simulator library's sil end is {lib.xsl_process_size()} bytes, this "
                        f"binding's {ctypes.sizeof(SilEndState)}: rebuild it with `make core`")
    return lib


class NativeSilEnd:
    """One firmware process's sockets, served in C on a NativeServoBus."""

    @staticmethod
    def fits(bus) -> bool:
        """Whether the C end can serve `bus` (the native servo bus, the library built)."""
        return isinstance(bus, NativeServoBus) and _sil_lib() is not None

    def __init__(self, bus: NativeServoBus) -> None:
        lib = _sil_lib()
        self._lib = lib
        self.state = state = SilEndState()
        state.link_fd = state.bus_fd = -1
        state.bank = bus.handle
        state.timeout_s = TIMEOUT_S
        self._bus = bus  # the bank lives as long as its bus
        self._address = ctypes.addressof(state)
        self._now = ctypes.c_double()
        self._now_address = ctypes.addressof(self._now)
        self._out = ctypes.create_string_buffer(RX_BYTES)
        self._exchange = lib.xsl_exchange

    def connect(self, link_fd: int, bus_fd: int) -> None:
        """A (re)started process's sockets: nothing received yet."""
        self.state.link_fd, self.state.bus_fd = link_fd, bus_fd
        self.state.rx_len = 0

    def bind_clock(self, address: int) -> None:
        """Read the physics time from the double at `address` (the fil loop's) until the next exchange()."""
        self.state.now_s = address

    def exchange(self, data: bytes, strict: bool, now_s: float) -> bytes:
        """xsl_exchange: every whole frame the firmware sent (take_error() after it)."""
        self._now.value = now_s
        self.state.now_s = self._now_address
        n = self._exchange(self._address, bytes(data), len(data), self._out, RX_BYTES, int(strict))
        return ctypes.string_at(self._out, n) if n else b""

    def take_error(self) -> int:
        """The last exchange's XSL_ error (XSL_OK: none), cleared."""
        error, self.state.error = self.state.error, XSL_OK
        return error

    def c_exchange_fns(self) -> tuple[int, int, int, int]:
        lib = self._lib
        return (self._address, *(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
                                 for name in ("xsl_step_exchange", "xsl_next_due_us", "xsl_time_us")))
