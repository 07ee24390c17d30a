"""Offscreen render of the scene is not blank and shows the object."""

from __future__ import annotations

import numpy as np

from mjxgrasp.physics.types import _QPOS
from mjxgrasp.render import render_frames, save_gif, save_png
from mjxgrasp.scene import make_object_params


def test_render_frame_not_blank(tmp_path):
    obj = make_object_params(0, np.array([0.06, 0.06, 0.18]), 0.2)
    q = np.zeros(24)
    q[0:3] = (0, 0.2, 0.09)
    q[3] = 1.0
    w = _QPOS["wrist_x"]
    q[w : w + 3] = (0, 0.15, 0.09)
    q[w + 5] = -np.pi / 2
    frames = render_frames(obj, np.stack([q, q]), width=160, height=120)
    assert frames.shape == (2, 120, 160, 3)
    f = frames[0].astype(float)
    assert f.std() > 10  # not a flat image
    # the orange object occupies part of the frame
    orange = (f[..., 0] > 150) & (f[..., 2] < 120) & (f[..., 0] - f[..., 2] > 60)
    assert orange.mean() > 0.001
    save_png(frames[0], tmp_path / "f.png")
    save_gif(frames, tmp_path / "r.gif")
    assert (tmp_path / "f.png").stat().st_size > 1000
