"""ciqr_sim.gym_env: the Gymnasium environment with the firmware in the loop.
Gymnasium's own env checker, seeding and reproduction, sync and async
vector envs, the two action spaces as the firmware runs them, and the
project's Q-learner through the env learning exactly what `ciqr recover
--method slmic` learns."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ciqr_sim.gym_env  # noqa: F401 - registers the ids
from ciqr_host.core.fil import Firmware
from ciqr_host.core.qlearn import import_table
from ciqr_host.core.qlearn import reward_err as ql_reward_err
from ciqr_host.qtable import QTable
from ciqr_host.studies.recover import SETTLE_S, RecoverSettings, run_recovery
from ciqr_sim.gym_agent import SlmicAgent, train
from ciqr_sim.fil import boot_firmware, lockstep_link
from ciqr_sim.gym_env import ENV_IDS, RecoverEnv, firmware_facts


def _firmware_default(name: str) -> float:
    """A parameter's default, from a freshly booted firmware."""
    with Firmware() as firmware:
        link = lockstep_link(firmware)
        boot_firmware(link)
        return float(link.param_value(name))


def rollout(env, seed, actions):
    """(observations, rewards, flags) of an episode driven by `actions`, flattened for comparison."""
    obs, info = env.reset(seed=seed)
    out = [np.concatenate([np.ravel(v) for v in obs.values()]).tolist()]
    rewards = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append(np.concatenate([np.ravel(v) for v in obs.values()]).tolist())
        rewards.append((reward, terminated, truncated, info["true_pose"]))
        if terminated or truncated:
            break
    return out, rewards


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gym_env_passes_gymnasiums_env_checker(env_id):
    env = gym.make(env_id, case="B", episode_s=3.0)
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_gym_env_action_space_is_the_firmwares_own():
    env = RecoverEnv(case="C", episode_s=2.0)
    facts = firmware_facts()
    try:
        obs, info = env.reset(seed=1)
        table = QTable.from_blob(info["firmware_qtable"])
        assert env.action_space.n == facts.num_actions == len(table.q[0])
        assert env.observation_space["q_state"].n == facts.num_states == len(table.q)
        # Each action runs with the fin widths the firmware gives it.
        for action in (0, facts.num_actions - 1):
            obs, _, _, _, info = env.step(action)
            assert info["fin_widths_deg"] == pytest.approx(facts.action_widths_deg[action], abs=1e-4)
    finally:
        env.close()


def test_gym_env_widths_action_runs_the_asked_widths_clamped_to_the_limit():
    env = gym.make("ciqr/RecoverWidths-v0", case="C", episode_s=3.0)
    try:
        env.reset(seed=2)
        _, _, _, _, info = env.step(np.array([12.5, 27.0], dtype=np.float32))
        assert info["fin_widths_deg"] == pytest.approx((12.5, 27.0), abs=1e-4)
        w_max = env.unwrapped.facts.w_max_deg
        _, _, _, _, info = env.step(np.array([w_max + 20.0, 0.0], dtype=np.float32))
        assert info["fin_widths_deg"] == pytest.approx((w_max, 0.0), abs=1e-4)
        with pytest.raises(ValueError, match="finite"):
            env.step(np.array([math.nan, 1.0]))
        _, _, _, _, info = env.step(np.array([5.0, 6.0], dtype=np.float32))  # still running
        assert info["fin_widths_deg"] == pytest.approx((5.0, 6.0), abs=1e-4)
    finally:
        env.close()


def test_gym_env_same_seed_same_episode_bit_for_bit_and_another_seed_differs():
    actions = [0, 6, 3, 3, 1, 5]
    env = RecoverEnv(case="C", episode_s=6.0)
    try:
        a = rollout(env, 7, actions)
        b = rollout(env, 7, actions)
        c = rollout(env, 8, actions)
    finally:
        env.close()
    assert a == b
    assert a != c
    assert [r[2] for r in a[1]] == [False] * 5 + [True]  # truncated at episode_s


def test_gym_env_reset_without_a_seed_draws_from_the_envs_generator():
    seeds = []
    for _ in range(2):
        env = RecoverEnv(case="B", episode_s=1.0)
        try:
            env.reset(seed=11)
            assert env.episode_seed == 11
            env.reset()
            seeds.append(env.episode_seed)
        finally:
            env.close()
    assert seeds[0] == seeds[1] != 11


def test_gym_env_reward_is_the_firmwares_eq20_24_and_swappable():
    env = RecoverEnv(case="B", episode_s=3.0, reward_fn=lambda obs, info: -info["progress_cm"])
    try:
        env.reset(seed=3)
        _, reward, _, _, info = env.step(3)
        assert info["cycle_closed"] and reward == pytest.approx(-info["progress_cm"])
    finally:
        env.close()
    env = RecoverEnv(case="B", episode_s=3.0)
    try:
        _, first = env.reset(seed=3)
        obs, reward, _, _, info = env.step(3)
        # R = R_a + R_s of Eq. 20-24 (the tuned preset's linear R_s of the error reached) under the
        # firmware's settings, by the C learner's own function.
        settings = import_table(first["firmware_qtable"]).settings
        # ... with the R_a target slmic.target_auto (k) took from this first cycle's progress:
        # k x the mean of slmic.target_cm / k weighing as 4 cycles and this one.
        k = _firmware_default("slmic.target_auto")
        assert k > 0
        fresh_target = settings.distance_target_cm
        assert info["reward_target_cm"] == pytest.approx(k * (fresh_target / k * 4 + info["progress_cm"]) / 5,
                                                         rel=1e-6)
        settings.distance_target_cm = info["reward_target_cm"]
        assert reward == info["reward_firmware"] == pytest.approx(
            ql_reward_err(settings, float(obs["yaw_error_deg"][0]), info["progress_cm"]), abs=1e-5)
    finally:
        env.close()


def test_gym_vector_envs_sync_and_async_give_the_same_seeded_rollout():
    def make():
        return gym.make("ciqr/Recover-v0", case="C", episode_s=3.0)

    results = []
    for cls in (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv):
        envs = cls([make, make])
        try:
            obs, _ = envs.reset(seed=[5, 6])
            rows = [obs["yaw_error_deg"].tolist()]
            for step in range(3):
                obs, reward, terminated, truncated, _ = envs.step(np.array([step, 6 - step]))
                rows.append((obs["yaw_error_deg"].tolist(), obs["attitude_deg"].tolist(), reward.tolist(),
                             terminated.tolist(), truncated.tolist()))
        finally:
            envs.close()
        results.append(rows)
    assert results[0] == results[1]
    assert results[0][0][0] != results[0][0][1] or results[0][1][0][0] != results[0][1][0][1]  # two seeds, two runs
    assert results[0][-1][4] == [True, True]  # both truncated at episode_s


@pytest.mark.parametrize("preset", ["tuned", "paper"])
def test_gym_agent_through_the_env_learns_exactly_what_recover_slmic_learns(preset):
    """The project's Q-learner driven through the env, from the firmware's
    fresh table, ends with the very table `ciqr recover --method slmic`'s
    study function learned for the same seed and settings (both presets: the
    tuned one's learning episodes re-centre the heading, which the decision
    point's next_yaw_error_deg carries)."""
    settings = RecoverSettings(method="slmic", case="B", duration_s=1.0, learn_s=12.0, seed=4, preset=preset)
    want = run_recovery(settings).qtable_blob
    env = gym.make("ciqr/Recover-v0", case=settings.case, robot=settings.robot, episode_s=settings.learn_s,
                   settle_s=SETTLE_S, params={**settings.params(), "slmic.steps": 0})
    agent = SlmicAgent()
    try:
        obs, info = env.reset(seed=settings.seed)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
            done = terminated or truncated
        agent.act(obs, info)  # the last decision point: the firmware ended a cycle and began one there too
    finally:
        env.close()
    assert QTable.from_blob(want).header.steps == agent.learner.steps >= 9
    assert agent.learner.export() == want


def test_gym_agent_learning_curve_counts_steps_across_episodes():
    env = gym.make("ciqr/Recover-v0", case="C", episode_s=3.0)
    try:
        agent, curve = train(env, episodes=2, seed=0)
    finally:
        env.close()
    assert [c.q_steps for c in curve] == [3, 6]
    assert curve[0].seed == 0 and curve[1].seed != 0
    assert all(math.isfinite(c.mean_reward) and c.distance_cm >= 0 for c in curve)
    assert any(v != 0.0 for row in agent.learner.q for v in row)
