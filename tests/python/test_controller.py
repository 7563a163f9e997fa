"""Tracking and maneuver regulation from Python: same gains, different time source."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import rk4

import manreg_core as mc


def paper_circle():
    return mc.Trajectory.circle(center=np.array([0.0, 0.0, -1.0]), radius=0.25, speed=0.1)


def test_same_commands_on_the_reference():
    traj = paper_circle()
    track = mc.Controller(traj, mc.ControllerConfig(time_source=mc.TimeSource.clock))
    regulate = mc.Controller(traj, mc.ControllerConfig(time_source=mc.TimeSource.projection))
    for t in np.arange(0.0, 20.0, 0.05):
        z = traj.state(t)
        a, b = track.step(t, z), regulate.step(t, z)
        assert b.tau == pytest.approx(t, abs=1e-9)
        np.testing.assert_allclose(a.command.as_array(), b.command.as_array(), atol=1e-7)


def test_regulation_converges_from_an_offset_with_v_non_increasing():
    traj = paper_circle()
    config = mc.ControllerConfig(gains=mc.Gains.crazyflie_pd(), time_source=mc.TimeSource.projection)
    ctrl = mc.Controller(traj, config)
    x = traj.state(0.0) + np.array([0.03, -0.02, 0.02, 0.04, 0.0, -0.02, 0.1])
    values = []
    for k in range(3000):
        out = ctrl.step(k * 1e-3, x)
        assert out.status == mc.Status.ok
        values.append(out.lyapunov)
        x = rk4(config.vehicle, x, out.command.as_array(), 1e-3)
    values = np.array(values)
    assert np.all(np.diff(values) <= 1e-9 * values[:-1] + 1e-15)
    assert values[-1] < 1e-4 * values[0]


def test_config_errors_name_the_value():
    with pytest.raises(ValueError, match="integral_limit"):
        mc.ControllerConfig(integral_limit=np.array([1.0, -1.0, 1.0]))
    for bad in (-0.5, math.nan):
        with pytest.raises(ValueError, match=r"max_rewind = (-0.5|nan)"):
            mc.ControllerConfig(max_rewind=bad)
    assert mc.ControllerConfig(max_rewind=math.inf).max_rewind == math.inf
    for bad in (-0.01, math.inf):
        with pytest.raises(ValueError, match="arrival_radius"):
            mc.ControllerConfig(arrival_radius=bad)


def test_remaining_length_is_the_path_left():
    start, end = np.zeros(3), np.array([3.0, 1.0, -1.0])
    line = mc.Trajectory.line(start, end, 1.1, -0.4)
    ctrl = mc.Controller(line)
    T = line.duration
    length = float(np.linalg.norm(end - start))
    taus = np.linspace(0.0, T, 2001)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(line.states(taus)[:, :3], axis=0), axis=1))]
    for k in (0, 300, 1000, 1700, 2000):  # against a dense polyline of the curve
        assert ctrl.remaining_length(taus[k]) == pytest.approx(arc[-1] - arc[k], abs=1e-4)
    assert ctrl.remaining_length(0.0) == pytest.approx(length, rel=1e-4)
    assert ctrl.remaining_length(-1.0) == ctrl.remaining_length(0.0)
    assert ctrl.remaining_length(2.0 * T) == 0.0
    assert mc.Controller(paper_circle()).remaining_length(1.0) == 0.0  # periodic
    with pytest.raises(TypeError):
        mc.Controller(paper_circle()).step(0.0, np.zeros(6))


def test_bad_state_gives_hover_not_nan():
    ctrl = mc.Controller(paper_circle())
    out = ctrl.step(0.0, np.full(7, np.nan))
    assert out.status & mc.Status.invalid_input
    assert np.all(np.isfinite(out.command.as_array()))
    assert np.isfinite(out.tau)


def test_reset_with_the_state_arms_the_projection():
    # reset(t, z): the start-up's global projection at arming; the first step starts warm
    # from its answer, with the global first step's command.
    traj = paper_circle()
    z = traj.state(3.0) + np.array([0.02, -0.01, 0.0, 0.01, 0.0, 0.0, 0.0])
    cold = mc.Controller(traj, mc.ControllerConfig(time_source=mc.TimeSource.projection))
    armed = mc.Controller(traj, mc.ControllerConfig(time_source=mc.TimeSource.projection))
    assert armed.reset(1.0, z) == mc.Status.ok
    cold.reset(1.0)
    a, b = cold.step(1.0, z), armed.step(1.0, z)
    assert b.projection.status != mc.ProjectionStatus.fell_back_to_global
    assert b.projection.tau == pytest.approx(a.projection.tau, abs=1e-6)
    np.testing.assert_allclose(b.command.as_array(), a.command.as_array(), atol=1e-6)
    assert armed.reset(0.0, np.full(7, np.nan)) == mc.Status.invalid_input
    with pytest.raises(ValueError, match="7 entries"):
        armed.reset(0.0, np.zeros(3))
