#!/usr/bin/env python3
"""Wall time of `ciqr design` (the paper's 20 iterations) on 1 and on 2 worker
processes: parallel efficiency, gait trials (episodes) per second per core,
and whether the two runs wrote the same files (they must).

Each run is the real command in a fresh process, so worker start-up is
counted. The defaults keep the bench to about a minute: the paper's 20
iterations and swarm of 10 (so each iteration splits over the workers as
the paper's does), in short trials. The paper's 20 s trials cost about 4x
more per episode; pass --duration-s 20 to time those.

    .venv/bin/python tools/bench_design.py [--swarm 10] [--duration-s 5] [--workers 1 2]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FILES_THAT_MUST_MATCH = ("design.json", "iterations.csv", "checkpoint.json", "robot.toml")
#: Trials of one design evaluation (crawl on lost3, trot healthy) and of the
#: two references in design.json (normal robot, the paper's design).
TRIALS_PER_PARTICLE = 2
REFERENCE_TRIALS = 4
SETTLE_S = 0.5  # ciqr_host.studies.gait_trial.SETTLE_S: simulated before every trial


def ciqr_command() -> list[str]:
    script = Path(sys.executable).with_name("ciqr")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "from ciqr_host.cli import main; main()"]


def run_design(out: Path, workers: int, args: argparse.Namespace) -> float:
    command = [*ciqr_command(), "design", "--iterations", str(args.iterations), "--swarm", str(args.swarm),
               "--duration-s", str(args.duration_s), "--seed", str(args.seed), "--workers", str(workers),
               "--out", str(out)]
    started = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, text=True)
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=20, help="PSO iterations (paper: 20)")
    parser.add_argument("--swarm", type=int, default=10, help="particles (default 10, the paper's swarm)")
    parser.add_argument("--duration-s", type=float, default=5.0, help="length of each gait trial, s (default 5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts to time")
    args = parser.parse_args()

    trials = (args.iterations + 1) * args.swarm * TRIALS_PER_PARTICLE + REFERENCE_TRIALS
    print(f"ciqr design: {args.iterations} iterations x {args.swarm} particles, {args.duration_s:g} s trials "
          f"(+{SETTLE_S:g} s settling): {trials} trials per run; {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f} at the start")
    walls: dict[int, float] = {}
    with tempfile.TemporaryDirectory(prefix="ciqr_bench_design_") as tmp:
        outs = {}
        for workers in args.workers:
            outs[workers] = Path(tmp) / f"w{workers}"
            walls[workers] = run_design(outs[workers], workers, args)
            rate = trials / walls[workers]
            sim_rate = trials * (args.duration_s + SETTLE_S) / walls[workers]
            print(f"  {workers} worker(s): {walls[workers]:7.1f} s wall, {rate:5.2f} trials/s, "
                  f"{rate / workers:5.2f} trials/s per core, {sim_rate / workers:5.1f} simulated s per wall s "
                  f"per core")
        first = args.workers[0]
        same = all((outs[w] / name).read_bytes() == (outs[first] / name).read_bytes()
                   for w in args.workers for name in FILES_THAT_MUST_MATCH)
    for workers in args.workers[1:]:
        speedup = walls[first] / walls[workers] * first
        print(f"  speed-up on {workers} workers: {speedup:.2f}x, parallel efficiency {speedup / workers:.0%}")
    print(f"  same files on every worker count: {'yes' if same else 'NO'}; "
          f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
