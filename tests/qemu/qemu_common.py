"""What the QEMU runners share: the error, killing QEMU, and building the
board images with PlatformIO's offline environments (when it is at hand)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
QEMU = "qemu-system-arm"


class QemuError(RuntimeError):
    """QEMU did not start, or the image did not answer in time."""


def stop_qemu(proc: subprocess.Popen | None) -> None:
    """Kill QEMU if it still runs, reap it and close its output pipe."""
    if proc is None:
        return
    if proc.poll() is None:
        proc.kill()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:  # pragma: no cover (kill is not ignorable)
        pass
    if proc.stdout:
        proc.stdout.close()


def find_pio() -> str | None:
    for candidate in (REPO / "build" / "pio-venv" / "bin" / "pio", REPO / ".venv" / "bin" / "pio"):
        if candidate.is_file():
            return str(candidate)
    return shutil.which("pio")


def build_image(env_name: str, *more_envs: str, override_var: str = "CIQR_QEMU_APP_ELF",
                timeout_s: float = 600.0) -> Path:
    """(Re)builds the offline environment `env_name` (and `more_envs`, in the
    same run) when PlatformIO and arm-none-eabi-gcc are at hand
    (PLATFORMIO_CORE_DIR=build/pio-core) and returns env_name's ELF, which
    may not exist when nothing could build it; $override_var names another."""
    override = os.environ.get(override_var)
    if override:
        return Path(override)
    elf = REPO / ".pio" / "build" / env_name / "firmware.elf"
    pio = find_pio()
    if pio is not None and shutil.which("arm-none-eabi-gcc") is not None:
        env = dict(os.environ, PLATFORMIO_CORE_DIR=str(REPO / "build" / "pio-core"),
                   PLATFORMIO_SETTING_ENABLE_TELEMETRY="No", PLATFORMIO_SETTING_CHECK_PLATFORMIO_INTERVAL="3650")
        python = Path(pio).parent / "python"
        subprocess.run([str(python) if python.exists() else sys.executable, "tools/pio_setup.py"],
                       cwd=REPO, env=env, check=True, capture_output=True, timeout=60)
        envs = [arg for name in (env_name, *more_envs) for arg in ("-e", name)]
        build = subprocess.run([pio, "run", *envs], cwd=REPO, env=env, capture_output=True, text=True,
                               timeout=timeout_s)
        if build.returncode != 0:
            raise QemuError(f"pio run {' '.join(envs)} failed:\n{build.stdout[-3000:]}{build.stderr[-3000:]}")
    return elf


def image_or_skip(env_name: str, *more_envs: str, override_var: str = "CIQR_QEMU_APP_ELF") -> Path:
    """build_image() for a pytest fixture: the test is skipped, with the
    reason, without qemu-system-arm or without an image."""
    import pytest

    if shutil.which(QEMU) is None:
        pytest.skip("qemu-system-arm is not installed (Debian package qemu-system-arm)")
    elf = build_image(env_name, *more_envs, override_var=override_var)
    if not elf.is_file():
        pytest.skip(f"no image {elf} and no PlatformIO to build it (make board)")
    return elf
