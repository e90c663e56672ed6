"""`HighwayVectorEnv`: N highways stepped together on Rust threads, a `gymnasium.vector.VectorEnv`."""

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _native
from ._request import request, seed_value
from ._spaces import action_space, observation_space


class HighwayVectorEnv(gym.vector.VectorEnv):
    """`num_envs` highways stepped on Rust threads with the GIL released.

    Takes `HighwayEnv`'s keywords, plus `num_envs` and `threads` (0: one per core). Follows
    gymnasium 1.x's `NEXT_STEP` autoreset: the step after a sub-env's episode ends resets it
    (its action ignored, reward 0, both flags False, its info masked out). `reset(seed=s)` seeds
    sub-env `i` with `s + i`, so sub-env `i` is exactly `HighwayEnv` reset with `s + i`.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs=1, threads=0, condition=None, modalities=None, size=None, config=None, **env):
        if config is not None and not isinstance(config, str):
            raise ValueError("config: must be a TOML text (str)")
        if isinstance(num_envs, bool) or not isinstance(num_envs, int):
            raise ValueError(f"num_envs: must be a whole number, got {num_envs!r}")
        if not 1 <= num_envs <= _native.MAX_ENVS:
            raise ValueError(f"num_envs: must be in 1..={_native.MAX_ENVS}, got {num_envs}")
        if isinstance(threads, bool) or not isinstance(threads, int) or not 0 <= threads < 2**32:
            raise ValueError(f"threads: must be a whole number in 0..2**32 (0: one per core), got {threads!r}")
        self._native = _native.NativeVectorEnv(request(env, modalities, condition, size), config, num_envs, threads)
        self.num_envs = num_envs
        self.single_observation_space = observation_space(self._native.spaces())
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None

    @property
    def threads(self):
        """The threads a step runs on."""
        return self._native.threads

    def reset(self, *, seed=None, options=None):
        """Reset every sub-env: `seed` an int (sub-env i gets seed + i), a list, or None."""
        if options:
            raise ValueError(f"options: the highway takes no reset options, got {sorted(options)}")
        if seed is None:
            seeds = None
        elif isinstance(seed, (list, tuple)):
            seeds = [seed_value(s, f"seed[{i}]") for i, s in enumerate(seed)]
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for {self.num_envs} envs")
        else:
            first = seed_value(seed)
            if first + self.num_envs - 1 >= 2**64:
                raise ValueError(
                    f"seed: sub-env i is reset with seed + i, so with {self.num_envs} envs the seed must be at most "
                    f"2**64 - {self.num_envs}, got {seed}; pass a list of seeds to choose each"
                )
            seeds = [first + i for i in range(self.num_envs)]
        super().reset(seed=seeds[0] if seeds else None)
        return self._native.reset(seeds), {}

    def close_extras(self, **kwargs):
        """Stop and join the worker threads and free the sub-envs."""
        self._native.close()

    def step(self, actions):
        """Step every sub-env with its row of `actions` (`[num_envs, 2]`)."""
        actions = np.ascontiguousarray(actions, dtype=np.float32)
        if actions.shape != (self.num_envs, 2):
            raise ValueError(f"actions: must be [{self.num_envs}, 2], got {list(actions.shape)}")
        return self._native.step(actions)
