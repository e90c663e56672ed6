"""`HighwayEnv`: mmrl's driving simulator as a `gymnasium.Env`."""

import gymnasium as gym
import numpy as np

from . import _native
from ._request import action_array, request, seed_value
from ._spaces import action_space, observation_space


class HighwayEnv(gym.Env):
    """A four-lane highway with traffic, CARLA's weathers and RGB / event / depth cameras.

    Keywords (the names of a study file's tables; every one is checked in Rust and a bad value
    raises `ValueError` naming its TOML path and what is allowed):

    - `condition`: a weather (`mmrl_highway.CONDITIONS`: CARLA's presets, the extreme ones,
      `Dynamic`) or a custom one defined in `weather={"Name": {...}}`; default `ClearNoon`.
    - `modalities`: kinds (`"rgb"`, `"events"`, `"depth"`, `"state"`) or `[[modality]]` tables as
      dicts, e.g. `{"kind": "events", "representation": "polarity"}` or
      `{"kind": "state", "vehicles": 5}`; default one `rgb` camera.
    - `size`: height and width of every camera that sets neither (default 128, the study files').
    - `config`: a TOML text with `[env]` and `[[modality]]` (a whole study file is accepted; its
      training tables are ignored); keywords replace its keys.
    - any `[env]` key: `episode_length`, `action_repeat`, `traffic`, `cars`, `reward`,
      `speed_limit`, `crash_impulse`, `weather`, `dynamic`, `camera`, `dvs`, `road`, ...
    - `render_mode="rgb_array"`: `render()` returns the cameras side by side.

    Observations are a dict: RGB `uint8 [H, W, 3]`, events `float32 [C, H, W]` (C voxel bins, or
    2 polarity counts), depth `float32 [H, W, 1]` in metres, state `float32 [D]`.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, condition=None, modalities=None, size=None, config=None, render_mode=None, **env):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: must be None or 'rgb_array', got {render_mode!r}")
        if config is not None and not isinstance(config, str):
            raise ValueError("config: must be a TOML text (str)")
        self._native = _native.NativeEnv(request(env, modalities, condition, size), config, render_mode is not None)
        self.render_mode = render_mode
        self.observation_space = observation_space(self._native.spaces())
        self.action_space = action_space()
        if render_mode is not None and not any(d[1] != "state" for d in self._native.spaces()):
            raise ValueError("render_mode: 'rgb_array' draws the cameras; add an rgb, events or depth modality")

    @property
    def condition(self):
        """The weather condition."""
        return self._open().condition

    @property
    def episode_steps(self):
        """Agent steps before truncation."""
        return self._open().episode_steps

    def resolved_config(self):
        """The `[env]` table (TOML) with every value the env uses."""
        return self._open().resolved_config()

    def _open(self):
        """The native env; raises once `close()` has been called."""
        if self._native is None:
            raise RuntimeError("the env is closed: make a new one (gymnasium.make) to go on")
        return self._native

    def close(self):
        """Free the simulator; later `reset`, `step` and `render` raise. Closing twice is fine."""
        self._native = None
        super().close()

    def reset(self, *, seed=None, options=None):
        """Start an episode: with `seed`, the Rust env's episode of that seed."""
        native = self._open()
        seed = seed_value(seed)
        if options:
            raise ValueError(f"options: the highway takes no reset options, got {sorted(options)}")
        super().reset(seed=seed)
        obs = native.reset(seed)
        return obs, {}

    def step(self, action):
        """Apply `[steer, throttle_brake]` for one agent step (`action_repeat` ticks)."""
        native = self._open()
        action = action_array(action)
        return native.step(action)

    def render(self):
        """The image modalities of the last observation side by side, or None."""
        native = self._open()
        if self.render_mode != "rgb_array":
            return None
        return native.render()
