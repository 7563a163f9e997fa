"""Projector bindings against an independent oracle: a dense grid of the curve, then
scipy's bounded scalar minimizer on the cost computed here from P."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

import manreg_core as m

FIGURE8 = "crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"


def wrap(a):
    return np.remainder(np.asarray(a) + np.pi, 2.0 * np.pi) - np.pi


def oracle_costs(P: np.ndarray, z: np.ndarray, states: np.ndarray) -> np.ndarray:
    e = z[None, :] - states
    e[:, 6] = wrap(e[:, 6])
    return np.einsum("ni,ij,nj->n", e, P, e)


def oracle(traj, P: np.ndarray, z: np.ndarray, samples: int = 20000):
    """(tau, cost) of the global minimum: best of a dense grid, refined by scipy."""
    T = traj.duration
    periodic = traj.periodic
    taus = np.linspace(0.0, T, samples, endpoint=not periodic)
    h = taus[1] - taus[0]
    costs = oracle_costs(P, z, traj.states(taus))
    best_tau, best_cost = 0.0, math.inf
    # Refine the few best local minima of the grid.
    left = np.roll(costs, 1) if periodic else np.concatenate([[np.inf], costs[:-1]])
    right = np.roll(costs, -1) if periodic else np.concatenate([costs[1:], [np.inf]])
    minima = np.flatnonzero((costs <= left) & (costs < right))
    if minima.size == 0:
        minima = np.array([int(np.argmin(costs))])
    for i in minima[np.argsort(costs[minima])][:4]:
        lo, hi = taus[i] - h, taus[i] + h
        if not periodic:
            lo, hi = max(lo, 0.0), min(hi, T)

        def f(tau):
            return float(oracle_costs(P, z, traj.state(tau)[None, :])[0])

        r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
        for tau, cost in ((r.x, r.fun), (lo, f(lo)), (hi, f(hi))):
            if cost < best_cost:
                best_tau, best_cost = float(tau), float(cost)
    return best_tau, best_cost


def cyclic(a: float, b: float, T: float, periodic: bool) -> float:
    d = abs(a - b)
    if periodic:
        d = math.fmod(d, T)
        d = min(d, T - d)
    return d


@pytest.fixture(scope="module")
def P() -> np.ndarray:
    return np.array(m.lyapunov_metric(m.Gains.crazyflie_pd()).P_z)


def trajectories(crazyswarm_dir):
    return {
        "circle": m.Trajectory.circle(np.array([0.5, -0.2, -1.0]), 1.2, 0.9, 0.3),
        "lemniscate": m.Trajectory.lemniscate(np.array([0.0, 0.0, -1.0]), 1.5, 0.8, 8.0),
        "line": m.Trajectory.line(np.zeros(3), np.array([3.0, 1.0, -1.0]), 1.1, -0.4),
        "turn": m.Trajectory.turn(np.array([0.0, 0.0, -1.0]), 0.3, 0.5 * np.pi, 1.0, 3.0, 3.0,
                                  0.5, 1.0, 0.2),
        "figure8": m.Trajectory.from_crazyswarm_csv(str(crazyswarm_dir / FIGURE8)),
    }


@pytest.mark.parametrize("name", ["circle", "lemniscate", "line", "turn", "figure8"])
def test_global_matches_the_scipy_oracle(name, P, crazyswarm_dir):
    traj = trajectories(crazyswarm_dir)[name]
    proj = m.Projector(traj, P)
    rng = np.random.default_rng(7)
    T = traj.duration
    for k in range(30):
        z = traj.state(rng.uniform(0.0, T))
        scale = (0.02, 0.2, 1.0)[k % 3]
        z[:6] += scale * rng.uniform(-1.0, 1.0, 6)
        z[6] += rng.uniform(-np.pi, np.pi)
        tau, cost = oracle(traj, P, z)
        r = proj.project_global(z)
        assert r.cost <= cost * (1.0 + 1e-9) + 1e-15, (k, r, tau, cost)
        # The reported cost is the cost at the reported tau.
        assert r.cost == pytest.approx(proj.cost(z, r.tau), rel=1e-12, abs=1e-15)
        assert r.cost == pytest.approx(
            oracle_costs(P, z, traj.state(r.tau)[None, :])[0], rel=1e-12, abs=1e-15)
        if r.cost < cost * (1.0 - 1e-9):
            continue  # scipy stopped short (flat cost): nothing to compare tau against
        # Where the minimum is not flat, the same tau (scipy resolves it to ~1e-8 s).
        h = 1e-4
        curvature = (proj.cost(z, tau + h) + proj.cost(z, tau - h) - 2 * cost) / h**2
        if curvature > 1e-2 and r.status == m.ProjectionStatus.converged:
            assert cyclic(r.tau, tau, T, traj.periodic) < 1e-6, (k, r, tau)


@pytest.mark.parametrize("name", ["circle", "lemniscate", "line", "turn", "figure8"])
@pytest.mark.parametrize("hysteresis_cost", [0.0, 0.01])
def test_global_is_never_worse_than_a_dense_grid(name, hysteresis_cost, crazyswarm_dir):
    """Queries from 3 mm to 3 m off the curve, with and without a hint: the global answer
    costs no more than the best of 40,000 samples (plus the branch hysteresis, with a hint).
    Guards the pruned scan: skipping blocks of the table on their distance bound."""
    traj = trajectories(crazyswarm_dir)[name]
    P = np.array(m.lyapunov_metric(m.Gains()).P_z)
    proj = m.Projector(traj, P, m.ProjectorOptions(hysteresis_cost=hysteresis_cost))
    rng = np.random.default_rng(5)
    T = traj.duration
    states = traj.states(np.linspace(0.0, T, 40000, endpoint=not traj.periodic))
    for k in range(300):
        z = traj.state(rng.uniform(0.0, T)) + (0.003, 0.03, 0.3, 1.0, 3.0)[k % 5] * rng.normal(size=7)
        hinted = k % 2 == 1
        r = proj.project_global(z, rng.uniform(0.0, T)) if hinted else proj.project_global(z)
        grid = oracle_costs(P, z, states).min()
        assert r.cost <= grid * (1.0 + 1e-9) + 1e-15 + (hysteresis_cost if hinted else 0.0), (k, r, grid)


@pytest.mark.parametrize("name", ["line", "turn", "figure8"])
def test_project_after_is_the_best_point_after_tau_min(name, crazyswarm_dir):
    """The restricted search against a dense grid of [tau_min, T] (and tau_min itself): its
    answer lies in the range and costs no more than the grid's best there; where the range
    holds the whole curve's minimum, it finds that one. Queries are drawn near the curve
    and near the figure8's rest end, where the restriction binds."""
    traj = trajectories(crazyswarm_dir)[name]
    P = np.array(m.lyapunov_metric(m.Gains()).P_z)
    proj = m.Projector(traj, P)
    rng = np.random.default_rng(13)
    T = traj.duration
    taus = np.linspace(0.0, T, 40000)
    states = traj.states(taus)
    restricted = 0
    for k in range(400):
        near = rng.uniform(0.0, T) if k % 2 else rng.choice([0.02, T - 0.02]) * np.ones(1)[0]
        z = traj.state(near) + (0.003, 0.03, 0.3)[k % 3] * rng.normal(size=7)
        tau_min = rng.uniform(0.0, T)
        whole = proj.project_global(z)
        r = proj.project_after(z, tau_min)
        assert tau_min <= r.tau <= T, (k, r, tau_min)
        costs = oracle_costs(P, z, states[taus >= tau_min])
        edge = oracle_costs(P, z, traj.state(tau_min)[None, :])[0]
        best = min(costs.min(), edge) if costs.size else edge
        assert r.cost <= best * (1.0 + 1e-9) + 1e-15, (k, r, tau_min, best)
        assert r.cost == pytest.approx(proj.cost(z, r.tau), rel=1e-12, abs=1e-15)
        if whole.tau >= tau_min:  # the same minimum as the whole curve's
            assert r.cost == pytest.approx(whole.cost, rel=1e-9, abs=1e-15), (k, r, whole)
        else:
            restricted += 1
    assert restricted > 100  # the restriction was exercised


def test_hysteresis_keeps_the_hint_at_a_rest_point_visited_twice(crazyswarm_dir):
    """Crazyswarm2's figure8 systemtest hovers 3 s at one point, flies the figure and hovers
    there again for 1.7 s. Hovering there, both rests cost the same up to rounding, so the
    scan's few candidates can all fall in the other one; with a hint and the controller's
    branch hysteresis the answer stays in the hint's rest. The states are the ones a
    simulated vehicle measured hovering in the first rest."""
    from manreg_core import scenarios

    traj = m.Trajectory.from_crazyswarm_csv(
        str(crazyswarm_dir / "crazyswarm2__systemtests__figure8_ideal_traj.csv"),
        np.array([0.0, 0.0, -1.0]))
    scen = scenarios.trajectory_scenario(traj, "figure8-systemtest", hover_time=0.0)
    log = scenarios.run_scenario(scen, "maneuver-regulation", duration=5.6).log
    proj = m.Controller(traj, m.ControllerConfig()).projector
    first = (2.6, 5.6)  # the first hover, s
    rows = np.flatnonzero((log["t"] > first[0] + 0.2) & (log["t"] < first[1] - 0.2))
    assert rows.size > 500
    for i in rows:
        z = np.r_[log["p"][i], log["v"][i], log["rpy"][i, 2]]
        hint = log["t"][i]  # the rest rule keeps tau with the clock there
        r = proj.project_global(z, hint)
        assert first[0] - 0.3 <= r.tau <= first[1] + 0.3, (log["t"][i], hint, r)


def test_project_after_without_a_binding_floor_is_the_global_search(crazyswarm_dir):
    circle = trajectories(crazyswarm_dir)["circle"]
    proj = m.Projector(circle, np.array(m.lyapunov_metric(m.Gains()).P_z))
    z = circle.state(0.4) + 0.05
    g = proj.project_global(z)
    for tau_min in (-1.0, 0.0, 2.0):  # periodic: never restricted
        r = proj.project_after(z, tau_min)
        assert (r.tau, r.cost) == (g.tau, g.cost)
    line = trajectories(crazyswarm_dir)["line"]
    proj = m.Projector(line, np.array(m.lyapunov_metric(m.Gains()).P_z))
    bad = proj.project_after(np.full(7, np.nan), 0.5)
    assert bad.status == m.ProjectionStatus.invalid_input
    assert proj.project_after(line.state(0.5), math.nan).status == m.ProjectionStatus.invalid_input
    # A floor past the end: the end.
    r = proj.project_after(line.state(0.1), 2.0 * line.duration)
    assert r.tau == line.duration


@pytest.mark.parametrize("name", ["circle", "lemniscate", "line", "turn", "figure8"])
def test_warm_never_keeps_a_wrong_basin(name, crazyswarm_dir):
    """Warm starts up to 0.1 s off (twice the warm window), from the answer or from the
    reference point a state was drawn near, at distances from 3 mm to 1 m: whatever basin
    the local Newton lands in, the answer is never worse than the global one (checked
    against the oracle above) nor than a dense grid of the curve. With its tube
    certificate switched off the projector fails this on the turn and the figure8."""
    traj = trajectories(crazyswarm_dir)[name]
    P = np.array(m.lyapunov_metric(m.Gains()).P_z)
    proj = m.Projector(traj, P)
    rng = np.random.default_rng(11)
    T = traj.duration
    taus = np.linspace(0.0, T, 20000, endpoint=not traj.periodic)
    states = traj.states(taus)
    weights = np.array([1, 1, 1, 1, 1, 1, 0.5])
    for k in range(2500):
        tau = rng.uniform(0.0, T)
        z = traj.state(tau) + (0.003, 0.03, 0.1, 0.3, 1.0)[k % 5] * rng.normal(size=7) * weights
        g = proj.project_global(z)
        prev = (g.tau if k % 2 else tau) + rng.uniform(-0.1, 0.1)
        w = proj.project_warm(z, prev)
        assert w.cost <= g.cost * (1.0 + 1e-9) + 1e-15, (k, w, g)
        if k % 10 == 0:
            grid = oracle_costs(P, z, states).min()
            assert w.cost <= grid * (1.0 + 1e-9) + 1e-15, (k, w, grid)


def single_call_chain(proj, Z, tau0=0.0):
    """What project_batch(Z, warm=True, tau0) does, one call at a time."""
    tau, out = None, []
    for z in Z:
        r = proj.project_global(z, tau0) if tau is None else proj.project_warm(z, tau)
        if r.status != m.ProjectionStatus.invalid_input:
            tau = r.tau
        out.append(r)
    return out


def test_batch_matches_single_calls(P):
    traj = m.Trajectory.lemniscate(np.array([0.0, 0.0, -1.0]), 1.5, 0.8, 8.0)
    proj = m.Projector(traj, P)
    rng = np.random.default_rng(3)
    taus = np.arange(0.0, 12.0, 0.01)
    Z = traj.states(taus) + 0.02 * rng.uniform(-1.0, 1.0, (taus.size, 7))
    Z[50, 2] = np.nan
    warm = proj.project_batch(Z, warm=True, tau0=0.0)
    cold = proj.project_batch(Z, warm=False)
    assert set(warm) >= {"tau", "cost", "status", "iterations"}
    assert warm["tau"].shape == (taus.size,)
    assert warm["status"].dtype == np.uint8
    for i, (z, r) in enumerate(zip(Z, single_call_chain(proj, Z))):
        assert warm["tau"][i] == r.tau
        assert warm["cost"][i] == r.cost
        assert warm["status"][i] == int(r.status.value)
        assert warm["iterations"][i] == r.iterations
        g = proj.project_global(z)
        assert cold["tau"][i] == g.tau
        assert cold["status"][i] == int(g.status.value)
    assert warm["status"][50] == int(m.ProjectionStatus.invalid_input.value)
    # Warm follows the unwrapped time past one period; cold answers stay in [0, T).
    assert warm["tau"][-1] == pytest.approx(taus[-1], abs=0.05)
    assert np.all((cold["tau"] >= 0.0) & (cold["tau"] < traj.duration))
    empty = proj.project_batch(np.zeros((0, 7)))
    assert empty["tau"].shape == (0,)
    # Invalid rows past the batch's internal chunks (256 rows): the chain starts at the
    # first valid row, as with single calls.
    Z2 = Z.copy()
    Z2[:300, 0] = np.nan
    w2 = proj.project_batch(Z2, warm=True, tau0=0.0)
    for i, r in enumerate(single_call_chain(proj, Z2)):
        assert w2["tau"][i] == r.tau
        assert w2["status"][i] == int(r.status.value)


@settings(max_examples=60, deadline=None)
@given(
    radius=st.floats(0.2, 3.0),
    speed=st.floats(0.1, 3.0),
    fraction=st.floats(0.0, 1.0, exclude_max=True),
    yaw=st.floats(-3.0, 3.0),
)
def test_a_point_on_a_circle_projects_to_itself(radius, speed, fraction, yaw):
    traj = m.Trajectory.circle(np.zeros(3), radius, speed, yaw)
    proj = m.Projector(traj, np.array(m.lyapunov_metric(m.Gains.crazyflie_pd()).P_z),
                       m.ProjectorOptions(table_size=256))
    T = traj.duration
    tau0 = fraction * T
    r = proj.project_global(traj.state(tau0))
    assert cyclic(r.tau, tau0, T, True) <= 1e-9 * (1.0 + T)
    assert r.cost <= 1e-18
    w = proj.project_warm(traj.state(tau0), tau0 + 0.5 * proj.table_spacing)
    assert w.tau == pytest.approx(tau0, abs=1e-9 * (1.0 + T))


@settings(max_examples=60, deadline=None)
@given(
    z=st.lists(st.floats(-5.0, 5.0), min_size=7, max_size=7),
    tau=st.floats(-20.0, 20.0),
)
def test_cost_is_the_wrapped_p_norm(z, tau):
    traj = m.Trajectory.lemniscate(np.zeros(3), 1.0, 0.5, 6.0, 1.0)
    A = np.arange(49.0).reshape(7, 7) / 49.0
    P = A @ A.T + np.eye(7)
    proj = m.Projector(traj, P)
    z = np.array(z)
    want = oracle_costs(P, z, traj.state(tau)[None, :])[0]
    assert proj.cost(z, tau) == pytest.approx(want, rel=1e-12, abs=1e-14)


def test_periodic_answers_unwrap_near_the_hint(P):
    traj = m.Trajectory.circle(np.zeros(3), 1.0, 1.0)
    proj = m.Projector(traj, P)
    T = traj.duration
    z = traj.state(1.0)
    assert proj.project_global(z, 1.0 + 7 * T + 0.4).tau == pytest.approx(1.0 + 7 * T, abs=1e-9)
    assert proj.project_global(z, -3 * T).tau == pytest.approx(1.0 - 3 * T, abs=1e-9)
    assert proj.project_global(z).tau == pytest.approx(1.0, abs=1e-9)
    assert proj.project_warm(z, 1.0 + 5 * T + 0.01).tau == pytest.approx(1.0 + 5 * T, abs=1e-9)


def test_finite_maneuvers_clamp(P):
    a, b = np.array([0.0, 0.0, -1.0]), np.array([4.0, 0.0, -1.0])
    traj = m.Trajectory.line(a, b, 2.0)
    proj = m.Projector(traj, P)
    before = traj.state(0.0)
    before[:3] = a - np.array([1.0, 0.5, 0.0])
    after = traj.state(traj.duration)
    after[:3] = b + np.array([0.7, 0.2, 0.0])
    s = proj.project_global(before)
    assert (s.tau, s.status) == (0.0, m.ProjectionStatus.clamped_start)
    assert s.gradient >= 0.0
    e = proj.project_warm(after, traj.duration - 0.01)
    assert (e.tau, e.status) == (traj.duration, m.ProjectionStatus.clamped_end)
    assert e.gradient <= 0.0
    assert oracle(traj, P, before)[0] == pytest.approx(0.0, abs=1e-9)
    assert oracle(traj, P, after)[0] == pytest.approx(traj.duration, abs=1e-9)


def test_circle_centre_is_degenerate(P):
    c = np.array([1.0, 2.0, -1.5])
    traj = m.Trajectory.circle(c, 1.0, 0.7, 0.2)
    proj = m.Projector(traj, P)
    z = np.concatenate([c, np.zeros(3), [0.2]])
    r = proj.project_global(z, 2.5)
    assert r.status == m.ProjectionStatus.degenerate
    assert r.tau == pytest.approx(2.5)
    assert proj.project_warm(z, 1.25).status == m.ProjectionStatus.degenerate


def test_non_finite_input(P):
    traj = m.Trajectory.circle(np.zeros(3), 1.0, 1.0)
    proj = m.Projector(traj, P)
    z = traj.state(0.4)
    for bad in (np.nan, np.inf, -np.inf):
        zb = z.copy()
        zb[3] = bad
        for r in (proj.project_global(zb), proj.project_warm(zb, 0.7)):
            assert r.status == m.ProjectionStatus.invalid_input
            assert all(math.isfinite(x) for x in (r.tau, r.cost, r.gradient))
        assert proj.project_warm(zb, 0.7).tau == 0.7
        w = proj.project_warm(z, bad)
        assert (w.tau, w.status) == (0.0, m.ProjectionStatus.invalid_input)
        assert proj.cost(zb, 0.1) == math.inf
    # A missing hint is no hint.
    assert proj.project_global(z, None).tau == pytest.approx(0.4, abs=1e-9)


def test_uniqueness_tube(P):
    R, V = 1.3, 0.9
    proj = m.Projector(m.Trajectory.circle(np.zeros(3), R, V), P)
    tube = proj.uniqueness_tube()
    # A circle stays a circle of radius sqrt(R^2 Ppp + V^2 Pvv) in the whitened space;
    # samples turned by a quarter are sqrt(2) radii apart.
    radius = math.sqrt(R * R * P[0, 0] + V * V * P[3, 3])
    assert tube.rho_local == pytest.approx(radius, rel=1e-6)
    assert tube.c_star <= 0.5 * radius**2
    assert tube.c_star == pytest.approx(0.5 * radius**2, rel=0.03)
    assert "c_star" in repr(tube)


def test_properties_and_repr(P):
    traj = m.Trajectory.line(np.zeros(3), np.array([2.0, 0.0, 0.0]), 1.0)
    opts = m.ProjectorOptions(table_size=101, max_iterations=12, hysteresis=1e-8)
    proj = m.Projector(traj, P, opts)
    assert proj.table_size == 101
    assert proj.table_spacing == pytest.approx(2.0 / 100)
    np.testing.assert_array_equal(proj.metric, P)
    assert proj.trajectory.duration == pytest.approx(2.0)
    assert proj.options.max_iterations == 12
    assert "Projector(" in repr(proj)
    r = proj.project_global(traj.state(1.0))
    assert "tau=1" in repr(r) and "status=converged" in repr(r)
    assert (r.iterations, r.evaluations) >= (0, 1)
    opts.table_size = 64
    assert opts.table_size == 64
    assert "table_size=64" in repr(opts)
    assert m.ProjectionStatus.fell_back_to_global.name == "fell_back_to_global"


def test_bad_arguments_raise(P):
    traj = m.Trajectory.circle(np.zeros(3), 1.0, 1.0)
    proj = m.Projector(traj, P)
    with pytest.raises(ValueError, match="z must have shape"):
        proj.project_global(np.zeros(6))
    with pytest.raises(ValueError, match="z must have shape"):
        proj.project_warm(np.zeros((7, 1)), 0.0)
    with pytest.raises(TypeError, match="z must be an array"):
        proj.cost("not a state", 0.0)
    with pytest.raises(ValueError, match="Z must have shape"):
        proj.project_batch(np.zeros((4, 6)))
    with pytest.raises(ValueError, match="P must have shape"):
        m.Projector(traj, np.eye(6))
    bad = P.copy()
    bad[0, 3] += 1.0
    with pytest.raises(ValueError, match="symmetric"):
        m.Projector(traj, bad)
    with pytest.raises(ValueError, match="positive definite"):
        m.Projector(traj, -P)
    with pytest.raises(ValueError, match="table_size"):
        m.ProjectorOptions(table_size=3)
    opts = m.ProjectorOptions()
    opts.tau_tolerance = -1.0
    with pytest.raises(ValueError, match="tau_tolerance"):
        m.Projector(traj, P, opts)
    with pytest.raises(TypeError):
        m.ProjectorOptions(no_such_option=1)
