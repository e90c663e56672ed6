"""Observation spaces from the Rust side's description of the modalities."""

import numpy as np
from gymnasium import spaces


def observation_space(description):
    """A `Dict` of `Box`es, one per modality in observation order."""
    boxes = {}
    for name, _kind, dtype, shape, low, high in description:
        dtype = np.dtype(dtype)
        if dtype == np.uint8:
            boxes[name] = spaces.Box(low=int(low), high=int(high), shape=tuple(shape), dtype=np.uint8)
        else:
            boxes[name] = spaces.Box(low=np.float32(low), high=np.float32(high), shape=tuple(shape), dtype=dtype)
    return spaces.Dict(boxes)


def action_space():
    """`[steer, throttle_brake]` in [-1, 1]."""
    return spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)
