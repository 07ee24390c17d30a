"""The SAC update's layouts over models, timed alternately in one process (issue 15's attempts).

Variants: ``vmap`` (one device, ``jit(vmap(update))``), ``chunkC`` (``lax.map`` over chunks of C
models, each chunk vmapped: a chunk's learners stay in cache for the 32 gradient steps), and
either with ``:2dev`` (the model axis under ``shard_map`` over the host devices). Prints
model-updates/s, the share of the dense matmul rate timed beside it, and the ratio to the first
variant. XLA flags apply to the whole process, so compare flags across runs by their first rows.

    .venv/bin/python bench/sac_layouts.py --models 280 --variants vmap,vmap:2dev,chunk7:2dev
    XLA_FLAGS=--xla_cpu_experimental_ynn_fusion_type= .venv/bin/python bench/sac_layouts.py ...
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sac import ACT, OBS, make_models, matmul_flops_per_step  # noqa: E402

from mjxgrasp.agent import SACConfig  # noqa: E402
from mjxgrasp.agent.sac import update  # noqa: E402
from mjxgrasp.devices import use_cpu_devices  # noqa: E402


def layout(name: str, cfg: SACConfig):
    """The update of every model for one variant name (see module docstring)."""

    def vmapped(s, b, k):
        return jax.vmap(lambda s, b, k: update(s, b, k, cfg)[0])(s, b, k)

    if name == "vmap":
        return vmapped
    if not name.startswith("chunk"):
        raise ValueError(f"unknown variant {name!r}: vmap or chunkC (C models per chunk)")
    size = int(name[len("chunk") :])

    def chunked(s, b, k):
        n = k.shape[0]
        if n % size:
            raise ValueError(f"{n} models do not split into chunks of {size}")
        split = jax.tree.map(lambda x: x.reshape((n // size, size) + x.shape[1:]), (s, b, k))
        out = jax.lax.map(lambda a: vmapped(*a), split)
        return jax.tree.map(lambda x: x.reshape((n,) + x.shape[2:]), out)

    return chunked


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--models", type=int, default=280)
    p.add_argument("--variants", default="vmap,vmap:2dev,chunk7:2dev")
    p.add_argument("--rounds", type=int, default=3, help="alternating timed calls (best)")
    p.add_argument("--cpu-devices", type=int, default=None, help="default: one per core")
    args = p.parse_args()
    use_cpu_devices(args.cpu_devices)
    cfg = SACConfig()
    flops = matmul_flops_per_step(OBS, ACT, cfg.hidden, cfg.batch_size)
    variants = args.variants.split(",")
    learner, buf = make_models(args.models, cfg)
    keys = jax.random.split(jax.random.PRNGKey(1), args.models)
    runs = {}
    for v in variants:
        name, _, where = v.partition(":")
        body = layout(name, cfg)
        if where == "2dev":
            mesh = jax.sharding.Mesh(np.array(jax.devices()), ("models",))
            spec = jax.sharding.PartitionSpec("models")
            fn = jax.jit(jax.shard_map(body, mesh=mesh, in_specs=spec, out_specs=spec))
            place = jax.sharding.NamedSharding(mesh, spec)
        elif where:
            raise ValueError(f"unknown placement {where!r} in {v!r}: only :2dev")
        else:
            fn, place = jax.jit(body), jax.devices()[0]
        state = [jax.device_put(jax.tree.map(jnp.copy, x), place) for x in (learner, buf, keys)]
        state[0] = fn(*state)  # compile
        jax.block_until_ready(state[0])
        runs[v] = (fn, state)
    a = jax.random.normal(jax.random.PRNGKey(0), (4096, 256))
    w = jax.random.normal(jax.random.PRNGKey(1), (256, 256))
    dense = jax.jit(lambda a, w: [a @ (w + i) for i in range(10)])
    jax.block_until_ready(dense(a, w))
    best = dict.fromkeys(variants, float("inf"))
    best_dense = float("inf")
    for _ in range(args.rounds):
        for _ in range(3):
            t0 = time.perf_counter()
            jax.block_until_ready(dense(a, w))
            best_dense = min(best_dense, time.perf_counter() - t0)
        for v, (fn, state) in runs.items():
            t0 = time.perf_counter()
            state[0] = fn(*state)
            jax.block_until_ready(state[0])
            best[v] = min(best[v], time.perf_counter() - t0)
    peak = 10 * 2 * 4096 * 256 * 256 / best_dense
    flags = os.environ.get("XLA_FLAGS", "-")
    print(
        f"models {args.models}, {jax.device_count()} devices, XLA_FLAGS {flags}, dense {peak / 1e9:.0f} GFLOP/s"
    )
    for v in variants:
        rate = args.models * cfg.gradient_steps / best[v]
        print(
            f"  {v:14s} {rate:7.0f} model-updates/s {100 * rate * flops / peak:5.1f} % "
            f"of the matmul rate, {best[variants[0]] / best[v]:.2f}x {variants[0]}"
        )


if __name__ == "__main__":
    main()
