"""Policy steps/s of the whole GraspRefineEnv (metrics included) beside physics-only steps/s.

One line per (back-end, batch): env policy steps/s, the physics share (the same substeps without the
env), the metric share (eps_f, eps_tau, delta_cur, delta_task on recorded readouts) and the rest
(observation, episode logic), all measured in one run. Usage:

    .venv/bin/python bench/env.py --physics c --batch 64 256 1024 --steps 10
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv, _grasp_metrics


def timed(fn, *args, repeats: int = 1):
    out = fn(*args)
    jax.block_until_ready(out)
    start = time.perf_counter()
    for _ in range(repeats):
        out = fn(*args)
    jax.block_until_ready(out)
    return (time.perf_counter() - start) / repeats, out


def bench(physics: str, batch: int, steps: int) -> str:
    env = GraspRefineEnv(EnvConfig(num_envs=batch, physics=physics))
    state = jax.jit(env.reset)(jax.random.key(0))
    actions = jax.random.uniform(jax.random.key(1), (steps, batch, 9), minval=-0.3, maxval=0.3)

    @jax.jit
    def episode(state):
        def one(s, a):
            s = env.step(s, a)
            return s, s.data.readout

        return jax.lax.scan(one, state, actions)

    t_env, (_, readouts) = timed(episode, state)
    phys = env.physics
    n_chunk = env.substeps_per_chunk
    chunks = env.config.chunks_per_step

    @jax.jit
    def physics_only(data):
        def one(d, _):
            for _ in range(chunks):
                d = phys.step(d, d.ctrl, n_chunk)
            return d, None

        return jax.lax.scan(one, data, None, length=steps)[0]

    t_phys, _ = timed(physics_only, state.data)
    mass = jnp.full((batch,), 0.25)
    samples = env.config.reward_chunks  # metric evaluations per policy step

    @jax.jit
    def metrics_only(readouts):
        # the readouts recorded along the episode, each evaluated `samples` times
        def one(total, readout):
            for _ in range(samples):
                # a data dependence on the previous sample keeps XLA from merging the evaluations
                tiny = 1e-9 * jnp.tanh(total)
                moved = dataclasses.replace(
                    readout,
                    normal_world=readout.normal_world * (1.0 + tiny),
                    pos_world=readout.pos_world + tiny,
                )
                values = _grasp_metrics(moved, mass, 1.0, 4)
                total = total + sum(v.mean() for v in values.values())
            return total, None

        return jax.lax.scan(one, jnp.zeros(()), readouts)[0]

    t_metrics, _ = timed(metrics_only, readouts)
    substeps = steps * chunks * n_chunk
    return (
        f"physics={physics} B={batch} env_policy_steps/s={steps * batch / t_env:.0f} "
        f"env_physics_steps/s={substeps * batch / t_env:.0f} "
        f"physics_only_steps/s={substeps * batch / t_phys:.0f} "
        f"share_physics={t_phys / t_env:.2f} share_metrics={t_metrics / t_env:.2f} "
        f"share_rest={max(0.0, 1 - (t_phys + t_metrics) / t_env):.2f} "
        f"metric_grasps/s={steps * samples * batch / t_metrics:.0f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--physics", nargs="+", default=["c"], choices=("c", "warp", "mjx"))
    parser.add_argument("--batch", nargs="+", type=int, default=[64, 256])
    parser.add_argument("--steps", type=int, default=6, help="policy steps timed per run")
    args = parser.parse_args()
    print(f"# jax {jax.__version__} on {jax.devices()[0].platform}, {np.__name__} {np.__version__}")
    for physics in args.physics:
        for batch in args.batch:
            print(bench(physics, batch, args.steps), flush=True)


if __name__ == "__main__":
    main()
