"""MJX-Warp back-end: MuJoCo Warp (shipped inside mujoco-mjx) with its no-slip solver, on GPUs.

`mjx.put_model(m, impl="warp")` and `mjx.step` run MuJoCo Warp kernels through JAX's FFI, so the
step is jit-able and vmap-able like MJX-JAX, but the physics is MuJoCo's own algorithm set,
including the no-slip post-solver that MJX-JAX lacks (without it squeezed objects creep out of the
grip: docs/RESULTS.md, "Spheres"). It has no automatic differentiation.

Per-type sub-batches as in the other back-ends; each env's object fields are written into its
model inside vmap (Warp batches model fields per world). Sensing reads the same contact sensors
as the C back-end (`physics.sensors`).

Warp keeps one contact buffer for all the worlds of a call (`naconmax`), so its size must follow
the number of worlds, which an outer `jax.vmap` (models, reset pools, brax's wrappers) multiplies.
The step is therefore a `jax.custom_batching.custom_vmap` function whose batching rule folds every
vmapped axis into the world axis: at the bottom the world count is a concrete shape, and the Data
template is made for it (cached per count). A world whose contacts or constraints overflow its
share is marked blown up (NaN readout), which the env contains like any other blow-up.
"""

from __future__ import annotations

import functools
import threading

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjxgrasp.physics.base import TracedPhysics
from mjxgrasp.physics.sensors import sensor_layout, sensor_slots
from mjxgrasp.physics.types import aggregate_readout, full_ctrl

# per world: the hand-object pairs give at most ~20 points, object-ground 4-8, hand-ground and
# mount a few more; constraint rows are condim (4) per elliptic contact plus joint limits
CONTACTS_PER_WORLD = 48
CONSTRAINTS_PER_WORLD = 256


def warp_available() -> bool:
    """Whether warp-lang (MJX's Warp implementation) is importable."""
    try:
        import mujoco.mjx.warp as mjx_warp
    except ImportError:  # pragma: no cover - mujoco-mjx always ships the module
        return False
    return bool(getattr(mjx_warp, "WARP_INSTALLED", False))


def _fold(tree, batched, axis_size: int):
    """Broadcast unbatched leaves to `axis_size` and fold (axis, N, ...) into (axis * N, ...)."""

    def fold(x, b):
        x = x if b else jnp.broadcast_to(x, (axis_size,) + x.shape)
        return x.reshape((axis_size * x.shape[1],) + x.shape[2:])

    return jax.tree.map(fold, tree, batched)


def quiet_warp() -> None:
    """No start-up banner or per-kernel "Module ... load" lines from Warp (kernels compile once,
    then load from ~/.cache/warp); its warnings and errors still print."""
    import warp

    warp.config.log_level = max(warp.config.log_level, warp.LOG_WARNING)


def _solver_caps() -> int:
    """Warp's per-world overflow bits (mujoco_warp OverflowType) that are not failures: buffers
    that ran out (contacts, constraint rows, collision scratch) make the physics wrong, but the
    solver's and line search's iteration caps are reached routinely by MuJoCo C too
    (iterations = 6 by design)."""
    from mujoco.mjx.third_party.mujoco_warp import OverflowType

    return int(OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS)


class WarpPhysics(TracedPhysics):
    """MJX-Warp back-end (jit + vmap; CUDA GPUs, and the CPU for checks on small batches)."""

    backend = "warp"
    contact_sensors = True

    def __init__(self, config, batch_size, types=None, device: jax.Device | None = None):
        if not warp_available():
            raise RuntimeError(
                "physics='warp' needs warp-lang (pip install warp-lang==1.18.0, which "
                "scripts/setup.sh installs); choose physics='c' or 'mjx' otherwise"
            )
        quiet_warp()
        self.solver_caps = _solver_caps()
        super().__init__(config, batch_size, types)
        self.device = device or jax.devices()[0]
        self.sensors = {t: sensor_layout(self.models[t]) for t in self.present}
        self.mx = {t: self._put_model(t) for t in self.present}
        self._templates: dict[tuple[int, int], mjx.Data] = {}
        self._lock = threading.Lock()
        self._calls = {}

    def _put_model(self, t: int) -> mjx.Model:
        mx = mjx.put_model(self.models[t], impl="warp", device=self.device)
        warp_opt = mx.opt._impl
        # print warnings for real overflows only
        quiet = warp_opt.replace(warn_overflow=int(warp_opt.warn_overflow) & ~self.solver_caps)
        return mx.replace(opt=mx.opt.replace(_impl=quiet))

    # ---- Data templates sized for the worlds of one call ---------------------------------------
    def template(self, t: int, worlds: int) -> mjx.Data:
        """Warp Data for `worlds` worlds of type `t` (contact buffer shared by all of them)."""
        key = (t, int(worlds))
        with self._lock:
            if key not in self._templates:
                # made while tracing (the world count is known only there): evaluate eagerly
                with jax.ensure_compile_time_eval():
                    self._templates[key] = mjx.make_data(
                        self.models[t],
                        impl="warp",
                        device=self.device,
                        naconmax=CONTACTS_PER_WORLD * int(worlds),
                        njmax=CONSTRAINTS_PER_WORLD,
                    )
            return self._templates[key]

    # ---- one env, unbatched ----------------------------------------------------------------------
    def _model(self, t: int, fields: dict) -> mjx.Model:
        # MuJoCo Warp has no dof_M0 (its mass matrix comes from body_mass and body_inertia)
        mx = self.mx[t]
        g, b, dof = self.obj_geom[t], self.obj_body[t], self.obj_dof
        aabb = jnp.asarray(mx.geom_aabb)
        aabb = aabb.at[g].set(fields["geom_aabb"].reshape(aabb.shape[1:]))
        return mx.replace(
            geom_size=jnp.asarray(mx.geom_size).at[g].set(fields["geom_size"]),
            geom_rbound=jnp.asarray(mx.geom_rbound).at[g].set(fields["geom_rbound"]),
            geom_aabb=aabb,
            body_mass=jnp.asarray(mx.body_mass).at[b].set(fields["body_mass"]),
            body_inertia=jnp.asarray(mx.body_inertia).at[b].set(fields["body_inertia"]),
            body_subtreemass=jnp.asarray(mx.body_subtreemass)
            .at[b]
            .set(fields["body_subtreemass"])
            .at[0]
            .set(self.world_subtreemass(t, fields["body_subtreemass"])),
            body_invweight0=jnp.asarray(mx.body_invweight0).at[b].set(fields["body_invweight0"]),
            dof_invweight0=jnp.asarray(mx.dof_invweight0)
            .at[dof : dof + 6]
            .set(fields["dof_invweight0"]),
        )

    def _env(self, t: int, template, fields, core, ctrl, n_substeps: int):
        m = self._model(t, fields)
        d = template.replace(
            qpos=core["qpos"],
            qvel=core["qvel"],
            qacc_warmstart=core["qacc_warmstart"],
            time=core["time"],
            ctrl=full_ctrl(ctrl),
        )
        if n_substeps == 0:
            d = mjx.forward(m, d)
        else:
            d = jax.lax.fori_loop(0, n_substeps, lambda _, x: mjx.step(m, x), d)
        lay = self.sensors[t]
        sens = d.sensordata
        found, force, pos, normal = sensor_slots(lay, sens)
        ground = sens[lay.ground_adr] > 0
        mount = sens[lay.mount_adr] > 0 if lay.mount_adr is not None else jnp.array(False)
        # an overflowing world lost contacts or constraint rows: its physics is wrong, so it
        # reads as blown up (the env marks it failed and keeps it out of training)
        bad = (d._impl.overflow & ~self.solver_caps) != 0
        qpos = jnp.where(bad, jnp.nan, d.qpos)
        ro = aggregate_readout(
            lay.slot_link, found, force, pos, normal, qpos, d.qvel, ground, mount, d.time
        )
        new_core = {
            "qpos": qpos,
            "qvel": d.qvel,
            "qacc_warmstart": d.qacc_warmstart,
            "time": d.time,
        }
        return new_core, ro

    def _type_call(self, t: int, n_substeps: int):
        """jit-able f(fields, core, ctrl) over a leading world axis whose vmap rule folds outer
        vmapped axes into that world axis (see module docstring)."""
        key = (t, n_substeps)
        if key in self._calls:
            return self._calls[key]

        @jax.custom_batching.custom_vmap
        def call(fields, core, ctrl):
            worlds = ctrl.shape[0]
            template = self.template(t, worlds)
            env = functools.partial(self._env, t, template, n_substeps=n_substeps)
            return jax.vmap(env)(fields, core, ctrl)

        @call.def_vmap
        def call_vmap(axis_size, in_batched, fields, core, ctrl):
            args = _fold((fields, core, ctrl), tuple(in_batched), axis_size)
            out = call(*args)
            out = jax.tree.map(lambda x: x.reshape((axis_size, -1) + x.shape[1:]), out)
            return out, jax.tree.map(lambda _: True, out)

        self._calls[key] = call
        return call
