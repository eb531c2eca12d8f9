"""One gait trial in the PyBullet world: a robot file, a damage case and a
firmware gait, run for a while; how far the body went, how it ended up.

This is the studies' single evaluation seam, with two runners:

  "firmware"   (default) ciqr_sim.episode.run_episode: the firmware itself
               (in process, lockstep) declares the damage, arms, stands for
               0.5 s and runs the mode, talking Protocol 2.0 to the emulated
               servos; tilt comes from its own AHRS (telemetry roll, pitch).
  "open-loop"  the firmware's C gait generators (ciqr_host.core.gait) driven
               without the firmware: each 200 Hz tick does what ctrl's tick does
               to a gait's targets (slew-rate limit, kin_clamp_deg(), one Sync
               Write on the world's bus). Kept as the reference the firmware
               runner can be checked against, and for gaits ctrl lacks.

Distances are measured from the body's pose when the gait starts, along the
heading it had then, in cm as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import gait, kin

#: The firmware's defaults (firmware/lib/ctrl/src/ctrl_params.c): ctrl.rate_hz
#: and safety.max_speed_dps.
CONTROL_RATE_HZ = 200.0
MAX_JOINT_SPEED_DPS = 240.0
#: Standing still before the gait starts, so every trial starts at rest on
#: the ground (the world drops the robot from 0.5 mm).
SETTLE_S = 0.5
#: The body counts as capsized once its up axis points below the horizon
#: (Fig. 9: "flips over").
CAPSIZE_TILT_DEG = 90.0

GAITS = ("trot", "crawl")
RUNNERS = ("firmware", "open-loop")


@dataclass(frozen=True)
class GaitTrial:
    """What to run. `robot` is what WorldSettings.robot takes (a name or a .toml path)."""

    robot: str
    damage: str
    gait: str  # one of GAITS
    duration_s: float
    #: Seeds the world's noise sources (IMU, bus), so a trial repeats bit for bit.
    seed: int = 0
    runner: str = "firmware"  # one of RUNNERS


@dataclass(frozen=True)
class GaitTrialResult:
    """How the body moved during the gait (the settling time excluded)."""

    forward_cm: float  # displacement along the start heading (+ = forward)
    lateral_cm: float  # displacement to the left of the start heading
    yaw_change_deg: float  # heading at the end minus heading at the start, wrapped
    max_tilt_deg: float  # largest angle between the body's up axis and the vertical
    capsized: bool

    @property
    def distance_cm(self) -> float:
        """Eq. 15: straight-line distance from the start to the end point."""
        return math.hypot(self.forward_cm, self.lateral_cm)


def _gait_targets_deg(name: str, working_leg: int, t_s: float) -> np.ndarray:
    if name == "trot":
        return gait.trot(t_s)
    if name == "crawl":
        return gait.crawl(working_leg, t_s)
    raise ValueError(f"unknown gait {name!r}: choose one of {', '.join(GAITS)}")


def _tilt_deg(world) -> float:
    _, orientation = world.body_pose()
    up = np.array(world.client.getMatrixFromQuaternion(orientation)).reshape(3, 3)[:, 2]
    return math.degrees(math.acos(max(-1.0, min(1.0, float(up[2])))))


def run_gait_trial(trial: GaitTrial) -> GaitTrialResult:
    """Run one trial in a fresh world (DIRECT, its own BulletClient) and measure it."""
    if trial.gait not in GAITS:
        raise ValueError(f"unknown gait {trial.gait!r}: choose one of {', '.join(GAITS)}")
    if trial.runner == "firmware":
        return _run_under_firmware(trial)
    if trial.runner == "open-loop":
        return _run_open_loop(trial)
    raise ValueError(f"unknown runner {trial.runner!r}: choose one of {', '.join(RUNNERS)}")


def _tilt_from_roll_pitch_deg(roll_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """Angle between the body's up axis and the vertical for ZYX Euler angles."""
    cos_tilt = np.cos(np.radians(roll_deg)) * np.cos(np.radians(pitch_deg))
    return np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0)))


def _run_under_firmware(trial: GaitTrial) -> GaitTrialResult:
    from ciqr_sim.episode import EpisodeSettings, run_episode

    result = run_episode(EpisodeSettings(robot=trial.robot, damage=trial.damage, mode=trial.gait,
                                         duration_s=trial.duration_s, settle_s=SETTLE_S, seed=trial.seed))
    after_start = [r.msg for r in result.telemetry if r.sim_time_s >= result.mode_start_s]
    tilt = _tilt_from_roll_pitch_deg(np.array([m.roll_deg for m in after_start], dtype=float),
                                     np.array([m.pitch_deg for m in after_start], dtype=float))
    max_tilt_deg = float(tilt.max()) if tilt.size else 0.0
    return GaitTrialResult(
        forward_cm=result.forward_m * 100.0, lateral_cm=result.lateral_m * 100.0,
        yaw_change_deg=float(result.yaw_change_deg), max_tilt_deg=max_tilt_deg,
        capsized=bool(max_tilt_deg > CAPSIZE_TILT_DEG))


def _run_open_loop(trial: GaitTrial) -> GaitTrialResult:
    from ciqr_sim.imu import ImuSettings
    from ciqr_sim.world import World, WorldSettings

    settings = WorldSettings(robot=trial.robot, damage=trial.damage, imu=ImuSettings(seed=trial.seed))
    with World(settings) as world:
        dt_s = world.settings.sim_time_step_s
        tick_s = 1.0 / CONTROL_RATE_HZ
        max_step_deg = MAX_JOINT_SPEED_DPS * tick_s
        # The crawl's working leg: the firmware's crawl.leg = 255, the first working leg.
        working_leg = next(leg for leg in range(4) if world.damage.has_leg(leg))
        command_deg = np.tile(np.asarray(world.settings.initial_pose_deg, dtype=float), 4)
        world.enable_torque()
        world.set_joint_targets_rad(np.radians(command_deg))
        world.step(round(SETTLE_S / dt_s))

        start_m, _ = world.body_pose()
        start_yaw_deg = world.body_yaw_deg()
        heading = np.array([math.cos(math.radians(start_yaw_deg)), math.sin(math.radians(start_yaw_deg))])
        max_tilt_deg = _tilt_deg(world)
        steps = round(trial.duration_s / dt_s)
        gait_t0_s = world.time_s
        next_tick_s = gait_t0_s
        for _ in range(steps):
            # Ticks fall on their own due times, as the firmware's lockstep
            # scheduler runs them (240 Hz physics, 200 Hz control: 1.2 steps).
            if world.time_s >= next_tick_s - 1e-9:
                wanted_deg = _gait_targets_deg(trial.gait, working_leg, world.time_s - gait_t0_s)
                command_deg = command_deg + np.clip(wanted_deg - command_deg, -max_step_deg, max_step_deg)
                command_deg, _ = kin.clamp_deg(command_deg)
                world.set_joint_targets_rad(np.radians(command_deg))
                max_tilt_deg = max(max_tilt_deg, _tilt_deg(world))
                next_tick_s += tick_s
            world.step()
        end_m, _ = world.body_pose()
        max_tilt_deg = max(max_tilt_deg, _tilt_deg(world))
        yaw_change_deg = (world.body_yaw_deg() - start_yaw_deg + 180.0) % 360.0 - 180.0

    travel_m = end_m[:2] - start_m[:2]
    left = np.array([-heading[1], heading[0]])
    return GaitTrialResult(
        forward_cm=float(travel_m @ heading) * 100.0,
        lateral_cm=float(travel_m @ left) * 100.0,
        yaw_change_deg=float(yaw_change_deg),
        max_tilt_deg=float(max_tilt_deg),
        capsized=bool(max_tilt_deg > CAPSIZE_TILT_DEG),
    )
