"""Peak memory of a study configuration: the whole training state of every model, resident.

Builds the real study driver for a configuration (default: the thesis's full study, 7 frameworks
x 40 seeds x 25,000 steps, replay buffers sized to the steps), initialises every model and runs
one jitted iteration (32 env steps and 32 SAC updates per model), then prints one line: the bytes
of the training state by part (replay buffers, learners, environments) and the process's peak
resident memory. Usage:

    .venv/bin/python bench/memory.py --preset study --physics c
"""

from __future__ import annotations

import argparse
import resource
import time

import jax

from mjxgrasp.train.config import config_from_dict, preset
from mjxgrasp.train.study import Study


def tree_bytes(tree) -> int:
    return sum(int(x.size) * x.dtype.itemsize for x in jax.tree.leaves(tree) if hasattr(x, "size"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="study")
    parser.add_argument("--physics", default="c")
    args = parser.parse_args()
    base = preset(args.preset)
    config = config_from_dict({"physics": args.physics, "chunk_iters": 1}, base)
    started = time.perf_counter()
    study = Study(config, "/tmp/bench_memory_unused")
    states = study.init_states()
    states, _ = study.chunk_fn(1)(states)
    jax.block_until_ready(states)
    parts = {
        "buffer": sum(tree_bytes(s.buffer) for s in states),
        "learner": sum(tree_bytes(s.learner) for s in states),
        "env": sum(tree_bytes(s.env_state) for s in states),
    }
    total = tree_bytes(states)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    models = len(config.frameworks) * config.seeds
    gb = 1e9
    print(
        f"memory preset={args.preset} models={models} steps={config.steps} "
        f"capacity={config.train_config().capacity} physics={args.physics}: state "
        f"{total / gb:.2f} GB (buffers {parts['buffer'] / gb:.2f}, learners "
        f"{parts['learner'] / gb:.2f}, envs {parts['env'] / gb:.3f}); peak RSS "
        f"{peak / gb:.2f} GB; {time.perf_counter() - started:.0f} s",
        flush=True,
    )


if __name__ == "__main__":
    main()
