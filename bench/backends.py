"""Physics steps/s of the traced back-ends (MJX-JAX and MJX-Warp) at large batches, one run.

Usage: .venv/bin/python bench/backends.py [--physics mjx warp] [--batch 1024 4096 16384]
       [--steps 8]

Every env starts in a grasp: the hand at the ground-truth pose with its fingers closed on the
object (equal thirds of cuboids, cylinders and spheres, sizes and masses drawn from the training
ranges) and is stepped under a squeezing command, so contacts and constraints are those of the
study. Prints one line per (back-end, B): physics steps x envs per second of a jitted fori_loop of
`steps` control steps x 4 substeps (compile excluded, best of 2), the compile time, and the
device. Meant for a GPU (bench/gpu.sh); on a CPU use small batches.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from mjxgrasp.env.cases import sample_objects
from mjxgrasp.env.grasp_script import object_ground_truth
from mjxgrasp.physics import make_physics
from mjxgrasp.scene import SceneConfig

NSUB = 4  # physics steps per control step


def grasp_state(ph) -> tuple:
    """(state, ctrl): the hand at the ground-truth pose, fingers closed on the objects (contacts
    as in a grasp), commanded to squeeze."""
    b = ph.batch_size
    obj = sample_objects(jax.random.PRNGKey(0), ph.types)
    goal = object_ground_truth(ph, obj)
    state = ph.init(obj, goal, finger_pos=jnp.full((b, 3), 0.9))
    return state, jnp.concatenate([goal, jnp.full((b, 3), 1.5)], -1)


def bench(physics: str, batch: int, steps: int) -> str:
    # MJX-JAX ignores the no-slip setting with a warning; both run the study's scene otherwise
    ph = make_physics(SceneConfig(), batch, physics)
    state, ctrl = grasp_state(ph)
    run = jax.jit(lambda s: jax.lax.fori_loop(0, steps, lambda _, x: ph.step(x, ctrl, NSUB), s))
    start = time.perf_counter()
    out = jax.block_until_ready(run(state))
    compile_s = time.perf_counter() - start
    best = float("inf")
    for _ in range(2):
        start = time.perf_counter()
        out = jax.block_until_ready(run(state))
        best = min(best, time.perf_counter() - start)
    finite = bool(jnp.isfinite(ph.sense(out).obj_pos).all())
    return (
        f"physics={physics} B={batch} steps/s={batch * steps * NSUB / best:.0f} "
        f"compile_s={compile_s:.1f} finite={finite} device={jax.devices()[0].device_kind}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--physics", nargs="+", default=["mjx", "warp"], choices=("mjx", "warp"))
    parser.add_argument("--batch", nargs="+", type=int, default=[1024, 4096, 16384])
    parser.add_argument("--steps", type=int, default=8, help="control steps (x 4 substeps) timed")
    args = parser.parse_args()
    for physics in args.physics:
        for batch in args.batch:
            print(bench(physics, batch, args.steps), flush=True)


if __name__ == "__main__":
    main()
