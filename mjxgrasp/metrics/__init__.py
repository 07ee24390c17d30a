"""Analytic grasp-quality metrics in JAX: one grasp per call, batches via jax.vmap.

Conventions: contacts are padded to C slots and selected by a boolean ``mask`` (C,); normals are
unit vectors from the hand into the object; forces are those the hand applies to the object;
positions, forces and com share one frame. float32 by default, float64 under jax x64.
"""

from mjxgrasp.metrics.cones import contact_frames, friction_cone_edges, tangent_basis
from mjxgrasp.metrics.quality import epsilon_force, epsilon_torque, epsilon_wrench, force_closure
from mjxgrasp.metrics.stability import (
    delta_cur,
    delta_task,
    grasp_matrix,
    tangential_margins,
    task_forces,
)

__all__ = [
    "contact_frames",
    "delta_cur",
    "delta_task",
    "epsilon_force",
    "epsilon_torque",
    "epsilon_wrench",
    "force_closure",
    "friction_cone_edges",
    "grasp_matrix",
    "tangent_basis",
    "tangential_margins",
    "task_forces",
]
