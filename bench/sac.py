"""SAC learner throughput: model-updates/s for 1, 28, 280 vmapped models, achieved FLOP rate
beside this machine's dense-matmul rate, and stable-baselines3 SAC (torch CPU) for one model.

Usage: .venv/bin/python bench/sac.py [--models 1 28 280] [--iters N] [--no-sb3] [--memory]
One model-update = one SAC gradient step (actor, twin critics, target critics) on a batch of 64.
The SB3 part runs bench/sac_sb3.py in .venv-bench (see docs/agent.md for its set-up).
``--memory`` also measures the peak memory of the full study configuration (280 models,
25,024-row buffers, obs 70, act 9) running one training iteration of the real loop.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.agent import SACConfig, Transition, buffer_add, buffer_bytes, buffer_init
from mjxgrasp.agent.networks import NetworkConfig, count_params, init_actor, init_critic
from mjxgrasp.agent.sac import learner_init, update
from mjxgrasp.devices import use_cpu_devices

OBS, ACT, ROOT = 70, 9, Path(__file__).resolve().parents[1]


def matmul_flops_per_step(obs: int, act: int, hidden: tuple[int, ...], batch: int) -> float:
    """Matmul FLOPs of one SAC gradient step (2 per multiply-add), counted layer by layer.

    actor: forward on s' (target) and on s (loss), backward on s (weight grads; input grads for
    all but the first layer). critics (x2): target forward on s'; online forward + backward
    (weight grads, input grads but the first layer); forward on (s, a_pi) + input grads through
    every layer (to reach the action) for the actor loss.
    """
    a_sizes = [obs, *hidden, 2 * act]
    c_sizes = [obs + act, *hidden, 1]

    def fwd(sizes: list[int]) -> float:
        return sum(2 * batch * i * o for i, o in zip(sizes[:-1], sizes[1:], strict=True))

    def in_grads(sizes: list[int], skip_first: bool) -> float:
        pairs = list(zip(sizes[:-1], sizes[1:], strict=True))[1 if skip_first else 0 :]
        return sum(2 * batch * i * o for i, o in pairs)

    actor = 2 * fwd(a_sizes) + fwd(a_sizes) + in_grads(a_sizes, True)
    critic = 2 * (fwd(c_sizes) + 2 * fwd(c_sizes) + in_grads(c_sizes, True))
    critic += 2 * (fwd(c_sizes) + in_grads(c_sizes, False))
    return float(actor + critic)


def timeit(fn, *args, repeats: int) -> float:
    """Best wall time of ``repeats`` calls (the machine is shared: best is least disturbed)."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def dense_matmul_rate(repeats: int) -> float:
    a = jax.random.normal(jax.random.PRNGKey(0), (4096, 256))
    b = jax.random.normal(jax.random.PRNGKey(1), (256, 256))
    f = jax.jit(lambda a, b: [a @ (b + i) for i in range(10)])
    f(a, b)
    return 10 * 2 * 4096 * 256 * 256 / timeit(f, a, b, repeats=repeats)


def make_models(n: int, cfg: SACConfig, rows: int = 2048):
    def one(key):
        k_l, k_o, k_a, k_r, k_n = jax.random.split(key, 5)
        learner = learner_init(k_l, OBS, ACT, cfg)
        data = Transition(
            obs=jax.random.normal(k_o, (rows, OBS)),
            action=jax.random.uniform(k_a, (rows, ACT), minval=-1, maxval=1),
            reward=jax.random.normal(k_r, (rows,)),
            next_obs=jax.random.normal(k_n, (rows, OBS)),
            done=jnp.zeros((rows,)),
        )
        return learner, buffer_add(buffer_init(rows, OBS, ACT), data, jnp.ones((rows,), bool))

    return jax.jit(jax.vmap(one))(jax.random.split(jax.random.PRNGKey(0), n))


def layout(name: str, cfg: SACConfig):
    """Every model's update for a variant name: ``vmap`` (one vmapped update) or ``chunkC``
    (``lax.map`` over chunks of C models, each vmapped: a chunk's learners stay in cache for
    the 32 gradient steps)."""

    def vmapped(s, b, k):
        return jax.vmap(lambda s, b, k: update(s, b, k, cfg)[0])(s, b, k)

    if name == "vmap":
        return vmapped
    if not name.startswith("chunk") or not name[len("chunk") :].isdigit():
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


def placed(body, shard: bool):
    """(jitted, donating ``body``, where its arguments go): device 0, or with ``shard`` the
    model axis under ``shard_map`` over every device."""
    if not shard:
        return jax.jit(body, donate_argnums=0), jax.devices()[0]
    mesh = jax.sharding.Mesh(np.array(jax.devices()), ("models",))
    spec = jax.sharding.PartitionSpec("models")
    sharded = jax.shard_map(body, mesh=mesh, in_specs=spec, out_specs=spec)
    return jax.jit(sharded, donate_argnums=0), jax.sharding.NamedSharding(mesh, spec)


def time_alternately(variants: dict, n: int, cfg: SACConfig, rounds: int, between=None) -> dict:
    """Best seconds per call of each ``name: (jitted, placement)``, timed in turn for
    ``rounds`` rounds on copies of the same ``n`` models (compiled first); ``between()`` runs
    at the start of every round (a reference timing beside them)."""
    learner, buf = make_models(n, cfg)
    keys = jax.random.split(jax.random.PRNGKey(1), n)
    runs = {}
    for name, (step, where) in variants.items():
        args = [jax.device_put(jax.tree.map(jnp.copy, x), where) for x in (learner, buf, keys)]
        args[0] = step(*args)  # compile
        jax.block_until_ready(args[0])
        runs[name] = (step, args)
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(rounds):
        if between is not None:
            between()
        for name, (step, args) in runs.items():
            t0 = time.perf_counter()
            args[0] = step(*args)
            jax.block_until_ready(args[0])
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def model_update_rate(n: int, cfg: SACConfig, iters: int) -> dict[str, float]:
    """Model-updates/s of one jitted, vmapped update on one device (the layout before
    2026-12-16) and of the same update with the model axis sharded over every device, timed
    alternately: best of ``iters`` calls each."""
    variants = {"one device": placed(layout("vmap", cfg), shard=False)}
    if jax.device_count() > 1 and n % jax.device_count() == 0:
        variants[f"{jax.device_count()} devices"] = placed(layout("vmap", cfg), shard=True)
    best = time_alternately(variants, n, cfg, iters)
    return {name: n * cfg.gradient_steps / t for name, t in best.items()}


def sb3_rate(n_steps: int) -> dict:
    py = ROOT / ".venv-bench" / "bin" / "python"
    if not py.exists():
        return {"error": f"{py} missing (see docs/agent.md)"}
    out = subprocess.run(
        [str(py), str(ROOT / "bench" / "sac_sb3.py"), str(OBS), str(ACT), str(n_steps)],
        capture_output=True,
        text=True,
        check=False,
    )
    if out.returncode:
        return {"error": out.stderr[-500:]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def study_memory() -> None:
    """Peak memory of 280 models at the study's size, one iteration of the real training loop."""
    from mjxgrasp.train import TrainConfig, make_train

    class ShapeEnv:
        """obs 70 / act 9 stand-in (random walk observations, 27-step episodes)."""

        observation_size, action_size = OBS, ACT

        def reset(self, key):
            from mjxgrasp.agent.toy_env import ToyState

            z = jnp.zeros(())
            return ToyState(
                pos=jax.random.uniform(key, (OBS,)),
                goal=z,
                t=jnp.zeros((), jnp.int32),
                obs=jax.random.uniform(key, (OBS,)),
                reward=z,
                done=z,
                metrics={"success": z},
                info={"failed": jnp.zeros((), bool)},
            )

        def step(self, s, a):
            pos = s.pos + 0.01 * jnp.sum(a)
            t = s.t + 1
            done = (t >= 27).astype(jnp.float32)
            return type(s)(pos, s.goal, t, pos, -jnp.sum(a * a), done, s.metrics, s.info)

    models = 280
    cfg = TrainConfig(total_steps=25_000, learning_starts=0)
    trainer = make_train(ShapeEnv(), cfg)
    keys = jax.random.split(jax.random.PRNGKey(0), models)
    state = jax.jit(jax.vmap(trainer.init))(keys)
    chunk = jax.jit(jax.vmap(lambda s: trainer.run_chunk(s, 1)), donate_argnums=0)
    compiled = chunk.lower(state).compile()
    mem = compiled.memory_analysis()
    state, _ = chunk(state)
    jax.block_until_ready(state)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    buf_gb = models * buffer_bytes(cfg.capacity, OBS, ACT) / 1e9
    net = NetworkConfig(OBS, ACT)
    n_actor = count_params(init_actor(jax.random.PRNGKey(0), net))
    n_critic = count_params(init_critic(jax.random.PRNGKey(0), net))
    learner_gb = models * 4 * (3 * n_actor + 4 * n_critic) / 1e9
    print(
        f"study memory (280 models, {cfg.capacity}-row buffers, obs {OBS}, act {ACT}): "
        f"buffers {buf_gb:.2f} GB + learners {learner_gb:.2f} GB computed; XLA: arguments "
        f"{mem.argument_size_in_bytes / 1e9:.2f} GB, temporaries {mem.temp_size_in_bytes / 1e9:.2f} GB;"
        f" measured process peak RSS {peak:.2f} GB"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--models", type=int, nargs="+", default=[1, 28, 280])
    p.add_argument("--iters", type=int, default=3, help="timed calls of 32 gradient steps (best)")
    p.add_argument("--no-sb3", action="store_true")
    p.add_argument("--memory", action="store_true")
    p.add_argument("--cpu-devices", type=int, default=None, help="default: one per core")
    args = p.parse_args()
    use_cpu_devices(args.cpu_devices)
    cfg = SACConfig()
    flops = matmul_flops_per_step(OBS, ACT, cfg.hidden, cfg.batch_size)
    print(
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; jax {jax.__version__}, "
        f"{jax.device_count()} {jax.devices()[0].platform} devices"
    )
    peak = dense_matmul_rate(repeats=5)
    print(f"dense matmul 4096x256 @ 256x256 float32: {peak / 1e9:.1f} GFLOP/s")
    print(f"matmul FLOPs per model-update: {flops / 1e6:.1f} M")
    rates = {}
    for n in args.models:
        by_layout = model_update_rate(n, cfg, args.iters)
        rates[n] = max(by_layout.values())
        parts = []
        for name, r in by_layout.items():
            gf = r * flops
            parts.append(
                f"{name} {r:8.1f} model-updates/s, {gf / 1e9:6.1f} GFLOP/s "
                f"= {100 * gf / peak:5.1f} % of the matmul rate"
            )
        ratio = rates[n] / by_layout["one device"]
        print(f"models {n:4d}: " + "; ".join(parts) + f"; best/one device {ratio:.2f}x")
    if not args.no_sb3:
        sb3 = sb3_rate(n_steps=320)
        if "error" in sb3:
            print(f"sb3: not measured: {sb3['error']}")
        else:
            r = sb3["sb3_updates_per_s"]
            ratios = ", ".join(f"{n} models {rates[n] / r:.2f}x" for n in rates)
            print(
                f"sb3 SAC (torch CPU {sb3['versions']}, best of threads {sb3['by_threads']}): "
                f"{r:.1f} updates/s; ours/sb3 in aggregate: {ratios}"
            )
    peak2 = dense_matmul_rate(repeats=5)
    print(f"dense matmul again (drift check): {peak2 / 1e9:.1f} GFLOP/s")
    if args.memory:
        study_memory()
    sys.stdout.flush()


if __name__ == "__main__":
    main()
