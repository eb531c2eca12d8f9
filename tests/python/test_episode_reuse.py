"""run_episode keeps its World between episodes of the same robot
(sim/episode.py, kept_world): an episode in a kept, reset world is the
episode in a new world, bit for bit, whatever ran in it before."""

import dataclasses

import numpy as np
import pytest

from ciqr_host.errors import CiqrError
from ciqr_sim import episode
from ciqr_sim.episode import EpisodeSettings, ServoFault, drop_kept_worlds, run_episode
from ciqr_sim.fil import FilSettings, FirmwareInTheLoop
from ciqr_sim.world import World, WorldSettings


def _what_it_did(result):
    """Everything an episode measured (its wall time aside)."""
    fields = {f.name: getattr(result, f.name) for f in dataclasses.fields(result) if f.name != "wall_time_s"}
    return {k: v.tobytes() if isinstance(v, np.ndarray) else v for k, v in fields.items()}


@pytest.fixture(autouse=True)
def _no_kept_worlds():
    drop_kept_worlds()
    yield
    drop_kept_worlds()


def test_an_episode_in_a_kept_world_is_the_episode_in_a_new_one():
    slmic = EpisodeSettings(damage="A", mode="slmic", duration_s=2.0, seed=4, settle_s=0.3)
    # Another seed, servos killed mid-run, a robot that walked off: all of it must be gone.
    before = EpisodeSettings(damage="A", mode="trot", duration_s=1.5, seed=9, settle_s=0.3,
                             faults=(ServoFault(0.5, 2),))
    fresh = run_episode(slmic)
    drop_kept_worlds()
    run_episode(before)
    (world,) = episode._kept.values()
    reused = run_episode(slmic)
    assert list(episode._kept.values()) == [world] and world.client is not None  # the same world again
    assert reused.telemetry and _what_it_did(reused) == _what_it_did(fresh)


def test_kept_worlds_are_per_robot_and_damage_and_bounded():
    short = dict(mode="stand", duration_s=0.2, settle_s=0.2, heading_timeout_s=0.3)
    run_episode(EpisodeSettings(damage="A", **short))
    run_episode(EpisodeSettings(damage="A", seed=3, **short))  # a seed is reset(), not another world
    assert len(episode._kept) == 1
    run_episode(EpisodeSettings(damage="B", **short))
    run_episode(EpisodeSettings(damage="B", world_overrides={"ground_friction": 0.5}, **short))
    assert len(episode._kept) == episode.KEPT_WORLDS
    dropped = list(episode._kept.values())
    drop_kept_worlds()
    assert not episode._kept and all(w.client is None for w in dropped)


def test_a_world_passed_in_stays_open_and_must_be_new_or_reset():
    with World(WorldSettings()) as world:
        with FirmwareInTheLoop(FilSettings(), world=world) as fil:
            fil.run(0.1)
        assert world.client is not None and world.steps_taken == 24
        with pytest.raises(CiqrError, match="new or just reset"):
            FirmwareInTheLoop(FilSettings(), world=world)
        world.reset()
        with FirmwareInTheLoop(FilSettings(), world=world) as fil:
            fil.run(0.1)
