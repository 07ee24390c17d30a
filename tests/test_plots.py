"""Evaluation plots: success statistics by hand, training curves against numpy, PNGs that read back."""

import csv
import math
import os
import pathlib
import shutil

import matplotlib.image as mpimg
import numpy as np
import pytest

from mjxgrasp.evaluate import plots as P
from mjxgrasp.evaluate.stats import mass_bins

LOG_HEADER = (
    "framework,seed,env_steps,env,episode_return,episode_length,sustained_lifting,"
    "sustained_holding,failed,eps_force,eps_torque,delta_cur,delta_task,num_contacts,"
    "contact_force_sum,object_shift,stage,critic_loss,actor_loss"
).split(",")


def _small_table() -> dict[str, np.ndarray]:
    """Framework "zeta" (2 seeds) then "alpha" (3 seeds, later rows), hand-countable successes."""
    rows = [
        # framework, seed, case_letter, object_type, sustained_holding
        ("zeta", 0, "A", "box", 1.0),
        ("zeta", 0, "A", "sphere", 0.0),
        ("zeta", 1, "A", "box", 1.0),
        ("zeta", 1, "A", "box", 1.0),
        ("zeta", 0, "B", "sphere", 0.0),
        ("zeta", 0, "B", "sphere", 0.0),
        ("zeta", 1, "B", "box", 1.0),
        ("zeta", 1, "B", "sphere", 0.0),
        ("alpha", 0, "A", "box", 0.0),
        ("alpha", 1, "A", "box", 1.0),
        ("alpha", 1, "A", "box", 0.0),
        ("alpha", 2, "A", "box", 1.0),
        ("alpha", 2, "B", "cylinder", 1.0),
    ]
    cols = list(zip(*rows, strict=True))
    return {
        "framework": np.array(cols[0]),
        "seed": np.array(cols[1]),
        "case_letter": np.array(cols[2]),
        "object_type": np.array(cols[3]),
        "sustained_holding": np.array(cols[4]),
    }


def test_success_by_group_matches_hand_counts():
    stats = P.success_by_group(_small_table(), "case_letter")
    assert list(stats) == ["zeta", "alpha"]  # first appearance, not sorted
    # zeta A: seed 0 -> 1/2, seed 1 -> 2/2; SE2 = 2 * std(0.5, 1; ddof 1) / sqrt 2 = 0.5.
    assert stats["zeta"]["A"] == pytest.approx((0.75, 0.5))
    # zeta B: seed 0 -> 0/2, seed 1 -> 1/2.
    assert stats["zeta"]["B"] == pytest.approx((0.25, 0.5))
    # alpha A: seeds 0, 0.5, 1 -> mean 0.5, std 0.5, SE2 = 2 * 0.5 / sqrt 3.
    assert stats["alpha"]["A"] == pytest.approx((0.5, 1.0 / math.sqrt(3.0)))
    # alpha B: one seed only -> no spread to estimate: SE NaN, as stats.success_rate says
    mean, se2 = stats["alpha"]["B"]
    assert mean == 1.0 and math.isnan(se2)


def test_success_by_object_type_counts_only_seeds_with_rows():
    stats = P.success_by_group(_small_table(), "object_type")
    assert list(stats["zeta"]) == ["box", "sphere"]
    assert stats["zeta"]["box"] == pytest.approx((1.0, 0.0))  # both seeds all held
    # zeta sphere: seed 0 -> 0/3, seed 1 -> 0/1.
    assert stats["zeta"]["sphere"] == pytest.approx((0.0, 0.0))
    assert set(stats["alpha"]) == {"box", "cylinder"}
    assert stats["alpha"]["cylinder"][0] == 1.0 and math.isnan(stats["alpha"]["cylinder"][1])


def test_success_by_group_rejects_bad_input():
    table = _small_table()
    with pytest.raises(ValueError, match="by='mass'"):
        P.success_by_group(table, "mass")
    short = dict(table, seed=table["seed"][:-1])
    with pytest.raises(ValueError, match="one length"):
        P.success_by_group(short, "case_letter")
    no_success = {k: v for k, v in table.items() if k != "sustained_holding"}
    with pytest.raises(ValueError, match="sustained_holding"):
        P.success_by_group(no_success, "case_letter")


def test_mass_bins_are_equal_width_and_close_at_the_top():
    index, edges = mass_bins(np.array([0.1, 0.159, 0.161, 0.25, 0.4]), 5)
    np.testing.assert_allclose(edges, [0.1, 0.16, 0.22, 0.28, 0.34, 0.4])
    assert index.tolist() == [0, 0, 1, 2, 4]
    same, _ = mass_bins(np.full(3, 0.2), 4)
    assert same.tolist() == [0, 0, 0]


def _write_log(path, framework: str, seed: int, values: np.ndarray) -> None:
    """One training-log CSV; ``values`` (episodes, 7) fills CURVE_NAMES, the rest is filler."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(LOG_HEADER)
        for i, row in enumerate(values):
            record = {c: 0 for c in LOG_HEADER}
            record.update(framework=framework, seed=seed, env_steps=25 * (i + 1), stage=3)
            record.update(
                {name: repr(float(v)) for name, v in zip(P.CURVE_NAMES, row, strict=True)}
            )
            writer.writerow([record[c] for c in LOG_HEADER])


def _reference_average(x: np.ndarray, window: int) -> np.ndarray:
    return np.array([x[max(0, i - window + 1) : i + 1].mean() for i in range(len(x))])


def test_training_curves_match_direct_moving_average(tmp_path):
    rng = np.random.default_rng(0)
    logs = {
        ("b-frame", 0): rng.normal(size=(50, 7)),
        ("b-frame", 1): rng.normal(size=(40, 7)),
        ("b-frame", 2): rng.normal(size=(45, 7)),
        ("a-frame", 3): rng.normal(size=(12, 7)),
    }
    for (fw, seed), values in logs.items():
        _write_log(tmp_path / "logs" / fw / f"seed_{seed:03d}.csv", fw, seed, values)
    (tmp_path / "logs" / "c-missing").mkdir()  # a framework without logs is skipped
    window = 7
    curves = P.training_curves(tmp_path, window=window)
    assert list(curves) == ["a-frame", "b-frame"]
    b = curves["b-frame"]
    np.testing.assert_array_equal(b["episode"], np.arange(1, 41))  # shortest seed: 40 episodes
    for j, name in enumerate(P.CURVE_NAMES):
        smooth = np.stack(
            [_reference_average(logs[("b-frame", s)][:, j], window)[:40] for s in (0, 1, 2)]
        )
        np.testing.assert_allclose(b[f"{name}_mean"], smooth.mean(axis=0), rtol=1e-12, atol=1e-12)
        se2 = 2.0 * smooth.std(axis=0, ddof=1) / np.sqrt(3.0)
        np.testing.assert_allclose(b[f"{name}_se2"], se2, rtol=1e-10, atol=1e-12)
    a = curves["a-frame"]  # one seed: the mean is its own average, the SE unknown (NaN)
    np.testing.assert_allclose(
        a["episode_return_mean"], _reference_average(logs[("a-frame", 3)][:, 1], window)
    )
    assert np.isnan(a["episode_return_se2"]).all()
    # Default window 30 on 12 episodes: a running mean from the first episode.
    wide = P.training_curves(tmp_path)["a-frame"]["eps_force_mean"]
    x = logs[("a-frame", 3)][:, 2]
    np.testing.assert_allclose(wide, np.cumsum(x) / np.arange(1, 13))


def test_training_curves_errors_name_the_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match=str(tmp_path / "logs")):
        P.training_curves(tmp_path)
    (tmp_path / "logs" / "epsdelta-full").mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match="no seed_"):
        P.training_curves(tmp_path)
    with pytest.raises(ValueError, match="window"):
        P.training_curves(tmp_path, window=0)


def _cases_table(rng: np.random.Generator, kinds=P.OBJECT_TYPES) -> dict[str, np.ndarray]:
    """Two frameworks x 3 seeds x (kinds x 8 cases x 5 objects), success falling with the error."""
    rows = []
    for fw, skill in (("epsdelta-full", 0.9), ("binary-full", 0.5)):
        for seed in range(3):
            for kind in kinds:
                for k, letter in enumerate("ABCDEFGH"):
                    for _ in range(5):
                        rows.append((fw, seed, kind, letter, k, skill - 0.05 * k))
    fw, seed, kind, letter, k, p = (np.array(c) for c in zip(*rows, strict=True))
    n = len(fw)
    return {
        "framework": fw,
        "seed": seed,
        "case_index": np.arange(n) % 240,
        "object_type": kind,
        "trans_l2_error": 0.01 * k,
        "rot_l2_error": np.radians(2.0 * k),
        "case_letter": letter,
        "mass": rng.uniform(0.1, 0.4, n),
        "sustained_holding": (rng.uniform(size=n) < p).astype(np.float64),
        "sustained_lifting": np.ones(n),
        "eps_force": rng.uniform(size=n),
        "eps_torque": rng.uniform(size=n),
        "delta_cur": rng.uniform(size=n),
        "num_contacts": rng.integers(0, 7, n),
        "contact_force_sum": rng.uniform(0, 40, n),
        "episode_return": rng.normal(size=n),
    }


def _assert_png(path, height: int, width: int) -> None:
    image = mpimg.imread(path)
    assert image.shape[:2] == (height, width)
    assert image[..., :3].std() > 0.05  # something was drawn, not a blank canvas


def _seed_mean(table, rows) -> float:
    """Mean over seeds of each seed's success over `rows` (computed here, not by plots)."""
    seeds = np.unique(table["seed"][rows])
    return float(
        np.mean([table["sustained_holding"][rows & (table["seed"] == s)].mean() for s in seeds])
    )


def _errorbar_lines(ax) -> dict:
    """Label -> data line of each error-bar series of `ax`, in drawing order."""
    from matplotlib.container import ErrorbarContainer

    return {c.get_label(): c.lines[0] for c in ax.containers if isinstance(c, ErrorbarContainer)}


def test_figures_plot_the_tables_success_rates(tmp_path):
    """The bars and lines drawn are the table's per-seed success means (%), per framework."""
    import matplotlib.pyplot as plt

    table = _cases_table(np.random.default_rng(1))
    fws = ["epsdelta-full", "binary-full"]
    fig = P.success_by_object_figure(table)
    from matplotlib.container import BarContainer

    bars = [c for c in fig.axes[0].containers if isinstance(c, BarContainer)]
    assert len(bars) == 2
    for fw, container in zip(fws, bars, strict=True):
        heights = [patch.get_height() for patch in container.patches]
        want = [_seed_mean(table, (table["framework"] == fw) & (table["object_type"] == k))
                for k in P.OBJECT_TYPES] + [_seed_mean(table, table["framework"] == fw)]  # fmt: skip
        np.testing.assert_allclose(heights, 100 * np.array(want), rtol=1e-12)
    plt.close(fig)
    fig = P.success_vs_error_figure(table)
    assert len(fig.axes) == 4  # all objects, then box, cylinder, sphere
    for ax, kind in zip(fig.axes, (None, *P.OBJECT_TYPES), strict=True):
        lines = _errorbar_lines(ax)
        assert list(lines) == fws
        for fw, line in lines.items():
            in_kind = np.ones(len(table["framework"]), bool) if kind is None else (
                table["object_type"] == kind)  # fmt: skip
            want = [_seed_mean(table, (table["framework"] == fw) & in_kind
                               & (table["case_letter"] == letter)) for letter in "ABCDEFGH"]  # fmt: skip
            np.testing.assert_allclose(line.get_ydata(), 100 * np.array(want), rtol=1e-12)
    plt.close(fig)
    index, _ = mass_bins(table["mass"], 4)
    fig = P.success_vs_mass_figure(table, bins=4)
    for ax, kind in zip(fig.axes, P.OBJECT_TYPES, strict=True):
        line = _errorbar_lines(ax)["binary-full"]
        rows = (table["framework"] == "binary-full") & (table["object_type"] == kind)
        want = [_seed_mean(table, rows & (index == b)) for b in range(4)]
        np.testing.assert_allclose(line.get_ydata(), 100 * np.array(want), rtol=1e-12)
    plt.close(fig)
    # the PNG is that figure: it reads back at the figure's size, not blank
    got = P.plot_success_by_object(table, tmp_path / "new" / "folder" / "object.png")
    assert got == str(tmp_path / "new" / "folder" / "object.png")
    _assert_png(got, 600, 1200)
    # the palette PNG holds matplotlib's own RGBA rendering of the figure to within its palette,
    # in well under half its bytes
    full = tmp_path / "full.png"
    P.success_vs_error_figure(table).savefig(full, dpi=P.DPI)
    palette = P.plot_success_vs_error(table, tmp_path / "palette.png")
    want, have = mpimg.imread(full)[..., :3], mpimg.imread(palette)[..., :3]
    assert want.shape == have.shape
    assert np.abs(want - have).mean() < 2e-3 and np.quantile(np.abs(want - have), 0.999) < 0.05
    assert os.path.getsize(palette) < 0.5 * os.path.getsize(full)
    # an RGBA file already written re-encodes in place to the same palette file
    shutil.copy(full, tmp_path / "again.png")
    assert P.write_palette_png(tmp_path / "again.png", tmp_path / "again.png") == str(
        tmp_path / "again.png"
    )
    assert (tmp_path / "again.png").read_bytes() == pathlib.Path(palette).read_bytes()


def test_training_curve_figure_draws_the_smoothed_logs(tmp_path):
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(3)
    logs = {("epsdelta-full", 0): rng.uniform(size=(35, 7)),
            ("epsdelta-full", 1): rng.uniform(size=(31, 7))}  # fmt: skip
    for (fw, seed), values in logs.items():
        _write_log(tmp_path / "run" / "logs" / fw / f"seed_{seed:03d}.csv", fw, seed, values)
    fig = P.training_curves_figure(tmp_path / "run", window=5)
    for j, name in enumerate(P.CURVE_NAMES):
        ax = fig.axes[j]
        (line,) = [line for line in ax.lines if line.get_label() == "epsdelta-full"]
        smooth = np.stack([_reference_average(logs[("epsdelta-full", s)][:, j], 5)[:31]
                           for s in (0, 1)])  # fmt: skip
        scale = 100.0 if name == "sustained_holding" else 1.0
        np.testing.assert_allclose(line.get_xdata(), np.arange(1, 32))
        np.testing.assert_allclose(line.get_ydata(), scale * smooth.mean(0), rtol=1e-10)
    plt.close(fig)
    _assert_png(P.plot_training_curves(tmp_path / "run", tmp_path / "t.png", window=5), 960, 2160)


def test_plots_handle_a_missing_object_type_and_reject_bad_arguments(tmp_path):
    table = _cases_table(np.random.default_rng(2), kinds=("box", "cylinder"))
    _assert_png(P.plot_success_vs_error(table, tmp_path / "e.png"), 1080, 1440)
    _assert_png(P.plot_success_vs_mass(table, tmp_path / "m.png"), 540, 1800)
    with pytest.raises(ValueError, match="png"):
        P.plot_success_by_object(table, tmp_path / "o.pdf")
    with pytest.raises(ValueError, match="bins"):
        P.plot_success_vs_mass(table, tmp_path / "m.png", bins=0)
    renamed = dict(table, object_type=np.where(table["object_type"] == "box", "cuboid", "cylinder"))
    with pytest.raises(ValueError, match="cuboid"):
        P.plot_success_by_object(renamed, tmp_path / "o.png")


def test_success_error_bars_stay_within_0_and_100_percent():
    """2-SE bands once went below 0 % and above 100 %."""
    from mjxgrasp.evaluate.plots import rate_error_bars

    bars = rate_error_bars(np.array([0.05, 0.5, 0.97]), np.array([0.2, 0.1, 0.2]))
    np.testing.assert_allclose(bars, [[0.05, 0.1, 0.2], [0.2, 0.1, 0.03]])
    mean = np.array([0.05, 0.5, 0.97])
    assert (mean - bars[0] >= 0).all() and (mean + bars[1] <= 1).all()
