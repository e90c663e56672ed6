"""Close and reopen, many envs in one process, Python threads, killed processes, the GIF writer."""

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import mmrl_highway

from conftest import assert_same_obs

KEYWORDS = dict(modalities=["rgb", "events", "depth"], size=32)


def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_close_and_reopen_gives_the_same_episode():
    env = mmrl_highway.HighwayEnv(**KEYWORDS)
    first = env.reset(seed=2)[0]
    env.close()
    env = mmrl_highway.HighwayEnv(**KEYWORDS)
    assert_same_obs(first, env.reset(seed=2)[0])
    env.close()


def test_many_envs_live_in_one_process_without_sharing_state():
    envs = [mmrl_highway.HighwayEnv(**KEYWORDS) for _ in range(40)]
    obs = [env.reset(seed=i % 4)[0] for i, env in enumerate(envs)]
    for i in range(4, 40):
        assert_same_obs(obs[i], obs[i % 4])
    for env in envs:
        env.step(np.array([0.0, 1.0], np.float32))
    # Stepping the others left env 0's next reset unchanged.
    assert_same_obs(envs[0].reset(seed=0)[0], obs[0])


@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="needs /proc")
def test_making_and_dropping_envs_does_not_grow_memory():
    def churn(k):
        for i in range(k):
            env = mmrl_highway.HighwayVectorEnv(num_envs=2, **KEYWORDS)
            env.reset(seed=i)
            env.step(np.zeros((2, 2), np.float32))
            env.close()
            del env

    churn(20)  # warm up allocator pools
    before, threads = rss_bytes(), len(os.listdir("/proc/self/task"))
    churn(200)
    grown = rss_bytes() - before
    assert grown < 64 * 2**20, f"RSS grew by {grown / 2**20:.1f} MiB over 200 vector envs"
    # Every worker thread was joined.
    assert len(os.listdir("/proc/self/task")) == threads


def test_a_closed_vector_env_refuses_and_a_dropped_one_joins_its_threads():
    threads = len(os.listdir("/proc/self/task"))
    envs = mmrl_highway.HighwayVectorEnv(num_envs=3, threads=3, modalities=["state"])
    assert len(os.listdir("/proc/self/task")) == threads + 3
    envs.reset(seed=0)
    envs.close()
    assert len(os.listdir("/proc/self/task")) == threads
    with pytest.raises(RuntimeError, match="closed"):
        envs.step(np.zeros((3, 2), np.float32))
    envs = mmrl_highway.HighwayVectorEnv(num_envs=2, threads=2, modalities=["state"])
    del envs
    assert len(os.listdir("/proc/self/task")) == threads


def test_python_threads_step_their_own_envs_as_they_would_alone():
    actions = np.tile(np.array([[0.1, 0.8]], np.float32), (30, 1))

    def run(seed):
        env = mmrl_highway.HighwayEnv(**KEYWORDS)
        out = [env.reset(seed=seed)[0]]
        out += [env.step(a)[0] for a in actions]
        return out

    expected = {s: run(s) for s in range(4)}
    results = {}
    threads = [threading.Thread(target=lambda s=s: results.__setitem__(s, run(s))) for s in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for s in range(4):
        for a, b in zip(results[s], expected[s]):
            assert_same_obs(a, b)


def test_one_env_shared_by_threads_is_never_corrupted():
    # Steps from four threads interleave, one at a time: the step count adds up and every
    # observation is whole. (An episode that ends makes the other threads' steps refuse.)
    env = mmrl_highway.HighwayEnv(modalities=["state"], episode_length=100000, crash_impulse=0.0)
    env.reset(seed=0)
    steps, errors = [], []

    def hammer():
        for _ in range(200):
            try:
                obs, *_ = env.step(np.array([0.0, 0.5], np.float32))
            except RuntimeError as e:
                errors.append(e)
                return
            assert obs["state"].shape == (4,) and np.isfinite(obs["state"]).all()
            steps.append(1)

    threads = [threading.Thread(target=hammer) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all("no episode is running" in str(e) for e in errors)
    assert len(steps) == 800 or errors
    assert len(steps) > 0
    env.reset(seed=1)
    env.step(np.zeros(2, np.float32))


def test_a_killed_process_stepping_a_vector_env_dies_at_once_and_leaves_no_files(tmp_path):
    script = (
        "import numpy as np, mmrl_highway, sys\n"
        "env = mmrl_highway.HighwayVectorEnv(num_envs=2, threads=2, modalities=['rgb','events','depth'], size=64)\n"
        "env.reset(seed=0)\n"
        "print('stepping', flush=True)\n"
        "while True:\n"
        "    env.step(np.zeros((2, 2), np.float32))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "stepping"
    time.sleep(0.3)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(timeout=10) == -signal.SIGKILL
    assert list(tmp_path.iterdir()) == []


def test_write_gif_writes_a_looping_gif_atomically(tmp_path):
    env = mmrl_highway.HighwayEnv(render_mode="rgb_array", **KEYWORDS)
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(5):
        env.step(np.array([0.0, 1.0], np.float32))
        frames.append(env.render())
    path = tmp_path / "drive.gif"
    mmrl_highway.write_gif(frames, path, fps=20)
    data = path.read_bytes()
    assert data[:6] == b"GIF89a" and data.count(b"\x21\xf9") == 6  # six graphic-control blocks
    assert [p.name for p in tmp_path.iterdir()] == ["drive.gif"]
    with pytest.raises(ValueError, match="not the size"):
        mmrl_highway.write_gif([frames[0], frames[0][:10]], tmp_path / "x.gif")


def test_a_closed_env_refuses_to_step_reset_or_render():
    # `step()` after `close()` used to return a step.
    env = mmrl_highway.HighwayEnv(modalities=["rgb"], size=32, render_mode="rgb_array")
    env.reset(seed=0)
    env.step([0.0, 0.5])
    env.close()
    for call in (lambda: env.step([0.0, 0.5]), lambda: env.reset(seed=1), env.render, lambda: env.condition):
        with pytest.raises(RuntimeError, match="the env is closed"):
            call()
    env.close()  # closing twice is fine
