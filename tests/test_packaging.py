"""The package as a user installs it: a wheel built from pyproject.toml, installed into a fresh
venv, run outside the checkout (its default suite is package data, its CLIs are entry points).

No network: the wheel is built with this interpreter's setuptools (requirements.lock pins it)
and installed with --no-deps; the fresh venv finds the dependencies through a .pth file naming
the folders they are installed in here (not the checkout, and not an editable mjxgrasp).
"""

from __future__ import annotations

import csv
import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
# the installed dependencies (and the build backend), found through where their modules live
DEPENDENCIES = (
    "jax",
    "jaxlib",
    "mujoco",
    "numpy",
    "scipy",
    "matplotlib",
    "tqdm",
    "tensorboardX",
    "imageio",
    "setuptools",
)


def _run(args, cwd, env=None, timeout=300) -> subprocess.CompletedProcess:
    done = subprocess.run(
        [str(a) for a in args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        check=False,
        timeout=timeout,
    )
    assert done.returncode == 0, (args, done.stdout[-2000:], done.stderr[-3000:])
    return done


def _dependency_dirs() -> list[str]:
    import importlib

    dirs = []
    for name in DEPENDENCIES:
        module = importlib.import_module(name)
        folder = str(pathlib.Path(module.__file__).resolve().parents[1])
        if folder not in dirs:
            dirs.append(folder)
    return dirs


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with the wheel of this checkout installed: (python, bin folder, work dir)."""
    import setuptools

    major = int(setuptools.__version__.split(".")[0])
    if major < 70:  # pragma: no cover - the lock pins 80.9; older ones need the wheel package
        pytest.fail(
            f"setuptools {setuptools.__version__} cannot build a wheel on its own: install "
            "requirements.lock (setuptools==80.9.0)"
        )
    base = tmp_path_factory.mktemp("packaging")
    src = base / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(ROOT / "mjxgrasp", src / "mjxgrasp", ignore=ignore)
    dist = base / "dist"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    _run([*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-w", dist, src], base)
    (wheel,) = dist.glob("mjxgrasp-*.whl")
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv], base)
    python = venv / "bin" / "python"
    site = _run([python, "-c", "import site; print(site.getsitepackages()[0])"], base)
    pathlib.Path(site.stdout.strip(), "dependencies.pth").write_text(
        "\n".join(_dependency_dirs()) + "\n"
    )
    _run([*pip, "--python", python, "install", "--no-deps", "--no-index", wheel], base)
    work = base / "work"
    work.mkdir()
    return python, venv / "bin", work


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MUJOCO_GL")}
    return {**env, "JAX_PLATFORMS": "cpu"}


def test_the_wheel_holds_the_suite_and_imports_from_the_venv(installed):
    python, _, work = installed
    code = (
        "import mjxgrasp, mjxgrasp.data as d; p = d.default_suite_path(); "
        "print(mjxgrasp.__file__); print(p); print(sum(1 for _ in open(p)))"
    )
    lines = _run([python, "-c", code], work, _env()).stdout.split()
    venv = str(python.parents[1])
    assert lines[0].startswith(venv) and lines[1].startswith(venv), lines
    assert int(lines[2]) == 241  # a header and the 240 cases


def test_console_scripts_answer_help(installed):
    _, bin_dir, work = installed
    for script, word in (("mjxgrasp-eval", "--policy"), ("mjxgrasp-train", "--preset")):
        out = _run([bin_dir / script, "--help"], work, _env()).stdout
        assert word in out, out


def test_the_analyses_ship_with_the_package(installed):
    """mjxgrasp.analysis is in the wheel: its modules import from the venv and run with -m."""
    python, _, work = installed
    names = ("tables", "seed_subsets", "versus_scripted", "episode_ends", "action_ablation")
    code = "; ".join(f"import mjxgrasp.analysis.{n} as m; print(m.__file__)" for n in names)
    files = _run([python, "-c", code], work, _env()).stdout.split()
    venv = str(python.parents[1])
    assert len(files) == len(names) and all(f.startswith(venv) for f in files), files
    out = _run([python, "-m", "mjxgrasp.analysis.seed_subsets", "--help"], work, _env()).stdout
    assert "--sizes" in out, out


def test_scripted_baseline_runs_outside_the_checkout(installed):
    python, _, work = installed
    with open(ROOT / "mjxgrasp" / "data" / "test_suite.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # one case of each object type
    picked = [next(r for r in rows if r["object_type"] == t) for t in ("box", "cylinder", "sphere")]
    cases = work / "three.csv"
    with open(cases, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(picked)
    args = ["--policy", "scripted", "--cases", cases, "--physics", "c", "--out", "out"]
    _run([python, "-m", "mjxgrasp.evaluate", *args, "--no-plots", "--no-progress"], work, _env())
    summary = json.loads((work / "out" / "summary.json").read_text())
    text = json.dumps(summary)
    assert '"scripted"' in text
    with open(work / "out" / "cases.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == 3
