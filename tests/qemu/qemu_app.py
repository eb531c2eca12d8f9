"""Runs the application image (ctrl) in QEMU with its host link on a TCP port.

The netduinoplus2 board file makes USART1 (QEMU's first -serial) the host
link and USART2 (the second) the servo bus. Here:

- the link is a TCP socket chardev in server mode that does not wait for a
  client (wait=off): the firmware runs from the start, and each `ciqr -p
  socket://127.0.0.1:PORT ...` command connects, talks and goes away like a
  host on a serial port. QEMU's USART receiver takes one byte at a time and
  the chardev holds the rest back (no host byte is lost); what the firmware
  sends while no host is connected is dropped, as on an unplugged UART;
- or the link is a UNIX socket QEMU connects to as a client (sim/hil.py's
  bridge, which then serves the host on TCP itself);
- the servo bus is either nothing (`-serial null`: every servo silent, as on
  a board with the bus unplugged) or a UNIX socket QEMU connects to as a
  client (sim/hil.py's servo-bus server), connected before the CPU starts;
- the HMP monitor is a UNIX socket: system_reset() resets the machine as the
  reset pin would (RAM, and so the .noinit store emulation, is kept).

QemuApp is a context manager; leaving it always kills QEMU.

Run by hand: python tests/qemu/qemu_app.py [ELF]  (prints the URL, then
keeps QEMU running until Ctrl-C: try `ciqr -p URL info`).
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from qemu_common import QEMU, REPO, QemuError, build_image, stop_qemu  # noqa: E402

DEFAULT_ELF = REPO / ".pio" / "build" / "netduinoplus2_offline" / "firmware.elf"
__all__ = ["QemuApp", "QemuError", "build_image", "ciqr_command", "free_tcp_port"]


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class QemuApp:
    """One QEMU run of the application image; the link is `self.url`."""

    def __init__(self, elf: Path | str = DEFAULT_ELF, *, bus_socket: Path | str | None = None,
                 link_socket: Path | str | None = None,
                 machine: str = "netduinoplus2", start_timeout_s: float = 10.0, log: bool = True,
                 extra_args: tuple[str, ...] = ()):
        self.elf = Path(elf)
        self.bus_socket = Path(bus_socket) if bus_socket is not None else None
        self.link_socket = Path(link_socket) if link_socket is not None else None
        self.machine = machine
        self.start_timeout_s = start_timeout_s
        self.log = log
        self.extra_args = tuple(extra_args)
        self.workdir = Path(tempfile.mkdtemp(prefix="ciqr-qapp-"))  # short path: AF_UNIX limit
        self.monitor_path = self.workdir / "mon.sock"
        self.proc: subprocess.Popen | None = None
        self.port = 0
        self.started_s = 0.0

    @property
    def url(self) -> str:
        return f"socket://127.0.0.1:{self.port}"

    # ---- life cycle ---------------------------------------------------------------

    def start(self) -> "QemuApp":
        if shutil.which(QEMU) is None:
            raise QemuError(f"{QEMU} not found")
        if not self.elf.is_file():
            raise QemuError(f"no image {self.elf}")
        last = None
        for _ in range(3):  # the free port may be taken between the probe and QEMU's bind
            self.port = free_tcp_port()
            try:
                self._launch()
                return self
            except QemuError as e:
                last = e
                self._kill()
        raise last  # type: ignore[misc]

    def _launch(self) -> None:
        cmd = [QEMU, "-M", self.machine, "-nographic", "-kernel", str(self.elf),
               "-monitor", f"unix:{self.monitor_path},server=on,wait=off"]
        if self.link_socket is not None:
            cmd += ["-chardev", f"socket,id=link,path={self.link_socket},server=off"]
        else:
            cmd += ["-chardev", f"socket,id=link,host=127.0.0.1,port={self.port},server=on,wait=off,nodelay=on"]
        cmd += ["-serial", "chardev:link"]
        if self.bus_socket is not None:
            cmd += ["-chardev", f"socket,id=bus,path={self.bus_socket},server=off", "-serial", "chardev:bus"]
        else:
            cmd += ["-serial", "null"]
        if self.log:
            cmd += ["-D", str(self.workdir / "qemu.log"), "-d", "guest_errors"]
        cmd += list(self.extra_args)
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT)
        self.started_s = time.monotonic()
        if self.link_socket is not None:
            return  # QEMU connected to the caller's sockets (or exits if it could not)
        deadline = self.started_s + self.start_timeout_s
        while True:  # the link port listens once QEMU has set its machine up
            if self.proc.poll() is not None:
                out = self.proc.stdout.read().decode(errors="replace") if self.proc.stdout else ""
                raise QemuError(f"QEMU exited with {self.proc.returncode}: {out.strip()}")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    return
            except OSError:
                if time.monotonic() > deadline:
                    raise QemuError(f"QEMU's link port {self.port} did not open within "
                                    f"{self.start_timeout_s} s") from None
                time.sleep(0.02)

    def _kill(self) -> None:
        stop_qemu(self.proc)
        self.proc = None

    def close(self) -> None:
        """Kill QEMU (always)."""
        self._kill()
        shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> "QemuApp":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- machine ---------------------------------------------------------------------

    def monitor(self, command: str, timeout_s: float = 3.0) -> str:
        """One HMP monitor command; returns what the monitor printed."""
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(timeout_s)
            s.connect(str(self.monitor_path))
            out = b""
            deadline = time.monotonic() + timeout_s
            while b"(qemu)" not in out and time.monotonic() < deadline:  # the banner and first prompt
                out += s.recv(4096)
            s.sendall(command.encode() + b"\n")
            out = b""
            while out.count(b"(qemu)") < 1 and time.monotonic() < deadline:
                try:
                    chunk = s.recv(4096)
                except socket.timeout:
                    break
                if not chunk:
                    break
                out += chunk
            return out.decode(errors="replace")

    def system_reset(self) -> None:
        """Reset the machine (CPU and devices; RAM keeps its contents)."""
        self.monitor("system_reset")

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def guest_errors(self) -> str:
        path = self.workdir / "qemu.log"
        return path.read_text(errors="replace") if path.is_file() else ""


def ciqr_command() -> list[str]:
    """The host CLI of this Python (the venv's `ciqr` script, or the module)."""
    script = Path(sys.executable).parent / "ciqr"
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from ciqr_host.cli import main; sys.exit(main())"]


def main(argv: list[str]) -> int:
    elf = Path(argv[1]) if len(argv) > 1 else DEFAULT_ELF
    with QemuApp(elf) as app:
        print(app.url, flush=True)
        try:
            while app.running():
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
