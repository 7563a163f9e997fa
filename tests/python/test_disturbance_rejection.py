"""The default disturbance rejection (ControllerConfig.disturbance_rejection = observer) on
measured simulator flights with rotor drag, default gains (issue: drag, wind, payload, hold),
and the paper's law still behind its switch."""
from __future__ import annotations

import csv
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

import manreg_core as mc
from manreg_core import scenarios

sys.path.insert(0, str(REPO / "tools"))
import disturbance_table as dt  # the README table's own measurements

R = mc.DisturbanceRejection


def with_rejection(rejection):
    return {"controller_options": {"disturbance_rejection": rejection}}


def test_defaults_are_the_observer_with_rotor_drag():
    assert mc.ControllerConfig().disturbance_rejection == R.observer
    assert mc.SimulatorConfig().rotor_drag is True
    assert mc.Wind().drag_coefficient == 0.0  # the wind acts through the rotor drag


def test_drag_only_circle_flies_at_the_clock_and_no_further_off():
    new = scenarios.run_scenario("circle", "maneuver-regulation", laps=3)
    paper = scenarios.run_scenario("circle", "maneuver-regulation", laps=3, **with_rejection(R.paper))
    assert abs(dt.tau_rate(new, dt.SETTLE) - 1.0) <= 0.005
    assert dt.tau_rate(paper, dt.SETTLE) < 0.98  # the paper's law is slowed by the drag
    assert dt.rms(new, dt.SETTLE) <= dt.rms(paper, dt.SETTLE)


def test_without_rotor_drag_the_paper_law_keeps_the_clock():
    # The drag is what slows the paper's law: off by the switch, it keeps up.
    r = scenarios.run_scenario("circle", "maneuver-regulation", laps=3, sim={"rotor_drag": False},
                               **with_rejection(R.paper))
    assert abs(dt.tau_rate(r, dt.SETTLE) - 1.0) <= 0.01


def test_cross_wind_circle_at_most_trackings_rms():
    mr = scenarios.run_scenario("circle-cross-wind", "maneuver-regulation")
    tt = scenarios.run_scenario("circle-cross-wind", "tracking", **with_rejection(R.paper))
    assert not (mr.crashed or tt.crashed)
    assert dt.rms(mr, 1.0) <= dt.rms(tt, 1.0)


def test_head_wind_circle_keeps_the_speed_profile():
    mr = scenarios.run_scenario("circle-head-wind", "maneuver-regulation", wind_speed=1.5)
    assert abs(dt.tau_rate(mr, dt.SETTLE) - 1.0) <= 0.005


def test_hold_still_yields_and_tracking_with_conditional_integration_recovers():
    mr = scenarios.run_scenario("hold-circle", "maneuver-regulation")
    assert mr.metrics["peak_speed"] < 0.3
    assert dt.saturated_after(mr) == 0.0
    assert mr.metrics["thrust_saturated_time"] == 0.0
    tt = scenarios.run_scenario("hold-circle", "tracking", **with_rejection(R.conditional_integration))
    assert dt.back_within(tt) <= 2.0  # measured 1.5 s; the paper's integrator: not in 10 s
    paper = scenarios.run_scenario("hold-circle", "tracking", **with_rejection(R.paper))
    assert math.isnan(dt.back_within(paper))


def test_heavier_payload_is_rejected_along_the_path():
    mr = scenarios.run_scenario("payload-turn-heavy", "maneuver-regulation")
    paper = scenarios.run_scenario("payload-turn-heavy", "maneuver-regulation", **with_rejection(R.paper))
    assert mr.metrics["cruise_speed_ratio"] > 0.9
    assert paper.metrics["cruise_speed_ratio"] < 0.7
    assert mr.metrics["max_path_distance"] < 0.5 * paper.metrics["max_path_distance"]


def test_paper_switch_reproduces_docs_paper_metrics():
    with open(REPO / "docs" / "paper" / "metrics.csv") as f:
        expected = {(r["scenario"], r["controller"]): r for r in csv.DictReader(f)}
    for name in ("hold-circle", "payload-turn"):
        for c, res in scenarios.run_both(name, **scenarios.PAPER_SETUP).items():
            row = expected[(name, c)]
            for key in ("peak_speed", "max_path_distance", "mean_path_distance",
                        "thrust_saturated_time", "reconverge_time", "cruise_speed_ratio"):
                want = float(row[key]) if row[key] else math.nan
                got = res.metrics[key]
                assert (math.isnan(want) and math.isnan(got)) or got == pytest.approx(want, rel=1e-9, abs=1e-12), (name, c, key)


@pytest.mark.parametrize("direction", ["head", "tail", "cross"])
def test_new_wind_scenarios_listed_and_pointed(direction):
    for kind in ("circle", "figure8"):
        setup = scenarios.get_scenario(f"{kind}-{direction}-wind").build(wind_speed=1.5)
        (wind,) = setup.disturbances
        states = np.asarray(setup.trajectory.states(np.array([0.0, 1.0])))
        heading = (states[1, :2] - states[0, :2]) / np.linalg.norm(states[1, :2] - states[0, :2])
        air = np.asarray(wind.mean)[:2]
        assert np.linalg.norm(air) == pytest.approx(1.5)
        cos = float(air @ heading) / 1.5
        assert cos == pytest.approx({"head": -1.0, "tail": 1.0, "cross": 0.0}[direction], abs=1e-12)


def _files(crazyswarm_dir: Path):
    files = sorted(crazyswarm_dir.glob("*.csv"))
    if os.environ.get("MANREG_LONG"):
        return files
    return files[::40]  # a spread of four in the default suite; MANREG_LONG=1: all of them


def test_crazyswarm_files_finish_in_wind_from_four_directions(crazyswarm_dir):
    flown = 0
    for path in _files(crazyswarm_dir):
        try:
            traj = mc.Trajectory.from_crazyswarm_csv(str(path), np.array([0.0, 0.0, -1.0]))
        except ValueError:
            continue
        T = traj.duration
        for k in range(4):
            a = 0.5 * math.pi * k
            wind = mc.Wind(mean=np.array([math.cos(a), math.sin(a), 0.0]), gust_intensity=0.3, seed=1)
            scen = scenarios.trajectory_scenario(traj, path.stem, settle=2.0 * T + 5.0, disturbances=[wind])
            res = scenarios.run_scenario(scen, "maneuver-regulation")
            assert not res.crashed, (path.name, k)
            assert res.log["tau"][-1] >= T, (path.name, k)
            flown += 1
    assert flown >= 12


def test_pz_of_the_pid_metric_is_a_lyapunov_matrix_of_the_pd_loop():
    # The observer law is the PD part projected in P_z (docs/disturbance-rejection.md).
    g = mc.Gains()
    metric = mc.lyapunov_metric(g)
    Pz = np.asarray(metric.P_z)
    for axis in range(3):
        A = np.array([[0.0, 1.0], [-g.kp[axis], -g.kd[axis]]])
        P = Pz[np.ix_([axis, 3 + axis], [axis, 3 + axis])]
        Q = -(A.T @ P + P @ A)
        assert np.linalg.eigvalsh(P).min() > 0.0
        assert np.linalg.eigvalsh(Q).min() > 0.9


def test_cli_switches_rotor_drag_and_the_law(capsys, tmp_path):
    from manreg_core import cli

    def tau_rate_of(*settings):
        out = tmp_path / "_".join(s.replace("=", "-") for s in settings)
        argv = ["simulate", "--scenario", "circle", "--controller", "maneuver-regulation",
                "--set", "laps=2", "--no-figures", "--out", str(out)]
        for s in settings:
            argv += ["--set", s]
        assert cli.main(argv) == 0, capsys.readouterr().err
        (npz,) = out.rglob("*.npz")
        log = np.load(npz)
        keep = log["t"] >= dt.SETTLE
        return float(np.polyfit(log["t"][keep], log["tau"][keep], 1)[0])

    paper = tau_rate_of("controller.disturbance_rejection=paper")
    no_drag = tau_rate_of("controller.disturbance_rejection=paper", "sim.rotor_drag=false")
    assert paper < 0.98 and abs(no_drag - 1.0) < 0.01
    assert cli.main(["simulate", "--scenario", "circle", "--set",
                     "controller.disturbance_rejection=bogus", "--out", str(tmp_path)]) == 2
    assert "disturbance_rejection" in capsys.readouterr().err


def test_a_wind_acts_without_rotor_drag_through_the_isotropic_drag():
    # Without rotor drag a Wind of drag_coefficient 0 takes kIsotropicWindDrag (7.7e-3 N s/m):
    # flown with the paper's setup it moves the vehicle exactly as that explicit coefficient.
    mean = np.array([1.5, 0.0, 0.0])

    def fly(disturbances):
        return scenarios.run_scenario("figure8", "maneuver-regulation", **scenarios.PAPER_SETUP,
                                      disturbances=disturbances).metrics

    implicit = fly([mc.Wind(mean=mean)])
    explicit = fly([mc.Wind(mean=mean, drag_coefficient=7.7e-3)])
    calm = fly([])
    assert implicit["max_path_distance"] == explicit["max_path_distance"]
    assert implicit["cruise_speed_ratio"] == explicit["cruise_speed_ratio"]
    assert abs(implicit["cruise_speed_ratio"] - calm["cruise_speed_ratio"]) > 1e-3
