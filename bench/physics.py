"""Physics steps/s: C through the jitted callback path, raw MuJoCo from numpy, MJX-JAX (one run).

Usage: .venv/bin/python bench/physics.py [--batch 64 256 1024] [--steps 200] [--no-mjx]
       [--timestep 0.005] [--cone elliptic] [--mjx-steps 20]

Every configuration starts from realistic states: the final (holding) states of a scripted
grasp of 30 objects (10 per type), tiled to the batch, stepped under their holding command.
Prints one line per (object type, B): physics steps x envs per wall second and per CPU second
(process CPU time, all threads: robust to other jobs on the machine; x cores = the rate of an
idle machine) of
- raw_batch: `mujoco.batch.Batch.step` from numpy (same engine and threads as the c back-end),
- raw_rollout: `mujoco.rollout.Rollout` on all cores from the same states (a model per env),
- c_jit: `Physics.step` of the c back-end inside a jitted fori_loop (pure_callback round trips),
- mjx: the MJX-JAX back-end (fewer steps: slow on a CPU),
and the ratios c/raw_batch, c/raw_rollout, c/mjx, plus the single-thread mj_step cost (us,
thread CPU time, immune to waiting for a core) of one env in the same states.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import os
import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from backends import grasp_state  # bench/backends.py, beside this script
from mujoco import rollout

from mjxgrasp.constants import OBJECT_TYPES
from mjxgrasp.env.cases import sample_objects
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_script import (
    GraspScript,
    object_ground_truth,
    scripted_grasp,
    step_chunk_substeps,
)
from mjxgrasp.physics import make_physics
from mjxgrasp.scene import SceneConfig, build_mjcf

SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
NSUB = 4  # physics steps per callback


def _rates(fn, work: int) -> tuple[float, float]:
    """(work per wall second, work per CPU second of this process, all threads)."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return work / (time.perf_counter() - w0), work / (time.process_time() - c0)


def holding_states(cfg: SceneConfig):
    """Final states of a scripted grasp of 10 objects per type on the c back-end."""
    ph = make_physics(cfg, 30, "c")
    obj = sample_objects(jax.random.PRNGKey(1), ph.types)
    state, trace = jax.jit(lambda o, g: scripted_grasp(ph, o, g))(obj, object_ground_truth(ph, obj))
    return ph, state, np.asarray(trace["held"])


def tile_state(src_ph, src, t: int, ph):
    """B-env state of type t from the source envs of that type, repeated."""
    idx = np.resize(src_ph.slots[t], ph.batch_size)
    st = jax.tree.map(lambda x: x[idx], src)
    return st.__class__(
        core=st.core[:, : 2 * ph.nstate], ctrl=st.ctrl, obj=st.obj, readout=st.readout
    )


def bench_c_jit(ph, st, nctrl: int) -> float:
    u = st.ctrl
    run = jax.jit(lambda s: jax.lax.fori_loop(0, nctrl, lambda _, x: ph.step(x, u, NSUB), s))
    jax.block_until_ready(run(st))
    return _rates(lambda: jax.block_until_ready(run(st)), ph.batch_size * NSUB * nctrl)


def bench_mjx(cfg, t: int, b: int, nctrl: int) -> float:
    ph = make_physics(cfg, b, "mjx", types=np.full(b, t, np.int32))
    st, u = grasp_state(ph)
    run = jax.jit(lambda s: jax.lax.fori_loop(0, nctrl, lambda _, x: ph.step(x, u, NSUB), s))
    jax.block_until_ready(run(st))
    return _rates(lambda: jax.block_until_ready(run(st)), b * NSUB * nctrl)


def bench_raw_batch(ph, st, nsteps: int) -> float:
    """Batch.step from numpy: the same engine calls as the c back-end without JAX."""
    t = int(ph.present[0])
    bt = ph.batches[t]
    rows = np.asarray(st.core).view(np.float64)[:, : bt.nstate].copy()
    ph._write_objects(
        t, {k: np.asarray(v, np.float64) for k, v in ph.object_fields(st.obj).items()}
    )
    bt.state[:] = rows
    bt.step(nstep=NSUB)
    bt.state[:] = rows

    def go():
        for _ in range(nsteps // NSUB):
            bt.step(nstep=NSUB)

    return _rates(go, ph.batch_size * (nsteps // NSUB) * NSUB)


def per_env_models(ph, st) -> list[mujoco.MjModel]:
    t = int(ph.present[0])
    fields = {k: np.asarray(v, np.float64) for k, v in ph.object_fields(st.obj).items()}
    return [_with_object(ph.models[t], ph, t, fields, i) for i in range(ph.batch_size)]


def bench_raw_rollout(ph, st, models, nsteps: int) -> float:
    """mujoco.rollout from the same states (full-physics rows + warmstart), all cores."""
    t = int(ph.present[0])
    m0 = ph.models[t]
    rows = np.asarray(st.core).view(np.float64)[:, : ph.batches[t].nstate]
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d = mujoco.MjData(m0)
    init = np.zeros((ph.batch_size, mujoco.mj_stateSize(m0, full)))
    warm = np.zeros((ph.batch_size, m0.nv))
    for i in range(ph.batch_size):
        mujoco.mj_setState(m0, d, rows[i], SPEC)
        mujoco.mj_getState(m0, d, init[i], full)
        warm[i] = d.qacc_warmstart
    ctrl = np.repeat(rows[:, None, -m0.nu :], nsteps, 1)  # ctrl is the last state component
    n = os.cpu_count() or 1
    datas = [mujoco.MjData(m0) for _ in range(n)]
    with rollout.Rollout(nthread=n) as r:
        r.rollout(models, datas, init, ctrl, initial_warmstart=warm)
        go = lambda: r.rollout(models, datas, init, ctrl, initial_warmstart=warm)  # noqa: E731
        return _rates(go, ph.batch_size * nsteps)


def single_thread_us(ph, st, models, nsteps: int = 400) -> float:
    """Mean mj_step thread CPU time over the first 8 envs, nsteps steps each."""
    t = int(ph.present[0])
    rows = np.asarray(st.core).view(np.float64)[:, : ph.batches[t].nstate]
    total, n = 0.0, min(8, ph.batch_size)
    for i in range(n):
        m = models[i]
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, rows[i], SPEC)
        t0 = time.thread_time()
        for _ in range(nsteps):
            mujoco.mj_step(m, d)
        total += time.thread_time() - t0
    return 1e6 * total / (n * nsteps)


def sweep(dts: list[float], cones: list[str], solver: str = "Newton") -> None:
    """Scripted-grasp success of 30 objects, hold-force noise and speed per (dt, cone)."""
    env = EnvConfig()
    for cone in cones:
        for dt in dts:
            cfg = SceneConfig(timestep=dt, cone=cone, solver=solver)
            ph = make_physics(cfg, 30, "c")
            obj = sample_objects(jax.random.PRNGKey(1), ph.types)
            goal = object_ground_truth(ph, obj)
            run = jax.jit(lambda o, g, ph=ph: scripted_grasp(ph, o, g)[1])
            jax.block_until_ready(run(obj, goal))
            t0 = time.perf_counter()
            tr = jax.tree.map(np.asarray, run(obj, goal))
            wall = time.perf_counter() - t0
            held = tr["held"]
            # the trace has a sample per chunk of the lift and hold; the hold phase is the last
            # hold_steps policy steps: skip its first 0.5 s
            chunk_time = 1.0 / env.control_hz / env.chunks_per_step
            step_substeps = step_chunk_substeps(env, dt)
            nh = env.hold_steps * env.chunks_per_step
            f = tr["normal_force"][:, -nh + round(0.5 / chunk_time) :]
            diff_std = np.std(np.diff(f, axis=1), axis=1) / np.sqrt(2.0)
            script = GraspScript.from_env_config(env, dt)
            per_env = script.total * script.substeps + tr["normal_force"].shape[1] * step_substeps
            nsteps = f.shape[0] * per_env
            parts = [f"dt={dt * 1e3:g}ms cone={cone} solver={solver} held={held.sum()}/30"]
            for t, name in enumerate(("box", "cyl", "sph")):
                k = (ph.types == t) & held
                fm = np.median(f[k].mean(1)) if k.any() else float("nan")
                nz = np.median(diff_std[k]) if k.any() else float("nan")
                parts.append(f"{name}:held={held[ph.types == t].sum()} F={fm:.1f}N noise={nz:.2f}N")
            parts.append(
                f"wall={wall:.1f}s steps/s={nsteps / wall:.0f} sim_s/s={nsteps * dt / wall:.1f}"
            )
            print(" ".join(parts), flush=True)


def profile(cfg: SceneConfig) -> None:
    """Single-thread mj_step cost (thread CPU time, us) in holding states, with ablations:
    where a step's time goes (contacts, solver, sensors, integrator, collision)."""
    src_ph, src, held = holding_states(cfg)
    print(f"# profile dt={cfg.timestep} held={held.sum()}/30 (us per mj_step, 1 thread)")
    variants = {
        "base": {},
        "no_sensors": {"sensors": False},
        "euler": {"integrator": "euler"},
        "pyramidal": {"cone": "pyramidal"},
        "CG": {"solver": "CG"},
        "iterations3": {"iterations": 3},
    }
    for t, name in enumerate(OBJECT_TYPES):
        ph = make_physics(cfg, 8, "c", types=np.full(8, t, np.int32))
        st = tile_state(src_ph, src, t, ph)
        fields = {k: np.asarray(v, np.float64) for k, v in ph.object_fields(st.obj).items()}
        rows = np.asarray(st.core).view(np.float64)
        parts = [f"type={name}"]

        def model(sensors=True, flags=0, t=t, ph=ph, fields=fields, **kw):
            m = mujoco.MjModel.from_xml_string(
                build_mjcf(t, dataclasses.replace(cfg, **kw), sensors=sensors)
            )
            m.opt.disableflags |= flags
            return [_with_object(m, ph, t, fields, i) for i in range(8)]

        for label, kw in variants.items():
            parts.append(f"{label}={single_thread_us(ph, st, model(**kw)):.1f}")
        for label, flag in (
            ("no_contact", mujoco.mjtDisableBit.mjDSBL_CONTACT),
            ("no_constraint", mujoco.mjtDisableBit.mjDSBL_CONSTRAINT),
        ):
            parts.append(f"{label}={single_thread_us(ph, st, model(flags=flag)):.1f}")
        m = model()[0]
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, rows[0, : mujoco.mj_stateSize(m, SPEC)], SPEC)
        mujoco.mj_forward(m, d)
        nefc = d.nefc
        t0 = time.thread_time()
        for _ in range(500):
            mujoco.mj_collision(m, d)
        col = 1e6 * (time.thread_time() - t0) / 500
        parts.append(f"| mj_collision={col:.1f} ncon={d.ncon} nefc={nefc}")
        print(" ".join(parts), flush=True)


def _with_object(m, ph, t, fields, i):
    """A copy of type t's model with env i's object fields, as the c back-end writes them."""
    m = copy.deepcopy(m)
    ph._write_objects(t, fields)
    for name, values in ph.expanded[t].items():
        getattr(m, name)[...] = values[i]
    return m


def vmap_methods(cfg: SceneConfig, k: int = 8, b: int = 48, nctrl: int = 10) -> None:
    """c back-end under an outer vmap over k models: expand_dims (one call on k x B sims) vs
    sequential (k calls), alternating twice; the results must be bit-identical."""
    ph = make_physics(cfg, b, "c")
    keys = jax.random.split(jax.random.PRNGKey(0), k)
    objs = jax.vmap(lambda key: sample_objects(key, ph.types))(keys)
    goals = jax.vmap(lambda o: object_ground_truth(ph, o))(objs)

    def run(o, g):
        st = ph.init(o, g, finger_pos=jnp.full((b, 3), 0.5))
        u = jnp.concatenate([g, jnp.full((b, 3), 1.2)], -1)
        return jax.lax.fori_loop(0, nctrl, lambda _, s: ph.step(s, u, NSUB), st)

    cores = {}
    for method in ("expand_dims", "sequential") * 2:
        ph.vmap_method = method
        f = jax.jit(jax.vmap(run))
        jax.block_until_ready(f(objs, goals))
        go = lambda f=f, m=method: cores.setdefault(m, jax.block_until_ready(f(objs, goals).core))  # noqa: E731
        wall, cpu = _rates(go, 1)
        n = k * b * nctrl * NSUB
        print(f"vmap k={k} B={b} {method}: {n * wall:.0f} steps/s wall, {n * cpu:.0f} per CPU-s")
    same = np.array_equal(np.asarray(cores["expand_dims"]), np.asarray(cores["sequential"]))
    print(f"vmap results identical: {same}")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, nargs="+", default=[64, 256, 1024])
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--mjx-steps", type=int, default=20)
    p.add_argument("--no-mjx", action="store_true")
    p.add_argument("--mjx-batch", type=int, nargs="*", default=None, help="B with mjx (all)")
    p.add_argument("--types", nargs="+", default=["box", "cylinder", "sphere"])
    p.add_argument("--timestep", type=float, default=SceneConfig.timestep)
    p.add_argument("--cone", default=SceneConfig.cone)
    p.add_argument("--solver", default=SceneConfig.solver)
    p.add_argument(
        "--noslip", type=int, default=SceneConfig.noslip_iterations, help="no-slip iterations"
    )
    p.add_argument("--sweep", action="store_true", help="dt / cone sweep of scripted grasps")
    p.add_argument("--sweep-dt", type=float, nargs="+", default=[0.002, 0.005, 0.01])
    p.add_argument("--sweep-cone", nargs="+", default=["elliptic", "pyramidal"])
    p.add_argument("--profile", action="store_true", help="single-thread step cost ablations")
    p.add_argument("--vmap", action="store_true", help="outer-vmap methods of the c back-end")
    a = p.parse_args()
    if a.vmap:
        vmap_methods(
            SceneConfig(
                timestep=a.timestep, cone=a.cone, solver=a.solver, noslip_iterations=a.noslip
            )
        )
        return
    if a.profile:
        profile(
            SceneConfig(
                timestep=a.timestep, cone=a.cone, solver=a.solver, noslip_iterations=a.noslip
            )
        )
        return
    if a.sweep:
        sweep(a.sweep_dt, a.sweep_cone, a.solver)
        return
    cfg = SceneConfig(timestep=a.timestep, cone=a.cone, solver=a.solver, noslip_iterations=a.noslip)
    src_ph, src, held = holding_states(cfg)
    print(
        f"# dt={a.timestep} cone={a.cone} solver={a.solver} noslip={a.noslip} "
        f"source grasps held={held.sum()}/30",
        flush=True,
    )
    for t, name in enumerate(OBJECT_TYPES):
        if name not in a.types:
            continue
        for b in a.batch:
            ph = make_physics(cfg, b, "c", types=np.full(b, t, np.int32))
            st = tile_state(src_ph, src, t, ph)
            models = per_env_models(ph, st)
            us = single_thread_us(ph, st, models)
            raw_b = bench_raw_batch(ph, st, a.steps)
            raw_r = bench_raw_rollout(ph, st, models, a.steps)
            c = bench_c_jit(ph, st, a.steps // NSUB)
            use_mjx = not a.no_mjx and (a.mjx_batch is None or b in a.mjx_batch)
            nan = (float("nan"), float("nan"))
            mjx = bench_mjx(cfg, t, b, max(1, a.mjx_steps // NSUB)) if use_mjx else nan
            print(
                f"type={name} B={b} mj_step_1thread={us:.1f}us | wall steps/s: "
                f"raw_batch={raw_b[0]:.0f} raw_rollout={raw_r[0]:.0f} c_jit={c[0]:.0f} "
                f"mjx={mjx[0]:.0f} c/raw_batch={c[0] / raw_b[0]:.2f} "
                f"c/raw_rollout={c[0] / raw_r[0]:.2f} c/mjx={c[0] / mjx[0]:.1f} | "
                f"per CPU-s: raw_batch={raw_b[1]:.0f} raw_rollout={raw_r[1]:.0f} c_jit={c[1]:.0f} "
                f"mjx={mjx[1]:.0f} c/raw_batch={c[1] / raw_b[1]:.2f} "
                f"c/raw_rollout={c[1] / raw_r[1]:.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
