#!/usr/bin/env python3
"""Instructions per call of the firmware's hot paths on the boards' cores,
counted by QEMU with -icount (one instruction = one nanosecond of virtual
time; SysTick counts at the machine's clock), and the Cortex-M3 figures
against the OpenCM9.04's 72 MHz budget.

- ahrs_update: one IMU sample through the fusion, on the Cortex-M3 with soft
  float (the OpenCM9.04's flags; QEMU netduino2), the Cortex-M4F (the
  Nucleo's; netduinoplus2) and the Cortex-M7 (the OpenCR's; mps2-an500);
- ctrl_tick: one control tick of the whole application trotting twelve
  emulated XL-320s (gait, IK limits, slew, sync write, sync read, fault
  detection, telemetry when due), Cortex-M3 soft float (QEMU mps2-an385),
  the servo emulator's own instructions taken out.

QEMU counts instructions, not cycles: a Cortex-M3 at 72 MHz with 2 flash
wait states (prefetch on) runs about 1.2-1.5 cycles an instruction, so the
budget is shown for 1 and 2 cycles an instruction. Deterministic; not a
timing test, so it may run while the machine is busy.

Usage: python tools/bench_cores.py [--baseline-tree DIR]
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "qemu"))

from qemu_core import TARGETS, TICK_TARGET, build, build_tick_bench, instructions_per_call, run  # noqa: E402

M3_HZ = 72_000_000
IMU_RATE_HZ = 100    # one sample every 10 ms (ahrs_default_settings.sample_period_s)


def main() -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-tree", default=None,
                        help="another checkout (make bench: main at 2557cba) whose tick is measured beside")
    parser.add_argument("--json", default=None, help="also write the tick figures here (tools/bench_bus.py reads them)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="ciqr-bench-cores-") as tmp:
        ahrs = {}
        for target in ("m3", "m4f", "m7"):
            lines = run(target, build(target, Path(tmp) / target), icount=True)
            ahrs[target] = instructions_per_call(lines, target)["ahrs_update"]
        tick_lines = run(TICK_TARGET, build_tick_bench(Path(tmp) / "tick"), icount=True, timeout_s=300)
        if "ok trotting" not in tick_lines:
            print(f"bench_cores: the tick bench did not trot: {tick_lines}", file=sys.stderr)
            return 1
        tick = instructions_per_call(tick_lines, TICK_TARGET)
        base_tick = None
        if args.baseline_tree is not None:
            lines = run(TICK_TARGET, build_tick_bench(Path(tmp) / "tick-base", Path(args.baseline_tree)), icount=True,
                        timeout_s=300)
            base_tick = instructions_per_call(lines, TICK_TARGET) if "ok trotting" in lines else None
    print(f"{'call':<24} {'core':<28} {'instructions':>12}")
    names = {"m3": "Cortex-M3, soft float", "m4f": "Cortex-M4F", "m7": "Cortex-M7 (FPv5-SP)"}
    for target, n in ahrs.items():
        print(f"{'ahrs_update':<24} {names[target]:<28} {n:>12.0f}")
    base = (lambda k: f"   (baseline {base_tick[k]:.0f})") if base_tick else (lambda k: "")
    print(f"{'ctrl tick (mean of 50)':<24} {names['m3']:<28} {tick['ctrl_tick']:>12.0f}{base('ctrl_tick')}")
    print(f"{'ctrl tick (longest)':<24} {names['m3']:<28} {tick['ctrl_tick_max']:>12.0f}{base('ctrl_tick_max')}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"m3_ctrl_tick": tick["ctrl_tick"], "m3_ctrl_tick_max": tick["ctrl_tick_max"]}))
    # The tree's ctrl.rate_hz default, as the tick bench prints it ("ctrl_rate_hz N").
    rate_hz = next((int(line.split()[1]) for line in tick_lines if line.startswith("ctrl_rate_hz ")), 50)
    period_cycles = M3_HZ / rate_hz
    load = (tick["ctrl_tick"] + ahrs["m3"] * IMU_RATE_HZ / rate_hz) / period_cycles
    print(f"OpenCM9.04 budget at ctrl.rate_hz {rate_hz}: {period_cycles:.0f} cycles a {1000 / rate_hz:.1f} ms tick "
          f"at 72 MHz; tick + {IMU_RATE_HZ / rate_hz:g} AHRS updates use {100 * load:.1f} % at 1 cycle an "
          f"instruction, {200 * load:.1f} % at 2")
    return 0


if __name__ == "__main__":
    sys.exit(main())
