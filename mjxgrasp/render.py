"""Offscreen rendering of scene states with the MuJoCo renderer (works without a GPU).

Set MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa before mujoco is first imported on a machine
without a display (eval.py's entry point, scripts/test.sh and the tests' conftest do; importing
this module sets nothing). Frames are rendered from qpos of any back-end's readout.
"""

from __future__ import annotations

import imageio.v2 as imageio
import mujoco
import numpy as np

from mjxgrasp.scene.mjcf import SceneConfig, build_mjcf
from mjxgrasp.scene.objects import ObjectParams, geom_size


def render_frames(
    obj: ObjectParams,
    qpos: np.ndarray,
    width: int = 320,
    height: int = 240,
    config: SceneConfig | None = None,
) -> np.ndarray:
    """RGB frames (T, H, W, 3) uint8 of one env: `obj` unbatched, `qpos` (T, nq)."""
    t = int(np.asarray(obj.type))
    m = mujoco.MjModel.from_xml_string(build_mjcf(t, config, sensors=False))
    m.geom_size[m.geom("object").id] = np.asarray(geom_size(obj))
    d = mujoco.MjData(m)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = (0.0, 0.15, 0.12)
    cam.distance, cam.azimuth, cam.elevation = 0.7, 150.0, -25.0
    renderer = mujoco.Renderer(m, height=height, width=width)
    try:
        frames = []
        for q in np.atleast_2d(np.asarray(qpos, np.float64)):
            d.qpos[:] = q
            mujoco.mj_forward(m, d)
            renderer.update_scene(d, camera=cam)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.stack(frames)


def save_png(frame: np.ndarray, path: str) -> None:
    """Write one frame as PNG."""
    imageio.imwrite(path, frame)


def save_gif(frames: np.ndarray, path: str, fps: int = 25) -> None:
    """Write frames as an animated GIF."""
    imageio.mimsave(path, list(frames), duration=1.0 / fps, loop=0)
