"""Vehicle, model, feedback linearization and the metric P against independent references."""

from __future__ import annotations

import enum

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

import manreg_core as mc


def paper_thrust_axis(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R e3 as printed in the paper, eq. (6)."""
    sr, cr, sp, cp, sy, cy = (np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch),
                              np.sin(yaw), np.cos(yaw))
    return np.array([sr * sy + cy * sp * cr, -sr * cy + sy * sp * cr, cr * cp])


def test_body_axis_and_rotation_follow_the_paper():
    rng = np.random.default_rng(1)
    for roll, pitch, yaw in rng.uniform(-1.4, 1.4, size=(200, 3)):
        R = mc.rotation_from_rpy(roll, pitch, yaw)
        np.testing.assert_allclose(R[:, 2], paper_thrust_axis(roll, pitch, yaw), atol=1e-15)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(mc.rpy_from_rotation(R), [roll, pitch, yaw], atol=1e-12)


def test_feedback_linearization_linearizes_the_reduced_model():
    vehicle = mc.VehicleParams()
    rng = np.random.default_rng(2)
    checked = 0
    while checked < 2000:
        mu = np.r_[rng.uniform(-4, 4, 2), rng.uniform(-5, 4), rng.uniform(-2, 2)]
        x = np.r_[rng.uniform(-2, 2, 6), rng.uniform(-7, 7)]
        u, status, applied = mc.feedback_linearize(vehicle, x[6], mu)
        if status != mc.Status.ok:
            continue  # a limit was active: covered below
        checked += 1
        dx = mc.reduced_dynamics(vehicle, x, u.as_array())
        # v' from the paper's eq. (6) with the command, independent of the C++ model.
        v_dot = np.array([0, 0, vehicle.gravity]) - u.thrust / vehicle.mass * paper_thrust_axis(
            u.roll, u.pitch, x[6])
        np.testing.assert_allclose(v_dot, mu[:3], atol=1e-12 * (1 + np.linalg.norm(mu)))
        np.testing.assert_allclose(dx[3:6], mu[:3], atol=1e-12 * (1 + np.linalg.norm(mu)))
        assert dx[6] == pytest.approx(mu[3], abs=1e-15)
        np.testing.assert_allclose(applied, mu, atol=1e-12 * (1 + np.linalg.norm(mu)))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=4, max_size=4),
       st.floats(-100, 100))
def test_clipped_commands_are_finite_and_within_limits(mu, yaw):
    vehicle = mc.VehicleParams()
    u, status, applied = mc.feedback_linearize(vehicle, yaw, np.array(mu))
    cmd = u.as_array()
    assert np.all(np.isfinite(cmd)) and np.all(np.isfinite(applied))
    assert vehicle.thrust_min * (1 - 1e-12) <= u.thrust <= vehicle.thrust_max * (1 + 1e-12)
    assert np.arccos(np.cos(u.roll) * np.cos(u.pitch)) <= vehicle.max_tilt + 1e-9
    np.testing.assert_allclose(mc.achieved_virtual_input(vehicle, yaw, u), applied,
                               atol=1e-9 * (1 + np.abs(applied).max()))
    if mu[2] >= vehicle.gravity:
        assert status & mc.Status.thrust_saturated_low


def test_non_finite_input_gives_hover_and_status():
    vehicle = mc.VehicleParams()
    u, status, applied = mc.feedback_linearize(vehicle, 0.0, np.array([np.nan, 0, 0, 0]))
    assert status == mc.Status.invalid_input
    assert u.thrust == pytest.approx(vehicle.hover_thrust)
    assert np.all(np.isfinite(applied))


def closed_loop_matrix(kp, kd, ki, kpsi):
    integral = any(k != 0 for k in ki)
    o = 3 if integral else 0
    A = np.zeros((7 + o, 7 + o))
    for i in range(3):
        p, v = o + i, o + 3 + i
        A[p, v] = 1.0
        A[v, p] = -kp[i]
        A[v, v] = -kd[i]
        if integral:
            A[i, p] = 1.0
            A[v, i] = -ki[i]
    A[o + 6, o + 6] = -kpsi
    return A


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.3, 80), min_size=3, max_size=3),
       st.lists(st.floats(0.2, 30), min_size=3, max_size=3),
       st.lists(st.floats(0.01, 0.95), min_size=3, max_size=3),
       st.floats(0.1, 20), st.booleans())
def test_metric_matches_scipy_lyapunov_solver(kp, kd, ki_fraction, kpsi, integral):
    ki = [f * p * d for f, p, d in zip(ki_fraction, kp, kd)] if integral else [0.0] * 3
    gains = mc.Gains(kp=kp, kd=kd, ki=ki, kpsi=kpsi)
    metric = mc.lyapunov_metric(gains)
    A = closed_loop_matrix(kp, kd, ki, kpsi)
    P_ref = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(A.shape[0]))
    np.testing.assert_allclose(metric.P_full, P_ref, rtol=1e-10, atol=1e-10 * np.abs(P_ref).max())
    assert np.linalg.eigvalsh(metric.P_full).min() > 0
    np.testing.assert_allclose(metric.W.T @ metric.W, metric.P_z, rtol=1e-12, atol=1e-14)


def test_axis_closed_forms_match_scipy():
    for kp, kd in [(12.5, 6.25), (39.0625, 12.5), (1.0, 0.1)]:
        A = np.array([[0, 1], [-kp, -kd]])
        np.testing.assert_allclose(mc.pd_axis_metric(kp, kd),
                                   scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(2)),
                                   rtol=1e-12)
    kp, kd, ki = 12.5, 6.25, 1.5625
    A = np.array([[0, 1, 0], [0, 0, 1], [-ki, -kp, -kd]])
    np.testing.assert_allclose(mc.pid_axis_metric(kp, kd, ki),
                               scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(3)), rtol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"kp": [1, -1, 1]}, "kp[1]"), ({"kd": [1, 1, 0]}, "kd[2]"),
     ({"ki": [100, 1, 1]}, "ki[0]"), ({"kpsi": -3.0}, "kpsi")],
)
def test_non_hurwitz_gains_raise_value_error_naming_the_gain(kwargs, name):
    with pytest.raises(ValueError, match=name.replace("[", r"\[").replace("]", r"\]")):
        mc.Gains(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"mass": 0.0}, "mass"), ({"motor_thrust_max": 0.01}, "motor_thrust_max"),
     ({"max_tilt": 3.0}, "max_tilt"), ({"gravity": float("nan")}, "gravity")],
)
def test_bad_vehicle_raises_value_error_naming_the_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        mc.VehicleParams(**kwargs)


def test_wrong_shapes_raise_type_error():
    vehicle = mc.VehicleParams()
    with pytest.raises(TypeError):
        mc.feedback_linearize(vehicle, 0.0, np.zeros(3))
    with pytest.raises(TypeError):
        mc.reduced_dynamics(vehicle, np.zeros(6), np.zeros(4))


def test_status_is_an_int_flag():
    assert issubclass(mc.Status, enum.IntFlag)
    combined = mc.Status.tilt_saturated | mc.Status.thrust_saturated_high
    assert combined & mc.Status.tilt_saturated
    assert not combined & mc.Status.invalid_input
