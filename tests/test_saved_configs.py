"""Every config ever saved with a committed export loads as it did when it was written.

The exports once committed (results/**/actors/FRAMEWORK/seed_NNN.npz, commit 529e650) carry their
run's config as `study_config`, written by versions of the code without `config_version` (version
0) and some without settings added since; the oldest carry none. tests/data/saved_configs.json
holds each file's saved config and recorded fingerprint (tests/data/make_saved_configs.py made
it). Read through `migrate`, each must give the config that the code of the time trained (its own
recorded fingerprint) and that the loader before versioning gave (the fingerprints below,
computed with that loader).
"""

import dataclasses
import json
import os

import jax
import numpy as np
import pytest

from mjxgrasp.evaluate import export
from mjxgrasp.evaluate.export import exported_study_config
from mjxgrasp.train.config import (
    CONFIG_VERSION,
    StudyConfig,
    config_from_saved,
    load_config_file,
    migrate,
)
from mjxgrasp.train.frameworks import FRAMEWORKS

ROOT = os.path.join(os.path.dirname(__file__), "..")
with open(os.path.join(os.path.dirname(__file__), "data", "saved_configs.json")) as _handle:
    FIXTURE = json.load(_handle)
# actors folder once under results/ -> fingerprint of exported_study_config before versioning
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
# actors folders written since configs were versioned (their study_config has a config_version):
# each file must rebuild the fingerprint it records
VERSIONED = ("study-40/eval-suite",)
SQUEEZED = os.path.join(ROOT, "configs", "squeezed-reset.toml")


def _saved(entry: dict) -> dict | None:
    return None if entry["config"] is None else FIXTURE["configs"][entry["config"]]


def _files(versioned: bool) -> list[tuple[str, str, dict]]:
    """(folder, FRAMEWORK/seed_NNN, entry) of the exports written before (or since) versions."""
    out = []
    for folder, files in sorted(FIXTURE["exports"].items()):
        for name, entry in sorted(files.items()):
            saved = _saved(entry) or {}
            if ("config_version" in saved) == versioned:
                out.append((folder, name, entry))
    return out


def test_the_fixture_holds_every_export_once_committed():
    assert FIXTURE["commit"].startswith("529e650")
    old = _files(versioned=False)
    assert len(old) == 160
    assert sorted({folder for folder, _, _ in old}) == sorted(EXPECTED)
    new = _files(versioned=True)
    assert len(new) == 280
    assert sorted({folder for folder, _, _ in new}) == sorted(VERSIONED)


def test_the_versioned_exports_rebuild_the_fingerprints_they_record():
    for folder, name, entry in _files(versioned=True):
        saved = _saved(entry)
        assert 1 <= saved["config_version"] <= CONFIG_VERSION, (folder, name)
        assert config_from_saved(saved).fingerprint() == entry["fingerprint"], (folder, name)


def test_every_saved_config_rebuilds_the_config_its_run_trained():
    dated = undated = 0
    for folder, name, entry in _files(versioned=False):
        saved = _saved(entry)
        if saved is None:
            undated += 1
            continue
        config = config_from_saved(saved)
        # the fingerprint train.py computed for the run when it wrote the run's config.json
        assert config.fingerprint() == entry["fingerprint"], (folder, name)
        # migrate fills only what the file lacks, with the value from before it existed
        scene, rewards = saved["env"]["scene"], saved["env"].get("rewards", {})
        assert config.env.scene.noslip_iterations == scene.get("noslip_iterations", 0)
        assert config.env.rewards.holding_weight == rewards.get("holding_weight", 0.0)
        dated += 1
    assert (dated, undated) == (132, 28)


def _write_export(out: str, files: dict) -> None:
    """An actors folder of zero-weight models carrying the fixture's metas, as once committed."""
    seeds: dict[str, list[int]] = {}
    for name in files:
        framework, seed = name.split("/")
        seeds.setdefault(framework, []).append(int(seed.removeprefix("seed_")))
    for name, entry in files.items():
        framework, seed = name.split("/")
        saved = _saved(entry)
        hidden = tuple((saved or {}).get("sac", {}).get("hidden", (256, 256)))
        template = export._actor_template(framework, hidden)
        params = jax.tree_util.tree_map(lambda x: np.zeros((1, *x.shape), np.float32), template)
        meta = {"fingerprint": entry["fingerprint"]}
        if saved is not None:
            meta["study_config"] = saved
        seed_array = np.array([int(seed.removeprefix("seed_"))])
        export.export_actors(
            {framework: (seed_array, params)}, out, meta, keep_seeds={framework: seeds[framework]}
        )


@pytest.mark.parametrize("folder", sorted(EXPECTED))
def test_every_committed_export_loads_as_before_versioning(folder):
    """What exported_study_config read from each folder: its first model file's config (in
    FRAMEWORKS order), checked against the others' env."""
    files = FIXTURE["exports"][folder]
    first = min(files, key=lambda n: (list(FRAMEWORKS).index(n.split("/")[0]), n))
    config = config_from_saved(_saved(files[first]) or {})
    assert config.fingerprint() == EXPECTED[folder]
    assert (config.chunk_iters, config.checkpoint_every) == (10, 5)
    if folder == "cpu-study-no-slip-off/eval-suite":
        # made before study_config was recorded: the defaults as they were, i.e. no-slip off
        assert config == config_from_saved({})
        assert config.env.scene.noslip_iterations == 0
        assert config.env.contact_squeeze == 0.2


@pytest.mark.parametrize(
    "folder", ["cpu-study-wrist/eval-suite", "cpu-study-no-slip-off/eval-suite"]
)
def test_an_export_folder_of_saved_configs_loads_through_the_exporter(tmp_path, folder):
    """The folder path itself: five runs merged into one folder (same env), and a folder made
    before study_config was recorded (a warning)."""
    files = FIXTURE["exports"][folder]
    if folder.startswith("cpu-study-wrist"):
        files = {n: e for n, e in files.items() if n.endswith(("seed_000", "seed_004"))}
    _write_export(str(tmp_path), files)
    if folder.startswith("cpu-study-no-slip-off"):
        with pytest.warns(UserWarning, match="no study_config"):
            config = exported_study_config(str(tmp_path))
    else:
        config = exported_study_config(str(tmp_path))
    assert config.fingerprint() == EXPECTED[folder]


def test_a_migrated_config_is_saved_in_the_current_version():
    (_, _, entry), *_ = _files(versioned=False)
    saved = _saved(entry)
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
    assert isinstance(load_config_file(os.path.join(ROOT, "configs", name)), StudyConfig)


def test_the_squeezed_reset_config_trains_what_the_squeezed_models_were_trained_with():
    """configs/squeezed-reset.toml, with the squeezed study's chunking (4 iterations a chunk, a
    checkpoint every 2), gives the settings every one of that study's 280 saved configs holds
    (all but the framework and seed range of its part)."""
    config = dataclasses.replace(load_config_file(SQUEEZED), chunk_iters=4, checkpoint_every=2)

    def settings(c: StudyConfig) -> dict:
        plain = c.fingerprinted()
        for key in ("frameworks", "seeds", "first_seed"):
            plain.pop(key)
        return plain

    saved = {
        json.dumps(settings(config_from_saved(_saved(entry))), sort_keys=True)
        for _, _, entry in _files(versioned=True)
    }
    assert saved == {json.dumps(settings(config), sort_keys=True)}
