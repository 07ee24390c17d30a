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
import shutil
import tempfile

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
if "--xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    flags = os.environ.get("XLA_FLAGS", "")
    os.environ["XLA_FLAGS"] = f"{flags} --xla_backend_optimization_level=0".strip()

# One persistent XLA compilation cache for the whole test run: many files compile the same env,
# evaluator and training programs (and the train.py / eval.py subprocesses of the Slurm, CLI and
# kill tests again), each a cache hit after its first compile. The directory is made here by the
# controlling process, inherited by the xdist workers and subprocesses through the environment,
# and removed when the run ends; a cache directory the caller set is kept and left alone.
_OWN_CACHE = None
if "PYTEST_XDIST_WORKER" not in os.environ and "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _OWN_CACHE = tempfile.mkdtemp(prefix="mjxgrasp-xla-cache-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _OWN_CACHE
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")


def pytest_unconfigure(config):
    if _OWN_CACHE is not None:
        shutil.rmtree(_OWN_CACHE, ignore_errors=True)


# The longest files first (their durations on 2 cores: docs/benchmarks.md, "Test suite"). With
# `-n 2 --dist loadfile` a worker takes the next file whenever it is free, so a long file that
# starts last keeps one worker busy while the other idles; started first, the short ones fill in.
_LONGEST_FIRST = (
    "test_physics_mjx.py",
    "test_brax.py",
    "test_eval.py",
    "test_study.py",
    "test_env_warp.py",
    "test_physics_mjx_single.py",
    "test_env_mjx.py",
    "test_cluster.py",
)


def pytest_collection_modifyitems(config, items):
    """Run the files of _LONGEST_FIRST first, in that order; the rest keep theirs."""
    rank = {name: index for index, name in enumerate(_LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
