"""Tests of mjxgrasp.metrics against an independent numpy + scipy reference and closed forms."""

from __future__ import annotations

import itertools
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

import mjxgrasp.metrics as M
from mjxgrasp.metrics import hull, linalg
from mjxgrasp.metrics.cones import torque_primitives

ROOT = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------- numpy reference


def ref_basis(n):
    ref = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    t1 = ref - ref.dot(n) * n
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def ref_edges(normals, mu=1.0, m=4):
    b = np.arctan(mu)
    out = []
    for n in normals:
        t1, t2 = ref_basis(n)
        out.append(
            [
                np.cos(b) * n
                + np.sin(b) * (np.cos(2 * np.pi * j / m) * t1 + np.sin(2 * np.pi * j / m) * t2)
                for j in range(m)
            ]
        )
    return np.array(out)


def ref_eps(points):
    """Qhull in-radius about the origin; 0 when outside or when Qhull rejects the set (flat)."""
    try:
        hull = ConvexHull(points)
    except QhullError:
        return 0.0
    return max(0.0, -hull.equations[:, -1].max())


def ref_metrics(pos, nrm, com, mask, mu=1.0, m=4):
    if mask.sum() == 0:
        return 0.0, 0.0
    e = ref_edges(nrm[mask], mu, m)
    tau = np.cross((pos[mask] - com)[:, None, :], e)
    return ref_eps(e.reshape(-1, 3)), ref_eps(tau.reshape(-1, 3))


def ref_delta(forces, nrm, mu=1.0):
    fn = (forces * nrm).sum(1)
    mag = np.linalg.norm(forces, axis=1)
    marg = mu * fn - np.sqrt(np.maximum(mag**2 - fn**2, 0))
    return 0.0 if mag.sum() == 0 else float((mag * marg).sum() / mag.sum())


def ref_delta_task(forces, pos, nrm, com, wrenches, mu=1.0):
    cols = []
    for p, n in zip(pos, nrm, strict=False):
        t1, t2 = ref_basis(n)
        r = np.stack([n, t1, t2], 1)
        cols.append(np.vstack([r, np.cross(p - com, r.T).T]))
    g = np.hstack(cols)
    out = []
    for w in wrenches:
        lam = (np.linalg.pinv(g) @ w).reshape(-1, 3)
        f_add = np.array(
            [
                np.stack(ref_basis(n), 1) @ lam_i[1:] + n * lam_i[0]
                for n, lam_i in zip(nrm, lam, strict=False)
            ]
        )
        out.append(ref_delta(forces + f_add, nrm, mu))
    return min(out)


def random_grasp(rng, c=7, n_active=None):
    """Contacts on a sphere of radius 0.05 around a com near the origin, normals inward."""
    dirs = rng.normal(size=(c, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    com = rng.normal(size=3) * 0.01
    pos = com + 0.05 * dirs + rng.normal(size=(c, 3)) * 0.005
    nrm = -dirs + rng.normal(size=(c, 3)) * 0.3
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    k = rng.integers(0, c + 1) if n_active is None else n_active
    mask = np.zeros(c, bool)
    mask[rng.permutation(c)[:k]] = True
    forces = nrm * rng.uniform(0, 5, size=(c, 1)) + rng.normal(size=(c, 3))
    return pos, nrm, com, mask, forces


def f32(*xs):
    return [jnp.asarray(x, jnp.float32) if x.dtype != bool else jnp.asarray(x) for x in xs]


eps_both = jax.jit(
    jax.vmap(lambda p, n, c, m: (M.epsilon_force(n, m), M.epsilon_torque(p, n, c, m)))
)

# ---------------------------------------------------------------- cones


def test_cone_edges_match_definition_for_oblique_normals():
    # SPEC 8 defect: edges rotated in the wrong order are only right for n parallel or
    # perpendicular to z. Oblique normals catch it.
    rng = np.random.default_rng(0)
    nrm = rng.normal(size=(6, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    for mu, m in [(1.0, 4), (0.5, 6)]:
        got = np.asarray(M.friction_cone_edges(jnp.asarray(nrm, jnp.float32), mu, m))
        np.testing.assert_allclose(got, ref_edges(nrm, mu, m), atol=1e-6)
        np.testing.assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-6)
        ang = np.arccos(np.clip((got * nrm[:, None]).sum(-1), -1, 1))
        np.testing.assert_allclose(ang, np.arctan(mu), atol=1e-5)


# ---------------------------------------------------------------- eps vs Qhull


def test_eps_f_and_eps_tau_match_qhull_on_random_grasps():
    rng = np.random.default_rng(1)
    grasps = [random_grasp(rng) for _ in range(48)]
    pos, nrm, com, mask = (np.stack([g[i] for g in grasps]) for i in range(4))
    ef, et = eps_both(*f32(pos, nrm, com, mask))
    ref = np.array([ref_metrics(*g[:4]) for g in grasps])
    np.testing.assert_allclose(np.asarray(ef), ref[:, 0], atol=1e-5)
    np.testing.assert_allclose(np.asarray(et), ref[:, 1], atol=1e-5)
    # Both regimes are exercised: origin inside and outside / degenerate.
    assert (ref[:, 0] > 0).sum() >= 10 and (ref[:, 0] == 0).sum() >= 5
    assert (ref[:, 1] > 0).sum() >= 10 and (ref[:, 1] == 0).sum() >= 5


def test_eps_w_and_force_closure_match_qhull():
    rng = np.random.default_rng(2)
    f = jax.jit(
        lambda p, n, c, m: (
            M.epsilon_wrench(p, n, c, m, torque_scale=20.0),
            M.force_closure(p, n, c, m),
        )
    )
    seen = set()
    for _ in range(6):
        pos, nrm, com, mask, _ = random_grasp(rng, c=4, n_active=int(rng.integers(3, 5)))
        e = ref_edges(nrm[mask])
        w = np.concatenate([e, 20.0 * np.cross((pos[mask] - com)[:, None], e)], -1).reshape(-1, 6)
        w1 = np.concatenate([e, np.cross((pos[mask] - com)[:, None], e)], -1).reshape(-1, 6)
        eps, fc = f(*f32(pos, nrm, com, mask))
        assert abs(float(eps) - ref_eps(w)) < 1e-5
        assert bool(fc) == (ref_eps(w1) > 1e-6)
        seen.add(bool(fc))
    assert seen == {True, False}


def test_closed_forms():
    n2 = jnp.array([[1.0, 0, 0], [-1.0, 0, 0]])
    assert abs(float(M.epsilon_force(n2, jnp.ones(2, bool))) - 0.5) < 1e-6
    a = np.deg2rad([0.0, 120.0, 240.0])
    n3 = jnp.asarray(np.stack([np.cos(a), np.sin(a), 0 * a], 1), jnp.float32)
    for mu in (0.3, 0.9, 1.0):
        want = mu / np.sqrt(1 + mu**2)
        assert abs(float(M.epsilon_force(n3, jnp.ones(3, bool), mu=mu)) - want) < 1e-6


def test_padding_and_permutation_invariance():
    rng = np.random.default_rng(3)
    pos, nrm, com, mask, forces = random_grasp(rng, c=5, n_active=5)
    w = np.array([[0, 0, 2.0, 0, 0, 0], [0.5, 0, 1.0, 0, 0.01, 0]])
    base = [
        M.epsilon_force(*f32(nrm, mask)),
        M.epsilon_torque(*f32(pos, nrm, com, mask)),
        M.delta_cur(*f32(forces, nrm, mask)),
        M.delta_task(*f32(forces, pos, nrm, com, mask, w)),
    ]
    perm = rng.permutation(7)
    pad = lambda x, fill: np.concatenate([x, fill])[perm]  # noqa: E731
    junk = rng.normal(size=(2, 3))
    pp, nn, ff = (
        pad(pos, junk),
        pad(nrm, junk / np.linalg.norm(junk, axis=1, keepdims=True)),
        pad(forces, junk),
    )
    mm = pad(mask, np.zeros(2, bool))
    got = [
        M.epsilon_force(*f32(nn, mm)),
        M.epsilon_torque(*f32(pp, nn, com, mm)),
        M.delta_cur(*f32(ff, nn, mm)),
        M.delta_task(*f32(ff, pp, nn, com, mm, w)),
    ]
    np.testing.assert_allclose(np.array(got), np.array(base), rtol=1e-5, atol=1e-6)


def test_degenerate_sets_give_zero_or_qhull_value():
    n = jnp.asarray([[0.0, 0, 1], [0, 0, -1], [1, 0, 0]], jnp.float32)
    p = jnp.asarray([[0, 0, -0.05], [0, 0, 0.05], [-0.05, 0, 0]], jnp.float32)
    c = jnp.zeros(3)
    for k in range(2):  # 0 or 1 contact: nothing to grasp with
        m = jnp.arange(3) < k
        assert float(M.epsilon_force(n, m)) == 0.0
        assert float(M.epsilon_torque(p, n, c, m)) == 0.0
    # Duplicated contact: same value as without the duplicate.
    nd, pd = jnp.concatenate([n, n[:1]]), jnp.concatenate([p, p[:1]])
    assert (
        abs(
            float(M.epsilon_force(nd, jnp.ones(4, bool)))
            - float(M.epsilon_force(n, jnp.ones(3, bool)))
        )
        < 1e-6
    )
    got = float(M.epsilon_torque(pd, nd, c, jnp.ones(4, bool)))
    assert abs(got - float(M.epsilon_torque(p, n, c, jnp.ones(3, bool)))) < 1e-6
    # No facet at all: every torque is 0 (contacts at the com) or all lie on one line.
    assert float(M.epsilon_torque(jnp.zeros((3, 3)), n, c, jnp.ones(3, bool))) == 0.0
    line = jnp.asarray([[0, 0, 0.1], [0, 0, -0.1], [0, 0, 0.05]], jnp.float32)
    assert float(M.epsilon_torque(line, n[jnp.array([1, 0, 1])], c, jnp.ones(3, bool))) == 0.0
    for x in (jnp.zeros((6, 3)), jnp.ones((6, 3)), jnp.outer(jnp.arange(6.0), jnp.ones(3))):
        eps, inside = hull.inradius(x, jnp.ones(6, bool))
        assert float(eps) == 0.0 and not bool(inside)


def test_two_contact_wrench_set_is_handled_not_failed():
    # SPEC 8 defect: any Qhull failure returned 0. Here the 6-D set of two antipodal contacts is
    # evaluated exactly: not force closure (torsion about the contact line is unresisted), while
    # the same contacts' force set is a proper 3-D hull with eps_f = 0.5.
    n = jnp.asarray([[1.0, 0, 0], [-1.0, 0, 0]])
    p = jnp.asarray([[-0.05, 0, 0], [0.05, 0, 0]])
    m = jnp.ones(2, bool)
    eps_w = jax.jit(M.epsilon_wrench)
    closure = jax.jit(M.force_closure)
    assert float(eps_w(p, n, jnp.zeros(3), m)) == 0.0
    assert not bool(closure(p, n, jnp.zeros(3), m))
    assert abs(float(M.epsilon_force(n, m)) - 0.5) < 1e-6
    n3 = jnp.concatenate([n, jnp.asarray([[0.0, -1.0, 0]])])
    p3 = jnp.concatenate([p, jnp.asarray([[0.0, 0.05, 0.02]])])
    assert bool(closure(p3, n3, jnp.zeros(3), jnp.ones(3, bool)))


# ---------------------------------------------------------------- grasp matrix and delta


def test_grasp_matrix_reproduces_the_wrench():
    rng = np.random.default_rng(4)
    pos, nrm, com, mask, _ = random_grasp(rng, c=5, n_active=4)
    g = np.asarray(M.grasp_matrix(*f32(pos, nrm, com, mask)), np.float64)
    assert g.shape == (6, 15)
    lam = rng.normal(size=(5, 3))
    f = (
        np.array(
            [np.stack([n, *ref_basis(n)], 1) @ lam_i for n, lam_i in zip(nrm, lam, strict=False)]
        )
        * mask[:, None]
    )
    want = np.concatenate([f.sum(0), np.cross(pos - com, f).sum(0)])
    np.testing.assert_allclose(g @ lam.reshape(-1), want, atol=1e-5)


def test_delta_cur_matches_eq_4_21_with_a_pulling_contact():
    # SPEC 8 defect: the total force in the denominator included contacts skipped for negative
    # normal force. Here contact 2 pulls; eq 4.21 over the same contacts on both sides.
    nrm = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    forces = np.array([[2.0, 0.5, 0], [-3.0, 0, 1.0], [0.3, -1.0, 0]])
    got = float(M.delta_cur(*f32(forces, nrm, np.ones(3, bool))))
    assert abs(got - ref_delta(forces, nrm)) < 1e-5
    skipped = forces[:2]
    defect = sum(
        np.linalg.norm(f) * (n @ f - np.linalg.norm(f - (n @ f) * n))
        for f, n in zip(skipped, nrm, strict=False)
    )
    defect /= np.linalg.norm(forces, axis=1).sum()
    assert abs(got - defect) > 0.1


def test_delta_zero_not_nan_without_force_or_contact():
    nrm = jnp.asarray([[1.0, 0, 0], [-1.0, 0, 0]])
    pos = jnp.asarray([[-0.05, 0, 0], [0.05, 0, 0]])
    z = jnp.zeros((2, 3))
    w = jnp.asarray([[0, 0, 1.0, 0, 0, 0]])
    assert float(M.delta_cur(z, nrm, jnp.ones(2, bool))) == 0.0
    assert float(M.delta_cur(nrm, nrm, jnp.zeros(2, bool))) == 0.0
    assert float(M.delta_task(z, pos, nrm, jnp.zeros(3), jnp.zeros(2, bool), w)) == 0.0


def test_delta_task_matches_reference_per_task_wrench():
    # SPEC 8 defects: pinv result indexed by task index, task forces accumulated over task
    # wrenches, a translation added to rotated forces. Each would break one of these checks.
    rng = np.random.default_rng(5)
    for _ in range(3):
        pos, nrm, com, mask, forces = random_grasp(rng, c=4, n_active=4)
        w = np.array([[0, 0, 2.9, 0, 0, 0], [1.0, -0.5, 2.0, 0.02, 0, -0.01], [0, 0, 0.5, 0, 0, 0]])
        got = float(M.delta_task(*f32(forces, pos, nrm, com, mask, w)))
        assert abs(got - ref_delta_task(forces, pos, nrm, com, w)) < 1e-4
        singles = [
            float(M.delta_task(*f32(forces, pos, nrm, com, mask, w[i : i + 1]))) for i in range(3)
        ]
        assert abs(got - min(singles)) < 1e-5
        shift = np.array([0.3, -0.2, 0.5])
        moved = float(M.delta_task(*f32(forces, pos + shift, nrm, com + shift, mask, w)))
        assert abs(moved - got) < 1e-4
        f_task = np.asarray(M.task_forces(*f32(forces, pos, nrm, com, mask, w)))
        g = np.asarray(M.grasp_matrix(*f32(pos, nrm, com, mask)))
        for q in range(
            3
        ):  # f_add supplies the task wrench: sum f_add = force, sum r x f_add = torque
            f_add = f_task[q] - forces
            np.testing.assert_allclose(f_add.sum(0), w[q, :3], atol=1e-4)
            np.testing.assert_allclose(np.cross(pos - com, f_add).sum(0), w[q, 3:], atol=1e-4)
        assert g.shape == (6, 12)


def test_jacobi_pinv_matches_float64_pinv_on_full_and_deficient_rank():
    rng = np.random.default_rng(11)
    shapes = [(6, 21), (21, 6), (6, 12), (5, 7), (7, 5), (6, 6), (1, 4), (3, 1)]
    batched = jax.jit(jax.vmap(linalg.pinv))
    for shape in shapes:
        mats = []
        for trial in range(6):
            a = rng.normal(size=shape) * rng.uniform(0.01, 10.0)
            if trial % 3 == 1:  # rank deficient: rank min(shape) - 2, at least 1
                k = max(1, min(shape) - 2)
                a = rng.normal(size=(shape[0], k)) @ rng.normal(size=(k, shape[1]))
            if trial % 3 == 2 and shape[0] == 6:  # torque rows 20x smaller, as in G
                a = a * np.array([1, 1, 1, 0.05, 0.05, 0.05])[:, None]
            mats.append(a)
        got = np.asarray(batched(jnp.asarray(np.stack(mats), jnp.float32)))
        for trial, a in enumerate(mats):
            want = np.linalg.pinv(a)
            scale = max(1.0, np.abs(want).max())
            assert np.abs(got[trial] - want).max() <= 2e-5 * scale, (shape, trial)
    assert np.all(np.asarray(linalg.pinv(jnp.zeros((6, 21)))) == 0.0)


def test_delta_task_has_no_lapack_call():
    # jaxlib's batched LAPACK kernels park XLA's CPU workers and deadlocked the model axis
    # split over two host devices (docs/benchmarks.md); the metric must compile without them
    rng = np.random.default_rng(12)
    pos, nrm, com, mask, forces = random_grasp(rng, c=4, n_active=3)
    w = np.array([[0, 0, 2.9, 0, 0, 0]])
    args = f32(forces, pos, nrm, com, mask, w)
    batched = [jnp.broadcast_to(x, (8,) + x.shape) for x in args]
    text = jax.jit(jax.vmap(M.delta_task)).lower(*batched).compile().as_text()
    assert re.findall(r'custom_call_target="([^"]+)"', text) == []
    with pytest.raises(ValueError, match=r"one \(m, n\) matrix"):
        linalg.pinv(jnp.ones((2, 6, 21)))


# ---------------------------------------------------------------- jit, vmap, grad, x64


W_LIFT = np.array([[0, 0, 2.9, 0, 0, 0]])


def _metric_fns(com, wrench_contacts=None):
    """Every differentiable metric as f(positions, normals, forces, mask) -> scalar."""
    com = jnp.asarray(com)
    w = jnp.asarray(W_LIFT, com.dtype)
    k = wrench_contacts
    return {
        "eps_f": lambda p, n, f, m: M.epsilon_force(n, m),
        "eps_tau": lambda p, n, f, m: M.epsilon_torque(p, n, com, m),
        # eps_w enumerates 6-point subsets: a few contacts keep its compile short
        "eps_w": lambda p, n, f, m: M.epsilon_wrench(p[:k], n[:k], com, m[:k]),
        "delta_cur": lambda p, n, f, m: M.delta_cur(f, n, m),
        "delta_task": lambda p, n, f, m: M.delta_task(f, p, n, com, m, w),
        "margins": lambda p, n, f, m: jnp.sum(M.tangential_margins(f, n) * m),
        "grasp_matrix": lambda p, n, f, m: jnp.sum(M.grasp_matrix(p, n, com, m) ** 2),
    }


def degenerate_gradient_cases(rng, c=5):
    """Full, masked, single-contact, empty, padded (masked slots zeroed), coincident-contact,
    zero-force and zero-lever-arm (positions along the normals about com 0) grasps."""
    pos, nrm, com, mask, forces = random_grasp(rng, c=c, n_active=c)
    half = np.arange(c) % 2 == 0
    same = np.arange(c) // 2  # contacts 0 and 1 coincide, 2 and 3, ...
    cases = {
        "full": (pos, nrm, mask, forces),
        "masked": (pos, nrm, half, forces),
        "single": (pos, nrm, np.arange(c) < 1, forces),
        "empty": (pos, nrm, np.zeros(c, bool), forces),
        "padded": (pos * half[:, None], nrm * half[:, None], half, forces * half[:, None]),
        "coincident": (pos[same], nrm[same], mask, forces),
        "zero_force": (pos, nrm, mask, np.zeros((c, 3))),
    }
    # the torque cones' apexes vanish when the lever arm is along the normal
    lever = 0.04 * nrm - com
    cases["lever_along_normal"] = (lever, nrm, half, forces)
    return com, cases


def test_gradients_finite_on_masked_single_empty_padded_coincident_grasps():
    rng = np.random.default_rng(6)
    com, cases = degenerate_gradient_cases(rng)
    names = list(cases)
    p, n, m, f = (np.stack([cases[k][i] for k in names]) for i in (0, 1, 2, 3))
    p, n, f, m = f32(p, n, f, m)
    # One jit per metric, all cases in one vmapped call (same shapes): few compilations.
    for metric, fn in _metric_fns(com.astype(np.float32), wrench_contacts=3).items():
        grads = jax.jit(jax.vmap(jax.grad(fn, argnums=(0, 1, 2))))(p, n, f, m)
        for arg, g in zip(("positions", "normals", "forces"), grads, strict=True):
            g = np.asarray(g)
            bad = [names[i] for i in range(len(names)) if not np.all(np.isfinite(g[i]))]
            assert not bad, f"{metric}: d/d{arg} not finite on {bad}"
            # masked-out slots do not move the metric
            for i in range(len(names)):
                assert np.all(g[i][~np.asarray(m[i])] == 0), (metric, arg, names[i])


def test_directional_derivatives_match_finite_differences_in_float64():
    rng = np.random.default_rng(11)
    with jax.enable_x64(True):
        for trial in range(2):
            pos, nrm, com, mask, forces = random_grasp(rng, c=4, n_active=4)
            x = [jnp.asarray(v) for v in (pos, nrm, forces)]
            mk = jnp.asarray(mask)
            for metric, fn in _metric_fns(com, wrench_contacts=3).items():
                value = float(fn(*x, mk))
                if metric.startswith("eps") and value <= 0:
                    continue  # flat at 0 outside the hull
                grads = jax.grad(fn, argnums=(0, 1, 2))(*x, mk)
                dirs = [jnp.asarray(rng.normal(size=v.shape)) for v in x]
                slope = sum(float(jnp.sum(g * d)) for g, d in zip(grads, dirs, strict=True))
                h = 1e-6
                plus = fn(*[v + h * d for v, d in zip(x, dirs, strict=True)], mk)
                minus = fn(*[v - h * d for v, d in zip(x, dirs, strict=True)], mk)
                fd = (float(plus) - float(minus)) / (2 * h)
                assert abs(slope - fd) <= 1e-5 * max(1.0, abs(fd)), (metric, trial, slope, fd)


def test_eps_tau_gradient_finite_at_the_default_xla_level():
    # The tests run XLA CPU at optimisation level 0 (conftest); a gradient that overflowed in a
    # near-degenerate candidate plane showed NaN only at the default level, so run there.
    script = """
import jax, jax.numpy as jnp
from mjxgrasp.metrics import epsilon_force, epsilon_torque
kn, km = jax.random.split(jax.random.key(0))
n = jax.random.normal(kn, (256, 7, 3))
n = n / jnp.linalg.norm(n, axis=-1, keepdims=True)
p, com = 0.04 * n, jnp.zeros((256, 3))
mask = jax.random.bernoulli(km, 0.7, (256, 7))
g = jax.vmap(jax.grad(epsilon_torque, argnums=(0, 1, 2)))(p, n, com, mask)
g = g + (jax.vmap(jax.grad(epsilon_force))(n, mask),)
print(sum(int((~jnp.isfinite(x.reshape(256, -1)).all(1)).sum()) for x in g))
"""
    env = dict(os.environ)
    flags = env.get("XLA_FLAGS", "").replace("--xla_backend_optimization_level=0", "")
    env["XLA_FLAGS"] = flags.strip()
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).strip(os.pathsep)
    out = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == "0", out.stdout


def test_float64_under_x64_matches_qhull_tightly():
    rng = np.random.default_rng(7)
    pos, nrm, com, mask, _ = random_grasp(rng, c=5, n_active=5)
    with jax.enable_x64(True):
        ef = M.epsilon_force(jnp.asarray(nrm), jnp.asarray(mask))
        et = M.epsilon_torque(
            jnp.asarray(pos), jnp.asarray(nrm), jnp.asarray(com), jnp.asarray(mask)
        )
        assert ef.dtype == jnp.float64 and et.dtype == jnp.float64
        rf, rt = ref_metrics(pos, nrm, com, mask)
        assert abs(float(ef) - rf) < 1e-9 and abs(float(et) - rt) < 1e-9
    assert M.epsilon_force(jnp.asarray(nrm), jnp.asarray(mask)).dtype == jnp.float32


# ---------------------------------------------------------------- bad input


def test_bad_input_raises_with_argument_names():
    n = jnp.ones((3, 3))
    m = jnp.ones(3, bool)
    with pytest.raises(ValueError, match="normals must have shape"):
        M.epsilon_force(jnp.ones((3, 2)), m)
    with pytest.raises(ValueError, match=r"mask must have shape \(3,\)"):
        M.epsilon_force(n, jnp.ones(4, bool))
    with pytest.raises(ValueError, match=r"com must have shape \(3,\)"):
        M.epsilon_torque(n, n, jnp.ones(2), m)
    with pytest.raises(ValueError, match=r"task_wrenches must have shape \(n, 6\)"):
        M.delta_task(n, n, n, jnp.zeros(3), m, jnp.ones((2, 3)))
    with pytest.raises(ValueError, match="mu must be > 0"):
        M.epsilon_force(n, m, mu=0.0)
    with pytest.raises(ValueError, match="mu must be > 0"):
        M.delta_cur(n, n, m, mu=-1.0)
    with pytest.raises(ValueError, match="num_edges must be >= 3"):
        M.friction_cone_edges(n, num_edges=2)
    with pytest.raises(ValueError, match=r"normals must have shape \(4, 3\)"):
        jax.jit(lambda p: M.grasp_matrix(p, n, jnp.zeros(3), m))(jnp.ones((4, 3)))


def test_subset_enumeration_covers_all_triples():
    assert len(hull.subsets(28, 3)) == 3276
    assert {tuple(r) for r in hull.subsets(6, 3)} == set(itertools.combinations(range(6), 3))


# ---------------------------------------------------------------- cone method vs enumeration


def enum_metrics(pos, nrm, com, mask, mu, m):
    """eps_f, eps_tau by the reference enumeration of all point triples (hull.inradius)."""
    e = M.friction_cone_edges(nrm, mu, m)
    tau = torque_primitives(e, pos, com)
    active = jnp.repeat(mask, m)
    ok = jnp.sum(mask) >= 2
    return tuple(jnp.where(ok, hull.inradius(x.reshape(-1, 3), active)[0], 0.0) for x in (e, tau))


def degenerate_grasps(rng, c):
    """Random grasps made degenerate: duplicates, contacts at the com (torque polygon = a point),
    lever arm in the tangent plane (segment), all lever arms parallel (flat torque set), all
    normals equal (origin outside), coplanar normals, and random masks."""
    out = []
    for kind in range(8):
        pos, nrm, com, mask, _ = random_grasp(rng, c=c)
        if kind == 0:
            pos[1], nrm[1] = pos[0], nrm[0]
            pos[2], nrm[2] = pos[0], nrm[0]
        elif kind == 1:
            pos[:2] = com
        elif kind == 2:
            t1, _ = ref_basis(nrm[0])
            pos[0] = com + 0.05 * t1
        elif kind == 3:
            pos = com + np.linspace(-0.05, 0.05, c)[:, None] * np.array([0.3, -0.5, 0.8])
        elif kind == 4:
            nrm[:] = nrm[0]
        elif kind == 5:
            nrm[:, 2] = 0.0
            nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        elif kind == 6:
            mask[:] = True
        out.append((pos, nrm, com, mask))
    return out


@pytest.mark.parametrize("x64", [False, True])
def test_cone_method_matches_enumeration_and_qhull(x64):
    # The default cone-structured method against the reference enumeration of all triples
    # and Qhull: random and degenerate grasps, masks, origin outside, per-grasp mu in
    # [0.2, 3], and edge counts 3, 4 (float32) and 4, 6 (float64).
    rng = np.random.default_rng(8 if x64 else 9)
    tol = 1e-9 if x64 else 1e-5
    with jax.enable_x64(x64):
        dt = jnp.float64 if x64 else jnp.float32
        for m, c in [(4, 6), (6, 4)] if x64 else [(4, 6), (3, 5)]:
            grasps = [random_grasp(rng, c=c)[:4] for _ in range(24)] + degenerate_grasps(rng, c)
            mus = rng.uniform(0.2, 3.0, size=len(grasps))
            pos, nrm, com, mask = (np.stack([g[i] for g in grasps]) for i in range(4))
            args = [jnp.asarray(x, dt) for x in (pos, nrm, com, mus)] + [jnp.asarray(mask)]

            def cone(p, n, cm, mu, k, m=m):
                return M.epsilon_force(n, k, mu, m), M.epsilon_torque(p, n, cm, k, mu, m)

            def enum(p, n, cm, mu, k, m=m):
                return enum_metrics(p, n, cm, k, mu, m)

            got = jax.jit(jax.vmap(cone))(*args)
            want = jax.jit(jax.vmap(enum))(*args)
            for g, w in zip(got, want, strict=True):
                assert g.dtype == dt
                np.testing.assert_allclose(np.asarray(g), np.asarray(w), atol=tol)
            ref = np.array([ref_metrics(*g, mu=mu, m=m) for g, mu in zip(grasps, mus, strict=True)])
            np.testing.assert_allclose(np.asarray(got[0]), ref[:, 0], atol=tol)
            np.testing.assert_allclose(np.asarray(got[1]), ref[:, 1], atol=tol)
            assert (ref > 0).any() and (ref == 0).any()
