"""A serve loop on a daemon thread, stopped by an event: each real-time
server (the pty bus, the HIL bridge, the sim:// port) runs one."""

from __future__ import annotations

import threading
from typing import Callable


class BackgroundLoop:
    """The thread of one serve loop and the event it stops on (the loop polls
    `stopping`)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.stopping = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, target: Callable[[], None]) -> None:
        """Run `target` on a new daemon thread (after a stop, afresh)."""
        self.stopping.clear()
        self._thread = threading.Thread(target=target, name=self.name, daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Ask the loop to stop and wait for its thread (if one was started)."""
        self.stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
            self._thread = None
