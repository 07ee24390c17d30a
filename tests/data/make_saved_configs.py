"""Write tests/data/saved_configs.json: the saved config of every export once committed.

Every exported model file (results/**/actors/FRAMEWORK/seed_NNN.npz) that the repository held at
commit 529e650 carries its run's config (`study_config`, absent in the oldest) and the fingerprint
train.py computed for it. The fixture keeps, per actors folder, each file's fingerprint and an
index into a list of the distinct saved configs, so tests/test_saved_configs.py can check the
migration of every config ever saved without reading results/. Run from the repository root:

    .venv/bin/python tests/data/make_saved_configs.py [--commit 529e650] [--out FILE]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess

import numpy as np

from mjxgrasp.evaluate import numpy_actor

COMMIT = "529e650942e9af9dd4f04355f05026a282aab812"
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "saved_configs.json")


def _git(*args: str, data: bytes | None = None) -> bytes:
    return subprocess.run(["git", *args], input=data, capture_output=True, check=True).stdout


def model_files(commit: str) -> list[str]:
    """Paths of the exported model files under results/ at `commit`."""
    names = _git("ls-tree", "-r", "--name-only", commit, "results").decode().splitlines()
    return sorted(n for n in names if "/actors/" in n and os.path.basename(n).startswith("seed_"))


def meta_at(commit: str, path: str) -> dict:
    """The meta entry of one model file as committed (read with numpy_actor's own checks)."""
    arrays = np.load(io.BytesIO(_git("show", f"{commit}:{path}")), allow_pickle=False)
    raw = arrays[numpy_actor.META_KEY]
    return json.loads(raw.tobytes().decode("utf-8"))


def build(commit: str) -> dict:
    configs: list[dict] = []
    index: dict[str, int] = {}
    exports: dict[str, dict] = {}
    for path in model_files(commit):
        folder, name = path.removeprefix("results/").split("/actors/")
        meta = meta_at(commit, path)
        entry = {"fingerprint": meta["fingerprint"], "config": None}
        if "study_config" in meta:
            text = json.dumps(meta["study_config"], sort_keys=True)
            if text not in index:
                index[text] = len(configs)
                configs.append(meta["study_config"])
            entry["config"] = index[text]
        exports.setdefault(folder, {})[name.removesuffix(".npz")] = entry
    return {"commit": commit, "configs": configs, "exports": exports}


def dumps(fixture: dict) -> str:
    """The fixture as JSON with one saved config and one actors folder per line."""

    def line(value) -> str:
        return json.dumps(value, sort_keys=True, separators=(",", ":"))

    configs = ",\n".join(f"  {line(c)}" for c in fixture["configs"])
    exports = ",\n".join(
        f"  {json.dumps(folder)}: {line(files)}"
        for folder, files in sorted(fixture["exports"].items())
    )
    commit = json.dumps(fixture["commit"])
    return f'{{\n "commit": {commit},\n "configs": [\n{configs}\n ],\n "exports": {{\n{exports}\n }}\n}}\n'


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commit", default=COMMIT)
    parser.add_argument("--out", default=OUT)
    args = parser.parse_args(argv)
    fixture = build(args.commit)
    with open(args.out, "w") as handle:
        handle.write(dumps(fixture))
    files = sum(len(v) for v in fixture["exports"].values())
    print(f"{args.out}: {files} model files, {len(fixture['configs'])} distinct configs")


if __name__ == "__main__":
    main()
