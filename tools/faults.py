#!/usr/bin/env python3
"""The fault campaign (`make faults`): the firmware against what breaks.

    tools/faults.py --out out/faults [--quick] [--healthy-s S] [--cuts N] [--only a,b] [--workers N]

Runs the matrix against the POSIX firmware (ciqr_fw_posix, $CIQR_FW_POSIX)
and the simulator with the firmware in the loop, and writes report.md and
report.json in --out. For each case it records what was lost, detected and
recovered, and how long that took:

- servo:    every servo fault kind (silent, overload, jammed, intermittent,
            voltage; sim/faults.py) on every gait (trot, crawl, mud, slmic), on
            every servo ID (--quick: one per joint kind), injected at several
            gait phases: detected or not, the reason, the latency, torque off;
- healthy:  the false-positive check: no fault injected, every gait on every
            damage case (the lost legs declared), --healthy-s simulated
            seconds each: any SERVO_FAULT of a servo that is on the bus is a
            false positive;
- powercut: power cuts during every kind of save (params save of one value,
            of every default after PARAM_RESET, Q-table save: the same store
            path as SLMIC's save at the end of learning), --cuts cycles each,
            at a random flash work step of the write window (ciqr_fw_posix
            --power-cut-after), about one in ten just after it:
            after the reboot the store holds the old or the new value, and
            the new one whenever the save was acknowledged;
- link:     link bit error rate and byte drop between the host and a sim://
            robot: parameter sets and reads through the real host client,
            wrong values accepted, clear errors, sets confirmed by read-back,
            telemetry frames lost (counted in sequence gaps), firmware resets;
- silence:  host silence on every link.on_silence setting (POSIX firmware in
            real time on the simulated bus): what the firmware did and when.

The servo and healthy cases are independent simulations: --workers N runs
them in N processes (each its own firmware and world, seeded as in one
process), with the same rows in the same order as one process gives.

Exit status 1 when a case failed its check (a missed fault, a false
positive, a lost acknowledged save, a wrong value accepted, a reset).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import json
import multiprocessing
import os
import random
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GAITS = ("trot", "crawl", "mud", "slmic", "sequence")
DAMAGE_CASES = ("none", "A", "B", "C", "D", "lost1", "lost2", "lost3")
#: One servo per joint kind (hip yaw, hip pitch, knee), on different legs.
QUICK_SERVOS = (4, 2, 9)
#: A jam is visible once the goal has left the joint's stuck position by this
#: much (deg): 2 deg of a healthy servo's lag allowance plus the 1 deg the
#: rule needs the gap to grow (the rule itself waits for fault.jam_deg, 4). A goal that never goes that far asks
#: the joint to stay where it is stuck: no observation of the servo can tell.
JAM_VISIBLE_DEG = 3.0
#: Firmware parameters set before every servo and healthy case (--param NAME=VALUE).
PARAMS: dict[str, float] = {}


# ---- servo faults and false positives (firmware in the loop, in process) ----------------

def _fil(faults=(), case: str = "none", seed: int = 0, telemetry_hz: int = 50):
    from ciqr_sim.faults import FaultPlan
    from ciqr_sim.fil import FilSettings, FirmwareInTheLoop
    from ciqr_sim.imu import ImuSettings
    from ciqr_sim.world import WorldSettings

    world = WorldSettings(damage=case, imu=ImuSettings(seed=seed), faults=FaultPlan(servos=tuple(faults), seed=seed))
    return FirmwareInTheLoop(FilSettings(world=world, telemetry_rate_hz=telemetry_hz, params=dict(PARAMS)))


def _start_gait(fil, gait: str) -> bool:
    """Declare the damage, arm and start `gait`; False if the firmware refuses the gait here."""
    from ciqr_host.errors import CiqrError
    from ciqr_host.link.messages import Mode

    fil.run(0.3)
    fil.declare_damage()
    try:
        fil.link.set_mode(getattr(Mode, gait.upper()))
    except CiqrError:
        return False
    fil.link.arm()
    return True


def servo_case(kind: str, gait: str, servo_id: int, at_s: float, window_s: float = 3.0) -> dict:
    """One servo fault: injected at `at_s` (after arming), watched for `window_s`."""
    from ciqr_host.link.messages import EventCode
    from ciqr_sim.faults import ServoFault

    t0 = 0.3 + at_s
    fil = _fil([ServoFault(kind, servo_id, t0)])
    try:
        if not _start_gait(fil, gait):
            return {"kind": kind, "gait": gait, "servo_id": servo_id, "at_s": at_s, "applicable": False}
        fil.run(at_s + window_s)
        faults = [e for e in fil.events if e.msg.code == EventCode.SERVO_FAULT]
        mine = [e for e in faults if e.msg.arg == servo_id]
        others = [e.msg.arg for e in faults if e.msg.arg != servo_id]
        servo = fil.world.bus.servo(servo_id)
        row = {"kind": kind, "gait": gait, "servo_id": servo_id, "at_s": at_s, "applicable": True,
               "detected": bool(mine), "other_faults": others, "torque_off": not servo.torque_enabled,
               "mode_after": int(fil.link.get_info().mode)}
        # How far the joint's goal moved after the injection (a jam shows only when it does).
        j = servo_id - 1
        after = [t for t in fil.telemetry if t.sim_time_s >= t0 and t.msg.goal_cdeg[j] != -32768]
        goals = [t.msg.goal_cdeg[j] / 100.0 for t in after]
        row["goal_moved_deg"] = round(max(goals) - min(goals), 1) if goals else 0.0
        # When the fault became visible: at once, but a jam only once its goal
        # has left the stuck position by JAM_VISIBLE_DEG (telemetry is at the tick rate).
        visible_s = t0
        if kind == "jammed":
            stuck = next((t.msg.present_cdeg[j] / 100.0 for t in after if t.msg.present_cdeg[j] != -32768), None)
            visible_s = next((t.sim_time_s for t in after if stuck is not None
                              and abs(t.msg.goal_cdeg[j] / 100.0 - stuck) >= JAM_VISIBLE_DEG), None)
            if visible_s is not None and mine:  # the event may come in the tick that the frame shows
                visible_s = min(visible_s, mine[0].sim_time_s)
        row["visible"] = visible_s is not None
        if visible_s is not None:
            row["visible_after_ms"] = round((visible_s - t0) * 1000.0, 1)
        if mine:
            row["latency_ms"] = round((mine[0].sim_time_s - t0) * 1000.0, 1)
            row["reason"] = mine[0].msg.detail & 0xFF
            if visible_s is not None:
                row["latency_visible_ms"] = round((mine[0].sim_time_s - visible_s) * 1000.0, 1)
        return row
    finally:
        fil.close()


def healthy_case(gait: str, case: str, duration_s: float, seed: int = 0) -> dict:
    """No fault injected: every SERVO_FAULT of a servo on the bus is a false positive."""
    from ciqr_host.link.messages import EventCode

    fil = _fil(case=case, seed=seed, telemetry_hz=0)
    try:
        if not _start_gait(fil, gait):
            return {"gait": gait, "case": case, "applicable": False}
        start = len(fil.events)
        fil.run(duration_s)
        false = [{"servo_id": e.msg.arg, "reason": e.msg.detail & 0xFF, "t_s": round(e.sim_time_s, 3)}
                 for e in fil.events[start:] if e.msg.code == EventCode.SERVO_FAULT
                 and fil.world.bus.servo(e.msg.arg) is not None]
        return {"gait": gait, "case": case, "applicable": True, "duration_s": duration_s,
                "false_positives": false}
    finally:
        fil.close()


# ---- power cuts during saves (the POSIX firmware) -----------------------------------------

class _Posix:
    """One ciqr_fw_posix on a flash file, its link on a TCP port, no servos."""

    def __init__(self, program: str, flash: Path, extra: list[str] = ()) -> None:
        from ciqr_host.link.client import LinkClient

        self.proc = subprocess.Popen([program, "--link", "tcp-listen:127.0.0.1:0", "--bus", "pty", "--flash",
                                      str(flash), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        spec = ""
        while not spec.startswith("link "):
            spec = self.proc.stdout.readline()
            if not spec:
                raise RuntimeError(f"ciqr_fw_posix did not start: {self.proc.stderr.read()}")
        host_port = spec.split()[1].removeprefix("tcp:")
        self.client = LinkClient(f"socket://{host_port}", retries=0, save_timeout_s=5.0)
        # INFO is safe to ask again: on a loaded machine the first answer of a
        # just-started process can take longer than one timeout. Every later
        # request gets no retry (a save is sent once, and counted as such).
        self.client.retries = 5
        try:
            self.client.connect()
        finally:
            self.client.retries = 0

    def close(self) -> int:
        self.client.close()
        if self.proc.poll() is None:
            self.proc.terminate()
        code = self.proc.wait(timeout=10)
        self.proc.stdout.close()
        self.proc.stderr.close()
        return code


def _save_kinds():
    from ciqr_host.link.messages import Value, ValueType

    def params_value(c):
        return round(c.param_get("trot.period_s").value.value, 4)

    def params_set(c, v):
        c.param_set("trot.period_s", Value(ValueType.F32, v))

    def qtable_value(c):
        blob = c.qtable_get()
        return struct.unpack_from("<f", blob, 64)[0] if len(blob) >= 68 else None

    def qtable_set(c, v):
        blob = bytearray(c.qtable_get())
        struct.pack_into("<f", blob, 64, v)
        from ciqr_host.crc import crc32
        struct.pack_into("<I", blob, len(blob) - 4, crc32(bytes(blob[:-4])))
        c.qtable_set(bytes(blob))

    return {
        "params_save": (params_value, params_set, lambda c: c.param_save(), 1.25, 1.5),
        # PARAM_RESET changes RAM only: the save that follows writes every default.
        "params_reset_save": (params_value, lambda c, v: c.param_reset(), lambda c: c.param_save(), 1.25, None),
        "qtable_save": (qtable_value, qtable_set, lambda c: c.qtable_save(), 2.5, -3.5),
    }


def _save_once(program: str, flash: Path, kind: str, cut_after: int | None, seed: int) -> tuple[bool, int]:
    """(acknowledged, exit status) of one save of `kind`, cut after `cut_after` flash steps."""
    from ciqr_host.errors import CiqrError

    get, put, save, _, new = _save_kinds()[kind]
    fw = _Posix(program, flash, [] if cut_after is None else ["--power-cut-after", f"{cut_after}:{seed}"])
    acked = False
    try:
        put(fw.client, new)
        try:
            save(fw.client)
            acked = True
        except CiqrError:
            pass
    finally:
        code = fw.close()
    return acked, code


def powercut_kind(program: str, kind: str, cycles: int, seed: int, work: Path) -> dict:
    """`cycles` saves of `kind`, each cut at a random flash work step of its write window."""
    get, put, save, old, new = _save_kinds()[kind]
    base = work / f"{kind}.base"
    base.unlink(missing_ok=True)
    fw = _Posix(program, base)
    try:
        if kind == "qtable_save":
            put(fw.client, old)
            fw.client.qtable_save()
        else:
            from ciqr_host.link.messages import Value, ValueType
            fw.client.param_set("trot.period_s", Value(ValueType.F32, old))
            fw.client.param_save()
    finally:
        fw.close()
    if kind == "params_reset_save":
        fresh = work / "fresh.bin"
        fresh.unlink(missing_ok=True)
        fw = _Posix(program, fresh)
        new = get(fw.client)  # what a reset leaves: the default
        fw.close()
    # The write window: the smallest cut point at which the save completes.
    lo, hi = 0, 1
    while True:
        shutil.copy(base, work / "cal.bin")
        _, code = _save_once(program, work / "cal.bin", kind, hi, 0)
        if code != 75:
            break
        lo, hi = hi, hi * 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        shutil.copy(base, work / "cal.bin")
        _, code = _save_once(program, work / "cal.bin", kind, mid, 0)
        lo, hi = (mid, hi) if code == 75 else (lo, mid)
    window = hi
    rng = random.Random(seed)
    counts = {"cut": 0, "completed": 0, "acked": 0, "old": 0, "new": 0, "lost_acked": 0, "other": 0,
              "boot_failed": 0}
    t0 = time.monotonic()
    for i in range(cycles):
        flash = work / "cycle.bin"
        shutil.copy(base, flash)
        step = rng.randrange(window + window // 10 + 1)  # about one save in ten completes
        acked, code = _save_once(program, flash, kind, step, rng.randrange(1 << 32))
        counts["cut" if code == 75 else "completed"] += 1
        counts["acked"] += acked
        try:
            fw = _Posix(program, flash)
        except Exception:
            counts["boot_failed"] += 1
            continue
        try:
            value = get(fw.client)
        finally:
            fw.close()
        if value == round(new, 4) if isinstance(new, float) and kind != "qtable_save" else value == new:
            counts["new"] += 1
        elif value == (round(old, 4) if kind != "qtable_save" else old):
            counts["old"] += 1
            counts["lost_acked"] += acked
        else:
            counts["other"] += 1
    return {"kind": kind, "cycles": cycles, "window_steps": window, "seconds": round(time.monotonic() - t0, 1),
            **counts, "ok": counts["lost_acked"] == 0 and counts["other"] == 0 and counts["boot_failed"] == 0}


# ---- a noisy link (sim:// and the host client) -------------------------------------------

def link_case(ber: float, drop: float, trials: int, seed: int = 1) -> dict:
    """Parameter sets and reads, and telemetry, through a sim:// link with bit errors and drops."""
    from ciqr_host.errors import CiqrError
    from ciqr_host.link.client import LinkClient
    from ciqr_host.link.messages import EventCode, Telemetry, Value, ValueType

    url = f"sim://?rate=0&link_ber={ber}&link_drop={drop}&seed={seed}"
    row = {"ber": ber, "drop": drop, "trials": trials, "set_ok": 0, "set_failed": 0, "confirmed_by_readback": 0,
           "get_ok": 0, "get_failed": 0, "wrong_value": 0, "resets": 0}
    client = LinkClient(url, retries=3)
    try:
        for attempt in range(5):
            try:
                client.connect()
                break
            except CiqrError:
                if attempt == 4:
                    raise
        default = None
        for attempt in range(5):  # the firmware's own default, through the same noise
            try:
                default = round(client.param_get("trot.period_s").value.value, 2)
                break
            except CiqrError:
                if attempt == 4:
                    row.update(telemetry_frames=0, telemetry_lost=0, telemetry_loss=None, ok=False,
                               error="the first read of trot.period_s never got through")
                    return row
        # What the firmware may hold now: the value of the last acknowledged
        # set, plus those of the failed sets since (a set whose every answer
        # was lost may still have been applied). A read outside it is a wrong
        # value. (The campaign's one "wrong value" at BER 1e-3 was the
        # firmware's own default, 0.8, read after the first set had failed,
        # which a check against an assumed default of 1.0 took for wrong.)
        possible = {default}
        for i in range(trials):
            value = round(1.0 + 0.01 * (i + 1), 2)
            try:
                client.param_set("trot.period_s", Value(ValueType.F32, value))
                row["set_ok"] += 1
                possible = {value}
            except CiqrError:
                row["set_failed"] += 1
                possible.add(value)
            try:
                got = round(client.param_get("trot.period_s").value.value, 2)
                row["get_ok"] += 1
                if got not in possible:
                    row["wrong_value"] += 1
                    row.setdefault("wrong_values", []).append({"trial": i, "got": got, "set": value,
                                                               "possible": sorted(possible)})
                else:
                    possible = {got}
            except CiqrError:
                row["get_failed"] += 1
            if i == 0:
                row["first_read"] = {"set_ok": row["set_ok"] == 1, "got": got if row["get_ok"] else None,
                                     "default": default}
        row["confirmed_by_readback"] = getattr(client.stats, "confirmed_by_readback", 0)
        client.set_telemetry_rate(50)
        client.poll(0.05)
        frames, lost, last = 0, 0, None
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            for item in client.poll(0.1):
                if isinstance(item.message, Telemetry):
                    frames += 1
                    if last is not None:
                        lost += (item.seq - last - 1) & 0xFFFF
                    last = item.seq
                elif item.message.code == EventCode.BOOT:
                    row["resets"] += 1
        row.update(telemetry_frames=frames, telemetry_lost=lost,
                   telemetry_loss=round(lost / (frames + lost), 3) if frames + lost else None)
    finally:
        client.close()
    row["ok"] = row["wrong_value"] == 0 and row["resets"] == 0
    return row


# ---- host silence (the POSIX firmware in real time on the simulated bus) ------------------

def silence_case(program: str, on_silence: int, work: Path, timeout_ms: int = 500) -> dict:
    from ciqr_host.link.client import LinkClient
    from ciqr_host.link.messages import Event, EventCode, Mode, Value, ValueType
    from ciqr_sim.pty_bus import PtyServoBus
    from ciqr_sim.world import World, WorldSettings

    world = World(WorldSettings())
    bus = PtyServoBus(world)
    bus.start()
    flash = work / f"silence{on_silence}.bin"
    flash.unlink(missing_ok=True)
    proc = subprocess.Popen([program, "--link", "tcp-listen:127.0.0.1:0", "--bus", bus.path, "--flash", str(flash)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        spec = ""
        while not spec.startswith("link "):
            spec = proc.stdout.readline()
            if not spec:
                raise RuntimeError(f"ciqr_fw_posix did not start: {proc.stderr.read()}")
        client = LinkClient("socket://" + spec.split()[1].removeprefix("tcp:"))
        client.connect()
        client.param_set("link.on_silence", Value(ValueType.U8, on_silence))
        client.param_set("link.timeout_ms", Value(ValueType.U16, timeout_ms))
        # What host silence does does not depend on the control rate. At 50 Hz
        # a servo is failed after 8 missed polls in 160 ms, not 40: room for
        # the Python servo emulator behind a real-time firmware on a loaded
        # machine (at 200 Hz and load 10 one run's servos were not all
        # answering after 5 s, and ARM was refused).
        client.param_set("ctrl.rate_hz", Value(ValueType.U16, 50))
        for _ in range(100):  # the firmware has found its servos on the simulated bus
            if client.get_info().servo_responding == 0xFFF:
                break
            time.sleep(0.05)
        client.set_mode(Mode.STAND)
        client.arm()
        client.poll(0.3)  # the events of our own mode and arm
        client.unsolicited.clear()
        last_ms = client.get_info().uptime_ms  # the host's last word
        events = []
        end = time.monotonic() + 3.0 * timeout_ms / 1000.0 + 1.0
        while time.monotonic() < end:  # listening only: nothing sent
            for item in client.poll(0.1):
                if isinstance(item.message, Event) and item.message.code in (EventCode.MODE_CHANGED,
                                                                             EventCode.ARMED_CHANGED) \
                        and item.message.time_ms > last_ms:  # not the echo of our own mode and arm
                    events.append(item.message)
        info = client.get_info()  # the host is back
        reaction = [e.time_ms - last_ms for e in events]
        row = {"on_silence": on_silence, "timeout_ms": timeout_ms, "mode_after": Mode(info.mode).name.lower(),
               "armed_after": info.armed, "events": [EventCode(e.code).name.lower() for e in events],
               "reaction_ms": min(reaction) if reaction else None}
        client.arm()  # recovered: the host can drive it again
        client.set_mode(Mode.STAND)
        row["recovered"] = client.get_info().armed
        client.close()
        expected = {0: ("stand", True), 1: ("idle", True), 2: ("idle", False)}[on_silence]
        row["ok"] = (row["mode_after"], row["armed_after"]) == expected and row["recovered"]
        return row
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()
        bus.close()
        world.close()


# ---- the report ---------------------------------------------------------------------------

def _quantiles(values: list[float]) -> dict:
    v = sorted(values)
    if not v:
        return {"median_ms": None, "p90_ms": None, "max_ms": None, "over_100ms": 0}
    return {"median_ms": v[len(v) // 2], "p90_ms": v[min(len(v) - 1, (9 * len(v)) // 10)], "max_ms": v[-1],
            "over_100ms": sum(1 for x in v if x > 100.0)}


def _summary_servo(rows: list[dict]) -> list[dict]:
    out = []
    for kind in sorted({r["kind"] for r in rows}):
        mine = [r for r in rows if r["kind"] == kind and r["applicable"]]
        visible = [r for r in mine if r.get("visible", True)]
        lat = [r["latency_ms"] for r in mine if r["detected"]]
        lat_vis = [r["latency_visible_ms"] for r in visible if r["detected"] and "latency_visible_ms" in r]
        out.append({"kind": kind, "cases": len(mine), "visible": len(visible), "detected": len(lat),
                    "detected_visible": sum(1 for r in visible if r["detected"]),
                    **_quantiles(lat), "from_visible": _quantiles(lat_vis),
                    "reasons": sorted({r["reason"] for r in mine if r["detected"]}),
                    "wrong_servo": sum(1 for r in mine if r["other_faults"])})
    return out


def write_report(out: Path, results: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(results, indent=1) + "\n")
    md = ["# Fault campaign", "", f"`{results['command']}`, {results['seconds']:.0f} s.", ""]
    if "servo" in results:
        md += ["## Servo faults (detection latency, simulated time)", "",
               "From the injection; for a jam also from the moment it became visible (its goal "
               f"{JAM_VISIBLE_DEG:g} deg away from where the joint stuck; a jam whose goal never goes that far "
               "is a joint asked to stay where it is, which no observation can tell from a healthy one).", "",
               "| fault | cases | visible | detected (of visible) | median ms | p90 ms | max ms | > 100 ms | "
               "from visible: median / p90 / max ms, > 100 | reasons | another servo failed |",
               "|---|---:|---:|---:|---:|---:|---:|---:|---|---|---:|"]
        for s in results["servo_summary"]:
            fv = s["from_visible"]
            md.append(f"| {s['kind']} | {s['cases']} | {s['visible']} | {s['detected']} ({s['detected_visible']}) | "
                      f"{s['median_ms']} | {s['p90_ms']} | {s['max_ms']} | {s['over_100ms']} | "
                      f"{fv['median_ms']} / {fv['p90_ms']} / {fv['max_ms']}, {fv['over_100ms']} | "
                      f"{','.join(map(str, s['reasons']))} | {s['wrong_servo']} |")
        md += ["", "Per gait:", "", "| fault | gait | cases | visible | detected | median ms | max ms | "
               "from visible median / max ms |", "|---|---|---:|---:|---:|---:|---:|---|"]
        for kind in sorted({r["kind"] for r in results["servo"]}):
            for gait in GAITS:
                mine = [r for r in results["servo"] if r["kind"] == kind and r["gait"] == gait and r["applicable"]]
                q = _quantiles([r["latency_ms"] for r in mine if r["detected"]])
                qv = _quantiles([r["latency_visible_ms"] for r in mine if "latency_visible_ms" in r])
                if mine:
                    md.append(f"| {kind} | {gait} | {len(mine)} | {sum(r.get('visible', True) for r in mine)} | "
                              f"{sum(r['detected'] for r in mine)} | {q['median_ms']} | {q['max_ms']} | "
                              f"{qv['median_ms']} / {qv['max_ms']} |")
        md.append("")
    if "healthy" in results:
        total = sum(r.get("duration_s", 0) for r in results["healthy"])
        fp = sum(len(r.get("false_positives", [])) for r in results["healthy"])
        per_gait = {g: sum(r.get("duration_s", 0) for r in results["healthy"] if r["gait"] == g) for g in GAITS}
        md += ["## False positives (no fault injected)", "",
               f"{total / 3600.0:.2f} h of simulated walking, {fp} false positives; per gait: "
               + ", ".join(f"{g} {v / 3600.0:.2f} h" for g, v in per_gait.items() if v) + ".", "",
               "| gait | case | seconds | false positives |", "|---|---|---:|---|"]
        for r in results["healthy"]:
            md.append(f"| {r['gait']} | {r['case']} | {r.get('duration_s', 'n/a (gait refused)')} | "
                      f"{r.get('false_positives', '-')} |")
        md.append("")
    if "powercut" in results:
        md += ["## Power cuts during saves", "",
               "| save | cycles | window (flash steps) | cut | completed | acked | old | new | acked but lost | "
               "other | boot failed |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in results["powercut"]:
            md.append(f"| {r['kind']} | {r['cycles']} | {r['window_steps']} | {r['cut']} | {r['completed']} | "
                      f"{r['acked']} | {r['old']} | {r['new']} | {r['lost_acked']} | {r['other']} | "
                      f"{r['boot_failed']} |")
        md.append("")
    if "link" in results:
        md += ["## Noisy host link (sim://, host client)", "",
               "| BER | drop | trials | set ok | set failed | confirmed by read-back | get failed | "
               "wrong value | telemetry lost | resets |", "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in results["link"]:
            md.append(f"| {r['ber']} | {r['drop']} | {r['trials']} | {r['set_ok']} | {r['set_failed']} | "
                      f"{r['confirmed_by_readback']} | {r['get_failed']} | {r['wrong_value']} | "
                      f"{r['telemetry_lost']}/{r['telemetry_frames'] + r['telemetry_lost']} | {r['resets']} |")
        md.append("")
    if "silence" in results:
        md += ["## Host silence", "", "| link.on_silence | mode after | armed after | reaction ms | recovered |",
               "|---:|---|---|---:|---|"]
        for r in results["silence"]:
            if "error" in r:
                md.append(f"| {r['on_silence']} | did not run: {r['error']} | | | |")
                continue
            md.append(f"| {r['on_silence']} | {r['mode_after']} | {r['armed_after']} | {r['reaction_ms']} | "
                      f"{r['recovered']} |")
        md.append("")
    md += [f"Result: {'all checks passed' if results['ok'] else 'FAILED: ' + ', '.join(results['failed'])}.", ""]
    (out / "report.md").write_text("\n".join(md))


def _row_or_error(fn, key: dict, *args) -> dict:
    """fn(*args), or a failed row saying what went wrong: one case that cannot
    run (a process that did not answer) does not end the campaign."""
    from ciqr_host.errors import CiqrError

    try:
        return fn(*args)
    except (CiqrError, OSError, RuntimeError) as exc:
        return {**key, "ok": False, "error": f"{type(exc).__name__}: {exc}"}


def _in_workers(workers: int, fn, arg_tuples: list[tuple]) -> list[dict]:
    """fn(*args) for each tuple, in order: in this process, or in `workers`
    spawned processes (no fork of a process holding PyBullet and the
    firmware libraries) that get this process's PARAMS."""
    if workers <= 1 or len(arg_tuples) <= 1:
        return [fn(*a) for a in arg_tuples]
    ctx = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(workers, mp_context=ctx, initializer=_set_params,
                                                initargs=(dict(PARAMS),)) as pool:
        return list(pool.map(fn, *zip(*arg_tuples)))


def _set_params(params: dict) -> None:
    PARAMS.clear()
    PARAMS.update(params)


def _partial(out: Path, results: dict, t0: float) -> None:
    """The report so far (a later section that dies leaves the earlier ones on disk)."""
    if any(k in results for k in ("servo", "healthy", "powercut", "link")):
        write_report(out, {**results, "seconds": time.monotonic() - t0, "ok": False, "failed": ["(unfinished)"]})


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "out" / "faults")
    ap.add_argument("--quick", action="store_true", help="the short version of make test")
    ap.add_argument("--healthy-s", type=float, default=None, help="simulated seconds per gait and damage case")
    ap.add_argument("--cuts", type=int, default=None, help="power-cut cycles per kind of save")
    ap.add_argument("--only", default="servo,healthy,powercut,link,silence", help="comma-separated sections")
    ap.add_argument("--kinds", default=None, help="comma-separated servo fault kinds of the servo section")
    ap.add_argument("--gaits", default=None, help="comma-separated gaits of the servo and healthy sections")
    ap.add_argument("--cases", default=None, help="comma-separated damage cases of the healthy section")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="a firmware parameter for every servo and healthy case (repeatable)")
    ap.add_argument("--workers", type=int, default=1,
                    help="processes for the servo and healthy sections (default 1)")
    ap.add_argument("--firmware", default=os.environ.get("CIQR_FW_POSIX", str(REPO / "build/host/ciqr_fw_posix")))
    args = ap.parse_args()
    if args.workers < 1:
        ap.error(f"--workers {args.workers}: must be at least 1")
    sections = [s for s in args.only.split(",") if s]
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--param {item!r}: write NAME=VALUE")
        PARAMS[name] = float(value) if any(c in value for c in ".eE") else int(value)
    t0 = time.monotonic()
    results: dict = {"command": " ".join(["tools/faults.py", *sys.argv[1:]]), "quick": args.quick}
    failed: list[str] = []
    with tempfile.TemporaryDirectory(prefix="ciqr_faults_") as tmp:
        work = Path(tmp)
        if "servo" in sections:
            from ciqr_sim.faults import SERVO_FAULT_KINDS
            ids = QUICK_SERVOS if args.quick else range(1, 13)
            gaits = ("trot",) if args.quick else GAITS
            gaits = tuple(args.gaits.split(",")) if args.gaits else gaits
            phases = (1.0,) if args.quick else (1.0, 1.37, 1.71)
            rows = []
            kinds = tuple(args.kinds.split(",")) if args.kinds else SERVO_FAULT_KINDS
            for kind in kinds:
                rows += _in_workers(args.workers, servo_case,
                                    [(kind, gait, sid, at) for gait in gaits for sid in ids for at in phases])
                print(f"servo {kind}: {sum(r.get('detected', False) for r in rows if r['kind'] == kind)} detected",
                      flush=True)
            results["servo"] = rows
            results["servo_summary"] = _summary_servo(rows)
            for r in rows:
                # A jam can only be seen once its goal moves away (JAM_VISIBLE_DEG).
                if r["applicable"] and ((not r["detected"] and r["visible"]) or r["other_faults"]):
                    failed.append(f"servo {r['kind']}:{r['servo_id']} on {r['gait']}")
        _partial(args.out, results, t0)
        if "healthy" in sections:
            duration = args.healthy_s if args.healthy_s is not None else (6.0 if args.quick else 180.0)
            gaits = GAITS
            cases = ("none", "C") if args.quick else DAMAGE_CASES
            gaits = tuple(args.gaits.split(",")) if args.gaits else gaits
            cases = tuple(args.cases.split(",")) if args.cases else cases
            rows = _in_workers(args.workers, healthy_case, [(g, c, duration) for g in gaits for c in cases])
            results["healthy"] = rows
            for r in rows:
                if r.get("false_positives"):
                    failed.append(f"false positive on {r['gait']} case {r['case']}")
            print(f"healthy: {sum(len(r.get('false_positives', [])) for r in rows)} false positives", flush=True)
        _partial(args.out, results, t0)
        if "powercut" in sections:
            cycles = args.cuts if args.cuts is not None else (10 if args.quick else 350)
            rows = [powercut_kind(args.firmware, k, cycles, 7 + i, work) for i, k in enumerate(_save_kinds())]
            results["powercut"] = rows
            failed += [f"power cut {r['kind']}" for r in rows if not r["ok"]]
            print(f"powercut: {sum(r['cycles'] for r in rows)} cycles", flush=True)
        _partial(args.out, results, t0)
        if "link" in sections:
            settings = ((1e-3, 0.01),) if args.quick else ((1e-4, 0.0), (1e-3, 0.0), (1e-3, 0.01), (3e-3, 0.02))
            rows = [link_case(ber, drop, 10 if args.quick else 50) for ber, drop in settings]
            results["link"] = rows
            failed += [f"link ber {r['ber']} drop {r['drop']}" for r in rows if not r["ok"]]
            print("link: done", flush=True)
        _partial(args.out, results, t0)
        if "silence" in sections:
            rows = [_row_or_error(silence_case, {"on_silence": k}, args.firmware, k, work) for k in (0, 1, 2)]
            results["silence"] = rows
            failed += [f"silence {r['on_silence']}" for r in rows if not r["ok"]]
            print("silence: done", flush=True)
    results["seconds"] = time.monotonic() - t0
    results["ok"] = not failed
    results["failed"] = failed
    write_report(args.out, results)
    print(f"wrote {args.out / 'report.md'} and report.json: {'ok' if not failed else 'FAILED ' + str(failed)}")
    return 0 if not failed else 1


if __name__ == "__main__":
    sys.exit(main())
