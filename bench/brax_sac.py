"""brax's SAC (flax / optax) against ours on GraspRefineEnv: the same env, settings and env steps.

Both train `--seeds` models of the epsdelta-full framework for `--steps` env steps each (3 envs
per model, MuJoCo C), then every model is evaluated on the project's 240-case suite
(mjxgrasp/data/test_suite.csv) and on a fresh suite drawn from `--fresh-seed`. brax's trainer takes
one model per call (its seeds run one after another, each compiled anew); ours trains all seeds
in one vmapped program. Printed, one line each: training env steps/s after compilation (brax's
own `training/sps` of its later epochs; ours timed over chunks after the first) per model and in
aggregate, the wall time with compilation, and the success (sustained holding) per object type.

Settings shared where brax has them: batch 64, two hidden layers of 256, learning rate 1e-4,
gamma 0.99, tau 1e-4, replay of every step, learning starts after 100 steps per model, one
gradient step per env transition (brax: 3 per step of its 3 envs; ours 32 per 33). brax's SAC
learns its entropy coefficient (no fixed value); ours keeps the thesis's 0.01. Usage:

    .venv/bin/python bench/brax_sac.py --steps 3000 --seeds 4
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.data import default_suite_path
from mjxgrasp.env import EnvConfig, GraspRefineEnv, jax_compat, wrap_for_brax_training
from mjxgrasp.env import cases as case_lib
from mjxgrasp.evaluate.runner import ModelGroup, evaluate_groups, trained_policy
from mjxgrasp.train.config import config_from_dict
from mjxgrasp.train.study import Study

SUITE = str(default_suite_path())
LEARNING_STARTS = 100
CHUNK_ITERS = 5


def success_by_type(table: dict) -> str:
    held = table["sustained_holding"]
    kinds = [k for k in case_lib.OBJECT_TYPES if np.any(table["object_type"] == k)]
    parts = [f"{k} {100 * held[table['object_type'] == k].mean():.1f}" for k in kinds]
    return " / ".join(parts) + f" (all {100 * held.mean():.1f}) %"


def train_ours(steps: int, seeds: int):
    config = config_from_dict(
        {
            "frameworks": "epsdelta-full",
            "seeds": seeds,
            "steps": steps,
            "learning_starts": LEARNING_STARTS,
            "physics": "c",
        }
    )
    study = Study(config, "/tmp/bench_brax_sac_unused", devices=jax.devices()[:1])
    started = time.perf_counter()
    states = study.init_states()
    total = study.num_iters
    first = study.chunk_fn(CHUNK_ITERS)
    states, _ = first(states)
    jax.block_until_ready(states)
    done = CHUNK_ITERS
    timed_iters, timed_seconds = 0, 0.0
    while done < total:
        n = min(CHUNK_ITERS, total - done)
        chunk = study.chunk_fn(n)
        t = time.perf_counter()
        states, _ = chunk(states)
        jax.block_until_ready(states)
        if n == CHUNK_ITERS:  # a shorter last chunk compiles: not timed
            timed_iters += n
            timed_seconds += time.perf_counter() - t
        done += n
    wall = time.perf_counter() - started
    per_model = timed_iters * study.steps_per_iter * config.envs_per_model / timed_seconds
    env_config = config.env_config("epsdelta-full")
    group = ModelGroup("ours", np.arange(seeds), env_config, states[0].learner.actor)
    return per_model, wall, group, None


def train_brax(steps: int, seeds: int):
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as sac

    env = GraspRefineEnv(EnvConfig(num_envs=3, physics="c"))
    length = env.config.episode_length
    rates, params_per_seed, make_policy = [], [], None
    started = time.perf_counter()
    for seed in range(seeds):
        seen = []
        with jax_compat():  # brax's trainers call jax.device_put_replicated
            make_policy, params, _ = sac.train(
                environment=env,
                wrap_env_fn=wrap_for_brax_training,
                episode_length=length,
                num_timesteps=steps,
                num_envs=3,
                num_eval_envs=3,
                batch_size=64,
                learning_rate=1e-4,
                discounting=0.99,
                tau=1e-4,
                min_replay_size=LEARNING_STARTS,
                max_replay_size=steps,
                grad_updates_per_step=3,
                network_factory=functools.partial(
                    sac_networks.make_sac_networks, hidden_layer_sizes=(256, 256)
                ),
                num_evals=4,
                deterministic_eval=True,
                seed=seed,
                progress_fn=lambda step, m, seen=seen: seen.append(dict(m)),
            )
        later = [float(m["training/sps"]) for m in seen if "training/sps" in m][1:]
        rates.append(statistics.median(later) if later else float("nan"))
        print(
            f"#   brax-sac seed {seed}: {rates[-1]:.0f} env steps/s after compilation, "
            f"{time.perf_counter() - started:.0f} s so far",
            flush=True,
        )
        params_per_seed.append(params)
    wall = time.perf_counter() - started
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *params_per_seed)

    def policy(actor, obs, key):
        return make_policy(actor, deterministic=True)(obs, key)[0]

    group = ModelGroup("brax-sac", np.arange(seeds), env.config, stacked)
    return statistics.median(rates), wall, group, policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="env steps per model")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--fresh-seed", type=int, default=20261216, help="seed of the fresh suite")
    args = parser.parse_args()
    print(f"# jax {jax.__version__}, {args.seeds} seeds x {args.steps} env steps, MuJoCo C")
    suites = {
        "suite": case_lib.load_cases(SUITE),
        "fresh": case_lib.generate_test_suite(seed=args.fresh_seed),
    }
    for name, trainer in (("ours", train_ours), ("brax-sac", train_brax)):
        per_model, wall, group, policy = trainer(args.steps, args.seeds)
        aggregate = per_model * (args.seeds if name == "ours" else 1)
        line = (
            f"{name}: train_env_steps/s per model {per_model:.0f}, aggregate {aggregate:.0f} "
            f"({'all seeds at once' if name == 'ours' else 'one seed at a time'}); "
            f"wall {wall:.0f} s with compilation"
        )
        for suite, cases in suites.items():
            table = evaluate_groups(
                [group], cases, policy if policy is not None else trained_policy, physics="c"
            )
            line += f"; {suite} {success_by_type(table)}"
        print(line, flush=True)


if __name__ == "__main__":
    main()
