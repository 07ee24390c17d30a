"""MJCF of the ReFlex TakkTile hand (SPEC 1), ground, one object and the sphere mount (SPEC 2).

One XML per object type (MJX geom types are static). The hand is built of capsules only, so
every hand geom that can touch the object collides with boxes, cylinders and spheres in MJX-JAX
(SPEC 9: box/mesh-cylinder is missing there). Frames:

- world: z up, object at (0, OBJECT_Y, .) upright (constants.py).
- "wrist" body: its 6 joints (slide x, y, z; hinge z, y, x) are the TCP pose in the world:
  qpos[0:3] = TCP position, qpos[3:6] = (yaw, pitch, roll) ... stored as roll/pitch/yaw by
  the back-ends (R = Rz(yaw) Ry(pitch) Rx(roll), the ROS/URDF rpy convention).
- "shell" body (hand base frame, fingers along +z) sits at -TCP_IN_SHELL in the wrist frame,
  so the TCP (0.02, 0, 0.09228) in the shell is the wrist origin. The TCP frame is parallel
  to the shell frame.

Finger closing is rotation of the proximal joints about (0, -1, 0): at 0 the fingers lie
splayed outward, at about 1.85 rad they point along +z, beyond that they curl over the palm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjxgrasp import constants
from mjxgrasp.constants import (
    BOX,
    CYLINDER,
    FINGER_CAPSULE_R,
    GRAVITY,
    LINK_BODIES,
    MOUNT_PLATE_HALF,
    MOUNT_TILT,
    MOUNT_Z0,
    OBJECT_TYPES,
    PALM_CAPSULE_R,
    PALM_SURFACE_Z,
    SPHERE,
    TCP_IN_SHELL,
)

# collision bits: hand 1, object 2, ground/mount 4, hand housing 8
_HAND, _OBJ, _GROUND, _HOUSING = 1, 2, 4, 8

# the object geom's nominal half height (box and cylinder; rewritten per env)
_NOMINAL_HALF_HEIGHT = 0.09

_INTEGRATOR_XML = {"implicitfast": "implicitfast", "euler": "Euler", "implicit": "implicit"}


def sphere_rest_height(radius: np.ndarray | float) -> np.ndarray | float:
    """Centre height of a sphere resting in the 4-plate bowl: z0 + r / cos(tilt)."""
    return MOUNT_Z0 + radius / np.cos(MOUNT_TILT)


@dataclass(frozen=True)
class SceneConfig:
    """Physics and control settings of the scene (hashable: safe as a static jit argument).

    Defaults follow the SPEC 9 prototype (elliptic cone, condim 4, friction 1, Newton 6/8,
    implicitfast); the timestep was chosen by bench/physics.py (docs/physics.md).
    """

    timestep: float = 0.01
    cone: str = "elliptic"  # or "pyramidal"
    condim: int = 4
    friction: float = 1.0  # hand-object (max rule: hand and object geoms carry it)
    ground_friction: float = 0.5
    solver: str = "Newton"  # or "CG" (MuJoCo and MJX names)
    iterations: int = 6
    ls_iterations: int = 8
    # MuJoCo's no-slip post-solver (C engine only; MJX has none): without it the soft contacts let
    # a squeezed object creep out of the grip (docs/RESULTS.md, "Spheres"); 0 = off
    noslip_iterations: int = 3
    integrator: str = "implicitfast"
    # wrist PD (slides N/m, hinges N m/rad); armature in kg resp. kg m^2
    wrist_kp_lin: float = 2000.0
    wrist_kv_lin: float = 120.0
    wrist_kp_rot: float = 60.0
    wrist_kv_rot: float = 4.0
    wrist_armature_lin: float = 1.0
    wrist_armature_rot: float = 0.05
    wrist_force_lin: float = 300.0
    wrist_force_rot: float = 30.0
    finger_kp: float = 10.0
    finger_kv: float = 0.0
    finger_effort: float = 2.0
    flexure_kp: float = 3.0
    flexure_effort: float = 1.0
    preshape_kp: float = 10.0
    finger_armature: float = 0.001
    hand_ground_contact: bool = True
    # geom contact impedance (dmin, dmax, width): MuJoCo's default; a harder (0.97, 0.995, 0.001)
    # lets squeezed grips creep less (docs/RESULTS.md, "Spheres")
    contact_solimp: tuple[float, float, float] = (0.9, 0.95, 0.001)

    def __post_init__(self) -> None:
        if self.cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        if self.integrator not in ("implicitfast", "euler", "implicit"):
            raise ValueError(
                f"integrator must be 'implicitfast', 'euler' or 'implicit', got {self.integrator!r}"
            )
        if self.solver not in ("Newton", "CG"):
            raise ValueError(f"solver must be 'Newton' or 'CG', got {self.solver!r}")
        if self.condim not in (1, 3, 4, 6):
            raise ValueError(f"condim must be 1, 3, 4 or 6, got {self.condim}")
        if self.noslip_iterations < 0:
            raise ValueError(f"noslip_iterations must be >= 0, got {self.noslip_iterations}")
        if not self.timestep > 0:
            raise ValueError(f"timestep must be > 0, got {self.timestep}")
        solimp = tuple(float(v) for v in self.contact_solimp)
        if len(solimp) != 3 or not (0 < solimp[0] <= solimp[1] < 1 and solimp[2] > 0):
            raise ValueError(
                "contact_solimp must be (dmin, dmax, width) with 0 < dmin <= dmax < 1 and "
                f"width > 0, got {self.contact_solimp}"
            )


def _box_inertia(m: float, x: float, y: float, z: float) -> str:
    i = m / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])
    return " ".join(f"{v:.6g}" for v in i)


def _inertial(pos, m: float, dims) -> str:
    p = " ".join(f"{v:.6g}" for v in pos)
    return f'<inertial pos="{p}" mass="{m}" diaginertia="{_box_inertia(m, *dims)}"/>'


def _finger(idx: int, cfg: SceneConfig) -> str:
    """Proximal -> flex -> distal chain of one finger (frames of SPEC 1)."""
    r = FINGER_CAPSULE_R
    hand = f'contype="{_HAND}" conaffinity="{_OBJ}" condim="{cfg.condim}" friction="{cfg.friction}"'
    arm = f'armature="{cfg.finger_armature}"'
    return f"""
      <body name="proximal_{idx}" pos="{{ppos}}" euler="{{peuler}}" gravcomp="1">
        <joint name="proximal_{idx}" type="hinge" axis="0 -1 0" range="0 3.14159"
               damping="0.1" {arm}/>
        {_inertial((0.025, 0, 0.002), 0.04, (0.071, 0.016, 0.014))}
        <geom name="proximal_{idx}" type="capsule" fromto="{-0.011 + r} 0 0 {0.066 - r} 0 0"
              size="{r}" {hand} rgba="0.25 0.25 0.3 1"/>
        <body name="flex_{idx}" pos="0.062 0 -0.002" gravcomp="1">
          <joint name="flex_a_{idx}" type="hinge" axis="0 -1 0" range="0 0.5236"
                 damping="0.05" {arm}/>
          {_inertial((0.0085, 0, 0), 0.02, (0.017, 0.014, 0.0065))}
          <geom type="box" size="0.0085 0.007 0.00325" pos="0.0085 0 0" contype="0"
                conaffinity="0" group="1" rgba="0.6 0.6 0.6 1"/>
          <body name="distal_{idx}" pos="0.017 0 0" gravcomp="1">
            <joint name="flex_b_{idx}" type="hinge" axis="0 -1 0" range="0 0.5236"
                   damping="0.05" {arm}/>
            {_inertial((0.018, 0, 0.002), 0.03, (0.036, 0.016, 0.014))}
            <geom name="distal_{idx}" type="capsule" fromto="-0.01 0 0 {0.036 - r} 0 0"
                  size="{r}" {hand} rgba="0.25 0.25 0.3 1"/>
          </body>
        </body>
      </body>"""


def build_mjcf(obj_type: int, config: SceneConfig | None = None, sensors: bool = True) -> str:
    """MJCF text of hand + ground + one object of `obj_type` (+ the mount for spheres).

    The object geom is created with nominal sizes; the back-ends overwrite its size, mass and
    inertia per env. `sensors` adds MuJoCo C contact sensors (body matching), which MJX-JAX
    does not support; the MJX back-end builds without them.
    """
    if obj_type not in (BOX, CYLINDER, SPHERE):
        raise ValueError(f"obj_type must be 0 (box), 1 (cylinder) or 2 (sphere), got {obj_type}")
    cfg = config or SceneConfig()
    tcp = TCP_IN_SHELL
    # the object's and the mount's y, read when the scene is built (constants is their one home)
    y = constants.OBJECT_Y
    # object geom with nominal figures (rewritten per env)
    obj_attr = (
        f'contype="{_OBJ}" conaffinity="{_HAND | _GROUND}" condim="{cfg.condim}" '
        f'friction="{cfg.friction}" rgba="0.85 0.45 0.2 1"'
    )
    if obj_type == BOX:
        hz = _NOMINAL_HALF_HEIGHT
        obj_geom = f'<geom name="object" type="box" size="0.035 0.035 {hz}" {obj_attr}/>'
        z0 = hz + constants.SPAWN_CLEARANCE
    elif obj_type == CYLINDER:
        hz = _NOMINAL_HALF_HEIGHT
        obj_geom = f'<geom name="object" type="cylinder" size="0.04 {hz}" {obj_attr}/>'
        z0 = hz + constants.SPAWN_CLEARANCE
    else:
        obj_geom = f'<geom name="object" type="sphere" size="0.07" {obj_attr}/>'
        z0 = float(sphere_rest_height(0.07))
    mount = ""
    if obj_type == SPHERE:
        plates = []
        hx, hy, hz = MOUNT_PLATE_HALF
        t = MOUNT_TILT
        for k in range(4):
            phi = k * np.pi / 2
            # top surface passes through (rho=0, z=MOUNT_Z0) and rises outward by tan(tilt)
            rho_c = hx * np.cos(t)
            top_c = MOUNT_Z0 + hx * np.sin(t)
            cx, cz = rho_c + hz * np.sin(t), top_c - hz * np.cos(t)
            u = np.array([np.cos(phi), np.sin(phi), 0.0])
            pos = (cx * u[0], cx * u[1], cz)
            p = " ".join(f"{v:.6g}" for v in pos)
            # plate x rises outward along u, y tangential: the surface normal tilts inward
            xa = np.cos(t) * u + np.array([0.0, 0.0, np.sin(t)])
            ya = np.array([-u[1], u[0], 0.0])
            ax = " ".join(f"{v:.6g}" for v in (*xa, *ya))
            plates.append(
                f'<geom name="mount_{k}" type="box" size="{hx} {hy} {hz}" pos="{p}" '
                f'xyaxes="{ax}" contype="{_GROUND}" conaffinity="{_OBJ}" '
                f'condim="{cfg.condim}" friction="{cfg.ground_friction}" rgba="0.5 0.5 0.55 1"/>'
            )
        mount = f'<body name="mount" pos="0 {y:.6g} 0">{"".join(plates)}</body>'

    fingers = []
    for idx in (1, 2, 3):
        f = _finger(idx, cfg)
        if idx == 3:
            fingers.append(
                f.replace("{ppos}", "-0.03 0 0.0816").replace("{peuler}", "0 0.28 3.14159265")
            )
        else:
            fingers.append(f.replace("{ppos}", "0.01 0 0.0186").replace("{peuler}", "0 0.28 0"))
    sw_pos = {1: "0.0504 -0.026 0.063", 2: "0.0504 0.026 0.063"}
    sw_axis = {1: "0 0 -1", 2: "0 0 1"}
    swivels = "".join(
        f"""
    <body name="swivel_{i}" pos="{sw_pos[i]}" gravcomp="1">
      <joint name="preshape_{i}" type="hinge" axis="{sw_axis[i]}" range="0 1.5708" damping="0.1"
             armature="{cfg.finger_armature}"/>
      {_inertial((0, 0, 0.0075), 0.02, (0.03, 0.03, 0.015))}
      <geom type="box" size="0.015 0.015 0.0075" pos="0 0 0.0075" contype="0" conaffinity="0"
            group="1" rgba="0.6 0.6 0.6 1"/>
      {fingers[i - 1]}
    </body>"""
        for i in (1, 2)
    )
    palm_z = PALM_SURFACE_Z - PALM_CAPSULE_R
    hand = f'contype="{_HAND}" conaffinity="{_OBJ}" condim="{cfg.condim}" friction="{cfg.friction}"'
    palm_geoms = "".join(
        f'<geom name="palm_{k}" type="capsule" fromto="-0.04 {y} {palm_z} 0.06 {y} {palm_z}" '
        f'size="{PALM_CAPSULE_R}" {hand} rgba="0.3 0.3 0.35 1"/>'
        for k, y in enumerate((-0.021, 0.021))
    )
    la, ra = cfg.wrist_armature_lin, cfg.wrist_armature_rot
    wrist_joints = f"""
      <joint name="wrist_x" type="slide" axis="1 0 0" armature="{la}"/>
      <joint name="wrist_y" type="slide" axis="0 1 0" armature="{la}"/>
      <joint name="wrist_z" type="slide" axis="0 0 1" armature="{la}"/>
      <joint name="wrist_yaw" type="hinge" axis="0 0 1" armature="{ra}"/>
      <joint name="wrist_pitch" type="hinge" axis="0 1 0" armature="{ra}"/>
      <joint name="wrist_roll" type="hinge" axis="1 0 0" armature="{ra}"/>"""
    shell_pos = " ".join(f"{-v:.6g}" for v in tcp)
    pairs = ""
    if cfg.hand_ground_contact:
        # hand-ground: condim 3 (MJX has no elliptic condim 1), housing, palm and fingertips
        # only (the lowest parts in any pose that reset admits), to keep the MJX buffer small
        names = ["palm_0", "palm_1", "housing", "distal_1", "distal_2", "distal_3"]
        pairs = (
            "<contact>"
            + "".join(f'<pair geom1="ground" geom2="{n}" condim="3"/>' for n in names)
            + "</contact>"
        )

    def act(name, joint, kp, kv, frc):
        return (
            f'<position name="{name}" joint="{joint}" kp="{kp}" kv="{kv}" '
            f'forcelimited="true" forcerange="{-frc} {frc}"/>'
        )

    acts = [
        act("wrist_x", "wrist_x", cfg.wrist_kp_lin, cfg.wrist_kv_lin, cfg.wrist_force_lin),
        act("wrist_y", "wrist_y", cfg.wrist_kp_lin, cfg.wrist_kv_lin, cfg.wrist_force_lin),
        act("wrist_z", "wrist_z", cfg.wrist_kp_lin, cfg.wrist_kv_lin, cfg.wrist_force_lin),
        act("wrist_roll", "wrist_roll", cfg.wrist_kp_rot, cfg.wrist_kv_rot, cfg.wrist_force_rot),
        act("wrist_pitch", "wrist_pitch", cfg.wrist_kp_rot, cfg.wrist_kv_rot, cfg.wrist_force_rot),
        act("wrist_yaw", "wrist_yaw", cfg.wrist_kp_rot, cfg.wrist_kv_rot, cfg.wrist_force_rot),
    ]
    for i in (1, 2, 3):
        acts.append(
            act(f"proximal_{i}", f"proximal_{i}", cfg.finger_kp, cfg.finger_kv, cfg.finger_effort)
        )
    for i in (1, 2, 3):
        for ab in ("a", "b"):
            acts.append(
                act(f"flex_{ab}_{i}", f"flex_{ab}_{i}", cfg.flexure_kp, 0.0, cfg.flexure_effort)
            )
    for i in (1, 2):
        acts.append(act(f"preshape_{i}", f"preshape_{i}", cfg.preshape_kp, 0.0, 2.0))

    sens = ""
    if sensors:
        fields = 'data="found force pos normal tangent"'
        items = [
            f'<contact name="c_{b}" body1="{b}" body2="object" num="{num_slots_c(b)}" {fields} '
            f'reduce="maxforce"/>'
            for b in LINK_BODIES
        ]
        items.append('<contact name="c_ground" geom1="object" geom2="ground" data="found"/>')
        if obj_type == SPHERE:
            items.append('<contact name="c_mount" body1="object" body2="mount" data="found"/>')
        sens = "<sensor>" + "".join(items) + "</sensor>"

    cone = cfg.cone
    return f"""<mujoco model="reflex_{OBJECT_TYPES[obj_type]}">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="{cfg.timestep}" gravity="0 0 {-GRAVITY:.6g}" cone="{cone}" solver="{cfg.solver}" iterations="{cfg.iterations}"
          ls_iterations="{cfg.ls_iterations}" noslip_iterations="{cfg.noslip_iterations}"
          integrator="{_INTEGRATOR_XML[cfg.integrator]}">
    <flag eulerdamp="disable"/>
  </option>
  <visual><global offwidth="640" offheight="480"/></visual>
  <default><geom solimp="{" ".join(f"{v:.6g}" for v in cfg.contact_solimp)}"/></default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.8 0.8 0.8" rgb2="0.6 0.6 0.6"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0.3 -0.5 1.2" dir="-0.2 0.4 -1" diffuse="0.8 0.8 0.8"/>
    <geom name="ground" type="plane" size="1 1 0.05" material="grid" contype="{_GROUND}"
          conaffinity="{_OBJ}" condim="{cfg.condim}" friction="{cfg.ground_friction}"/>
    {mount}
    <body name="object" pos="0 {y:.6g} {z0:.6g}">
      <freejoint name="object"/>
      <inertial pos="0 0 0" mass="0.25" diaginertia="0.001 0.001 0.001"/>
      {obj_geom}
    </body>
    <body name="wrist" pos="0 0 0" gravcomp="1">
      {wrist_joints}
      <inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>
      <body name="shell" pos="{shell_pos}" gravcomp="1">
        {_inertial((0.01, 0, 0.035), 0.6, (0.13, 0.084, 0.07))}
        <geom name="housing" type="box" size="0.065 0.042 0.03" pos="0.01 0 0.035"
              contype="{_HOUSING}" conaffinity="0" rgba="0.15 0.15 0.18 1"/>
        <body name="palm" pos="0 0 0" gravcomp="1">
          {_inertial((0.01, 0, 0.074), 0.03, (0.13, 0.084, 0.02))}
          {palm_geoms}
        </body>
        {swivels}
        {fingers[2]}
      </body>
    </body>
  </worldbody>
  {pairs}
  <actuator>{"".join(acts)}</actuator>
  {sens}
</mujoco>"""


def num_slots_c(body: str) -> int:
    """Contact-sensor slots per link in the C back-end (largest forces first)."""
    return 4 if body == "palm" else 3


def _qpos_index() -> dict[str, int]:
    """qpos address of each joint (the same in all three object models), from the MJCF."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(build_mjcf(0, sensors=False))
    out = {m.joint(j).name: int(m.jnt_qposadr[j]) for j in range(m.njnt)}
    assert out["object"] == 0 and out["wrist_x"] == 7, out
    return out


# joint name -> qpos address, computed once at import
QPOS_INDEX: dict[str, int] = _qpos_index()
