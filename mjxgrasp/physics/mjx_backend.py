"""MJX-JAX back-end: per-type sub-batches of mjx.step under vmap, object fields per env.

Each object type has its own mjx.Model (geom types are static in MJX). The env function
rewrites the object's model fields from the env's ObjectParams inside vmap (so the batched
model fields cost nothing to "reset": they are recomputed every step from the state), then
runs n_substeps of mjx.step. MJX's cho_factor/cho_solve are replaced by an unrolled Cholesky
while tracing (physics.cholesky), which cures the batched-LAPACK hang seen on this CPU.
"""

from __future__ import annotations

import importlib.metadata
import warnings

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjxgrasp.physics.base import TracedPhysics
from mjxgrasp.physics.cholesky import unrolled_cholesky
from mjxgrasp.physics.types import aggregate_readout, full_ctrl
from mjxgrasp.scene.mjcf import LINK_BODIES

# the versions whose private collision internals `contact_slot_geoms` reads (tests/test_patches.py
# checks it against MJX's own collision pass); any other version takes that pass instead
VERIFIED_VERSIONS = {"mujoco": "4.0.1", "mujoco-mjx": "3.17.0"}


def installed_versions() -> dict[str, str]:
    """The installed versions of the packages in VERIFIED_VERSIONS."""
    return {name: importlib.metadata.version(name) for name in VERIFIED_VERSIONS}


def contact_slot_geoms(m) -> np.ndarray:
    """(ncon, 2) geom ids of MJX's fixed contact buffer, in the order mjx collision() emits.

    The one reader of MJX's private collision internals: on the verified versions the order is
    worked out from them (instant); on any other version it is read from a jitted kinematics and
    collision pass of the model (seconds), with a warning."""
    if installed_versions() == VERIFIED_VERSIONS:
        try:
            return _slot_geoms_from_internals(m)
        except (ImportError, AttributeError, KeyError, TypeError):  # the internals moved
            pass
    warnings.warn(
        f"MJX's contact slots are read from a collision pass: {installed_versions()} are not "
        f"the versions verified for reading them directly ({VERIFIED_VERSIONS})",
        stacklevel=2,
    )
    return _slot_geoms_from_collision(m)


def _slot_geoms_from_internals(m) -> np.ndarray:
    """Mirrors collision_driver.collision: groups in _geom_groups order, each pair repeated by its
    collision function's ncon, then concatenated by ascending condim (no culling is set)."""
    from mujoco.mjx._src import collision_driver

    by_condim: dict[int, list[np.ndarray]] = {}
    for key, geoms in collision_driver._geom_groups(m).items():
        g = np.asarray(geoms)[:, :2]
        ncon = collision_driver._COLLISION_FUNC[key.types].ncon
        by_condim.setdefault(key.condim, []).append(np.repeat(g, ncon, axis=0))
    out = [np.concatenate(by_condim[c]) for c in sorted(by_condim)]
    return np.concatenate(out) if out else np.zeros((0, 2), int)


def _slot_geoms_from_collision(m) -> np.ndarray:
    """The contact buffer's geom ids after mjx.kinematics and mjx.collision at qpos0 (every slot
    carries its pair's ids, touching or not)."""
    mx = mjx.put_model(m)
    geom = jax.jit(lambda d: mjx.collision(mx, mjx.kinematics(mx, d))._impl.contact.geom)
    return np.asarray(geom(mjx.make_data(m))).astype(int)


class MjxPhysics(TracedPhysics):
    """MJX-JAX back-end (jit + vmap; runs on CPU, GPU or TPU)."""

    backend = "mjx"

    def __init__(self, config, batch_size, types=None):
        super().__init__(config, batch_size, types)
        if self.config.noslip_iterations > 0:
            warnings.warn(
                f"noslip_iterations={self.config.noslip_iterations} is ignored by MJX (it has no "
                "no-slip solver): grasps creep as in docs/RESULTS.md 'Spheres', so results differ "
                "from the MuJoCo C back-end",
                stacklevel=2,
            )
        self.mx = {}
        self.dtemplate = {}
        self.layout = {}
        for t in self.present:
            m = self.models[t]
            self.mx[t] = mjx.put_model(m)
            self.dtemplate[t] = mjx.make_data(m)
            self.layout[t] = self._layout(m, self.dtemplate[t])

    def _layout(self, m, d) -> dict:
        geoms = contact_slot_geoms(m)
        dim = np.asarray(d._impl.contact.dim)
        addr = np.asarray(d._impl.contact.efc_address)
        assert geoms.shape[0] == dim.shape[0], (geoms.shape, dim.shape)
        body = m.geom_bodyid[geoms]
        obj_b = m.body("object").id
        link_of_body = {m.body(n).id: i for i, n in enumerate(LINK_BODIES)}
        slots, link, sign = [], [], []
        for s, (b1, b2) in enumerate(body):
            if b2 == obj_b and b1 in link_of_body:
                slots.append(s), link.append(link_of_body[b1]), sign.append(1.0)
            elif b1 == obj_b and b2 in link_of_body:
                slots.append(s), link.append(link_of_body[b2]), sign.append(-1.0)
        ground = m.geom("ground").id
        is_obj = (body == obj_b).any(-1)
        ground_slots = np.flatnonzero(is_obj & (geoms == ground).any(-1))
        mount_slots = np.zeros(0, int)
        if "mount" in [m.body(i).name for i in range(m.nbody)]:
            mb = m.body("mount").id
            mount_slots = np.flatnonzero(is_obj & (body == mb).any(-1))
        slots = np.asarray(slots, int)
        d_ = dim[slots]
        if (d_ != d_[0]).any():
            raise ValueError("hand-object contacts must share one condim")
        return {
            "slots": slots,
            "link": np.asarray(link, int),
            "sign": np.asarray(sign, np.float32),
            "addr": addr[slots],
            "condim": int(d_[0]),
            "ground": ground_slots,
            "mount": mount_slots,
            "elliptic": m.opt.cone == 1,
        }

    # ---- per env, unbatched -----------------------------------------------------------------
    def _model(self, t: int, fields: dict) -> mjx.Model:
        mx = self.mx[t]
        g, b, dof = self.obj_geom[t], self.obj_body[t], self.obj_dof
        return mx.replace(
            geom_size=jnp.asarray(mx.geom_size).at[g].set(fields["geom_size"]),
            geom_rbound=jnp.asarray(mx.geom_rbound).at[g].set(fields["geom_rbound"]),
            body_mass=jnp.asarray(mx.body_mass).at[b].set(fields["body_mass"]),
            body_inertia=jnp.asarray(mx.body_inertia).at[b].set(fields["body_inertia"]),
            body_invweight0=jnp.asarray(mx.body_invweight0).at[b].set(fields["body_invweight0"]),
            dof_invweight0=jnp.asarray(mx.dof_invweight0)
            .at[dof : dof + 6]
            .set(fields["dof_invweight0"]),
        )

    def _raw(self, t: int, d) -> tuple:
        lay = self.layout[t]
        c = d._impl.contact
        s = lay["slots"]
        frame = c.frame[s]
        efc = d._impl.efc_force
        condim = lay["condim"]
        if lay["elliptic"]:
            f_cf = efc[lay["addr"][:, None] + np.arange(3)[None]]
        else:
            # pyramidal: 2 (condim - 1) edge forces per contact
            rows = efc[lay["addr"][:, None] + np.arange(2 * (condim - 1))[None]]
            fric = c.friction[s]
            fn = jnp.sum(rows, -1)
            ft = jnp.stack(
                [(rows[:, 2 * j] - rows[:, 2 * j + 1]) * fric[:, j] for j in range(2)], -1
            )
            f_cf = jnp.concatenate([fn[:, None], ft], -1)
        sign = jnp.asarray(lay["sign"])[:, None]
        force = jnp.einsum("si,sij->sj", f_cf, frame) * sign
        normal = frame[:, 0] * sign
        active = c.dist[s] < 0
        ground = jnp.any(c.dist[lay["ground"]] < 0)
        mount = jnp.any(c.dist[lay["mount"]] < 0) if lay["mount"].size else jnp.array(False)
        return active, force, c.pos[s], normal, ground, mount

    def _env(self, t: int, fields: dict, core: dict, ctrl: jax.Array, n_substeps: int):
        m = self._model(t, fields)
        d = self.dtemplate[t].replace(
            qpos=core["qpos"],
            qvel=core["qvel"],
            qacc_warmstart=core["qacc_warmstart"],
            time=core["time"],
            ctrl=full_ctrl(ctrl),
        )
        with unrolled_cholesky():
            if n_substeps == 0:
                d = mjx.forward(m, d)
            else:
                d = jax.lax.fori_loop(0, n_substeps, lambda _, x: mjx.step(m, x), d)
        active, force, pos, normal, ground, mount = self._raw(t, d)
        ro = aggregate_readout(
            self.layout[t]["link"],
            active,
            force,
            pos,
            normal,
            d.qpos,
            d.qvel,
            ground,
            mount,
            d.time,
        )
        new_core = {
            "qpos": d.qpos,
            "qvel": d.qvel,
            "qacc_warmstart": d.qacc_warmstart,
            "time": d.time,
        }
        return new_core, ro

    # ---- batched ------------------------------------------------------------------------------
    def _type_call(self, t: int, n_substeps: int):
        return jax.vmap(lambda f, c, u: self._env(t, f, c, u, n_substeps))
