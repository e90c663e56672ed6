"""Train an off-the-shelf agent (Stable-Baselines3's SAC) on the highway's `state` modality.

Needs `pip install stable-baselines3` (which brings PyTorch; not a dependency of mmrl-highway).
The state is the ego's `[speed / 30, lane offset, heading error, wheel angle]` plus, with
`--vehicles N`, the N nearest cars; the observation dict is flattened for SB3's MlpPolicy.

    python python/examples/train_sb3_state.py --steps 20000 --vehicles 4

Prints the mean return and distance of greedy evaluation episodes before and after training.
"""

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import mmrl_highway


def evaluate(model, env, episodes, seed):
    """Mean return and distance (m) of `episodes` deterministic episodes; model None: zero actions."""
    returns, distances = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        done, total, distance = False, 0.0, 0.0
        while not done:
            action = np.zeros(2, np.float32) if model is None else model.predict(obs, deterministic=True)[0]
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            distance += info["distance"]
            done = terminated or truncated
        returns.append(total)
        distances.append(distance)
    return float(np.mean(returns)), float(np.mean(distances))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20000, help="SAC environment steps")
    parser.add_argument("--vehicles", type=int, default=4, help="nearest cars in the state")
    parser.add_argument("--episode-length", type=int, default=500, help="simulator ticks per episode (20 Hz)")
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the result to this file")
    args = parser.parse_args()
    try:
        from stable_baselines3 import SAC
    except ImportError:
        raise SystemExit("this example needs Stable-Baselines3: pip install stable-baselines3")

    def make():
        env = gym.make(
            mmrl_highway.ENV_ID,
            modalities=[{"kind": "state", "vehicles": args.vehicles}],
            episode_length=args.episode_length,
        )
        return gym.wrappers.FlattenObservation(env)

    env, eval_env = make(), make()
    before = evaluate(None, eval_env, args.eval_episodes, 10_000)
    model = SAC("MlpPolicy", env, seed=args.seed, verbose=0, learning_starts=1000)
    start = time.time()
    model.learn(total_timesteps=args.steps, progress_bar=False)
    minutes = (time.time() - start) / 60
    after = evaluate(model, eval_env, args.eval_episodes, 10_000)
    result = {
        "agent": "stable_baselines3.SAC MlpPolicy (defaults, learning_starts=1000)",
        "steps": args.steps,
        "vehicles": args.vehicles,
        "episode_length_ticks": args.episode_length,
        "eval_episodes": args.eval_episodes,
        "zero_action": {"return": before[0], "distance_m": before[1]},
        "trained": {"return": after[0], "distance_m": after[1]},
        "train_minutes": minutes,
    }
    print(json.dumps(result, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
