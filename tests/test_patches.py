"""What the package changes in other packages is scoped to the call that needs it: the rest of
the process sees the originals. And MJX's private internals are read behind one checked
function."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjxgrasp.physics import cholesky, mjx_backend
from mjxgrasp.scene.mjcf import build_mjcf

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _primitives(fn, *args) -> set[str]:
    """Names of the primitives in fn's jaxpr, inner jaxprs (of jit, loops) included."""
    found: set[str] = set()

    def walk(jaxpr) -> None:
        for eqn in jaxpr.eqns:
            found.add(str(eqn.primitive))
            for value in eqn.params.values():
                for inner in value if isinstance(value, (tuple, list)) else (value,):
                    inner = getattr(inner, "jaxpr", inner)
                    if hasattr(inner, "eqns"):
                        walk(inner)

    walk(jax.make_jaxpr(fn)(*args).jaxpr)
    return found


def _factor_primitives(a: jax.Array) -> set[str]:
    """The primitives of cho_factor as looked up now (a new function per trace, so no trace
    cache answers for it)."""
    return _primitives(lambda x: jax.scipy.linalg.cho_factor(x), a)


def _spd(n: int = 5) -> jax.Array:
    a = jax.random.normal(jax.random.key(0), (n, n))
    return a @ a.T + n * jnp.eye(n)


def test_unrolled_cholesky_solves_as_lapack_does():
    a, b = _spd(), jnp.arange(5.0)
    expected = jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(a), b)
    with cholesky.unrolled_cholesky():
        got = jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(a), b)
    np.testing.assert_allclose(np.asarray(got), np.asarray(expected), rtol=1e-5)


def test_unrolled_cholesky_is_seen_only_inside_the_block_and_its_thread():
    original = (jax.scipy.linalg.cho_factor, jax.scipy.linalg.cho_solve)
    a = _spd()
    assert "cholesky" in _factor_primitives(a)
    other: dict[str, set[str]] = {}
    with cholesky.unrolled_cholesky():
        inside = _factor_primitives(a)
        thread = threading.Thread(target=lambda: other.update(seen=_factor_primitives(a)))
        thread.start()
        thread.join()
        with cholesky.unrolled_cholesky():  # nested: still the unrolled one
            assert "cholesky" not in _factor_primitives(a)
        assert "cholesky" not in _factor_primitives(a)
    assert "cholesky" not in inside and {"scan", "while"} & inside  # the unrolled loop
    assert "cholesky" in other["seen"]  # another thread kept LAPACK's
    assert (jax.scipy.linalg.cho_factor, jax.scipy.linalg.cho_solve) == original
    with pytest.raises(ZeroDivisionError), cholesky.unrolled_cholesky():
        raise ZeroDivisionError
    assert (jax.scipy.linalg.cho_factor, jax.scipy.linalg.cho_solve) == original


def _fresh(code: str) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=False,
        timeout=300,
        env={**env, "JAX_PLATFORMS": "cpu"},
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip().splitlines()[-1]


_GL = "from mujoco.rendering.classic import gl_context as g; print(os.environ.get('MUJOCO_GL'), g.GLContext.__module__)"


def test_importing_the_eval_cli_sets_no_rendering_and_its_entry_point_does():
    imported = _fresh(f"import os, mjxgrasp.evaluate.cli, mjxgrasp.render; {_GL}")
    assert imported == "None mujoco.glfw"  # mujoco's own default: nothing was set
    entry = (
        "import os\nfrom mjxgrasp.evaluate.__main__ import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n" + _GL
    )
    assert _fresh(entry) == "osmesa mujoco.osmesa"


@pytest.mark.parametrize("obj_type", [0, 2])  # the cylinder meets the same hand geoms
def test_contact_slots_from_the_internals_equal_mjx_collision_pass(obj_type):
    if mjx_backend.installed_versions() != mjx_backend.VERIFIED_VERSIONS:
        pytest.skip("the internals are read only on the verified versions")
    m = mujoco.MjModel.from_xml_string(build_mjcf(obj_type, sensors=False))
    slots = mjx_backend.contact_slot_geoms(m)
    np.testing.assert_array_equal(slots, mjx_backend._slot_geoms_from_collision(m))
    assert slots.shape[1] == 2 and len(slots) > 0


def test_other_versions_read_the_contact_slots_from_a_collision_pass(monkeypatch):
    if mjx_backend.installed_versions() != mjx_backend.VERIFIED_VERSIONS:
        pytest.skip("the internals' answer, compared with, is read only on the verified versions")
    m = mujoco.MjModel.from_xml_string(build_mjcf(0, sensors=False))
    expected = mjx_backend._slot_geoms_from_internals(m)

    def internals(_):
        raise AssertionError("the private internals were read on an unverified version")

    monkeypatch.setattr(mjx_backend, "_slot_geoms_from_internals", internals)
    monkeypatch.setattr(mjx_backend, "VERIFIED_VERSIONS", {"mujoco": "0.0", "mujoco-mjx": "0.0"})
    with pytest.warns(UserWarning, match="read from a collision pass"):
        slots = mjx_backend.contact_slot_geoms(m)
    np.testing.assert_array_equal(slots, expected)
