"""The simulator from Python: configuration, disturbances, runs, logs and their files."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import manreg_core as m

LOG_KEYS = {
    "t": ((), np.float64), "p": ((3,), np.float64), "v": ((3,), np.float64),
    "rpy": ((3,), np.float64), "omega": ((3,), np.float64), "tau": ((), np.float64),
    "p_ref": ((3,), np.float64), "v_ref": ((3,), np.float64), "yaw_ref": ((), np.float64),
    "thrust_cmd": ((), np.float64), "roll_cmd": ((), np.float64), "pitch_cmd": ((), np.float64),
    "yaw_rate_cmd": ((), np.float64), "thrust": ((), np.float64),
    "motor_forces": ((4,), np.float64), "motor_saturated": ((), np.bool_),
    "status": ((), np.uint32), "projection_status": ((), np.uint8),
    "lyapunov": ((), np.float64), "disturbance_force": ((3,), np.float64),
    "payload_position": ((3,), np.float64), "thread_tension": ((), np.float64),
}


def circle():
    return m.Trajectory.circle(np.array([0.0, 0.0, -1.0]), 0.25, 0.1)


def controller_config(source=None):
    return m.ControllerConfig(time_source=source or m.TimeSource.projection)


def simulator(disturbances=(), **config):
    return m.Simulator(circle(), controller_config(), m.SimulatorConfig(**config), list(disturbances))


def test_config_objects_round_trip():
    c = m.SimulatorConfig(physics_rate=2000.0, attitude_rate=500.0, controller_rate=50.0,
                          motor_time_constant=0.02, latency=0.01, seed=5, log_decimation=4,
                          stop_on_crash=False, controller_start=1.5)
    assert (c.physics_rate, c.controller_rate, c.latency, c.seed, c.log_decimation) == (
        2000.0, 50.0, 0.01, 5, 4)
    assert not c.stop_on_crash and c.controller_start == 1.5
    c.position_noise = 0.002
    assert c.position_noise == 0.002
    assert m.SimulatorConfig().max_tilt_crash == pytest.approx(math.pi / 2)

    g = m.AttitudeGains(rate_kp=np.array([90.0, 95.0, 15.0]))
    np.testing.assert_array_equal(g.rate_kp, [90.0, 95.0, 15.0])
    np.testing.assert_array_equal(m.AttitudeGains().attitude_kp, [6.0, 6.0])
    c.attitude_gains = g
    np.testing.assert_array_equal(c.attitude_gains.rate_kp, [90.0, 95.0, 15.0])

    h = m.Hold(start=1.0, end=2.0)
    assert h.point is None
    h.point = np.array([0.1, 0.2, -1.0])
    np.testing.assert_array_equal(h.point, [0.1, 0.2, -1.0])
    assert m.Hold(point=[1.0, 2.0, 3.0]).point.tolist() == [1.0, 2.0, 3.0]
    p = m.Payload(mass=0.01, thread_length=1.5, box_position=[0.0, 0.0, 0.0])
    assert (p.mass, p.thread_length) == (0.01, 1.5)
    w = m.Wind(mean=[1.0, 0.0, 0.0], gust_intensity=0.2, seed=9)
    assert w.seed == 9 and w.mean.tolist() == [1.0, 0.0, 0.0]
    mm = m.ModelMismatch(mass_scale=1.1, attitude_bias=[0.01, 0.0, 0.0])
    assert mm.mass_scale == 1.1
    for obj in (c, g, h, p, w, mm):
        assert type(obj).__name__ in repr(obj)


@pytest.mark.parametrize("make, field", [
    (lambda: m.SimulatorConfig(attitude_rate=300.0), "attitude_rate"),
    (lambda: m.SimulatorConfig(controller_rate=0.0), "controller_rate"),
    (lambda: m.SimulatorConfig(latency=0.0015), "latency"),
    (lambda: m.SimulatorConfig(log_decimation=0), "log_decimation"),
    (lambda: m.SimulatorConfig(position_noise=-1.0), "position_noise"),
    (lambda: m.AttitudeGains(rate_kp=[0.0, 100.0, 17.0]), r"rate_kp\[0\]"),
    (lambda: m.Hold(start=2.0, end=1.0), "Hold.end"),
    (lambda: m.Hold(force_limit=0.0), "force_limit"),
    (lambda: m.Payload(mass=0.0), "Payload.mass"),
    (lambda: m.Wind(length_scale=-1.0), "length_scale"),
    (lambda: m.ModelMismatch(thrust_scale=0.0), "thrust_scale"),
    (lambda: simulator([m.Payload(thread_length=0.5)]), "thread_length"),
    (lambda: simulator([m.Hold(stiffness=1e7)]), "stiffness"),
    (lambda: simulator(attitude_gains=m.AttitudeGains(rate_kp=[600.0, 100.0, 17.0])), "rate_kp"),
])
def test_bad_configuration_raises_value_error_naming_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_wrong_shapes_and_types_raise():
    with pytest.raises(TypeError):
        m.Wind(mean=[1.0, 2.0])
    with pytest.raises(TypeError):
        m.Simulator(circle(), controller_config(), m.SimulatorConfig(), [42])
    sim = simulator()
    with pytest.raises(ValueError, match="unknown key"):
        sim.reset({"position": [0.0, 0.0, -1.0]})
    with pytest.raises(ValueError, match="rotation"):
        sim.reset({"R": np.diag([1.0, 1.0, 2.0])})
    with pytest.raises(ValueError):
        sim.run(-1.0)


def test_as_dict_keys_shapes_and_dtypes():
    sim = simulator(controller_start=1.0)
    log = sim.run(0.5)
    d = log.as_dict()
    assert set(d) == set(LOG_KEYS) == set(log.keys())
    n = len(log)
    assert n == 500
    for key, (shape, dtype) in LOG_KEYS.items():
        assert d[key].shape == (n, *shape), key
        assert d[key].dtype == dtype, key
        np.testing.assert_array_equal(log[key], d[key])
    np.testing.assert_allclose(np.diff(d["t"]), 1e-3, rtol=1e-9)
    assert np.isnan(d["payload_position"]).all()
    assert (d["thread_tension"] == 0.0).all()
    assert not log.crashed and math.isnan(log.crash_time) and log.crash_reason == ""
    # Hovering at rest at p_d(0): the total thrust is the weight.
    np.testing.assert_allclose(d["motor_forces"].sum(axis=1), d["thrust"], rtol=1e-14)
    assert d["thrust"][0] == pytest.approx(m.VehicleParams().hover_thrust, rel=1e-12)
    with pytest.raises(KeyError):
        log["nope"]


def test_npz_and_csv_files_read_back(tmp_path):
    sim = simulator([m.Payload(), m.Wind(gust_intensity=0.1)], log_decimation=10)
    log = sim.run(2.0)
    d = log.as_dict()

    log.to_npz(tmp_path / "run.npz")
    with np.load(tmp_path / "run.npz") as f:
        for key, value in d.items():
            np.testing.assert_array_equal(f[key], value)
        assert not bool(f["crashed"]) and str(f["crash_reason"]) == ""

    log.to_csv(str(tmp_path / "run.csv"))
    with open(tmp_path / "run.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    assert header == m.SimLog.csv_columns()
    assert body.shape == (len(log), len(header))
    col = {name: i for i, name in enumerate(header)}
    np.testing.assert_array_equal(body[:, col["t"]], d["t"])  # %.17g round-trips exactly
    np.testing.assert_array_equal(body[:, [col["p_x"], col["p_y"], col["p_z"]]], d["p"])
    np.testing.assert_array_equal(body[:, col["motor_force_3"]], d["motor_forces"][:, 2])
    np.testing.assert_array_equal(body[:, col["thread_tension"]], d["thread_tension"])
    np.testing.assert_array_equal(body[:, col["status"]], d["status"])
    # The binding's column list and the C++ CSV writer agree: as_dict() flattened in keys()
    # order is the CSV body, column for column.
    flat = np.column_stack([np.asarray(d[k], dtype=float).reshape(len(log), -1) for k in log.keys()])
    np.testing.assert_array_equal(body, flat)


def test_same_seed_same_log_other_seed_other_log():
    def run(seed):
        sim = simulator([m.Wind(mean=[0.5, 0.0, 0.0], gust_intensity=0.4, seed=seed,
                                drag_coefficient=7.7e-3)],
                        position_noise=1e-3, velocity_noise=1e-3, seed=seed)
        return sim.run(2.0).as_dict()

    a, b, c = run(1), run(1), run(2)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert not np.array_equal(a["p"], c["p"])
    assert not np.array_equal(a["disturbance_force"], c["disturbance_force"])
    # reset() restarts the same run.
    sim = simulator([m.Wind(gust_intensity=0.4, seed=3)], position_noise=1e-3, seed=3)
    first = sim.run(1.0).as_dict()
    sim.reset()
    again = sim.run(1.0).as_dict()
    np.testing.assert_array_equal(first["p"], again["p"])


def test_reset_from_dict_or_state_and_crash_report():
    sim = simulator()
    sim.reset({"p": [0.25, 0.0, -1.0], "rpy": [0.1, -0.05, 0.3]})
    np.testing.assert_allclose(sim.state.R, m.rotation_from_rpy(0.1, -0.05, 0.3), atol=1e-15)
    sim.reset(m.RigidBodyState(p=np.array([0.2, 0.0, -1.0])))
    assert sim.time == 0.0 and sim.state.p.tolist() == [0.2, 0.0, -1.0]

    dead = simulator([m.ModelMismatch(thrust_scale=1e-12)])  # no thrust: a free fall from 1 m
    log = dead.run(3.0)
    assert log.crashed and log.crash_reason == "floor" and dead.crashed and dead.stopped
    assert log.crash_time == pytest.approx(math.sqrt(2.0 / m.VehicleParams().gravity), abs=1.1e-3)
    assert log["t"][-1] == log.crash_time and log["p"][-1, 2] > 0.0
    assert not dead.step()


def test_controller_start_keyword_and_hover_phase():
    sim = m.Simulator(circle(), controller_config(m.TimeSource.clock), controller_start=1.0)
    assert sim.config.controller_start == 1.0
    d = sim.run(1.5).as_dict()
    hover = d["t"] < 1.0
    np.testing.assert_array_equal(d["tau"][hover], 0.0)
    np.testing.assert_allclose(d["p_ref"][hover], [[0.25, 0.0, -1.0]] * hover.sum(), atol=1e-15)
    # Tracking's clock starts at controller_start.
    after = d["t"] >= 1.0
    ticks = after & (np.round(d["t"] * 1000) % 10 == 0)
    np.testing.assert_allclose(d["tau"][ticks], d["t"][ticks] - 1.0, atol=1e-12)


def test_rigid_body_matches_scipy_on_euler_equations():
    vehicle = m.VehicleParams(inertia=np.array([1.0e-5, 2.0e-5, 2.6e-5]))
    inertia = vehicle.inertia
    body = m.RigidBody(vehicle)
    R0 = m.rotation_from_rpy(0.3, -0.2, 1.0)
    w0 = np.array([4.0, -3.0, 6.0])
    body.set_state(m.RigidBodyState(R=R0, omega=w0))
    dt, n = 1e-3, 2000
    for _ in range(n):
        body.step(dt, 0.0, np.zeros(3))

    def rhs(_, y):
        R = y[:9].reshape(3, 3)
        w = y[9:]
        hat = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        dw = (-np.cross(w, inertia * w)) / inertia
        return np.concatenate([(R @ hat).ravel(), dw])

    ref = solve_ivp(rhs, (0.0, n * dt), np.concatenate([R0.ravel(), w0]), method="DOP853",
                    rtol=1e-12, atol=1e-14)
    R_ref, w_ref = ref.y[:9, -1].reshape(3, 3), ref.y[9:, -1]
    x = body.state()
    np.testing.assert_allclose(x.omega, w_ref, atol=1e-7)
    angle = Rotation.from_matrix(x.R.T @ R_ref).magnitude()
    assert angle < 1e-7
    assert np.linalg.norm(x.omega - w0) > 0.5  # it did tumble


def test_mixer_wrench_matches_cross_products():
    vehicle = m.VehicleParams()
    mixer = m.Mixer(vehicle)
    d = vehicle.arm_length / math.sqrt(2.0)
    positions = np.array([[d, d, 0], [-d, d, 0], [-d, -d, 0], [d, -d, 0]])
    spin = np.array([1.0, -1.0, 1.0, -1.0])
    rng = np.random.default_rng(4)
    for f in rng.uniform(0.0, 0.12, size=(50, 4)):
        forces = np.stack([np.zeros(4), np.zeros(4), -f], axis=1)
        torque = np.cross(positions, forces).sum(axis=0)
        torque[2] += vehicle.thrust_to_torque * (spin * f).sum()
        np.testing.assert_allclose(mixer.wrench_from_forces(f), [f.sum(), *torque], atol=1e-16)
    out = mixer.mix(1.0, np.zeros(3))  # more than four motors give
    assert out.saturated and out.status & m.MixerStatus.thrust_lowered
    np.testing.assert_allclose(out.forces, vehicle.motor_thrust_max)
