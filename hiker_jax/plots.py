"""The figures: the paper's Fig. 4 (training curves), Fig. 5 (t-SNE of hidden states) and
Fig. 6 (long-horizon heat maps), and the notebooks' figures of the lab and of DyKAN.

Every function here draws what it is given and returns the matplotlib Figure (save it with
`save_figure`); reading logs, checkpoints and rollouts is `hiker_jax.analysis`'s job. The
CLIs use the same functions: train.py's `reward_curves.png` (`plot_reward_curves`, through
hiker_jax.logging) and evaluate.py's `--png` (`plot_heatmap`, through
hiker_jax.evaluation), so a notebook and a CLI draw the same figure.

matplotlib is imported inside the functions and switched to the Agg backend only where no
backend was chosen yet (a notebook keeps its inline backend).
"""
from __future__ import annotations

import csv
import io
import math
import os
import sys
from typing import Mapping, Optional, Sequence

import numpy as np

# The paper's names of the seven manipulations (ROMAN's facts file).
MANIPULATIONS = {1: "Pull", 2: "Pick & Drop", 3: "Rotate Open", 4: "Pick & Place",
                 5: "Pick & Insert", 6: "Push", 7: "Button"}
FIG_DPI = 100  # saved figures (docs/figures): small PNGs


def _pyplot():
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str, dpi: int = FIG_DPI, colors: Optional[int] = 256) -> str:
    """Write `fig` to `path` as PNG (folders made as needed) and return the path.

    colors: quantise to a palette of that many colours (PIL's fast octree, no dithering):
    about a quarter of the bytes for rendered frames and a third for line plots, so the
    figures shipped in the repository stay small; None writes matplotlib's RGBA PNG."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    if colors is None:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
        return path
    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight", facecolor="white")
    buffer.seek(0)
    image = Image.open(buffer).convert("RGB")
    image.quantize(colors, method=Image.Quantize.FASTOCTREE).save(path, optimize=True)
    return path


def show(fig, path: str, dpi: int = FIG_DPI, colors: Optional[int] = 256) -> str:
    """save_figure, close the figure and, inside IPython, display the written file by
    reference (a Markdown image, relative to the notebook's folder): a notebook shows the
    same PNG it ships, and the shipped .ipynb does not carry a second copy of it (the
    project's tree is kept under 5 MB)."""
    save_figure(fig, path, dpi=dpi, colors=colors)
    _pyplot().close(fig)
    try:
        from IPython import get_ipython
        from IPython.display import Markdown, display
    except ImportError:
        return path
    if get_ipython() is not None:
        rel = os.path.relpath(os.path.abspath(path), os.getcwd()).replace(os.sep, "/")
        display(Markdown(f"![{os.path.basename(path)}]({rel})"))
    return path


def manipulation_label(key: str) -> str:
    """A log column's manipulation part ("5_pick_insert") as its paper name ("5 Pick & Insert");
    "mean" stays "average"."""
    head, _, _ = key.partition("_")
    if head.isdigit() and int(head) in MANIPULATIONS:
        return f"{head} {MANIPULATIONS[int(head)]}"
    return "average" if key == "mean" else key


# ------------------------------------------------------------------------------ run logs
def metrics_rows(csv_path: str) -> list[dict]:
    """A run's metrics.csv rows as dicts; where only CSV_PATH.gz exists (a run kept under
    results/ compressed), that file."""
    import gzip

    if not os.path.exists(csv_path) and os.path.exists(csv_path + ".gz"):
        with gzip.open(csv_path + ".gz", "rt", newline="") as f:
            return list(csv.DictReader(f))
    with open(csv_path, newline="") as f:
        return list(csv.DictReader(f))


def has_metrics(run_dir: str) -> bool:
    """Whether a run directory has its metrics.csv (or metrics.csv.gz)."""
    return any(os.path.isfile(os.path.join(run_dir, f)) for f in ("metrics.csv", "metrics.csv.gz"))


def read_metrics(csv_path: str) -> dict[str, np.ndarray]:
    """A run's metrics.csv (or its .gz, metrics_rows) as {column: float array}; empty cells
    (nothing measured in the interval) are NaN, columns that are not numbers are left out."""
    rows = metrics_rows(csv_path)
    columns = {}
    for key in (rows[0] if rows else {}):
        try:
            columns[key] = np.array([float(r[key]) if r.get(key) not in ("", None) else np.nan for r in rows])
        except ValueError:
            continue
    return columns


def metric_prefix(columns: Mapping[str, np.ndarray], metric: str = "reward") -> str:
    """The column prefix of `metric` ("reward" or "success"): the windowed columns
    (hiker_jax.rl.loop.EpisodeWindow) where the run has them, else the per-interval ones."""
    return f"{metric}_window/" if any(k.startswith(f"{metric}_window/") for k in columns) else f"{metric}/"


def curve_keys(columns: Mapping[str, np.ndarray], prefix: str) -> list[str]:
    """The manipulations logged under `prefix`, "mean" first, then in log order."""
    keys = [k[len(prefix):] for k in columns if k.startswith(prefix)]
    return sorted(keys, key=lambda k: (k != "mean", keys.index(k)))


def series(columns: Mapping[str, np.ndarray], key: str) -> tuple[np.ndarray, np.ndarray]:
    """(env_steps, values) of one column, finite points only."""
    x, y = np.asarray(columns["env_steps"], float), np.asarray(columns.get(key, []), float)
    if y.shape != x.shape:
        return x[:0], y[:0]
    keep = np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def seed_band(curves: Sequence[tuple[np.ndarray, np.ndarray]]):
    """Mean and min-max band of several seeds' (x, y) curves.

    One curve: returned as it is (lo = hi = y). Several: interpolated onto the x of the
    densest curve, restricted to the steps every seed reached. Returns (x, mean, lo, hi),
    empty arrays when no curve has points."""
    curves = [(np.asarray(x, float), np.asarray(y, float)) for x, y in curves if len(x)]
    if not curves:
        empty = np.zeros(0)
        return empty, empty, empty, empty
    if len(curves) == 1:
        x, y = curves[0]
        return x, y, y, y
    start, stop = max(x[0] for x, _ in curves), min(x[-1] for x, _ in curves)
    x = max(curves, key=lambda c: len(c[0]))[0]
    x = x[(x >= start) & (x <= stop)]
    ys = np.stack([np.interp(x, cx, cy) for cx, cy in curves])
    return x, ys.mean(0), ys.min(0), ys.max(0)


def plot_reward_curves(csv_path: str, png_path: str) -> None:
    """One run's curves (train.py writes them as RUN/reward_curves.png): mean episode
    extrinsic return (left) and success rate (right) per manipulation and overall against
    env steps, from the windowed columns where the run has them."""
    plt = _pyplot()
    columns = read_metrics(csv_path)
    if not columns or "env_steps" not in columns or len(columns["env_steps"]) == 0:
        return
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    windowed = metric_prefix(columns, "reward").endswith("_window/")
    for ax, metric in zip(axes, ("reward", "success")):
        prefix = metric_prefix(columns, metric)
        for key in [k for k in columns if k.startswith(prefix)]:
            x, y = series(columns, key)
            if len(x):
                ax.plot(x, y, label=key.split("/", 1)[1])
    span = " (window: one episode cap)" if windowed else ""
    axes[0].set(xlabel="environment steps", ylabel="episode extrinsic return", title="reward" + span)
    axes[1].set(xlabel="environment steps", ylabel="success rate", title="success" + span, ylim=(-0.02, 1.02))
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_lines():
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png_path, dpi=120)
    plt.close(fig)


def plot_staged_runs(panels: Mapping[str, Sequence[tuple[str, str]]], metrics: Sequence[str] = ("reward", "success")):
    """Runs trained in stages (a fine-tune started from an earlier run's export, whose env
    step counter starts again at 0) as one curve per manipulation against the summed env
    steps: panels {title: [(stage label, metrics.csv path), ...]}, one column per skill
    model, one row per metric, a dotted line where a stage starts. Windowed columns where
    a run has them."""
    plt = _pyplot()
    ylabels = {"reward": "episode extrinsic return", "success": "training success rate"}
    fig, axes = plt.subplots(len(metrics), len(panels), figsize=(5.2 * len(panels), 3.0 * len(metrics)),
                             squeeze=False, sharex="col")
    for col, (title, stages) in enumerate(panels.items()):
        logs = [(label, read_metrics(path)) for label, path in stages]
        # each stage starts where the one before logged its last env step (every row alike)
        ends = np.cumsum([np.nanmax(c["env_steps"]) if len(c.get("env_steps", [])) else 0.0 for _, c in logs])
        offsets = np.concatenate([[0.0], ends[:-1]])
        for row, metric in enumerate(metrics):
            ax, colours = axes[row, col], {}
            for number, ((label, columns), offset) in enumerate(zip(logs, offsets)):
                prefix = metric_prefix(columns, metric)
                if number:
                    ax.axvline(offset, color="0.5", ls=":", lw=1)
                    ax.text(offset, 0.98, f" {label}", fontsize=7, va="top", transform=ax.get_xaxis_transform())
                elif len(logs) > 1:
                    ax.text(0.01, 0.98, label, fontsize=7, va="top", transform=ax.transAxes)
                for key in curve_keys(columns, prefix):
                    x, y = series(columns, prefix + key)
                    if not len(x):
                        continue
                    line, = ax.plot(x + offset, y, lw=2.0 if key == "mean" else 1.0, color=colours.get(key),
                                    label=None if key in colours else manipulation_label(key))
                    colours[key] = line.get_color()
            ax.set(ylabel=ylabels.get(metric, metric), title=title if row == 0 else None)
            if metric == "success":
                ax.set_ylim(-0.02, 1.08)
            ax.xaxis.set_major_formatter(_millions)
            ax.grid(alpha=0.3)
            if row == len(metrics) - 1:
                ax.set_xlabel("environment steps (summed over the stages)")
                ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def plot_training_curves(groups: Mapping[str, Mapping[str, Sequence[Mapping[str, np.ndarray]]]],
                         metric: str = "reward", ylabel: Optional[str] = None,
                         only: Optional[Sequence[str]] = None):
    """Fig. 4: one row per skill model, its average then each manipulation; every method a
    line (mean over seeds) with a min-max band over seeds where there are several.

    groups: {row label: {method label: [one seed's columns (read_metrics), ...]}}. The
    manipulations of a row are the columns its logs have. Colours follow the methods'
    order of first appearance, the same in every panel. only: the manipulation keys to
    draw (e.g. ["mean"]), default all."""
    plt = _pyplot()
    rows = list(groups)
    methods = list(dict.fromkeys(m for r in rows for m in groups[r]))
    colours = {m: f"C{i % 10}" for i, m in enumerate(methods)}
    styles = {m: ("-", "--", ":")[(i // 10) % 3] for i, m in enumerate(methods)}  # > 10 methods: dashed
    # One legend entry per method; its seed count per row where rows differ ("seeds: 2, 3").
    labels = {}
    for m in methods:
        counts = [len(groups[r][m]) for r in rows if m in groups[r]]
        labels[m] = (f"{m} ({counts[0]} seed{'s' if counts[0] > 1 else ''})" if len(set(counts)) == 1
                     else f"{m} (seeds: {', '.join(map(str, counts))})")
    keys = {}
    for r in rows:
        found = [curve_keys(c, metric_prefix(c, metric)) for seeds in groups[r].values() for c in seeds]
        keys[r] = [k for k in dict.fromkeys(k for ks in found for k in ks) if only is None or k in only]
    ncols = max([len(k) for k in keys.values()] + [1])
    fig, axes = plt.subplots(len(rows), ncols, figsize=(3.1 * ncols, 2.6 * len(rows) + 0.6),
                             squeeze=False, sharex="row")
    for i, r in enumerate(rows):
        for j in range(ncols):
            ax = axes[i, j]
            if j >= len(keys[r]):
                ax.axis("off")
                continue
            key = keys[r][j]
            for m, seeds in groups[r].items():
                x, mid, lo, hi = seed_band([series(c, metric_prefix(c, metric) + key) for c in seeds])
                if not len(x):
                    continue
                n = len(seeds)
                ax.plot(x, mid, color=colours[m], ls=styles[m], lw=1.3, label=labels[m])
                if n > 1:
                    ax.fill_between(x, lo, hi, color=colours[m], alpha=0.12, lw=0)
            ax.set_title(f"{r}: {manipulation_label(key)}" if j == 0 else manipulation_label(key), fontsize=9)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            # millions on every row alike (matplotlib writes 0.6 M as 100000 ... 600000, which crowd)
            ax.xaxis.set_major_formatter(_millions)
            ax.set_xlabel("environment steps (M)", fontsize=8)
            if j == 0:
                ax.set_ylabel(ylabel or metric, fontsize=8)
    handles = {}
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    if handles:
        fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=min(4, len(handles)),
                   fontsize=8, frameon=False)
    legend_rows = -(-len(handles) // 4)
    fig.tight_layout(rect=(0, min(0.5, (0.2 + 0.2 * legend_rows) / fig.get_figheight()), 1, 1))
    return fig


def _millions(value, _position) -> str:
    """Tick label of an env-step axis in millions: 600000 -> "0.6"."""
    return f"{value / 1e6:g}"


def plot_skill_success(results: Mapping[str, Mapping[str, Mapping[int, float]]]):
    """Deterministic success per manipulation (bars) at each noise level, one panel per
    skill, four panels a row. results: {skill label: {noise label: {manipulation: success
    in [0, 1]}}}."""
    plt = _pyplot()
    skills = list(results)
    cols = min(4, len(skills))
    rows = -(-len(skills) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.0 * rows), squeeze=False, sharey=True)
    for ax in axes.flat[len(skills):]:
        ax.set_visible(False)
    for ax, s in zip(axes.flat, skills):
        noises = list(results[s])
        manips = sorted({m for n in noises for m in results[s][n]})
        width = 0.8 / max(1, len(noises))
        for i, n in enumerate(noises):
            xs = np.arange(len(manips)) + (i - (len(noises) - 1) / 2) * width
            ax.bar(xs, [100 * results[s][n].get(m, np.nan) for m in manips], width, label=n, color=f"C{i}")
        ax.set_xticks(range(len(manips)), [f"{m} {MANIPULATIONS.get(m, '')}" for m in manips], rotation=20,
                      fontsize=8)
        ax.set(title=s, ylim=(0, 100))
        ax.grid(alpha=0.3, axis="y")
    for row in axes:
        row[0].set_ylabel("success (%)")
    axes[0, cols - 1].legend(fontsize=8, title="noise", title_fontsize=8)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------ Fig. 6
def _field(cell, name):
    return cell[name] if isinstance(cell, Mapping) else getattr(cell, name)


def _success_rate(cell) -> float:
    if isinstance(cell, Mapping) and "success_rate" in cell:
        return float(cell["success_rate"])
    if not isinstance(cell, Mapping):
        return float(cell.success_rate)
    return 100.0 * cell["successes"] / cell["episodes"]


def heatmap_table(cells: Sequence, method: str):
    """(noises, cases, table): a method's success (%) with rows noise level and columns
    case; NaN where a cell is missing. cells: hiker_jax.evaluation.CellResult or their
    JSON dicts (evaluate.py --json)."""
    mine = [c for c in cells if _field(c, "method") == method]
    noises = sorted({float(_field(c, "noise_cm")) for c in mine})
    cases = sorted({int(_field(c, "case")) for c in mine})
    table = np.full((len(noises), len(cases)), np.nan)
    for c in mine:
        table[noises.index(float(_field(c, "noise_cm"))), cases.index(int(_field(c, "case")))] = _success_rate(c)
    return noises, cases, table


def plot_heatmap(cells: Sequence, path: Optional[str] = None, labels: Optional[Mapping[str, str]] = None,
                 dpi: int = 150):
    """Fig. 6: one panel per method (in the cells' order), cases on x, noise on y,
    annotated success %. Writes `path` when given (and closes the figure), else returns it.
    labels: method -> panel title (default hiker_jax.evaluation.METHOD_LABELS)."""
    plt = _pyplot()
    if labels is None:
        from hiker_jax.evaluation import METHOD_LABELS as labels
    methods = list(dict.fromkeys(_field(c, "method") for c in cells))
    rows = max(len(heatmap_table(cells, m)[0]) for m in methods) if methods else 1
    # height follows the noise rows (4 levels: the paper's 3.4 in; one level: a strip, not a tall band)
    fig, axes = plt.subplots(1, len(methods), figsize=(1.0 + 5.0 * len(methods), 1.4 + 0.5 * rows), squeeze=False,
                             gridspec_kw={"wspace": 0.35})
    image = None
    for ax, m in zip(axes[0], methods):
        noises, cases, table = heatmap_table(cells, m)
        image = ax.imshow(table, vmin=0, vmax=100, cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(cases)), [f"Case {c}" for c in cases], rotation=45, ha="right")
        ax.set_yticks(range(len(noises)), [f"{n} cm" for n in noises])
        ax.set_title(labels.get(m, m))
        for i in range(len(noises)):
            for j in range(len(cases)):
                v = table[i, j]
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.1f}", ha="center", va="center", fontsize=8,
                            color="black" if v > 60 else "white")
    if image is not None:
        fig.colorbar(image, ax=axes[0].tolist(), label="success (%)")
    if path is not None:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
        plt.close(fig)
        return None
    return fig


# ------------------------------------------------------------------------------ Fig. 5
def plot_tsne(panels: Mapping[tuple[str, str], Optional[tuple[np.ndarray, np.ndarray]]],
              names: Optional[Mapping[int, str]] = None, missing: str = "not available"):
    """Fig. 5: t-SNE maps in a grid, rows and columns from the keys (row, column) in
    order; each value (xy (N, 2), label (N,) ints) is scattered coloured by label, None
    draws an empty panel saying `missing`. names: label -> legend text (default: the
    manipulations)."""
    plt = _pyplot()
    names = MANIPULATIONS if names is None else names
    rows = list(dict.fromkeys(r for r, _ in panels))
    cols = list(dict.fromkeys(c for _, c in panels))
    fig, axes = plt.subplots(len(rows), len(cols), figsize=(3.3 * len(cols), 3.1 * len(rows)), squeeze=False)
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            ax = axes[i, j]
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{r}: {c}", fontsize=9)
            value = panels.get((r, c))
            if value is None:
                ax.text(0.5, 0.5, missing, ha="center", va="center", fontsize=8, wrap=True,
                        transform=ax.transAxes, color="0.4")
                continue
            xy, label = value
            for k in sorted(set(np.asarray(label).tolist())):
                sel = np.asarray(label) == k
                ax.scatter(xy[sel, 0], xy[sel, 1], s=2, alpha=0.5, color=f"C{(int(k) - 1) % 10}",
                           label=f"{k} {names.get(int(k), '')}", rasterized=True)
            ax.legend(fontsize=7, markerscale=4, loc="best", frameon=False)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------ the lab
def plot_frames(frames: Sequence[np.ndarray], titles: Sequence[str], cols: int = 4, width: float = 2.6):
    """Images in a grid of `cols` columns, each with its title."""
    plt = _pyplot()
    rows = max(1, math.ceil(len(frames) / cols))
    h, w = np.asarray(frames[0]).shape[:2] if len(frames) else (3, 4)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, width * h / w * rows + 0.35 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, frame, title in zip(axes.flat, frames, titles):
        ax.imshow(frame)
        ax.set_title(title, fontsize=8)
    fig.tight_layout()
    return fig


def plot_state(obs: np.ndarray, layout: Mapping[str, slice], title: str = "state S"):
    """One state vector S as bars, its parts (layout: name -> slice) labelled."""
    plt = _pyplot()
    obs = np.asarray(obs)
    fig, ax = plt.subplots(figsize=(11, 2.8))
    for i, (name, sl) in enumerate(layout.items()):
        idx = np.arange(obs.shape[-1])[sl]
        ax.bar(idx, obs[sl], color=f"C{i % 10}", width=0.8)
        ax.text(idx.mean(), 1.02, name, rotation=60, ha="left", va="bottom", fontsize=7,
                transform=ax.get_xaxis_transform())
    ax.axhline(0, color="k", lw=0.5)
    ax.set(xlabel="index in S", xlim=(-1, obs.shape[-1]))
    ax.set_title(title, fontsize=9, pad=70)
    fig.tight_layout()
    return fig


def plot_position_noise(offsets: Mapping[float, np.ndarray], target: str):
    """What observation noise does: per noise level (cm), the error (cm) of the position of
    `target` recovered from S, x against y and its per-axis histogram, with the clip
    bound +-n. offsets: {noise_cm: (M, 3) recovered minus true position, cm}."""
    plt = _pyplot()
    levels = sorted(offsets)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for i, n in reversed(list(enumerate(levels))):  # the widest first, under the others
        d = np.asarray(offsets[n])
        axes[0].scatter(d[:, 0], d[:, 1], s=3, alpha=0.4, color=f"C{i}", label=f"{n} cm")
        if n > 0:
            axes[0].add_patch(plt.Rectangle((-n, -n), 2 * n, 2 * n, fill=False, ec=f"C{i}", lw=0.8, ls="--"))
        bound = max(max(levels), 1e-3)
        axes[1].hist(d.reshape(-1), bins=np.linspace(-bound, bound, 41), histtype="step", color=f"C{i}",
                     label=f"{n} cm", density=True)
    axes[0].set(xlabel="x error (cm)", ylabel="y error (cm)", title=f"{target} as S sees it", aspect="equal")
    axes[1].set(xlabel="error per axis (cm)", ylabel="density", title="clipped Gaussian, sigma = n / 3")
    for ax in axes:
        ax.legend(fontsize=8, markerscale=3)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_rollout_trace(t: np.ndarray, traces: Mapping[str, np.ndarray], xlabel: str = "decision"):
    """Several time series of one episode, one panel each: traces {label: (T,) or (T, k)}."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(traces), figsize=(3.6 * len(traces), 2.8), squeeze=False)
    for ax, (label, y) in zip(axes[0], traces.items()):
        ax.plot(t, y)
        ax.set(xlabel=xlabel, title=label)
        ax.title.set_fontsize(9)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------ DyKAN
def plot_basis(x: np.ndarray, basis: np.ndarray, title: str):
    """B-spline basis functions (x (X,), basis (X, J)) and their sum."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 2.6))
    ax.plot(x, basis, lw=1)
    ax.plot(x, np.asarray(basis).sum(-1), "k--", lw=1, label="sum")
    ax.set(xlabel="x", title=title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_edge_functions(y: np.ndarray, spline: np.ndarray, base: np.ndarray, titles: Sequence[str],
                        reach: Optional[np.ndarray] = None, cols: int = 4):
    """Edge functions of a DyKAN layer: for edge k, its spline part spline[k] and residual
    base part base[k] over the grid's input range y (X,), reach[k] = (lo, hi) the input
    range DyT lets the edge see (shaded)."""
    plt = _pyplot()
    rows = max(1, math.ceil(len(titles) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.9 * cols, 2.1 * rows), squeeze=False, sharex=True)
    for ax in axes.flat:
        ax.axis("off")
    for k, (ax, title) in enumerate(zip(axes.flat, titles)):
        ax.axis("on")
        if reach is not None:
            ax.axvspan(*reach[k], color="0.9", lw=0)
        ax.plot(y, spline[k] + base[k], "k", lw=1.3, label="edge")
        ax.plot(y, spline[k], "C0", lw=0.9, label="spline")
        ax.plot(y, base[k], "C1", lw=0.9, ls="--", label="base")
        ax.set_title(title, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=6)
    fig.tight_layout()
    return fig


def plot_dyt_bounds(layers: Sequence[Mapping]):
    """DyT bounds against the grid: per layer, each channel's output range
    [-|gamma| + beta, |gamma| + beta] (bars), the layer's bounds (Algorithm 1: min and
    max over channels, dotted) and its active grid window (dashed). layers: dicts with
    name, lower (C,), upper (C,), grid_lower, grid_upper."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(layers), figsize=(3.0 * len(layers), 2.8), squeeze=False, sharey=True)
    for ax, layer in zip(axes[0], layers):
        lo, hi = np.asarray(layer["lower"]), np.asarray(layer["upper"])
        ax.vlines(np.arange(len(lo)), lo, hi, color="C0", lw=2)
        ax.axhline(lo.min(), color="C0", ls=":", lw=1)
        ax.axhline(hi.max(), color="C0", ls=":", lw=1)
        ax.axhspan(float(layer["grid_lower"]), float(layer["grid_upper"]), color="C1", alpha=0.12, lw=0)
        for v in (layer["grid_lower"], layer["grid_upper"]):
            ax.axhline(float(v), color="C1", ls="--", lw=1)
        ax.set(title=layer["name"], xlabel="input channel")
        ax.title.set_fontsize(9)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("DyT output (blue) / grid (orange)")
    fig.tight_layout()
    return fig


def plot_growth(x: np.ndarray, before: np.ndarray, after: np.ndarray, inside: tuple[float, float],
                old_range: tuple[float, float], new_range: tuple[float, float]):
    """A layer before and after its grid grew from old_range to new_range: outputs over
    the layer input x (left), |after - before| (right); `inside` (x0, x1) shades the
    inputs whose DyT output lies inside the old grid range (where nothing may move)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 2.8))
    axes[0].plot(x, before, label="before growth")
    axes[0].plot(x, after, "--", label="after growth")
    axes[0].set(xlabel="layer input", ylabel="layer output", title="the same function where it was defined")
    axes[1].plot(x, np.abs(np.asarray(after) - np.asarray(before)))
    axes[1].set(xlabel="layer input", ylabel="|after - before|", title="difference")
    for ax in axes:
        ax.axvspan(*inside, color="C2", alpha=0.12, lw=0, label="DyT output inside the old grid")
        ax.grid(alpha=0.3)
        ax.title.set_fontsize(9)
    axes[0].legend(fontsize=7)
    axes[1].set_yscale("symlog", linthresh=1e-6)
    fig.suptitle(f"grid range [{old_range[0]:.2f}, {old_range[1]:.2f}] -> [{new_range[0]:.2f}, {new_range[1]:.2f}]",
                 fontsize=9)
    fig.tight_layout()
    return fig


def plot_low_rank(y: np.ndarray, components: np.ndarray, a_tensor: np.ndarray, singular: np.ndarray):
    """The low-rank factors of a DyKAN layer, C[q, p, :] = sum_r A[q, p, r] B[r, :]: the
    r spline components b_r(y) = sum_j B[r, j] B_j(y) (left), A[:, :, r] per component
    (middle panels, q x p), and the singular values of C reshaped (q p, J) (right)."""
    plt = _pyplot()
    r = a_tensor.shape[-1]
    fig, axes = plt.subplots(1, r + 2, figsize=(2.6 * (r + 2), 2.9),
                             gridspec_kw={"width_ratios": [1.6] + [1] * r + [1.2]})
    for k in range(r):
        axes[0].plot(y, components[k], color=f"C{k}", label=f"b_{k}")
    axes[0].set(xlabel="y (DyT output)", title="components b_r(y)")
    axes[0].legend(fontsize=7)
    vmax = float(np.abs(a_tensor).max()) or 1.0
    for k in range(r):
        im = axes[1 + k].imshow(a_tensor[:, :, k], cmap="RdBu_r", vmin=-vmax, vmax=vmax, aspect="auto")
        axes[1 + k].set(title=f"A[:, :, {k}]", xlabel="output p")
        axes[1 + k].title.set_color(f"C{k}")
    axes[1].set_ylabel("input q")
    fig.colorbar(im, ax=axes[r], fraction=0.08)
    axes[-1].semilogy(np.arange(1, len(singular) + 1), np.maximum(singular, 1e-12), "o-", ms=3)
    axes[-1].axvline(r + 0.5, color="k", ls=":", lw=1)
    axes[-1].set(xlabel="index", title="singular values of C")
    for ax in axes:
        ax.title.set_fontsize(9)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    return fig
