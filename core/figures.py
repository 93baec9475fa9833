"""Figures of a run: top-down trajectory maps and metric-vs-T_exp curves (matplotlib, Agg).

The runner's workers draw a trajectory map for the first episodes of each method (the agent's
occupancy map — unknown, free, occupied — with the path coloured by time); ``explore report``
draws one curve per metric with mean +- std bands over seeds and the radar chart of skills. Every PNG is written atomically.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from core.results import SummaryRow, atomic_write_bytes
from core.skills import SkillTable

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# The occupancy grid's cell values (core.occupancy: UNKNOWN=0, FREE=1, OCCUPIED=2) as colours.
_MAP_COLOURS = np.array([[255, 255, 255], [204, 224, 242], [64, 64, 77]], np.uint8)


def _new_figure(*, size: tuple[float, float]) -> Figure:
    # The object-oriented API with an explicit Agg canvas: no pyplot global state, safe in
    # worker processes and without a display.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, dpi=100)
    FigureCanvasAgg(figure)
    return figure


def _save(*, figure: Figure, path: Path) -> None:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", bbox_inches="tight")
    atomic_write_bytes(path=path, data=buffer.getvalue())
    # Figure, axes and canvas reference each other: without this the image arrays would live
    # until the next full garbage collection (workers draw several figures per run).
    figure.clear()


def save_trajectory_figure(
    *,
    path: Path,
    grid: np.ndarray,
    extent: tuple[float, float, float, float],
    estimated_xy: np.ndarray,
    true_xy: np.ndarray | None = None,
    title: str = "",
) -> None:
    """Draw the occupancy ``grid`` (rows grow with y) over world ``extent`` (xmin, xmax, ymin,
    ymax) and the estimated path coloured by time; the true path is drawn thin and dashed when
    it is given and differs (odometry noise)."""
    grid = np.asarray(grid)
    est = np.asarray(estimated_xy, dtype=np.float64).reshape(-1, 2)
    xmin, xmax, ymin, ymax = extent
    cy = (ymax - ymin) / grid.shape[0]
    cx = (xmax - xmin) / grid.shape[1]
    known = np.argwhere(grid > 0)
    margin = 0.5  # metres around the explored part and the path
    if len(known):
        # Draw only the explored part of the map (plus the margin; unknown is the white
        # background anyway): a whole 80 m map would be a 15 MB image for a 5 m flat.
        pad = int(np.ceil(margin / min(cx, cy))) + 1
        lo = np.maximum(known.min(axis=0) - pad, 0)
        hi = np.minimum(known.max(axis=0) + 1 + pad, grid.shape)
        grid = grid[lo[0] : hi[0], lo[1] : hi[1]]
        extent = (xmin + lo[1] * cx, xmin + hi[1] * cx, ymin + lo[0] * cy, ymin + hi[0] * cy)
    rgb = _MAP_COLOURS[np.clip(grid, 0, 2).astype(np.intp)]
    figure = _new_figure(size=(5.0, 5.0))
    ax = figure.add_subplot(1, 1, 1)
    ax.imshow(rgb, origin="lower", extent=extent, interpolation="nearest")
    if len(est) > 1:
        from matplotlib.collections import LineCollection

        segments = np.stack([est[:-1], est[1:]], axis=1)
        lines = LineCollection(segments, cmap="viridis", linewidths=2.0)  # type: ignore[arg-type]
        lines.set_array(np.arange(len(segments), dtype=np.float64))
        ax.add_collection(lines)
        figure.colorbar(lines, ax=ax, fraction=0.046, pad=0.04, label="step")
    if len(est):
        ax.plot(est[0, 0], est[0, 1], marker="o", color="tab:green", markersize=7, label="start")
        ax.plot(est[-1, 0], est[-1, 1], marker="s", color="tab:red", markersize=6, label="end")
    if true_xy is not None:
        true = np.asarray(true_xy, dtype=np.float64).reshape(-1, 2)
        if true.shape == est.shape and not np.allclose(true, est, atol=1e-6):
            ax.plot(true[:, 0], true[:, 1], "k--", linewidth=0.8, label="true path")
    # Zoom to the explored part of the map and the path, plus the margin.
    if len(known):
        xs = np.concatenate([est[:, 0], [extent[0] + margin, extent[1] - margin]])
        ys = np.concatenate([est[:, 1], [extent[2] + margin, extent[3] - margin]])
        ax.set_xlim(xs.min() - margin, xs.max() + margin)
        ax.set_ylim(ys.min() - margin, ys.max() + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    _save(figure=figure, path=path)


def save_metric_curves(
    *, path: Path, summary: Sequence[SummaryRow], metric: str, method_order: Sequence[str] | None = None
) -> None:
    """One metric versus the exploration budget T_exp: a line per method, a band of +- std."""
    rows = [r for r in summary if r.metric == metric]
    methods = list(dict.fromkeys(r.method for r in rows))
    if method_order:
        methods = [m for m in method_order if m in methods] + [m for m in methods if m not in method_order]
    figure = _new_figure(size=(5.5, 3.8))
    ax = figure.add_subplot(1, 1, 1)
    for method in methods:
        mine = sorted((r for r in rows if r.method == method), key=lambda r: r.step)
        steps = np.array([r.step for r in mine], dtype=np.float64)
        mean = np.array([r.mean for r in mine])
        std = np.array([r.std for r in mine])
        (line,) = ax.plot(steps, mean, marker="o", markersize=3, label=method)
        ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.2, linewidth=0)
    ax.set_xlabel("exploration steps T_exp")
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    _save(figure=figure, path=path)


def save_radar_chart(*, path: Path, table: SkillTable, methods: Sequence[str] | None = None) -> None:
    """The paper's radar of skills: one polygon per method over the table's skills; 0 is
    random-actions and 1 the best oracle (core.skills). Needs at least one skill."""
    skills = table.skills
    if not skills:
        raise ValueError("save_radar_chart: the skill table has no skill to draw")
    methods = [m for m in (methods or list(table.scores)) if table.scores.get(m)]
    angles = np.linspace(0.0, 2.0 * np.pi, len(skills), endpoint=False)
    closed = np.concatenate([angles, angles[:1]])
    figure = _new_figure(size=(5.2, 4.6))
    ax = figure.add_subplot(1, 1, 1, projection="polar")
    values = [v for m in methods for v in table.scores[m].values()]
    top = max(1.0, max(values, default=1.0)) * 1.05
    low = min(0.0, min(values, default=0.0))
    for method in methods:
        score = np.array([table.scores[method].get(s, np.nan) for s in skills], dtype=np.float64)
        ring = np.concatenate([score, score[:1]])
        (line,) = ax.plot(closed, ring, marker="o", markersize=3, label=method)
        ax.fill(closed, np.nan_to_num(ring, nan=low), color=line.get_color(), alpha=0.12)
    ax.plot(np.linspace(0, 2 * np.pi, 100), np.ones(100), color="0.4", linestyle="--", linewidth=0.8)
    ax.set_xticks(angles)
    ax.set_xticklabels(skills, fontsize=8)
    ax.set_ylim(low, top)
    ax.tick_params(axis="y", labelsize=7)
    ax.set_title("skills: (method - random) / (oracle - random); dashed = oracle", fontsize=8)
    ax.legend(loc="upper right", bbox_to_anchor=(1.35, 1.12), fontsize=7)
    _save(figure=figure, path=path)
