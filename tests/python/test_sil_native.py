"""sil's sockets served in C (sim/native/sil_link.c, ciqr_sim.native_sil) and
driven by the fil loop in C: the run of the Python end and the Python loop,
bit for bit, and the in-process run's trajectory; the same errors when the
firmware process goes away."""

import os

import pytest

from ciqr_sim import native_sil
from ciqr_sim.fil import FilSettings, FirmwareInTheLoop, FirmwareReset
from ciqr_sim.native_world import native_stepping_unavailable_reason
from ciqr_sim.sil import SilSettings, SoftwareInTheLoop, firmware_path
from ciqr_sim.world import WorldSettings
from ciqr_host.link.messages import Mode

if not firmware_path().exists():
    pytest.skip("ciqr_fw_posix is not built (make core)", allow_module_level=True)
REASON = native_stepping_unavailable_reason()
if REASON is not None and (not os.environ.get("CIQR_SIM_LIB") or "symbol" not in REASON):
    pytest.skip(f"native stepping unavailable: {REASON}", allow_module_level=True)


def _run(loop_class, settings_class, telemetry_hz=None):
    with loop_class(settings_class(world=WorldSettings(damage="A"), telemetry_rate_hz=telemetry_hz)) as x:
        x.declare_damage()
        x.link.arm()
        x.link.set_mode(Mode.STAND)
        for n in (1, 3, 40):
            x.step(n)
        x.link.set_mode(Mode.SLMIC)
        x.run(2.0)
        bus = x.bus_port.stats
        return {"traj": list(x._traj),
                "telemetry": [(r.time_s, r.sim_time_s, r.msg, r.true_x_m, r.true_y_m, r.true_yaw_deg)
                              for r in x.telemetry],
                "events": [(e.sim_time_s, e.msg) for e in x.events], "stats": x.stats, "link": x.link.stats,
                "seq": x.link.last_seq, "time": (x.world.time_s, x.firmware.time_us),
                # (how many socket reads the bus took depends on TCP's segmentation)
                "bus": (bus.reads, bus.bytes_written, bus.bytes_read), "c_loop": x._native_loop() is not None}


def test_the_c_end_and_loop_give_the_python_ends_run_and_the_in_process_trajectory(monkeypatch):
    native = _run(SoftwareInTheLoop, SilSettings, telemetry_hz=50)
    in_process = _run(FirmwareInTheLoop, FilSettings, telemetry_hz=50)
    monkeypatch.setattr(native_sil.NativeSilEnd, "fits", staticmethod(lambda bus: False))
    python = _run(SoftwareInTheLoop, SilSettings, telemetry_hz=50)
    assert native.pop("c_loop") and not python.pop("c_loop")
    assert python["telemetry"] and native == python
    assert native["traj"] == in_process["traj"] and native["telemetry"] == in_process["telemetry"]


@pytest.mark.parametrize("c_end", [True, False])
def test_a_firmware_process_that_dies_is_a_reset_at_either_end(monkeypatch, c_end):
    if not c_end:
        monkeypatch.setattr(native_sil.NativeSilEnd, "fits", staticmethod(lambda bus: False))
    with SoftwareInTheLoop(SilSettings()) as sil:
        assert (sil.firmware.native is not None) == c_end
        sil.link.arm()
        sil.run(0.1)
        sil.firmware.proc.kill()
        sil.firmware.proc.wait()
        with pytest.raises(FirmwareReset, match="closed its (link|servo bus)"):
            sil.run(0.5)
