#!/usr/bin/env python3
"""`make bench`: instructions per hot call of the firmware core and per
control tick, each beside the same figure of a baseline commit built in the
same run, and the Cortex-M4F sizes of each module.

The bench program (bench/bench_core.c) runs each hot call REPEAT times inside
its own function bench_<name>(); callgrind counts the instructions executed
inside that function only (--toggle-collect), which is repeatable for the
same binary and input whatever else the machine is doing.

The control tick is the QEMU tick bench (tests/qemu/core_check/tick_bench.c)
built for the host: the whole application trotting twelve XL-320s of the
simulator's native bank, every task due in the tick's period counted
(callgrind, inclusive cost of bench_measured_poll) less the emulator's own
instructions (xlb_port_bus_fn, inclusive), divided by the ticks. It runs at
each tree's own ctrl.rate_hz default, three ways: with the firmware's default
telemetry (telem.rate_hz 10: the figure issue 13 calls the tick "without
telemetry"), with telemetry off, and with telemetry at the control rate (a
frame every tick, the longest tick). Both trees are compiled by the same
command, so the figures compare the code alone.

The baseline (--baseline, default main at 2557cba, before issue 13) is
exported with `git archive` into the build folder (no worktree is added to
the repository) and built there, with its POSIX firmware
(BUILD/baseline/bench/ciqr_fw_posix) for tools/bench_link.py.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TICK_SOURCES = ("tests/qemu/core_check/tick_bench.c", "tests/qemu/core_check/core_check_host.c")
# The tick bench's telemetry (tests/qemu/core_check/tick_bench.c, argument "telemetry HOW") and the row of each.
TICK_ROWS = {"default": "ctrl_tick (default telemetry, 10 Hz)", "off": "ctrl_tick (telemetry off)",
             "tick": "ctrl_tick (+ telemetry every tick)"}


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, check=True, text=True, capture_output=True, **kw)


def build_bench(tree: Path, out: Path, *extra_targets: str) -> Path:
    generator = ["-G", "Ninja"] if shutil.which("ninja") else []
    run(["cmake", "-S", str(tree), "-B", str(out), *generator, "-DCMAKE_BUILD_TYPE=Release",
         "-DCIQR_TESTS=OFF", "-DCIQR_BENCH=ON"])
    run(["cmake", "--build", str(out), "--target", "ciqr_bench", *extra_targets])
    return out / "ciqr_bench"


def tick_bench_hal_flags(tree: Path) -> list[str]:
    """The tick bench's hal.h variant for @p tree: before the damage library (main at 2557cba) the store
    location was given as store_settings_t (tests/qemu/core_check/tick_bench.c)."""
    hal = (tree / "firmware" / "lib" / "hal" / "include" / "hal.h").read_text()
    return ["-DTICK_BENCH_STORE_SETTINGS=1"] if "store_settings_t *settings);" in hal else []


def build_tick(tree: Path, out: Path) -> Path:
    """The tick bench of this tree (TICK_SOURCES) over the firmware and XL-320 bank of @p tree."""
    lib = tree / "firmware" / "lib"
    modules = sorted(p.parent.name for p in lib.glob("*/include"))
    sources = [REPO / s for s in TICK_SOURCES] + [tree / "sim" / "native" / "xl320_bank.c"]
    sources += sorted(p for m in modules for p in (lib / m / "src").glob("*.c"))
    includes = [f"-I{lib / m / 'include'}" for m in modules] + [f"-I{tree / 'sim' / 'native'}"]
    out.mkdir(parents=True, exist_ok=True)
    binary = out / "ciqr_bench_tick"
    run(["cc", "-std=gnu11", "-O3", "-DNDEBUG", "-ffp-contract=off", "-DTICK_BENCH_HOST=1", *tick_bench_hal_flags(tree),
         *includes, "-o", str(binary), *map(str, sources), "-lm"])
    return binary


def instructions(binary: Path, name: str) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out_file = Path(tmp) / "callgrind.out"
        run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}",
             f"--toggle-collect=bench_{name}", "--collect-atstart=no", str(binary), name])
        match = re.search(r"^summary:\s+(\d+)", out_file.read_text(), re.MULTILINE)
        if not match:
            match = re.search(r"^totals:\s+(\d+)", out_file.read_text(), re.MULTILINE)
        return int(match.group(1))


def inclusive(annotated: str, function: str) -> int:
    match = re.search(r"^\s*([\d,]+)\s+(?:\([^)]*\)\s+)?\S*:" + re.escape(function) + r"\b", annotated, re.MULTILINE)
    return int(match.group(1).replace(",", "")) if match else 0


def tick_instructions(binary: Path, telemetry: str) -> tuple[float, int]:
    """Instructions of the firmware per control tick (the emulator's taken out), and the tree's control rate
    (0 when its tick bench does not say: a tree before the rate line)."""
    args = [] if telemetry == "default" else ["telemetry", telemetry]
    with tempfile.TemporaryDirectory() as tmp:
        out_file = Path(tmp) / "callgrind.out"
        result = run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out_file}",
                      "--toggle-collect=bench_measured_poll", "--collect-atstart=no", str(binary), *args])
        if "ok trotting" not in result.stdout:
            raise SystemExit(f"bench: the tick bench did not trot: {result.stdout}")
        ticks = int(re.search(r"^counts ctrl_tick \d+ (\d+)$", result.stdout, re.MULTILINE).group(1))
        rate = re.search(r"^ctrl_rate_hz (\d+)$", result.stdout, re.MULTILINE)
        annotated = run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out_file)]).stdout
    total = inclusive(annotated, "bench_measured_poll")
    emulator = inclusive(annotated, "xlb_port_bus_fn")
    return (total - emulator) / ticks, int(rate.group(1)) if rate else 0


def export_tree(rev: str, dest: Path) -> Path:
    """The files of @p rev under @p dest (git archive: the repository is not touched)."""
    stamp = dest / ".rev"
    if stamp.exists() and stamp.read_text() == rev:
        return dest
    shutil.rmtree(dest, ignore_errors=True)
    dest.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    stamp.write_text(rev)
    return dest


def row(name: str, base: float | None, now: float) -> str:
    if base is None or base == 0:
        return f"  {name:<40} {'-':>10} {now:>10.0f}"
    return f"  {name:<40} {base:>10.0f} {now:>10.0f} {100.0 * (now - base) / base:>+8.1f} %"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", default="build", help="build folder (default: build)")
    parser.add_argument("--baseline", default="2557cba", help="commit to compare with (default: 2557cba)")
    parser.add_argument("--no-baseline", action="store_true", help="this tree only")
    args = parser.parse_args()
    build_dir = (REPO / args.build).resolve()

    trees = {"now": REPO}
    if not args.no_baseline:
        trees["base"] = export_tree(args.baseline, build_dir / "baseline" / "src")
    figures: dict[str, dict[str, float]] = {}
    rates: dict[str, int] = {}
    repeat = 1
    names: list[str] = []
    for label, tree in trees.items():
        out = build_dir / ("bench" if label == "now" else "baseline/bench")
        # The baseline's POSIX firmware too, for tools/bench_link.py --baseline-firmware.
        binary = build_bench(tree, out, *(() if label == "now" else ("ciqr_fw_posix",)))
        listing = run([str(binary), "--list"]).stdout.split()
        repeat = int(listing[0])
        if label == "now":
            names = listing[1:]
        figures[label] = {name: instructions(binary, name) / repeat for name in listing[1:]}
        tick = build_tick(tree, out / "tick")
        for how, row_name in TICK_ROWS.items():
            figures[label][row_name], rates[label] = tick_instructions(tick, how)
    base_label = f"main {args.baseline}" if "base" in figures else ""
    print(f"Host instructions per call (valgrind callgrind, x86-64 -O3, mean of {repeat} calls; "
          f"the tick: mean of 50 ticks, emulator excluded):")
    print(f"  {'':<40} {base_label:>10} {'now':>10}")
    for name in [*names, *TICK_ROWS.values()]:
        print(row(name, figures.get("base", {}).get(name), figures["now"][name]))
    print("  the tick at each tree's ctrl.rate_hz default: "
          + ", ".join(f"{'now' if k == 'now' else base_label} {v} Hz" for k, v in rates.items()))
    print("  target: a control tick <= 5000 with the default telemetry (issue 13)")
    print()
    cross = subprocess.run([sys.executable, str(REPO / "tools" / "check_cross.py"),
                            str(build_dir / "cortex-m4")], text=True)
    return cross.returncode


if __name__ == "__main__":
    sys.exit(main())
