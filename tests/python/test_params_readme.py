"""The parameter table of firmware/lib/ctrl/README.md is the firmware's own (PARAM_DESC answers)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import gen_params_table as G  # noqa: E402


def test_ctrl_readme_parameter_table_is_the_firmware_table():
    rows = G.render(G.firmware_table())
    text = G.README.read_text()
    assert G.updated(text, rows) == text, "run: python tools/gen_params_table.py"
    assert len(rows) == 2 + len(G.firmware_table()) and "`ctrl.rate_hz`" in rows[2]


def test_ctrl_readme_check_catches_a_drifted_default():
    rows = G.render(G.firmware_table())
    row = "| `ctrl.rate_hz` | u16 | Hz | 10 .. 200 | "
    readme = G.README.read_text()
    default = readme.split(row, 1)[1].split(" |", 1)[0]
    text = readme.replace(row + default + " |", row + str(int(default) + 10) + " |")
    assert G.updated(text, rows) != text
