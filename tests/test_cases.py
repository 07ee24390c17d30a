"""Grasp cases: the paper's CSV loads, the seeded suite follows the study's design, bad files fail clearly."""

import math
import pathlib

import jax
import numpy as np
import pytest

from mjxgrasp.data import default_suite_path
from mjxgrasp.env import cases as C

PAPER = (
    pathlib.Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper_test_cases.csv"
)


def _paper_path() -> pathlib.Path:
    if not PAPER.exists():
        pytest.skip(f"reference file not present at {PAPER}")
    return PAPER


def test_paper_file_loads_with_the_studys_design():
    cases = C.load_cases(_paper_path())
    assert cases.num_cases == 240
    assert np.bincount(cases.object_type).tolist() == [80, 80, 80]
    np.testing.assert_allclose(
        np.linalg.norm(cases.wrist_error[:, :3], axis=1), cases.trans_l2_error
    )
    np.testing.assert_allclose(np.linalg.norm(cases.wrist_error[:, 3:], axis=1), cases.rot_l2_error)
    assert sorted(set(C.case_letter(cases.trans_l2_error))) == list("ABCDEFGH")


def test_round_trip_keeps_every_value(tmp_path):
    cases = C.load_cases(_paper_path())
    out = tmp_path / "copy.csv"
    C.save_cases(out, cases)
    again = C.load_cases(out)
    for a, b in zip(
        jax.tree_util.tree_leaves(cases), jax.tree_util.tree_leaves(again), strict=True
    ):
        np.testing.assert_array_equal(a, b)


def test_cases_come_back_from_their_columns():
    """cases_from_columns inverts case_rows column by column (how the analyses rebuild a suite
    from an evaluation's cases table)."""
    cases = C.load_cases(_paper_path())
    rows = C.case_rows(cases)
    columns = {c: np.array([r[c] for r in rows]) for c in C.CSV_COLUMNS}
    again = C.cases_from_columns(columns)
    for a, b in zip(
        jax.tree_util.tree_leaves(cases), jax.tree_util.tree_leaves(again), strict=True
    ):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype


def test_generated_suite_matches_table_4_4():
    suite = C.generate_test_suite(seed=0)
    assert suite.num_cases == 240
    assert np.bincount(suite.object_type).tolist() == [80, 80, 80]
    trans = np.linalg.norm(suite.wrist_error[:, :3], axis=1)
    rot = np.linalg.norm(suite.wrist_error[:, 3:], axis=1)
    np.testing.assert_allclose(trans, np.tile(np.arange(8) * 0.01, 30), atol=1e-12)
    np.testing.assert_allclose(rot, np.tile(np.radians(np.arange(8) * 2.0), 30), atol=1e-12)
    assert np.abs(suite.wrist_error[:, :3]).max() <= 0.05 + 1e-12
    assert np.abs(suite.wrist_error[:, 3:]).max() <= math.radians(10) + 1e-12
    # Each object keeps its size and mass over its 8 cases; objects differ from each other.
    dims = suite.dims.reshape(30, 8, 3)
    assert np.all(dims == dims[:, :1])
    assert len(np.unique(dims[:, 0, 0])) == 30
    ranges = C.SamplingRanges()
    assert np.all((suite.mass >= ranges.mass[0]) & (suite.mass <= ranges.mass[1]))


def test_generated_suite_is_deterministic_and_seeded():
    a, b, c = C.generate_test_suite(1), C.generate_test_suite(1), C.generate_test_suite(2)
    np.testing.assert_array_equal(a.wrist_error, b.wrist_error)
    assert not np.allclose(a.wrist_error, c.wrist_error)


def test_packaged_suite_is_the_seeded_generator_output():
    committed = C.load_cases(default_suite_path())
    generated = C.generate_test_suite(seed=0)
    np.testing.assert_allclose(committed.wrist_error, generated.wrist_error, atol=1e-15)
    np.testing.assert_allclose(committed.dims, generated.dims, atol=1e-15)


def test_training_sampler_ranges_and_type_balance():
    keys = jax.random.split(jax.random.key(0), 3000)
    cases = jax.vmap(C.sample_training_case)(keys)
    counts = np.bincount(np.asarray(cases.object_type), minlength=3)
    assert np.all(np.abs(counts - 1000) < 120), counts
    error = np.asarray(cases.wrist_error)
    assert np.abs(error[:, :3]).max() <= 0.05 and np.abs(error[:, :3]).max() > 0.049
    assert np.abs(error[:, 3:]).max() <= math.radians(10) + 1e-6
    dims = np.asarray(cases.dims)
    kinds = np.asarray(cases.object_type)
    sphere = dims[kinds == C.SPHERE]
    assert sphere[:, 0].min() >= 0.065 and sphere[:, 0].max() <= 0.08 and np.all(sphere[:, 1:] == 0)
    box = dims[kinds == C.BOX]
    assert box[:, :2].min() >= 0.04 and box[:, 2].max() <= 0.23
    cyl = dims[kinds == C.CYLINDER]
    assert cyl[:, 0].min() >= 0.03 and cyl[:, 0].max() <= 0.05 and np.all(cyl[:, 2] == 0)


def test_object_sampler_follows_the_configs_ranges_and_slot_types():
    """sample_objects (the physics tests' and benchmarks' objects) draws from the ranges it is
    given, as the training cases do, with each slot's type."""
    types = np.array([0, 1, 2] * 100, np.int32)
    narrow = C.SamplingRanges(
        mass=(0.3, 0.31), box_side=(0.05, 0.051), height=(0.2, 0.21), sphere_radius=(0.07, 0.071)
    )
    obj = C.sample_objects(jax.random.key(3), types, narrow)
    size, mass = np.asarray(obj.size), np.asarray(obj.mass)
    np.testing.assert_array_equal(np.asarray(obj.type), types)
    assert mass.min() >= 0.3 and mass.max() <= 0.31
    assert size[types == 0, :2].min() >= 0.05 and size[types == 0, :2].max() <= 0.051
    assert size[types == 0, 2].min() >= 0.2 and size[types == 0, 2].max() <= 0.21
    assert size[types == 1, 0].min() >= 0.03 and size[types == 1, 0].max() <= 0.05
    assert size[types == 2, 0].min() >= 0.07 and size[types == 2, 0].max() <= 0.071
    np.testing.assert_array_equal(np.asarray(obj.inertia_scale), narrow.inertia_scale)
    other = C.sample_objects(jax.random.key(4), types, narrow)
    assert not np.array_equal(np.asarray(other.size), size)


def test_training_sampler_key_determinism():
    key = jax.random.key(7)
    a = C.sample_training_case(key)
    b = C.sample_training_case(key)
    c = C.sample_training_case(jax.random.key(8))
    np.testing.assert_array_equal(a.wrist_error, b.wrist_error)
    assert not np.allclose(a.wrist_error, c.wrist_error)


def _write(tmp_path, text: str) -> pathlib.Path:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    return path


HEADER = ",".join(C.CSV_COLUMNS) + "\n"
GOOD_ROW = "box,0.01,0.03,0.001,0.002,0.003,0.01,0.0,0.0,0.05,0.06,0.15,0.2,10\n"


def test_malformed_number_names_row_and_column(tmp_path):
    bad = GOOD_ROW.replace("0.2,10", "heavy,10")
    with pytest.raises(C.CaseFileError, match=r"row 2, column 'mass'.*'heavy'"):
        C.load_cases(_write(tmp_path, HEADER + GOOD_ROW + bad))


def test_unknown_object_type_lists_valid_ones(tmp_path):
    with pytest.raises(C.CaseFileError, match=r"row 1, column 'object_type'.*'cone'.*box"):
        C.load_cases(_write(tmp_path, HEADER + GOOD_ROW.replace("box", "cone", 1)))


def test_missing_column_and_short_row_and_nonpositive_size(tmp_path):
    with pytest.raises(C.CaseFileError, match="missing column"):
        C.load_cases(_write(tmp_path, HEADER.replace(",mass", "") + GOOD_ROW))
    with pytest.raises(C.CaseFileError, match="row 1"):
        C.load_cases(_write(tmp_path, HEADER + "box,0.01,0.03\n"))
    with pytest.raises(C.CaseFileError, match=r"row 1, column 'dimension_3'"):
        C.load_cases(_write(tmp_path, HEADER + GOOD_ROW.replace("0.15", "0")))
    with pytest.raises(C.CaseFileError, match="not finite"):
        C.load_cases(_write(tmp_path, HEADER + GOOD_ROW.replace("0.001", "nan")))
    with pytest.raises(C.CaseFileError, match="no cases"):
        C.load_cases(_write(tmp_path, HEADER))
    with pytest.raises(FileNotFoundError, match="case file not found"):
        C.load_cases(tmp_path / "nope.csv")


def test_suites_keep_the_hand_off_the_ground():
    for cases in (C.load_cases(_paper_path()), C.generate_test_suite(seed=0)):
        height = C.object_height(cases.object_type, cases.dims)
        clearance = C.ground_clearance(height, cases.wrist_error[:, 1])
        assert clearance.min() >= C.MIN_GROUND_CLEARANCE
