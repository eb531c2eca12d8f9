#!/usr/bin/env python3
"""Simulation speed: real-time factor of one episode, one core, DIRECT mode.

Side by side, on the same robot model:

  bullet    stepSimulation() alone: the physics engine with the joint motors
            frozen at their last command, no servos, no IMU (for reference
            only: nothing holds the servos' torque and speed limits)
  raw       raw stepping of the same model: the same World stepped by
            World.step() with no controller, its joints held in the standing
            pose by the same motor model (the XL-320 emulators: speed ramp,
            torque cap and derating, one batched motor command per step) and
            its IMU; what any loop must pay
  replay    the baseline of the target: raw stepping of the same motion. The
            servo commands the firmware gave in a recording fil run (every
            control-table write, at its physics step) are written straight
            into the emulated servos' tables, with no firmware, no bus bytes
            and no link, and only World.step() is timed. The robot then
            walks exactly the fil run's walk (checked: the trajectories
            must be equal bit for bit), so the physics and the motor model
            cost what they cost in the fil run, and the difference from fil
            is the firmware loop alone. (A standing robot has fewer
            contacts and a cheaper solve than a trotting one: raw would
            charge the loop for the walk.)
  world+bus raw plus the firmware's bus traffic sent from Python (50 Hz
            sync write + sync read): the emulator's share of any controller
  fil       the in-process firmware loop (sim/fil.py) running `--mode`: the
            firmware's ticks, its servo bus through the emulator, IMU samples,
            position fixes and TIME_STEPs over the link
  sil       the out-of-process firmware (sim/sil.py: ciqr_fw_posix --lockstep,
            link and bus on loopback TCP, the bus served by the emulator)

  bullet-walk  bare stepSimulation of the fil run's own walk: the CPU time
            inside stepSimulation alone, timed in C by the native stepper
            (sim/native/bullet_world.c) during the split runs below (as many
            as the fil runs, the least kept, as for fil). The
            issue's target: fil at >= 0.95x its speed (and of replay's),
            judged on the median of ratios each taken inside one untimed
            fil run (stepSimulation timed in C there, the clock's cost left
            out): the ratio of best-of-N figures from different runs moves
            with the machine's speed between runs.

RTF = simulated seconds / seconds taken; "cpu" divides by this process's CPU
time, which a loaded machine disturbs far less than the wall clock. Each
runner runs once per round, round robin, and its fastest run is kept. The fil runs are timed whole,
as a study runs them; one more fil run, timed inside, splits the time into
World.step(), the firmware exchange (C code, the bus callbacks and the servo
emulator answering them) and the bridge (frames, truth, bookkeeping: in C,
sim/native/fil_loop.c, with Python only where the firmware said something;
and that timing's own cost). --param passes firmware parameters to the fil
and sil runs (e.g. ctrl.rate_hz=200).

    CIQR_CORE_LIB=build/host/libciqr_core.so .venv/bin/python tools/bench_sim.py
    ... --duration 5 --repeat 1 --profile     # where the fil loop spends its time
    ... --param ctrl.rate_hz=200              # the firmware's control at 200 Hz
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]
for path in (REPO / "host", REPO):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

import numpy as np  # noqa: E402


@dataclass
class Timing:
    """One runner's best run."""

    name: str
    sim_s: float
    wall_s: float
    cpu_s: float
    split_s: dict[str, float] = field(default_factory=dict)  # fil only: where the cpu time went

    @property
    def rtf_wall(self) -> float:
        return self.sim_s / self.wall_s

    @property
    def rtf_cpu(self) -> float:
        return self.sim_s / self.cpu_s


def _timed(fn: Callable[[], dict[str, float] | None]) -> tuple[float, float, dict[str, float]]:
    cpu0, wall0 = time.process_time(), time.perf_counter()
    split = fn() or {}
    return time.perf_counter() - wall0, time.process_time() - cpu0, split


def _stand(world) -> None:
    from ciqr_sim.world import STAND_POSE_DEG

    world.enable_torque()
    world.set_joint_targets_rad(np.radians(np.tile(STAND_POSE_DEG, 4)))
    world.step(round(0.5 / world.settings.sim_time_step_s))


def run_bullet(args) -> Timing:
    from ciqr_sim.world import World, WorldSettings

    with World(WorldSettings(robot=args.robot, damage=args.damage)) as world:
        _stand(world)
        n = round(args.duration / world.settings.sim_time_step_s)
        step = world.client.stepSimulation

        def go():
            for _ in range(n):
                step()

        wall, cpu, _ = _timed(go)
    return Timing("bullet", args.duration, wall, cpu)


def run_raw(args) -> Timing:
    from ciqr_sim.world import World, WorldSettings

    with World(WorldSettings(robot=args.robot, damage=args.damage)) as world:
        _stand(world)
        n = round(args.duration / world.settings.sim_time_step_s)
        wall, cpu, _ = _timed(lambda: world.step(n))
    return Timing("raw", args.duration, wall, cpu)


def _start(loop, args):
    """Damage declared, armed, in args.mode: how every firmware runner starts."""
    from ciqr_host.link.messages import Mode

    loop.declare_damage()
    loop.link.arm()
    loop.link.set_mode(Mode[args.mode.upper()])
    return loop


def _fil_session(args):
    """A FirmwareInTheLoop started as run_fil runs it."""
    from ciqr_sim.fil import FilSettings, FirmwareInTheLoop
    from ciqr_sim.world import WorldSettings

    return _start(FirmwareInTheLoop(FilSettings(world=WorldSettings(robot=args.robot, damage=args.damage),
                                                params=dict(args.param))), args)


def _writable_items():
    from ciqr_sim.xl320 import CONTROL_TABLE

    return [(item.address, item.size) for item in CONTROL_TABLE if item.writable]


def _record_servo_writes(args):
    """Run the fil loop once, untimed, and note every change of a writable
    control-table item at the physics step before which the firmware made
    it: {step: [(servo id, address, bytes)]}, the boot's under step -1;
    also the trajectory, to check the replay against."""
    from ciqr_sim.world import World, WorldSettings

    items = _writable_items()
    with World(WorldSettings(robot=args.robot, damage=args.damage)) as fresh:
        last = {sv.servo_id: bytes(sv.memory) for sv in fresh.bus.servos}
    writes: dict[int, list[tuple[int, int, bytes]]] = {}

    def note(step: int, bus) -> None:
        for sv in bus.servos:
            now = bytes(sv.memory)
            before = last[sv.servo_id]
            if now != before:
                changed = [(sv.servo_id, a, now[a:a + n]) for a, n in items if now[a:a + n] != before[a:a + n]]
                if changed:
                    writes.setdefault(step, []).extend(changed)
                last[sv.servo_id] = now

    fil = _fil_session(args)
    try:
        note(-1, fil.world.bus)
        world_step, steps = fil.world.step, [0]

        def recording_step(n=1):
            for _ in range(n):
                note(steps[0], fil.world.bus)
                world_step(1)
                steps[0] += 1

        fil.world.step = recording_step
        fil.run(args.duration)
        return writes, fil.trajectory(), steps[0]
    finally:
        fil.close()


def run_replay(args) -> Timing:
    from ciqr_sim.fil import FilSettings
    from ciqr_sim.world import World, WorldSettings

    writes, fil_traj, n_steps = _record_servo_writes(args)
    sample_period_s = 1.0 / FilSettings().sample_rate_hz
    from ciqr_sim import dxl_protocol as dxl

    with World(WorldSettings(robot=args.robot, damage=args.damage)) as world:
        def apply(step: int) -> None:
            # As one Write instruction per item, on the bus but untimed: the
            # servo takes it through the same write path as the firmware's.
            for servo_id, address, data in writes.get(step, ()):
                world.bus.write(dxl.build_instruction(servo_id, dxl.INST_WRITE,
                                                      bytes([address & 0xFF, address >> 8]) + data), world.time_s)
            world.bus.read(None)

        apply(-1)
        clock = time.process_time
        changes = sorted(k for k in writes if k >= 0)
        traj, next_sample_s, spent = [], 0.0, 0.0
        step = 0
        wall0 = time.perf_counter()
        # Segments between the steps with writes (and the truth samples, to
        # compare the walks); only World.step() is timed.
        marks = iter(changes + [n_steps])
        for mark in marks:
            while step < mark:
                t = world.time_s
                if t + 1e-9 >= next_sample_s:
                    next_sample_s += sample_period_s
                    pos, orn = world.body_pose()
                    traj.append((t, float(pos[0]), float(pos[1])))
                t0 = clock()
                world.step(1)
                spent += clock() - t0
                step += 1
            apply(mark)
        wall = time.perf_counter() - wall0
    same = [tuple(r[:3]) for r in fil_traj.tolist()] == traj
    return Timing("replay", args.duration, wall, spent, {"same_walk": float(same)})


def run_world_bus(args) -> Timing:
    """World.step() plus the bus traffic of the firmware's ticks, issued from
    Python (50 Hz: a sync write of the goals, a sync read of 14 bytes): what
    the servo emulator costs any controller, before the firmware's own."""
    from ciqr_sim import dxl_protocol as dxl
    from ciqr_sim.fil import lockstep_port
    from ciqr_sim.world import World, WorldSettings
    from ciqr_sim.xl320 import ITEMS

    with World(WorldSettings(robot=args.robot, damage=args.damage)) as world:
        _stand(world)
        port = lockstep_port(world.bus)
        ids = sorted(s.servo_id for s in world.bus.servos)
        goal = ITEMS["goal_position"].address
        write = dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_SYNC_WRITE, bytes(
            [goal, 0, 2, 0] + [b for i in ids for b in (i, world.bus.servo(i).get("goal_position") & 0xFF,
                                                        world.bus.servo(i).get("goal_position") >> 8)]))
        read = dxl.build_instruction(dxl.BROADCAST_ID, dxl.INST_SYNC_READ, bytes([37, 0, 14, 0, *ids]))
        dt = world.settings.sim_time_step_s
        n = round(args.duration / dt)

        def go():
            due_us = 0
            for k in range(n):
                now_us = round((world.time_s + dt) * 1e6)
                while due_us <= now_us:
                    port.write(due_us, write)
                    port.write(due_us, read)
                    port.read(due_us, 25 * len(ids), 3000)
                    due_us += 20_000
                world.step(1)

        wall, cpu, _ = _timed(go)
    return Timing("world+bus", args.duration, wall, cpu)


def run_fil(args) -> Timing:
    """The in-process loop as a study runs it: nothing wrapped or timed inside."""
    fil = _fil_session(args)
    try:
        profiler = cProfile.Profile() if args.profile else None
        if profiler:
            profiler.enable()
        wall, cpu, _ = _timed(lambda: fil.run(args.duration))
        if profiler:
            profiler.disable()
            pstats.Stats(profiler, stream=sys.stderr).sort_stats("tottime").print_stats(25)
        bus = fil.bus_port.stats
        split = {"bus_writes_per_s": bus.writes / args.duration,
                 "link_frames_per_s": fil.stats.frames_out / args.duration}
    finally:
        fil.close()
    return Timing("fil", args.duration, wall, cpu, split)


def fil_split(args) -> dict[str, float]:
    """Where a fil run's CPU time goes, from one more run with World.step()
    and the firmware exchange timed: seconds in each, and the rest (the
    bridge: the C loop's frames and Python's share, plus this timing's own
    cost, ~0.4 us per timed call). A run through the C loop
    (sim/native/fil_loop.c) is timed by the loop itself."""
    fil = _fil_session(args)
    try:
        loop = fil._native_loop()
        if loop is not None:
            return _native_fil_split(fil, loop, args)
        spent = {"world": 0.0, "exchange": 0.0, "exchanges": 0}
        world_step, exchange = fil.world.step, fil.firmware.exchange
        clock = time.process_time  # CPU time: the split must not move with the machine's load

        def timed_world_step(n=1):
            t = clock()
            world_step(n)
            spent["world"] += clock() - t

        def timed_exchange(data=b""):
            t = clock()
            out = exchange(data)
            spent["exchange"] += clock() - t
            spent["exchanges"] += 1
            return out

        fil.world.step, fil.firmware.exchange = timed_world_step, timed_exchange
        stepper = fil.world.native_stepper
        if stepper is not None:
            stepper.time_bullet()  # stepSimulation's own CPU time, timed in C
        _, cpu, _ = _timed(lambda: fil.run(args.duration))
        spent["bridge"] = cpu - spent["world"] - spent["exchange"]
        spent["bullet"] = stepper.bullet_cpu_s if stepper is not None else float("nan")
        spent["clock_pair_s"] = stepper.clock_pair_s if stepper is not None else float("nan")
        return spent
    finally:
        fil.close()


def _native_fil_split(fil, loop, args) -> dict[str, float]:
    """fil_split() of a run through the C loop (sim/native/fil_loop.c): the
    loop times its physics steps and its deliveries itself (thread CPU time)."""
    state, stepper = loop.state, fil.world.native_stepper
    state.timed = 1
    state.world_cpu_s = state.exchange_cpu_s = 0.0
    stepper.time_bullet()
    deliveries = state.deliveries
    _, cpu, _ = _timed(lambda: fil.run(args.duration))
    spent = {"world": state.world_cpu_s, "exchange": state.exchange_cpu_s, "bullet": stepper.bullet_cpu_s,
             "exchanges": state.deliveries - deliveries, "clock_pair_s": stepper.clock_pair_s}
    spent["bridge"] = cpu - spent["world"] - spent["exchange"]
    return spent


def fil_same_run_ratio(args) -> float:
    """stepSimulation's CPU time over the whole fil run's, both from ONE run:
    the native stepper times stepSimulation in C during an otherwise untimed
    fil run, and its clock reads (one pair a step) are taken off the run's
    CPU time, so the loop's ratio does not move with the machine's speed
    between runs. NaN without the native stepper."""
    fil = _fil_session(args)
    try:
        stepper = fil.world.native_stepper
        if stepper is None:
            return float("nan")
        stepper.time_bullet()
        _, cpu, _ = _timed(lambda: fil.run(args.duration))
        steps = round(args.duration / fil.world.settings.sim_time_step_s)
        return stepper.bullet_cpu_s / (cpu - steps * stepper.clock_pair_s)
    finally:
        fil.close()


def _stepping_reason(args) -> str:
    from ciqr_sim.world import World, WorldSettings

    with World(WorldSettings(robot=args.robot, damage=args.damage)) as world:
        return world.stepping_reason or "available"


def run_sil(args) -> Timing:
    """The out-of-process loop (sim/sil.py): ciqr_fw_posix --lockstep over two
    loopback sockets ($CIQR_FW_POSIX, else build/host/). The firmware process
    is pinned to the same core as this one; "cpu" adds its CPU time (from
    /proc) to this process's, so RTF cpu is the whole loop's."""
    from ciqr_sim.sil import SilSettings, SoftwareInTheLoop
    from ciqr_sim.world import WorldSettings

    with SoftwareInTheLoop(SilSettings(world=WorldSettings(robot=args.robot, damage=args.damage),
                                       params=dict(args.param))) as sil:
        pid = sil.firmware.proc.pid
        if hasattr(os, "sched_setaffinity"):
            os.sched_setaffinity(pid, os.sched_getaffinity(0))

        def fw_cpu_s() -> float:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")

        _start(sil, args)
        fw0 = fw_cpu_s()
        wall, cpu, _ = _timed(lambda: sil.run(args.duration))
        fw = fw_cpu_s() - fw0
        split = {"firmware_cpu": fw, "bus_writes_per_s": sil.bus_port.stats.writes / args.duration,
                 "link_frames_per_s": sil.stats.frames_out / args.duration}
    return Timing("sil", args.duration, wall, cpu + fw, split)


#: name -> runner.
RUNNERS: dict[str, Callable] = {"bullet": run_bullet, "raw": run_raw, "replay": run_replay,
                                 "world+bus": run_world_bus, "fil": run_fil, "sil": run_sil}
ALIASES = {"world": "raw"}  # the raw runner's former name
#: The requirement (issue 13): the in-process loop at this fraction of the
#: speed of bare stepSimulation of the same walk (and of its replay).
TARGET_OF_BULLET = 0.95
#: sil's wall time within this factor of fil's.
TARGET_SIL_OVER_FIL = 1.5
SLOTS = ("sil",)


def _param(text: str) -> tuple[str, bool | int | float]:
    """NAME=VALUE of --param: the value as an int, a float or true/false."""
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE")
    if value.lower() in ("true", "false"):
        return name, value.lower() == "true"
    for kind in (int, float):
        try:
            return name, kind(value)
        except ValueError:
            pass
    raise argparse.ArgumentTypeError(f"{text!r}: the value must be a number or true/false")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--repeat", type=int, default=5, help="rounds of every runner, the fastest of each kept "
                                                                "(default 5)")
    parser.add_argument("--robot", default="ciqr", help="ciqr, normal or a robot .toml")
    parser.add_argument("--damage", default="none", help="damage case (default none)")
    parser.add_argument("--mode", default="trot", help="firmware mode of the fil run (default trot)")
    parser.add_argument("--only", default=",".join(RUNNERS), help="comma list of runners")
    parser.add_argument("--param", action="append", default=[], type=_param, metavar="NAME=VALUE",
                        help="a firmware parameter for the fil and sil runs (PARAM_SET at start), e.g. "
                             "ctrl.rate_hz=200; repeatable")
    parser.add_argument("--profile", action="store_true", help="cProfile the fil run (stderr)")
    parser.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core

    names = [ALIASES.get(n.strip(), n.strip()) for n in args.only.split(",") if n.strip()]
    names = [n for n in names if n in RUNNERS]
    # Round robin: a slow spell of the machine (a neighbour on the host)
    # then hits every runner's round, not all of one runner's repeats.
    results: dict[str, Timing] = {}
    for _ in range(args.repeat):
        for name in names:
            t = RUNNERS[name](args)
            if name not in results or t.cpu_s < results[name].cpu_s:
                results[name] = t

    params = "".join(f", {name}={value}" for name, value in args.param)
    print(f"{args.duration:g} s of {args.robot} ({args.damage}{params}), DIRECT, one core, best of {args.repeat}:")
    print(f"  {'runner':<10} {'RTF wall':>9} {'RTF cpu':>8} {'cpu ms per sim s':>17}")
    for name in list(RUNNERS) + [s for s in SLOTS if s not in RUNNERS]:
        t = results.get(name)
        if t is None:
            why = "not run" if name in RUNNERS else "slot: not implemented yet"
            print(f"  {name:<10} {'-':>9} {'-':>8} {'-':>17}   ({why})")
            continue
        print(f"  {name:<10} {t.rtf_wall:>9.2f} {t.rtf_cpu:>8.2f} {1000 * t.cpu_s / t.sim_s:>17.1f}")
    fil = results.get("fil")
    if fil is not None:
        s = fil.split_s
        # As many split runs as timed fil runs, the one with the least
        # stepSimulation time kept: both sides of the ratio are a best of N.
        split = min((fil_split(args) for _ in range(args.repeat)), key=lambda sp: sp["bullet"])
        per = {k: 1000 * split[k] / fil.sim_s for k in ("world", "exchange", "bridge")}
        print(f"  fil cpu time per simulated second (one more run, timed inside): World.step {per['world']:.1f} ms, "
              f"firmware exchange (C + bus emulator) {per['exchange']:.1f} ms, bridge {per['bridge']:.1f} ms")
        if split["bullet"] == split["bullet"]:
            per_bullet = 1000 * split["bullet"] / fil.sim_s
            print(f"  of World.step, stepSimulation itself (timed in C, the native stepper; the clock's own "
                  f"{1e9 * split['clock_pair_s']:.0f} ns a step left out): {per_bullet:.1f} ms: "
                  f"bare stepSimulation of this very walk")
            walk = results["bullet-walk"] = Timing("bullet-walk", fil.sim_s, float("nan"), split["bullet"])
            across = walk.cpu_s / fil.cpu_s
            # The target is judged on ratios taken inside single runs: the
            # ratio of two best-of-N figures from different runs moved by
            # more than the target's 5 % margin on a machine whose speed drifts.
            ratios = sorted(fil_same_run_ratio(args) for _ in range(max(3, args.repeat)))
            ratio = statistics.median(ratios)
            walk.split_s["same_run_ratios"] = ratios
            print(f"  stepSimulation / fil cpu time within each of {len(ratios)} runs: median {ratio:.3f}x "
                  f"({ratios[0]:.3f}-{ratios[-1]:.3f}); across runs (best of {args.repeat} each) {across:.3f}x "
                  f"(RTF cpu {fil.rtf_cpu:.2f} vs {walk.rtf_cpu:.2f})")
            print(f"  target (in-process loop >= {TARGET_OF_BULLET:.2f}x bare stepSimulation of the same walk): "
                  f"{'met' if ratio >= TARGET_OF_BULLET else 'NOT met'} ({ratio:.3f}x, the median within runs)")
        else:
            print("  (stepSimulation's own time inside the walk needs the native stepper: "
                  f"{_stepping_reason(args)})")
        print(f"  loop overhead over World.step inside that run: "
              f"{100 * (per['exchange'] + per['bridge']) / per['world']:.1f} %  "
              f"({s['bus_writes_per_s']:.0f} bus writes/s, {s['link_frames_per_s']:.0f} link frames/s, "
              f"{split['exchanges'] / fil.sim_s:.0f} calls into the firmware/s)")
        for base in ("replay", "raw", "world+bus", "bullet"):
            if base in results:
                print(f"  fil takes {100 * (fil.cpu_s / results[base].cpu_s - 1):+.1f} % cpu time over {base}")
        replay = results.get("replay")
        if replay is not None:
            if not replay.split_s.get("same_walk"):
                print("  replay: the replayed walk differs from the fil run's: the baseline is not the same motion")
            ratio = replay.cpu_s / fil.cpu_s
            verdict = "met" if ratio >= TARGET_OF_BULLET and replay.split_s.get("same_walk") else "NOT met"
            print(f"  target (in-process loop >= {TARGET_OF_BULLET:.2f}x raw stepping of the same walk, replay): "
                  f"{verdict} ({ratio:.3f}x: RTF cpu {fil.rtf_cpu:.2f} vs {replay.rtf_cpu:.2f})")
    sil = results.get("sil")
    if sil is not None:
        print(f"  sil: firmware process {1000 * sil.split_s['firmware_cpu'] / sil.sim_s:.1f} cpu ms per sim s "
              f"(included above), {sil.split_s['bus_writes_per_s']:.0f} bus socket reads/s")
        if fil is not None:
            factor = sil.wall_s / fil.wall_s
            print(f"  sil takes {100 * (factor - 1):+.1f} % wall time over fil, cpu {sil.cpu_s / fil.cpu_s:.2f}x; "
                  f"target (sil within {TARGET_SIL_OVER_FIL:g}x of fil, wall): "
                  f"{'met' if factor <= TARGET_SIL_OVER_FIL else 'NOT met'} ({factor:.2f}x)")
    if args.json:
        doc = {name: {**asdict(t), "rtf_wall": t.rtf_wall, "rtf_cpu": t.rtf_cpu} for name, t in results.items()}
        Path(args.json).write_text(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
