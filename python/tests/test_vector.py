"""The vector env: gymnasium's vector API and autoreset, N envs together = N envs alone."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import mmrl_highway

from conftest import assert_same_obs

KEYWORDS = dict(modalities=["rgb", "events", "depth", "state"], size=32, episode_length=30, warmup_ticks=0)


def test_make_vec_gives_the_rust_vector_env_with_batched_spaces():
    envs = gym.make_vec(mmrl_highway.ENV_ID, num_envs=3, **KEYWORDS)
    assert isinstance(envs.unwrapped, mmrl_highway.HighwayVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.observation_space["rgb"].shape == (3, 32, 32, 3)
    assert envs.action_space.shape == (3, 2)
    obs, info = envs.reset(seed=0)
    assert envs.observation_space.contains(obs) and info == {}
    for _ in range(5):
        obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
        assert envs.observation_space.contains(obs)
        assert rewards.shape == (3,) and rewards.dtype == np.float64
        assert terminations.dtype == np.bool_ and truncations.dtype == np.bool_
        assert infos["distance"].shape == (3,) and infos["_distance"].all()
    envs.close()


def test_the_sync_vector_envs_sub_envs_pass_the_checker():
    envs = gym.make_vec(mmrl_highway.ENV_ID, num_envs=2, vectorization_mode="sync", **KEYWORDS)
    for sub in envs.unwrapped.envs:
        check_env(sub.unwrapped, skip_render_check=True)
    envs.close()


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_n_envs_stepped_together_equal_n_envs_stepped_alone_across_autoresets(threads):
    n, steps = 3, 75  # episode_length 30: every sub-env resets twice
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(steps, n, 2)).astype(np.float32)
    actions[:, :, 1] = np.abs(actions[:, :, 1])
    vector = mmrl_highway.HighwayVectorEnv(num_envs=n, threads=threads, **KEYWORDS)
    singles = [mmrl_highway.HighwayEnv(**KEYWORDS) for _ in range(n)]
    obs, _ = vector.reset(seed=100)
    alone = [env.reset(seed=100 + i)[0] for i, env in enumerate(singles)]
    done = [False] * n
    resets = 0
    for t in range(steps):
        for i in range(n):
            assert_same_obs({k: v[i] for k, v in obs.items()}, alone[i])
        obs, rewards, terminations, truncations, infos = vector.step(actions[t])
        for i, env in enumerate(singles):
            if done[i]:  # NEXT_STEP autoreset: this step reset sub-env i
                alone[i], _ = env.reset()
                assert rewards[i] == 0.0 and not terminations[i] and not truncations[i]
                assert "_distance" not in infos or not infos["_distance"][i]
                done[i] = False
                resets += 1
                continue
            alone[i], reward, terminated, truncated, info = env.step(actions[t, i])
            assert (rewards[i], terminations[i], truncations[i]) == (reward, terminated, truncated)
            assert infos["distance"][i] == info["distance"] and infos["_distance"][i]
            done[i] = terminated or truncated
    assert resets >= n


def test_bad_vector_arguments_raise_value_errors():
    with pytest.raises(ValueError, match="num_envs"):
        mmrl_highway.HighwayVectorEnv(num_envs=0, modalities=["state"])
    envs = mmrl_highway.HighwayVectorEnv(num_envs=2, modalities=["state"])
    with pytest.raises(ValueError, match="seed: 3 seeds for 2 envs"):
        envs.reset(seed=[1, 2, 3])
    envs.reset(seed=[4, 9])
    with pytest.raises(ValueError, match=r"actions: must be \[2, 2\]"):
        envs.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="env 1: action values must be finite"):
        envs.step(np.array([[0, 0], [np.nan, 0]], np.float32))
