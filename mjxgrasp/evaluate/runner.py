"""Test every model of a run on a case suite in one jitted, vmapped pass.

Each framework is one group: an env of ``num_envs = number of cases`` built with the cases' object
types, its models' actors stacked on a leading axis. One ``jax.jit`` resets every group's env on the
cases (once per group: the reset does not depend on the policy) and rolls out every model of every
group with ``jax.vmap`` over the models, for the full fixed-length episode.

A policy is a function ``policy(params, obs, key) -> actions`` (`PolicyFn`), or a `StatePolicy`
that reads the env's whole state (the analyses' oracles). eval.py's named policies are
`POLICY_FUNCTIONS`: ``trained`` (`trained_policy`: ``tanh`` of the Gaussian mean, deterministic, as
the thesis's test runs), ``scripted`` (`zero_policy`: the zero action, i.e. the environment's
close-until-contact, then the scripted lift and hold, no refinement) and ``random``
(`random_policy`: uniform actions in [-1, 1], one key per model). `start_states` is the reset every
model starts from (the analyses start from it too).

The result is the *cases table*: one row per (model, case), as plain numpy columns.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjxgrasp.agent.networks import actor_apply
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.grasp_env import (
    ACTION_SIZE,
    TEST_PROTOCOL_FIELDS,
    EnvConfig,
    GraspRefineEnv,
    State,
)
from mjxgrasp.train.checkpoint import CheckpointError, load_meta
from mjxgrasp.train.config import StudyConfig, load_run_config
from mjxgrasp.train.frameworks import FRAMEWORKS
from mjxgrasp.train.study import CHECKPOINT

# policy(params, obs (envs, obs_size), key) -> actions (envs, 9) in [-1, 1]: `params` is one model's
# slice of its group's `actors` (a pytree whose leaves have the model axis first, e.g. brax's
# params; zeros for the baselines), `key` that model's key of the step
PolicyFn = Callable[[Any, jax.Array, jax.Array], jax.Array]
# eval.py's reset and policy keys come from this seed (`eval_key`)
EVAL_SEED = 0
# episodes side by side in one vmapped chunk: the metrics need ~52 KB of XLA temp memory per
# episode (compiled memory_analysis of eps_f + eps_tau + delta at batch 8192: 422 MB)
MAX_ENVS_PER_PASS = 8192
# the wrist error a case's episodes ran with (its own, or the last redraw's)
USED_WRIST_COLUMNS = tuple(f"used_{c}" for c in case_lib.WRIST_COLUMNS)
# outcome columns of the cases table, after the case's own columns
OUTCOME_COLUMNS = (
    "sustained_lifting",
    "sustained_holding",
    "failed",
    "reset_unstable",
    "reset_tries",
    "reset_redraws",
    *USED_WRIST_COLUMNS,
    "eps_force",
    "eps_torque",
    "delta_cur",
    "num_contacts",
    "contact_force_sum",
    "episode_return",
    "episode_length",
)
CASE_COLUMNS = case_lib.CSV_COLUMNS
TABLE_COLUMNS = (
    "framework",
    "seed",
    "case_index",
    *CASE_COLUMNS,
    "case_letter",
    *OUTCOME_COLUMNS,
)


@dataclasses.dataclass(frozen=True)
class ModelGroup:
    """The models of one framework: `seeds` and, for trained policies, the stacked actors."""

    framework: str
    seeds: np.ndarray
    env_config: EnvConfig
    actors: Any = None  # pytree with leading axis len(seeds); None for the baselines


def load_run(run_dir: str) -> tuple[StudyConfig, dict]:
    """The StudyConfig of a run folder and its checkpoint's meta (iterations done, ...)."""
    if not os.path.isdir(run_dir):
        raise FileNotFoundError(
            f"run folder not found: {run_dir} (train one with `python train.py --out {run_dir}`)"
        )
    config = load_run_config(run_dir)
    path = os.path.join(run_dir, "config.json")
    checkpoint = os.path.join(run_dir, CHECKPOINT)
    if not os.path.isfile(checkpoint):
        raise CheckpointError(
            f"{run_dir} has no {CHECKPOINT}: the run saved no checkpoint yet "
            "(it writes one every checkpoint_every chunks and at the end)"
        )
    meta = load_meta(checkpoint)
    if meta.get("fingerprint") != config.fingerprint():
        raise CheckpointError(
            f"{checkpoint} does not belong to {path} (fingerprints {meta.get('fingerprint')} "
            f"and {config.fingerprint()})"
        )
    return config, meta


TEST_PROTOCOLS = ("trained", "current")


def with_test_protocol(config: StudyConfig, protocol: str) -> StudyConfig:
    """`config` under a test protocol: "trained" keeps the one saved with the models, "current"
    takes today's EnvConfig defaults for TEST_PROTOCOL_FIELDS (the reset's grip and retries),
    the rest (action scales, physics, rewards) as the models were trained."""
    if protocol not in TEST_PROTOCOLS:
        raise ValueError(f"unknown test protocol {protocol!r}; valid: {', '.join(TEST_PROTOCOLS)}")
    if protocol == "trained":
        return config
    today = EnvConfig()
    env = dataclasses.replace(config.env, **{f: getattr(today, f) for f in TEST_PROTOCOL_FIELDS})
    return dataclasses.replace(config, env=env)


def baseline_groups(
    policy: str, seeds: int, base: EnvConfig | None = None, framework: str = "epsdelta-full"
) -> list[ModelGroup]:
    """One group for the scripted or random baseline; its reward is `framework`'s (for logging)."""
    if policy not in ("scripted", "random"):
        raise ValueError(f"baseline policy must be 'scripted' or 'random', got {policy!r}")
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    reward, contact = FRAMEWORKS[framework]
    env_config = dataclasses.replace(
        base or EnvConfig(), reward_framework=reward, contact_framework=contact
    )
    # the scripted policy is deterministic: one model is all there is
    count = 1 if policy == "scripted" else seeds
    return [ModelGroup(policy, np.arange(count), env_config)]


def trained_groups(
    config: StudyConfig, actors: dict[str, tuple[np.ndarray, Any]]
) -> list[ModelGroup]:
    """One group per framework of a run (actors as loaded by mjxgrasp.evaluate.export)."""
    groups = []
    for framework, (seeds, params) in actors.items():
        if framework not in FRAMEWORKS:
            raise ValueError(f"unknown framework {framework!r}; valid: {', '.join(FRAMEWORKS)}")
        groups.append(
            ModelGroup(framework, np.asarray(seeds), config.env_config(framework), params)
        )
    return groups


def trained_policy(actor: Any, obs: jax.Array, key: jax.Array) -> jax.Array:
    """A trained actor's test-time action: tanh of the Gaussian mean (deterministic, key unused)."""
    mean, _ = actor_apply(actor, obs)
    return jnp.tanh(mean)


def zero_policy(params: Any, obs: jax.Array, key: jax.Array) -> jax.Array:
    """The scripted baseline: the zero action (close-until-contact, scripted lift and hold)."""
    return jnp.zeros((obs.shape[0], ACTION_SIZE))


def zero_action_outcomes(
    config: EnvConfig,
    cases: case_lib.GraspCase,
    columns: tuple[str, ...] = OUTCOME_COLUMNS,
    physics: str = "c",
) -> dict[str, np.ndarray]:
    """The zero action's `columns` (of OUTCOME_COLUMNS) on every case under `config`, from
    eval.py's key: column -> (cases,) array (what the protocol analyses compare settings by)."""
    group = ModelGroup("scripted", np.arange(1), config, None)
    (evaluate,) = make_evaluator([group], cases, zero_policy, physics, columns=columns)
    return {k: np.asarray(v)[0] for k, v in evaluate(eval_key()).items()}


def random_policy(params: Any, obs: jax.Array, key: jax.Array) -> jax.Array:
    """The random baseline: uniform actions in [-1, 1] from the model's step key."""
    return jax.random.uniform(key, (obs.shape[0], ACTION_SIZE), minval=-1.0, maxval=1.0)


# eval.py's --policy names
POLICY_FUNCTIONS: dict[str, PolicyFn] = {
    "trained": trained_policy,
    "scripted": zero_policy,
    "random": random_policy,
}
POLICIES = tuple(POLICY_FUNCTIONS)


def named_policy(name: str) -> PolicyFn:
    """The function of one of eval.py's policy names (POLICIES)."""
    if name not in POLICY_FUNCTIONS:
        raise ValueError(
            f"unknown policy {name!r}; valid: {', '.join(POLICIES)} (or pass a function "
            "policy(params, obs, key) -> actions to the evaluator)"
        )
    return POLICY_FUNCTIONS[name]


@dataclasses.dataclass(frozen=True)
class StatePolicy:
    """A policy that reads the env's whole State, not only the observation:
    ``fn(params, state, key) -> actions``. For the analyses: the step counter (`info['step']`),
    the commanded pose, the simulator's truth, what no deployable policy sees."""

    fn: Callable[[Any, State, jax.Array], jax.Array]


Policy = PolicyFn | StatePolicy


def policy_action(policy: Policy, params: Any, state: State, key: jax.Array) -> jax.Array:
    """The actions (envs, 9) of `policy` in `state`."""
    if isinstance(policy, StatePolicy):
        return policy.fn(params, state, key)
    return policy(params, state.obs, key)


def _check_policy(policy: Any) -> None:
    if isinstance(policy, str):
        raise TypeError(
            f"policy must be a function, got the name {policy!r}: use "
            f"runner.named_policy({policy!r}) (names: {', '.join(POLICIES)})"
        )
    if not (callable(policy) or isinstance(policy, StatePolicy)):
        raise TypeError(
            "policy must be a function policy(params, obs, key) -> actions or a StatePolicy, "
            f"got {type(policy).__name__}"
        )


def eval_key() -> jax.Array:
    """eval.py's evaluation key: its reset key and every model's policy key derive from it."""
    return jax.random.key(EVAL_SEED)


def split_eval_key(key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(reset key, policy key) of an evaluation key."""
    key_reset, key_policy = jax.random.split(key)
    return key_reset, key_policy


def model_key(key_policy: jax.Array, seed: jax.Array) -> jax.Array:
    """A model's policy key depends on its seed only: the same model gives the same episodes
    whatever else is evaluated beside it (and when one episode is re-run for a video)."""
    return jax.random.fold_in(key_policy, seed)


def case_env(
    config: EnvConfig, cases: case_lib.GraspCase, physics: str | None = None
) -> GraspRefineEnv:
    """The env that holds `cases`: one slot per case, built with the cases' object types
    (`physics` None keeps config's)."""
    types = np.asarray(cases.object_type, np.int32)
    config = dataclasses.replace(config, num_envs=len(types))
    if physics is not None:
        config = dataclasses.replace(config, physics=physics)
    return GraspRefineEnv(config, types=types)


def start_states(
    env: GraspRefineEnv, cases: case_lib.GraspCase, key: jax.Array | None = None
) -> State:
    """The states every model starts from on `cases` (env from `case_env`) in an evaluation
    with `key` (default `eval_key()`, eval.py's): the reset with the key's reset half. The reset
    does not depend on the policy. Call it inside jax.jit (the reset is a while loop)."""
    key_reset, _ = split_eval_key(eval_key() if key is None else key)
    return env.reset_to_case(key_reset, case_lib.to_jax(cases))


def rollout(
    env: GraspRefineEnv, policy: Policy, actor: Any, key: jax.Array, start: Any, trajectory=False
):
    """One model's full-length episodes from `start`; `key` is the model's (`model_key`), split
    into one key per step. Returns (final state, return[, the physics state after every
    step])."""
    n = env.num_envs

    def body(carry, step_key):
        state, ret = carry
        nxt = env.step(state, policy_action(policy, actor, state, step_key))
        return (nxt, ret + nxt.reward), (nxt.data if trajectory else None)

    keys = jax.random.split(key, env.config.episode_length)
    (final, ret), states = jax.lax.scan(body, (start, jnp.zeros(n)), keys)
    return (final, ret, states) if trajectory else (final, ret)


def _rollout(env: GraspRefineEnv, policy: Policy, columns: tuple[str, ...]):
    """One model's outcome `columns` on every case, from a shared start state."""

    def run(actor: Any, key: jax.Array, start: Any) -> dict[str, jax.Array]:
        final, ret = rollout(env, policy, actor, key, start)
        info, m = final.info, final.metrics
        outcome = {
            "sustained_lifting": info["sustained_lifting"].astype(jnp.float32),
            "sustained_holding": info["sustained_holding"].astype(jnp.float32),
            "failed": info["failed"].astype(jnp.float32),
            "reset_unstable": start.info["reset_unstable"].astype(jnp.float32),
            "reset_tries": start.info["reset_tries"].astype(jnp.float32),
            # a redraw per retry under case_retry "redraw"; "approach" retries keep the error
            "reset_redraws": (
                jnp.maximum(start.info["reset_tries"] - 1, 0).astype(jnp.float32)
                if env.config.case_retry == "redraw"
                else jnp.zeros(env.num_envs)
            ),
            **{
                c: start.info["case"].wrist_error[:, i].astype(jnp.float32)
                for i, c in enumerate(USED_WRIST_COLUMNS)
            },
            "eps_force": m["eps_force"],
            "eps_torque": m["eps_torque"],
            "delta_cur": m["delta_cur"],
            "num_contacts": m["num_contacts"],
            "contact_force_sum": m["contact_force_sum"],
            "episode_return": ret,
            "episode_length": info["step"].astype(jnp.float32),
        }
        return {c: outcome[c] for c in columns}

    return run


def _group_evaluator(
    env: GraspRefineEnv,
    batch: case_lib.GraspCase,
    policy: Policy,
    chunk: int,
    columns: tuple[str, ...],
    on_model: Callable[[], None] | None = None,
):
    """jit(evaluate(key, actors, seeds) -> outcome dict, leaves (models, cases)) of one group;
    `on_model()` runs on the host once per model as its pass finishes."""

    @jax.jit
    def evaluate(key: jax.Array, actors: Any, seeds: jax.Array) -> dict:
        start = start_states(env, batch, key)
        _, key_policy = split_eval_key(key)
        keys = jax.vmap(lambda s: model_key(key_policy, s))(seeds)
        run = _rollout(env, policy, columns)

        def one_model(args):
            out = run(args[0], args[1], start)
            if on_model is not None:
                # a host call per model (vmap unbatches it), after its outcome is computed
                jax.debug.callback(lambda _: on_model(), out[columns[0]][0])
            return out

        if seeds.shape[0] <= chunk:
            return jax.vmap(one_model)((actors, keys))
        # vmapped chunks of `chunk` models, one after another (bounded memory)
        return jax.lax.map(one_model, (actors, keys), batch_size=chunk)

    return evaluate


def make_evaluator(
    groups: list[ModelGroup],
    cases: case_lib.GraspCase,
    policy: Policy,
    physics: str,
    models_per_pass: int | None = None,
    columns: tuple[str, ...] = OUTCOME_COLUMNS,
    on_model: Callable[[str], None] | None = None,
):
    """One jitted ``evaluate(key, actors=None) -> outcome dict`` (leaves (models, cases)) per
    group; `policy` is a `PolicyFn` or a `StatePolicy`. `on_model(framework)` is called on the
    host for each model as the pass that holds it finishes (progress inside a group).

    A group's models run as one vmap of up to `models_per_pass` models (default: as many as
    make ~MAX_ENVS_PER_PASS episodes); more models run as a `lax.map` over such vmapped chunks
    inside the same jit, which bounds the memory of the metric computations. One jit per group
    (a framework) lets the caller show progress between them. `actors` given to an evaluator
    replace the group's (same shapes: no new compile), e.g. an analysis's policy parameters.
    The outcome holds `columns` (of OUTCOME_COLUMNS) only: XLA drops the work of the others, and
    the grasp metrics behind the rewards are about half an episode's cost.
    """
    unknown = [c for c in columns if c not in OUTCOME_COLUMNS]
    if unknown or not columns:
        raise ValueError(
            f"columns must name outcome columns, got {list(columns)}; valid: {OUTCOME_COLUMNS}"
        )
    if models_per_pass is None:
        chunk = max(1, MAX_ENVS_PER_PASS // max(1, cases.num_cases))
    elif isinstance(models_per_pass, bool) or not isinstance(models_per_pass, (int, np.integer)):
        raise ValueError(f"models_per_pass must be an int >= 1 or None, got {models_per_pass!r}")
    elif models_per_pass < 1:
        raise ValueError(f"models_per_pass must be >= 1 (or None), got {models_per_pass}")
    else:
        chunk = int(models_per_pass)
    _check_policy(policy)
    if not groups:
        raise ValueError("nothing to evaluate: no model groups")
    batch = case_lib.to_jax(cases)
    evaluators = []
    for g in groups:
        env = case_env(g.env_config, cases, physics)
        hook = None if on_model is None else functools.partial(on_model, g.framework)
        evaluate = _group_evaluator(env, batch, policy, chunk, tuple(columns), hook)
        default = g.actors if g.actors is not None else jnp.zeros((len(g.seeds),))
        seeds = jnp.asarray(g.seeds, jnp.uint32)

        def run(key, actors=None, f=evaluate, a=default, s=seeds):
            return f(key, a if actors is None else actors, s)

        evaluators.append(run)
    return evaluators


def cases_table(
    groups: list[ModelGroup], cases: case_lib.GraspCase, outcomes: tuple
) -> dict[str, np.ndarray]:
    """The per-(model, case) table: framework, seed, case index, the case's columns, its
    wrist-error letter and the episode's outcome."""
    rows = case_lib.case_rows(cases)
    n = len(rows)
    case_columns = {c: np.array([r[c] for r in rows]) for c in CASE_COLUMNS}
    letters = case_lib.case_letter(cases.trans_l2_error)
    parts: dict[str, list[np.ndarray]] = {c: [] for c in TABLE_COLUMNS}
    for group, outcome in zip(groups, outcomes, strict=True):
        models = len(group.seeds)
        parts["framework"].append(np.full(models * n, group.framework))
        parts["seed"].append(np.repeat(np.asarray(group.seeds, np.int64), n))
        parts["case_index"].append(np.tile(np.arange(n), models))
        for c in CASE_COLUMNS:
            parts[c].append(np.tile(case_columns[c], models))
        parts["case_letter"].append(np.tile(letters, models))
        for c in OUTCOME_COLUMNS:
            parts[c].append(np.asarray(outcome[c], np.float64).reshape(models * n))
    return {c: np.concatenate(v) for c, v in parts.items()}


def evaluate_groups(
    groups: list[ModelGroup],
    cases: case_lib.GraspCase,
    policy: Policy,
    physics: str = "auto",
    key: jax.Array | None = None,
    models_per_pass: int | None = None,
    progress: bool = False,
    on_model: Callable[[str], None] | None = None,
) -> dict[str, np.ndarray]:
    """Run every model of `groups` on `cases` under `policy` (a function: `POLICY_FUNCTIONS`,
    yours, or a `StatePolicy`) from `start_states`; returns the cases table (see `cases_table`).
    `key` defaults to `eval_key()`. `on_model(framework)` is called as each model's pass
    finishes; with `progress`, a bar over the models moves the same way."""
    bar = None
    if progress:
        from tqdm import tqdm

        total = sum(len(g.seeds) for g in groups)
        bar = tqdm(total=total, unit="model", desc=f"{cases.num_cases} cases", dynamic_ncols=True)
    hook = on_model
    if bar is not None:

        def hook(framework: str) -> None:
            bar.update(1)
            bar.set_postfix_str(f"{framework}: running")
            if on_model is not None:
                on_model(framework)

    evaluators = make_evaluator(groups, cases, policy, physics, models_per_pass, on_model=hook)
    key = eval_key() if key is None else key
    outcomes = []
    for group, evaluate in zip(groups, evaluators, strict=True):
        if bar is not None:
            bar.set_postfix_str(f"{group.framework}: compiling")
        outcomes.append(jax.tree_util.tree_map(np.asarray, evaluate(key)))
        if hook is not None:
            jax.effects_barrier()  # every model's call has run before the next group starts
    if bar is not None:
        bar.set_postfix_str("done")
        bar.close()
    outcomes = tuple(outcomes)
    for group, outcome in zip(groups, outcomes, strict=True):
        bad = [c for c, v in outcome.items() if not np.all(np.isfinite(v))]
        if bad:
            raise FloatingPointError(f"{group.framework}: non-finite outcome columns {bad}")
    return cases_table(groups, cases, outcomes)
