"""Safe failure from Python: never a NaN with a success status, inputs refused with clear
errors (TypeError for arrays of non-numbers, ValueError naming the value), one thread per
Simulator."""

from __future__ import annotations

import math
import os
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import manreg_core._core as m
from manreg_core import cli, scenarios

FAILURE = m.Status.invalid_input | m.Status.non_finite_output


def finite_output(out) -> bool:
    c = out.command
    numbers = [c.thrust, c.roll, c.pitch, c.yaw_rate, out.tau, out.lyapunov,
               out.projection.tau, out.projection.cost]
    arrays = [out.z_ref, out.mu, out.mu_applied, out.integral]
    return all(math.isfinite(x) for x in numbers) and all(np.isfinite(a).all() for a in arrays)


def test_free_fall_with_zero_idle_thrust_is_a_level_finite_command():
    v = m.VehicleParams(motor_thrust_min=0.0)
    u, status, applied = m.feedback_linearize(v, 0.0, np.array([0.0, 0.0, v.gravity, 0.0]))
    assert [u.thrust, u.roll, u.pitch, u.yaw_rate] == [0.0, 0.0, 0.0, 0.0]
    assert status & m.Status.thrust_saturated_low and not status & FAILURE
    assert not m.failed(status) and m.failed(m.Status.non_finite_output | m.Status.arrived)
    # mu_applied is what the command achieves (the inverse map): a free fall.
    np.testing.assert_allclose(m.achieved_virtual_input(v, 0.0, u), applied, atol=1e-12)


def test_controller_above_the_path_and_descending_with_zero_idle_thrust():
    config = m.ControllerConfig(vehicle=m.VehicleParams(motor_thrust_min=0.0))
    c = m.Controller(m.Trajectory.line([0, 0, -1], [2, 0, -1], 0.5), config)
    for z in ([0, 0, -1.26, 0, 0, 0, 0], [0, 0, -1.0, 0, 0, 0.8, 0]):
        c.reset()
        out = c.step(0.0, np.array(z, dtype=float))
        assert finite_output(out) and not out.status & FAILURE


def test_overflowing_cost_is_a_failure_with_the_safe_hover():
    config = m.ControllerConfig()
    c = m.Controller(m.Trajectory.circle([0, 0, -1], 0.5, 0.5), config)
    out = c.step(0.0, np.full(7, 1e200))
    assert finite_output(out)
    assert out.status & m.Status.non_finite_output
    assert out.command.thrust == config.vehicle.hover_thrust and out.command.roll == 0.0
    out = c.step(0.01, np.array([0.5, 0, -1, 0, 0.5, 0, 0]))  # and on at once
    assert not out.status & FAILURE


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    thrust_min=st.sampled_from([0.0, 1e-300, 0.01, 0.07]),
    kp=st.floats(1e-6, 1e8), kd=st.floats(1e-6, 1e8), kpsi=st.floats(1e-6, 1e6),
    clock=st.booleans(),
    steps=st.lists(st.tuples(
        st.one_of(st.floats(-1e9, 1e9), st.sampled_from([math.nan, math.inf, -1e308, 1e308])),
        st.lists(st.one_of(st.floats(-1e3, 1e3),
                           st.floats(allow_nan=True, allow_infinity=True)),
                 min_size=7, max_size=7)), min_size=1, max_size=12))
def test_property_finite_output_or_failure_status(thrust_min, kp, kd, kpsi, clock, steps):
    vehicle = m.VehicleParams(motor_thrust_min=thrust_min)
    gains = m.Gains(kp=[kp, kp, kp], kd=[kd, kd, kd], ki=[0.0, 0.0, 0.0], kpsi=kpsi)
    config = m.ControllerConfig(vehicle=vehicle, gains=gains,
                                time_source=m.TimeSource.clock if clock else m.TimeSource.projection)
    try:
        config.validate()
    except ValueError:
        return
    c = m.Controller(m.Trajectory.circle([0, 0, -1], 0.5, 1.0), config)
    for t, z in steps:
        out = c.step(t, np.array(z, dtype=float))
        # Stronger than the invariant: every number is finite, whatever the status...
        assert finite_output(out)
        # ... and input that is not finite is said to be invalid.
        if not (math.isfinite(t) and all(math.isfinite(x) for x in z)):
            assert out.status & m.Status.invalid_input


def test_absurd_times_do_not_poison_the_controller():
    c = m.Controller(m.Trajectory.circle([0, 0, -1], 0.5, 0.5),
                     m.ControllerConfig(time_source=m.TimeSource.clock))
    z = np.array([0.5, 0, -1, 0, 0.5, 0, 0])
    c.step(-1e308, z)
    out = c.step(1e308, z)
    assert out.status & m.Status.invalid_input and finite_output(out)
    c.reset(0.0)
    out = c.step(0.0, z)
    assert not out.status & FAILURE and out.lyapunov < 1e-12


# --- trajectories ---------------------------------------------------------------------------


@pytest.mark.parametrize("build, named", [
    (lambda: m.Trajectory.piecewise_polynomial([1e200], np.zeros((1, 4, 10))), "1e+200"),
    (lambda: m.Trajectory.piecewise_polynomial([1.0], np.array([[[0, 1e308] + [0] * 8] * 4])),
     "1e+308"),
    (lambda: m.Trajectory.circle([0, 0, -1], 1.0, 1e308), "duration"),
    (lambda: m.Trajectory.line([0, 0, -1], [1, 0, -1], 1e-320), "duration"),
    (lambda: m.Trajectory.line([0, 0, -1], [1, 0, -1], 1e308), "duration"),
])
def test_unevaluable_trajectories_are_refused(build, named):
    with pytest.raises(ValueError, match=named.replace("+", r"\+")):
        build()


def _csv(duration, coefficient):
    header = "duration," + ",".join(f"{a}^{k}" for a in "x y z yaw".split() for k in range(8))
    row = [duration] + [0.0] * 32
    row[2] = coefficient
    return header + "\n" + ",".join(repr(x) for x in row) + "\n"


def test_crazyswarm_rows_that_cannot_be_evaluated_are_refused(tmp_path):
    path = tmp_path / "huge.csv"
    path.write_text(_csv(2.0, 1e308))
    with pytest.raises(ValueError, match="huge.csv:2"):
        m.Trajectory.from_crazyswarm_csv(str(path))
    path.write_text(_csv(1e300, 0.1))
    with pytest.raises(ValueError, match=r"1e\+300"):
        m.Trajectory.from_crazyswarm_csv(str(path))


def test_crazyswarm_csv_refuses_fifos_devices_and_directories(tmp_path):
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match="not a regular file"):
        m.Trajectory.from_crazyswarm_csv(str(fifo))  # would block forever if opened
    with pytest.raises(ValueError, match="not a regular file"):
        m.Trajectory.from_crazyswarm_csv("/dev/zero")
    with pytest.raises(ValueError, match="is a directory"):
        m.Trajectory.from_crazyswarm_csv(str(tmp_path))


# --- array conversion -----------------------------------------------------------------------


@pytest.mark.parametrize("bad", [
    np.array(["0.5", "0", "-1"]), np.array([True, False, True]),
    np.array(["2020-01-01"] * 3, dtype="datetime64[D]"), np.array([1 + 1j, 0, -1]),
    ["0.5", "0", "-1"], [True, False, True],
], ids=["str", "bool", "datetime", "complex", "list-of-str", "list-of-bool"])
def test_arrays_of_non_numbers_are_refused_not_cast(bad):
    with pytest.raises(TypeError, match="expected real numbers"):
        m.Trajectory.circle(bad, 0.5, 0.5)
    c = m.Controller(m.Trajectory.circle([0, 0, -1], 0.5, 0.5))
    with pytest.raises(TypeError, match="expected real numbers"):
        c.step(0.0, np.concatenate([bad, bad, bad[:1]]) if isinstance(bad, np.ndarray) else bad * 3)
    with pytest.raises(TypeError, match="expected real numbers"):
        m.Trajectory.piecewise_polynomial(bad[:1], np.zeros((1, 4, 10)))


def test_real_arrays_of_any_numeric_dtype_still_convert():
    for a in (np.array([0, 0, -1]), np.array([0, 0, -1], dtype=np.float32), [0, 0, -1.0]):
        t = m.Trajectory.circle(a, 0.5, 0.5)
        assert t.duration == pytest.approx(2 * math.pi)


# --- simulator ------------------------------------------------------------------------------


def _simulator(disturbances=(), **config):
    return m.Simulator(m.Trajectory.circle([0, 0, -1], 0.5, 0.5), m.ControllerConfig(),
                       m.SimulatorConfig(**config), list(disturbances))


def test_absurd_disturbances_are_refused_at_construction():
    with pytest.raises(ValueError, match="thrust_scale"):
        _simulator([m.ModelMismatch(thrust_scale=1e300)])
    with pytest.raises(ValueError, match="Wind.mean"):
        _simulator([m.Wind(mean=[1e300, 0, 0])])


def test_a_state_beyond_the_bounds_ends_the_run_as_a_crash():
    sim = _simulator(max_speed=50.0)
    sim.reset({"p": [0.5, 0, -1], "v": [80.0, 0, 0]})
    log = sim.run(1.0)
    assert log.crashed and log.crash_reason == "out_of_bounds"
    assert np.isfinite(log["p"]).all()


def test_reset_with_a_bad_field_names_it():
    sim = _simulator()
    with pytest.raises(ValueError, match=r"initial_state\['p'\] must be 3 numbers, got 'abc'"):
        sim.reset({"p": "abc"})
    with pytest.raises(ValueError, match=r"initial_state\['R'\]"):
        sim.reset({"R": [1, 2]})


def test_to_npz_refuses_a_directory(tmp_path):
    log = _simulator().run(0.01)
    with pytest.raises(IsADirectoryError, match="is a directory"):
        log.to_npz(tmp_path)
    assert not (tmp_path.parent / (tmp_path.name + ".npz")).exists()
    log.to_npz(tmp_path / "log.npz")
    assert (tmp_path / "log.npz").is_file()


def test_one_simulator_refuses_a_second_thread():
    sim = _simulator()
    errors, logs = [], []

    def fly():
        try:
            logs.append(sim.run(30.0))
        except RuntimeError as e:
            errors.append(str(e))

    first = threading.Thread(target=fly)
    first.start()
    # Wait until the run holds the simulator, then every use from here is refused.
    refused = []
    while first.is_alive() and not refused:
        try:
            _ = sim.time  # any use of the simulator while run() holds it
        except RuntimeError as e:
            refused.append(str(e))
    if refused:
        for use in (lambda: sim.run(0.1), lambda: sim.reset(), lambda: sim.step(),
                    lambda: sim.state):
            with pytest.raises(RuntimeError, match="in use by another thread"):
                use()
    first.join()
    assert refused and "Simulator is in use by another thread" in refused[0]
    assert len(logs) == 1 and not errors
    # The run that went through is whole: 30 s logged at 1 kHz, evenly.
    t = logs[0]["t"]
    assert len(t) == 30000
    np.testing.assert_allclose(t, 0.001 * np.arange(30000), rtol=0, atol=1e-9)
    assert len(sim.run(0.01)) > 0  # free again


def test_separate_simulators_run_in_parallel_threads():
    sims = [_simulator() for _ in range(2)]
    logs = [None, None]

    def fly(i):
        logs[i] = sims[i].run(1.0)

    threads = [threading.Thread(target=fly, args=(i,)) for i in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    np.testing.assert_array_equal(logs[0]["p"], logs[1]["p"])  # same inputs, same run


# --- command line ---------------------------------------------------------------------------


def run(capsys, *argv):
    try:
        code = cli.main(list(argv))
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("hold", ["20000", "1e9"])
def test_paper_hold_time_too_long_is_a_usage_error(capsys, tmp_path, hold):
    code, _, err = run(capsys, "paper", "--hold-time", hold, "--out", str(tmp_path), "--quiet")
    assert code == 2
    assert "--hold-time" in err and "GiB" in err
    assert "Traceback" not in err


def test_simulate_physics_rate_too_high_is_a_usage_error(capsys, tmp_path):
    code, _, err = run(capsys, "simulate", "--set", "sim.physics_rate=1000000",
                       "--out", str(tmp_path), "--quiet", "--no-figures")
    assert code == 2 and "physics_rate 1e+06" in err


def test_empty_scenario_name_is_an_error(capsys, tmp_path):
    code, _, err = run(capsys, "simulate", "--scenario", "", "--out", str(tmp_path), "--quiet")
    assert code == 2 and "unknown scenario ''" in err


def test_log_size_estimate_matches_the_log():
    cfg = m.SimulatorConfig(log_decimation=2)
    samples = len(_simulator(log_decimation=2).run(3.0))
    assert samples <= scenarios.check_log_size(3.0, cfg) <= samples + 2
    with pytest.raises(scenarios.RunTooLarge, match="duration 1e\\+06 s"):
        scenarios.check_log_size(1e6, cfg)


def test_out_of_memory_is_an_error_message_not_a_traceback(capsys, monkeypatch, tmp_path):
    def no_memory(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(scenarios, "run_scenario", no_memory)
    code, _, err = run(capsys, "simulate", "--out", str(tmp_path), "--quiet", "--no-figures")
    assert code == 1 and "out of memory" in err and "Traceback" not in err
