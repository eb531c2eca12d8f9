"""Run one episode of the simulated robot under its real firmware: the single
entry point of the leg-design PSO, the recovery studies and their evaluation.

    result = run_episode(EpisodeSettings(robot="ciqr", damage="C", mode="slmic", duration_s=20.0, seed=3))
    result.distance_m, result.heading_error_deg, result.qtable_blob

An episode: boot the firmware (in process, lockstep; sim/fil.py) on a new
World (or one this process kept from an episode of the same robot, reset:
the same run bit for bit, without building it again), declare the damage case with DAMAGE_SET (as the operator of a damaged
robot would), apply the parameter overrides, load a Q-table or a sequence
table if given, ARM, STAND for `settle_s`, then run `mode` for `duration_s`.
The distance and heading are measured from the body's pose when the mode
starts to its pose at the end (paper Eq. 15-16).

Settings and results are plain picklable dataclasses (no handles, no
callables), so episodes run in worker processes; the same settings give the
same result bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from ciqr_host.errors import CiqrError
from ciqr_host.link.messages import EventCode, LibrarySet, Mode, cdeg_from_deg

from .faults import FaultPlan
from .fil import EventRecord, FilSettings, FirmwareInTheLoop, TelemetryRecord
from .imu import ImuSettings
from .robot_model import load_robot
from .servo_bus import BusSettings
from .world import World, WorldSettings

#: The body counts as capsized once its up axis points below the horizon.
CAPSIZE_TILT_DEG = 90.0
#: Actions per joint of the sequence table and joints (paper Eq. 13-14).
SEQUENCE_ACTIONS = 5
NUM_JOINTS = 12


@dataclass(frozen=True)
class ServoFault:
    """A fault injected into the emulated bus at `at_s` after the mode started."""

    at_s: float
    servo_id: int
    #: The servo executes but never answers (the only kind for now).
    no_reply: bool = True


@dataclass
class EpisodeSettings:
    """One episode. Units in the names; every field picklable."""

    robot: str = "ciqr"  # "ciqr", "normal", or a path to a robot .toml
    damage: str = "none"  # none, A-D, lost1-lost3 (sim/damage.py)
    mode: str | int = "trot"  # a link mode: idle stand trot crawl mud slmic sequence
    duration_s: float = 20.0
    #: Standing before the mode starts (the robot settles on its feet): at
    #: least this long, and for every mode alike until the firmware reports its
    #: heading ready (INFO CTRL_FLAG_HEADING_READY: AHRS converged, gyro bias
    #: estimated), at most heading_timeout_s in all.
    settle_s: float = 0.5
    heading_timeout_s: float = 10.0
    #: Seeds the IMU's noise and turn-on bias, the bus noise, and slmic.seed
    #: (unless `params` sets it).
    seed: int = 0
    #: Firmware parameters by name (PARAM_SET before arming), e.g. {"trot.stride_deg": 10.0}.
    params: dict[str, bool | int | float] = field(default_factory=dict)
    #: A Q-table blob to start SLMIC from (QTABLE_SET), e.g. an earlier result's.
    qtable_blob: bytes | None = None
    #: Damage-library slots to fill before the run (LIBRARY_SET): (key, Q-table blob) pairs, the key as
    #: ciqr_host.qtable.damage_key(). The firmware takes one by itself when it detects that damage.
    library: tuple[tuple[int, bytes], ...] = ()
    #: A sequence-action table in the paper's particle order: 60 angles in deg,
    #: value 5 * joint + k is action k of joint index `joint` (Eq. 13-14).
    sequence_particle_deg: tuple[float, ...] | None = None
    sequence_step_ms: int = 200
    #: DAMAGE_SET with the damage case's lost legs and lost limbs (knees).
    declare_damage: bool = True
    faults: tuple[ServoFault, ...] = ()
    telemetry_rate_hz: int = 10
    sample_rate_hz: float = 50.0
    #: WorldSettings fields to override, e.g. {"ground_friction": 0.8}.
    world_overrides: dict[str, object] = field(default_factory=dict)
    gui: bool = False


@dataclass
class EpisodeResult:
    """What an episode did. Times are physics time since the episode began."""

    settings: EpisodeSettings
    t_s: np.ndarray  # body trajectory, sampled at sample_rate_hz
    x_m: np.ndarray
    y_m: np.ndarray
    yaw_deg: np.ndarray
    mode_start_s: float  # when `mode` was set (first trajectory sample after it: start_index)
    start_index: int
    #: Straight-line distance from the pose at the mode start to the end (Eq. 15).
    distance_m: float
    #: Displacement along the start heading (forward) and across it (left +).
    forward_m: float
    lateral_m: float
    #: theta_f of Eq. 16: direction of travel minus the start heading, deg.
    heading_error_deg: float
    #: Final yaw minus yaw at the mode start, deg (wrapped to +-180).
    yaw_change_deg: float
    #: Largest angle of the body's up axis from the vertical while in `mode`, deg.
    max_tilt_deg: float
    telemetry: list[TelemetryRecord]
    events: list[EventRecord]
    qtable_blob: bytes | None  # the firmware's Q-table at the end (QTABLE_GET), SLMIC only
    final_mode: int  # the firmware's mode at the end (a fault may have changed it)
    servo_fault_mask: int  # servos the firmware marked failed (bit i = ID i + 1)
    wall_time_s: float = 0.0

    @property
    def capsized(self) -> bool:
        """The body turned over (its up axis below the horizon) during the mode (Fig. 9)."""
        return self.max_tilt_deg > CAPSIZE_TILT_DEG

    @property
    def fitness_ead(self) -> float:
        """F = exp(-theta_f^2) D of Eq. 16 (theta_f in radians), m."""
        return math.exp(-math.radians(self.heading_error_deg) ** 2) * self.distance_m

    def trajectory(self) -> np.ndarray:
        """(N, 4): t_s, x_m, y_m, yaw_deg."""
        return np.column_stack([self.t_s, self.x_m, self.y_m, self.yaw_deg])

    def telemetry_column(self, name: str) -> np.ndarray:
        """One TELEMETRY field over the run, e.g. "yaw_deg" (truth: "true_yaw_deg")."""
        if name in ("time_s", "sim_time_s", "true_x_m", "true_y_m", "true_yaw_deg"):
            return np.array([getattr(r, name) for r in self.telemetry], dtype=float)
        return np.array([getattr(r.msg, name) for r in self.telemetry])

    def events_of(self, code: int) -> list:
        """EVENT messages of one EventCode, in order."""
        return [e.msg for e in self.events if e.msg.code == code]


def parse_mode(mode: str | int) -> Mode:
    """A Mode from its name (any case) or number."""
    if isinstance(mode, str):
        try:
            return Mode[mode.upper()]
        except KeyError:
            raise ValueError(f"unknown mode {mode!r}: choose one of "
                             f"{', '.join(m.name.lower() for m in Mode)}") from None
    return Mode(int(mode))


def sequence_rows_cdeg(particle_deg) -> tuple[tuple[int, ...], ...]:
    """SEQUENCE_SET rows (5 steps x 12 joints, centi-degrees) of a 60-angle particle."""
    p = [float(v) for v in particle_deg]
    if len(p) != SEQUENCE_ACTIONS * NUM_JOINTS:
        raise ValueError(f"a sequence particle has {SEQUENCE_ACTIONS * NUM_JOINTS} angles, not {len(p)}")
    return tuple(tuple(cdeg_from_deg(p[SEQUENCE_ACTIONS * j + k]) for j in range(NUM_JOINTS))
                 for k in range(SEQUENCE_ACTIONS))


def reality_gap(robot: str) -> dict[str, float]:
    """The robot file's [reality_gap] section (what a "reality gap" robot changes
    besides its model: IMU bias spread, servo return delay), {} if none; read
    the way the model is, so a file that inherits a gap robot (`base = ...`) has its gap."""
    from .robot_model import read_robot_toml, robot_file

    try:
        doc = read_robot_toml(robot_file(robot))
    except (OSError, CiqrError):
        return {}  # the world's own loading reports a bad robot file
    gap = doc.get("reality_gap", {})
    unknown = set(gap) - set(REALITY_GAP_KEYS)
    if unknown:
        raise ValueError(f"{robot}: unknown [reality_gap] keys {sorted(unknown)}")
    return dict(gap)


#: The [reality_gap] keys a robot file may set.
REALITY_GAP_KEYS = ("imu_gyro_bias_std_dps", "imu_accel_bias_std_g", "servo_return_delay_us")


def fil_settings(s: EpisodeSettings) -> FilSettings:
    """The firmware-in-the-loop settings of an episode."""
    gap = reality_gap(s.robot)
    imu = ImuSettings(seed=s.seed)
    imu.gyro_bias_std_dps = gap.get("imu_gyro_bias_std_dps", imu.gyro_bias_std_dps)
    imu.accel_bias_std_g = gap.get("imu_accel_bias_std_g", imu.accel_bias_std_g)
    world = WorldSettings(robot=s.robot, damage=s.damage, gui=s.gui, imu=imu, bus=BusSettings(noise_seed=s.seed))
    for name, value in s.world_overrides.items():
        if not hasattr(world, name):
            raise ValueError(f"WorldSettings has no field {name!r}")
        setattr(world, name, value)
    params = {"slmic.seed": s.seed & 0xFFFFFFFF}
    if "servo_return_delay_us" in gap:
        params["bus.return_delay_us"] = int(gap["servo_return_delay_us"])
    params.update(s.params)
    # Saved and booted again, so that the fresh Q-table the firmware makes at
    # start-up explores with slmic.seed (a live table keeps its generator).
    return FilSettings(world=world, sample_rate_hz=s.sample_rate_hz, telemetry_rate_hz=s.telemetry_rate_hz,
                       params=params, persist_params=True)


#: INFO board_flags bit of the firmware's heading readiness (ctrl.h CTRL_FLAG_HEADING_READY).
HEADING_READY_FLAG = 1 << 19
#: How often the episode asks whether the heading is ready, s of simulated time.
HEADING_POLL_S = 0.1


def stand_until_heading_ready(fil: FirmwareInTheLoop, timeout_s: float) -> float:
    """Run (standing) until INFO says the heading is ready, at most `timeout_s`;
    returns the simulated time it took. The same rule for every method, so no
    run starts on a heading the firmware does not trust yet."""
    waited_s = 0.0
    while not fil.link.get_info().board_flags & HEADING_READY_FLAG and waited_s < timeout_s:
        fil.run(HEADING_POLL_S)
        waited_s += HEADING_POLL_S
    return waited_s


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


#: Worlds a process keeps between its episodes (the studies run many of one
#: robot): the most recently used ones, by kept_world()'s key. $CIQR_KEEP_WORLDS
#: sets another number (0: a new World for every episode, e.g. to measure the gain).
KEEP_WORLDS_ENV = "CIQR_KEEP_WORLDS"
KEPT_WORLDS = int(os.environ.get(KEEP_WORLDS_ENV, "2"))
_kept: OrderedDict[str, World] = OrderedDict()


def _world_key(ws: WorldSettings) -> str:
    """What a World is built from, but what reset() renews (IMU, bus, faults):
    the robot's model as loaded (a robot file may change between episodes),
    its damage and the other settings."""
    rest = dataclasses.replace(ws, imu=ImuSettings(), bus=BusSettings(), faults=FaultPlan())
    return repr((load_robot(ws.robot), rest))


def kept_world(ws: WorldSettings) -> World | None:
    """A World of `ws`, just reset, kept from an earlier episode of this
    process, or a new one that will be kept (None with a GUI: nothing kept).
    reset() makes the next run bit for bit the run of a new World
    (tests/python/test_fil_episode.py holds episodes in both together)."""
    if ws.gui or KEPT_WORLDS <= 0:
        return None
    key = _world_key(ws)
    world = _kept.pop(key, None)
    if world is not None:
        try:
            world.reset(imu=ws.imu, faults=ws.faults, bus=ws.bus)
        except CiqrError:
            world.close()  # settings it cannot switch to: build anew
            world = None
    if world is None:
        world = World(ws)
    _kept[key] = world
    while len(_kept) > KEPT_WORLDS:
        _kept.popitem(last=False)[1].close()
    return world


def drop_kept_worlds() -> None:
    """Close the worlds kept for later episodes."""
    while _kept:
        _kept.popitem()[1].close()


def run_episode(settings: EpisodeSettings) -> EpisodeResult:
    """Run one episode to the end and measure it (see the module docstring)."""
    wall_start = time.perf_counter()
    s = settings
    mode = parse_mode(s.mode)
    fs = fil_settings(s)
    world = kept_world(fs.world)
    try:
        return _run_episode(s, mode, FirmwareInTheLoop(fs, world=world), wall_start)
    except BaseException:
        if world is not None:  # a run that failed may have left it in any state: not kept
            for key, kept in list(_kept.items()):
                if kept is world:
                    del _kept[key]
            world.close()
        raise


def _run_episode(s: EpisodeSettings, mode: Mode, fil_in_loop: FirmwareInTheLoop, wall_start: float) -> EpisodeResult:
    with fil_in_loop as fil:
        if s.declare_damage:
            fil.declare_damage()
        if s.qtable_blob is not None:
            fil.link.qtable_set(s.qtable_blob)
        for key, blob in s.library:
            fil.link.request(LibrarySet(key, bytes(blob)), what=f"library slot 0x{key:02x}")
        if s.sequence_particle_deg is not None:
            fil.link.set_sequence(s.sequence_step_ms, sequence_rows_cdeg(s.sequence_particle_deg))
        fil.link.arm()
        fil.link.set_mode(Mode.STAND)
        fil.run(s.settle_s)
        stand_until_heading_ready(fil, s.heading_timeout_s - s.settle_s)
        start_index = len(fil.trajectory())
        mode_start_s = fil.time_s
        x0, y0, yaw0_deg = fil.pose()  # the origin of the measurement
        fil.link.set_mode(mode)
        elapsed_s = 0.0
        for fault in sorted(s.faults, key=lambda f: f.at_s):
            fil.run(max(0.0, fault.at_s - elapsed_s))
            elapsed_s = max(elapsed_s, fault.at_s)
            fil.kill_servo(fault.servo_id, fault.no_reply)
        fil.run(max(0.0, s.duration_s - elapsed_s))
        x1, y1, yaw1_deg = fil.pose()
        info = fil.link.get_info()
        blob = fil.link.qtable_get() if mode == Mode.SLMIC else None
        traj, tilts = fil.trajectory(), fil.tilts_deg()
        if not len(traj) or traj[-1, 0] < fil.time_s:
            traj = np.vstack([traj, [fil.time_s, x1, y1, yaw1_deg]])
            tilts = np.append(tilts, fil.tilt_deg())
        telemetry, events = fil.telemetry, fil.events
    t, x, y, yaw = (np.ascontiguousarray(traj[:, i]) for i in range(4))
    dx, dy = x1 - x0, y1 - y0
    yaw0 = math.radians(yaw0_deg)
    forward = dx * math.cos(yaw0) + dy * math.sin(yaw0)
    lateral = -dx * math.sin(yaw0) + dy * math.cos(yaw0)
    distance = math.hypot(dx, dy)
    heading_error = math.degrees(math.atan2(lateral, forward)) if distance > 0 else 0.0
    return EpisodeResult(
        settings=s, t_s=t, x_m=x, y_m=y, yaw_deg=yaw, mode_start_s=mode_start_s, start_index=start_index,
        distance_m=distance, forward_m=forward, lateral_m=lateral, heading_error_deg=heading_error,
        yaw_change_deg=_wrap_deg(yaw1_deg - yaw0_deg), max_tilt_deg=float(np.max(tilts[start_index:], initial=0.0)), telemetry=telemetry, events=events, qtable_blob=blob,
        final_mode=info.mode, servo_fault_mask=info.servo_fault, wall_time_s=time.perf_counter() - wall_start)


__all__ = ["EpisodeSettings", "EpisodeResult", "ServoFault", "run_episode", "parse_mode", "sequence_rows_cdeg",
           "fil_settings", "kept_world", "drop_kept_worlds", "EventCode"]
