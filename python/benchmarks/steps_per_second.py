"""Steps per second from Python: mmrl_highway's single env and vector env with RGB + events +
depth, and (when installed) highway-env's grayscale camera at the same size, in one sitting.

    python python/benchmarks/steps_per_second.py --seconds 5 --json out.json

The actions and resets follow `benches/env_step.rs` (steer sweeping +-0.02, throttle 0.5; a new
seed when an episode ends), so `cargo bench --bench env_step -- highway_step_rgb_events_depth`
measures the same work in Rust. Every number is the median of `--repeats` timed windows.
"""

import argparse
import json
import platform
import statistics
import time

import numpy as np


def action(k):
    return np.array([0.02 * ((k % 20) - 10) / 10.0, 0.5], dtype=np.float32)


def time_single(env, seconds, reset):
    """Env steps per second of one env over `seconds`."""
    k, steps = 0, 0
    reset(env, 0)
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(50):
            k += 1
            _, _, terminated, truncated, _ = env.step(action(k))
            if terminated or truncated:
                reset(env, k)
        steps += 50
    return steps / (time.perf_counter() - start)


def time_vector(envs, n, seconds):
    """Env steps per second (n per call) of a vector env over `seconds`."""
    envs.reset(seed=0)
    k, calls = 0, 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(25):
            k += 1
            envs.step(np.tile(action(k), (n, 1)))
        calls += 25
    return n * calls / (time.perf_counter() - start)


def median_of(repeats, f):
    return statistics.median(f() for _ in range(repeats))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=5.0, help="length of one timed window")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 128])
    parser.add_argument("--json", help="also write the results here")
    args = parser.parse_args()
    results = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(), "rows": []}

    def row(name, size, value):
        results["rows"].append({"env": name, "size": size, "steps_per_second": round(value, 1)})
        print(f"{name:60s} {size:4d} px {value:8.1f} steps/s", flush=True)

    import gymnasium as gym

    try:
        import mmrl_highway
    except ImportError:
        mmrl_highway = None
    try:
        import highway_env  # noqa: F401 - registers highway-v0
    except ImportError:
        highway_env = None

    for size in args.sizes:
        if mmrl_highway is not None:
            cameras = dict(modalities=["rgb", "events", "depth"], size=size)
            env = mmrl_highway.HighwayEnv(**cameras)
            row("mmrl_highway HighwayEnv, rgb+events+depth", size,
                median_of(args.repeats, lambda: time_single(env, args.seconds, lambda e, k: e.reset(seed=k))))
            for n, threads in [(2, 1), (2, 2), (4, 2)]:
                envs = mmrl_highway.HighwayVectorEnv(num_envs=n, threads=threads, **cameras)
                row(f"mmrl_highway HighwayVectorEnv N={n} threads={threads}, rgb+events+depth", size,
                    median_of(args.repeats, lambda: time_vector(envs, n, args.seconds)))
        if highway_env is not None:
            for name in ["highway-v0", "highway-fast-v0"]:
                config = {
                    "observation": {
                        "type": "GrayscaleObservation",
                        "observation_shape": (size, size),
                        "stack_size": 1,
                        "weights": [0.2989, 0.5870, 0.1140],
                    },
                    "action": {"type": "ContinuousAction"},
                    "lanes_count": 4,
                    "simulation_frequency": 20,
                    "policy_frequency": 20,
                }
                env = gym.make(name, config=config)
                row(f"highway-env {name} GrayscaleObservation (1 frame)", size,
                    median_of(args.repeats, lambda: time_single(env, args.seconds, lambda e, k: e.reset(seed=k))))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)


if __name__ == "__main__":
    main()
