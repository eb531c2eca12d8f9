"""Runs a board image in QEMU with its USARTs on UNIX sockets.

The netduinoplus2 machine (STM32F405) connects its first -serial to USART1
and its second to USART2; the image's board file makes USART1 the host link
and USART2 the servo bus. Each is a socket chardev in server mode with
wait=on, so QEMU does not start the CPU before both are connected: nothing
the firmware prints is lost, and every run starts the same way.

QemuBoard is a context manager; leaving it always kills QEMU. Every read has
a timeout, so a test that waits for output that never comes fails in
bounded time instead of hanging.

Run by hand: python tests/qemu/qemu_board.py [ELF]  (prints the boot line
and the answer to 'i').
"""

from __future__ import annotations

import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from qemu_common import QEMU, REPO, QemuError, stop_qemu  # noqa: E402

DEFAULT_ELF = REPO / ".pio" / "build" / "netduinoplus2_selftest_offline" / "firmware.elf"  # the HAL self-test


def dxl_crc16(data: bytes) -> int:
    """Dynamixel Protocol 2.0 CRC-16 (poly 0x8005, init 0, no reflection)."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def dxl_packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A Protocol 2.0 packet (no byte stuffing needed for the short packets used here)."""
    body = bytes([0xFF, 0xFF, 0xFD, 0x00, servo_id]) + (len(params) + 3).to_bytes(2, "little")
    body += bytes([instruction]) + params
    return body + dxl_crc16(body).to_bytes(2, "little")


class QemuBoard:
    """One QEMU run of a board image, with the link and bus USARTs as sockets."""

    def __init__(self, elf: Path | str = DEFAULT_ELF, machine: str = "netduinoplus2",
                 start_timeout_s: float = 10.0, log: bool = True, link_usart: int = 1):
        """@p link_usart: 1 if the image's host link is USART1 (netduinoplus2
        board file), 2 if it is USART2 (the Nucleo-F446RE board file, whose
        servo bus is then USART1)."""
        self.elf = Path(elf)
        self.link_usart = link_usart
        self.machine = machine
        self.start_timeout_s = start_timeout_s
        self.log = log
        self.workdir = Path(tempfile.mkdtemp(prefix="ciqr-qemu-"))  # short path: AF_UNIX limit
        self.proc: subprocess.Popen | None = None
        self.link: socket.socket | None = None
        self.bus: socket.socket | None = None
        self._link_buf = b""
        self._bus_buf = b""

    # ---- life cycle ---------------------------------------------------------------

    def start(self) -> "QemuBoard":
        if shutil.which(QEMU) is None:
            raise QemuError(f"{QEMU} not found")
        if not self.elf.is_file():
            raise QemuError(f"no image {self.elf}")
        link_path = self.workdir / "link.sock"
        bus_path = self.workdir / "bus.sock"
        serials = ["link", "bus"] if self.link_usart == 1 else ["bus", "link"]
        paths = {"link": link_path, "bus": bus_path}
        cmd = [QEMU, "-M", self.machine, "-nographic", "-monitor", "none", "-kernel", str(self.elf)]
        for name in serials:  # the first -serial is USART1, the second USART2
            cmd += ["-chardev", f"socket,id={name},path={paths[name]},server=on,wait=on", "-serial", f"chardev:{name}"]
        if self.log:
            cmd += ["-D", str(self.workdir / "qemu.log"), "-d", "guest_errors"]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT)
        try:
            # QEMU opens the chardevs in order and blocks on each until it has a client.
            socks = {name: self._connect(paths[name]) for name in serials}
            self.link, self.bus = socks["link"], socks["bus"]
        except BaseException:
            self.close()
            raise
        return self

    def _connect(self, path: Path) -> socket.socket:
        deadline = time.monotonic() + self.start_timeout_s
        while True:
            if self.proc is not None and self.proc.poll() is not None:
                out = self.proc.stdout.read().decode(errors="replace") if self.proc.stdout else ""
                raise QemuError(f"QEMU exited with {self.proc.returncode}: {out.strip()}")
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                sock.connect(str(path))
                return sock
            except OSError:
                sock.close()
                if time.monotonic() > deadline:
                    raise QemuError(f"QEMU did not open {path} within {self.start_timeout_s} s") from None
                time.sleep(0.02)

    def close(self) -> None:
        """Kill QEMU (always) and close the sockets."""
        for sock in (self.link, self.bus):
            if sock is not None:
                sock.close()
        self.link = self.bus = None
        stop_qemu(self.proc)
        self.proc = None
        shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> "QemuBoard":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- link ------------------------------------------------------------------------

    def send(self, data: bytes) -> None:
        assert self.link is not None
        self.link.sendall(data)

    @staticmethod
    def _recv_into(sock: socket.socket, timeout_s: float) -> bytes:
        sock.settimeout(max(timeout_s, 0.001))
        try:
            data = sock.recv(4096)
        except (socket.timeout, BlockingIOError):
            return b""
        if not data:
            raise QemuError("QEMU closed the socket")
        return data

    def read_line(self, timeout_s: float = 3.0) -> str:
        """The next line from the link (without its newline); QemuError on timeout."""
        assert self.link is not None
        deadline = time.monotonic() + timeout_s
        while b"\n" not in self._link_buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise QemuError(f"no line from the link within {timeout_s} s (have {self._link_buf!r})")
            self._link_buf += self._recv_into(self.link, left)
        line, self._link_buf = self._link_buf.split(b"\n", 1)
        return line.decode(errors="replace")

    def expect(self, pattern: str, timeout_s: float = 3.0) -> re.Match:
        """Read lines until one matches @p pattern (re.search); QemuError on timeout."""
        deadline = time.monotonic() + timeout_s
        seen = []
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise QemuError(f"no line matching {pattern!r} within {timeout_s} s; got {seen!r}")
            try:
                line = self.read_line(left)
            except QemuError:
                raise QemuError(f"no line matching {pattern!r} within {timeout_s} s; got {seen!r}") from None
            match = re.search(pattern, line)
            if match:
                return match
            seen.append(line)

    def command(self, cmd: bytes, pattern: str, timeout_s: float = 3.0) -> re.Match:
        """Send a one-byte self-test command and wait for its answer."""
        self.send(cmd)
        return self.expect(pattern, timeout_s)

    def read_raw(self, n: int, timeout_s: float = 2.0) -> bytes:
        """Exactly @p n bytes from the link (or fewer at the timeout)."""
        assert self.link is not None
        deadline = time.monotonic() + timeout_s
        while len(self._link_buf) < n and time.monotonic() < deadline:
            self._link_buf += self._recv_into(self.link, deadline - time.monotonic())
        data, self._link_buf = self._link_buf[:n], self._link_buf[n:]
        return data

    # ---- bus ---------------------------------------------------------------------------

    def bus_read(self, n: int, timeout_s: float = 2.0) -> bytes:
        """Up to @p n bytes the image transmitted on the servo bus."""
        assert self.bus is not None
        deadline = time.monotonic() + timeout_s
        while len(self._bus_buf) < n and time.monotonic() < deadline:
            self._bus_buf += self._recv_into(self.bus, deadline - time.monotonic())
        data, self._bus_buf = self._bus_buf[:n], self._bus_buf[n:]
        return data

    def bus_write(self, data: bytes) -> None:
        """Bytes "from a servo" to the image's bus receiver."""
        assert self.bus is not None
        self.bus.sendall(data)

    def guest_errors(self) -> str:
        path = self.workdir / "qemu.log"
        return path.read_text(errors="replace") if path.is_file() else ""


def parse_fields(line: str) -> dict[str, str]:
    """key=value fields of a self-test line."""
    return dict(re.findall(r"(\w+)=(\S+)", line))


def main(argv: list[str]) -> int:
    elf = Path(argv[1]) if len(argv) > 1 else DEFAULT_ELF
    with QemuBoard(elf) as board:
        print(board.expect(r"^boot ").string)
        print(board.command(b"i", r"^info ").string)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
