"""Metrics of one simulated flight, defined once for every scenario and both controllers.

Everything here is numpy on a log (the status bits are the bound ``Status`` flags): a
mapping of arrays with the keys of ``SimLog.as_dict()`` (``t``, ``p``, ``v``, ``v_ref``,
``rpy``, ``thrust``, ``status``, ``motor_saturated``, ...). Keys a metric does not need may be missing, so synthetic logs
can be checked without the simulator.

Definitions (``t_eval`` is the release time of a hold, or the start of the maneuver):

``distance_to_path``
    d(t) = min over the desired curve of ||p(t) - p_d(tau)||: the Euclidean distance of
    the position to the geometric path, whatever tau the controller uses. The curve is a
    polyline sampled by arc length (``sample_path``) and the distance to each segment is
    exact, so the only error is the chord's sagitta (spacing^2 / (8 radius), 12 um for
    5 mm on the 0.25 m circle).
``peak_speed``
    max ||v(t)|| over t >= t_eval, up to the crash if there is one.
``max_path_distance``, ``mean_path_distance``
    max and time average of d(t) over t >= t_eval.
``thrust_saturated_time``
    total time (s, whole run) during which the thrust is saturated: the controller's
    thrust command was clipped (Status ``thrust_saturated_high`` or ``_low``) or a motor
    sat at its limit. ``command_saturated_time`` and ``motor_saturated_time`` give the
    two parts; ``tilt_saturated_time`` the time the tilt limit clipped the command.
``crashed``, ``crash_time``, ``crash_reason``
    from the simulator: the vehicle hit the floor or tilted past the crash angle.
``reconverge_time``
    the earliest time t* >= t_eval after which, up to the end of the run, both
    d(t) <= ``distance_tolerance`` (2 cm) and | ||v|| - ||v_ref|| | <= max(
    ``speed_tolerance`` ||v_ref||, ``speed_floor``) (20 %, 0.02 m/s), reported as
    t* - t_eval. v_ref is the reference velocity the controller used (z_d(tau)).
    NaN if the vehicle crashed or the condition does not hold at the end of the run.
``cruise_speed_ratio``
    mean of ||v|| / ||v_ref|| over the samples after t_eval where ||v_ref|| is at least
    90 % of its largest value: below 1 when the vehicle is slowed down.
``final_speed``, ``final_reference_speed``
    mean ||v|| and ||v_ref|| over the last ``final_window`` seconds (NaN if crashed).
``peak_thrust``, ``peak_tilt``
    largest total motor thrust (N) and tilt of the body z axis (rad) after t_eval.
"""

from __future__ import annotations

import csv
import json
import math
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

import numpy as np

from ._core import Status

# The bits of the logged ``status`` column, read from the bound Status flags.
STATUS_THRUST_SATURATED_HIGH = int(Status.thrust_saturated_high)
STATUS_THRUST_SATURATED_LOW = int(Status.thrust_saturated_low)
STATUS_TILT_SATURATED = int(Status.tilt_saturated)

DEFAULT_DISTANCE_TOLERANCE = 0.02  # m
DEFAULT_SPEED_TOLERANCE = 0.2  # relative
DEFAULT_SPEED_FLOOR = 0.02  # m/s


def sample_path(positions: Callable[[np.ndarray], np.ndarray], duration: float,
                spacing: float = 0.005, dense_samples: int = 4000,
                max_samples: int = 20000) -> np.ndarray:
    """Polyline (m, 3) through the curve tau -> p(tau), tau in [0, duration].

    ``positions`` maps an array of taus (N,) to positions (N, 3) (or (N, >=3), e.g. the
    states of ``Trajectory.states``). Vertices are spaced about ``spacing`` metres apart
    along the curve (arc length from a first pass of ``dense_samples`` points), so slow
    parts are not oversampled.
    """
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"duration must be finite and > 0, got {duration}")
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise ValueError(f"spacing must be finite and > 0, got {spacing}")
    taus = np.linspace(0.0, duration, dense_samples)
    dense = np.asarray(positions(taus), dtype=float)[:, :3]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    length = arc[-1]
    if length <= 0.0:  # a hover: one point
        return dense[:1].copy()
    count = int(min(max_samples, max(dense_samples // 10, math.ceil(length / spacing) + 1)))
    tau_at = np.interp(np.linspace(0.0, length, count), arc, taus)
    return np.asarray(positions(tau_at), dtype=float)[:, :3].copy()


def _segment_distance2(q: np.ndarray, a: np.ndarray, ab: np.ndarray) -> np.ndarray:
    """Squared distances from points q (n, 3) to segments a + s ab, s in [0, 1], given per
    point: a, ab of shape (n, k, 3) -> (n, k)."""
    aq = q[:, None, :] - a
    ab2 = np.einsum("nkc,nkc->nk", ab, ab)
    s = np.einsum("nkc,nkc->nk", aq, ab) / np.where(ab2 > 0.0, ab2, 1.0)
    np.clip(s, 0.0, 1.0, out=s)
    diff = aq - s[:, :, None] * ab
    return np.einsum("nkc,nkc->nk", diff, diff)


def distance_to_path(points: np.ndarray, path: np.ndarray, group: int = 16,
                     candidates: int = 4, chunk: int = 4096) -> np.ndarray:
    """Exact distance from each of the points (n, 3) to the polyline path (m, 3).

    The segments are grouped by ``group`` consecutive ones, each group bounded by a
    sphere. Per point, the exact distance to every segment of the ``candidates`` groups
    with the smallest lower bound (|q - centre| - radius) is computed; it is the answer
    when it does not exceed the next group's lower bound, otherwise (rare: a point far
    from a path that comes back near itself) every segment is checked.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    verts = np.asarray(path, dtype=float).reshape(-1, 3)
    if verts.shape[0] == 0:
        raise ValueError("path must have at least one point")
    if verts.shape[0] == 1:
        return np.linalg.norm(pts - verts[0], axis=1)
    a_all = verts[:-1]
    ab_all = verts[1:] - a_all
    m = a_all.shape[0]
    groups = -(-m // group)
    pad = groups * group - m  # repeat the last segment to fill the last group
    a_pad = np.concatenate([a_all, np.repeat(a_all[-1:], pad, axis=0)]).reshape(groups, group, 3)
    ab_pad = np.concatenate([ab_all, np.repeat(ab_all[-1:], pad, axis=0)]).reshape(groups, group, 3)
    ends = np.concatenate([a_pad, a_pad + ab_pad], axis=1)  # every vertex of each group
    centre = ends.mean(axis=1)
    radius = np.max(np.linalg.norm(ends - centre[:, None, :], axis=2), axis=1)
    k = min(candidates, groups)
    out = np.empty(pts.shape[0])
    for i in range(0, pts.shape[0], chunk):
        q = pts[i:i + chunk]
        lower = np.maximum(np.linalg.norm(q[:, None, :] - centre[None], axis=2) - radius, 0.0)
        if k < groups:
            order = np.argpartition(lower, k, axis=1)
            pick, next_lower = order[:, :k], np.take_along_axis(lower, order[:, k:k + 1], axis=1)[:, 0]
        else:
            pick, next_lower = np.broadcast_to(np.arange(groups), (q.shape[0], groups)), np.inf
        a = a_pad[pick].reshape(q.shape[0], k * group, 3)
        ab = ab_pad[pick].reshape(q.shape[0], k * group, 3)
        best = np.sqrt(np.min(_segment_distance2(q, a, ab), axis=1))
        unsure = np.flatnonzero(best > next_lower)
        for j in range(0, unsure.size, 256):
            rows = unsure[j:j + 256]
            qq = q[rows]
            full = _segment_distance2(qq, np.broadcast_to(a_all, (rows.size, m, 3)),
                                      np.broadcast_to(ab_all, (rows.size, m, 3)))
            best[rows] = np.sqrt(np.min(full, axis=1))
        out[i:i + chunk] = best
    return out


def sample_weights(t: np.ndarray) -> np.ndarray:
    """Time each sample stands for: the step to the next one (the last repeats the median)."""
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return t.copy()
    if t.size == 1:
        return np.zeros(1)
    dt = np.diff(t)
    return np.append(dt, np.median(dt))


def reconverge_time(t: np.ndarray, ok: np.ndarray, t_eval: float = 0.0) -> float:
    """Earliest t* >= t_eval with ok true at every sample from t* to the end, minus t_eval.

    NaN when ok is false at the last sample or there is no sample after t_eval.
    """
    t = np.asarray(t, dtype=float)
    ok = np.asarray(ok, dtype=bool)
    after = t >= t_eval
    if not after.any() or not ok[-1]:
        return math.nan
    bad = np.flatnonzero(after & ~ok)
    if bad.size == 0:
        return 0.0
    return float(t[bad[-1] + 1] - t_eval)


def _norms(a: Optional[np.ndarray], n: int) -> np.ndarray:
    if a is None:
        return np.full(n, math.nan)
    return np.linalg.norm(np.asarray(a, dtype=float).reshape(n, 3), axis=1)


def flight_metrics(log: Mapping[str, Any], path: np.ndarray, *, t_eval: float = 0.0,
                   crashed: bool = False, crash_time: float = math.nan,
                   crash_reason: str = "",
                   distance_tolerance: float = DEFAULT_DISTANCE_TOLERANCE,
                   speed_tolerance: float = DEFAULT_SPEED_TOLERANCE,
                   speed_floor: float = DEFAULT_SPEED_FLOOR,
                   final_window: float = 1.0) -> dict:
    """The metrics of the module docstring for one log (a dict of plain Python values)."""
    t = np.asarray(log["t"], dtype=float)
    n = t.size
    if n == 0:
        raise ValueError("the log has no samples")
    p = np.asarray(log["p"], dtype=float).reshape(n, 3)
    speed = _norms(log.get("v"), n)
    ref_speed = _norms(log.get("v_ref"), n)
    weights = sample_weights(t)
    after = t >= t_eval  # may be empty: a crash before the release leaves NaN there

    distance = distance_to_path(p, path)

    status = np.asarray(log.get("status", np.zeros(n)), dtype=np.int64).reshape(n)
    command_sat = (status & (STATUS_THRUST_SATURATED_HIGH | STATUS_THRUST_SATURATED_LOW)) != 0
    tilt_sat = (status & STATUS_TILT_SATURATED) != 0
    motor_sat = np.asarray(log.get("motor_saturated", np.zeros(n)), dtype=bool).reshape(n)

    speed_band = np.maximum(speed_tolerance * ref_speed, speed_floor)
    ok = (distance <= distance_tolerance) & (np.abs(speed - ref_speed) <= speed_band)
    reconverge = math.nan if crashed else reconverge_time(t, ok, t_eval)

    top = float(np.max(ref_speed[after])) if after.any() else math.inf
    cruise = after & (ref_speed >= 0.9 * top) & (ref_speed > 0.0)
    cruise_ratio = float(np.mean(speed[cruise] / ref_speed[cruise])) if cruise.any() else math.nan

    final = t >= t[-1] - final_window
    def peak(values: np.ndarray) -> float:
        return float(np.max(values[after])) if after.any() else math.nan

    thrust = np.asarray(log["thrust"], dtype=float) if "thrust" in log else np.full(n, math.nan)
    if "rpy" in log:
        rpy = np.asarray(log["rpy"], dtype=float).reshape(n, 3)
        tilt = np.arccos(np.clip(np.cos(rpy[:, 0]) * np.cos(rpy[:, 1]), -1.0, 1.0))
    else:
        tilt = np.full(n, math.nan)
    w_after = np.sum(weights[after])

    return {
        "peak_speed": peak(speed),
        "max_path_distance": peak(distance),
        "mean_path_distance": float(np.sum(distance[after] * weights[after]) / w_after)
        if w_after > 0.0 else math.nan,
        "thrust_saturated_time": float(np.sum(weights[command_sat | motor_sat])),
        "command_saturated_time": float(np.sum(weights[command_sat])),
        "motor_saturated_time": float(np.sum(weights[motor_sat])),
        "tilt_saturated_time": float(np.sum(weights[tilt_sat])),
        "crashed": bool(crashed),
        "crash_time": float(crash_time) if crashed else math.nan,
        "crash_reason": str(crash_reason) if crashed else "",
        "reconverge_time": reconverge,
        "cruise_speed_ratio": cruise_ratio,
        "final_speed": math.nan if crashed else float(np.mean(speed[final])),
        "final_reference_speed": math.nan if crashed else float(np.mean(ref_speed[final])),
        "peak_thrust": peak(thrust),
        "peak_tilt": peak(tilt),
        "duration": float(t[-1] - t[0]),
    }


# --- tables ---------------------------------------------------------------------------

# (key, header, format) of the printed table; every row also carries scenario, controller.
TABLE_COLUMNS: Sequence[tuple] = (
    ("scenario", "scenario", "{}"),
    ("controller", "controller", "{}"),
    ("peak_speed", "peak speed [m/s]", "{:.3f}"),
    ("max_path_distance", "max dist. path [m]", "{:.3f}"),
    ("thrust_saturated_time", "thrust sat. [s]", "{:.3f}"),
    ("crashed", "crashed", "{}"),
    ("crash_time", "crash t [s]", "{:.2f}"),
    ("reconverge_time", "reconverge [s]", "{:.2f}"),
    ("cruise_speed_ratio", "speed/ref", "{:.2f}"),
)


def _cell(value: Any, fmt: str) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float) and math.isnan(value):
        return "-"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def format_table(rows: Iterable[Mapping[str, Any]], columns: Sequence[tuple] = TABLE_COLUMNS) -> str:
    """An aligned plain-text table: text left, numbers right; NaN shows as '-'."""
    rows = list(rows)
    header = [h for _, h, _ in columns]
    body = [[_cell(r.get(k, math.nan), f) for k, _, f in columns] for r in rows]
    widths = [max([len(h)] + [len(b[i]) for b in body]) for i, h in enumerate(header)]
    left = [all(not _is_number(r.get(k)) for r in rows) for k, _, _ in columns]

    def line(cells):
        return "  ".join(c.ljust(w) if lf else c.rjust(w) for c, w, lf in zip(cells, widths, left)).rstrip()

    out = [line(header), "  ".join("-" * w for w in widths)]
    out += [line(b) for b in body]
    return "\n".join(out)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


def _plain(value: Any) -> Any:
    """JSON-safe: numpy scalars to Python, NaN and inf to None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        f = float(value)
        return f if math.isfinite(f) else None
    return value


def write_csv(rows: Sequence[Mapping[str, Any]], path) -> None:
    """All keys of the rows as columns (first row's order, then new keys); NaN is empty."""
    keys: list = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for r in rows:
            w.writerow(["" if _plain(r.get(k)) is None else _plain(r.get(k)) for k in keys])


def write_json(data: Any, path) -> None:
    """JSON with NaN written as null (strict JSON)."""
    with open(path, "w", encoding="utf-8") as f:
        json.dump(_plain(data), f, indent=2, allow_nan=False)
        f.write("\n")
