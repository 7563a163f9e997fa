"""manreg's controller flown in rotorpy (a peer simulator with its own vehicle, motors and
attitude loop) through the adapter: frames, and the paper's hold-circle."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rotorpy")
pytest.importorskip("scipy")

import manreg_core as m  # noqa: E402
from manreg_core import rotorpy_adapter as ra  # noqa: E402
from manreg_core import scenarios  # noqa: E402


def test_frames_round_trip() -> None:
    from scipy.spatial.transform import Rotation

    # a z-up state: 10 degrees of yaw counter-clockwise (seen from above), nose up 5 degrees
    R_enu = Rotation.from_euler("ZYX", [10, -5, 3], degrees=True)
    state = {"x": np.array([1.0, 2.0, 3.0]), "v": np.array([0.1, 0.2, 0.3]), "q": R_enu.as_quat()}
    z, R_ned = ra.ned_state(state)
    assert np.allclose(z[:3], [1.0, -2.0, -3.0]) and np.allclose(z[3:6], [0.1, -0.2, -0.3])
    assert z[6] == pytest.approx(math.radians(-10))  # NED yaw: clockwise positive
    assert np.allclose(R_ned, np.array(m.rotation_from_rpy(math.radians(3), math.radians(5), math.radians(-10))))
    # the desired attitude keeps manreg's thrust axis and takes the yaw setpoint's heading
    R = ra.desired_attitude_ned(0.1, -0.2, 0.3, 0.3)
    assert np.allclose(R, np.array(m.rotation_from_rpy(0.1, -0.2, 0.3)), atol=1e-12)
    R2 = ra.desired_attitude_ned(0.1, -0.2, 0.3, 1.0)
    assert np.allclose(R2[:, 2], R[:, 2], atol=1e-12)
    assert np.allclose(R2.T @ R2, np.eye(3), atol=1e-12)


def _fly_hold_circle(controller: str, hold: float = 3.0, after: float = 3.0):
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    traj = scenarios.get_scenario("circle").build().trajectory  # the paper's: r 0.25 m, 0.1 m/s
    p0_ned = np.asarray(traj.state(0.0)[:3])
    p0 = ra.W @ p0_ned
    rest = {"x": p0.copy(), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
            "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, 1788.53)}
    vehicle = Multirotor(quad_params, initial_state=rest, control_abstraction="cmd_ctatt")
    ctrl = ra.ManregController(traj, controller, vehicle=ra.vehicle_from_rotorpy(quad_params))
    dt = 0.01
    state = dict(rest)
    speeds, points = [], []
    for k in range(int((hold + after) / dt)):
        t = k * dt
        cmd = ctrl.update(t, state, None)
        assert np.isfinite(cmd["cmd_thrust"]) and np.all(np.isfinite(cmd["cmd_q"]))
        if t < hold:  # held by a hand at p_d(0): the controller runs, the vehicle stays
            continue
        state = vehicle.step(state, cmd, dt)
        speeds.append(float(np.linalg.norm(state["v"])))
        points.append(ra.W @ state["x"])
    path = scenarios.trajectory_path(traj, 0.005)
    from manreg_core.metrics import distance_to_path

    return np.array(speeds), distance_to_path(np.array(points), path)


def test_hold_circle_in_rotorpy() -> None:
    mr_speed, mr_dist = _fly_hold_circle("maneuver-regulation")
    tr_speed, tr_dist = _fly_hold_circle("tracking")
    print(f"peak speed after release: maneuver regulation {mr_speed.max():.3f} m/s, "
          f"tracking {tr_speed.max():.3f} m/s; largest distance to the path "
          f"{mr_dist.max():.3f} m, {tr_dist.max():.3f} m")
    # the paper's Fig. 2: after the release, tracking rushes to where its clock went
    # (0.3 m along the circle), maneuver regulation carries on from where it was held
    assert mr_speed.max() < 0.25, mr_speed.max()
    assert tr_speed.max() > 2.0 * mr_speed.max(), (tr_speed.max(), mr_speed.max())
    assert mr_dist.max() < 0.05
    assert mr_dist[-100:].max() < 0.02
    assert tr_dist.max() > 3.0 * max(mr_dist.max(), 0.005)  # tracking cuts across to catch up
