"""Sweeps: C++ flight metrics against metrics.py on full logs, the new time laws in flight,
the same table serially, on threads, on a two-worker Dask cluster and after a restart, and
bad specifications rejected before any flight."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from manreg_core import _core, cli, metrics, scenarios, sweep

COMPARED = ("peak_speed", "max_path_distance", "mean_path_distance", "thrust_saturated_time",
            "command_saturated_time", "motor_saturated_time", "tilt_saturated_time", "crashed",
            "reconverge_time", "cruise_speed_ratio", "final_speed", "final_reference_speed",
            "peak_thrust", "peak_tilt", "duration")


def cell(**kw):
    """One sweep cell; physics at 1 kHz (manreg paper's rate, what run_scenario flies) unless
    physics_rate says otherwise."""
    spec = sweep.SweepSpec(trajectories=[kw.pop("trajectory", "hold-circle")],
                           laws=[kw.pop("law", "projection")], seeds=[kw.pop("seed", 0)],
                           physics_rate=kw.pop("physics_rate", 1000.0),
                           data_dir=kw.pop("data_dir", None), fixed=kw)
    return sweep.cells(spec)[0]


def same(a, b, rel=1e-9, abs_=1e-12):
    if isinstance(a, bool) or isinstance(b, bool):
        return bool(a) == bool(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= abs_ + rel * abs(b)


@pytest.mark.parametrize("case", [
    ("hold-circle", "tracking", {"hold_time": 3.0}, {"hold_time": 3.0, "law": "clock"}),
    ("hold-circle", "maneuver-regulation", {"hold_time": 3.0}, {"hold_time": 3.0, "law": "projection"}),
    ("figure8", "tracking", {"wind_mean": (1.5, 0.0, 0.0), "gust": 0.4, "seed": 2},
     {"trajectory": "figure8", "law": "clock", "wind_speed": 1.5, "gust": 0.4, "seed": 2}),
    ("figure8", "maneuver-regulation", {"wind_mean": (0.0, 1.0, 0.0), "gust": 0.3, "seed": 1},
     {"trajectory": "figure8", "law": "projection", "wind_speed": 1.0, "wind_direction": 90.0,
      "gust": 0.3, "seed": 1}),
])
def test_cpp_metrics_equal_metrics_py_on_the_full_log(case):
    name, controller, params, cell_params = case
    # The sweep flies the paper's law and model unless asked otherwise (observer, rotor_drag).
    reference = scenarios.run_scenario(name, controller, **scenarios.PAPER_SETUP, **params).metrics
    got = sweep.fly_cells([cell(**cell_params)])[0]
    for key in COMPARED:
        assert same(got[key], reference[key]), (key, got[key], reference[key])


def test_cpp_metrics_at_the_default_500_hz_equal_metrics_py_on_its_full_log():
    # The sweep's default physics rate, every physics step a metrics sample (500 Hz).
    assert sweep.SweepSpec().physics_rate == 500.0
    params = {"wind_mean": (1.5, 0.0, 0.0), "gust": 0.4, "seed": 2}
    reference = scenarios.run_scenario("figure8", "tracking", controller_options=scenarios.PAPER_SETUP["controller_options"],
                                       sim={"rotor_drag": False, "physics_rate": 500.0, "log_decimation": 1},
                                       **params).metrics
    got = sweep.fly_cells([cell(trajectory="figure8", law="clock", wind_speed=1.5, gust=0.4, seed=2,
                                physics_rate=500.0)])[0]
    for key in COMPARED:
        assert same(got[key], reference[key]), (key, got[key], reference[key])


def test_500_hz_physics_matches_1_khz_flight_by_flight():
    # RK4 at 2 ms against the reference 1 ms (manreg paper's). Both rates meet the same gust path
    # (each 2 ms step the mean of its two 1 ms values) and the same noise draws (at the
    # controller's steps): observed median differences ~1e-8, the largest a few mm or mm/s.
    spec = dict(trajectories=["hold-circle", "figure8", "payload-turn"],
                laws=["clock", "projection", "update_law"],
                grid={"wind_speed": [0.0, 2.0], "hold_time": [0.0, 4.0]},
                fixed={"position_noise": 0.002, "gust": 0.3}, seeds=[0], duration=8.0)
    cells = {rate: sweep.cells(sweep.SweepSpec(physics_rate=rate, **spec)) for rate in (500.0, 1000.0)}
    fast, ref = (sweep.fly_cells(cells[rate], threads=2) for rate in (500.0, 1000.0))
    assert len(fast) == len(ref) == 36
    tolerance = {"peak_speed": 0.01, "max_path_distance": 1e-3, "mean_path_distance": 5e-4,
                 "peak_tilt": 0.01, "peak_thrust": 0.02, "final_speed": 0.005}
    for a, b in zip(fast, ref):
        assert a["finished"] == b["finished"] and a["crashed"] == b["crashed"]
        for key, tol in tolerance.items():
            assert abs(a[key] - b[key]) <= tol, (key, a[key], b[key])
    for key in tolerance:
        assert np.median([abs(a[key] - b[key]) for a, b in zip(fast, ref)]) < 1e-6, key


def test_cpp_metrics_of_a_crash_equal_metrics_py():
    # 3 m/s of wind against a 0.31 N thrust ceiling: tracking's hold-circle flight crashes?
    # Whatever happens, both definitions must agree on it, with a crash row in the log.
    c = cell(hold_time=8.0, law="clock", thrust_scale=0.7, mass_scale=1.4)
    got = sweep.fly_cells([c])[0]
    spec = sweep.flight_spec(c)
    sim_cfg = spec.simulator
    sim_cfg.log_decimation = 2
    ref = scenarios.run_scenario("hold-circle", "tracking", hold_time=8.0, sim=sim_cfg,
                                 controller_options=scenarios.PAPER_SETUP["controller_options"],
                                 disturbances=[_core.Hold(start=0.0, end=9.0),
                                               _core.ModelMismatch(mass_scale=1.4, thrust_scale=0.7)])
    assert got["crashed"] == ref.metrics["crashed"]
    for key in COMPARED:
        assert same(got[key], ref.metrics[key]), (key, got[key], ref.metrics[key])


def test_a_shared_controller_prototype_flies_bit_identically():
    c = cell(law="update_law", hold_time=2.0, wind_speed=1.0, gust=0.3)
    spec = sweep.flight_spec(c)
    fresh = _core.FlightSpec(spec_trajectory(c), controller=spec.controller, simulator=spec.simulator,
                             disturbances=[_core.Hold(start=0.0, end=3.0),
                                           _core.Wind(mean=np.array([1.0, 0.0, 0.0]), gust_intensity=0.3, seed=0)],
                             duration=spec.duration, metrics=spec.metrics,
                             path=_core.PathDistance(scenarios.trajectory_path(spec_trajectory(c))))
    a, b = (m.as_dict() for m in _core.fly_batch([spec, fresh]))
    assert json.dumps(a) == json.dumps(b)


@pytest.mark.parametrize("law", ["clock", "time_stretch", "update_law"])
def test_the_laws_without_projection_fly_the_same_on_the_smallest_table(law, monkeypatch):
    c = cell(law=law, hold_time=2.0, wind_speed=1.0, gust=0.3, position_noise=0.002)
    sweep._PROTOTYPES.clear()
    small = sweep.flight_spec(c)
    assert small.controller.projector.table_size == 8
    monkeypatch.setattr(sweep, "_PROJECTING_LAWS", tuple(sweep.TIME_LAWS))
    sweep._PROTOTYPES.clear()
    full = sweep.flight_spec(c)
    sweep._PROTOTYPES.clear()
    assert full.controller.projector.table_size == 0
    a, b = (m.as_dict() for m in _core.fly_batch([small, full]))
    assert json.dumps(a) == json.dumps(b)


def spec_trajectory(c):
    return sweep._base(c["trajectory"], c["hold_time"], None).trajectory


def test_path_distance_is_metrics_distance_to_path():
    rng = np.random.default_rng(4)
    traj = _core.Trajectory.from_crazyswarm_csv(scenarios.os.path.join(scenarios.DATA_DIR, "figure8.csv"),
                                                np.array([0.0, 0.0, -1.0]))
    path = scenarios.trajectory_path(traj)
    pd = _core.PathDistance(path)
    points = path[rng.integers(0, len(path), 300)] + rng.normal(0.0, 0.3, (300, 3))
    expected = metrics.distance_to_path(points, path)
    got = np.array([pd.distance(q) for q in points])
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("law", ["time_stretch", "leash", "update_law"])
@pytest.mark.parametrize("trajectory", ["hold-circle", "figure8"])
def test_each_new_time_law_flies_the_hold_circle_and_the_figure8(law, trajectory):
    params = {"hold_time": 5.0} if trajectory == "hold-circle" else {"wind_speed": 1.0, "gust": 0.3}
    m = sweep.fly_cells([cell(trajectory=trajectory, law=law, **params)])[0]
    assert not m["crashed"]
    assert m["finished"]
    assert m["max_path_distance"] < 0.2
    assert m["final_speed"] == pytest.approx(m["final_reference_speed"], abs=0.05)


def test_the_leash_and_the_update_law_are_gentler_than_tracking_after_a_hold():
    rows = sweep.fly_cells([cell(law=law, hold_time=8.0) for law in ("clock", "leash", "update_law")])
    clock, leash, update = (r["peak_speed"] for r in rows)
    assert leash < 0.6 * clock
    assert update < 0.6 * clock


def small_spec():
    return sweep.SweepSpec(trajectories=["hold-circle", "figure8"],
                           laws=["clock", "projection", "leash", "update_law"],
                           grid={"hold_time": [0.0, 2.0], "wind_speed": [0.0, 1.0]},
                           fixed={"gust": 0.2}, seeds=[0, 1], duration=4.0)


def table_bytes(rows):
    return json.dumps(rows, sort_keys=True).encode()


@pytest.fixture(scope="module")
def serial_table():
    return sweep.run_sweep(small_spec(), threads=1)


def test_threads_give_the_serial_table(serial_table):
    assert len(serial_table) == len(sweep.cells(small_spec())) == 64
    assert table_bytes(sweep.run_sweep(small_spec(), threads=2, chunk_size=5)) == table_bytes(serial_table)


def test_a_two_worker_dask_cluster_gives_the_serial_table(serial_table):
    pytest.importorskip("dask.distributed")
    client = sweep.connect(workers=2)
    try:
        assert len(client.scheduler_info()["workers"]) == 2
        assert client.scheduler.address.startswith("tcp://127.0.0.1:")
        rows = sweep.run_sweep(small_spec(), client=client, chunk_size=7)
    finally:
        client.close()
    assert table_bytes(rows) == table_bytes(serial_table)


def test_an_interrupted_sweep_resumes_to_the_same_table(tmp_path, serial_table):
    out = str(tmp_path)
    part = sweep.run_sweep(small_spec(), out, threads=1, stop_after=20, chunk_size=6)
    assert len(part) == 20
    with open(tmp_path / "cells.jsonl", "a", encoding="utf-8") as f:
        f.write('{"key": "cut by the interrupt')  # a half-written line
    rows = sweep.run_sweep(small_spec(), out, threads=2, chunk_size=6)
    assert table_bytes(rows) == table_bytes(serial_table)
    lines = (tmp_path / "cells.jsonl").read_text(encoding="utf-8").splitlines()
    flown = [json.loads(line)["key"] for line in lines if line.endswith("}")]
    assert len(flown) == 64 and len(set(flown)) == 64  # no cell flown twice


@pytest.mark.parametrize("kwargs, message", [
    ({"grid": {"wind_sped": [1.0]}}, "unknown sweep parameter 'wind_sped'"),
    ({"grid": {"wind_speed": []}}, "wind_speed: empty range"),
    ({"grid": {"hold_time": "0:10"}}, "hold_time: expected a list of numbers, got '0:10'"),
    ({"grid": {"hold_time": [1.0, "two"]}}, "hold_time: expected a number, got 'two'"),
    ({"grid": {"hold_time": [-1.0]}}, "hold_time: -1.0 is outside"),
    ({"random": {"gust": (0.5, 0.1)}, "samples": 3}, "gust: empty range 0.5:0.1"),
    ({"laws": ["pid"]}, "unknown time law 'pid'"),
    ({"trajectories": ["circle8"]}, "unknown trajectory 'circle8'"),
    ({"seeds": []}, "seeds: empty range"),
])
def test_bad_specs_name_the_value(kwargs, message):
    with pytest.raises(sweep.SweepError, match=message.replace("(", r"\(")):
        sweep.cells(sweep.SweepSpec(**kwargs))


def test_cli_bad_specs_exit_2_before_any_flight(tmp_path, capsys):
    out = tmp_path / "never"
    for argv, message in (
            (["--param", "wind_sped=1,2"], "unknown sweep parameter 'wind_sped'"),
            (["--param", "hold_time=5:1:3"], "empty range '5:1:3'"),
            (["--param", "hold_time=a,b"], "hold_time: 'a' is not a number"),
            (["--law", "clock,pidd"], "unknown time law 'pidd'"),
            (["--scheduler", "tcp://127.0.0.1:9"], "scheduler 'tcp://127.0.0.1:9' is unreachable")):
        assert cli.main(["sweep", "--out", str(out), "--no-progress", *argv]) == 2
        err = capsys.readouterr().err
        assert message in err, err
        assert not out.exists()  # nothing flown, nothing written


def test_cli_sweep_writes_the_table_maps_and_ranking(tmp_path, capsys):
    out = tmp_path / "s"
    code = cli.main(["sweep", "--out", str(out), "--no-progress", "--format", "csv",
                     "--trajectory", "hold-circle", "--law", "clock,projection,time_stretch",
                     "--param", "hold_time=0:4:2", "--duration", "3"])
    assert code == 0
    text = capsys.readouterr().out
    assert "time law" in text and "projection" in text
    assert (out / "sweep.csv").exists() and (out / "map_hold_peak_speed.png").exists()
    lines = (out / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 6


def test_crazyswarm_files_are_found_in_the_data_folder(crazyswarm_dir):
    names = sweep._trajectory_names(sweep.SweepSpec(trajectories=["cs:*"], data_dir=str(crazyswarm_dir)))
    loads = 0
    for f in crazyswarm_dir.glob("*.csv"):
        try:
            _core.Trajectory.from_crazyswarm_csv(str(f), np.array([0.0, 0.0, -1.0]))
            loads += 1
        except ValueError:  # a jump between pieces: skipped by cs:*
            pass
    assert len(names) == loads > 100
    rows = sweep.fly_cells([cell(trajectory=names[0], law="projection", data_dir=str(crazyswarm_dir))],
                           str(crazyswarm_dir))
    assert rows[0]["finished"] and not rows[0]["crashed"]


def test_the_sweep_flies_the_observer_law_on_request():
    paper, observer = sweep.fly_cells([cell(law="projection", hold_time=5.0),
                                       cell(law="projection", hold_time=5.0, observer=1, rotor_drag=1)])
    assert paper["peak_speed"] != observer["peak_speed"]
    assert observer["peak_speed"] < 0.3 and observer["thrust_saturated_time"] == 0.0
