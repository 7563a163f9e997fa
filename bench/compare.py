#!/usr/bin/env python3
"""manreg_core against the alternatives, in one process and one run.

    python bench/compare.py [--quick] [--repeats R] [--queries Q] [--tol S] [--no-rotorpy]

Projection pi(z) = argmin_tau ||z - z_d(tau)||_P^2 on the circle and the Crazyswarm figure8,
for a 100 Hz sequence of states near the curve (a smooth tracking error of a few cm plus
mocap noise), by:
  - manreg Projector.project_batch (warm: each query from the previous answer) and
    project_batch(warm=False) (global), and project_warm called once per query from Python;
  - a vectorized numpy brute force over a uniform grid of spacing 2 tol (so its tau is within
    tol: the accuracy compared), a GEMM over a block of queries at a time;
  - scipy.optimize.minimize_scalar(method="bounded") per query, bracketed by a 256-sample
    coarse grid, xatol = tol / 2, with manreg's C++ cost as the objective (its fastest).
Every answer is checked against a dense oracle (numpy only: a 20,000-sample grid refined
three times by 100x around the best sample, then a parabola), reporting max |tau error|
(modulo the period for a periodic curve) and the worst cost excess over the oracle's, so
the speeds are compared at equal accuracy. Then project_batch throughput on a long
sequence, and the closed loop: Simulator.run(20 s) (1 kHz physics, 500 Hz attitude, 100 Hz
controller) against rotorpy (pip install rotorpy; the `bench` extra) on the same 20 s
circle with its controller at the same 100 Hz.

Times: each method is run R times (repeats); the table shows the median over repeats of
ns per query and the 99th percentile over repeats (for per-call methods, of every call).
"""
from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

try:
    import manreg_core as mc
except ImportError as exc:  # pragma: no cover - an instruction, not a result
    sys.exit(f"manreg_core not importable ({exc}); build it and set PYTHONPATH=<build>/pkg")

FIGURE8 = "crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"
TARGETS = {
    "batch_qps": 5e6,  # project_batch warm, queries per second
    "sim_ms": 20.0,  # Simulator.run(20 s)
    "ratio_numpy": 100.0,
    "ratio_scipy": 1000.0,
    "ratio_rotorpy": 1000.0,
}


# ------------------------------------------------------------------------------------- setup


def data_dir() -> Path:
    env = os.environ.get("MANREG_DATA_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parent.parent / "tests" / "data" / "crazyswarm"


def make_trajectory(shape: str):
    if shape == "circle":  # 1 m radius, 1 m/s, 1 m up (NED)
        return mc.Trajectory.circle(np.array([0.0, 0.0, -1.0]), 1.0, 1.0)
    if shape == "figure8":
        return mc.Trajectory.from_crazyswarm_csv(str(data_dir() / FIGURE8), np.array([0.0, 0.0, -1.0]))
    raise ValueError(shape)


def metric() -> np.ndarray:
    """The controller's metric (default Crazyflie PID gains)."""
    return np.asarray(mc.lyapunov_metric(mc.Gains()).P_z, dtype=float)


def duration_of(traj) -> float:
    d = traj.duration
    return float(d() if callable(d) else d)


def periodic_of(traj) -> bool:
    p = traj.periodic
    return bool(p() if callable(p) else p)


def states(traj, taus: np.ndarray) -> np.ndarray:
    return np.asarray(traj.states(np.ascontiguousarray(taus, dtype=float)), dtype=float)


def make_queries(traj, n: int | None, rng: np.random.Generator, rate: float = 100.0):
    """States of a 100 Hz loop following the curve: z_d(k dt) + a smooth error (three
    sinusoids per axis, periods 1-4 s, ~5 cm / 0.05 rad) + mocap noise (1 mm, 1 cm/s)."""
    T = duration_of(traj)
    if n is None:
        n = int(round(T * rate)) if periodic_of(traj) else int(math.floor(T * rate)) + 1
    dt = 1.0 / rate
    taus = np.arange(n) * dt
    if not periodic_of(traj):
        taus = np.minimum(taus, T)
    Z = states(traj, taus).copy()
    for axis in range(4):
        amp = (0.05 if axis < 3 else 0.05) * (0.4 + 0.4 * rng.random(3))
        w = 2 * np.pi / (1.0 + 3.0 * rng.random(3))
        ph = 2 * np.pi * rng.random(3)
        arg = w[None, :] * taus[:, None] + ph[None, :]
        e = (amp * np.sin(arg)).sum(1)
        de = (amp * w * np.cos(arg)).sum(1)
        if axis < 3:
            Z[:, axis] += e + 0.001 * rng.standard_normal(n)
            Z[:, 3 + axis] += de + 0.01 * rng.standard_normal(n)
        else:
            Z[:, 6] += e
    return np.ascontiguousarray(Z), taus


def closed_loop_queries(traj, duration: float):
    """The states the 100 Hz controller measured in a closed-loop Simulator run (maneuver
    regulation, mocap noise 1 mm / 1 cm/s), and their times."""
    cfg = mc.SimulatorConfig()
    for name, value in (("position_noise", 0.001), ("velocity_noise", 0.01)):
        if hasattr(cfg, name):
            setattr(cfg, name, value)
    sim = mc.Simulator(traj, mc.ControllerConfig(time_source=mc.TimeSource.projection), cfg)
    d = sim.run(duration).as_dict()
    every = 10  # 1 kHz physics, 100 Hz controller
    Z = np.column_stack([d["p"], d["v"], d["rpy"][:, 2]])[::every]
    return np.ascontiguousarray(Z), np.asarray(d["t"])[::every]


def wrap(a: np.ndarray) -> np.ndarray:
    return np.remainder(a + np.pi, 2 * np.pi) - np.pi


def cost_np(P: np.ndarray, z: np.ndarray, zd: np.ndarray) -> np.ndarray:
    """||z - z_d||_P^2 with the yaw error wrapped; zd (..., 7)."""
    e = z - zd
    e[..., 6] = wrap(e[..., 6])
    return np.einsum("...i,ij,...j->...", e, P, e)


def tau_error(a: np.ndarray, b: np.ndarray, T: float, periodic: bool) -> np.ndarray:
    d = np.asarray(a, float) - np.asarray(b, float)
    if periodic:
        d = np.remainder(d + T / 2, T) - T / 2
    return np.abs(d)


# ------------------------------------------------------------------------------------ oracle


def oracle(traj, P: np.ndarray, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dense, independent reference: grid argmin, three 100x refinements, a parabola."""
    T = duration_of(traj)
    periodic = periodic_of(traj)
    M = 20000
    grid = np.linspace(0.0, T, M, endpoint=not periodic)
    G = states(traj, grid)
    h = grid[1] - grid[0]
    best = np.empty(len(Z))
    for i, z in enumerate(Z):
        best[i] = grid[np.argmin(cost_np(P, z[None, :], G))]
    for _ in range(3):
        offs = np.linspace(-h, h, 201)
        taus = best[:, None] + offs[None, :]
        if not periodic:
            taus = np.clip(taus, 0.0, T)
        S = states(traj, taus.ravel()).reshape(len(Z), len(offs), 7)
        C = cost_np(P, Z[:, None, :], S)
        k = np.argmin(C, axis=1)
        best = taus[np.arange(len(Z)), k]
        h = offs[1] - offs[0]
    # Parabola through the best sample and its neighbours.
    t3 = best[:, None] + np.array([-h, 0.0, h])[None, :]
    if not periodic:
        t3 = np.clip(t3, 0.0, T)
    C3 = cost_np(P, Z[:, None, :], states(traj, t3.ravel()).reshape(len(Z), 3, 7))
    den = C3[:, 0] - 2 * C3[:, 1] + C3[:, 2]
    step = np.where(den > 0, 0.5 * h * (C3[:, 0] - C3[:, 2]) / np.where(den > 0, den, 1.0), 0.0)
    tau = best + np.clip(step, -h, h)
    if not periodic:
        tau = np.clip(tau, 0.0, T)
    c = cost_np(P, Z, states(traj, tau))
    return tau, c


# ----------------------------------------------------------------------------------- methods


def result_taus(r) -> np.ndarray:
    """project_batch's answer as an array of tau, whatever container it comes in."""
    if isinstance(r, dict):
        return np.asarray(r["tau"], float)
    if hasattr(r, "tau"):
        return np.asarray(r.tau, float)
    if isinstance(r, (tuple, list)) and len(r) and not np.isscalar(r[0]):
        return np.asarray(r[0], float)
    a = np.asarray(r, float)
    return a if a.ndim == 1 else a[:, 0]


def enum_value(member) -> int:
    """An enum member's integer (pybind11 native enum.Enum or a plain int-like enum)."""
    return int(member.value) if hasattr(member, "value") else int(member)


def fallback_code() -> int:
    return enum_value(mc.ProjectionStatus.fell_back_to_global) if hasattr(mc, "ProjectionStatus") else 4


def result_field(r, name: str):
    if isinstance(r, dict):
        return np.asarray(r[name]) if name in r else None
    return np.asarray(getattr(r, name)) if hasattr(r, name) else None


class Timing:
    """ns per query: median over repeats, and the p99 of per-query (or per-repeat) times."""

    def __init__(self):
        self.per_repeat: list[float] = []
        self.per_call: list[float] = []

    @property
    def median(self) -> float:
        return float(np.median(self.per_repeat))

    @property
    def p99(self) -> float:
        src = self.per_call if self.per_call else self.per_repeat
        return float(np.percentile(src, 99))


def run_batch(projector, Z, warm: bool, tau0: float, repeats: int):
    t = Timing()
    r = None
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        r = projector.project_batch(Z, warm=warm, tau0=tau0)
        t.per_repeat.append((time.perf_counter_ns() - t0) / len(Z))
    return result_taus(r), t, r


def run_warm_calls(projector, Z, tau0: float, repeats: int):
    t = Timing()
    taus = np.empty(len(Z))
    rows = [np.ascontiguousarray(z) for z in Z]
    first = projector.project_global(rows[0], tau0)
    for _ in range(repeats):
        tau = float(first.tau)
        taus[0] = tau
        times = np.empty(len(Z) - 1)
        for i in range(1, len(Z)):
            t0 = time.perf_counter_ns()
            r = projector.project_warm(rows[i], tau)
            times[i - 1] = time.perf_counter_ns() - t0
            tau = r.tau
            taus[i] = tau
        t.per_repeat.append(float(times.mean()))
        t.per_call.extend(times.tolist())
    return taus, t


class BruteForce:
    """Vectorized numpy grid search: costs of a block of queries against every grid sample
    at once (||a - b||^2 = |a|^2 + |b|^2 - 2 a.b on the whitened [p; v] part, a BLAS GEMM,
    plus the wrapped yaw term elementwise), then argmin. Build time is not counted."""

    def __init__(self, traj, P: np.ndarray, spacing: float, block: int = 8):
        T = duration_of(traj)
        periodic = periodic_of(traj)
        m = int(math.ceil(T / spacing)) + (0 if periodic else 1)
        self.grid = np.linspace(0.0, T, m, endpoint=not periodic)
        S = states(traj, self.grid)
        # Split P so that yaw (wrapped) enters alone: cost = |U e_pv|^2 + s^2 (wrap(e_psi) + b.e_pv)^2.
        p66 = P[6, 6]
        self.b = P[:6, 6] / p66
        self.s2 = p66
        schur = P[:6, :6] - np.outer(P[:6, 6], P[6, :6]) / p66
        self.U = np.linalg.cholesky(schur).T
        self.G = np.ascontiguousarray(S[:, :6] @ self.U.T)  # (m, 6)
        self.gn = np.einsum("ij,ij->i", self.G, self.G)
        self.bpv = S[:, :6] @ self.b
        self.psi = S[:, 6].copy()
        self.coupled = bool(np.any(self.b != 0.0))
        self.block = block

    def project(self, Z: np.ndarray) -> np.ndarray:
        out = np.empty(len(Z))
        for k in range(0, len(Z), self.block):
            Zb = Z[k : k + self.block]
            Q = Zb[:, :6] @ self.U.T
            C = (Q * Q).sum(1)[:, None] + self.gn[None, :] - 2.0 * (Q @ self.G.T)
            dy = wrap(Zb[:, 6][:, None] - self.psi[None, :])
            if self.coupled:
                dy += (Zb[:, :6] @ self.b)[:, None] - self.bpv[None, :]
            C += self.s2 * dy * dy
            out[k : k + self.block] = self.grid[np.argmin(C, axis=1)]
        return out


def run_brute(bf: BruteForce, Z, repeats: int):
    t = Timing()
    taus = None
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        taus = bf.project(Z)
        t.per_repeat.append((time.perf_counter_ns() - t0) / len(Z))
    return taus, t


def run_scipy(projector, traj, Z, tol: float, repeats: int, numpy_objective: bool = False):
    from scipy.optimize import minimize_scalar

    T = duration_of(traj)
    periodic = periodic_of(traj)
    coarse = np.linspace(0.0, T, 256, endpoint=not periodic)
    Sc = states(traj, coarse)
    h = coarse[1] - coarse[0]
    P = np.asarray(projector_metric(projector))
    rows = [np.ascontiguousarray(z) for z in Z]
    t = Timing()
    taus = np.empty(len(Z))
    nfev = 0
    for _ in range(repeats):
        times = np.empty(len(Z))
        nfev = 0
        for i, z in enumerate(rows):
            t0 = time.perf_counter_ns()
            k = int(np.argmin(cost_np(P, z[None, :], Sc)))
            lo, hi = coarse[k] - h, coarse[k] + h
            if not periodic:
                lo, hi = max(lo, 0.0), min(hi, T)
            if numpy_objective:
                f = lambda s, z=z: float(cost_np(P, z, states(traj, np.array([s]))[0]))  # noqa: E731
            else:
                f = lambda s, z=z: projector.cost(z, s)  # noqa: E731
            r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": tol / 2})
            times[i] = time.perf_counter_ns() - t0
            taus[i] = r.x
            nfev += r.nfev
        t.per_repeat.append(float(times.mean()))
        t.per_call.extend(times.tolist())
    return taus, t, nfev / len(Z)


def projector_metric(projector):
    m = projector.metric
    return m() if callable(m) else m


# ----------------------------------------------------------------------------- closed loop


def run_manreg_sim(repeats: int, log_decimation: int = 1):
    traj = make_trajectory("circle")
    cfg = mc.ControllerConfig(time_source=mc.TimeSource.projection)
    sim = mc.Simulator(traj, cfg, mc.SimulatorConfig(log_decimation=log_decimation))
    times = []
    log = None
    for _ in range(repeats):
        sim.reset()
        t0 = time.perf_counter_ns()
        log = sim.run(20.0)
        times.append((time.perf_counter_ns() - t0) * 1e-6)
    d = log.as_dict()
    e = np.linalg.norm(d["p"] - d["p_ref"], axis=1)
    ps = np.asarray(d["projection_status"])
    fallback = fallback_code()
    # Status is held between controller updates: count the controller's samples only.
    every = max(1, int(round(1000.0 / 100.0)) // log_decimation)
    return {
        "ms": times,
        "steps": len(d["t"]),
        "crashed": bool(log.crashed),
        "rms_err_last10": float(np.sqrt(np.mean(e[len(e) // 2 :] ** 2))),
        "fallback_fraction": float(np.mean(ps[::every] == fallback)),
    }


def run_rotorpy(repeats: int):
    import warnings

    warnings.filterwarnings("ignore")
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    f = 1.0 / (2.0 * np.pi)  # 1 m radius at 1 m/s, 1 m up (z-up world)
    times = []
    res = None
    for _ in range(repeats):
        traj = ThreeDCircularTraj(center=np.array([0.0, 0.0, 1.0]), radius=np.array([1.0, 1.0, 0.0]),
                                  freq=np.array([f, f, f]))
        x0 = {"x": np.array([1.0, 0.0, 1.0]), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
              "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, 1788.53)}
        env = Environment(vehicle=Multirotor(quad_params, initial_state=x0),
                          controller=SE3Control(quad_params), trajectory=traj, sim_rate=100)
        t0 = time.perf_counter_ns()
        res = env.run(t_final=20.0, terminate=False)
        times.append((time.perf_counter_ns() - t0) * 1e-6)
    e = np.linalg.norm(res["state"]["x"] - res["flat"]["x"], axis=1)
    return {"ms": times, "steps": len(res["time"]),
            "rms_err_last10": float(np.sqrt(np.mean(e[len(e) // 2 :] ** 2)))}


# ------------------------------------------------------------------------------------ output


def fmt_ns(x: float) -> str:
    if x >= 1e6:
        return f"{x / 1e6:.2f} ms"
    if x >= 1e3:
        return f"{x / 1e3:.2f} us"
    return f"{x:.0f} ns"


def machine() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes for CI (seconds)")
    ap.add_argument("--repeats", type=int, default=None, help="repeats per method (default 7, quick 2)")
    ap.add_argument("--queries", type=int, default=None,
                    help="queries per shape for the slow methods (default 200, quick 20)")
    ap.add_argument("--tol", type=float, default=None,
                    help="tau accuracy asked of the alternatives, s (default 1e-6, quick 1e-5)")
    ap.add_argument("--shapes", default="circle,figure8")
    ap.add_argument("--no-rotorpy", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    repeats = a.repeats or (2 if a.quick else 7)
    nslow = a.queries or (20 if a.quick else 200)
    tol = a.tol or (1e-5 if a.quick else 1e-6)
    rng = np.random.default_rng(a.seed)
    P = metric()
    print(f"machine: {machine()}")
    print(f"repeats {repeats}, slow-method queries {nslow}, tolerance {tol:g} s\n")

    rows = []  # (shape, method, median ns, p99 ns, max |dtau|, max cost excess, note)
    ratios = []
    query_sets = []
    for shape in a.shapes.split(","):
        traj = make_trajectory(shape)
        query_sets.append((shape, traj, *make_queries(traj, None, rng)))
        if shape == "circle":  # the same maneuver as flown in closed loop
            query_sets.append(("circle(sim)", traj, *closed_loop_queries(traj, 20.0)))
    for shape, traj, Z, true_tau in query_sets:
        T, periodic = duration_of(traj), periodic_of(traj)
        projector = mc.Projector(traj, P)
        tau0 = float(true_tau[0])
        ref_tau, ref_cost = oracle(traj, P, Z)

        def accuracy(taus, idx=slice(None)):
            err = tau_error(taus, ref_tau[idx], T, periodic)
            excess = cost_np(P, Z[idx], states(traj, np.asarray(taus, float))) - ref_cost[idx]
            return float(err.max()), float(excess.max())

        tw, tim_w, rw = run_batch(projector, Z, True, tau0, repeats * 20)
        st = result_field(rw, "status")
        fb = ""
        if st is not None:
            fb = f"fallback {np.mean(st.astype(int) == fallback_code()):.1%}"
        rows.append((shape, "manreg project_batch warm", tim_w.median, tim_w.p99, *accuracy(tw),
                     f"{len(Z)} queries; {fb}"))
        tg, tim_g, _ = run_batch(projector, Z, False, tau0, repeats * 2)
        rows.append((shape, "manreg project_batch global", tim_g.median, tim_g.p99, *accuracy(tg), ""))
        tc, tim_c = run_warm_calls(projector, Z, tau0, repeats)
        rows.append((shape, "manreg project_warm per call", tim_c.median, tim_c.p99, *accuracy(tc),
                     "incl. pybind11 call"))

        sel = np.linspace(0, len(Z) - 1, min(nslow, len(Z))).astype(int)
        Zs = np.ascontiguousarray(Z[sel])
        t0 = time.perf_counter()
        bf = BruteForce(traj, P, 2.0 * tol)
        build = time.perf_counter() - t0
        nb = min(len(sel), 50)  # ~0.1-0.3 s a query at tol = 1e-6
        tb, tim_b = run_brute(bf, Zs[:nb], min(repeats, 3))
        rows.append((shape, "numpy brute-force grid", tim_b.median, tim_b.p99, *accuracy(tb, sel[:nb]),
                     f"{len(bf.grid)} samples (h = {2 * tol:g} s), {nb} queries, build {build:.1f} s"))
        ts, tim_s, nfev = run_scipy(projector, traj, Zs, tol, repeats)
        rows.append((shape, "scipy minimize_scalar", tim_s.median, tim_s.p99, *accuracy(ts, sel),
                     f"{nfev:.1f} evaluations/query of manreg's C++ cost"))
        tn, tim_n, nfevn = run_scipy(projector, traj, Zs[: max(1, len(sel) // 4)], tol, max(1, repeats // 2),
                                     numpy_objective=True)
        rows.append((shape, "scipy minimize_scalar (numpy)", tim_n.median, tim_n.p99,
                     *accuracy(tn, sel[: max(1, len(sel) // 4)]),
                     f"{nfevn:.1f} evaluations/query of a numpy cost on Trajectory.states"))
        del bf

        ok = lambda r: r[4] <= tol * 1.0001  # noqa: E731  within the compared accuracy
        for name, tim, acc, key in (("numpy brute force", tim_b, rows[-3], "ratio_numpy"),
                                    ("scipy minimize_scalar", tim_s, rows[-2], "ratio_scipy"),
                                    ("scipy (numpy objective)", tim_n, rows[-1], "ratio_scipy")):
            ratios.append((shape, f"{name} / manreg batch warm", tim.median / tim_w.median, key, ok(acc)))
            ratios.append((shape, f"{name} / manreg per-call warm", tim.median / tim_c.median, key, ok(acc)))
        del projector

    print("Projection (ns per query; accuracy against the dense oracle)")
    hdr = f"{'queries':11} {'method':30} {'median':>10} {'p99':>10} {'max|dtau| s':>12} {'max cost excess':>16}  note"
    print(hdr)
    print("-" * len(hdr))
    for shape, method, med, p99, err, exc, note in rows:
        print(f"{shape:11} {method:30} {fmt_ns(med):>10} {fmt_ns(p99):>10} {err:12.2e} {exc:16.2e}  {note}")

    # Batch throughput on long warm-startable sequences: synthetic laps of the circle, and
    # closed-loop records of it repeated (each repeat starts from a global projection).
    traj = make_trajectory("circle")
    projector = mc.Projector(traj, P)
    n_long = 20000 if a.quick else 200000
    Zl, tl = make_queries(traj, n_long, rng)
    Zc, tc_ = closed_loop_queries(traj, 20.0)
    for label, Zb, t0b in (("synthetic", Zl, float(tl[0])), ("closed-loop records", Zc, float(tc_[0]))):
        _, tim_l, rl = run_batch(projector, Zb, True, t0b, repeats * max(1, n_long // len(Zb)))
        qps = 1e9 / tim_l.median
        st = result_field(rl, "status")
        fb = f", fallback {np.mean(st.astype(int) == fallback_code()):.1%}" if st is not None else ""
        print(f"\nproject_batch warm, circle, {label}, {len(Zb)} rows: {tim_l.median:.0f} ns/query median "
              f"(p99 over repeats {tim_l.p99:.0f}{fb}) = {qps / 1e6:.2f} M queries/s "
              f"[target >= {TARGETS['batch_qps'] / 1e6:.0f} M/s: {'met' if qps >= TARGETS['batch_qps'] else 'MISSED'}]")

    print("\nRatios (alternative time / manreg time, same queries, medians)")
    for shape, what, ratio, key, accurate in ratios:
        target = TARGETS[key]
        verdict = "met" if ratio >= target else "MISSED"
        acc = "" if accurate else "  (alternative less accurate than tol!)"
        print(f"  {shape:11} {what:52} {ratio:10.0f}x  [target >= {target:.0f}x: {verdict}]{acc}")

    # Closed loop.
    print("\nClosed loop: 20 s circle, 1 m at 1 m/s, controller at 100 Hz")
    sim = run_manreg_sim(max(3, repeats))
    med_sim = float(np.median(sim["ms"]))
    print(f"  manreg Simulator.run(20 s): median {med_sim:.2f} ms, p99 {np.percentile(sim['ms'], 99):.2f} ms "
          f"over {len(sim['ms'])} runs; {sim['steps']} physics steps = {sim['steps'] / med_sim / 1e3:.2f} M steps/s; "
          f"crashed {sim['crashed']}, rms position error (last 10 s) {sim['rms_err_last10'] * 100:.2f} cm, "
          f"warm projection fell back on {sim['fallback_fraction']:.1%} of controller steps "
          f"[target < {TARGETS['sim_ms']:.0f} ms: {'met' if med_sim < TARGETS['sim_ms'] else 'MISSED'}]")
    if a.no_rotorpy:
        print("  rotorpy: skipped (--no-rotorpy)")
    else:
        try:
            rp = run_rotorpy(1 if a.quick else 3)
        except ImportError:
            print("  rotorpy: not installed (pip install rotorpy, or the package's `bench` extra)")
        else:
            med_rp = float(np.median(rp["ms"]))
            # The same output: rotorpy records its state at its 100 Hz sim rate, so manreg logs
            # at 100 Hz too (its physics still runs at 1 kHz, the attitude loop at 500 Hz).
            same = run_manreg_sim(max(3, repeats), log_decimation=10)
            med_same = float(np.median(same["ms"]))
            ratio = med_rp / med_same
            print(f"  manreg Simulator.run(20 s), logged at 100 Hz like rotorpy: median {med_same:.2f} ms, "
                  f"p99 {np.percentile(same['ms'], 99):.2f} ms over {len(same['ms'])} runs, {same['steps']} rows")
            print(f"  rotorpy Environment.run(20 s, sim_rate=100, SE3Control): median {med_rp:.0f} ms over "
                  f"{len(rp['ms'])} runs, {rp['steps']} steps, rms position error (last 10 s) "
                  f"{rp['rms_err_last10'] * 100:.2f} cm")
            print(f"  ratio rotorpy / manreg: {ratio:.0f}x  [target >= {TARGETS['ratio_rotorpy']:.0f}x: "
                  f"{'met' if ratio >= TARGETS['ratio_rotorpy'] else 'MISSED'}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
