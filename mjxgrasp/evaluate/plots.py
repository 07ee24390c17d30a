"""Evaluation plots of the thesis (figures 4.11 and 4.12) from a cases table and training logs.

Success is ``sustained_holding``. Every error bar and band is +/- 2 standard errors over seeds
(models): per seed the mean over its rows, then mean and 2 * std(ddof=1) / sqrt(n_seeds) across
seeds, as in the thesis. Figures have fixed sizes (no tight bounding box), so a PNG's pixel size is
its figure size in inches times ``DPI``. Each `*_figure` function returns its matplotlib Figure (to
restyle or embed; close it when done); each `plot_*` function writes that figure as a PNG.
"""

from __future__ import annotations

import csv
import gzip
import io
import os
import pathlib
from collections.abc import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from mjxgrasp.constants import OBJECT_TYPES  # noqa: E402
from mjxgrasp.evaluate.stats import frameworks_in, mass_bins, mean_se2  # noqa: E402
from mjxgrasp.train.frameworks import FRAMEWORKS  # noqa: E402

DPI = 120
CURVE_NAMES = (
    "sustained_holding",
    "episode_return",
    "eps_force",
    "eps_torque",
    "delta_cur",
    "num_contacts",
    "contact_force_sum",
)
_CURVE_LABELS = {
    "sustained_holding": ("Hold success", "success (%)"),
    "episode_return": ("Episode reward", "return"),
    "eps_force": ("eps_f (end of episode)", "eps_f"),
    "eps_torque": ("eps_tau (end of episode)", "eps_tau"),
    "delta_cur": ("delta_cur (end of episode)", "delta_cur"),
    "num_contacts": ("Contacts (end of episode)", "number of contacts"),
    "contact_force_sum": ("Summed contact force", "force (N)"),
}
_SUCCESS_COLUMNS = ("framework", "seed", "sustained_holding")

Table = Mapping[str, np.ndarray]


def _check_table(table: Table, needed: tuple[str, ...]) -> int:
    """Validates a cases table (mapping of equal-length 1-D columns); returns its row count."""
    if not isinstance(table, Mapping):
        raise TypeError(f"table must be a dict of column name -> array, got {type(table).__name__}")
    missing = [c for c in needed if c not in table]
    if missing:
        raise ValueError(f"table lacks columns {missing}; it has {sorted(table)}")
    lengths = {c: np.shape(table[c]) for c in table}
    bad = {c: s for c, s in lengths.items() if len(s) != 1}
    if bad:
        raise ValueError(f"table columns must be 1-D arrays, got shapes {bad}")
    sizes = {s[0] for s in lengths.values()}
    if len(sizes) != 1:
        raise ValueError(f"table columns must share one length, got {dict(lengths)}")
    n = sizes.pop()
    if n == 0:
        raise ValueError("table has no rows")
    return n


def success_by_group(table: Table, by: str) -> dict[str, dict[str, tuple[float, float]]]:
    """Success rate per framework and value of column ``by``: (mean over seeds, 2 SE over seeds).

    A seed's rate in a group is the mean of ``sustained_holding`` over that seed's rows in the
    group; seeds with no rows in a group do not count there. Frameworks keep first-appearance
    order; group values are sorted by their native order and keyed by ``str(value)``.
    """
    if not isinstance(table, Mapping):
        raise TypeError(f"table must be a dict of column name -> array, got {type(table).__name__}")
    if not isinstance(by, str):
        raise TypeError(f"by must be a column name (str), got {type(by).__name__}")
    if by not in table:
        raise ValueError(f"by={by!r} is not a column of the table; valid: {sorted(table)}")
    _check_table(table, _SUCCESS_COLUMNS + (by,))
    framework = np.asarray(table["framework"]).astype(str)
    seed = np.asarray(table["seed"])
    group = np.asarray(table[by])
    success = np.asarray(table["sustained_holding"], dtype=np.float64)
    if not np.all(np.isfinite(success)):
        raise ValueError("sustained_holding must be finite (0/1)")
    result: dict[str, dict[str, tuple[float, float]]] = {}
    for fw in frameworks_in({"framework": framework}):
        in_fw = framework == fw
        per_group: dict[str, tuple[float, float]] = {}
        for value in np.unique(group[in_fw]):
            rows = in_fw & (group == value)
            rates = np.array([success[rows & (seed == s)].mean() for s in np.unique(seed[rows])])
            mean, se2 = mean_se2(rates)
            per_group[str(value)] = (float(mean), float(se2))
        result[fw] = per_group
    return result


def _subset(table: Table, mask: np.ndarray) -> dict[str, np.ndarray]:
    return {c: np.asarray(v)[mask] for c, v in table.items()}


def _object_types(table: Table) -> np.ndarray:
    kinds = np.asarray(table["object_type"]).astype(str)
    unknown = sorted(set(kinds.tolist()) - set(OBJECT_TYPES))
    if unknown:
        raise ValueError(f"object_type values {unknown} unknown; valid: {list(OBJECT_TYPES)}")
    return kinds


def _png_path(path: str | os.PathLike) -> pathlib.Path:
    out = pathlib.Path(path)
    if out.suffix.lower() != ".png":
        raise ValueError(f"path must name a .png file, got {str(path)!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    return out


def _save(fig: plt.Figure, out: pathlib.Path) -> str:
    """Write the figure as a 256-colour palette PNG: about a third of the bytes of matplotlib's
    RGBA file for the same pixels to within the palette (a plot has few colours; the figures are
    opaque), so that a study's figures stay small in its committed record."""
    buffer = io.BytesIO()
    try:
        fig.savefig(buffer, dpi=DPI, format="png")
    finally:
        plt.close(fig)
    buffer.seek(0)
    return write_palette_png(buffer, out)


def write_palette_png(source, out) -> str:
    """Re-encode an opaque PNG (a path or a file object) as `_save` writes figures: a
    256-colour palette PNG at `out` (which may be the source's own path)."""
    with Image.open(source) as image:
        palette = image.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    palette.save(out, format="PNG", optimize=True)
    return str(out)


# one colour per name in every figure: the study's frameworks in their order, then the baselines
_PALETTE_ORDER = (*FRAMEWORKS, "scripted", "random")


def _colors(frameworks: list[str]) -> dict[str, tuple]:
    cmap = plt.get_cmap("tab10")
    others = [fw for fw in frameworks if fw not in _PALETTE_ORDER]
    index = {fw: i for i, fw in enumerate((*_PALETTE_ORDER, *others))}
    return {fw: cmap(index[fw] % 10) for fw in frameworks}


def _offsets(n: int, spread: float) -> np.ndarray:
    """Small x offsets so the error bars of n lines do not hide each other."""
    return (np.arange(n) - (n - 1) / 2.0) * (spread / max(n, 1))


def rate_error_bars(mean: np.ndarray, se2: np.ndarray) -> np.ndarray:
    """(2, n) lower / upper error-bar lengths of success rates in [0, 1]: mean -+ 2 SE, clipped
    to the possible range (a band below 0 % or above 100 % shows no possible rate)."""
    mean, se2 = np.asarray(mean, float), np.asarray(se2, float)
    return np.stack([np.minimum(se2, mean), np.minimum(se2, 1.0 - mean)])


def _no_data(ax: plt.Axes) -> None:
    ax.text(0.5, 0.5, "no cases", ha="center", va="center", transform=ax.transAxes)


def _framework_lines(ax, stats, frameworks, keys, x, offsets, colors) -> None:
    """One success line (%) with 2-SE bars per framework over the group `keys` at positions x."""
    for fw, dx in zip(frameworks, offsets, strict=True):
        got = stats.get(fw, {})
        mean = np.array([got.get(k, (np.nan, np.nan))[0] for k in keys])
        se2 = np.array([got.get(k, (np.nan, np.nan))[1] for k in keys])
        ax.errorbar(
            x + dx,
            100 * mean,
            yerr=100 * rate_error_bars(mean, se2),
            marker="o",
            capsize=3,
            label=fw,
            color=colors[fw],
        )
    ax.legend(fontsize=8, loc="lower left")


def success_vs_error_figure(table: Table) -> plt.Figure:
    """Success (%) against wrist-error case A..H, for all objects and per type (fig. 4.12, 3-6)."""
    needed = _SUCCESS_COLUMNS + ("object_type", "case_letter")
    _check_table(table, needed)
    kinds = _object_types(table)
    letters = sorted(set(np.asarray(table["case_letter"]).astype(str).tolist()))
    tick_labels = list(letters)
    if "trans_l2_error" in table and "rot_l2_error" in table:
        column = np.asarray(table["case_letter"]).astype(str)
        trans = np.asarray(table["trans_l2_error"], dtype=np.float64)
        rot = np.asarray(table["rot_l2_error"], dtype=np.float64)
        tick_labels = [
            f"{k}\n{100 * np.median(trans[column == k]):.0f} cm\n"
            f"{np.degrees(np.median(rot[column == k])):.0f} deg"
            for k in letters
        ]
    frameworks = frameworks_in(table)
    colors = _colors(frameworks)
    offsets = _offsets(len(frameworks), 0.3)
    x = np.arange(len(letters), dtype=np.float64)
    fig, axes = plt.subplots(2, 2, figsize=(12.0, 9.0), sharey=True)
    panels = [("All objects", np.ones(kinds.shape, bool))] + [
        (kind.capitalize(), kinds == kind) for kind in OBJECT_TYPES
    ]
    for ax, (title, mask) in zip(axes.ravel(), panels, strict=True):
        if mask.any():
            stats = success_by_group(_subset(table, mask), "case_letter")
            _framework_lines(ax, stats, frameworks, letters, x, offsets, colors)
        else:
            _no_data(ax)
        ax.set_xticks(x, tick_labels, fontsize=8)
        ax.set_ylim(-5, 105)
        ax.set_title(f"{title}: success vs wrist error")
        ax.set_xlabel("wrist error case")
        ax.set_ylabel("hold success (%)")
        ax.grid(alpha=0.3)
    fig.suptitle("Test success against wrist error (+/- 2 SE over seeds)")
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.1, top=0.92, hspace=0.45, wspace=0.12)
    return fig


def plot_success_vs_error(table: Table, path: str | os.PathLike) -> str:
    """Write success_vs_error_figure(table) as a PNG at `path` (folders made); returns the path."""
    out = _png_path(path)
    return _save(success_vs_error_figure(table), out)


def success_by_object_figure(table: Table) -> plt.Figure:
    """Grouped bars: success (%) per object type and over all objects, per framework (fig. 4.12, 1-2)."""
    _check_table(table, _SUCCESS_COLUMNS + ("object_type",))
    _object_types(table)
    per_type = success_by_group(table, "object_type")
    everything = dict(table)
    everything["_all"] = np.full(len(np.asarray(table["framework"])), "all")
    overall = success_by_group(everything, "_all")
    frameworks = list(per_type)
    colors = _colors(frameworks)
    groups = list(OBJECT_TYPES) + ["all"]
    width = 0.8 / len(frameworks)
    x = np.arange(len(groups), dtype=np.float64)
    fig, ax = plt.subplots(figsize=(10.0, 5.0))
    for i, fw in enumerate(frameworks):
        got = dict(per_type[fw])
        got["all"] = overall[fw]["all"]
        mean = np.array([got.get(g, (np.nan, np.nan))[0] for g in groups])
        se2 = np.array([got.get(g, (np.nan, np.nan))[1] for g in groups])
        ax.bar(
            x + (i - (len(frameworks) - 1) / 2) * width,
            100 * mean,
            width,
            yerr=100 * rate_error_bars(mean, se2),
            capsize=3,
            label=fw,
            color=colors[fw],
        )
    ax.set_xticks(x, groups)
    ax.set_ylim(0, 105)
    ax.set_xlabel("object type")
    ax.set_ylabel("hold success (%)")
    ax.set_title("Test success per object type (+/- 2 SE over seeds)")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12, top=0.9)
    return fig


def plot_success_by_object(table: Table, path: str | os.PathLike) -> str:
    """Write success_by_object_figure(table) as a PNG at `path` (folders made); returns the path."""
    out = _png_path(path)
    return _save(success_by_object_figure(table), out)


def success_vs_mass_figure(table: Table, bins: int = 5) -> plt.Figure:
    """Success (%) against object-mass bin per object type, one line per framework (fig. 4.12, 7-9).

    Bins have equal width over the whole table's mass range, shared by all panels.
    """
    if isinstance(bins, bool) or not isinstance(bins, int | np.integer) or bins < 1:
        raise ValueError(f"bins must be a positive integer, got {bins!r}")
    _check_table(table, _SUCCESS_COLUMNS + ("object_type", "mass"))
    kinds = _object_types(table)
    index, edges = mass_bins(table["mass"], int(bins))
    centres = 0.5 * (edges[:-1] + edges[1:])
    binned = dict(table)
    binned["_mass_bin"] = index
    frameworks = frameworks_in(table)
    colors = _colors(frameworks)
    span = float(edges[-1] - edges[0]) or 1.0
    offsets = _offsets(len(frameworks), 0.3 * span / bins)
    fig, axes = plt.subplots(1, 3, figsize=(15.0, 4.5), sharey=True)
    for ax, kind in zip(axes, OBJECT_TYPES, strict=True):
        mask = kinds == kind
        if mask.any():
            stats = success_by_group(_subset(binned, mask), "_mass_bin")
            keys = [str(b) for b in range(bins)]
            _framework_lines(ax, stats, frameworks, keys, centres, offsets, colors)
        else:
            _no_data(ax)
        ax.set_xticks(
            centres, [f"{a:.2f}-{b:.2f}" for a, b in zip(edges[:-1], edges[1:], strict=True)]
        )
        ax.tick_params(axis="x", labelsize=7)
        ax.set_ylim(-5, 105)
        ax.set_title(f"{kind.capitalize()}: success vs mass")
        ax.set_xlabel("object mass bin (kg)")
        ax.set_ylabel("hold success (%)")
        ax.grid(alpha=0.3)
    fig.suptitle("Test success against object mass (+/- 2 SE over seeds)")
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.14, top=0.85, wspace=0.1)
    return fig


def plot_success_vs_mass(table: Table, path: str | os.PathLike, bins: int = 5) -> str:
    """Write success_vs_mass_figure(table, bins) as a PNG at `path` (folders made); returns the path."""
    out = _png_path(path)
    return _save(success_vs_mass_figure(table, bins), out)


def _read_log(path: pathlib.Path) -> dict[str, np.ndarray]:
    """The curve columns of one training-log CSV (or gzipped CSV, as a study trained in parts
    keeps them: mjxgrasp.train.parts) as float arrays (one entry per episode)."""
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"training log {path} is empty (no header)")
        missing = [c for c in CURVE_NAMES if c not in header]
        if missing:
            raise ValueError(f"training log {path} lacks columns {missing}")
        cols = [header.index(c) for c in CURVE_NAMES]
        rows = []
        for line_no, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                rows.append([float(row[i]) for i in cols])
            except (ValueError, IndexError) as err:
                raise ValueError(f"training log {path} line {line_no}: {err}") from err
    data = np.asarray(rows, dtype=np.float64).reshape(-1, len(CURVE_NAMES))
    return {name: data[:, j] for j, name in enumerate(CURVE_NAMES)}


def trailing_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average: entry i is the mean of x[max(0, i - window + 1) : i + 1]."""
    x = np.asarray(x, dtype=np.float64)
    csum = np.concatenate([[0.0], np.cumsum(x)])
    end = np.arange(1, len(x) + 1)
    start = np.maximum(0, end - window)
    return (csum[end] - csum[start]) / (end - start)


def training_curves(
    run_dir: str | os.PathLike, window: int = 30
) -> dict[str, dict[str, np.ndarray]]:
    """Smoothed training curves per framework from ``run_dir/logs/<framework>/seed_*.csv`` (or
    ``seed_*.csv.gz``).

    Per seed: a trailing moving average over ``window`` episodes (fewer for the first ones); the
    seeds are truncated to the shortest seed's episode count, then averaged. Returns framework ->
    {"episode": 1..n, f"{name}_mean", f"{name}_se2"} for name in CURVE_NAMES. Frameworks are in
    sorted folder order; seed files without episodes and folders without any are skipped.
    """
    if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 1:
        raise ValueError(f"window must be a positive integer, got {window!r}")
    logs = pathlib.Path(run_dir) / "logs"
    if not logs.is_dir():
        raise FileNotFoundError(f"no training-log folder {logs} (expected RUN/logs/<framework>/)")
    files = {
        d.name: sorted([*d.glob("seed_*.csv"), *d.glob("seed_*.csv.gz")])
        for d in sorted(logs.iterdir())
        if d.is_dir()
    }
    if not any(files.values()):
        raise FileNotFoundError(f"no seed_*.csv(.gz) training logs under {logs}/<framework>/")
    for fw, paths in files.items():
        names = [p.name.removesuffix(".gz") for p in paths]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(
                f"{logs / fw} holds {twice} both plain and gzipped: keep one of each seed's log"
            )
    curves: dict[str, dict[str, np.ndarray]] = {}
    for fw, paths in files.items():
        seeds = [log for log in map(_read_log, paths) if len(log[CURVE_NAMES[0]]) > 0]
        if not seeds:
            continue
        n = min(len(log[CURVE_NAMES[0]]) for log in seeds)
        entry = {"episode": np.arange(1, n + 1)}
        for name in CURVE_NAMES:
            smooth = np.stack([trailing_mean(log[name], window)[:n] for log in seeds])
            entry[f"{name}_mean"], entry[f"{name}_se2"] = mean_se2(smooth)
        curves[fw] = entry
    if not curves:
        raise FileNotFoundError(f"the training logs under {logs} hold no episodes")
    return curves


def training_curves_figure(run_dir: str | os.PathLike, window: int = 30) -> plt.Figure:
    """Seven panels of training curves against episodes, mean and shaded 2 SE (fig. 4.11)."""
    curves = training_curves(run_dir, window)
    colors = _colors(list(curves))
    fig, axes = plt.subplots(2, 4, figsize=(18.0, 8.0))
    for ax, name in zip(axes.ravel(), CURVE_NAMES, strict=False):
        title, ylabel = _CURVE_LABELS[name]
        scale = 100.0 if name == "sustained_holding" else 1.0
        for fw, entry in curves.items():
            mean, se2 = scale * entry[f"{name}_mean"], scale * entry[f"{name}_se2"]
            low, high = mean - se2, mean + se2
            if name == "sustained_holding":  # a rate: the band stays within 0-100 %
                low, high = np.clip(low, 0.0, 100.0), np.clip(high, 0.0, 100.0)
            ax.plot(entry["episode"], mean, color=colors[fw], label=fw)
            ax.fill_between(entry["episode"], low, high, color=colors[fw], alpha=0.25)
        ax.set_title(title)
        ax.set_xlabel("training episode")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    legend_ax = axes.ravel()[-1]
    legend_ax.axis("off")
    legend_ax.text(
        0.05,
        0.5,
        f"moving average over {window} episodes\nshaded: +/- 2 SE over seeds\n"
        f"seeds truncated to the shortest",
        transform=legend_ax.transAxes,
        va="center",
    )
    fig.suptitle("Training curves")
    fig.subplots_adjust(left=0.05, right=0.98, bottom=0.08, top=0.9, hspace=0.35, wspace=0.3)
    return fig


def plot_training_curves(
    run_dir: str | os.PathLike, path: str | os.PathLike, window: int = 30
) -> str:
    """Write training_curves_figure(run_dir, window) as a PNG at `path`; returns the path."""
    out = _png_path(path)
    return _save(training_curves_figure(run_dir, window), out)
