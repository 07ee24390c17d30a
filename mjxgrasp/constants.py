"""The numbers of the ReFlex TakkTile hand, the objects and the scene (SPEC 1-2, thesis 4.2-4.3).

One home for them, as mujoco_playground keeps one constants module per robot: the MJCF builder,
the physics back-ends, the env, the metrics' callers and the reports import them from here and
define none of their own. The episode's and the learner's settings are the config's
(configs/study.toml and its dataclasses: `EnvConfig`, `SamplingRanges`, `StudyConfig`); their
defaults that are thesis figures (the training ranges below) come from here too.
"""

from __future__ import annotations

import numpy as np

# objects -------------------------------------------------------------------------------------
BOX, CYLINDER, SPHERE = 0, 1, 2
OBJECT_TYPES: tuple[str, ...] = ("box", "cylinder", "sphere")  # names, indexed by the type id

# training ranges (thesis table 4.3, uniform; lengths are full extents in m, masses in kg)
MASS_RANGE = (0.1, 0.4)
BOX_SIDE_RANGE = (0.04, 0.10)
HEIGHT_RANGE = (0.13, 0.23)  # box and cylinder
CYLINDER_RADIUS_RANGE = (0.03, 0.05)
SPHERE_RADIUS_RANGE = (0.065, 0.08)
INERTIA_SCALE = 10.0  # the public simulator's inertia_scaling_factor

# spawn: the object's centre at (0, OBJECT_Y, h / 2 + SPAWN_CLEARANCE) in the world; the sphere
# mount's axis is at (0, OBJECT_Y)
OBJECT_Y = 0.2
SPAWN_CLEARANCE = 0.01

# the world's gravity, m/s^2, along -z (the MJCF's option and the metrics' task wrench m g)
GRAVITY = 9.81

# the spheres' mount: a bowl of 4 plates (SPEC 2)
MOUNT_TILT = np.deg2rad(5.0)
MOUNT_Z0 = 0.01  # height of the bowl's apex plane through the mount axis
MOUNT_PLATE_HALF = (0.05, 0.025, 0.004)  # radial, tangential, thickness halves

# hand geometry (SPEC 1; shell frame: the hand's base frame, fingers along +z) ----------------
TCP_IN_SHELL = np.array([0.02, 0.0, 0.09228])
PALM_SURFACE_Z = 0.084  # palm contact surface in the shell frame
PALM_WIDTH = 0.084  # across the palm, along the TCP y axis (the ground test of SPEC 2)
PALM_CAPSULE_R = 0.015
FINGER_CAPSULE_R = 0.0075
# links in the order of the contact readout and the observation
LINK_BODIES = ("palm", "proximal_1", "proximal_2", "proximal_3", "distal_1", "distal_2", "distal_3")
NUM_LINKS = len(LINK_BODIES)
NUM_JOINT_INPUTS = 7  # observed joints: proximal 1-3, distal (flexure) 1-3, preshape
PROXIMAL_RANGE = (0.0, np.pi)  # rad, the proximal joints' range

# actuators, in the MJCF's order: wrist x, y, z, roll, pitch, yaw | proximal 1-3 | flexure a/b per
# finger | preshape 1-2
NU = 17
CTRL_DIM = 9  # what the back-ends take: wrist target pose (6) + proximal targets (3)
FLEX_RATIO = 0.2  # each flexure's target per rad of its proximal's target

# the ground-truth grasp: TCP at the object's centre + GT_OFFSET (world), palm facing +y
GT_ORIENTATION = np.array([-np.pi / 2, 0.0, 0.0])  # rpy
GT_OFFSET = np.array([0.0, -0.05, 0.0])

# wrist errors must keep the palm this far above the ground (SPEC 2)
MIN_GROUND_CLEARANCE = 0.02
