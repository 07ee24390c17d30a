"""Scene: MJCF builder of the ReFlex hand + object + mount, and object parameters.

The hand's and objects' numbers live in `mjxgrasp.constants`; the training sampler of objects in
`mjxgrasp.env.cases` (it reads the config's `[env.ranges]`).
"""

from mjxgrasp.scene.mjcf import SceneConfig, build_mjcf, sphere_rest_height
from mjxgrasp.scene.objects import ObjectParams, make_object_params, object_height

__all__ = [
    "ObjectParams",
    "SceneConfig",
    "build_mjcf",
    "make_object_params",
    "object_height",
    "sphere_rest_height",
]
