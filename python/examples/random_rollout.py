"""A random agent drives one episode; its cameras side by side are written as a GIF.

    python python/examples/random_rollout.py --condition HardRainNight --size 96 --out drive.gif
"""

import argparse

import gymnasium as gym
import numpy as np

import mmrl_highway


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--condition", default="ClearNoon", choices=mmrl_highway.CONDITIONS)
    parser.add_argument("--size", type=int, default=96, help="camera height and width in pixels")
    parser.add_argument("--steps", type=int, default=200, help="most steps to record")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="random_rollout.gif")
    args = parser.parse_args()

    env = gym.make(
        mmrl_highway.ENV_ID,
        condition=args.condition,
        modalities=["rgb", "events", "depth"],
        size=args.size,
        render_mode="rgb_array",
    )
    obs, info = env.reset(seed=args.seed)
    rng = np.random.default_rng(args.seed)
    frames, total, distance = [env.render()], 0.0, 0.0
    for step in range(args.steps):
        # Mostly throttle, a little steering noise: a random agent that moves.
        action = np.array([rng.normal(0.0, 0.15), rng.uniform(0.2, 1.0)], dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(env.render())
        total += reward
        distance += info["distance"]
        if terminated or truncated:
            break
    mmrl_highway.write_gif(frames, args.out, fps=env.metadata["render_fps"])
    end = "terminated" if terminated else "truncated" if truncated else "still running"
    print(
        f"{args.condition}: {step + 1} steps ({end}), return {total:.2f}, {distance:.1f} m driven; "
        f"{len(frames)} frames of {frames[0].shape[1]}x{frames[0].shape[0]} -> {args.out}"
    )


if __name__ == "__main__":
    main()
