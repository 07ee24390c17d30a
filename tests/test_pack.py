"""Packed actors: one file per framework, float32 exactly and float16 within the stated tolerance."""

import json
import os

import jax
import numpy as np
import pytest

from mjxgrasp.agent.networks import NetworkConfig, init_actor
from mjxgrasp.evaluate import pack
from mjxgrasp.evaluate.export import (
    export_actors,
    exported_study_config,
    load_exported_actors,
)
from mjxgrasp.evaluate.numpy_actor import NumpyActor

OBS_SIZES = {"epsdelta-full": 70, "epsdelta-none": 7}
SEEDS = np.array([5, 2, 9])


def _actors(key, scale=1.0):
    out = {}
    for (framework, size), fw_key in zip(OBS_SIZES.items(), jax.random.split(key), strict=True):
        net = NetworkConfig(obs_size=size, act_size=9, hidden=(64, 64))
        params = jax.vmap(lambda k, net=net: init_actor(k, net))(jax.random.split(fw_key, 3))
        out[framework] = (SEEDS, jax.tree.map(lambda x: x * scale, params))
    return out


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "actors"
    export_actors(_actors(jax.random.key(0)), out, {"note": "packed", "iterations_done": 3})
    return out


def _equal(a, b):
    assert list(a) == list(b)
    for framework in a:
        np.testing.assert_array_equal(a[framework][0], b[framework][0])
        for x, y in zip(
            jax.tree.leaves(a[framework][1]), jax.tree.leaves(b[framework][1]), strict=True
        ):
            assert x.dtype == y.dtype == np.float32
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_float32_pack_and_unpack_are_exact(export, tmp_path):
    paths = pack.pack_actors(export, tmp_path / "packed", dtype="float32")
    assert sorted(os.path.basename(p) for p in paths) == ["epsdelta-full.npz", "epsdelta-none.npz"]
    assert sorted(os.listdir(tmp_path / "packed")) == ["epsdelta-full.npz", "epsdelta-none.npz"]
    _equal(load_exported_actors(export), load_exported_actors(tmp_path / "packed"))
    with pytest.warns(UserWarning, match="no study_config"):  # as the export it came from
        assert exported_study_config(tmp_path / "packed") == exported_study_config(export)
    # back to one file per model: the same arrays and the same meta, as numpy_actor reads them
    written = pack.unpack_actors(tmp_path / "packed", tmp_path / "unpacked")
    assert os.path.basename(written[-1]) == "numpy_actor.py"
    assert len(written) == 2 * len(SEEDS) + 1
    for path in written[:-1]:
        relative = os.path.relpath(path, tmp_path / "unpacked")
        before, after = NumpyActor.load(export / relative), NumpyActor.load(path)
        assert after.meta == before.meta
        for (w0, b0), (w1, b1) in zip(
            [*before.trunk, before.head], [*after.trunk, after.head], strict=True
        ):
            np.testing.assert_array_equal(w0, w1)
            np.testing.assert_array_equal(b0, b1)


def test_float16_pack_is_smaller_and_acts_within_the_tolerance(export, tmp_path):
    pack.pack_actors(export, tmp_path / "packed")
    full = load_exported_actors(export)
    half = load_exported_actors(tmp_path / "packed")
    exported = sum(
        os.path.getsize(os.path.join(root, name))
        for root, _, names in os.walk(export)
        for name in names
        if name.endswith(".npz")
    )
    packed = sum(os.path.getsize(p) for p in (tmp_path / "packed").iterdir())
    assert packed < 0.6 * exported
    rng = np.random.default_rng(1)
    for framework, (seeds, params) in full.items():
        np.testing.assert_array_equal(half[framework][0], seeds)
        header = json.loads(
            np.load(tmp_path / "packed" / f"{framework}.npz")["meta"].tobytes().decode()
        )
        assert header["dtype"] == "float16"
        assert 0 < header["max_action_change"] <= pack.FLOAT16_ACTION_TOLERANCE
        assert [m["seed"] for m in header["models"]] == sorted(SEEDS.tolist())
        for x, y in zip(jax.tree.leaves(params), jax.tree.leaves(half[framework][1]), strict=True):
            x, y = np.asarray(x), np.asarray(y)
            assert not np.array_equal(x, y)  # rounded ...
            np.testing.assert_allclose(y, x, rtol=2.0**-11, atol=2.0**-24)  # ... to 11 bits
        for m in range(len(seeds)):
            layers = [
                (np.asarray(layer["w"][m]), np.asarray(layer["b"][m]))
                for layer in [*params["trunk"], params["head"]]
            ]
            stored = [
                (np.asarray(layer["w"][m]), np.asarray(layer["b"][m]))
                for layer in [*half[framework][1]["trunk"], half[framework][1]["head"]]
            ]
            obs = rng.random((64, layers[0][0].shape[0])).astype(np.float32)
            meta = header["models"][m]
            acts = [NumpyActor(x[:-1], x[-1], meta).act(obs) for x in (layers, stored)]
            assert np.abs(acts[0] - acts[1]).max() <= header["max_action_change"] * 1.5 + 1e-6


def test_a_policy_float16_would_change_is_refused(tmp_path):
    """Weights five times an initialisation's scale: float16 moves the action past the
    tolerance, so the pack stops and names the model instead of storing a different policy."""
    export_actors(_actors(jax.random.key(1), scale=5.0), tmp_path / "export")
    with pytest.raises(ValueError, match=r"epsdelta-full seed 2: stored as float16.*float32"):
        pack.pack_actors(tmp_path / "export", tmp_path / "packed")
    paths = pack.pack_actors(tmp_path / "export", tmp_path / "packed32", dtype="float32")
    assert len(paths) == 2
    # and a weight float16 cannot hold at all
    big = _actors(jax.random.key(2), scale=1e6)
    export_actors(big, tmp_path / "big")
    with pytest.raises(ValueError, match="stored as float16, its action moves by nan"):
        pack.pack_actors(tmp_path / "big", tmp_path / "big-packed")


def test_bad_packs_and_packed_folders_are_refused(export, tmp_path):
    with pytest.raises(ValueError, match=r"dtype must be one of \['float16', 'float32'\]"):
        pack.pack_actors(export, tmp_path / "p", dtype="int8")
    out = tmp_path / "packed"
    pack.pack_actors(export, out)
    with pytest.raises(ValueError, match="exists; pack into an empty folder"):
        pack.pack_actors(export, out)
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no exported actors"):
        pack.pack_actors(tmp_path / "empty", tmp_path / "q")
    # a file named after no framework
    (out / "mystery.npz").write_bytes(b"")
    with pytest.raises(ValueError, match=r"\['mystery.npz'\], which are not framework names"):
        load_exported_actors(out)
    os.remove(out / "mystery.npz")
    # a packed file beside per-model folders
    export_actors(_actors(jax.random.key(3)), out)
    with pytest.raises(ValueError, match="keep the two layouts in separate folders"):
        load_exported_actors(out)


def test_damaged_or_renamed_packed_files_are_named(export, tmp_path):
    out = tmp_path / "packed"
    pack.pack_actors(export, out)
    path = out / "epsdelta-none.npz"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match=r"epsdelta-none.npz are not a readable .npz file"):
        load_exported_actors(out)
    os.remove(path)
    os.rename(out / "epsdelta-full.npz", path)  # the full framework's models, named 'none'
    with pytest.raises(ValueError, match=r"hold framework 'epsdelta-full' \(expected"):
        load_exported_actors(out)
    with pytest.raises(FileNotFoundError, match="packed actors not found"):
        pack.read_packed(out / "delta-full.npz")
    with pytest.raises(ValueError, match="no packed actors"):
        pack.unpack_actors(tmp_path / "empty", tmp_path / "x")


def test_the_command_line_packs_and_unpacks(export, tmp_path, capsys):
    pack.main([str(export), str(tmp_path / "packed")])
    assert "packed 2 frameworks (float16)" in capsys.readouterr().out
    pack.main(["--unpack", str(tmp_path / "packed"), str(tmp_path / "unpacked")])
    assert f"wrote {2 * len(SEEDS)} actors and numpy_actor.py" in capsys.readouterr().out
    _equal(load_exported_actors(tmp_path / "packed"), load_exported_actors(tmp_path / "unpacked"))


def test_a_study_collected_in_seed_ranges_adds_to_one_file(export, tmp_path):
    """add_models, as mjxgrasp.train.parts collects parts: a range beside the ranges kept, a
    range given again replacing its models, and anything that would mix runs refused."""
    from mjxgrasp.evaluate.export import exported_models

    models = exported_models(export)["epsdelta-full"]  # seeds 2, 5, 9
    out = tmp_path / "packed"
    path = pack.add_models(out, "epsdelta-full", models[:1])
    pack.add_models(out, "epsdelta-full", models[1:], keep_seeds=[2])
    header = pack.read_header(path)
    assert [m["seed"] for m in header["models"]] == [2, 5, 9]
    assert len(header["action_changes"]) == 3
    assert max(header["action_changes"]) == header["max_action_change"]
    with open(path, "rb") as handle:
        before = handle.read()
    pack.add_models(out, "epsdelta-full", models[1:2], keep_seeds=[2, 9])  # seed 5 again
    with open(path, "rb") as handle:
        assert handle.read() == before  # the same model again: the same bytes
    with pytest.raises(ValueError, match=r"already holds seeds \[5, 9\] of another run"):
        pack.add_models(out, "epsdelta-full", models[:1])
    with pytest.raises(ValueError, match="a model of 'epsdelta-full' given"):
        pack.add_models(out, "epsdelta-none", models)
    with pytest.raises(ValueError, match="is stored as float16, not float32"):
        pack.add_models(out, "epsdelta-full", models, dtype="float32")
    with pytest.raises(ValueError, match="unknown framework 'mystery'"):
        pack.add_models(out, "mystery", models)
    # what eval.py --actors reads back: the exported models rounded to float16, nothing else
    seeds, params = load_exported_actors(out)["epsdelta-full"]
    np.testing.assert_array_equal(seeds, [2, 5, 9])
    original = load_exported_actors(export)["epsdelta-full"][1]
    for x, y in zip(jax.tree.leaves(original), jax.tree.leaves(params), strict=True):
        rounded = np.asarray(x).astype(np.float16).astype(np.float32)
        np.testing.assert_array_equal(np.asarray(y), rounded)
