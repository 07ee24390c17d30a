"""Test session set-up: offscreen rendering (OSMesa) unless the caller chose a GL back-end.

MuJoCo reads MUJOCO_GL when it is first imported, so this has to run before any test module
imports it; scripts/test.sh sets the same defaults.
"""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
