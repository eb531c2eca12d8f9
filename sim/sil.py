"""The out-of-process firmware in the loop (SIL): the PyBullet world and the
firmware built as a host program (firmware/src/posix, `ciqr_fw_posix
--lockstep`), stepped together over two TCP sockets.

    with SoftwareInTheLoop(SilSettings(world=WorldSettings(damage="C"))) as sil:
        sil.link.arm()
        sil.link.set_mode(Mode.TROT)
        sil.run(5.0)
        sil.trajectory()          # t, x, y, yaw of the body, as FirmwareInTheLoop's

The simulator listens on two loopback ports and the firmware connects to
both (`--link tcp:127.0.0.1:L --bus tcp:127.0.0.1:B`; a client endpoint
retries, so a restarted firmware finds its sockets again). Everything else
is sim/fil.py's: SoftwareInTheLoop is a FirmwareInTheLoop whose backend
is a process (FirmwareProcess, with the in-process Firmware's boot /
exchange / time_us / flash_image) instead of a ctypes instance, so the
lockstep cycle, the frames, the truth and the link session (the one
LinkClient, over an ExchangeTransport of the process) are the same code.

One lockstep cycle (FirmwareInTheLoop.step, with ack_time_steps forced on):

1. the step's SENSOR_INJECT frames (IMU samples), POSITION_FIX (50 Hz) and a
   TIME_STEP with ACK_REQ (a new seq every step) go out in one write;
2. until the TIME_STEP's ACK is in, one select() loop serves both sockets:
   link bytes are collected, bus bytes go into the world's ServoBus as they
   come and its status packets go straight back. The firmware blocks on its
   reads (sync read), so the emulator answers within microseconds; the
   firmware's wall-clock read timeout is raised to --bus-min-timeout-us
   (20 ms by default) so that a loaded machine cannot make a servo look
   silent, and an absent servo costs that much wall time, not a change of
   result. The firmware acknowledges a TIME_STEP after the tasks it made
   due have run, so at the ACK every bus write of the step has been sent;
   the bus socket is drained once more (loopback TCP has queued what the
   firmware's write() returned for) before
3. the physics steps.

With the native servo bus the simulator's end of both sockets is C
(sim/native/sil_link.c: one poll() loop, the bus answered by the native
emulator, the frames scanned for their answers there), and the lockstep
cycle itself runs in sim/fil.py's C loop, which takes each TIME_STEP's ACK
in C: a step costs its round trip and no Python. The Python end below stays
the reference (tests/python/test_sil_native.py holds the two together).

The bus is request/response and the emulator answers every request with all
of its status packets at once (the in-process LockstepBusPort does the same
whenever no servo's Return Delay Time exceeds the firmware's timeout, which
the firmware's 20 us against 3 ms ensures), so the bytes, the physics and
the trajectory are the in-process loop's, bit for bit (a test holds them
together). Same settings, same seed: same run.
"""

from __future__ import annotations

import ctypes
import os
import select
import signal
import socket
import struct
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ciqr_host.core.fil import NO_RESET, FirmwareReset
from ciqr_host.errors import CiqrError, error_name
from ciqr_host.link.client import STREAM_TYPES
from ciqr_host.link.framing import FLAG_ACK_REQ, HEADER, LinkError, cobs_decode
from ciqr_host.core import NATIVE_DIR
from ciqr_host.link.messages import Mode, MsgType, TimeStep

from .fil import BusStats, FilError, FilSettings, FirmwareInTheLoop
from .faults import LinkImpairment
from .host_link import HostLink
from .native_sil import XSL_BUS_GONE, XSL_ERRORS, XSL_LINK_GONE, XSL_REFUSED, XSL_TIMEOUT, NativeSilEnd
from .servo_bus import ServoBus
from .world import World

#: Where `make core` installs the program (the package's _native/); $CIQR_FW_POSIX overrides it.
DEFAULT_FIRMWARE = NATIVE_DIR / "ciqr_fw_posix"
#: The lowest wall-clock idle timeout of a bus read (see the module docstring).
BUS_MIN_TIMEOUT_US = 20_000
#: Longest wait for an answer the firmware owes (a save erases flash: a file here).
ANSWER_TIMEOUT_S = 5.0
#: Longest wait for the firmware to connect to both sockets after it starts.
START_TIMEOUT_S = 10.0
#: Trajectory samples a long-running server keeps (50 Hz: minutes).
_TRAJ_KEEP = 20_000
_ANSWER_TYPES_MAX = 0xBF  # ACK, INFO, PARAM_DESC, PARAM_VALUE, QTABLE; 0xC0.. are unsolicited
_ADVANCE = struct.Struct(TimeStep.WIRE)  # a TIME_STEP's payload


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the simulator dies (Linux), so
    no firmware outlives a killed simulator. Its own session keeps a
    terminal's Ctrl-C for the simulator, which then stops it in order."""
    try:
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (AttributeError, OSError):
        pass


def firmware_path() -> Path:
    """The ciqr_fw_posix binary: $CIQR_FW_POSIX, else the package's _native/ciqr_fw_posix."""
    override = os.environ.get("CIQR_FW_POSIX")
    return Path(override) if override else DEFAULT_FIRMWARE


def frame_head(chunk: bytes) -> tuple[int, int, int] | None:
    """(type, flags, seq) of one COBS-encoded frame without its 0x00, or None
    if it is not a frame (an empty chunk, noise)."""
    if not chunk:
        return None
    try:
        raw = cobs_decode(chunk)
    except LinkError:
        return None
    if len(raw) < HEADER.size + 2:
        return None
    _, msg_type, flags, seq = HEADER.unpack_from(raw)
    return msg_type, flags, seq


def split_frames(buffer: bytearray) -> list[bytes]:
    """Complete frames (each with its 0x00) taken off the front of `buffer`."""
    end = buffer.rfind(b"\x00")
    if end < 0:
        return []
    whole = bytes(buffer[:end + 1])
    del buffer[:end + 1]
    return [c + b"\x00" for c in whole[:-1].split(b"\x00")]


@dataclass
class SilSettings(FilSettings):
    """One out-of-process firmware-in-the-loop simulation (FilSettings, plus the program)."""

    #: The ciqr_fw_posix binary; None: firmware_path().
    firmware: str | None = None
    bus_min_timeout_us: int = BUS_MIN_TIMEOUT_US
    #: The flash file to boot from and keep (None: a temporary one, or flash_image).
    flash_path: str | None = None


class BusServer:
    """The simulator's end of the firmware's servo-bus socket: the world's
    ServoBus answering each request with all its status packets at once.
    With the native servo bus, FirmwareProcess serves it in C (sil_link.c):
    `native` is then that end, and the counters are its."""

    def __init__(self, bus: ServoBus) -> None:
        self.bus = bus
        self.origin_s = 0.0  # kept for FirmwareInTheLoop.boot(); bus time does not decide anything here
        self._stats = BusStats()
        self.sock: socket.socket | None = None
        self.native = None

    @property
    def stats(self) -> BusStats:
        n = self.native
        if n is None:
            return self._stats
        return BusStats(n.bus_writes, n.bus_reads, n.bus_bytes_written, n.bus_bytes_read)

    def serve_readable(self, now_s: float) -> bool:
        """Take what the firmware wrote and answer it; False if the peer closed."""
        try:
            data = self.sock.recv(65536)
        except BlockingIOError:
            return True
        if not data:
            return False
        bus = self.bus
        bus.write(data, max(now_s, bus._wire_free_s))
        stats = self._stats
        stats.writes += 1
        stats.bytes_written += len(data)
        out = bus.read(None)
        if out:
            stats.reads += 1
            stats.bytes_read += len(out)
            self.sock.sendall(out)
        return True

    def drain(self, now_s: float) -> None:
        """Serve whatever is already queued on the socket, without waiting."""
        while select.select([self.sock], [], [], 0)[0]:
            if not self.serve_readable(now_s):
                return


class FirmwareProcess:
    """ciqr_fw_posix in lockstep, with the in-process Firmware's interface
    (boot, exchange, time_us, reset_pending, flash_image, close)."""

    def __init__(self, bus: BusServer, settings: SilSettings, clock=lambda: 0.0) -> None:
        self.bus = bus
        self.settings = settings
        self.clock = clock  # physics time, for the bus's timeline
        self.program = Path(settings.firmware) if settings.firmware else firmware_path()
        if not self.program.exists():
            raise CiqrError(f"no firmware program at {self.program}: run `make core` "
                            f"or set CIQR_FW_POSIX to ciqr_fw_posix")
        self._dir = tempfile.TemporaryDirectory(prefix="ciqr_sil_")
        self.flash_path = Path(settings.flash_path) if settings.flash_path else Path(self._dir.name) / "flash.bin"
        if settings.flash_image is not None:
            self.flash_path.write_bytes(settings.flash_image)
        self._listeners = {}
        for name in ("link", "bus"):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind(("127.0.0.1", 0))
            s.listen(1)
            self._listeners[name] = s
        self.proc: subprocess.Popen | None = None
        self.link: socket.socket | None = None
        #: The simulator's end in C (sil_link.c) when the world's bus is native, else None.
        self.native = NativeSilEnd(bus.bus) if NativeSilEnd.fits(bus.bus) else None
        bus.native = self.native.state if self.native is not None else None
        self._time_us = 0
        self.reset_pending = NO_RESET
        self.restarts = 0
        self._rx = bytearray()

    @property
    def time_us(self) -> int:
        """Firmware time: what its TIME_STEP ACKs moved it by since its boot."""
        return self.native.state.time_us if self.native is not None else self._time_us

    @time_us.setter
    def time_us(self, value: int) -> None:
        if self.native is not None:
            self.native.state.time_us = value
        self._time_us = value

    # ------------------------------------------------ for the fil loop in C
    #: The C end takes each TIME_STEP's ACK itself (FirmwareInTheLoop's ack_time_steps).
    takes_step_acks = True
    calls_python = False

    def c_exchange_fns(self):
        """(the C end's address, xsl_step_exchange, xsl_next_due_us, xsl_time_us)
        for sim/native/fil_loop.c, or None without the native servo bus."""
        return self.native.c_exchange_fns() if self.native is not None else None

    def bind_physics_clock(self, address: int) -> None:
        """Where the C loop keeps the physics time (the bus's timeline while it runs)."""
        self.native.bind_clock(address)

    def raise_callback_error(self) -> None:
        """Raise what went wrong in the C end's last exchange, if anything."""
        if self.native is not None:
            self._native_error()

    def pull(self) -> bytes:
        return b""  # the C end hands over every whole frame (or fails)

    # ---------------------------------------------------------- lifecycle
    def boot(self) -> None:
        """Start the program (or stop and start it again: a power cycle that keeps the flash)."""
        self._stop()
        port = {n: s.getsockname()[1] for n, s in self._listeners.items()}
        log = open(Path(self._dir.name) / "stderr.log", "wb")
        self.proc = subprocess.Popen(
            [str(self.program), "--link", f"tcp:127.0.0.1:{port['link']}", "--bus", f"tcp:127.0.0.1:{port['bus']}",
             "--flash", str(self.flash_path), "--lockstep", "--bus-min-timeout-us",
             str(self.settings.bus_min_timeout_us)],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=log, start_new_session=True,
            preexec_fn=_die_with_parent)
        log.close()
        accepted = {}
        deadline = time.monotonic() + START_TIMEOUT_S
        while len(accepted) < 2:
            waiting = [s for n, s in self._listeners.items() if n not in accepted]
            ready, _, _ = select.select(waiting, [], [], 0.05)
            for s in ready:
                conn, _ = s.accept()
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                accepted[next(n for n, x in self._listeners.items() if x is s)] = conn
            if self.proc.poll() is not None or time.monotonic() > deadline:
                for conn in accepted.values():
                    conn.close()
                raise FilError(f"the firmware program did not connect (exit {self.proc.poll()}): "
                               f"{self.stderr_text().strip()}")
        self.link, self.bus.sock = accepted["link"], accepted["bus"]
        self.link.setblocking(False)
        self.bus.sock.setblocking(False)
        if self.native is not None:
            self.native.connect(self.link.fileno(), self.bus.sock.fileno())
        self.time_us = 0
        self.reset_pending = NO_RESET
        self._rx.clear()
        self.restarts += 1

    def stderr_text(self) -> str:
        path = Path(self._dir.name) / "stderr.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def _stop(self) -> None:
        for sock in (self.link, self.bus.sock):
            if sock is not None:
                sock.close()
        self.link = self.bus.sock = None
        proc, self.proc = self.proc, None
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGTERM)  # it msyncs its flash file and exits
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def close(self) -> None:
        self._stop()
        for s in self._listeners.values():
            s.close()
        self._listeners = {}
        self._dir.cleanup()

    def flash_image(self) -> bytes:
        return self.flash_path.read_bytes()

    # --------------------------------------------------------------- link
    def exchange(self, data: bytes = b"", strict: bool = True) -> bytes:
        """Send `data` (whole frames) and serve the bus until the firmware has
        answered every frame in it that wants an answer (requests, and stream
        frames with ACK_REQ); returns every whole frame it sent meanwhile.
        FilError if an answer does not come (strict), or the firmware went away."""
        if self.native is not None:
            if self.link is None:
                raise FilError("the firmware program is not running")
            out = self.native.exchange(data, strict, self.clock())
            self._native_error()
            return out
        owed: dict[int, int] = {}  # seq -> TIME_STEP advance (0 for anything else)
        for chunk in data.split(b"\x00"):
            head = frame_head(chunk)
            if head is None:
                continue
            msg_type, flags, seq = head
            if msg_type not in STREAM_TYPES or flags & FLAG_ACK_REQ:
                owed[seq] = _ADVANCE.unpack_from(cobs_decode(chunk), HEADER.size)[0] \
                    if msg_type == MsgType.TIME_STEP else 0
        steps = {seq for seq, adv in owed.items() if adv}
        link, bus = self.link, self.bus
        if link is None:
            raise FilError("the firmware program is not running")
        if data:
            link.setblocking(True)
            link.sendall(data)
            link.setblocking(False)
        out: list[bytes] = []
        deadline = time.monotonic() + ANSWER_TIMEOUT_S
        now_s = self.clock()
        while True:
            for frame in split_frames(self._rx):
                out.append(frame)
                head = frame_head(frame[:-1])
                if head is None or head[0] > _ANSWER_TYPES_MAX or head[2] not in owed:
                    continue
                if head[2] in steps:
                    self.time_us = (self.time_us + owed[head[2]]) & 0xFFFFFFFF
                del owed[head[2]]
            if not owed:
                break
            left = deadline - time.monotonic()
            if left <= 0:
                if strict:
                    raise FilError(f"no answer from the firmware program within {ANSWER_TIMEOUT_S:g} s")
                break
            ready, _, _ = select.select([link, bus.sock], [], [], min(left, 0.5))
            if bus.sock in ready and not bus.serve_readable(now_s):
                self._gone("closed its servo bus")
            if link in ready:
                try:
                    chunk = link.recv(65536)
                except BlockingIOError:
                    continue
                if not chunk:
                    self._gone("closed its link")
                self._rx += chunk
        bus.drain(now_s)
        return b"".join(out)

    def _native_error(self) -> None:
        """The exception of the C end's last failure, as the Python end raises it."""
        error = self.native.take_error()
        if error == XSL_TIMEOUT:
            raise FilError(f"no answer from the firmware program within {ANSWER_TIMEOUT_S:g} s")
        if error == XSL_LINK_GONE:
            self._gone("closed its link")
        if error == XSL_BUS_GONE:
            self._gone("closed its servo bus")
        if error == XSL_REFUSED:
            raise FilError(f"the firmware refused a TIME_STEP: {error_name(self.native.state.refused_err)}")
        if error:
            raise FilError(f"the simulator's end of the firmware program's sockets failed ({XSL_ERRORS[error]})")

    def _gone(self, what: str):
        code = self.proc.poll() if self.proc is not None else None
        if code is None:
            try:
                code = self.proc.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                code = None
        self.reset_pending = 0
        raise FirmwareReset(f"the firmware program {what} (exit {code}) at {self.time_us} us: "
                            f"{self.stderr_text().strip()[-300:]}")


def process_backend(world: World, settings: SilSettings):
    """The firmware program on the world's bus (a BusServer), in lockstep."""
    bus = BusServer(world.bus)
    return bus, FirmwareProcess(bus, settings, clock=lambda: world.time_s), "sil://"


class SoftwareInTheLoop(FirmwareInTheLoop):
    """A World whose robot is run by the firmware program, in lockstep over sockets."""

    def __init__(self, settings: SilSettings | None = None) -> None:
        s = settings if settings is not None else SilSettings()
        s.ack_time_steps = True  # out of process the ACK is the only sign the step has run
        super().__init__(s, backend=process_backend)


class SilServer(SoftwareInTheLoop):
    """SIL with its link offered to one host at a time on a TCP port (`ciqr sim
    serve`): the simulator keeps the firmware's link for the lockstep frames
    and passes the host's frames through, whole, between two steps; what the
    firmware says goes to the host, except the answers to the simulator's own
    frames. Physics is paced to `rate` times real time (0: free-running)."""

    def __init__(self, settings: SilSettings | None = None, port: int = 0, rate: float = 1.0,
                 settle_s: float = 0.3) -> None:
        super().__init__(settings)
        try:
            self.run(settle_s)  # unpaced: the firmware has polled its servos when a host comes
        except BaseException:
            self.close()
            raise
        # From now on the firmware's frames are the host's, but for the answers to the
        # simulator's own frames (its TIME_STEP ACKs): HostLink numbers every frame on
        # the link's counter, so the seq tells them apart.
        self._host_link = HostLink(self.link.next_seq, self._to_client, self.transport.take)
        self.transport.route(self._host_link.from_firmware)
        self.rate = rate
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind(("127.0.0.1", port))
        except OSError:
            self._listener.close()
            self.close()
            raise
        self._listener.listen(1)
        self._listener.setblocking(False)
        self._client: socket.socket | None = None
        self._from_client = bytearray()
        plan = self.settings.world.faults
        #: Link noise and latency between the host and the firmware (None: a clean link).
        self._impair = LinkImpairment(plan) if plan.link_impaired else None
        self.url = f"socket://127.0.0.1:{self._listener.getsockname()[1]}"
        #: The live fault channel (sim/fault_control.py), once open_control() has opened it.
        self.control = None

    def open_control(self, port: int = 0) -> str:
        """Open the live fault channel on 127.0.0.1 (`ciqr sim fault`); its HOST:PORT."""
        from .fault_control import FaultControl

        self.control = FaultControl(self, port)
        return self.control.address

    def _to_client(self, data: bytes) -> None:
        if self._impair is not None:
            self._impair.send("down", data, self.time_s)
            return
        self._send_client(data)

    def _send_client(self, data: bytes) -> None:
        if self._client is None:
            return  # nobody listening: dropped, as on a UART
        try:
            self._client.sendall(data)
        except OSError:
            self._drop_client()

    def _drop_client(self) -> None:
        if self._client is not None:
            self._client.close()
        self._client = None
        self._from_client.clear()

    def _poll_client(self) -> None:
        if self._client is None:
            try:
                conn, _ = self._listener.accept()
            except BlockingIOError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn.setblocking(False)
            self._client = conn
        try:
            data = self._client.recv(65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            self._drop_client()
            return
        self._from_client += data
        frames = split_frames(self._from_client)
        if frames and self._impair is not None:
            # The delimiter after a corrupted chunk keeps the bridge's own next frame whole.
            self._impair.send("up", b"".join(frames), self.time_s, delimit=True)
        elif frames:
            # Whole frames only, so that none is cut by a stream frame of the bridge.
            self.transport.exchange(self._host_link.from_host(b"".join(frames)), strict=False)

    def _pass_impaired(self) -> None:
        """What the impaired link delivers now, both ways."""
        up = self._impair.due("up", self.time_s)
        if up:
            self.transport.exchange(self._host_link.from_host(up), strict=False)
        down = self._impair.due("down", self.time_s)
        if down:
            self._send_client(down)

    def serve(self, duration_s: float | None = None, stop=None) -> None:
        """Step until `stop()` is true (or `duration_s` of simulated time)."""
        dt = self._dt_s
        wall0, sim0 = time.monotonic(), self.time_s
        while (stop is None or not stop()) and (duration_s is None or self.time_s - sim0 < duration_s - 1e-9):
            self._poll_client()
            if self.control is not None:
                self.control.poll()
            if self._impair is not None:
                self._pass_impaired()
            self.step(1)
            self.keep_recent_truth(_TRAJ_KEEP)  # a server runs for days
            if self.rate > 0:
                ahead = (self.time_s - sim0) / self.rate - (time.monotonic() - wall0)
                if ahead < -0.25:
                    wall0, sim0 = time.monotonic(), self.time_s
                while ahead > 0:
                    fds = [self._listener if self._client is None else self._client]
                    if self.control is not None:
                        fds += self.control.fileno_list()
                    ready, _, _ = select.select(fds, [], [], ahead)
                    if ready:
                        self._poll_client()
                        if self.control is not None:
                            self.control.poll()
                    ahead = (self.time_s - sim0) / self.rate - (time.monotonic() - wall0)

    def close(self) -> None:
        control = self.__dict__.pop("control", None)
        if control is not None:
            control.close()
        self._drop_client() if "_client" in self.__dict__ else None
        listener = self.__dict__.pop("_listener", None)
        if listener is not None:
            listener.close()
        super().close()


def run_sil(settings: SilSettings, mode: int = Mode.TROT, settle_s: float = 0.5, duration_s: float = 5.0,
            declare_damage: bool = True) -> SoftwareInTheLoop:
    """Arm, stand `settle_s`, run `mode` for `duration_s`; returns the (closed) loop with its records."""
    with SoftwareInTheLoop(settings) as sil:
        if declare_damage:
            sil.declare_damage()
        sil.link.arm()
        sil.link.set_mode(Mode.STAND)
        sil.run(settle_s)
        sil.link.set_mode(mode)
        sil.run(duration_s)
        sil.final_pose = sil.pose()
    return sil


__all__ = ["SoftwareInTheLoop", "SilServer", "SilSettings", "FirmwareProcess", "BusServer", "firmware_path", "run_sil",
           "frame_head", "split_frames", "process_backend", "BUS_MIN_TIMEOUT_US"]
