#!/usr/bin/env python3
"""Tracking, the paper's maneuver regulation and the default disturbance rejection side by
side on drag, wind, payload and hold (README), or the candidates of
docs/disturbance-rejection.md (--candidates). Default gains, rotor drag on, nothing tuned
per scenario; markdown on stdout.

    PYTHONPATH=<build>/pkg python tools/disturbance_table.py [--candidates]
"""
from __future__ import annotations

import argparse
import math

import numpy as np

import manreg_core as mc
from manreg_core import metrics, scenarios

R = mc.DisturbanceRejection
SETTLE = 11.0  # s: the circle's metrics after 10 s of flight (1 s hover first)


def distances(res) -> np.ndarray:
    return metrics.distance_to_path(res.log["p"].reshape(-1, 3), res.path)


def rms(res, t0: float) -> float:
    d = distances(res)
    return float(np.sqrt(np.mean(d[res.log["t"] >= t0] ** 2)))


def tau_rate(res, t0: float) -> float:
    """Slope of tau against the clock after t0 (least squares)."""
    t, tau = res.log["t"], res.log["tau"]
    keep = t >= t0
    return float(np.polyfit(t[keep], tau[keep], 1)[0])


def back_within(res, tolerance: float = 0.02) -> float:
    """s after the release until the vehicle stays within `tolerance` of the path (NaN: never)."""
    return metrics.reconverge_time(res.log["t"], distances(res) <= tolerance, res.setup.t_eval)


def saturated_after(res) -> float:
    """s of thrust saturation (command or motor) after t_eval."""
    after = res.log["t"] >= res.setup.t_eval
    status = res.log["status"].astype(np.int64)
    sat = ((status & (metrics.STATUS_THRUST_SATURATED_HIGH | metrics.STATUS_THRUST_SATURATED_LOW)) != 0) \
        | res.log["motor_saturated"].astype(bool)
    return float(np.sum(metrics.sample_weights(res.log["t"])[after & sat]))


def measure(controller: str, rejection) -> dict:
    o = {"controller_options": {"disturbance_rejection": rejection}}
    out = {}
    r = scenarios.run_scenario("circle", controller, laps=3, **o)
    out["drag: circle tau / clock"] = tau_rate(r, SETTLE)
    out["drag: circle RMS distance [mm]"] = 1e3 * rms(r, SETTLE)
    r = scenarios.run_scenario("circle-cross-wind", controller, **o)
    out["cross wind 1 m/s: circle RMS distance [mm]"] = 1e3 * rms(r, 1.0)
    r = scenarios.run_scenario("circle-head-wind", controller, wind_speed=1.5, **o)
    out["head wind 1.5 m/s: circle tau / clock"] = tau_rate(r, SETTLE)
    r = scenarios.run_scenario("figure8-head-wind", controller, **o)
    out["head wind 1 m/s: figure8 RMS distance [mm]"] = 1e3 * rms(r, 0.0)
    out["head wind 1 m/s: figure8 cruise speed ratio"] = r.metrics["cruise_speed_ratio"]
    r = scenarios.run_scenario("payload-turn-heavy", controller, **o)
    out["payload 10 g: max distance [mm]"] = 1e3 * r.metrics["max_path_distance"]
    out["payload 10 g: cruise speed ratio"] = r.metrics["cruise_speed_ratio"]
    r = scenarios.run_scenario("hold-circle", controller, **o)
    out["hold 5 s: peak speed after release [m/s]"] = r.metrics["peak_speed"]
    out["hold 5 s: thrust saturated after release [s]"] = saturated_after(r)
    out["hold 5 s: back within 2 cm after [s]"] = back_within(r)
    return out


def table(columns) -> str:
    results = [measure(c, rej) for _, c, rej in columns]
    lines = ["| | " + " | ".join(name for name, _, _ in columns) + " |",
             "|---|" + "---:|" * len(columns)]
    for key in results[0]:
        cells = []
        for res in results:
            v = res[key]
            cells.append("never" if isinstance(v, float) and math.isnan(v) else
                         f"{v:.4f}" if "/ clock" in key else f"{v:.3g}" if abs(v) < 10 else f"{v:.0f}")
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", action="store_true",
                        help="maneuver regulation with each DisturbanceRejection")
    args = parser.parse_args()
    if args.candidates:
        columns = [(r.name, "maneuver-regulation", r) for r in
                   (R.paper, R.conditional_integration, R.split_integrator, R.observer)]
    else:
        columns = [("tracking (paper)", "tracking", R.paper),
                   ("tracking, conditional integration", "tracking", R.conditional_integration),
                   ("tracking, observer", "tracking", R.observer),
                   ("maneuver regulation (paper)", "maneuver-regulation", R.paper),
                   ("maneuver regulation, observer (default)", "maneuver-regulation", R.observer)]
    print(table(columns))


if __name__ == "__main__":
    main()
