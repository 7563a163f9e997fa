"""Figures in the paper's layout, drawn with matplotlib's object API (no pyplot, no global
backend change), so they work headless and inside notebooks alike.

- ``figure_columns``: paper Fig. 2, one column per run (tracking left, maneuver regulation
  right); rows: path (p1, p2), positions, speed norm, roll, pitch, thrust.
- ``figure_payload``: paper Fig. 3 for one run, panels path, thrust, positions, speed,
  roll, pitch in a 3 x 2 grid.

Colours are the paper's: desired red (dashed while held, solid after the release),
actual blue; positions p1 magenta, p2 black, p3 green, dashed desired, solid actual.
The "desired" is the reference the controller used, z_d(tau): z_d(t) for tracking,
z_d(pi(z)) for maneuver regulation.
"""

from __future__ import annotations

import os
from typing import Any, Optional, Sequence

import numpy as np
from matplotlib.figure import Figure

TITLES = {"tracking": "Trajectory tracking", "maneuver-regulation": "Maneuver regulation"}
_POS_COLORS = ("m", "k", "g")


def _title(result: Any) -> str:
    return TITLES.get(result.controller, result.controller)


def _shade(ax, result: Any) -> None:
    for t0, t1, label in result.setup.phases:
        if t1 > t0:
            ax.axvspan(t0, t1, color="0.9" if label == "held" else "0.96", lw=0, zorder=0)
    if result.crashed:
        ax.axvline(result.metrics["crash_time"], color="0.3", lw=0.8, ls=":")


def _held(result: Any, t: np.ndarray) -> np.ndarray:
    held = np.zeros(t.shape, dtype=bool)
    for t0, t1, label in result.setup.phases:
        if label == "held":
            held |= (t >= t0) & (t < t1)
    return held


def _started(result: Any, t: np.ndarray) -> np.ndarray:
    return t >= result.setup.controller_start


def plot_path(ax, result: Any) -> None:
    log = result.log
    t, p, pr = log["t"], log["p"], log["p_ref"]
    ax.plot(result.path[:, 0], result.path[:, 1], color="0.75", lw=0.8, ls=":", label="path")
    held = _held(result, t) & _started(result, t)
    free = ~_held(result, t) & _started(result, t)
    if held.any():
        ax.plot(pr[held, 0], pr[held, 1], "r--", lw=1.2, label="desired (held)")
    ax.plot(np.where(free, pr[:, 0], np.nan), np.where(free, pr[:, 1], np.nan), "r-", lw=1.2,
            label="desired")
    ax.plot(p[:, 0], p[:, 1], "b-", lw=1.0, label="actual")
    ax.plot(p[0, 0], p[0, 1], "bo", ms=3)
    if result.crashed:
        ax.plot(p[-1, 0], p[-1, 1], "kx", ms=7, mew=2, label="crash")
    ax.set_xlabel("$p_1$ [m]")
    ax.set_ylabel("$p_2$ [m]")
    ax.set_aspect("equal", adjustable="datalim")


def plot_positions(ax, result: Any) -> None:
    log = result.log
    t = log["t"]
    for i, c in enumerate(_POS_COLORS):
        ax.plot(t, log["p_ref"][:, i], c + "--", lw=1.0)
        ax.plot(t, log["p"][:, i], c + "-", lw=1.0, label=f"$p_{i + 1}$")
    ax.set_ylabel("position [m]")


def plot_speed(ax, result: Any) -> None:
    log = result.log
    t = log["t"]
    ax.plot(t, np.linalg.norm(log["v_ref"], axis=1), "r-", lw=1.0, label="desired")
    ax.plot(t, np.linalg.norm(log["v"], axis=1), "b-", lw=1.0, label="actual")
    ax.set_ylabel("speed $\\|v\\|$ [m/s]")


def plot_angle(ax, result: Any, index: int) -> None:
    log = result.log
    t = log["t"]
    key = ("roll_cmd", "pitch_cmd")[index]
    name = ("roll $\\varphi$", "pitch $\\theta$")[index]
    ax.plot(t, log[key], "r-", lw=1.0, label="command")
    ax.plot(t, log["rpy"][:, index], "b-", lw=1.0, label="actual")
    ax.set_ylabel(f"{name} [rad]")


def plot_thrust(ax, result: Any) -> None:
    log = result.log
    t = log["t"]
    ax.plot(t, log["thrust_cmd"], "r-", lw=0.8, label="command")
    ax.plot(t, log["thrust"], "b-", lw=1.0, label="actual")
    ax.axhline(result.thrust_limit, color="0.5", lw=0.8, ls="--", label="limit")
    ax.set_ylabel("thrust $f$ [N]")


_ROWS = (
    ("path", plot_path),
    ("positions", plot_positions),
    ("speed", plot_speed),
    ("roll", lambda ax, r: plot_angle(ax, r, 0)),
    ("pitch", lambda ax, r: plot_angle(ax, r, 1)),
    ("thrust", plot_thrust),
)


def _finish_time_axis(ax, result: Any) -> None:
    _shade(ax, result)
    ax.set_xlim(result.log["t"][0], result.setup.duration)
    ax.grid(True, lw=0.3)


def figure_columns(results: Sequence[Any], title: Optional[str] = None) -> Figure:
    """Paper Fig. 2: one column per result, rows path, positions, speed, roll, pitch, thrust."""
    cols = len(results)
    fig = Figure(figsize=(4.4 * cols, 14.0))
    fig.subplots_adjust(left=0.1 if cols > 1 else 0.18, right=0.97, top=0.95, bottom=0.04,
                        hspace=0.35, wspace=0.28)
    axes = np.asarray(fig.subplots(len(_ROWS), cols, squeeze=False))
    for j, res in enumerate(results):
        for i, (name, draw) in enumerate(_ROWS):
            ax = axes[i, j]
            draw(ax, res)
            if name != "path":
                _finish_time_axis(ax, res)
            else:
                ax.grid(True, lw=0.3)
                ax.set_title(_title(res))
            if j == cols - 1 or cols == 1:
                ax.legend(fontsize=6, loc="best")
        axes[-1, j].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig


def figure_payload(result: Any, title: Optional[str] = None) -> Figure:
    """Paper Fig. 3 for one run: path | thrust, positions | speed, roll | pitch."""
    fig = Figure(figsize=(9.0, 9.0))
    fig.subplots_adjust(left=0.09, right=0.97, top=0.93, bottom=0.06, hspace=0.35, wspace=0.28)
    axes = np.asarray(fig.subplots(3, 2))
    layout = ((plot_path, plot_thrust), (plot_positions, plot_speed),
              (lambda ax, r: plot_angle(ax, r, 0), lambda ax, r: plot_angle(ax, r, 1)))
    for i, row in enumerate(layout):
        for j, draw in enumerate(row):
            ax = axes[i, j]
            draw(ax, result)
            if (i, j) == (0, 0):
                ax.grid(True, lw=0.3)
            else:
                _finish_time_axis(ax, result)
                ax.set_xlabel("t [s]")
            ax.legend(fontsize=6, loc="best")
    fig.suptitle(title or f"{result.scenario.name}: {_title(result)}")
    return fig


def save(fig: Figure, path: str, dpi: int = 130) -> str:
    """Write the figure (format from the extension) and return the path."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
