"""MuJoCo C back-end: mujoco.batch.Batch per object type, called through jax.pure_callback.

The state travels in JAX as MuJoCo's mjSTATE_INTEGRATION rows (float64, incl. the solver
warmstart and ctrl), bit-cast to uint32 pairs so nothing is lost without jax x64. Each call
loads the rows, writes every env's object model fields (Batch.expand: per-simulation model
copies of geom_size/rbound/aabb, the object's bvh_aabb, body mass/inertia/subtree mass/
invweight0, dof_invweight0 and dof_M0: every constant mj_setConst derives from the object) from
the ObjectParams carried in the state, steps on all cores, and returns the rows plus the contact
sensors (per link: up to 4/3 contacts, largest force first). step is therefore a pure function
of (state, ctrl): re-running it from an old state gives the same result.
"""

from __future__ import annotations

import os
import threading

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import batch as mjbatch

from mjxgrasp.constants import NU
from mjxgrasp.physics.base import Physics
from mjxgrasp.physics.sensors import sensor_layout, sensor_slots
from mjxgrasp.physics.types import PhysState, aggregate_readout, full_ctrl

# object model fields written per simulation, and their per-env ndim in Physics.object_fields
_EXPANDED = (
    "geom_size",
    "geom_rbound",
    "geom_aabb",
    "bvh_aabb",
    "body_mass",
    "body_inertia",
    "body_subtreemass",
    "body_invweight0",
    "dof_invweight0",
    "dof_M0",
)
_FIELD_NDIM = {
    "geom_size": 2,
    "geom_rbound": 1,
    "geom_aabb": 2,
    "body_mass": 1,
    "body_inertia": 2,
    "body_subtreemass": 1,
    "body_invweight0": 2,
    "dof_invweight0": 2,
    "dof_M0": 2,
}


class CPhysics(Physics):
    """MuJoCo C back-end (all CPU cores), usable inside jit through pure_callback."""

    backend = "c"
    contact_sensors = True
    # "expand_dims": an outer jax.vmap becomes one call on n x B sims (bench/physics.py
    # --vmap measures it against "sequential", one call per model)
    vmap_method = "expand_dims"

    def __init__(self, config, batch_size, types=None, nthread: int | None = None):
        super().__init__(config, batch_size, types)
        self.nthread = nthread or os.cpu_count() or 1
        self._lock = threading.Lock()
        # Batch objects per number of model copies n (n > 1 under an outer jax.vmap, whose
        # axis is flattened into n x B simulations); n = 1 is built now, others on first use
        self._sims: dict[int, dict[int, tuple[mjbatch.Batch, dict, np.ndarray]]] = {}
        sims = self._sims_for(1)
        self.batches = {t: sims[t][0] for t in self.present}
        self.expanded = {t: sims[t][1] for t in self.present}
        # row length differs between the type models; rows are padded to the longest
        self.nstate = max(bt.nstate for bt in self.batches.values())
        self.sensors = {t: sensor_layout(self.models[t]) for t in self.present}
        self.nsens = max(self.models[t].nsensordata for t in self.present)

    # ---- host side ----------------------------------------------------------------------------
    def _sims_for(self, n: int) -> dict[int, tuple[mjbatch.Batch, dict, np.ndarray]]:
        """Per type: Batch of n x (type's slots) sims, its expanded object fields, and the
        flat env indices (copy k, slot i -> k * B + i) they simulate."""
        if n not in self._sims:
            out = {}
            for t in self.present:
                idx = (np.arange(n)[:, None] * self.batch_size + self.slots[t][None]).ravel()
                bt = mjbatch.Batch(self.models[t], nsim=idx.size, nthread=self.nthread)
                out[t] = (bt, {k: bt.expand(k) for k in _EXPANDED}, idx)
            self._sims[n] = out
        return self._sims[n]

    def _write_objects(self, t: int, fields: dict[str, np.ndarray], n: int = 1) -> None:
        _, ex, idx = self._sims_for(n)[t]
        g, b, dof = self.obj_geom[t], self.obj_body[t], self.obj_dof
        ex["geom_size"][:, g] = fields["geom_size"][idx]
        ex["geom_rbound"][:, g] = fields["geom_rbound"][idx]
        aabb = fields["geom_aabb"][idx]
        ex["geom_aabb"][:, g] = aabb
        # the object body's bounding-volume tree is its one geom, at the body origin
        node = int(self.models[t].body_bvhadr[b])
        ex["bvh_aabb"][:, node] = aabb
        mass = fields["body_mass"][idx]
        ex["body_mass"][:, b] = mass
        ex["body_inertia"][:, b] = fields["body_inertia"][idx]
        ex["body_subtreemass"][:, b] = mass
        ex["body_subtreemass"][:, 0] = self.world_subtreemass(t, mass)
        ex["body_invweight0"][:, b] = fields["body_invweight0"][idx]
        ex["dof_invweight0"][:, dof : dof + 6] = fields["dof_invweight0"][idx]
        ex["dof_M0"][:, dof : dof + 6] = fields["dof_M0"][idx]

    def _host(self, rows_u32, fields, ctrl_full, qpos_init, n_substeps):
        """Numpy side of a call. Arguments may carry extra leading axes (vmap_method
        "expand_dims": size 1 where an argument is not batched); they are broadcast, flattened
        into n x B envs and restored on the outputs."""
        b = self.batch_size
        args = {"rows": (rows_u32, 2), "ctrl": (ctrl_full, 2)}
        args.update({k: (v, _FIELD_NDIM[k]) for k, v in fields.items()})
        if qpos_init is not None:
            args["qpos"] = (qpos_init, 2)
        lead = np.broadcast_shapes(*(np.shape(a)[: np.ndim(a) - nd] for a, nd in args.values()))
        n = int(np.prod(lead, dtype=np.int64))

        def flat(a, nd):
            a = np.asarray(a)
            a = np.broadcast_to(a, lead + a.shape[a.ndim - nd :])
            return a.reshape((n * b,) + a.shape[len(lead) + 1 :])

        rows = np.ascontiguousarray(flat(*args["rows"])).view(np.float64).copy()
        ctrl = flat(*args["ctrl"]).astype(np.float64)
        flds = {k: flat(*args[k]).astype(np.float64) for k in fields}
        qinit = flat(*args["qpos"]).astype(np.float64) if qpos_init is not None else None
        sens = np.zeros((n * b, self.nsens), np.float32)
        qpos = np.zeros((n * b, self.nq), np.float32)
        qvel = np.zeros((n * b, self.nv), np.float32)
        time = np.zeros((n * b,), np.float32)
        with self._lock:
            sims = self._sims_for(n)
            for t in self.present:
                bt, _, idx = sims[t]
                self._write_objects(t, flds, n)
                if qinit is not None:
                    bt.reset(stage=mujoco.mjtStage.mjSTAGE_NONE.value)
                    bt.qpos[:] = qinit[idx]
                    bt.ctrl[:] = ctrl[idx]
                    bt.forward()
                else:
                    bt.state[:] = rows[idx, : bt.nstate]
                    bt.ctrl[:] = ctrl[idx]
                    bt.step(nstep=n_substeps)
                rows[idx, : bt.nstate] = bt.state
                sd = bt.sensordata
                sens[idx, : sd.shape[1]] = sd
                qpos[idx], qvel[idx], time[idx] = bt.qpos, bt.qvel, bt.time
        out = (rows.view(np.uint32), sens, qpos, qvel, time)
        return tuple(o.reshape(lead + (b,) + o.shape[1:]) for o in out)

    def _call(self, rows, obj, ctrl, qpos_init, n_substeps):
        b = self.batch_size
        shapes = (
            jax.ShapeDtypeStruct((b, 2 * self.nstate), jnp.uint32),
            jax.ShapeDtypeStruct((b, self.nsens), jnp.float32),
            jax.ShapeDtypeStruct((b, self.nq), jnp.float32),
            jax.ShapeDtypeStruct((b, self.nv), jnp.float32),
            jax.ShapeDtypeStruct((b,), jnp.float32),
        )
        fields = self.object_fields(obj)
        fc = full_ctrl(ctrl)
        assert fc.shape[-1] == NU
        if qpos_init is None:

            def cb(r, f, u):
                return self._host(r, f, u, None, n_substeps)

            out = jax.pure_callback(cb, shapes, rows, fields, fc, vmap_method=self.vmap_method)
        else:

            def cb(r, f, u, q):
                return self._host(r, f, u, q, 0)

            out = jax.pure_callback(
                cb, shapes, rows, fields, fc, qpos_init, vmap_method=self.vmap_method
            )
        new_rows, sens, qpos, qvel, time = out
        return new_rows, self._readout(sens, qpos, qvel, time)

    def _readout(self, sens, qpos, qvel, time):
        # the link sensors sit at the same addresses in every type's model
        layout = self.sensors[self.present[0]]
        found, force, pos, normal = sensor_slots(layout, sens)
        ground = jnp.zeros(self.batch_size, bool)
        mount = jnp.zeros(self.batch_size, bool)
        for t in self.present:
            idx, lay = self.slots[t], self.sensors[t]
            ground = ground.at[idx].set(sens[idx, lay.ground_adr] > 0)
            if lay.mount_adr is not None:
                mount = mount.at[idx].set(sens[idx, lay.mount_adr] > 0)
        fn = jax.vmap(lambda *a: aggregate_readout(layout.slot_link, *a))
        return fn(found, force, pos, normal, qpos, qvel, ground, mount, time)

    # ---- interface ----------------------------------------------------------------------------
    def _init(self, obj, qpos, ctrl) -> PhysState:
        rows = jnp.zeros((self.batch_size, 2 * self.nstate), jnp.uint32)
        rows, ro = self._call(rows, obj, ctrl, qpos, 0)
        return PhysState(core=rows, ctrl=ctrl, obj=obj, readout=ro)

    def host_qpos(self, state: PhysState) -> np.ndarray:
        """qpos (..., B, nq) float64 of a concrete state, on the host (for rendering)."""
        rows = np.ascontiguousarray(np.asarray(state.core)).view(np.float64)
        return rows[..., 1 : 1 + self.nq]  # mjSTATE_INTEGRATION rows start with the time

    def _step(self, state, ctrl, n_substeps) -> PhysState:
        rows, ro = self._call(state.core, state.obj, ctrl, None, n_substeps)
        return PhysState(core=rows, ctrl=ctrl, obj=state.obj, readout=ro)
