"""The single env: gymnasium's checker, spaces, determinism, equality with the Rust env."""

import itertools
import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mmrl_highway
from mmrl_highway import _native
from mmrl_highway._request import request

from conftest import assert_same_obs, rust_layout

KINDS = ["rgb", "events", "depth", "state"]
COMBOS = [list(c) for n in range(1, 5) for c in itertools.combinations(KINDS, n)]
VARIANTS = [
    [{"kind": "events", "representation": "polarity"}],
    [{"kind": "events", "bins": 3, "time_normalisation": "window"}, {"kind": "depth", "encoding": "linear"}],
    [{"kind": "state", "vehicles": 4}],
    [{"kind": "state", "lanes": True}, "rgb"],
    [{"kind": "state", "ego_lanes": True}],
]


@pytest.mark.parametrize("modalities", COMBOS + VARIANTS, ids=lambda m: json.dumps(m))
def test_gymnasium_env_checker_passes(modalities):
    env = gym.make(mmrl_highway.ENV_ID, modalities=modalities, size=32, episode_length=60)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_render_mode_rgb_array_passes_the_checker_and_draws_the_cameras_side_by_side():
    env = gym.make(mmrl_highway.ENV_ID, modalities=["rgb", "events", "depth"], size=48, render_mode="rgb_array")
    check_env(env.unwrapped)
    env.reset(seed=1)
    picture = env.render()
    assert picture.dtype == np.uint8 and picture.shape == (48, 3 * 48, 3)
    # The RGB third is the observation itself.
    obs, *_ = env.step(np.zeros(2, np.float32))
    np.testing.assert_array_equal(env.render()[:, :48], obs["rgb"])


def test_spaces_have_exact_dtypes_and_layouts():
    env = mmrl_highway.HighwayEnv(
        modalities=["rgb", "events", {"kind": "events", "name": "pol", "representation": "polarity"}, "depth", "state"],
        size=40,
    )
    space = env.observation_space
    assert space["rgb"].dtype == np.uint8 and space["rgb"].shape == (40, 40, 3)
    assert space["events"].dtype == np.float32 and space["events"].shape == (5, 40, 40)
    assert space["pol"].shape == (2, 40, 40) and space["pol"].low.min() == 0.0
    assert space["depth"].dtype == np.float32 and space["depth"].shape == (40, 40, 1)
    assert space["state"].dtype == np.float32 and space["state"].shape == (4,)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    obs, info = env.reset(seed=0)
    assert info == {}
    assert space.contains(obs)
    _, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
    for key in ["distance", "collision", "speed", "lane_offset", "steer", "brake"]:
        assert isinstance(info[key], float), key


def test_reset_with_a_seed_repeats_the_episode_and_unseeded_resets_continue_it(actions):
    def rollout(env):
        out = [env.reset(seed=11)[0]]
        for a in actions[:20]:
            out.append(env.step(a)[0])
        out.append(env.reset()[0])  # the next seed of the env's generator
        return out

    a = rollout(mmrl_highway.HighwayEnv(modalities=["rgb", "events", "state"], size=32))
    b = rollout(mmrl_highway.HighwayEnv(modalities=["rgb", "events", "state"], size=32))
    for x, y in zip(a, b):
        assert_same_obs(x, y)
    env = mmrl_highway.HighwayEnv(modalities=["state", "rgb"], size=32)
    first = env.reset(seed=11)[0]
    other = env.reset(seed=12)[0]
    assert not np.array_equal(first["rgb"], other["rgb"])


@pytest.mark.parametrize("condition", ["ClearNoon", "HardRainNight", "Dynamic"])
def test_observations_equal_the_rust_env_of_the_same_seed(condition, actions):
    modalities = ["rgb", "events", "depth", {"kind": "state", "vehicles": 2}]
    keywords = dict(condition=condition, modalities=modalities, size=32, episode_length=400, action_repeat=2)
    env = mmrl_highway.HighwayEnv(**keywords)
    kinds = [d[1] for d in env._native.spaces()]
    names = [d[0] for d in env._native.spaces()]
    reference = _native.rust_rollout(
        request({"episode_length": 400, "action_repeat": 2}, modalities, condition, 32), None, 5, actions.tolist()
    )
    obs, _ = env.reset(seed=5)
    steps = [(obs, 0.0, False, False)] + [env.step(a)[:4] for a in actions[: len(reference) - 1]]
    assert len(reference) == len(steps)
    for (frames, reward, term, trunc), (obs, r, te, tr) in zip(reference, steps):
        for name, kind, frame in zip(names, kinds, frames):
            np.testing.assert_array_equal(rust_layout(obs[name], kind), np.round(frame) if kind == "rgb" else frame)
        assert (r, te, tr) == (pytest.approx(reward, abs=0), term, trunc)


def test_a_study_file_config_gives_the_same_env_as_its_keywords():
    toml = """
[study]
name = "x"
steps = 10

[env]
kind = "highway"
episode_length = 50
traffic = { preset = "persistent", density = 12.0 }

[[modality]]
kind = "rgb"
height = 32
width = 32

[[modality]]
kind = "events"
height = 32
width = 32

[sac]
batch_size = 8
"""
    from_file = mmrl_highway.HighwayEnv(config=toml, condition="WetNoon")
    from_keywords = mmrl_highway.HighwayEnv(
        condition="WetNoon",
        modalities=["rgb", "events"],
        size=32,
        episode_length=50,
        traffic={"preset": "persistent", "density": 12.0},
    )
    assert from_file.resolved_config() == from_keywords.resolved_config()
    assert_same_obs(from_file.reset(seed=3)[0], from_keywords.reset(seed=3)[0])
    # A keyword replaces the file's key.
    assert mmrl_highway.HighwayEnv(config=toml, episode_length=20).episode_steps == 20


def test_episodes_end_with_gymnasiums_flags():
    env = mmrl_highway.HighwayEnv(modalities=["state"], episode_length=10, warmup_ticks=0)
    env.reset(seed=0)
    flags = [env.step(np.array([0.0, 0.5], np.float32))[2:4] for _ in range(10)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))
    # Steering hard off the road is a true termination, long before the horizon.
    env = mmrl_highway.HighwayEnv(modalities=["state"], episode_length=1000)
    env.reset(seed=0)
    for _ in range(1000):
        _, _, terminated, truncated, _ = env.step(np.array([1.0, 1.0], np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated


def test_every_condition_builds_and_custom_weathers_are_conditions():
    for condition in mmrl_highway.CONDITIONS:
        assert mmrl_highway.HighwayEnv(condition=condition, modalities=["state"]).condition == condition
    env = mmrl_highway.HighwayEnv(
        condition="Fog", weather={"Fog": {"fog_density": 60.0}}, modalities=["rgb"], size=32
    )
    assert env.condition == "Fog"
    env.reset(seed=0)


def test_float_frames_reach_numpy_without_a_copy_and_rgb_is_converted_once():
    env = mmrl_highway.HighwayEnv(modalities=["rgb", "events", "depth", "state"], size=32)
    obs, _ = env.reset(seed=0)
    for name in ["events", "depth", "state"]:
        # numpy did not allocate: the array is a view of the buffer the Rust env filled.
        assert not obs[name].flags.owndata and obs[name].base is not None, name
        assert obs[name].flags.c_contiguous, name
    assert obs["rgb"].flags.c_contiguous and obs["rgb"].dtype == np.uint8
