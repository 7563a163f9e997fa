"""Scenarios and metrics: the paper's claims, checked on the real simulator with the
default (Crazyflie firmware) gains, and the metrics checked against closed forms."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import manreg_core as mc
from manreg_core import metrics, scenarios

# ------------------------------------------------------------------------------------------
# metrics on synthetic logs (closed-form answers)


def circle_points(tau, r=0.25, speed=0.1, center=(0.0, 0.0, -1.0)):
    a = speed / r * np.asarray(tau)
    return np.asarray(center) + r * np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)


def circle_log(t, r=0.25, speed=0.1, radial=None, vertical=None, speed_scale=None):
    """A log moving along the circle of radius r at the reference speed, optionally pushed
    out radially / vertically (arrays over t) and with a scaled speed."""
    a = speed / r * t
    radial = np.zeros_like(t) if radial is None else radial
    vertical = np.zeros_like(t) if vertical is None else vertical
    rr = r + radial
    p = np.stack([rr * np.cos(a), rr * np.sin(a), -1.0 + vertical], axis=1)
    tangent = np.stack([-np.sin(a), np.cos(a), np.zeros_like(a)], axis=1)
    v_ref = speed * tangent
    v = v_ref * (1.0 if speed_scale is None else speed_scale[:, None])
    return {"t": t, "p": p, "v": v, "v_ref": v_ref, "p_ref": p}


@pytest.fixture(scope="module")
def circle_path():
    return metrics.sample_path(circle_points, 2 * math.pi * 0.25 / 0.1, spacing=0.005)


def test_path_sampling_is_by_arc_length(circle_path):
    seg = np.linalg.norm(np.diff(circle_path, axis=0), axis=1)
    assert seg.max() <= 0.005 * 1.01
    assert np.allclose(np.linalg.norm(circle_path[:, :2], axis=1), 0.25, atol=1e-12)
    assert np.isclose(seg.sum(), 2 * math.pi * 0.25, rtol=1e-4)


def test_log_on_the_circle_has_zero_distance_and_reconverges_at_once(circle_path):
    t = np.arange(0.0, 20.0, 0.01)
    m = metrics.flight_metrics(circle_log(t), circle_path, t_eval=0.0)
    # The polyline's chord is inside the arc by at most spacing^2 / (8 r) = 12.5 um.
    assert m["max_path_distance"] < 0.005**2 / (8 * 0.25) + 1e-9
    assert m["reconverge_time"] == 0.0
    assert m["peak_speed"] == pytest.approx(0.1, rel=1e-12)
    assert m["cruise_speed_ratio"] == pytest.approx(1.0, rel=1e-12)
    assert m["final_speed"] == pytest.approx(0.1, rel=1e-12)
    assert m["thrust_saturated_time"] == 0.0
    assert not m["crashed"] and math.isnan(m["crash_time"])


@pytest.mark.parametrize("radial,vertical", [(0.03, 0.0), (-0.03, 0.0), (0.0, 0.04), (0.03, -0.04)])
def test_distance_is_the_offset_from_the_circle(circle_path, radial, vertical):
    t = np.arange(0.0, 10.0, 0.01)
    log = circle_log(t, radial=np.full_like(t, radial), vertical=np.full_like(t, vertical))
    d = metrics.distance_to_path(log["p"], circle_path)
    assert np.allclose(d, math.hypot(radial, vertical), atol=2e-5)


def test_distance_to_polyline_matches_dense_brute_force():
    rng = np.random.default_rng(7)
    path = np.cumsum(rng.normal(size=(12, 3)), axis=0)
    points = rng.normal(scale=3.0, size=(200, 3)) + path.mean(axis=0)
    s = np.linspace(0.0, 1.0, 20001)[:, None, None]
    dense = (path[:-1][None] + s * (path[1:] - path[:-1])[None]).reshape(-1, 3)
    brute = np.min(np.linalg.norm(points[:, None, :] - dense[None, :, :], axis=2), axis=1)
    exact = metrics.distance_to_path(points, path, group=3, candidates=2, chunk=37)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1).max()
    # The brute force overestimates by at most half its sample spacing.
    assert np.all(exact <= brute + 1e-12)
    assert np.all(brute - exact <= seg / 20000 / 2 + 1e-12)


def test_reconverge_time_is_the_last_excursion_end(circle_path):
    t = np.arange(0.0, 12.0, 0.01)
    radial = np.where((t >= 4.0) & (t < 7.5), 0.05, 0.0)  # off by 5 cm in [4, 7.5)
    m = metrics.flight_metrics(circle_log(t, radial=radial), circle_path, t_eval=2.0)
    assert m["reconverge_time"] == pytest.approx(7.5 - 2.0, abs=1e-9)
    assert m["max_path_distance"] == pytest.approx(0.05, abs=2e-5)
    # Speed off by 30 % at the end: never reconverged; 15 % is within the 20 % band.
    for scale, expect_nan in ((1.3, True), (1.15, False)):
        log = circle_log(t, speed_scale=np.where(t > 10.0, scale, 1.0))
        rt = metrics.flight_metrics(log, circle_path, t_eval=2.0)["reconverge_time"]
        assert math.isnan(rt) == expect_nan
    crashed = metrics.flight_metrics(circle_log(t), circle_path, t_eval=2.0, crashed=True,
                                     crash_time=11.0, crash_reason="floor")
    assert math.isnan(crashed["reconverge_time"]) and crashed["crash_time"] == 11.0
    # crashed before the release: nothing after it to measure
    early = metrics.flight_metrics(circle_log(t), circle_path, t_eval=30.0, crashed=True,
                                   crash_time=11.0, crash_reason="floor")
    assert math.isnan(early["peak_speed"]) and math.isnan(early["max_path_distance"])
    assert early["crashed"] and early["crash_reason"] == "floor"


def test_peak_speed_counts_only_after_release(circle_path):
    t = np.arange(0.0, 10.0, 0.01)
    log = circle_log(t, speed_scale=np.where(t < 3.0, 20.0, np.where(t < 4.0, 3.0, 1.0)))
    m = metrics.flight_metrics(log, circle_path, t_eval=3.0)
    assert m["peak_speed"] == pytest.approx(0.3, rel=1e-12)
    assert m["cruise_speed_ratio"] == pytest.approx((1.0 * 3.0 + 6.0 * 1.0) / 7.0, rel=1e-2)


def test_saturation_time_is_the_union_of_clipped_command_and_motor_limits(circle_path):
    t = np.arange(0.0, 10.0, 0.01)
    log = circle_log(t)
    status = np.zeros(t.size, dtype=np.uint32)
    status[100:150] = metrics.STATUS_THRUST_SATURATED_HIGH | metrics.STATUS_TILT_SATURATED
    status[400:410] = metrics.STATUS_THRUST_SATURATED_LOW
    motors = np.zeros(t.size, dtype=bool)
    motors[140:200] = True  # overlaps the first interval by 10 samples
    log.update(status=status, motor_saturated=motors)
    m = metrics.flight_metrics(log, circle_path)
    assert m["command_saturated_time"] == pytest.approx(0.60, abs=1e-9)
    assert m["motor_saturated_time"] == pytest.approx(0.60, abs=1e-9)
    assert m["thrust_saturated_time"] == pytest.approx(1.10, abs=1e-9)
    assert m["tilt_saturated_time"] == pytest.approx(0.50, abs=1e-9)


def test_table_and_files(tmp_path):
    rows = [{"scenario": "a", "controller": "tracking", "peak_speed": 1.23456, "crashed": True,
             "crash_time": 3.0, "reconverge_time": math.nan},
            {"scenario": "bb", "controller": "maneuver-regulation", "peak_speed": 0.1,
             "crashed": False, "crash_time": math.nan, "reconverge_time": 2.0}]
    cols = (("scenario", "scenario", "{}"), ("controller", "controller", "{}"),
            ("peak_speed", "peak [m/s]", "{:.3f}"), ("crashed", "crashed", "{}"),
            ("reconverge_time", "reconverge [s]", "{:.2f}"))
    lines = metrics.format_table(rows, cols).splitlines()
    assert lines[2].split() == ["a", "tracking", "1.235", "yes", "-"]
    assert lines[3].split() == ["bb", "maneuver-regulation", "0.100", "no", "2.00"]
    # numbers right-aligned: their last characters line up with the header's
    end = lines[0].index("peak [m/s]") + len("peak [m/s]")
    assert lines[2][end - 5:end] == "1.235" and lines[3][end - 5:end] == "0.100"
    metrics.write_json({"results": rows}, tmp_path / "m.json")
    back = json.loads((tmp_path / "m.json").read_text())
    assert back["results"][0]["reconverge_time"] is None and back["results"][1]["crash_time"] is None
    metrics.write_csv(rows, tmp_path / "m.csv")
    text = (tmp_path / "m.csv").read_text().splitlines()
    assert text[0].split(",")[:3] == ["scenario", "controller", "peak_speed"]
    assert len(text) == 3


# ------------------------------------------------------------------------------------------
# scenario definitions


def test_bundled_figure8_is_the_crazyswarm2_file(crazyswarm_dir):
    bundled = Path(scenarios.DATA_DIR) / "figure8.csv"
    original = crazyswarm_dir / "crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"
    assert bundled.read_bytes() == original.read_bytes()
    readme = (Path(scenarios.DATA_DIR) / "README.md").read_text()
    assert "IMRCLab/crazyswarm2" in readme and "MIT" in readme
    assert "f6154e2d51791a41e6f320c1ee166f782be02a20" in readme


def test_start_at_is_the_same_curve_later():
    full = mc.Trajectory.from_crazyswarm_csv(str(Path(scenarios.DATA_DIR) / "figure8.csv"))
    for tau0 in (0.0, 0.35, 1.05, 3.0):
        cut = scenarios.start_at(full, tau0)
        assert cut.duration == pytest.approx(full.duration - tau0, abs=1e-12)
        taus = np.linspace(0.0, cut.duration, 500)
        assert np.allclose(cut.states(taus), full.states(taus + tau0), atol=1e-9)
    with pytest.raises(ValueError, match="tau0"):
        scenarios.start_at(full, full.duration + 1.0)


def test_registry_has_the_paper_scenarios_with_the_paper_numbers():
    for name in ("hold-circle", "payload-turn", "figure8", "circle", "turn"):
        assert name in scenarios.SCENARIOS
    hold = scenarios.SCENARIOS["hold-circle"].build()
    traj = hold.trajectory
    z0 = np.asarray(traj.state(0.0))
    assert np.allclose(z0[:3], [0.25, 0.0, -1.0], atol=1e-12)
    assert np.isclose(np.linalg.norm(z0[3:6]), 0.1) and z0[6] == 0.0
    quarter = np.asarray(traj.state(0.25 * 2 * math.pi * 0.25 / 0.1))
    assert np.isclose(np.linalg.norm(quarter[:2] - [0.0, 0.0]), 0.25)  # centre at the origin
    assert hold.t_eval == pytest.approx(hold.controller_start + 5.0)  # released after 5 s
    assert len(hold.disturbances) == 1 and isinstance(hold.disturbances[0], mc.Hold)

    turn = scenarios.SCENARIOS["payload-turn"].build()
    z0 = np.asarray(turn.trajectory.state(0.0))
    assert np.allclose(z0[:3], [0.5, 0.0, -1.0], atol=1e-12)
    T = scenarios.trajectory_duration(turn.trajectory)
    speeds = [np.linalg.norm(np.asarray(turn.trajectory.state(s))[3:6]) for s in np.linspace(0, T, 400)]
    assert max(speeds) == pytest.approx(0.2, rel=1e-2)  # the corner keeps it within ~1 %
    v_in = np.asarray(turn.trajectory.state(0.3 * T))[3:6]
    v_out = np.asarray(turn.trajectory.state(0.8 * T))[3:6]
    assert abs(np.dot(v_in, v_out)) < 1e-6 * 0.04  # a 90 degree turn
    assert any(isinstance(d, mc.Payload) for d in turn.disturbances)


def test_parameters_are_checked_by_name():
    with pytest.raises(ValueError, match="no parameter 'hold_tme'"):
        scenarios.SCENARIOS["hold-circle"].build(hold_tme=3.0)
    with pytest.raises(ValueError, match="hold_time"):
        scenarios.SCENARIOS["hold-circle"].build(hold_time=-1.0)
    with pytest.raises(ValueError, match="radius"):
        scenarios.SCENARIOS["hold-circle"].build(radius="wide")
    with pytest.raises(ValueError, match="unknown controller"):
        scenarios.run_scenario("circle", "pid")
    with pytest.raises(ValueError, match="unknown scenario"):
        scenarios.run_scenario("loop", "tracking")
    with pytest.raises(ValueError, match="no option 'kp'"):
        scenarios.run_scenario("circle", "tracking", controller_options={"kp": 1.0})
    with pytest.raises(ValueError, match="no field 'warp'"):
        scenarios.run_scenario("circle", "tracking", sim={"warp": 2.0})
    assert scenarios.SCENARIOS["hold-circle"].build(hold_time=2.5).t_eval == pytest.approx(1.0 + 2.5)


def test_reference_state_is_on_the_reference():
    """p, v from z_d(0); the body z axis along g e3 - a_d (flatness), computed here from the
    circle's closed-form centripetal acceleration."""
    traj = scenarios.SCENARIOS["circle"].build().trajectory
    vehicle = mc.VehicleParams()
    s = scenarios.reference_state(traj, vehicle)
    assert np.allclose(s["p"], [0.25, 0.0, -1.0]) and np.allclose(s["v"], [0.0, 0.1, 0.0])
    a_d = np.array([-0.1**2 / 0.25, 0.0, 0.0])  # toward the centre
    axis = np.array([0.0, 0.0, vehicle.gravity]) - a_d
    assert np.allclose(s["R"] @ [0.0, 0.0, 1.0], axis / np.linalg.norm(axis), atol=1e-9)
    assert np.allclose(s["R"].T @ s["R"], np.eye(3), atol=1e-12)


# ------------------------------------------------------------------------------------------
# the paper's claims on the simulator (default gains, default parameters)


@pytest.fixture(scope="module")
def hold():
    return scenarios.run_both("hold-circle", **scenarios.PAPER_SETUP)  # the paper's law and model


@pytest.fixture(scope="module")
def payload():
    return scenarios.run_both("payload-turn", **scenarios.PAPER_SETUP)


def test_both_controllers_use_the_same_gains(hold):
    g_t, g_m = hold["tracking"].gains, hold["maneuver-regulation"].gains
    for k in ("kp", "kd", "ki"):
        assert np.array_equal(np.asarray(getattr(g_t, k)), np.asarray(getattr(g_m, k)))
        assert np.array_equal(np.asarray(getattr(g_t, k)), np.asarray(getattr(mc.Gains(), k)))


def chord_sagitta(radius, arc):
    """How far inside a circle the chord across an arc goes (its midpoint's depth)."""
    return radius * (1.0 - math.cos(0.5 * arc / radius))


# The paper (Fig. 2): after the release tracking peaks above 4 m/s, saturates its thrust
# at 0.31 N and falls; maneuver regulation peaks under 0.3 m/s. The scenario caps the
# commanded thrust at the paper's 0.31 N. With the Crazyflie firmware's gains and a
# Crazyflie 2.x (30 degree command tilt), tracking's catch-up saturates that cap but is a
# dash of about 1.3 m/s, 9x maneuver regulation's 0.14 m/s, not 10x. The ratio claim is the
# issue's; it is kept, strict, so that it shows the gap and flags the day the simulation
# meets it.
GAP = ("with the Crazyflie firmware gains on a Crazyflie 2.x the catch-up after a 5 s hold "
       "is a controlled dash of about 1.3 m/s, 9x maneuver regulation's peak; 6.8-9.5x over "
       "the modelling choices and gain sets of tools/hold_sensitivity.py, never a fall")


@pytest.mark.xfail(strict=True, reason=GAP)
def test_hold_circle_tracking_peaks_ten_times_faster(hold):
    track, mr = hold["tracking"].metrics, hold["maneuver-regulation"].metrics
    assert track["peak_speed"] >= 10.0 * mr["peak_speed"]


def test_hold_circle_tracking_saturates_or_crashes(hold):
    track, mr = hold["tracking"].metrics, hold["maneuver-regulation"].metrics
    assert track["crashed"] or track["thrust_saturated_time"] > 0.0
    assert mr["thrust_saturated_time"] == 0.0


def test_hold_circle_tracking_takes_the_shortcut(hold):
    """Paper: tracking 'does not track the circular arc, but chooses a shortest path'. The
    chord from the held vehicle to where the reference is at the release dips
    r (1 - cos(s / 2r)) inside the circle, s = 0.5 m of arc in 5 s."""
    track, mr = hold["tracking"].metrics, hold["maneuver-regulation"].metrics
    sagitta = chord_sagitta(0.25, 0.1 * 5.0)
    assert track["max_path_distance"] >= 0.5 * sagitta
    assert track["max_path_distance"] >= 10.0 * mr["max_path_distance"]
    # tracking dashes at over ten times the reference speed, maneuver regulation under three
    assert track["peak_speed"] > 10.0 * 0.1 and mr["peak_speed"] < 3.0 * 0.1


def test_hold_circle_maneuver_regulation_converges_smoothly(hold):
    mr = hold["maneuver-regulation"].metrics
    assert mr["peak_speed"] < 0.3
    assert not mr["crashed"]
    assert mr["max_path_distance"] < 0.03  # within a few centimetres of the circle
    assert mr["thrust_saturated_time"] == 0.0
    assert mr["final_speed"] == pytest.approx(0.1, rel=0.1)  # back to 0.1 m/s
    assert math.isfinite(mr["reconverge_time"])
    # "the thrust does not increase": within 2 % of hover
    assert mr["peak_thrust"] < 1.02 * mc.VehicleParams().hover_thrust


def test_hold_circle_while_held(hold):
    """While held both vehicles stay near p_d(0); tracking's reference runs away along the
    circle (0.5 m of arc in 5 s), maneuver regulation's stays at the vehicle."""
    for c, res in hold.items():
        log = res.log
        held = (log["t"] >= res.setup.controller_start) & (log["t"] < res.setup.t_eval)
        assert np.max(np.linalg.norm(log["p"][held] - [0.25, 0.0, -1.0], axis=1)) < 0.03, c
        gap = np.linalg.norm(log["p_ref"][held][-1] - log["p"][held][-1])
        chord = 2 * 0.25 * math.sin(0.5 * 5.0 * 0.1 / 0.25)
        if c == "tracking":
            assert gap == pytest.approx(chord, abs=0.03)
        else:
            assert gap < 0.02


def test_payload_turn_maneuver_regulation_slows_down_on_the_path(payload):
    mr = payload["maneuver-regulation"]
    assert not mr.metrics["crashed"]
    assert mr.metrics["max_path_distance"] < 0.05
    assert mr.metrics["cruise_speed_ratio"] < 0.9  # slower than the 0.2 m/s reference
    assert np.max(mr.log["thread_tension"]) > 0.0  # the box was dragged
    # and it still completes the turn: its reference time reaches the maneuver's end
    assert mr.log["tau"][-1] >= scenarios.trajectory_duration(mr.setup.trajectory)
    assert np.linalg.norm(mr.log["p"][-1] - mr.path[-1]) < 0.03


def test_payload_turn_tracking_is_reported(payload):
    track = payload["tracking"]
    for key in ("peak_speed", "max_path_distance", "thrust_saturated_time", "cruise_speed_ratio"):
        assert math.isfinite(track.metrics[key]), key
    assert np.max(track.log["thread_tension"]) > 0.0
    assert not track.metrics["crashed"]


def lag_error_bound(trajectory, attitude_kp=6.0, kp=12.5):
    """Path error the onboard attitude loop's lag alone explains: its time constant
    1/attitude_kp times the peak jerk is the acceleration it misses, kp turns that into a
    position error."""
    taus = np.linspace(0.0, scenarios.trajectory_duration(trajectory), 4000)
    jerk = max(np.linalg.norm(trajectory.evaluate(float(s)).j) for s in taus)
    return jerk / attitude_kp / kp


def small_error(name, trajectory):
    # The slow maneuvers (<= 0.2 m/s): 2 cm. The figure8 (1.2 m/s, 3 m/s^2): the error its
    # jerk through the attitude loop's lag explains.
    return lag_error_bound(trajectory) if name == "figure8" else 0.02


@pytest.mark.parametrize("name", ["hold-circle", "payload-turn", "figure8", "circle", "turn"])
def test_without_disturbance_both_fly_with_small_error(name):
    for c in scenarios.CONTROLLERS:
        res = scenarios.run_scenario(name, c, disturbances=[])
        m = metrics.flight_metrics(res.log, res.path, t_eval=0.0)
        assert not m["crashed"], (name, c)
        assert m["max_path_distance"] < small_error(name, res.setup.trajectory), (name, c, m)
        assert m["thrust_saturated_time"] == 0.0, (name, c)


@pytest.mark.parametrize("name", ["hold-circle", "payload-turn", "circle", "turn"])
def test_started_on_the_reference_both_give_the_same_flight(name):
    kw = {"hover_time": 0.0} if "hover_time" in scenarios.SCENARIOS[name].params else {}
    runs = {c: scenarios.run_scenario(name, c, disturbances=[], initial_state="reference", **kw)
            for c in scenarios.CONTROLLERS}
    a, b = runs["tracking"].log, runs["maneuver-regulation"].log
    traj = runs["tracking"].setup.trajectory
    T = scenarios.trajectory_duration(traj)
    assert np.array_equal(a["t"], b["t"])
    # maneuver regulation's projected time stays with the clock (modulo a period) while
    # the maneuver moves (near a stop z_d' -> 0 and tau is not unique)
    dtau = b["tau"] - a["tau"]
    if traj.periodic:
        dtau = (dtau + 0.5 * T) % T - 0.5 * T
    ref_speed = np.linalg.norm(a["v_ref"], axis=1)
    inside = (a["tau"] <= T) & (ref_speed >= 0.25 * ref_speed.max())
    assert np.max(np.abs(dtau[inside])) < 0.1
    assert np.max(np.linalg.norm(a["p"] - b["p"], axis=1)[inside]) < 0.01
    assert np.max(np.linalg.norm(a["v"] - b["v"], axis=1)[inside]) < 0.05
    assert np.linalg.norm(a["p"][-1] - b["p"][-1]) < 0.01  # and they stop at the same place
    ma, mb = runs["tracking"].metrics, runs["maneuver-regulation"].metrics
    assert mb["max_path_distance"] == pytest.approx(ma["max_path_distance"], abs=0.005)
    assert mb["peak_speed"] == pytest.approx(ma["peak_speed"], rel=0.05)


def test_figure8_started_on_the_reference_same_path_not_same_clock():
    """On the fast figure8 the attitude loop's lag keeps both controllers centimetres off
    the path; tracking catches up with the clock, maneuver regulation lets the time slip.
    The path and the speeds are the same."""
    runs = {c: scenarios.run_scenario("figure8", c, disturbances=[]) for c in scenarios.CONTROLLERS}
    ma, mb = runs["tracking"].metrics, runs["maneuver-regulation"].metrics
    assert mb["max_path_distance"] == pytest.approx(ma["max_path_distance"], rel=0.2)
    assert mb["mean_path_distance"] == pytest.approx(ma["mean_path_distance"], rel=0.2)
    assert mb["peak_speed"] == pytest.approx(ma["peak_speed"], rel=0.1)
    b = runs["maneuver-regulation"].log
    # maneuver regulation finishes the figure, it does not start a second lap
    assert b["tau"][-1] >= scenarios.trajectory_duration(runs["tracking"].setup.trajectory)
    assert np.linalg.norm(b["p"][-1] - runs["tracking"].path[-1]) < 0.03


@pytest.mark.parametrize("max_rewind, arrival_radius",
                         [(1.0, 0.05), (1.0, 0.0), (math.inf, 0.05), (math.inf, 0.0)])
def test_raw_figure8_from_a_hover_is_flown_once(max_rewind, arrival_radius, crazyswarm_dir):
    """The Crazyswarm figure8 from rest at its start, where it also ends. The attitude loop
    makes the vehicle lag; near the end its state is as close to the start's speed-up as to
    the slow-down it is on, and pi alone sends it round again. Either max_rewind (1 s) or the
    arrival at the end (5 cm; both are the defaults) flies the figure once and stops at its
    end; the whole-curve pi without arrival (inf, 0) flies it again."""
    traj = mc.Trajectory.from_crazyswarm_csv(
        str(crazyswarm_dir / "crazyswarm__scripts__figure8.csv"), np.array([0.0, 0.0, -1.0]))
    T = traj.duration
    scen = scenarios.trajectory_scenario(traj, "figure8-raw", settle=6.0)
    # The paper's law and model: the lag that confuses pi is theirs (the observer removes most).
    paper = scenarios.PAPER_SETUP
    options = {"max_rewind": max_rewind, "arrival_radius": arrival_radius,
               **paper["controller_options"]}
    r = scenarios.run_scenario(scen, "maneuver-regulation", controller_options=options,
                               sim=paper["sim"])
    log = r.log
    tau = log["tau"]
    reached = np.maximum.accumulate(np.minimum(tau, T))
    started_over = np.any(tau < reached - 0.5 * T)
    status = log["status"].astype(np.int64)
    held = (status & int(mc.Status.rewind_held)) != 0
    arrived = (status & int(mc.Status.arrived)) != 0
    if math.isfinite(max_rewind) or arrival_radius > 0.0:
        assert not started_over
        if math.isfinite(max_rewind):
            assert np.all(tau >= np.minimum(reached, T) - max_rewind - 1e-9)
        assert held.mean() < 0.05  # the search after the floor is rare
        assert arrived.any() == (arrival_radius > 0.0)
        end = traj.state(T)
        assert np.linalg.norm(log["p"][-1] - end[:3]) < 0.03  # at rest at the end
        assert np.linalg.norm(log["v"][-1]) < 0.05
        # as close to the path as tracking, which keeps the clock (12 cm here, the attitude
        # loop's lag on a 1.3 m/s figure)
        track = scenarios.run_scenario(scen, "tracking", **paper).metrics
        assert r.metrics["max_path_distance"] <= track["max_path_distance"]
        assert r.metrics["mean_path_distance"] <= 1.1 * track["mean_path_distance"]
    else:
        assert started_over and not held.any() and not arrived.any()
        assert np.linalg.norm(log["v"][-1]) > 0.3  # still flying the figure


def test_a_rest_point_visited_twice_does_not_skip_the_figure(crazyswarm_dir):
    """Crazyswarm2's figure8 systemtest: take off, hover 3 s, the figure8, hover 1.7 s at the
    same point, land. Hovering in the first rest, the vehicle is as close to the second;
    maneuver regulation must fly the figure in between, not skip to the landing."""
    traj = mc.Trajectory.from_crazyswarm_csv(
        str(crazyswarm_dir / "crazyswarm2__systemtests__figure8_ideal_traj.csv"),
        np.array([0.0, 0.0, -1.0]))
    scen = scenarios.trajectory_scenario(traj, "figure8-systemtest", settle=2.0)
    runs = {c: scenarios.run_scenario(scen, c) for c in scenarios.CONTROLLERS}
    log = runs["maneuver-regulation"].log
    tau = np.minimum(log["tau"], traj.duration)
    assert np.max(np.diff(tau)) < 0.5  # no jump forward
    assert np.max(np.abs(log["p"][:, 0])) > 0.9  # the figure spans x = -1 .. 1
    m, t = runs["maneuver-regulation"].metrics, runs["tracking"].metrics
    assert m["max_path_distance"] <= t["max_path_distance"]
    assert np.linalg.norm(log["p"][-1] - traj.state(traj.duration)[:3]) < 0.02  # landed


def test_every_data_file_flies_with_both_controllers(crazyswarm_dir):
    """All Crazyswarm files that join up (every one but the two traj0 files), from a hover at
    their start, 1 m up: neither controller crashes; maneuver regulation finishes the
    maneuver, stops at its end and stays about as close to the path as tracking."""
    flown = 0
    for path in sorted(crazyswarm_dir.glob("*.csv")):
        if "traj0" in path.name:
            continue
        traj = mc.Trajectory.from_crazyswarm_csv(str(path), np.array([0.0, 0.0, -1.0]))
        scen = scenarios.trajectory_scenario(traj, path.stem, settle=3.0)
        t, m = (scenarios.run_scenario(scen, c) for c in scenarios.CONTROLLERS)
        assert not t.crashed and not m.crashed, path.name
        assert m.log["tau"][-1] >= traj.duration, path.name
        assert np.linalg.norm(m.log["v"][-1]) < 0.05, path.name
        assert m.metrics["max_path_distance"] <= 1.5 * t.metrics["max_path_distance"] + 0.02, path.name
        flown += 1
    assert flown >= 150


@pytest.mark.parametrize("arrival_radius", [0.05, 0.0])
def test_arrival_finishes_a_maneuver_a_headwind_holds_short_of_its_end(arrival_radius, crazyswarm_dir):
    """A Crazyswarm sequence piece in a 1 m/s wind: it slows to rest at its end, where the
    law's push along the path (about kd |v_d|) falls below the wind's pull, and maneuver
    regulation stops a centimetre or two short. Within arrival_radius of the end, with less
    path than that left, the clock finishes it; without (0) it waits there. Whether it waits
    depends on the gusts: in about a quarter of their seeds (11 of seeds 0-39) none pushes it
    over the end; seed 0 is one."""
    traj = mc.Trajectory.from_crazyswarm_csv(
        str(crazyswarm_dir / "crazyswarm__scripts__sequence_trajectories__1__4.csv"),
        np.array([0.0, 0.0, -1.0]))
    T = traj.duration
    wind = [mc.Wind(mean=np.array([1.0, 0.0, 0.0]), gust_intensity=0.3, seed=0)]
    scen = scenarios.trajectory_scenario(traj, "sequence", settle=2.0 * T + 5.0, disturbances=wind)
    # The paper's law (the default observer rejects this wind and finishes without arrival).
    r = scenarios.run_scenario(scen, "maneuver-regulation",
                               controller_options={"arrival_radius": arrival_radius,
                                                   "disturbance_rejection": mc.DisturbanceRejection.paper})
    log = r.log
    end = traj.state(T)[:3]
    arrived = (log["status"].astype(np.int64) & int(mc.Status.arrived)) != 0
    if arrival_radius > 0.0:
        assert log["tau"][-1] >= T and arrived[-1]
        assert np.linalg.norm(log["p"][-1] - end) < 0.02  # held at the end, in the gusts
        first = np.argmax(arrived)
        assert np.linalg.norm(log["p"][first] - end) <= arrival_radius
    else:
        assert log["tau"][-1] < T - 0.5 and not arrived.any()
        assert 0.005 < np.linalg.norm(log["p"][-1] - end) < 0.05  # waiting short of it
    assert r.metrics["max_path_distance"] < 0.05
