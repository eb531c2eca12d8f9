"""A simulated robot's servo bus on a pseudo-terminal, physics in real time.

Anything that talks to a serial port (ROBOTIS's DynamixelSDK, Dynamixel
Wizard, the firmware's POSIX port) opens `PtyServoBus.path` and finds the
robot's XL-320s there. Bus time is wall time since the start; the world is
stepped to keep up with it, and status bytes are written when the bus model
says they arrive (after each servo's Return Delay Time).

The master's baud rate is read from the pty's termios (what the client set);
servos whose Baud Rate register differs hear noise and stay silent, as on a
real bus.
"""

from __future__ import annotations

import os
import select
import termios
import time
import tty

from ._background import BackgroundLoop
from .world import World

#: Give up catching up when the physics falls this far behind the wall clock.
MAX_LAG_S = 0.25

_SPEEDS = {getattr(termios, f"B{b}"): b for b in (
    9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
    1000000, 1152000, 1500000, 2000000, 2500000, 3000000, 3500000, 4000000)
    if hasattr(termios, f"B{b}")}


class PtyServoBus:
    """Serves `world.bus` on a new pseudo-terminal."""

    def __init__(self, world: World) -> None:
        self.world = world
        self._master_fd, self._slave_fd = os.openpty()
        # A client that stops reading must not stall the physics: replies that
        # do not fit in the pty's buffer are dropped, like bytes on a bus
        # nobody listens to.
        os.set_blocking(self._master_fd, False)
        # Raw mode before any client opens it: no echo, no CR/LF translation.
        tty.setraw(self._slave_fd)
        attrs = termios.tcgetattr(self._slave_fd)
        attrs[4] = attrs[5] = termios.B1000000  # a default until a client sets its own
        termios.tcsetattr(self._slave_fd, termios.TCSANOW, attrs)
        #: The path to open (e.g. /dev/pts/7).
        self.path = os.ttyname(self._slave_fd)
        self._background = BackgroundLoop("ciqr-pty-bus")
        self._stop = self._background.stopping
        self.steps_skipped = 0
        self.bytes_dropped = 0

    def master_baud_bps(self) -> int | None:
        """The baud rate the client configured on the pty, if it is a known one."""
        try:
            return _SPEEDS.get(termios.tcgetattr(self._slave_fd)[5])
        except termios.error:
            return None

    def serve(self, duration_s: float | None = None) -> None:
        """Run the bus and the physics until stop() (or for `duration_s`)."""
        world, bus = self.world, self.world.bus
        dt = world.settings.sim_time_step_s
        start = time.monotonic()
        sim_offset_s = world.time_s  # bus time = wall time since start + this
        while not self._stop.is_set():
            now = time.monotonic() - start + sim_offset_s
            if duration_s is not None and now - sim_offset_s >= duration_s:
                return
            # Step the physics up to the wall clock (dropping time if far behind).
            if now - world.time_s > MAX_LAG_S:
                skipped = int((now - world.time_s) / dt)
                self.steps_skipped += skipped
                sim_offset_s -= skipped * dt
                now -= skipped * dt
            while world.time_s + dt <= now:
                world.step()
            out = bus.read(now)
            if out:
                try:
                    os.write(self._master_fd, out)
                except BlockingIOError:
                    self.bytes_dropped += len(out)
            wake = world.time_s + dt
            reply = bus.next_reply_time_s()
            if reply is not None:
                wake = min(wake, reply)
            timeout = max(0.0, wake - (time.monotonic() - start + sim_offset_s))
            readable, _, _ = select.select([self._master_fd], [], [], timeout)
            if readable:
                try:
                    data = os.read(self._master_fd, 4096)
                except BlockingIOError:
                    continue
                baud = self.master_baud_bps()
                if baud is not None:
                    bus.settings.baud_rate_bps = baud
                bus.write(data, time.monotonic() - start + sim_offset_s)

    def start(self) -> None:
        """Serve in a background thread (for in-process use)."""
        self._background.start(self.serve)

    def stop(self) -> None:
        """Stop serving (joins the background thread if there is one)."""
        self._background.stop()

    def close(self) -> None:
        """Stop and release the pseudo-terminal."""
        self.stop()
        for fd in (self._master_fd, self._slave_fd):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> "PtyServoBus":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
