"""Every saved config committed under results/ loads as it did before configs were versioned.

The committed exports (results/**/actors/FRAMEWORK/seed_NNN.npz) carry their run's config as
`study_config`, written by versions of the code without `config_version` (version 0) and some
without settings added since; the oldest carry none. Read through `migrate`, each must give the
config that the code of the time trained (its own recorded fingerprint) and that the loader
before versioning gave (the fingerprints below, computed with that loader).
"""

import glob
import json
import os

import pytest

from mjxgrasp.evaluate import numpy_actor
from mjxgrasp.evaluate.export import exported_study_config
from mjxgrasp.train import parts
from mjxgrasp.train.config import (
    CONFIG_VERSION,
    StudyConfig,
    config_from_saved,
    load_config_file,
    migrate,
)

ROOT = os.path.join(os.path.dirname(__file__), "..")
RESULTS = os.path.join(ROOT, "results")
# actors folder under results/ -> fingerprint of exported_study_config before versioning
EXPECTED = {
    "attempts/fix-forces": "9dd4450f0fa25245",
    "attempts/fix-holding": "94238aadb81b8a60",
    "attempts/fix-tau": "3772e02c3fac54cb",
    "attempts/fix-wrist-contacts": "3a2d8f50ada0766d",
    "attempts/fix-wrist-forces": "c05a2c84254503db",
    "attempts/fix-wrist-quarter": "f8896a2978faf62d",
    "attempts/fix-wrist-rewards": "6a22b092641a3b66",
    "attempts/fix-wrist": "c14b666e9d3fca72",
    "cpu-study-no-slip-off/eval-suite": "35531b7ad68be417",
    "cpu-study-wrist/eval-suite": "c14b666e9d3fca72",
    "cpu-study/eval-suite": "9ca23ec592c99255",
}


# actors folders under results/ written since configs were versioned (their study_config has
# a config_version): each file must rebuild the fingerprint it records
VERSIONED = ("study-40/eval-suite",)


def _all_model_files() -> list[str]:
    return sorted(
        glob.glob(os.path.join(RESULTS, "**", "actors", "*", "seed_*.npz"), recursive=True)
    )


def _versioned(path: str) -> bool:
    return "config_version" in numpy_actor.read_model_file(path)[2].get("study_config", {})


def _model_files() -> list[str]:
    """The exports written before configs were versioned."""
    return [f for f in _all_model_files() if not _versioned(f)]


def _folder(path: str) -> str:
    """results/FOLDER/actors/FRAMEWORK/seed_NNN.npz -> FOLDER."""
    relative = os.path.relpath(path, RESULTS).replace(os.sep, "/")
    return relative.split("/actors/")[0]


def test_the_committed_exports_are_all_known():
    files = _model_files()
    assert len(files) == 160
    assert sorted({_folder(f) for f in files}) == sorted(EXPECTED)


def test_the_versioned_exports_rebuild_the_fingerprints_they_record():
    files = [f for f in _all_model_files() if _versioned(f)]
    assert files, "no versioned export committed"
    assert sorted({_folder(f) for f in files}) == sorted(VERSIONED)
    for path in files:
        meta = numpy_actor.read_model_file(path)[2]
        assert 1 <= meta["study_config"]["config_version"] <= CONFIG_VERSION, path
        assert config_from_saved(meta["study_config"]).fingerprint() == meta["fingerprint"], path


def test_every_committed_model_file_rebuilds_the_config_its_run_trained():
    dated = undated = 0
    for path in _model_files():
        meta = numpy_actor.read_model_file(path)[2]
        if "study_config" not in meta:
            undated += 1
            continue
        saved = meta["study_config"]
        assert "config_version" not in saved, path  # all written before versions existed
        config = config_from_saved(saved)
        # the fingerprint train.py computed for the run when it wrote the run's config.json
        assert config.fingerprint() == meta["fingerprint"], path
        # migrate fills only what the file lacks, with the value from before it existed
        scene, rewards = saved["env"]["scene"], saved["env"].get("rewards", {})
        assert config.env.scene.noslip_iterations == scene.get("noslip_iterations", 0), path
        assert config.env.rewards.holding_weight == rewards.get("holding_weight", 0.0), path
        dated += 1
    assert (dated, undated) == (132, 28)


@pytest.mark.parametrize("folder", sorted(EXPECTED))
def test_every_committed_export_loads_as_before_versioning(folder):
    actors = os.path.join(RESULTS, folder, "actors")
    if folder == "cpu-study-no-slip-off/eval-suite":
        with pytest.warns(UserWarning, match="no study_config"):
            config = exported_study_config(actors)
        # made before study_config was recorded: the defaults as they were, i.e. no-slip off
        no_slip_off = load_config_file(os.path.join(ROOT, "configs", "no-slip-off.toml"))
        assert config.fingerprint() == no_slip_off.fingerprint()
        assert config == config_from_saved({})
    else:
        config = exported_study_config(actors)
    assert config.fingerprint() == EXPECTED[folder]
    assert (config.chunk_iters, config.checkpoint_every) == (10, 5)


def test_a_migrated_config_is_saved_in_the_current_version():
    path = _model_files()[0]
    saved = numpy_actor.read_model_file(path)[2]["study_config"]
    config = config_from_saved(saved)
    again = config.to_dict()
    assert again["config_version"] == CONFIG_VERSION
    assert migrate(again) == {k: v for k, v in again.items() if k != "config_version"}
    assert config_from_saved(again) == config
    assert config_from_saved(again).fingerprint() == config.fingerprint()
    assert StudyConfig().to_dict()["config_version"] == CONFIG_VERSION


@pytest.mark.parametrize(
    "name", sorted(n for n in os.listdir(os.path.join(ROOT, "configs")) if n.endswith(".toml"))
)
def test_every_config_file_loads(name):
    """configs/*.toml all load; the long-run variants change only the chunking (not in the
    fingerprint), so their studies are those of the files they chunk."""
    config = load_config_file(os.path.join(ROOT, "configs", name))
    chunked = {"long-run.toml": None, "fix-wrist-long-run.toml": "fix-wrist.toml"}
    if name in chunked:
        base = chunked[name]
        plain = StudyConfig() if base is None else load_config_file(f"{ROOT}/configs/{base}")
        assert config.fingerprint() == plain.fingerprint()
        assert (config.chunk_iters, config.checkpoint_every) == (4, 2)
        assert (plain.chunk_iters, plain.checkpoint_every) != (4, 2)


@pytest.mark.parametrize("study", ["study-40"])
def test_a_study_in_parts_is_committed_whole_for_each_collected_part(study):
    """Each framework whose actors are committed has the rest of its collected parts beside them
    (a run record per part, a gzipped log per seed, TensorBoard scalars), trained to the end with
    the same settings as the others, and its actors are exactly its parts' seeds: what `parts
    status` and study40.sh eval read on a fresh checkout (the records were once left out by a
    .gitignore pattern). A framework is whole at 40 seeds or, between sessions, one of its seed
    ranges short."""
    root = os.path.join(RESULTS, study)
    actors = os.path.join(root, "eval-suite", "actors")
    frameworks = sorted(f for f in os.listdir(actors) if os.path.isdir(os.path.join(actors, f)))
    assert frameworks
    found = parts.status(root)
    assert sorted(found["collected"] + found["other_seeds"]) == frameworks
    held = parts.collected_seeds(root)
    records = parts._part_records(root)
    settings = set()
    for framework in frameworks:
        seeds = held[framework]
        models = sorted(os.listdir(os.path.join(actors, framework)))
        assert models == [f"seed_{s:03d}.npz" for s in seeds]
        logs = os.listdir(os.path.join(root, "training", "logs", framework))
        assert sorted(logs) == [f"seed_{s:03d}.csv.gz" for s in seeds]
        if framework in found["other_seeds"]:
            assert set(seeds) < set(range(40))
        for name, record in records[framework].items():
            config = config_from_saved(record["config"])
            assert name == parts.record_name(framework, config)
            assert config.fingerprint() == record["fingerprint"]
            assert record["iterations_done"] == config.train_config().num_iters
            assert config.frameworks == (framework,)
            assert os.listdir(os.path.join(root, "training", "tensorboard", name))
            fingerprinted = config.fingerprinted()
            for key in ("frameworks", "seeds", "first_seed"):
                fingerprinted.pop(key)
            settings.add(json.dumps(fingerprinted, sort_keys=True))
    assert len(settings) == 1
