"""stable-baselines3 SAC update rate (torch CPU), run by bench/sac.py inside .venv-bench.

Same networks (256-256 ReLU actor, twin critics), batch 64 and hyper-parameters as the thesis.
Prints one JSON line: {"sb3_updates_per_s": ..., "versions": ...}.
"""

import json
import sys
import time

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch
from stable_baselines3 import SAC


class Dummy(gym.Env):
    """Observation 70, action 9 in [-1, 1]; only its spaces are used (the buffer is pre-filled)."""

    def __init__(self, obs_size: int, act_size: int) -> None:
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (obs_size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (act_size,), np.float32)

    def reset(self, seed=None, options=None):
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape, np.float32), 0.0, False, False, {}


def main(obs_size: int, act_size: int, n_steps: int) -> None:
    model = SAC(
        "MlpPolicy",
        Dummy(obs_size, act_size),
        learning_rate=1e-4,
        buffer_size=5000,
        learning_starts=100,
        batch_size=64,
        tau=1e-4,
        gamma=0.99,
        train_freq=32,
        gradient_steps=32,
        ent_coef=0.01,
        device="cpu",
        seed=0,
    )
    rng = np.random.default_rng(0)
    buf = model.replay_buffer
    for _ in range(2000):
        buf.add(
            rng.normal(size=(1, obs_size)).astype(np.float32),
            rng.normal(size=(1, obs_size)).astype(np.float32),
            rng.uniform(-1, 1, size=(1, act_size)).astype(np.float32),
            rng.normal(size=(1,)).astype(np.float32),
            np.zeros(1, bool),
            [{}],
        )
    model._setup_learn(10, None)
    # torch's default (one thread per core) suffers most on a shared machine: report the best.
    rates = {}
    for threads in sorted({1, torch.get_num_threads()}):
        torch.set_num_threads(threads)
        model.train(gradient_steps=32, batch_size=64)  # warm-up
        t0 = time.perf_counter()
        model.train(gradient_steps=n_steps, batch_size=64)
        rates[threads] = n_steps / (time.perf_counter() - t0)
    versions = {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__}
    best = max(rates, key=rates.get)
    out = {"sb3_updates_per_s": rates[best], "threads": best, "by_threads": rates}
    print(json.dumps({**out, "versions": versions}))


if __name__ == "__main__":
    main(int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]))
