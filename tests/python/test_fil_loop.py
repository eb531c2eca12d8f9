"""The fil lockstep loop in C (sim/native/fil_loop.c, ciqr_sim.native_fil)
against FirmwareInTheLoop.step's Python loop: the same frames to the
firmware, so the same trajectory, telemetry, events, counters and seqs, bit
for bit; and the firmware's output decoded by the firmware's own C decoder
(NativeFrameDecoder) exactly as framing.FrameDecoder decodes it."""

import os
import random

import pytest

from ciqr_host.core.fil import AGENT_PASS
from ciqr_host.link.framing import FrameDecoder, encode_frame
from ciqr_host.link.messages import Mode
from ciqr_sim.fil import FilSettings, FirmwareInTheLoop
from ciqr_sim.imu import ImuSettings
from ciqr_sim.native_bus import NativeFrameDecoder, native_available
from ciqr_sim.native_fil import native_loop_available
from ciqr_sim.native_world import native_stepping_unavailable_reason
from ciqr_sim.world import WorldSettings

REASON = native_stepping_unavailable_reason()
# With CIQR_SIM_LIB set (make pytest) a missing library is a failure; a pybullet
# without its symbol table (no native stepping) is a skip with the reason.
if REASON is not None and (not os.environ.get("CIQR_SIM_LIB") or "symbol" not in REASON):
    pytest.skip(f"native stepping unavailable: {REASON}", allow_module_level=True)


def _run(native: bool, mode: Mode, damage: str = "none", params=None, telemetry_hz=None, agent=None):
    """A run in odd step() sizes, with requests between them; everything it
    leaves behind that the loop decides."""
    fil = FirmwareInTheLoop(FilSettings(world=WorldSettings(damage=damage, imu=ImuSettings(seed=3)),
                                        params=params or {}, telemetry_rate_hz=telemetry_hz))
    try:
        if not native:
            fil._native_loop = lambda: None  # the Python loop
        assert (fil._native_loop() is not None) == native
        if agent is not None:
            fil.firmware.set_agent(agent)
        fil.declare_damage()
        fil.link.arm()
        fil.link.set_mode(Mode.STAND)
        for n in (1, 2, 5, 61, 240):
            fil.step(n)
        fil.link.set_mode(mode)
        fil.run(2.5)
        info = fil.link.get_info()
        fil.run(0.5)
        return {"traj": list(fil._traj),
                "telemetry": [(r.time_s, r.sim_time_s, r.msg, r.true_x_m, r.true_y_m, r.true_yaw_deg)
                              for r in fil.telemetry],
                "events": [(e.sim_time_s, e.msg) for e in fil.events], "info": info, "stats": fil.stats,
                "seq": fil.link.last_seq, "time": (fil.world.time_s, fil.world.steps_taken, fil.firmware.time_us),
                "left": [(s.time_s, s.gyro_dps.tobytes(), s.accel_g.tobytes()) for s in fil.world.imu_samples],
                "decoder": fil.link.decoder.stats, "bus": fil.bus_port.stats}
    finally:
        fil.close()


@pytest.mark.parametrize("mode, damage, params, telemetry_hz", [
    (Mode.TROT, "none", None, None),
    (Mode.SLMIC, "A", None, 50),  # telemetry at every tick: the loop hands back output 50 times a second
    (Mode.MUD, "C", {"ctrl.rate_hz": 200}, 20),  # a due time at almost every physics step
])
def test_the_c_loop_gives_the_python_loops_run_bit_for_bit(mode, damage, params, telemetry_hz):
    python = _run(False, mode, damage, params, telemetry_hz)
    native = _run(True, mode, damage, params, telemetry_hz)
    assert python["telemetry"] and python["traj"] and python["stats"].imu_samples > 0
    assert python == native


def test_an_agent_is_asked_alike_and_its_failure_stops_both_loops_at_the_same_step():
    def agent_failing_at(k):
        calls = []

        def agent(decision):
            calls.append((decision.state, decision.yaw_err_deg))
            if len(calls) == k:
                raise RuntimeError("agent gave up")
            return AGENT_PASS
        return agent, calls

    runs = []
    for native in (False, True):
        agent, calls = agent_failing_at(10 ** 6)
        runs.append((_run(native, Mode.SLMIC, "A", agent=agent), calls))
    assert runs[0][1] and runs[0] == runs[1]

    stops = []
    for native in (False, True):
        agent, calls = agent_failing_at(3)
        fil = FirmwareInTheLoop(FilSettings(world=WorldSettings(damage="A")))
        try:
            if not native:
                fil._native_loop = lambda: None
            fil.firmware.set_agent(agent)
            fil.declare_damage()
            fil.link.arm()
            fil.link.set_mode(Mode.SLMIC)
            with pytest.raises(RuntimeError, match="agent gave up"):
                fil.run(20.0)
            stops.append((fil.world.time_s, fil.firmware.time_us, fil.link.last_seq, calls))
        finally:
            fil.close()
    assert stops[0] == stops[1]


def test_the_c_loop_stands_aside_where_it_cannot_be_the_same():
    # A wrapped World.step (the bench's recording and split runs), acked time
    # steps (an out-of-process simulator's protocol): the Python loop runs.
    with FirmwareInTheLoop(FilSettings()) as fil:
        assert fil._native_loop() is not None
        world_step = fil.world.step
        fil.world.step = lambda n=1: world_step(n)
        assert fil._native_loop() is None
    with FirmwareInTheLoop(FilSettings(ack_time_steps=True)) as fil:
        assert fil._native_loop() is None
    with FirmwareInTheLoop(FilSettings(world=WorldSettings(stepper="python"))) as fil:
        assert fil._native_loop() is None
    assert native_loop_available()


def _random_stream(rng: random.Random) -> bytes:
    """Frames of every kind, damaged frames and noise, back to back."""
    parts = []
    for _ in range(rng.randrange(1, 6)):
        kind = rng.random()
        if kind < 0.5:
            payload = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300)))
            parts.append(encode_frame(rng.randrange(256), payload, rng.randrange(65536), rng.randrange(256),
                                      version=rng.choice((1, 1, 1, 2))))
        elif kind < 0.8:
            frame = bytearray(encode_frame(0xC0, bytes(rng.randrange(256) for _ in range(rng.randrange(0, 513)))))
            for _ in range(rng.randrange(1, 4)):
                frame[rng.randrange(len(frame))] = rng.randrange(256)
            parts.append(bytes(frame))
        else:
            parts.append(bytes(rng.randrange(256) for _ in range(rng.randrange(0, 1200))))
    return b"".join(parts)


@pytest.mark.skipif(not native_available(), reason="the simulator's native library is not built")
@pytest.mark.parametrize("limit", [519, 40, 7])
def test_the_native_decoder_has_frame_decoders_outcomes_and_counters(limit):
    rng = random.Random(limit)
    python, native = FrameDecoder(limit), NativeFrameDecoder(limit)
    for _ in range(400):
        data = _random_stream(rng)
        cuts = sorted(rng.randrange(len(data) + 1) for _ in range(rng.randrange(0, 4))) + [len(data)]
        start = 0
        for cut in cuts:
            assert python.feed_events(data[start:cut]) == native.feed_events(data[start:cut])
            start = cut
        if rng.random() < 0.1:
            python.reset()
            native.reset()
    assert python.stats == native.stats
    assert python.stats.frames > 0 and python.stats.crc + python.stats.cobs + python.stats.oversize > 0
    with pytest.raises(ValueError, match="at least"):
        NativeFrameDecoder(6)
