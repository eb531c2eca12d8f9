"""Locating and loading libciqr_core.so (the firmware core built for the host).

`make core` builds it into build/host/. Set CIQR_CORE_LIB to use another build
(for example one with sanitizers, or a developer's own build folder).
"""

from __future__ import annotations

import ctypes
import os
from functools import lru_cache
from pathlib import Path

from ..errors import CiqrError

REPO_ROOT = Path(__file__).resolve().parents[3]
CORE_ENV = "CIQR_CORE_LIB"


def built_library_path(env_var: str, file_name: str) -> Path:
    """Where a library `make core` builds is expected: $env_var, else build/host/."""
    override = os.environ.get(env_var)
    return Path(override) if override else REPO_ROOT / "build" / "host" / file_name


def load_built_library(path: Path, what: str, env_var: str) -> ctypes.CDLL:
    """Load a library `make core` builds, or fail with one line saying why."""
    if not path.is_file():
        raise CiqrError(f"{what} not found at {path}: run `make core` (or set {env_var})")
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        raise CiqrError(f"{what} at {path} does not load: {exc}") from None


def core_library_path() -> Path:
    """Where the core library is expected: $CIQR_CORE_LIB, else build/host/."""
    return built_library_path(CORE_ENV, "libciqr_core.so")


@lru_cache(maxsize=None)
def load_core() -> ctypes.CDLL:
    """Load the core library once per process; a clear error if it is not built."""
    return load_built_library(core_library_path(), "firmware core library", CORE_ENV)
