"""The Physics interface shared by the MJX-JAX and MuJoCo C back-ends."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjxgrasp import constants
from mjxgrasp.constants import (
    BOX,
    CTRL_DIM,
    CYLINDER,
    FLEX_RATIO,
    SPHERE,
)
from mjxgrasp.physics.types import ContactReadout, PhysState
from mjxgrasp.scene.mjcf import QPOS_INDEX, SceneConfig, build_mjcf, sphere_rest_height
from mjxgrasp.scene.objects import (
    ObjectParams,
    geom_aabb,
    geom_rbound,
    geom_size,
    inertia,
    object_height,
)


def type_schedule(batch_size: int) -> np.ndarray:
    """Object type of each env slot: equal thirds (box, cylinder, sphere), remainder to boxes."""
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    return (np.arange(batch_size) * 3 // batch_size).astype(np.int32)


class Physics:
    """B envs of hand + object; pure functions usable inside jit (see docs/physics.md).

    Env slot i always holds an object of type `types[i]` (per-type sub-batches: MJX geom types
    are static); sizes, masses and inertia scales are free per env and per reset.
    """

    backend: str = ""
    # whether the back-end reads contacts from the scene's contact sensors (C, Warp) or from its
    # own contact arrays (MJX-JAX)
    contact_sensors: bool = False

    def __init__(self, config: SceneConfig, batch_size: int, types: np.ndarray | None = None):
        self.config = config
        self.batch_size = int(batch_size)
        self.types = type_schedule(batch_size) if types is None else np.asarray(types, np.int32)
        if self.types.shape != (self.batch_size,) or not np.isin(self.types, (0, 1, 2)).all():
            raise ValueError(
                f"types must be a ({batch_size},) array of 0 (box), 1 (cylinder), 2 (sphere)"
            )
        self.dt = float(config.timestep)
        self.slots = {t: np.flatnonzero(self.types == t) for t in (BOX, CYLINDER, SPHERE)}
        self.present = [t for t in (BOX, CYLINDER, SPHERE) if self.slots[t].size]
        # env order after concatenating per-type sub-batches -> slot order
        order = np.concatenate([self.slots[t] for t in self.present])
        self._unperm = np.argsort(order)
        self.models = {
            t: mujoco.MjModel.from_xml_string(build_mjcf(t, config, sensors=self.contact_sensors))
            for t in self.present
        }
        m = self.models[self.present[0]]
        self.nq, self.nv, self.nu = m.nq, m.nv, m.nu
        self.qpos_index = dict(QPOS_INDEX)
        # the object's body id differs between the type models (the spheres' mount comes first)
        self.obj_body = {t: self.models[t].body("object").id for t in self.present}
        self.obj_geom = {t: self.models[t].geom("object").id for t in self.present}
        self.obj_dof = int(m.jnt_dofadr[m.joint("object").id])

    # ---- public API -------------------------------------------------------------------------
    def init(
        self,
        obj: ObjectParams,
        wrist_pose: jax.Array,
        finger_pos: jax.Array | None = None,
        obj_pos: jax.Array | None = None,
    ) -> PhysState:
        """Fresh state: hand teleported to `wrist_pose` (B, 6: TCP x, y, z, roll, pitch, yaw in
        the world) with proximal joints at `finger_pos` (B, 3, default 0 = open; flexures at
        FLEX_RATIO times them), at rest, commanded to hold that pose; object upright at rest at
        its spawn pose (box/cylinder centre (0, OBJECT_Y, h/2 + SPAWN_CLEARANCE), sphere
        resting in the mount) or `obj_pos`.
        """
        b = self.batch_size
        wrist_pose = jnp.asarray(wrist_pose, jnp.float32)
        if wrist_pose.shape != (b, 6):
            raise ValueError(f"wrist_pose must have shape ({b}, 6), got {wrist_pose.shape}")
        finger = jnp.zeros((b, 3)) if finger_pos is None else jnp.asarray(finger_pos, jnp.float32)
        if finger.shape != (b, 3):
            raise ValueError(f"finger_pos must have shape ({b}, 3), got {finger.shape}")
        obj = self._check_obj(obj)
        if obj_pos is None:
            obj_pos = self.spawn_position(obj)
        qpos = self._qpos(obj_pos, wrist_pose, finger)
        ctrl = jnp.concatenate([wrist_pose, finger], -1)
        return self._init(obj, qpos, ctrl)

    def step(self, state: PhysState, ctrl: jax.Array, n_substeps: int = 1) -> PhysState:
        """Advance every env by `n_substeps` physics steps under the 9-dim command `ctrl`
        (B, 9): wrist TCP target pose (x, y, z, roll, pitch, yaw, world) and the 3 proximal
        joint targets (rad); flexures follow FLEX_RATIO of the proximal targets, preshape holds 0."""
        ctrl = jnp.asarray(ctrl, jnp.float32)
        if ctrl.shape != (self.batch_size, CTRL_DIM):
            raise ValueError(
                f"ctrl must have shape ({self.batch_size}, {CTRL_DIM}), got {ctrl.shape}"
            )
        if not isinstance(n_substeps, int) or n_substeps < 1:
            raise ValueError(f"n_substeps must be a static int >= 1, got {n_substeps!r}")
        return self._step(state, ctrl, n_substeps)

    @staticmethod
    def sense(state: PhysState) -> ContactReadout:
        """Sensing of the state (computed by init/step, so free here)."""
        return state.readout

    def spawn_position(self, obj: ObjectParams) -> jax.Array:
        """Object centre at spawn (B, 3)."""
        h = object_height(obj.type, obj.size)
        z = jnp.where(
            obj.type == SPHERE,
            sphere_rest_height(obj.size[..., 0]),
            0.5 * h + constants.SPAWN_CLEARANCE,
        )
        zeros = jnp.zeros_like(z)
        return jnp.stack([zeros, zeros + constants.OBJECT_Y, z], -1)

    # ---- helpers for back-ends ---------------------------------------------------------------
    def _check_obj(self, obj: ObjectParams) -> ObjectParams:
        b = self.batch_size
        if obj.size.shape != (b, 3) or obj.mass.shape != (b,) or obj.type.shape != (b,):
            raise ValueError(
                f"obj must hold type ({b},), size ({b}, 3), mass ({b},), inertia_scale ({b},); "
                f"got {obj.type.shape}, {obj.size.shape}, {obj.mass.shape}"
            )
        if not isinstance(obj.type, jax.core.Tracer):
            given = np.asarray(obj.type)
            if not np.array_equal(given, self.types):
                raise ValueError(
                    "obj.type must equal Physics.types (each env slot has a fixed object type); "
                    "draw objects with mjxgrasp.env.cases.sample_objects(key, physics.types)"
                )
        # under jit the types are not known until run time: a slot given another type than its
        # own gets NaN sizes and mass, so its state is not finite and an env reads it as failed
        ok = jnp.asarray(obj.type) == jnp.asarray(self.types)
        nan = jnp.float32(jnp.nan)
        return ObjectParams(
            type=jnp.asarray(self.types),
            size=jnp.where(ok[:, None], jnp.asarray(obj.size, jnp.float32), nan),
            mass=jnp.where(ok, jnp.asarray(obj.mass, jnp.float32), nan),
            inertia_scale=jnp.asarray(obj.inertia_scale, jnp.float32),
        )

    def _qpos(self, obj_pos: jax.Array, wrist: jax.Array, finger: jax.Array) -> jax.Array:
        q = self.qpos_index
        b = self.batch_size
        qpos = jnp.zeros((b, self.nq), jnp.float32)
        qpos = qpos.at[:, 0:3].set(obj_pos).at[:, 3].set(1.0)
        w = q["wrist_x"]
        # wrist joints: x, y, z, yaw, pitch, roll
        qpos = qpos.at[:, w : w + 3].set(wrist[:, :3])
        qpos = qpos.at[:, w + 3].set(wrist[:, 5]).at[:, w + 4].set(wrist[:, 4])
        qpos = qpos.at[:, w + 5].set(wrist[:, 3])
        for i in range(3):
            qpos = qpos.at[:, q[f"proximal_{i + 1}"]].set(finger[:, i])
            qpos = qpos.at[:, q[f"flex_a_{i + 1}"]].set(FLEX_RATIO * finger[:, i])
            qpos = qpos.at[:, q[f"flex_b_{i + 1}"]].set(FLEX_RATIO * finger[:, i])
        return qpos

    def object_fields(self, obj: ObjectParams) -> dict[str, jax.Array]:
        """Per-env values of the object's model fields: every field that mj_setConst derives
        from the object's size, mass and inertia (tests/test_physics_c.py checks them against
        it). geom size/rbound/aabb; body mass, inertia, subtree mass; the constraint scaling
        body/dof_invweight0 of a free body; dof_M0, the diagonal of the mass matrix at qpos0,
        which MuJoCo C's mass matrix reads for the free body (without it the object moved with
        the MJCF's 0.25 kg / 0.001 kg m^2 whatever its case said)."""
        inert = inertia(obj)
        m = obj.mass
        inv_rot = jnp.mean(1.0 / inert, -1)
        return {
            "geom_size": geom_size(obj),
            "geom_rbound": geom_rbound(obj),
            "geom_aabb": geom_aabb(obj),
            "body_mass": m,
            "body_inertia": inert,
            "body_subtreemass": m,
            "body_invweight0": jnp.stack([1.0 / m, inv_rot], -1),
            "dof_invweight0": jnp.concatenate(
                [jnp.repeat((1.0 / m)[:, None], 3, -1), jnp.repeat(inv_rot[:, None], 3, -1)], -1
            ),
            "dof_M0": jnp.concatenate([jnp.repeat(m[:, None], 3, -1), inert], -1),
        }

    def world_subtreemass(self, t: int, mass: jax.Array) -> jax.Array:
        """Subtree mass of the world body (everything) with the object's mass `mass`."""
        model = self.models[t]
        rest = float(model.body_subtreemass[0] - model.body_mass[self.obj_body[t]])
        return rest + mass

    def _init(self, obj, qpos, ctrl) -> PhysState:  # pragma: no cover - abstract
        raise NotImplementedError

    def _step(self, state, ctrl, n_substeps) -> PhysState:  # pragma: no cover - abstract
        raise NotImplementedError


class TracedPhysics(Physics):
    """A back-end whose step is traced JAX (MJX-JAX, MJX-Warp): the state is qpos, qvel,
    qacc_warmstart and time (float32, leading axis B), stepped per object type by
    `_type_call(t, n_substeps)(fields, core, ctrl)` over that type's sub-batch."""

    def _type_call(self, t: int, n_substeps: int):  # pragma: no cover - abstract
        raise NotImplementedError

    def _run(self, obj: ObjectParams, core: dict, ctrl: jax.Array, n_substeps: int):
        fields = self.object_fields(obj)
        outs = []
        for t in self.present:
            idx = self.slots[t]
            sub = jax.tree.map(lambda x, idx=idx: x[idx], (fields, core, ctrl))
            outs.append(self._type_call(t, n_substeps)(*sub))
        return jax.tree.map(lambda *x: jnp.concatenate(x)[self._unperm], *outs)

    def host_qpos(self, state: PhysState) -> np.ndarray:
        """qpos (..., B, nq) float64 of a concrete state, on the host (for rendering)."""
        return np.asarray(state.core["qpos"], np.float64)

    def _init(self, obj, qpos, ctrl) -> PhysState:
        b = self.batch_size
        core = {
            "qpos": qpos,
            "qvel": jnp.zeros((b, self.nv)),
            "qacc_warmstart": jnp.zeros((b, self.nv)),
            "time": jnp.zeros((b,)),
        }
        _, ro = self._run(obj, core, ctrl, 0)
        return PhysState(core=core, ctrl=ctrl, obj=obj, readout=ro)

    def _step(self, state, ctrl, n_substeps) -> PhysState:
        core, ro = self._run(state.obj, state.core, ctrl, n_substeps)
        return PhysState(core=core, ctrl=ctrl, obj=state.obj, readout=ro)


__all__ = ["BOX", "CYLINDER", "Physics", "TracedPhysics", "type_schedule"]
