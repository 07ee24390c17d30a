"""Offscreen render of the scene: the object is drawn where it is, at its own size."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np

from mjxgrasp.render import render_frames, save_gif, save_png
from mjxgrasp.scene import make_object_params
from mjxgrasp.scene.mjcf import QPOS_INDEX


def _qpos(object_pos) -> np.ndarray:
    """The object upright at `object_pos`, the open hand 5 cm in front of the spawn point."""
    q = np.zeros(24)
    q[0:3] = object_pos
    q[3] = 1.0
    w = QPOS_INDEX["wrist_x"]
    q[w : w + 3] = (0, 0.15, 0.09)
    q[w + 5] = -np.pi / 2
    return q


def _orange(frame: np.ndarray) -> np.ndarray:
    """Pixels of the object's orange, lit or in shade: red the largest channel, saturated,
    green between blue and 3/4 of red (the grey floor, the dark hand and the sky are not)."""
    f = frame.astype(float)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    top, low = f.max(-1), f.min(-1)
    return (r == top) & (top > 60) & (top - low > 0.5 * top) & (g > b) & (g < 0.75 * r)


def test_rendered_object_is_where_it_is_and_scales_with_its_size(tmp_path):
    small = make_object_params(0, np.array([0.04, 0.04, 0.13]), 0.2)
    large = make_object_params(0, np.array([0.10, 0.10, 0.23]), 0.2)
    present, away = _qpos((0, 0.2, 0.12)), _qpos((3.0, 3.0, 0.12))  # away: out of view
    frames = render_frames(large, np.stack([present, away]), width=160, height=120)
    assert frames.shape == (2, 120, 160, 3) and frames.dtype == np.uint8
    with_object, without = _orange(frames[0]), _orange(frames[1])
    assert not without.any()  # nothing else in the scene is the object's colour
    # the object's pixels are among those that change when it leaves the view
    changed = np.abs(frames[0].astype(int) - frames[1].astype(int)).sum(-1) > 30
    assert with_object.mean() > 0.03  # the large box: about 6 % of the frame
    assert (with_object & changed).sum() >= 0.95 * with_object.sum()
    # the object's own size reaches the renderer: the large box covers far more pixels
    small_area = _orange(render_frames(small, present[None], width=160, height=120)[0]).sum()
    assert with_object.sum() > 2.0 * small_area > 0
    save_png(frames[0], tmp_path / "f.png")
    save_gif(frames, tmp_path / "r.gif")
    np.testing.assert_array_equal(imageio.imread(tmp_path / "f.png")[..., :3], frames[0])
    gif = imageio.mimread(tmp_path / "r.gif")
    assert len(gif) == 2 and gif[0].shape[:2] == (120, 160)
