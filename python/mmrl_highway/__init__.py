"""mmrl's driving simulator as a gymnasium env.

    import gymnasium as gym
    import mmrl_highway  # registers "mmrl/Highway-v0"

    env = gym.make("mmrl/Highway-v0", modalities=["rgb", "events", "depth"], size=64, condition="WetNight")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

`gym.make_vec("mmrl/Highway-v0", num_envs=N, ...)` gives a `HighwayVectorEnv` stepped on Rust
threads. The distribution is `mmrl-highway` (`pip install ./python` from the repository).
"""

import gymnasium as gym

from ._native import conditions as _conditions
from ._native import write_gif
from .env import HighwayEnv
from .vector import HighwayVectorEnv

__all__ = ["CONDITIONS", "ENV_ID", "HighwayEnv", "HighwayVectorEnv", "write_gif"]
__version__ = "0.1.0"

#: The condition names without custom weathers: CARLA's presets, the extreme ones and `Dynamic`.
CONDITIONS = tuple(_conditions())

#: The gymnasium id the package registers.
ENV_ID = "mmrl/Highway-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="mmrl_highway.env:HighwayEnv",
        vector_entry_point="mmrl_highway.vector:HighwayVectorEnv",
    )
