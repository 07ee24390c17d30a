"""Actor export: checkpoint -> per-model npz -> numpy-only NumpyActor, checked against the JAX actor."""

import ast
import dataclasses
import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjxgrasp.agent.networks import NetworkConfig, actor_apply, init_actor
from mjxgrasp.agent.sac import SACConfig, learner_init
from mjxgrasp.evaluate import numpy_actor
from mjxgrasp.evaluate.export import (
    export_actors,
    exported_study_config,
    load_exported_actors,
    load_run_actors,
    run_metadata,
)
from mjxgrasp.evaluate.numpy_actor import NumpyActor
from mjxgrasp.scene.mjcf import SceneConfig
from mjxgrasp.train.checkpoint import save_checkpoint
from mjxgrasp.train.config import StudyConfig
from mjxgrasp.train.loop import TrainState

OBS_SIZES = {"epsdelta-full": 70, "epsdelta-none": 7}  # contact 'full' and 'none'
SEEDS = np.array([7, 3])  # out of order on purpose: exports come back sorted by seed


def _stacked_actors(key, obs_size, n, hidden=(256, 256)):
    net = NetworkConfig(obs_size=obs_size, act_size=9, hidden=hidden)
    return jax.vmap(lambda k: init_actor(k, net))(jax.random.split(key, n))


def _model(params, m):
    return jax.tree.map(lambda x: x[m], params)


def _jax_action(params, obs):
    return np.asarray(jnp.tanh(actor_apply(params, jnp.asarray(obs))[0]))


@pytest.fixture(scope="module")
def actors():
    key_full, key_none = jax.random.split(jax.random.key(0))
    keys = {"epsdelta-full": key_full, "epsdelta-none": key_none}
    return {
        fw: (SEEDS, _stacked_actors(keys[fw], size, len(SEEDS))) for fw, size in OBS_SIZES.items()
    }


@pytest.fixture
def exported(actors, tmp_path):
    paths = export_actors(actors, tmp_path / "out", {"note": "round trip", "iterations_done": 4})
    return tmp_path / "out", paths


def _write_run(run, frameworks, seeds, first_seed, fingerprint="fp-1", checkpoint=True):
    """A training run as the study writes it: config.json and a checkpoint of real TrainStates
    (their learner from learner_init; the other fields, unused here, are placeholders)."""
    os.makedirs(run, exist_ok=True)
    config = {
        "config": {
            "frameworks": frameworks,
            "seeds": seeds,
            "first_seed": first_seed,
            "sac": {"hidden": [256, 256]},
        },
        "fingerprint": fingerprint,
    }
    with open(run / "config.json", "w") as handle:
        json.dump(config, handle)
    if not checkpoint:
        return None
    states = {}
    for index, (fw, size) in enumerate(OBS_SIZES.items()):
        keys = jax.random.split(jax.random.key(10 + index), 2)
        learner = jax.vmap(lambda k, size=size: learner_init(k, size, 9, SACConfig()))(keys)
        rest = {f.name: jnp.zeros((2,)) for f in dataclasses.fields(TrainState)}
        states[fw] = TrainState(**{**rest, "learner": learner})
    save_checkpoint(run / "checkpoint.npz", states, {"fingerprint": fingerprint})
    return {fw: s.learner.actor for fw, s in states.items()}


# round trip ------------------------------------------------------------------------------------


def test_export_round_trip_is_exact(actors, exported):
    out, paths = exported
    expected = [str(out / fw / f"seed_{s:03d}.npz") for fw in OBS_SIZES for s in SEEDS] + [
        str(out / "numpy_actor.py")
    ]
    assert paths == expected
    assert sorted(os.listdir(out / "epsdelta-full")) == ["seed_003.npz", "seed_007.npz"]
    loaded = load_exported_actors(out)
    assert list(loaded) == list(OBS_SIZES)
    order = np.argsort(SEEDS)
    for fw, (_, params) in actors.items():
        got_seeds, got = loaded[fw]
        np.testing.assert_array_equal(got_seeds, SEEDS[order])
        assert jax.tree.structure(got) == jax.tree.structure(params)
        for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(got), strict=True):
            assert b.dtype == jnp.float32
            np.testing.assert_array_equal(np.asarray(a)[order], np.asarray(b))


def test_exported_meta(exported):
    out, _ = exported
    meta = NumpyActor.load(out / "epsdelta-none" / "seed_007.npz").meta
    assert meta["framework"] == "epsdelta-none"
    assert (meta["reward_framework"], meta["contact_framework"]) == ("epsdelta", "none")
    assert (meta["obs_size"], meta["act_size"], meta["hidden"]) == (7, 9, [256, 256])
    assert meta["seed"] == 7 and meta["action"] == "action = tanh(mean)"
    assert meta["note"] == "round trip" and meta["iterations_done"] == 4
    with np.load(out / "epsdelta-full" / "seed_003.npz", allow_pickle=False) as data:
        assert sorted(data.files) == sorted(
            ["trunk_0_w", "trunk_0_b", "trunk_1_w", "trunk_1_b", "head_w", "head_b", "meta"]
        )
        assert data["trunk_0_w"].shape == (70, 256) and data["head_w"].shape == (256, 18)
        assert data["meta"].dtype == np.uint8


# numpy actor equals the JAX actor -----------------------------------------------------------------


def test_numpy_act_equals_jax(actors, exported):
    out, _ = exported
    rng = np.random.default_rng(1)
    for fw, (seeds, params) in actors.items():
        for m, seed in enumerate(seeds):
            actor = NumpyActor.load(out / fw / f"seed_{seed:03d}.npz")
            reference = _model(params, m)
            size = OBS_SIZES[fw]
            # [0, 1] as the env gives, and wide inputs that push tanh into saturation
            batch = np.concatenate(
                [rng.random((32, size)), 40.0 * rng.standard_normal((32, size))]
            ).astype(np.float32)
            single = batch[5]
            got_single, got_batch = actor.act(single), actor.act(batch)
            assert got_single.shape == (9,) and got_batch.shape == (64, 9)
            assert got_batch.dtype == np.float32
            np.testing.assert_allclose(got_single, _jax_action(reference, single), atol=1e-5)
            np.testing.assert_allclose(got_batch, _jax_action(reference, batch), atol=1e-5)
            assert np.all(np.abs(got_batch) <= 1.0)
            assert np.max(np.abs(got_batch)) > 0.99  # the wide inputs did reach saturation
            _, log_std = actor.mean_log_std(batch)
            jax_log_std = np.asarray(actor_apply(reference, batch)[1])
            np.testing.assert_allclose(log_std, jax_log_std, rtol=1e-5, atol=1e-4)


def test_wrong_obs_is_refused(exported):
    out, _ = exported
    actor = NumpyActor.load(out / "epsdelta-full" / "seed_003.npz")
    for bad in (np.zeros(7), np.zeros((4, 69)), np.zeros((2, 3, 70)), np.zeros(())):
        with pytest.raises(ValueError, match=r"\(70,\) or \(batch, 70\)"):
            actor.act(bad)
    obs = np.full(70, 0.5)
    obs[3] = np.nan
    with pytest.raises(ValueError, match="finite"):
        actor.act(obs)


# numpy only --------------------------------------------------------------------------------------


def test_numpy_actor_imports_only_numpy_json_os():
    with open(numpy_actor.__file__) as handle:
        tree = ast.parse(handle.read())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module.split(".")[0])
    assert imported == {"__future__", "json", "numpy", "os"}


def test_copied_module_runs_without_jax(actors, exported, tmp_path):
    """The exported folder's own numpy_actor.py, in a fresh interpreter: no jax, same actions."""
    out, _ = exported
    obs = np.random.default_rng(2).random((16, 70)).astype(np.float32)
    np.save(tmp_path / "obs.npy", obs)
    script = f"""
import importlib.util, sys
import numpy as np
spec = importlib.util.spec_from_file_location("numpy_actor", {str(out / "numpy_actor.py")!r})
module = importlib.util.module_from_spec(spec)
spec.loader.exec_module(module)
actor = module.NumpyActor.load({str(out / "epsdelta-full" / "seed_007.npz")!r})
np.save({str(tmp_path / "act.npy")!r}, actor.act(np.load({str(tmp_path / "obs.npy")!r})))
loaded = [m for m in sys.modules if m.split(".")[0] in ("jax", "jaxlib", "mjxgrasp")]
assert not loaded, loaded
"""
    result = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    params = _model(actors["epsdelta-full"][1], 0)  # seed 7 is model 0
    np.testing.assert_allclose(np.load(tmp_path / "act.npy"), _jax_action(params, obs), atol=1e-5)


# training runs -------------------------------------------------------------------------------------


def test_load_run_actors_from_training_checkpoint(tmp_path):
    run = tmp_path / "run"
    stored = _write_run(run, list(OBS_SIZES), seeds=2, first_seed=5)
    with np.load(run / "checkpoint.npz", allow_pickle=False) as data:
        # the entry names the study writes (documented format)
        assert "['epsdelta-full'].learner.actor['trunk'][0]['w']" in data.files
        assert data["['epsdelta-none'].learner.actor['head']['w']"].shape == (2, 256, 18)
    actors = load_run_actors(run)
    assert list(actors) == list(OBS_SIZES)
    template = init_actor(jax.random.key(0), NetworkConfig(obs_size=7, act_size=9))
    for fw, (seeds, params) in actors.items():
        np.testing.assert_array_equal(seeds, [5, 6])
        assert jax.tree.structure(params) == jax.tree.structure(template)
        for a, b in zip(jax.tree.leaves(stored[fw]), jax.tree.leaves(params), strict=True):
            np.testing.assert_array_equal(a, b)
    paths = export_actors(actors, tmp_path / "out", run_metadata(run))
    actor = NumpyActor.load(paths[1])  # epsdelta-full, seed 6
    assert actor.meta["seed"] == 6 and actor.meta["fingerprint"] == "fp-1"
    obs = np.random.default_rng(3).random((8, 70)).astype(np.float32)
    np.testing.assert_allclose(
        actor.act(obs), _jax_action(_model(stored["epsdelta-full"], 1), obs), atol=1e-5
    )


def test_run_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="run folder not found"):
        load_run_actors(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="config.json"):
        load_run_actors(tmp_path / "empty")
    _write_run(tmp_path / "fresh", list(OBS_SIZES), 2, 0, checkpoint=False)
    with pytest.raises(FileNotFoundError, match="checkpoint.npz"):
        load_run_actors(tmp_path / "fresh")
    run = tmp_path / "run"
    _write_run(run, list(OBS_SIZES), 2, 0)
    good = (run / "config.json").read_text()

    def with_config(change, fingerprint="fp-1"):
        document = json.loads(good)
        document["config"].update(change)
        document["fingerprint"] = fingerprint
        (run / "config.json").write_text(json.dumps(document))

    with_config({"frameworks": ["epsdelta-full", "epsdelta-normal"]})
    with pytest.raises(ValueError, match=r"checkpoint\.npz lacks .* 'epsdelta-normal'"):
        load_run_actors(run)
    with_config({"seeds": 3})
    with pytest.raises(
        ValueError, match=r"\['head'\]\['b'\] has shape \(2, 18\).*expected \(3, 18\)"
    ):
        load_run_actors(run)
    with_config({"sac": {"hidden": [128, 128]}})
    with pytest.raises(ValueError, match="expected"):
        load_run_actors(run)
    with_config({}, fingerprint="fp-2")
    with pytest.raises(ValueError, match="fingerprint"):
        load_run_actors(run)
    with_config({"frameworks": ["grasp-everything"]})
    with pytest.raises(ValueError, match="unknown frameworks"):
        load_run_actors(run)
    (run / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a training config"):
        load_run_actors(run)


# export / load errors --------------------------------------------------------------------------------


def test_export_errors(actors, tmp_path):
    with pytest.raises(ValueError, match="reserved"):
        export_actors(actors, tmp_path / "a", {"seed": 1})
    swapped = {"epsdelta-none": actors["epsdelta-full"]}  # a 70-input actor under a 7-input name
    with pytest.raises(ValueError, match=r"obs size 7 for contact 'none'"):
        export_actors(swapped, tmp_path / "b")
    with pytest.raises(ValueError, match="seeds"):
        export_actors({"epsdelta-full": (np.array([1, 1]), actors["epsdelta-full"][1])}, tmp_path)
    with pytest.raises(ValueError, match="unknown framework"):
        export_actors({"mystery": actors["epsdelta-full"]}, tmp_path / "c")
    export_actors(actors, tmp_path / "d")
    other = {"epsdelta-full": (np.array([0, 1]), actors["epsdelta-full"][1])}
    with pytest.raises(ValueError, match=r"already holds other models \['seed_003.npz'"):
        export_actors(other, tmp_path / "d")
    leftovers = [n for fw in OBS_SIZES for n in os.listdir(tmp_path / "d" / fw)]
    assert all(n.startswith("seed_") and n.endswith(".npz") for n in leftovers)  # no temp files
    assert os.stat(tmp_path / "d" / "epsdelta-full" / "seed_003.npz").st_mode & 0o777 == 0o644


def test_load_exported_errors(exported, tmp_path):
    out, _ = exported
    with pytest.raises(FileNotFoundError, match="not found"):
        load_exported_actors(tmp_path / "absent")
    (tmp_path / "nothing").mkdir()
    with pytest.raises(ValueError, match="no exported actors"):
        load_exported_actors(tmp_path / "nothing")
    target = out / "epsdelta-full" / "seed_003.npz"
    original = target.read_bytes()
    target.write_bytes(b"not an npz at all")
    with pytest.raises(ValueError, match=r"seed_003\.npz is not a readable \.npz"):
        load_exported_actors(out)
    target.write_bytes(original[: len(original) // 2])
    with pytest.raises(ValueError, match=r"seed_003\.npz"):
        load_exported_actors(out)
    with np.load(out / "epsdelta-full" / "seed_007.npz", allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    np.savez(target, **{k: v for k, v in arrays.items() if k != "head_b"})
    with pytest.raises(ValueError, match=r"seed_003\.npz lacks the entries \['head_b'\]"):
        load_exported_actors(out)
    np.savez(target, **arrays)  # seed 7's file under seed 3's name
    with pytest.raises(ValueError, match="meta says framework 'epsdelta-full' seed 7"):
        load_exported_actors(out)
    np.savez(target, **{**arrays, "trunk_1_w": arrays["trunk_1_w"][:, :128]})
    with pytest.raises(ValueError, match="trunk_1 has weight"):
        load_exported_actors(out)


def test_exported_study_config_follows_the_run(actors, tmp_path):
    scene = dataclasses.replace(SceneConfig(), noslip_iterations=1)
    config = StudyConfig(seeds=2, env=dataclasses.replace(StudyConfig().env, scene=scene))
    run = tmp_path / "run"
    os.makedirs(run)
    with open(run / "config.json", "w") as handle:
        json.dump({"config": config.to_dict(), "fingerprint": config.fingerprint()}, handle)
    export_actors(actors, tmp_path / "new", run_metadata(run))
    assert exported_study_config(tmp_path / "new") == config
    # an export made before the config was recorded: the physics as it was then
    export_actors(actors, tmp_path / "old", {"note": "old"})
    with pytest.warns(UserWarning, match="no study_config"):
        old = exported_study_config(tmp_path / "old")
    assert old.env.scene.noslip_iterations == 0
    assert old.env.scene.contact_solimp == (0.9, 0.95, 0.001)


def _export_under(actors, out, run, config):
    os.makedirs(run)
    with open(run / "config.json", "w") as handle:
        json.dump({"config": config.to_dict(), "fingerprint": config.fingerprint()}, handle)
    export_actors(actors, out, run_metadata(run))


def test_merged_export_must_share_the_env(actors, tmp_path):
    """Actors merged from several runs are evaluated under one env: the runs may differ in
    frameworks or seeds, not in the env a model was trained in."""
    base = StudyConfig(seeds=2)
    more_seeds = dataclasses.replace(base, first_seed=4, frameworks=("epsdelta-none",))
    half_wrist = dataclasses.replace(
        base, env=dataclasses.replace(base.env, max_translation_action=0.0025)
    )
    _export_under(actors, tmp_path / "merged", tmp_path / "run-a", base)
    _export_under(actors, tmp_path / "seeds", tmp_path / "run-b", more_seeds)
    _export_under(actors, tmp_path / "wrist", tmp_path / "run-c", half_wrist)
    merged = tmp_path / "merged" / "epsdelta-none"
    for name in os.listdir(merged):
        os.remove(merged / name)
    for name in os.listdir(tmp_path / "seeds" / "epsdelta-none"):
        os.link(tmp_path / "seeds" / "epsdelta-none" / name, merged / name)
    assert exported_study_config(tmp_path / "merged") == base

    wrist = tmp_path / "wrist" / "epsdelta-none" / "seed_003.npz"
    os.replace(wrist, merged / "seed_003.npz")
    with pytest.raises(ValueError, match=r"env\.max_translation_action \(0\.005 vs 0\.0025\)"):
        exported_study_config(tmp_path / "merged")
