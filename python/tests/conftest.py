"""Shared helpers of the mmrl_highway tests."""

import numpy as np
import pytest


def rust_layout(obs_value, kind):
    """A gymnasium observation of `kind` back in the Rust env's own layout (flat, [C, H, W])."""
    if kind == "rgb":
        return np.transpose(obs_value, (2, 0, 1)).astype(np.float32).ravel()
    return np.asarray(obs_value, dtype=np.float32).ravel()


def assert_same_obs(a, b):
    """Two observation dicts equal key for key, value for value (exact)."""
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.fixture
def actions():
    """A fixed sequence of 60 actions: accelerate, with a slow weave."""
    t = np.arange(60, dtype=np.float32)
    return np.stack([0.3 * np.sin(t / 7.0), 0.6 + 0.0 * t], axis=1).astype(np.float32)
