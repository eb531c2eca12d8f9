#!/usr/bin/env python3
"""Throughput of the studies: `ciqr design`, `recover`, `evaluate` and
`train`, each the real command in a fresh process (worker start-up counted),
on 1 and on 2 workers where the command has workers.

Every closed World appends its simulated seconds to $CIQR_SIM_TALLY (in
every worker), so each run reports how many episodes (worlds) it ran and how
much physics, beside its wall time and its CPU time (the command's and its
workers', which a loaded machine disturbs far less than the wall clock):

  episodes/s/core   episodes / wall s / workers
  sim s per cpu s   simulated seconds / CPU seconds (the loop's real-time factor)
  efficiency        wall(1 worker) / (workers * wall(n workers)), and the same from CPU time

and (`reuse`) what keeping worlds between episodes saves: the CPU time per
episode of a run of episodes in one process, in kept worlds and in new ones.

    .venv/bin/python tools/bench_studies.py                       # small sizes (a few minutes)
    .venv/bin/python tools/bench_studies.py --only design --paper  # the paper's design: 20 x 10, 20 s trials
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TALLY_ENV = "CIQR_SIM_TALLY"  # ciqr_sim.world.TALLY_ENV


def ciqr_command() -> list[str]:
    script = Path(sys.executable).with_name("ciqr")
    if script.is_file():
        return [str(script)]
    return [sys.executable, "-c", "from ciqr_host.cli import main; main()"]


def run(name: str, args: list[str], workers: int, tmp: Path) -> dict:
    """One command; wall, CPU (children), episodes and simulated seconds."""
    tally = tmp / f"{name}-w{workers}.tally"
    out = tmp / f"{name}-w{workers}"
    env = dict(os.environ, **{TALLY_ENV: str(tally), "CIQR_QUIET": "1"})
    command = [*ciqr_command(), *args, "--out", str(out)]
    if workers:
        command += ["--workers", str(workers)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    lines = tally.read_text().split() if tally.exists() else []
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"name": name, "workers": max(1, workers), "wall_s": wall, "cpu_s": cpu, "episodes": len(lines),
            "sim_s": sum(float(v) for v in lines), "out": str(out)}


#: The episodes of the world-reuse figure: one process runs them one after
#: another, as a study's worker does (prints CPU s per episode, their results' digest).
_REUSE_SCRIPT = """
import hashlib, sys, time
from ciqr_sim.episode import EpisodeSettings, run_episode
n, duration = int(sys.argv[1]), float(sys.argv[2])
run_episode(EpisodeSettings(damage="A", duration_s=0.2, settle_s=0.2, heading_timeout_s=0.3))  # imports, caches
digest, cpu0 = hashlib.sha256(), time.process_time()
for seed in range(n):
    r = run_episode(EpisodeSettings(damage="A", mode="trot", duration_s=duration, seed=seed))
    digest.update(r.trajectory().tobytes())
print((time.process_time() - cpu0) / n, digest.hexdigest())
"""


def run_reuse(episodes: int, duration_s: float, rounds: int) -> dict:
    """CPU seconds per episode of `episodes` episodes in one process, with the
    worlds kept between them (the default) and with a new World each time
    ($CIQR_KEEP_WORLDS=0); the best of `rounds` alternating rounds each."""
    best = {}
    for _ in range(rounds):
        for keep in ("2", "0"):
            env = dict(os.environ, CIQR_KEEP_WORLDS=keep, CIQR_QUIET="1")
            done = subprocess.run([sys.executable, "-c", _REUSE_SCRIPT, str(episodes), str(duration_s)],
                                  capture_output=True, text=True, env=env)
            if done.returncode != 0:
                raise SystemExit(f"the world-reuse episodes failed: {done.stderr.strip()[-500:]}")
            cpu, digest = done.stdout.split()
            cpu = float(cpu)
            if keep not in best or cpu < best[keep][0]:
                best[keep] = (cpu, digest)
    return {"kept_cpu_per_episode_s": best["2"][0], "new_cpu_per_episode_s": best["0"][0],
            "same": best["2"][1] == best["0"][1], "episodes": episodes, "duration_s": duration_s}


def same_outputs(a: dict, b: dict, names: tuple[str, ...]) -> bool:
    return all((Path(a["out"]) / n).read_bytes() == (Path(b["out"]) / n).read_bytes() for n in names)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="design,recover,evaluate,train,reuse",
                        help="comma list of studies (reuse: episodes in kept worlds against new ones)")
    parser.add_argument("--paper", action="store_true",
                        help="design at the paper's size: 20 iterations, swarm 10, 20 s trials")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    args = parser.parse_args()
    design = ["design", "--iterations", "20", "--swarm", "10", "--duration-s", "20"] if args.paper else \
        ["design", "--iterations", "4", "--swarm", "10", "--duration-s", "5"]  # the paper's swarm, short trials
    studies = {
        "design": (design, True, ("design.json", "iterations.csv")),
        "recover": (["recover", "--method", "slmic", "--case", "A", "--quiet"], False, ("result.json",)),
        "evaluate": (["evaluate", "--quick", "--study", "sect411", "--quiet"], True, ("results.json",)),
        "train": (["train", "--case", "A", "--episodes", "4", "--episode-s", "20"], True, ("qtable.json",)),
    }
    wanted = [s.strip() for s in args.only.split(",") if s.strip()]
    print(f"studies on {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the start")
    print(f"  {'study':<9} {'workers':>7} {'wall s':>8} {'cpu s':>8} {'episodes':>8} {'sim s':>8} "
          f"{'ep/s/core':>9} {'sim s/cpu s':>11}")
    results = []
    with tempfile.TemporaryDirectory(prefix="ciqr_bench_studies_") as tmp:
        for name in wanted:
            if name == "reuse":
                r = run_reuse(episodes=12, duration_s=5.0, rounds=3)
                gain = 1.0 - r["kept_cpu_per_episode_s"] / r["new_cpu_per_episode_s"]
                print(f"  reuse: {r['episodes']} episodes of {r['duration_s']:g} s (case A, trot) in one process: "
                      f"{1000 * r['kept_cpu_per_episode_s']:.0f} ms CPU each in kept worlds, "
                      f"{1000 * r['new_cpu_per_episode_s']:.0f} ms in new ones ({gain:+.1%} saved); "
                      f"same trajectories: {'yes' if r['same'] else 'NO'}")
                results.append({"name": "reuse", **r})
                continue
            command, parallel, outputs = studies[name]
            counts = args.workers if parallel else [0]
            runs = [run(name, command, w, Path(tmp)) for w in counts]
            for r in runs:
                print(f"  {name:<9} {r['workers']:>7} {r['wall_s']:>8.1f} {r['cpu_s']:>8.1f} {r['episodes']:>8} "
                      f"{r['sim_s']:>8.0f} {r['episodes'] / r['wall_s'] / r['workers']:>9.3f} "
                      f"{r['sim_s'] / r['cpu_s']:>11.1f}")
            for r in runs[1:]:
                first = runs[0]
                eff_wall = first["wall_s"] * first["workers"] / (r["wall_s"] * r["workers"])
                eff_cpu = first["cpu_s"] / r["cpu_s"]
                same = same_outputs(first, r, outputs)
                print(f"  {name}: {r['workers']} workers: parallel efficiency {eff_wall:.0%} (wall), "
                      f"CPU {eff_cpu:.0%} of the 1-worker run's; same {', '.join(outputs)}: {'yes' if same else 'NO'}")
                r["efficiency_wall"], r["cpu_ratio"], r["same"] = eff_wall, eff_cpu, same
            results += runs
    print(f"  load average {os.getloadavg()[0]:.2f} at the end")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0 if all(r.get("same", True) for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
