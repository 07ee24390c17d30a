"""End-to-end training throughput and the projected wall time of the full study.

Runs the real study driver's jitted chunk (env steps, buffer writes, SAC updates) for M vmapped
models of one framework, and beside it the env steps alone and the SAC updates alone for the same
M models, all in one run. The chunk runs twice over, timed alternately: on the first device
alone and with the models split over every device (on a CPU one device per core,
`--cpu-devices`; Study.chunk_fn's shard_map). Prints one line per M: environment steps/s of
training on one device and on all, the env and learner shares of the one-device step, and the
projection for the study (280 models x 25,014 steps: 758 iterations of 3 envs x 11 steps) from
the faster layout. Usage:

    .venv/bin/python bench/train.py --models 4 28 --iters 2 --physics c
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from mjxgrasp.agent.sac import update
from mjxgrasp.devices import use_cpu_devices
from mjxgrasp.train.config import StudyConfig, config_from_dict
from mjxgrasp.train.study import EngineCache, Study

_STUDY = StudyConfig()
STUDY_MODELS = len(_STUDY.frameworks) * _STUDY.seeds
STUDY_STEPS = _STUDY.train_config().num_iters * _STUDY.train_freq


def measure(models: int, iters: int, physics: str, framework: str, rounds: int) -> str:
    config = config_from_dict(
        {
            "frameworks": framework,
            "seeds": models,
            "steps": _STUDY.train_freq * (iters + 4),
            "learning_starts": 32,
            "physics": physics,
        }
    )
    engines = EngineCache()  # both layouts share the envs and trainers (their chunks differ)
    one = Study(config, "/tmp/bench_train_unused", devices=jax.devices()[:1], engines=engines)
    split = Study(config, "/tmp/bench_train_unused", engines=engines)
    layouts = {"one device": one}
    if split.mesh() is not None:
        layouts[f"{len(split.devices)} devices"] = split
    ready = {}
    for name, study in layouts.items():
        chunk = study.chunk_fn(iters)
        states, _ = chunk(study.init_states())  # compile + learning starts
        ready[name] = (chunk, jax.block_until_ready(states))
    seconds = {name: [] for name in layouts}
    for _ in range(rounds):  # alternately, so drift on this noisy machine hits both alike
        for name, (chunk, states) in ready.items():
            start = time.perf_counter()
            jax.block_until_ready(chunk(states))
            seconds[name].append(time.perf_counter() - start)
    t_layout = {name: min(times) for name, times in seconds.items()}
    t_train = t_layout["one device"]
    study, states = one, ready["one device"][1]

    group = study.groups[0]
    env = group.env
    steps = iters * config.train_freq  # transitions per model
    vector_steps = iters * config.train_config().steps_per_iter

    @jax.jit
    def env_only(env_state):
        actions = jnp.zeros((models,) + (env.num_envs, env.action_size))

        def one(s, _):
            return jax.vmap(env.step)(s, actions), None

        return jax.lax.scan(one, env_state, None, length=vector_steps)[0]

    env_state = states[0].env_state
    jax.block_until_ready(env_only(env_state))
    start = time.perf_counter()
    jax.block_until_ready(env_only(env_state))
    t_env = time.perf_counter() - start

    sac = config.sac

    @jax.jit
    def learner_only(learner, buffer, keys):
        def one(carry, k):
            new, _ = jax.vmap(lambda ls, bs, ks: update(ls, bs, ks, sac))(carry, buffer, k)
            return new, None

        return jax.lax.scan(one, learner, keys)[0]

    keys = jax.random.split(jax.random.key(0), iters * models).reshape(iters, models)
    learner, buffer = states[0].learner, states[0].buffer
    jax.block_until_ready(learner_only(learner, buffer, keys))
    start = time.perf_counter()
    jax.block_until_ready(learner_only(learner, buffer, keys))
    t_learn = time.perf_counter() - start

    env_steps = steps * models
    rates = " ".join(
        f"train_env_steps/s[{name.replace(' ', '_')}]={env_steps / t:.0f}"
        for name, t in t_layout.items()
    )
    best = min(t_layout, key=t_layout.get)
    projected_h = STUDY_MODELS * STUDY_STEPS / (env_steps / t_layout[best]) / 3600.0
    return (
        f"framework={framework} physics={physics} models={models} {rates} "
        f"speedup={t_train / t_layout[best]:.2f} "
        f"share_env={t_env / t_train:.2f} share_learner={t_learn / t_train:.2f} (one device) "
        f"projected_full_study_h={projected_h:.1f} on {best} ({STUDY_MODELS} x {STUDY_STEPS:,} "
        "steps, linear in models)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", type=int, default=[4, 28])
    parser.add_argument("--iters", type=int, default=2, help="iterations (33 steps) timed")
    parser.add_argument("--physics", default="c", choices=("c", "warp", "mjx"))
    parser.add_argument("--framework", default="epsdelta-full")
    parser.add_argument("--rounds", type=int, default=2, help="timings per layout, best kept")
    parser.add_argument(
        "--cpu-devices", type=int, default=None, help="XLA host devices (default one per core)"
    )
    args = parser.parse_args()
    use_cpu_devices(args.cpu_devices)
    print(f"# jax {jax.__version__} on {jax.devices()[0].platform} x {jax.device_count()}")
    for models in args.models:
        print(measure(models, args.iters, args.physics, args.framework, args.rounds), flush=True)


if __name__ == "__main__":
    main()
