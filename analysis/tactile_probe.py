"""Do the tactile inputs tell a policy more than the joint angles do? A probe of the start states.

After the reset (approach, close until contact, settle) a policy sees its first observation and must
decide how to refine. This script draws a fresh set of cases (the suite's design, another seed),
records each start's observation under every contact framework, runs the zero action (the
scripted grasp: what happens without refinement) and fits cross-validated logistic regressions
that predict the grasp's success from each framework's inputs. If the full / normal / binary
inputs predict no better than the 7 joint angles of "none", the start's contact data carries
little that a policy could act on, whatever it learns (docs/RESULTS.md, "Attempts"). Usage:

    .venv/bin/python analysis/tactile_probe.py [--objects-per-type 100] [--seed 1] [--folds 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize
import scipy.stats

from mjxgrasp.env import cases as case_lib
from mjxgrasp.env import frameworks as fw
from mjxgrasp.env.grasp_env import GraspRefineEnv
from mjxgrasp.train.config import preset

_PUBLIC_FORCE = fw.ObservationBounds().force
# the public code's force scale, and configs/fix-forces.toml's
FORCE_BOUNDS = {
    f"public code [{_PUBLIC_FORCE[0]:g}, {_PUBLIC_FORCE[1]:g}] N": _PUBLIC_FORCE,
    "[-60, 60] N": (-60.0, 60.0),
}


def start_observations(env: GraspRefineEnv, cases: case_lib.GraspCase, key: jax.Array):
    """Every contact framework's first observation, the zero action's outcome, the reset flag
    and the wrist error (the case's: a test case is never redrawn)."""

    @jax.jit
    def run(key):
        start = env.reset_to_case(key, case_lib.to_jax(cases))
        readout = env.physics.sense(start.data)
        observations = {}
        for label, force in FORCE_BOUNDS.items():
            bounds = dataclasses.replace(env.config.bounds, force=force)
            for framework in fw.CONTACT_FRAMEWORKS:
                # "none" and "binary" read no force magnitude: one scale is enough
                name = framework if framework in ("none", "binary") else f"{framework}, {label}"
                if name in observations:
                    continue
                observations[name] = jax.vmap(
                    lambda j, c, p, n, f, framework=framework, bounds=bounds: fw.make_observation(
                        framework, j, c, p, n, f, bounds
                    )
                )(
                    readout.joint_pos,
                    readout.in_contact,
                    readout.pos_hand,
                    readout.normal_hand,
                    readout.force_contact,
                )
        zero = jnp.zeros((env.num_envs, env.action_size))
        final, _ = jax.lax.scan(
            lambda state, _: (env.step(state, zero), None),
            start,
            None,
            length=env.config.episode_length,
        )
        return (
            observations,
            final.info["sustained_holding"],
            start.info["reset_unstable"],
            start.info["case"].wrist_error,
        )

    return jax.tree_util.tree_map(np.asarray, run(key))


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float) -> np.ndarray:
    """L2-penalised logistic regression (weights, then bias) by L-BFGS."""
    design = np.c_[x, np.ones(len(x))]

    def loss(w):
        z = design @ w
        nll = np.sum(np.logaddexp(0.0, z) - y * z)
        grad = design.T @ (1.0 / (1.0 + np.exp(-z)) - y)
        penalty = np.r_[w[:-1], 0.0]
        return nll + 0.5 * l2 * penalty @ penalty, grad + l2 * penalty

    w0 = np.zeros(design.shape[1])
    return scipy.optimize.minimize(loss, w0, jac=True, method="L-BFGS-B").x


def auc(score: np.ndarray, y: np.ndarray) -> float:
    """Area under the ROC curve: the Mann-Whitney U of the successes' scores, normalised."""
    positive, negative = score[y == 1], score[y == 0]
    u = scipy.stats.mannwhitneyu(positive, negative).statistic
    return float(u / (len(positive) * len(negative)))


def object_folds(groups: np.ndarray, folds: int, rng: np.random.Generator) -> np.ndarray:
    """Each case's fold, whole objects to a fold (an object's 8 cases share its shape)."""
    objects = np.unique(groups)
    fold_of = dict(zip(rng.permutation(objects), np.arange(len(objects)) % folds, strict=True))
    return np.array([fold_of[g] for g in groups])


def error_r2(x, errors, groups, folds: int, l2: float, rng) -> np.ndarray:
    """Held-out R^2 of ridge regressions of each wrist-error component on the inputs."""
    fold = object_folds(groups, folds, rng)
    predicted = np.empty_like(errors)
    for k in range(folds):
        train, test = fold != k, fold == k
        mean, std = x[train].mean(0), x[train].std(0) + 1e-6
        design = np.c_[(x[train] - mean) / std, np.ones(train.sum())]
        penalty = l2 * np.diag(np.r_[np.ones(x.shape[1]), 0.0])
        weights = np.linalg.solve(design.T @ design + penalty, design.T @ errors[train])
        predicted[test] = np.c_[(x[test] - mean) / std, np.ones(test.sum())] @ weights
    residual = ((errors - predicted) ** 2).sum(0)
    return 1.0 - residual / ((errors - errors.mean(0)) ** 2).sum(0)


def cross_validate(x, y, groups, folds: int, l2: float, rng) -> dict[str, float]:
    """Held-out log loss, AUC and accuracy, folds split by object (no object in two folds)."""
    fold = object_folds(groups, folds, rng)
    prob = np.empty(len(y))
    for k in range(folds):
        train, test = fold != k, fold == k
        mean, std = x[train].mean(0), x[train].std(0) + 1e-6
        w = fit_logistic((x[train] - mean) / std, y[train], l2)
        z = np.c_[(x[test] - mean) / std, np.ones(test.sum())] @ w
        prob[test] = 1.0 / (1.0 + np.exp(-z))
    p = np.clip(prob, 1e-6, 1 - 1e-6)
    return {
        "log_loss": float(-np.mean(y * np.log(p) + (1 - y) * np.log(1 - p))),
        "auc": auc(prob, y),
        "accuracy": float(np.mean((prob > 0.5) == y)),
    }


def _input_order(name: str) -> tuple[int, str]:
    """none, binary, normal, full (fewest inputs first), each force scale after the other."""
    order = ("none", "binary", "normal", "full")
    return order.index(name.split(",")[0]), name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects-per-type", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1, help="suite seed (the project's is 0)")
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--l2", type=float, default=1.0, help="penalty on standardised weights")
    args = parser.parse_args()

    began = time.time()
    cases = case_lib.generate_test_suite(args.seed, args.objects_per_type)
    types = np.asarray(cases.object_type, np.int32)
    config = dataclasses.replace(
        preset("cpu-study").env_config("epsdelta-full"), num_envs=len(types)
    )
    env = GraspRefineEnv(config, types=types)
    observations, held, unstable, errors = start_observations(env, cases, jax.random.key(args.seed))
    keep = ~unstable
    objects = np.arange(len(types)) // len(case_lib.CASE_LETTERS)  # 8 cases per object
    success = held.astype(float)
    print(
        f"{len(types)} cases (suite design, seed {args.seed}), {int(unstable.sum())} knocked over "
        f"by the reset left out; the zero action holds {100 * success[keep].mean():.1f} % of the "
        f"rest ({time.time() - began:.0f} s)"
    )
    print("| cases: inputs (size) | n | held | held-out log loss | AUC | accuracy |")
    print("| --- | --- | --- | --- | --- | --- |")
    subsets = {"all": keep}
    for index, type_name in enumerate(case_lib.OBJECT_TYPES):
        subsets[type_name] = keep & (types == index)
    for subset, mask in subsets.items():
        rate = success[mask].mean()
        base_loss = -(rate * np.log(rate) + (1 - rate) * np.log(1 - rate))
        print(
            f"| {subset}: base rate | {mask.sum()} | {100 * rate:.1f} % | {base_loss:.3f} | "
            f"0.500 | {100 * max(rate, 1 - rate):.1f} % |"
        )
        for name in sorted(observations, key=_input_order):
            x = observations[name]
            scores = cross_validate(
                x[mask],
                success[mask],
                objects[mask],
                args.folds,
                args.l2,
                np.random.default_rng(args.seed),
            )
            print(
                f"| {subset}: {name} ({x.shape[1]}) | {mask.sum()} | | {scores['log_loss']:.3f} | "
                f"{scores['auc']:.3f} | {100 * scores['accuracy']:.1f} % |",
                flush=True,
            )

    print()
    print(
        "Held-out R^2 of the wrist error (ridge regression on the start's inputs; 1 = the error "
        "read exactly, 0 = no better than its mean):"
    )
    print("| cases: inputs (size) | x | y | z (approach) | roll | pitch | yaw |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for subset, mask in subsets.items():
        for name in sorted(observations, key=_input_order):
            if name.endswith("[-60, 60] N"):
                continue
            x = observations[name]
            r2 = error_r2(
                x[mask],
                errors[mask],
                objects[mask],
                args.folds,
                args.l2,
                np.random.default_rng(args.seed),
            )
            cells = " | ".join(f"{value:.2f}" for value in r2)
            print(f"| {subset}: {name} ({x.shape[1]}) | {cells} |", flush=True)


if __name__ == "__main__":
    main()
