"""The short fault campaign (`tools/faults.py --quick`, the long one is
`make faults`): the POSIX firmware and the simulator against every kind of
fault, and the report it writes."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pybullet")

from ciqr_sim.sil import firmware_path  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(not firmware_path().exists(), reason=f"no ciqr_fw_posix at {firmware_path()}")
def test_short_fault_campaign_detects_every_fault_and_loses_nothing_acknowledged(tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "tools" / "faults.py"), "--quick", "--out", str(tmp_path)],
                          capture_output=True, text=True, env=dict(os.environ), timeout=600)
    report = json.loads((tmp_path / "report.json").read_text())
    assert proc.returncode == 0 and report["ok"], (report.get("failed"), proc.stderr[-3000:])
    # Every servo fault kind, detected on its servo with its reason, nothing else failed.
    reasons = {"silent": 1, "overload": 2, "voltage": 2, "jammed": 5, "intermittent": 6}
    for row in report["servo"]:
        assert row["detected"] and row["reason"] == reasons[row["kind"]], row
        assert row["other_faults"] == [] and row["torque_off"], row
    assert {s["kind"] for s in report["servo_summary"]} == set(reasons)
    fast = {s["kind"]: s["max_ms"] for s in report["servo_summary"]}
    assert fast["overload"] <= 20.0 and fast["voltage"] <= 20.0 and fast["silent"] <= 80.0
    # No false positive on healthy walks, damaged or not.
    assert all(r["applicable"] and r["false_positives"] == [] for r in report["healthy"])
    # Power cuts inside the write window: old or new, never an acknowledged save lost.
    for r in report["powercut"]:
        assert r["cut"] > 0 and r["old"] + r["new"] == r["cycles"], r
        assert r["lost_acked"] == 0 and r["other"] == 0 and r["boot_failed"] == 0, r
        assert r["new"] >= r["acked"]
    # A noisy link: no wrong value, no reset; telemetry loss counted from the seq gaps.
    for r in report["link"]:
        assert r["wrong_value"] == 0 and r["resets"] == 0 and r["telemetry_lost"] > 0, r
    # Host silence: every link.on_silence setting does what it says, and the host gets the robot back.
    assert [(r["mode_after"], r["armed_after"], r["recovered"]) for r in report["silence"]] == \
        [("stand", True, True), ("idle", True, True), ("idle", False, True)]
    assert all(r["reaction_ms"] is None or r["reaction_ms"] >= 500 for r in report["silence"])
    md = (tmp_path / "report.md").read_text()
    assert "## Servo faults" in md and "## Power cuts during saves" in md and "all checks passed" in md


def test_campaign_workers_give_the_rows_of_one_process(tmp_path):
    # The simulator sections in two spawned processes: the same rows, in the same order.
    def rows(workers):
        out = tmp_path / f"w{workers}"
        proc = subprocess.run([sys.executable, str(REPO / "tools" / "faults.py"), "--quick", "--out", str(out),
                               "--only", "servo,healthy", "--kinds", "silent,jammed", "--cases", "none,C",
                               "--healthy-s", "2", "--param", "fault.no_reply_n=4", "--workers", str(workers)],
                              capture_output=True, text=True, env=dict(os.environ), timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        report = json.loads((out / "report.json").read_text())
        return report["servo"], report["healthy"]

    one, two = rows(1), rows(2)
    assert len(one[0]) == 6 and len(one[1]) == 10  # 2 kinds x 3 servos; 5 gaits x 2 cases
    assert all(r["detected"] for r in one[0])
    # The workers ran with --param too: 4 silent polls at 200 Hz, not the default 8.
    assert all(r["latency_ms"] < 25.0 for r in one[0] if r["kind"] == "silent")
    assert two == one
