"""Step-by-step trace of open-loop sphere grasps: where the load sits and how the grip decays.

Runs the zero action on the zero-error sphere cases of a case file at 10 Hz (the study's 3 Hz
episode with the same durations, so the lift is seen in 20 steps) and prints, every few steps,
the object height, each finger's squeeze (position command minus joint angle, rad: the grip the
position controller holds) and each touching link's normal and tangential force and contact
position in the hand frame. Usage:

    .venv/bin/python studies/physics-checks/sphere_trace.py [--cases FILE] [--count N] \\
        [--variant NAME:k=v,...]
"""

from __future__ import annotations

import argparse
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
from sphere_physics import parse_variant

from mjxgrasp.constants import SPHERE
from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv
from mjxgrasp.scene.mjcf import SceneConfig

LINKS = ("palm", "prox1", "prox2", "prox3", "dist1", "dist2", "dist3")
HZ = 10.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=str(default_suite_path()))
    parser.add_argument("--count", type=int, default=2, help="zero-error spheres to print")
    parser.add_argument("--variant", default="baseline:", help="as in sphere_physics.py")
    args = parser.parse_args()
    _, scene, env_overrides = parse_variant(args.variant)
    cases = case_lib.load_cases(args.cases)
    index = np.flatnonzero((cases.object_type == SPHERE) & (cases.trans_l2_error < 1e-9))
    chosen = cases.take(index[: args.count])
    n = chosen.num_cases
    base = EnvConfig()
    config = dataclasses.replace(
        base,
        num_envs=n,
        physics="c",
        control_hz=HZ,
        refine_steps=round(base.refine_steps * HZ / base.control_hz),
        lift_steps=round(base.lift_steps * HZ / base.control_hz),
        hold_steps=round(base.hold_steps * HZ / base.control_hz),
        chunks_per_step=1,
        reward_chunks=1,
        scene=SceneConfig(**scene),
        **env_overrides,
    )
    env = GraspRefineEnv(config, types=chosen.object_type)
    batch = case_lib.to_jax(chosen)

    @jax.jit
    def run():
        start = env.reset_to_case(jax.random.key(0), batch)

        def body(state, _):
            nxt = env.step(state, jnp.zeros((n, env.action_size)))
            return nxt, (nxt.data.readout, nxt.data.ctrl, nxt.done, nxt.info["sustained_holding"])

        return jax.lax.scan(body, start, None, config.episode_length)[1]

    readout, ctrl, done, held = jax.device_get(run())
    lift_start = config.refine_steps
    shown = [*range(0, lift_start, 10), *range(lift_start - 2, config.episode_length, 2)]
    for e in range(n):
        print(
            f"case {index[e]}: r {chosen.dims[e][0] * 100:.1f} cm, {chosen.mass[e]:.2f} kg, "
            f"held {bool(held[-1][e])} (lift starts at step {lift_start})"
        )
        for t in shown:
            if t > 0 and done[t - 1][e]:
                break
            r = jax.tree.map(lambda x, t=t, e=e: x[t][e], readout)
            squeeze = ctrl[t][e][6:9] - r.joint_pos[:3]
            forces = " ".join(
                f"{LINKS[k]} {r.force_contact[k, 0]:.1f}N/t{np.hypot(*r.force_contact[k, 1:]):.1f}"
                f"@z{r.pos_hand[k][2] * 100:.1f}"
                for k in range(len(LINKS))
                if r.in_contact[k]
            )
            print(
                f"  step {t:2d} object z {r.obj_pos[2] * 100:5.1f} cm  squeeze "
                f"{np.array2string(squeeze, precision=3)}  {forces}"
            )


if __name__ == "__main__":
    main()
