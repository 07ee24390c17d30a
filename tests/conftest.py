"""Test session set-up: offscreen rendering (OSMesa) unless the caller chose a GL back-end, and
XLA's CPU back-end at optimization level 0.

MuJoCo reads MUJOCO_GL when it is first imported, so this has to run before any test module
imports it; scripts/test.sh sets the same defaults.

The tests compile many small programs and run each briefly: most of their time is XLA's compile,
and on a CPU most of a compile is LLVM's optimization of the generated code. Level 0 skips that
(the HLO passes, and so the program computed, are the same) and takes about a third off compile-
bound tests here (README, "Tests"); training and evaluation keep the default. XLA reads the flag
when JAX first starts its CPU client, after this file runs. A level set by the caller is kept.
"""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
if "--xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = f"{flags} --xla_backend_optimization_level=0".strip()
