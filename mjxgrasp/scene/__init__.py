"""Scene: MJCF builder of the ReFlex hand + object + mount, and object parameters."""

from mjxgrasp.scene.mjcf import (
    LINK_BODIES,
    NUM_LINKS,
    PALM_SURFACE_Z,
    TCP_IN_SHELL,
    SceneConfig,
    build_mjcf,
    sphere_rest_height,
)
from mjxgrasp.scene.objects import (
    BOX,
    CYLINDER,
    SPHERE,
    TYPE_NAMES,
    ObjectParams,
    make_object_params,
    object_height,
    sample_object_params,
)

__all__ = [
    "BOX",
    "CYLINDER",
    "LINK_BODIES",
    "NUM_LINKS",
    "PALM_SURFACE_Z",
    "SPHERE",
    "TCP_IN_SHELL",
    "TYPE_NAMES",
    "ObjectParams",
    "SceneConfig",
    "build_mjcf",
    "make_object_params",
    "object_height",
    "sample_object_params",
    "sphere_rest_height",
]
