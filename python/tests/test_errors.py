"""Every bad keyword raises ValueError naming its TOML path and, where there is a list, the allowed values."""

import gymnasium as gym
import numpy as np
import pytest

import mmrl_highway

CASES = [
    (dict(episode_lenght=10), r"env\.episode_lenght: unknown field `episode_lenght`, expected one of .*`episode_length`"),
    (dict(traffic={"preset": "rush"}), r"env\.traffic\.preset: unknown variant `rush`, expected `persistent` or `released`"),
    (dict(traffic={"density": "high"}), r"env\.traffic\.density: invalid type"),
    (dict(episode_length=0), r"env\.episode_length: must be at least 1"),
    (dict(action_repeat=0), r"env\.action_repeat: must be a whole number of ticks in 1\.\.=100"),
    (dict(reward={"collision": -1.0}), r"env\.reward\.collision: must be a number >= 0"),
    (dict(reward={"colission": 1.0}), r"env\.reward\.colission: unknown field .*`collision`"),
    (dict(speed_limit=float("nan")), r"env\.speed_limit: must be a finite number"),
    (dict(cars=None), r"env\.cars: None has no TOML value"),
    (dict(kind="dmc"), r"env\.kind: this package provides `highway`"),
    (dict(condition="Foggy"), r"condition: unknown weather `Foggy`; expected one of: ClearNoon, .*Dynamic"),
    (dict(condition=3), r"condition: must be a string"),
    (dict(modalities=[]), r"modalities: needs at least one of `rgb`, `events`, `depth`, `state`"),
    (dict(modalities=["lidar"]), r"modality\[0\]\.kind: unknown modality `lidar`; the highway renders `rgb`, `events`, `depth`, `state`"),
    (dict(modalities=[{"height": 32}]), r"modality\[0\]: needs a `kind`"),
    (dict(modalities=["rgb", {"kind": "events", "representation": "voxels"}]), r"modality\[1\]\.representation: unknown variant `voxels`, expected `voxel` or `polarity`"),
    (dict(modalities=[{"kind": "rgb", "stack": 3}]), r"modality\[0\]\.stack: must be 1 here .*FrameStackObservation"),
    (dict(modalities=[{"kind": "events", "bins": 0}]), r"modality\[0\]\.bins: must be in 1\.\.=64"),
    (dict(modalities=[{"kind": "depth", "max_range": 0.0}]), r"modality\[0\]\.max_range: must be a positive number"),
    (dict(modalities=["rgb", "rgb"]), r"modality\[1\]: the name `rgb` is already modality\[0\]'s"),
    (dict(modalities=["rgb", {"kind": "depth", "height": 64, "width": 64}], size=32), r"all cameras share one render"),
    (dict(modalities=[{"kind": "state", "dim": 3}]), r"modality `state`: highway's state vector .* has 4 values"),
    (dict(size=16), r"the driving cameras render at least 32x32, got 16x16"),
    (dict(size=0), r"size: must be a positive whole number"),
    (dict(render_mode="human"), r"render_mode: must be None or 'rgb_array'"),
    (dict(render_mode="rgb_array", modalities=["state"]), r"render_mode: 'rgb_array' draws the cameras"),
    (dict(config="[env\nkind = 1"), r"config: TOML parse error"),
    (dict(config="[sensors]\nx = 1"), r"config: unknown table `sensors`; the env reads `\[env\]`, `\[\[modality\]\]`"),
    (dict(config="[env]\nkind = \"highway\"\nlanes = 3\n"), r"env\.lanes: unknown field `lanes`"),
    (dict(weather={"ClearNoon": {}}), r"env\.weather\.ClearNoon: is a built-in condition"),
    (dict(dynamic={"speed": object()}), r"env\.dynamic\.speed: object has no TOML value"),
]


@pytest.mark.parametrize("keywords,message", CASES, ids=[next(iter(k)) + str(i) for i, (k, _) in enumerate(CASES)])
def test_bad_keywords_raise_value_error_naming_them(keywords, message):
    with pytest.raises(ValueError, match=message):
        mmrl_highway.HighwayEnv(**keywords)
    if "render_mode" not in keywords:  # gym.make wraps "human" in its own HumanRendering
        with pytest.raises(ValueError, match=message):
            gym.make(mmrl_highway.ENV_ID, **keywords)
        with pytest.raises(ValueError, match=message):
            gym.make_vec(mmrl_highway.ENV_ID, num_envs=2, **keywords)


def test_bad_seeds_and_actions_raise_value_error():
    env = mmrl_highway.HighwayEnv(modalities=["state"])
    with pytest.raises(ValueError, match="seed: must be a whole number in 0..2\\*\\*64"):
        env.reset(seed=-1)
    env.reset(seed=np.int64(3))
    with pytest.raises(ValueError, match=r"\(2 numbers\), got 3 numbers"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step([np.inf, 0.0])
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"x": 1})


@pytest.mark.parametrize(
    "make",
    [
        lambda: gym.make(mmrl_highway.ENV_ID, size=10**6),
        lambda: mmrl_highway.HighwayEnv(modalities=[{"kind": "depth", "height": 10**6, "width": 10**6}]),
        lambda: gym.make_vec(mmrl_highway.ENV_ID, num_envs=2, size=10**6),
        # Each env fits, all of them do not: the check counts every sub-env.
        lambda: gym.make_vec(mmrl_highway.ENV_ID, num_envs=1024, size=4096),
    ],
    ids=["make", "env", "make_vec", "many_envs"],
)
def test_an_impossible_camera_size_is_a_value_error_not_an_abort(make):
    # `size=10**6` used to abort the interpreter (a 16 TB allocation): the CLI's memory check.
    with pytest.raises(ValueError, match=r"size: the `(rgb|depth)` camera's \d+ x \d+ pixels need about .* GiB per env .* x \d+ env\(s\), more than the .* available"):
        make()


def test_none_and_non_numbers_are_not_actions():
    env = mmrl_highway.HighwayEnv(modalities=["state"])
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: None is not an action; an action is \[steer, throttle_brake\]"):
        env.step(None)
    with pytest.raises(ValueError, match=r"action: an action is \[steer, throttle_brake\] \(2 numbers\), got 'left'"):
        env.step("left")


def test_vector_env_counts_and_seeds_out_of_range_are_value_errors():
    for n in (-1, 0, 1025, 2**70):
        with pytest.raises(ValueError, match=r"num_envs: must be in 1\.\.=1024"):
            gym.make_vec(mmrl_highway.ENV_ID, num_envs=n, modalities=["state"])
    with pytest.raises(ValueError, match=r"threads: must be a whole number in 0\.\.2\*\*32"):
        mmrl_highway.HighwayVectorEnv(num_envs=2, threads=2**70, modalities=["state"])
    envs = gym.make_vec(mmrl_highway.ENV_ID, num_envs=3, modalities=["state"])
    # Sub-env i gets seed + i: 2**64 - 1 + 2 does not fit, and said so only as "int too big".
    with pytest.raises(ValueError, match=r"seed: sub-env i is reset with seed \+ i, so with 3 envs the seed must be at most 2\*\*64 - 3"):
        envs.reset(seed=2**64 - 1)
    obs, _ = envs.reset(seed=2**64 - 3)
    assert obs["state"].shape[0] == 3
    envs.close()
