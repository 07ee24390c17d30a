"""The diagnostics behind docs/physics.md's parity section (C against MJX-Warp).

.venv/bin/python studies/physics-checks/warp_diagnose.py one-step
    a tilted cylinder spinning on its rim, one mj_forward: the object's accelerations from
    MuJoCo C and MJX-Warp with the MJCF's default object, with a case's mass and inertia
    written into the model field by field (the C back-end's way), and after mj_setConst
    (MuJoCo's own constants: the reference)
.venv/bin/python studies/physics-checks/warp_diagnose.py resets [--cases 93 142 ...] \\
        [--scene "noslip_iterations=0"]
    one reset try (the env's approach, close and settle) of suite cases on c and warp: how
    far each object moved and turned (a reset fails past 7.5 cm or 80 deg)
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv, _tilt_angle
from mjxgrasp.env.grasp_script import ApproachVariation
from mjxgrasp.physics import make_physics
from mjxgrasp.physics.warp_backend import quiet_warp
from mjxgrasp.scene.mjcf import SceneConfig, build_mjcf
from mjxgrasp.scene.objects import ObjectParams

# the suite's cases whose resets stood on C and fell on Warp before the fix (93 ... 237), those
# that fell on both (103 ... 236), and some that stood on both (90 ... 150); from the two
# back-ends' cases tables of `warp_parity.py --out` (studies/physics-checks/warp-parity)
DEFAULT_CASES = (93, 142, 157, 183, 237, 103, 119, 159, 166, 213, 223, 236, 90, 95, 140, 150)


def _tilted_spin(m: mujoco.MjModel) -> mujoco.MjData:
    """The cylinder on its rim, tilted 10 deg, spinning at 2 rad/s; the hand far away."""
    g = m.geom("object").id
    radius, half = m.geom_size[g][0], m.geom_size[g][1]
    d = mujoco.MjData(m)
    d.qpos[7:10] = [0.0, -0.3, 0.5]
    tilt = np.radians(10.0)
    d.qpos[0:3] = [0.0, 0.2, radius * np.sin(tilt) + half * np.cos(tilt) - 0.0005]
    d.qpos[3:7] = [np.cos(-tilt / 2), np.sin(-tilt / 2), 0.0, 0.0]
    d.qvel[3], d.qvel[1] = -2.0, 0.05
    return d


def _warp_qacc(m: mujoco.MjModel, d: mujoco.MjData, fields: dict | None) -> np.ndarray:
    mx = mjx.put_model(mujoco.MjModel.from_xml_string(build_mjcf(1)), impl="warp")
    if fields:
        mx = mx.replace(**{k: getattr(mx, k).at[idx].set(v) for k, (idx, v) in fields.items()})
    dw = mjx.make_data(m, impl="warp", naconmax=64, njmax=256)
    dw = dw.replace(qpos=jnp.asarray(d.qpos, jnp.float32), qvel=jnp.asarray(d.qvel, jnp.float32))
    return np.asarray(jax.jit(mjx.forward)(mx, dw).qacc[:6])


def one_step() -> None:
    quiet_warp()
    ph = make_physics(None, 1, "c", types=np.array([1]))
    base = ph.models[1]
    g, b = base.geom("object").id, base.body("object").id
    obj = ObjectParams(
        type=jnp.ones(1, jnp.int32),
        size=jnp.array([[base.geom_size[g][0], 2 * base.geom_size[g][1], 0.0]]),
        mass=jnp.array([0.2]),
        inertia_scale=jnp.array([10.0]),
    )
    f = {k: np.asarray(v, np.float64)[0] for k, v in ph.object_fields(obj).items()}
    show = lambda a: np.array2string(np.round(a, 3), separator=", ")  # noqa: E731

    m = mujoco.MjModel.from_xml_string(build_mjcf(1))
    d = _tilted_spin(m)
    mujoco.mj_forward(m, d)
    print(f"default object (0.25 kg, 0.001 kg m^2): C qacc {show(d.qacc[:6])}")
    print(f"                                        warp qacc {show(_warp_qacc(m, d, None))}")

    written = {
        "body_mass": (b, f["body_mass"]),
        "body_inertia": (b, f["body_inertia"]),
        "body_invweight0": (b, f["body_invweight0"]),
        "dof_invweight0": (slice(0, 6), f["dof_invweight0"]),
    }
    m = mujoco.MjModel.from_xml_string(build_mjcf(1))
    for name, (idx, value) in written.items():
        getattr(m, name)[idx] = value
    d = _tilted_spin(m)
    mujoco.mj_forward(m, d)
    print(f"case object (0.2 kg, x10 inertia), fields written: C qacc {show(d.qacc[:6])}")
    print(f"                                        warp qacc {show(_warp_qacc(m, d, written))}")
    m.dof_M0[:6] = f["dof_M0"]
    d = _tilted_spin(m)
    mujoco.mj_forward(m, d)
    print(f"  ... and dof_M0 written too:                C qacc {show(d.qacc[:6])}")

    m = mujoco.MjModel.from_xml_string(build_mjcf(1))
    m.body_mass[b], m.body_inertia[b] = f["body_mass"], f["body_inertia"]
    mujoco.mj_setConst(m, mujoco.MjData(m))
    d = _tilted_spin(m)
    mujoco.mj_forward(m, d)
    print(f"case object after mj_setConst (reference):   C qacc {show(d.qacc[:6])}")


def resets(indices: list[int], scene: dict) -> None:
    cases = case_lib.load_cases(default_suite_path())
    sub = jax.tree.map(lambda x: np.asarray(x)[np.asarray(indices)], cases)
    batch = case_lib.to_jax(sub)
    types = np.asarray(sub.object_type, np.int32)
    print(f"cases {indices} scene {scene or 'default'}")
    for physics in ("c", "warp"):
        config = EnvConfig(num_envs=len(indices), physics=physics, scene=SceneConfig(**scene))
        env = GraspRefineEnv(config, types=types)
        data, _, ok = jax.jit(env._initialise)(batch, ApproachVariation.none(len(indices)))
        ro = env.physics.sense(data)
        spawn = env.physics.spawn_position(env._object_params(batch))
        shift = 100 * np.linalg.norm(np.asarray(ro.obj_pos - spawn), axis=-1)
        tilt = np.degrees(np.asarray(_tilt_angle(ro.obj_quat)))
        print(f"{physics:4s} stands {np.asarray(ok).astype(int).tolist()}")
        print(f"     moved cm {np.round(shift, 1).tolist()}")
        print(f"     turned deg {np.round(tilt).astype(int).tolist()}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("one-step")
    r = sub.add_parser("resets")
    r.add_argument("--cases", nargs="+", type=int, default=list(DEFAULT_CASES))
    r.add_argument("--scene", default="", help="SceneConfig overrides, e.g. noslip_iterations=0")
    args = parser.parse_args()
    if args.what == "one-step":
        one_step()
    else:
        scene = {}
        for item in filter(None, args.scene.split(",")):
            key, value = item.split("=")
            scene[key.strip()] = type(getattr(SceneConfig(), key.strip()))(value)
        resets(args.cases, scene)


if __name__ == "__main__":
    main()
