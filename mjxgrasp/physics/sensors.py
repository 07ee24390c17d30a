"""Per-link contact readout from MuJoCo contact sensors (the C and MJX-Warp back-ends).

The scene's sensors (`build_mjcf(..., sensors=True)`): one contact sensor per hand link with
`data="found force pos normal tangent"` (13 numbers a slot, 4 slots for the palm, 3 per finger
link, largest force first), one "found" sensor for object-ground and, for spheres, object-mount.
`SensorLayout` holds their static addresses; `sensor_slots` turns sensordata into the raw slot
arrays that `types.aggregate_readout` takes.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax.numpy as jnp
import mujoco
import numpy as np

from mjxgrasp.scene.mjcf import LINK_BODIES, num_slots_c

SLOT_FIELDS = 13  # found, force (3, contact frame), pos (3), normal (3), tangent (3)


@dataclass(frozen=True)
class SensorLayout:
    """Static sensordata addresses of one object type's model."""

    slot_adr: np.ndarray  # (S,) first address of each contact slot
    slot_link: np.ndarray  # (S,) link index of each slot
    ground_adr: int
    mount_adr: int | None  # spheres only
    nsensordata: int


def sensor_layout(model: mujoco.MjModel) -> SensorLayout:
    """Addresses of the link, ground and mount sensors in `model`'s sensordata."""
    cols, link = [], []
    for li, body in enumerate(LINK_BODIES):
        adr = int(model.sensor_adr[model.sensor(f"c_{body}").id])
        for k in range(num_slots_c(body)):
            cols.append(adr + k * SLOT_FIELDS)
            link.append(li)
    names = [model.sensor(i).name for i in range(model.nsensor)]
    mount = int(model.sensor_adr[model.sensor("c_mount").id]) if "c_mount" in names else None
    return SensorLayout(
        slot_adr=np.asarray(cols),
        slot_link=np.asarray(link),
        ground_adr=int(model.sensor_adr[model.sensor("c_ground").id]),
        mount_adr=mount,
        nsensordata=int(model.nsensordata),
    )


def sensor_slots(layout: SensorLayout, sens):
    """(found, force_world, pos, normal) of every slot from sensordata (..., nsensordata)."""
    slot = sens[..., layout.slot_adr[:, None] + np.arange(SLOT_FIELDS)[None]]  # (..., S, 13)
    found = slot[..., 0] > 0
    f_cf, pos, normal, tan = slot[..., 1:4], slot[..., 4:7], slot[..., 7:10], slot[..., 10:13]
    t2 = jnp.cross(normal, tan)
    force = f_cf[..., :1] * normal + f_cf[..., 1:2] * tan + f_cf[..., 2:3] * t2
    return found, force, pos, normal
