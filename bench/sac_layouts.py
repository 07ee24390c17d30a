"""The SAC update's layouts over models, timed alternately in one process (issue 15's attempts).

Variants (bench/sac.py's ``layout``): ``vmap`` (one device, ``jit(vmap(update))``) or ``chunkC``
(``lax.map`` over chunks of C models, each chunk vmapped), either with ``:shard`` (the model
axis under ``shard_map`` over the host devices). Prints
model-updates/s, the share of the dense matmul rate timed beside it, and the ratio to the first
variant. XLA flags apply to the whole process, so compare flags across runs by their first rows.

    .venv/bin/python bench/sac_layouts.py --models 280 --variants vmap,vmap:shard,chunk7:shard
    XLA_FLAGS=--xla_cpu_experimental_ynn_fusion_type= .venv/bin/python bench/sac_layouts.py ...
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import jax

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sac import (  # noqa: E402
    ACT,
    OBS,
    dense_matmul_rate,
    layout,
    matmul_flops_per_step,
    placed,
    time_alternately,
)

from mjxgrasp.agent import SACConfig  # noqa: E402
from mjxgrasp.devices import use_cpu_devices  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--models", type=int, default=280)
    p.add_argument("--variants", default="vmap,vmap:shard,chunk7:shard")
    p.add_argument("--rounds", type=int, default=3, help="alternating timed calls (best)")
    p.add_argument("--cpu-devices", type=int, default=None, help="default: one per core")
    args = p.parse_args()
    use_cpu_devices(args.cpu_devices)
    cfg = SACConfig()
    flops = matmul_flops_per_step(OBS, ACT, cfg.hidden, cfg.batch_size)
    names = args.variants.split(",")
    variants = {}
    for v in names:
        name, _, where = v.partition(":")
        if where not in ("", "shard"):
            raise ValueError(f"unknown placement {where!r} in {v!r}: none or :shard")
        variants[v] = placed(layout(name, cfg), shard=where == "shard")
    dense = []
    best = time_alternately(
        variants, args.models, cfg, args.rounds, between=lambda: dense.append(dense_matmul_rate(3))
    )
    peak = max(dense)
    flags = os.environ.get("XLA_FLAGS", "-")
    print(
        f"models {args.models}, {jax.device_count()} devices, XLA_FLAGS {flags}, "
        f"dense {peak / 1e9:.0f} GFLOP/s"
    )
    for v in names:
        rate = args.models * cfg.gradient_steps / best[v]
        print(
            f"  {v:14s} {rate:7.0f} model-updates/s {100 * rate * flops / peak:5.1f} % "
            f"of the matmul rate, {best[names[0]] / best[v]:.2f}x {names[0]}"
        )


if __name__ == "__main__":
    main()
