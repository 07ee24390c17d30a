"""The reset: the public code's measured close until contact against the squeezed variant, the
redraw of knocked-over test cases, the Euler-angle knock test and the settings' checks."""

from __future__ import annotations

import dataclasses
import json
import math
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _env_common import ground_truth_cuboids
from scipy.spatial.transform import Rotation

from mjxgrasp.constants import MIN_GROUND_CLEARANCE
from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as case_lib
from mjxgrasp.env.config import EnvConfig
from mjxgrasp.env.grasp_env import GraspRefineEnv, euler_sxyz
from mjxgrasp.env.grasp_script import finger_touching
from mjxgrasp.evaluate import cli as eval_cli
from mjxgrasp.evaluate import report, runner
from mjxgrasp.scene.objects import object_height
from mjxgrasp.train.config import CONFIG_VERSION, StudyConfig, config_from_saved, load_config_file
from tests._physics_common import SQUEEZED

ROOT = os.path.join(os.path.dirname(__file__), "..")
SUITE = str(default_suite_path())
# rows of the project's suite: a cylinder the first reset knocks over (the default reset's
# Euler test), and one that stands
KNOCKED, STANDING = 93, 90


def _close(config: EnvConfig, cases: case_lib.GraspCase):
    env = GraspRefineEnv(dataclasses.replace(config, num_envs=2, physics="c"), types=[0, 0])

    data, info = jax.jit(lambda c: env.close_on(c, with_info=True))(cases)
    return env, data, jax.tree_util.tree_map(np.asarray, info)


@pytest.fixture(scope="module")
def closes():
    cases = ground_truth_cuboids(2)
    return {
        name: _close(c, cases) for name, c in (("measured", EnvConfig()), ("squeeze", SQUEEZED))
    }


def test_the_measured_close_stops_when_every_finger_touched_and_leaves_no_squeeze(closes):
    env, data, info = closes["measured"]
    script = env.grasp_script
    assert info["touched"].all()
    # it stopped when the last finger touched, well before the time-out
    assert 0 < info["close_chunks"].max() < script.close // 2
    readout = env.physics.sense(data)
    command, joints = np.asarray(data.ctrl)[:, 6:], np.asarray(readout.joint_pos)[:, :3]
    # each command is the measured angle plus at most one increment (0 once touched): the
    # fingers stay where the contact left them
    assert np.all(np.abs(command - joints) <= script.close_increment + 1e-3)
    squeezed_env, squeezed, _ = closes["squeeze"]
    gap = (
        np.asarray(squeezed.ctrl)[:, 6:]
        - np.asarray(squeezed_env.physics.sense(squeezed).joint_pos)[:, :3]
    )
    # the squeeze keeps the touching fingers' commands well past their angles: > 1.5 N m of
    # servo torque each (finger_kp 10), against none left by the measured close
    assert np.all(gap[np.asarray(finger_touching(squeezed_env.physics.sense(squeezed)))] > 0.15)
    force = float(np.sum(readout.force_contact[..., 0]))
    squeezed_force = float(np.sum(squeezed_env.physics.sense(squeezed).force_contact[..., 0]))
    assert force < 0.25 * squeezed_force, (force, squeezed_force)


def test_the_measured_commands_track_the_measured_angles_while_closing(closes):
    """Every close chunk until the stop commands each finger to its angle measured at the
    chunk's start plus the increment, 0 once the finger touched; then the commands stay."""
    env, _, info = closes["measured"]
    script = env.grasp_script
    assert math.isclose(script.close_increment, 0.1, rel_tol=1e-6)  # public: 0.1 rad at 20 Hz
    start = script.approach + script.hold
    stop = start + int(info["close_chunks"].max())
    angles, commands = info["angles"][start:stop], info["commands"][start:stop]
    step = commands - angles
    # each chunk's command is the measured angle + 0 or + the increment, never more
    assert np.all((np.abs(step) < 1e-5) | (np.abs(step - script.close_increment) < 1e-5))
    # once a finger got 0 (it touched) it gets 0 until the stop
    zero = np.abs(step) < 1e-5
    first = np.argmax(zero, axis=0)
    for b in range(2):
        for f in range(3):
            if zero[:, b, f].any():
                assert zero[first[b, f] :, b, f].all()
    assert zero[-1].all() or info["touched"].all()
    # after the stop the commands stay
    after = info["commands"][stop:]
    np.testing.assert_array_equal(after, np.broadcast_to(after[:1], after.shape))
    # the squeeze rule's commands do not follow the angles: they run ahead of them
    _, _, squeezed = closes["squeeze"]
    lead = squeezed["commands"] - squeezed["angles"]
    assert lead.max() > 0.3


def _suite_pair(rows):
    cases = case_lib.load_cases(SUITE)
    return cases.take(np.asarray(rows))


@pytest.fixture(scope="module")
def redraw_resets():
    """The default reset on (knocked, standing) and on the same cases swapped."""
    out = {}
    env = runner.case_env(EnvConfig(), _suite_pair([KNOCKED, STANDING]), "c")
    start = jax.jit(lambda c: runner.start_states(env, c))  # both cylinders: one program
    for name, rows in (("ab", [KNOCKED, STANDING]), ("ba", [STANDING, KNOCKED])):
        cases = _suite_pair(rows)
        out[name] = (cases, jax.tree_util.tree_map(np.asarray, start(cases).info))
    return out


def test_a_knocked_over_case_is_redrawn_with_its_norms_and_a_standing_one_keeps_its_error(
    redraw_resets,
):
    cases, info = redraw_resets["ab"]
    used = info["case"].wrist_error
    assert info["reset_tries"][0] > 1 and info["reset_tries"][1] == 1
    assert not info["reset_unstable"].any()
    np.testing.assert_allclose(used[1], cases.wrist_error[1], atol=1e-7)
    assert not np.allclose(used[0], cases.wrist_error[0], atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(used[0, :3]), cases.trans_l2_error[0], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(used[0, 3:]), cases.rot_l2_error[0], atol=1e-6)
    # the nominal norms (the case letter) stay the case's
    np.testing.assert_allclose(info["case"].trans_l2_error, cases.trans_l2_error, atol=1e-7)
    # deterministic in the case, not its position: swapped, the same redraw
    _, swapped = redraw_resets["ba"]
    np.testing.assert_array_equal(swapped["case"].wrist_error[1], used[0])
    assert swapped["reset_tries"].tolist() == info["reset_tries"][::-1].tolist()


def test_the_cases_table_records_the_redraw_and_the_error_used(redraw_resets, tmp_path):
    cases, info = redraw_resets["ab"]
    group = runner.ModelGroup("scripted", np.arange(1), EnvConfig())
    # the reset's columns only: XLA drops the episodes' work
    columns = ("reset_tries", "reset_redraws", *runner.USED_WRIST_COLUMNS)
    (evaluate,) = runner.make_evaluator([group], cases, runner.zero_policy, "c", columns=columns)
    outcome = {k: np.asarray(v)[0] for k, v in evaluate(runner.eval_key()).items()}
    assert outcome["reset_redraws"].tolist() == (info["reset_tries"] - 1).tolist()
    used = np.stack([outcome[c] for c in runner.USED_WRIST_COLUMNS], -1)
    np.testing.assert_allclose(used, info["case"].wrist_error, atol=1e-7)
    # the summary counts the redrawn cases, summary.md says how many
    full = {c: np.zeros((1, 2)) for c in runner.OUTCOME_COLUMNS}
    full.update({c: outcome[c][None] for c in columns})
    table = runner.cases_table([group], cases, (full,))
    summary = report.summarise(table, {}, 3)
    assert summary["frameworks"]["scripted"]["redrawn_cases"] == 1
    assert "scripted: 1." in report.summary_markdown(summary)
    # an older cases.csv without the new columns still reads (NaN there) and counts none
    path = tmp_path / "cases.csv"
    report.write_cases_csv(table, str(path))
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, c in enumerate(header) if c not in report.LATER_COLUMNS]
    old = "\n".join(",".join(row.split(",")[i] for i in keep) for row in lines) + "\n"
    path.write_text(old)
    back = report.read_cases_csv(str(path))
    assert np.all(np.isnan(back["reset_redraws"]))
    assert report.summarise(back, {}, 3)["frameworks"]["scripted"]["redrawn_cases"] == 0


def test_redraw_error_keeps_the_norms_the_limits_and_the_ground_clearance():
    suite = case_lib.to_jax(case_lib.generate_test_suite(3))
    keys = case_lib.case_keys(suite)
    ranges = case_lib.SamplingRanges()
    for attempt in range(3):
        tried = jax.vmap(lambda k, a=attempt: jax.random.fold_in(k, a))(keys)
        error = np.asarray(case_lib.redraw_error(tried, suite, ranges))
        np.testing.assert_allclose(
            np.linalg.norm(error[:, :3], axis=1), suite.trans_l2_error, atol=1e-6
        )
        np.testing.assert_allclose(
            np.linalg.norm(error[:, 3:], axis=1), suite.rot_l2_error, atol=1e-6
        )
        assert np.abs(error[:, :3]).max() <= ranges.max_translation_error + 1e-7
        assert np.abs(error[:, 3:]).max() <= ranges.max_rotation_error + 1e-7
        height = np.asarray(object_height(suite.object_type, suite.dims))
        clearance = np.asarray(case_lib.ground_clearance(height, error[:, 1]))
        assert clearance.min() >= MIN_GROUND_CLEARANCE - 1e-6
        # deterministic in the key; new draws (not the case's own error) where the norm is > 0
        again = np.asarray(case_lib.redraw_error(tried, suite, ranges))
        np.testing.assert_array_equal(error, again)
        moved = np.any(np.abs(error - np.asarray(suite.wrist_error)) > 1e-6, axis=1)
        assert moved[np.asarray(suite.trans_l2_error) > 0].mean() > 0.95
    # both signs of every component occur over the suite
    for column in range(6):
        assert (error[:, column] > 1e-4).any() and (error[:, column] < -1e-4).any()


def test_case_keys_depend_on_the_case_not_its_position():
    suite = case_lib.to_jax(case_lib.generate_test_suite(4, objects_per_type=3))
    order = np.random.default_rng(0).permutation(suite.num_cases)
    keys = jax.random.key_data(case_lib.case_keys(suite))
    shuffled = jax.random.key_data(case_lib.case_keys(suite.take(order)))
    np.testing.assert_array_equal(np.asarray(shuffled), np.asarray(keys)[order])
    assert len({tuple(k) for k in np.asarray(keys).tolist()}) == suite.num_cases
    other = suite.replace_error(suite.wrist_error.at[0, 0].add(1e-3))
    assert not np.array_equal(
        np.asarray(jax.random.key_data(case_lib.case_keys(other)))[0], np.asarray(keys)[0]
    )


def test_euler_angles_are_tf_sxyz_as_scipy_computes_them():
    quats = Rotation.random(200, random_state=1).as_quat()  # (x, y, z, w)
    ours = np.asarray(euler_sxyz(jnp.asarray(np.roll(quats, 1, axis=1), jnp.float32)))
    want = Rotation.from_quat(quats).as_euler("xyz")
    np.testing.assert_allclose(ours, want, atol=2e-4)
    np.testing.assert_allclose(np.asarray(euler_sxyz(jnp.array([[1.0, 0, 0, 0]]))), 0.0)


def test_unknown_reset_settings_name_the_valid_ones(tmp_path, capsys):
    for name in ("close_rule", "case_retry", "knock_test"):
        with pytest.raises(ValueError, match=f"unknown {name} 'x'; valid: "):
            EnvConfig(**{name: "x"})
    bad = tmp_path / "bad.toml"
    bad.write_text('[env]\nclose_rule = "tight"\n')
    with pytest.raises(ValueError, match="measured, squeeze"):
        load_config_file(str(bad))
    # eval.py --config gives a baseline its settings; a run's models keep their own
    with pytest.raises(SystemExit) as exit_info:
        eval_cli.main(["--run", str(tmp_path), "--config", str(bad)])
    assert exit_info.value.code == 2
    assert "--config sets a baseline's settings" in capsys.readouterr().err


def test_older_runs_migrate_to_the_squeezed_reset_with_their_fingerprints():
    squeezed = load_config_file(os.path.join(ROOT, "configs", "squeezed-reset.toml"))
    assert squeezed.env == dataclasses.replace(SQUEEZED)
    # a run saved in version 2 (before the public code's reset): no close_rule etc.
    plain = json.loads(json.dumps(squeezed.to_dict()))
    plain["config_version"] = 2
    for name in ("close_rule", "case_retry", "knock_test"):
        del plain["env"][name]
    old = config_from_saved(plain)
    assert old == squeezed
    assert (old.env.close_rule, old.env.contact_squeeze, old.env.knock_test) == (
        "squeeze",
        0.4,
        "tilt",
    )
    # the fingerprint leaves out the settings added since at their values before them, so it
    # is the hash the version-2 code computed
    assert not {"close_rule", "case_retry", "knock_test"} & set(old.fingerprinted()["env"])
    default = StudyConfig()
    assert CONFIG_VERSION == 3 and default.fingerprint() != old.fingerprint()
    assert default.fingerprinted()["env"]["close_rule"] == "measured"
