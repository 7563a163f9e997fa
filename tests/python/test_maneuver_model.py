"""One ManeuverModel shared by many Controllers flies as independent controllers do."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import rk4

import manreg_core as mc


def test_controllers_sharing_a_model_fly_as_independent_ones():
    traj = mc.Trajectory.circle(center=np.array([0.0, 0.0, -1.0]), radius=0.25, speed=0.1)
    config = mc.ControllerConfig(time_source=mc.TimeSource.projection)
    model = mc.ManeuverModel(traj, config)
    shared = [mc.Controller(model), mc.Controller(model)]
    own = [mc.Controller(traj, config), mc.Controller(traj, config)]
    # One projector (one table) behind both shared controllers, two behind the others.
    projector = shared[0].projector
    assert shared[1].projector is projector
    assert own[1].projector is not own[0].projector
    vehicle = mc.VehicleParams()
    x = [np.asarray(traj.state(0.0), dtype=float) for _ in range(2)]
    x[0][:3] += [0.03, -0.02, 0.01]
    x[1][:3] += [-0.04, 0.03, 0.02]
    for k in range(100):
        t = 0.01 * k
        for i in range(2):
            a, b = shared[i].step(t, x[i]), own[i].step(t, x[i])
            assert a.tau == b.tau and a.lyapunov == b.lyapunov and a.status == b.status
            np.testing.assert_array_equal([a.command.thrust, a.command.roll, a.command.pitch,
                                           a.command.yaw_rate],
                                          [b.command.thrust, b.command.roll, b.command.pitch,
                                           b.command.yaw_rate])
            u = np.array([a.command.thrust, a.command.roll, a.command.pitch, a.command.yaw_rate])
            for _ in range(10):
                x[i] = rk4(vehicle, x[i], u, 1e-3)
    assert not np.allclose(x[0], x[1])


def test_maneuver_model_reads_and_validates():
    line = mc.Trajectory.line(start=np.array([0.0, 0.0, -1.0]), end=np.array([1.0, 0.0, -1.0]),
                              speed=0.5)
    model = mc.ManeuverModel(line)
    assert model.remaining_length(1.0) == pytest.approx(0.5, rel=1e-12)
    assert model.trajectory.duration == pytest.approx(2.0)
    assert model.config.time_source == mc.TimeSource.projection
    with pytest.raises(ValueError, match="max_thrust = -1"):
        mc.ManeuverModel(line, mc.ControllerConfig(max_thrust=-1.0))
