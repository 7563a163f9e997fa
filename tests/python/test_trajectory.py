"""Trajectory bindings: derivatives against finite differences, flatness against the
physics, the Crazyswarm figure8 file, the spline against scipy, and argument checking."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import make_interp_spline

import manreg_core as m

FIGURE8 = "crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"
G = 9.81


def fd(f, taus: np.ndarray, h: float) -> np.ndarray:
    """Fourth-order central difference of a vectorized f(taus) -> (N, k)."""
    return (f(taus - 2 * h) - f(taus + 2 * h) + 8 * (f(taus + h) - f(taus - h))) / (12 * h)


def interior_taus(traj: m.Trajectory, per_piece: int = 4) -> np.ndarray:
    """Taus away from the joints, so that a stencil never crosses one."""
    if traj.piece_count == 0:
        return np.linspace(0.01, 0.99, 25) * traj.duration
    starts = np.concatenate([[0.0], np.cumsum(traj.piece_durations)[:-1]])
    fracs = np.linspace(0.15, 0.85, per_piece)
    return (starts[:, None] + traj.piece_durations[:, None] * fracs[None, :]).ravel()


def flat_rows(traj: m.Trajectory, taus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[p, v, a, j, yaw, yaw_rate] and its claimed derivative [v, a, j, s, yaw_rate, yaw_accel]."""
    lo, hi = [], []
    for tau in np.atleast_1d(taus):
        f = traj.evaluate(float(tau))
        lo.append(np.concatenate([f.p, f.v, f.a, f.j, [f.yaw, f.yaw_rate]]))
        hi.append(np.concatenate([f.v, f.a, f.j, f.s, [f.yaw_rate, f.yaw_accel]]))
    return np.array(lo), np.array(hi)


@pytest.fixture(scope="module")
def figure8(crazyswarm_dir: Path) -> m.Trajectory:
    return m.Trajectory.from_crazyswarm_csv(crazyswarm_dir / FIGURE8)


def sampled() -> m.Trajectory:
    t = np.cumsum(np.r_[0.2, np.full(14, 0.3)]) + 0.05 * np.sin(np.arange(15))
    pos = np.c_[np.sin(t), 0.5 * np.cos(1.3 * t), -1.0 - 0.2 * t]
    return m.Trajectory.from_samples(t, pos, 0.4 * np.sin(t))


def every_kind(figure8: m.Trajectory) -> list[m.Trajectory]:
    return [
        m.Trajectory.circle(center=np.array([0.1, -0.2, -1.0]), radius=0.5, speed=0.8, yaw=0.3),
        m.Trajectory.line(start=np.zeros(3), end=np.array([1.0, 2.0, -0.5]), speed=0.7),
        m.Trajectory.lemniscate(center=np.array([0, 0, -1.0]), half_length_x=1.0,
                                half_width_y=0.6, period=6.0, yaw=0.2),
        m.Trajectory.turn(start=np.array([0.5, 0, -1.0]), heading=0.0, turn_angle=math.pi / 2,
                          speed=0.2, leg_in=1.0, leg_out=1.0, corner_radius=0.2, ramp_time=2.0),
        figure8,
        sampled(),
    ]


def test_state_jets_match_finite_differences(figure8: m.Trajectory) -> None:
    for traj in every_kind(figure8):
        taus = interior_taus(traj)
        h = 1e-3 * min(1.0, traj.duration, *(traj.piece_durations if traj.piece_count else [1]))
        z, dz, ddz = traj.state_jets(taus)
        np.testing.assert_allclose(traj.states(taus), z, rtol=0, atol=0)
        scale = 1 + max(np.abs(dz).max(), np.abs(ddz).max())
        np.testing.assert_allclose(fd(lambda s: traj.states(s), taus, h), dz, atol=1e-7 * scale)
        np.testing.assert_allclose(fd(lambda s: traj.state_jets(s)[1], taus, h), ddz,
                                   atol=1e-7 * scale)
        lo_fd = fd(lambda s: flat_rows(traj, s)[0], taus, h)
        hi = flat_rows(traj, taus)[1]
        np.testing.assert_allclose(lo_fd, hi, atol=1e-6 * (1 + np.abs(hi).max()))


def test_inputs_follow_flatness(figure8: m.Trajectory) -> None:
    vehicle = m.VehicleParams()
    for traj in every_kind(figure8):
        taus = np.linspace(0, traj.duration, 37)
        u = traj.inputs(vehicle, taus)
        z, dz, _ = traj.state_jets(taus)
        acc = dz[:, 3:6]
        # Thrust balances g e3 - a; the thrust axis -R e3 points along (g e3 - a).
        thrust_vec = vehicle.mass * (np.array([0, 0, G])[None, :] - acc)
        np.testing.assert_allclose(u[:, 0], np.linalg.norm(thrust_vec, axis=1), rtol=1e-12)
        np.testing.assert_allclose(u[:, 3], dz[:, 6], atol=1e-12)
        for i, tau in enumerate(taus):
            one = traj.input(vehicle, float(tau))
            np.testing.assert_allclose(one.as_array(), u[i], rtol=0, atol=0)
            x_dot = m.reduced_dynamics(vehicle, z[i], u[i])
            np.testing.assert_allclose(x_dot, dz[i], atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    cx=st.floats(-5, 5), cy=st.floats(-5, 5), cz=st.floats(-3, 0),
    radius=st.floats(0.05, 5.0), speed=st.floats(0.01, 3.0),
    phase=st.floats(-10, 10), direction=st.sampled_from([1, -1]),
    tau=st.floats(-100, 100),
)
def test_circle_properties(cx, cy, cz, radius, speed, phase, direction, tau) -> None:
    c = np.array([cx, cy, cz])
    traj = m.Trajectory.circle(center=c, radius=radius, speed=speed, yaw=0.1, phase=phase,
                               direction=direction)
    assert traj.kind == m.TrajectoryKind.circle
    assert traj.periodic
    assert traj.duration == pytest.approx(2 * math.pi * radius / speed, rel=1e-12)
    f = traj.evaluate(tau)
    a = phase + direction * speed / radius * tau
    np.testing.assert_allclose(f.p, c + radius * np.array([math.cos(a), math.sin(a), 0]),
                               atol=1e-9 * (1 + radius))
    assert np.linalg.norm(f.v) == pytest.approx(speed, rel=1e-9)
    assert np.linalg.norm(f.a) == pytest.approx(speed**2 / radius, rel=1e-9)
    assert np.linalg.norm(f.s) == pytest.approx(speed**4 / radius**3, rel=1e-9)
    # Clockwise seen from above (NED, z down) for +1: (p - c) x v along +z.
    assert direction * np.cross(f.p - c, f.v)[2] > 0
    z1 = traj.state(tau)
    z2 = traj.state(tau + 3 * traj.duration)
    np.testing.assert_allclose(z1, z2, atol=1e-7 * (1 + radius + speed))
    h = 1e-4 * radius / speed
    dz = fd(lambda s: traj.states(s), np.array([tau]), h)
    np.testing.assert_allclose(dz, traj.state_jets([tau])[1], atol=1e-6 * (1 + speed))


def test_figure8_file_facts(figure8: m.Trajectory, crazyswarm_dir: Path) -> None:
    assert figure8.kind == m.TrajectoryKind.piecewise_polynomial
    assert not figure8.periodic
    assert figure8.piece_count == 10
    assert abs(figure8.duration - 7.283185) < 1e-9
    # The file itself, read with numpy: NED is (x, -y, -z, -yaw), powers 8 and 9 are zero.
    raw = np.genfromtxt(crazyswarm_dir / FIGURE8, delimiter=",", skip_header=1)[:, :33]
    np.testing.assert_allclose(figure8.piece_durations, raw[:, 0], rtol=0, atol=0)
    coeffs = figure8.piece_coefficients
    assert coeffs.shape == (10, 4, 10)
    sign = np.array([1.0, -1.0, -1.0, -1.0])
    expected = sign[None, :, None] * raw[:, 1:].reshape(10, 4, 8)
    np.testing.assert_array_equal(coeffs[:, :, :8], expected)
    assert not coeffs[:, :, 8:].any()
    # Facts measured in the data README.
    taus = np.linspace(0, figure8.duration, 20001)
    z = figure8.states(taus)
    speed = np.linalg.norm(z[:, 3:6], axis=1)
    assert speed.max() == pytest.approx(1.22, abs=0.01)
    assert np.abs(z[:, 2]).max() == 0.0
    length = np.linalg.norm(np.diff(z[:, :3], axis=0), axis=1).sum()
    assert length == pytest.approx(6.13, abs=0.01)
    assert np.linalg.norm(figure8.state(3.64)[:3]) < 0.01
    np.testing.assert_allclose(figure8.state(0.0), np.zeros(7), atol=1e-12)
    # Offset is added after the frame change.
    shifted = m.Trajectory.from_crazyswarm_csv(str(crazyswarm_dir / FIGURE8),
                                               offset_ned=np.array([1.0, 2.0, -1.0]))
    np.testing.assert_allclose(shifted.states(taus)[:, :3] - z[:, :3],
                               np.tile([1.0, 2.0, -1.0], (len(taus), 1)), atol=1e-12)


def test_every_data_file_loads(crazyswarm_dir: Path) -> None:
    files = sorted(crazyswarm_dir.glob("*.csv"))
    assert len(files) >= 100
    jumps = 0
    for path in files:
        if "traj0" in path.name:  # Crazyswarm2's multi_trajectory traj0 jumps 0.35 m once
            with pytest.raises(ValueError, match="0.348 m from where piece"):
                m.Trajectory.from_crazyswarm_csv(path)
            jumps += 1
        traj = m.Trajectory.from_crazyswarm_csv(path, max_gap=math.inf if "traj0" in path.name else 1e-3)
        z, dz, ddz = traj.state_jets(np.linspace(0, traj.duration, 50))
        assert np.isfinite(z).all() and np.isfinite(dz).all() and np.isfinite(ddz).all(), path
    assert jumps == 2


def test_spline_matches_scipy_not_a_knot() -> None:
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.1, 0.5, 30)) - 1.0
    pos = rng.normal(size=(30, 3))
    yaw = np.cumsum(rng.uniform(-0.5, 0.5, 30))
    traj = m.Trajectory.from_samples(times=t, positions=pos, yaw=yaw)
    assert traj.piece_count == 30 - 5
    assert traj.duration == pytest.approx(t[-1] - t[0], rel=1e-14)
    ref = make_interp_spline(t, np.c_[pos, yaw], k=5)  # default: not-a-knot
    x = np.linspace(t[0], t[-1], 301)
    taus = x - t[0]
    z, dz, ddz = traj.state_jets(taus)
    def close(ours: np.ndarray, theirs: np.ndarray, tol: float) -> None:
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=tol * (1 + np.abs(theirs).max()))

    close(z[:, :3], ref(x)[:, :3], 1e-10)
    close(z[:, 6], ref(x)[:, 3], 1e-10)
    close(dz[:, :3], ref(x, 1)[:, :3], 1e-10)
    close(dz[:, 6], ref(x, 1)[:, 3], 1e-10)
    close(ddz[:, :3], ref(x, 2)[:, :3], 1e-9)
    close(ddz[:, 3:6], ref(x, 3)[:, :3], 1e-9)
    close(ddz[:, 6], ref(x, 2)[:, 3], 1e-9)
    snap = np.array([traj.evaluate(float(tau)).s for tau in taus])
    close(snap, ref(x, 4)[:, :3], 1e-8)
    # Through every sample.
    np.testing.assert_allclose(traj.states(t - t[0])[:, :3], pos, atol=1e-12)
    # Yaw without samples is zero; wrapped yaw samples are unwrapped first.
    assert not m.Trajectory.from_samples(t, pos).states(taus)[:, 6].any()
    spin = np.angle(np.exp(1j * 1.5 * t))
    spun = m.Trajectory.from_samples(t, pos, spin)
    np.testing.assert_allclose(spun.states(taus)[:, 6], 1.5 * x - 1.5 * t[0] + spin[0], atol=1e-9)


def test_finite_curves_hold_at_rest() -> None:
    traj = m.Trajectory.line(start=np.array([0, 0, -1.0]), end=np.array([3.0, 4.0, -1.0]),
                             speed=2.0, yaw=0.5)
    assert traj.duration == pytest.approx(2.5)
    z, dz, ddz = traj.state_jets(np.array([-1.0, 10.0]))
    np.testing.assert_allclose(z[0], [0, 0, -1, 0, 0, 0, 0.5])
    np.testing.assert_allclose(z[1], [3, 4, -1, 0, 0, 0, 0.5])
    assert not dz.any() and not ddz.any()
    assert np.isfinite(traj.states(np.array([np.nan, np.inf, -np.inf]))).all()


def test_piecewise_polynomial_roundtrip(figure8: m.Trajectory) -> None:
    again = m.Trajectory.piecewise_polynomial(figure8.piece_durations,
                                              figure8.piece_coefficients[:, :, :8])
    taus = np.linspace(-1, 9, 200)
    np.testing.assert_array_equal(again.states(taus), figure8.states(taus))
    loop = m.Trajectory.piecewise_polynomial(figure8.piece_durations,
                                             figure8.piece_coefficients.ravel(), periodic=True)
    assert loop.periodic
    np.testing.assert_allclose(loop.states(taus + loop.duration), loop.states(taus), atol=1e-9)
    with pytest.raises(ValueError, match="does not close"):
        m.Trajectory.piecewise_polynomial([1.0], np.array([[[0, 1.0], [0, 0], [0, 0], [0, 0]]]),
                                          periodic=True)


def test_wrong_shapes_raise(figure8: m.Trajectory) -> None:
    with pytest.raises(TypeError):
        m.Trajectory.circle(center=np.zeros(2), radius=1.0, speed=1.0)
    with pytest.raises(TypeError):
        m.Trajectory.line(start="origin", end=np.ones(3), speed=1.0)
    with pytest.raises(ValueError, match="taus"):
        figure8.states(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="taus"):
        figure8.state_jets(np.float64(1.0))
    with pytest.raises(ValueError, match="taus"):
        figure8.inputs(m.VehicleParams(), np.zeros((1, 1)))
    t = np.arange(8.0)
    with pytest.raises(ValueError, match="positions"):
        m.Trajectory.from_samples(t, np.zeros((8, 2)))
    with pytest.raises(ValueError, match="positions"):
        m.Trajectory.from_samples(t, np.zeros((7, 3)))
    with pytest.raises(ValueError, match="yaw"):
        m.Trajectory.from_samples(t, np.zeros((8, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="coefficients"):
        m.Trajectory.piecewise_polynomial([1.0], np.zeros((1, 3, 10)))
    with pytest.raises(ValueError, match="coefficients"):
        m.Trajectory.piecewise_polynomial([1.0], np.zeros((1, 4, 11)))
    with pytest.raises(ValueError, match="coefficients"):
        m.Trajectory.piecewise_polynomial([1.0, 1.0], np.zeros(40))
    with pytest.raises(ValueError, match="durations"):
        m.Trajectory.piecewise_polynomial(np.ones((1, 1)), np.zeros((1, 4, 10)))


@pytest.mark.parametrize(
    ("build", "name"),
    [
        (lambda: m.Trajectory.circle(np.zeros(3), radius=0.0, speed=1.0), "radius"),
        (lambda: m.Trajectory.circle(np.zeros(3), radius=1.0, speed=-1.0), "speed"),
        (lambda: m.Trajectory.circle(np.zeros(3), 1.0, 1.0, direction=0), "direction"),
        (lambda: m.Trajectory.circle(np.array([np.nan, 0, 0]), 1.0, 1.0), "center"),
        (lambda: m.Trajectory.line(np.zeros(3), np.zeros(3), 1.0), "end"),
        (lambda: m.Trajectory.lemniscate(np.zeros(3), 1.0, 1.0, period=0.0), "period"),
        (lambda: m.Trajectory.lemniscate(np.zeros(3), -1.0, 1.0, 1.0), "half_length_x"),
        (lambda: m.Trajectory.turn(np.zeros(3), 0.0, 0.0, 1.0, 5, 5, 1, 1), "turn_angle"),
        (lambda: m.Trajectory.turn(np.zeros(3), 0.0, 1.0, 1.0, 0.5, 5, 1, 1), "leg_in"),
        (lambda: m.Trajectory.turn(np.zeros(3), 0.0, 1.0, 1.0, 5, 0.5, 1, 1), "leg_out"),
        (lambda: m.Trajectory.turn(np.zeros(3), 0.0, 1.0, 1.0, 5, 5, 1, ramp_time=0), "ramp_time"),
        (lambda: m.Trajectory.turn(np.zeros(3), 0.0, 1.0, 1.0, 5, 5, corner_radius=-1,
                                   ramp_time=1), "corner_radius"),
        (lambda: m.Trajectory.from_samples(np.arange(5.0), np.zeros((5, 3))), "times"),
        (lambda: m.Trajectory.from_samples(np.r_[0, 1, 1, 2, 3, 4.0], np.zeros((6, 3))), "times"),
        (lambda: m.Trajectory.piecewise_polynomial([0.0], np.zeros((1, 4, 10))), "durations"),
        (lambda: m.Trajectory.piecewise_polynomial([1.0], np.full((1, 4, 10), np.inf)),
         "coefficients"),
        (lambda: m.Trajectory.from_crazyswarm_text("duration\n1,2,3\n"), "line 2 has 3 numbers"),
        (lambda: m.Trajectory.from_crazyswarm_text("d\n" + "1," * 32 + "x\n"), "'x'"),
        (lambda: m.Trajectory.from_crazyswarm_text("d\n1" + ",0" * 32 + "\n1,0.5" + ",0" * 31 + "\n"),
         "piece 2 starts 0.5 m from where piece 1 ends"),
        (lambda: m.Trajectory.from_crazyswarm_text("d\n" + "1," * 32 + "0\n", max_gap=-1.0),
         "max_gap = -1"),
        (lambda: m.Trajectory.from_crazyswarm_csv(Path("/no/such/file.csv")), "/no/such/file.csv"),
    ],
)
def test_invalid_parameters_name_themselves(build, name: str) -> None:
    with pytest.raises(ValueError, match=name.replace("(", r"\(")):
        build()


def test_repr_and_kind(figure8: m.Trajectory) -> None:
    assert repr(figure8).startswith("Trajectory(kind=piecewise_polynomial")
    assert "pieces=10" in repr(figure8)
    circle = m.Trajectory.circle(np.zeros(3), 1.0, 1.0)
    assert "kind=circle" in repr(circle) and "periodic=True" in repr(circle)
    assert m.Trajectory.lemniscate(np.zeros(3), 1, 1, 1).kind == m.TrajectoryKind.lemniscate
    assert circle.piece_count == 0
    assert circle.piece_durations.shape == (0,)
    assert circle.piece_coefficients.shape == (0, 4, 10)
    assert "FlatOutput(p=" in repr(circle.evaluate(0.0))


# --- started late, reference body rates --------------------------------------------------


def polynomial_states(traj: m.Trajectory, taus: np.ndarray) -> np.ndarray:
    """[p, v, yaw] (N, 7) from the pieces' coefficients with numpy's polyval."""
    from numpy.polynomial import polynomial as P

    breaks = np.concatenate([[0.0], np.cumsum(traj.piece_durations)])
    coeffs = traj.piece_coefficients
    out = np.empty((taus.size, 7))
    for row, tau in enumerate(taus):
        i = int(np.clip(np.searchsorted(breaks, tau, side="right") - 1, 0, traj.piece_count - 1))
        s = tau - breaks[i]
        for ch in range(3):
            out[row, ch] = P.polyval(s, coeffs[i, ch])
            out[row, 3 + ch] = P.polyval(s, P.polyder(coeffs[i, ch]))
        out[row, 6] = P.polyval(s, coeffs[i, 3])
    return out


@pytest.mark.parametrize("tau0", [0.0, 0.35, 1.05, 2.2, 5.5])
def test_starting_at_is_the_original_polynomials_later(figure8: m.Trajectory, tau0: float) -> None:
    late = figure8.starting_at(tau0)
    assert late.duration == pytest.approx(figure8.duration - tau0, abs=1e-12)
    taus = np.linspace(0.0, late.duration, 701)
    want = polynomial_states(figure8, taus + tau0)
    np.testing.assert_allclose(late.states(taus), want, rtol=0, atol=1e-10)
    np.testing.assert_allclose(polynomial_states(late, taus), want, rtol=0, atol=1e-10)


def test_starting_at_a_circle_or_a_periodic_curve_keeps_the_period() -> None:
    circle = m.Trajectory.circle([0.0, 0.0, -1.0], 0.5, 0.7, 0.1, 0.2, -1)
    late = circle.starting_at(1.3)
    taus = np.linspace(-3.0, 9.0, 97)
    np.testing.assert_allclose(late.states(taus), circle.states(taus + 1.3), atol=1e-12)
    assert late.periodic and late.duration == pytest.approx(circle.duration)
    with pytest.raises(ValueError, match="tau0"):
        m.Trajectory.lemniscate([0.0, 0.0, -1.0], 1.0, 0.5, 5.0).starting_at(1.0)


def test_starting_at_refuses_a_tau0_beyond_the_end(figure8: m.Trajectory) -> None:
    for bad in (-0.5, figure8.duration, math.nan):
        with pytest.raises(ValueError, match="tau0"):
            figure8.starting_at(bad)


def reference_attitudes(traj: m.Trajectory, vehicle: m.VehicleParams, taus: np.ndarray) -> np.ndarray:
    u = traj.inputs(vehicle, taus)
    yaw = traj.states(taus)[:, 6]
    return np.array([np.asarray(m.rotation_from_rpy(r, p, y)) for r, p, y in zip(u[:, 1], u[:, 2], yaw)])


def test_body_rates_are_the_rate_of_the_reference_attitude(figure8: m.Trajectory) -> None:
    """omega = vee(R^T R') with R' a central difference of the reference attitudes."""
    vehicle = m.VehicleParams()
    spinning = m.Trajectory.piecewise_polynomial([2.0], _spinning_coefficients())
    for traj in (figure8, spinning):
        taus = interior_taus(traj)
        h = 1e-5
        R = reference_attitudes(traj, vehicle, taus)
        dR = (reference_attitudes(traj, vehicle, taus + h) - reference_attitudes(traj, vehicle, taus - h)) / (2 * h)
        W = np.einsum("nji,njk->nik", R, dR)
        fd_rates = 0.5 * np.stack([W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0],
                                   W[:, 1, 0] - W[:, 0, 1]], axis=1)
        exact = traj.body_rates(vehicle, taus)
        assert np.max(np.abs(exact)) > 0.3
        np.testing.assert_allclose(exact, fd_rates, rtol=0, atol=1e-7 * (1 + np.max(np.abs(fd_rates))))
        for i in (0, len(taus) // 2):
            assert np.array_equal(traj.body_rate(vehicle, float(taus[i])), exact[i])


def _spinning_coefficients() -> np.ndarray:
    c = np.zeros((1, 4, 6))
    c[0, 0, [0, 3, 4]] = [0.2, 0.3, -0.05]
    c[0, 1, [2, 5]] = [-0.4, 0.02]
    c[0, 2, [0, 3]] = [-1.0, 0.2]
    c[0, 3, [1, 2]] = [0.5, 0.2]
    return c


def test_rigid_body_state_is_on_the_reference(figure8: m.Trajectory) -> None:
    vehicle = m.VehicleParams()
    for tau in (0.0, 1.7, 4.2):
        x = figure8.rigid_body_state(vehicle, tau)
        z = np.asarray(figure8.state(tau))
        assert np.array_equal(x.p, z[:3]) and np.array_equal(x.v, z[3:6])
        u = figure8.input(vehicle, tau)
        assert np.allclose(x.R, m.rotation_from_rpy(u.roll, u.pitch, z[6]), atol=0)
        assert np.array_equal(x.omega, figure8.body_rate(vehicle, tau))
