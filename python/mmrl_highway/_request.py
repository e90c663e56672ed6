"""The keywords of `HighwayEnv` / `HighwayVectorEnv` as the request the Rust side checks.

Everything is checked in Rust against the same tables as a study file's `[env]` and
`[[modality]]`; this module only turns Python values into JSON.
"""

import json
import math
import numbers

import numpy as np


def _plain(value, place):
    """`value` with numpy scalars and tuples made plain, refusing what TOML cannot hold."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{place}: must be a finite number, got {value}")
        return value
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ValueError(f"{place}: keys must be strings, got {k!r}")
            out[k] = _plain(v, f"{place}.{k}")
        return out
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{place}[{i}]") for i, v in enumerate(value)]
    raise ValueError(f"{place}: {type(value).__name__} has no TOML value (use numbers, strings, lists and dicts)")


def request(env, modalities, condition, size):
    """The JSON request: `env` keywords (`[env]` keys), modalities, condition, image size."""
    if condition is not None and not isinstance(condition, str):
        raise ValueError(f"condition: must be a string, got {condition!r}")
    if size is not None and (isinstance(size, bool) or not isinstance(size, numbers.Integral) or size < 1):
        raise ValueError(f"size: must be a positive whole number of pixels, got {size!r}")
    if isinstance(modalities, str):
        modalities = [modalities]
    body = {
        "env": {k: _plain(v, f"env.{k}") for k, v in env.items()},
        "modalities": None if modalities is None else [_plain(m, f"modality[{i}]") for i, m in enumerate(modalities)],
        "condition": condition,
        "size": None if size is None else int(size),
    }
    return json.dumps(body)


def seed_value(seed, place="seed"):
    """A reset seed as a Python int in 0..2**64, or None."""
    if seed is None:
        return None
    if isinstance(seed, np.generic):
        seed = seed.item()
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**64:
        raise ValueError(f"{place}: must be a whole number in 0..2**64, got {seed!r}")
    return int(seed)


def action_array(action, place="action"):
    """`action` as a flat float32 array, refusing what is not numbers (None, strings, objects)."""
    if action is None:
        raise ValueError(f"{place}: None is not an action; an action is [steer, throttle_brake] (2 numbers)")
    try:
        array = np.asarray(action, dtype=np.float32)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{place}: an action is [steer, throttle_brake] (2 numbers), got {action!r} ({e})") from None
    return array.reshape(-1)
