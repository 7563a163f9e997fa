"""State sources of the ground station: the alpha-beta velocity filter, motion capture
through a stand-in of the motioncapture package's API, replay, and the health checks."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from manreg_core.crazyflie.sources import (
    AlphaBetaFilter,
    HealthMonitor,
    Measurement,
    MotionCapture,
    Replay,
)


def test_alpha_beta_velocity_beats_raw_difference() -> None:
    rng = np.random.default_rng(3)
    dt, v_true = 0.01, np.array([0.4, -0.2, 0.1])
    f = AlphaBetaFilter(0.5)
    raw_err, filt_err = [], []
    prev = None
    for k in range(400):
        t = k * dt
        y = v_true * t + rng.normal(0.0, 0.001, 3)  # 1 mm mocap noise
        f.update(t, y)
        if prev is not None and k > 100:
            raw_err.append(np.linalg.norm((y - prev) / dt - v_true))
            filt_err.append(np.linalg.norm(f.v - v_true))
        prev = y
    assert np.mean(filt_err) < 0.5 * np.mean(raw_err)
    # noise-free: exact on a constant velocity
    g = AlphaBetaFilter(0.5)
    for k in range(200):
        g.update(k * dt, v_true * k * dt)
    assert np.allclose(g.v, v_true, atol=1e-6)
    with pytest.raises(ValueError):
        AlphaBetaFilter(1.5)


class _FakeMocap:
    """The motioncapture API: waitForNextFrame(), rigidBodies {name: obj with position
    (3,) and rotation (w, x, y, z)}. A body on a circle in the mocap frame (z up)."""

    def __init__(self, clock) -> None:
        self.clock = clock
        self.k = 0
        self.rigidBodies = {}
        self.hide_from = math.inf

    def waitForNextFrame(self) -> None:
        self.k += 1
        t = self.k * 0.01
        self.clock.t = t
        if t >= self.hide_from:
            self.rigidBodies = {}
            return
        yaw = 0.5 * t  # counter-clockwise seen from above (z up)
        q = SimpleNamespace(w=math.cos(yaw / 2), x=0.0, y=0.0, z=math.sin(yaw / 2))
        pos = np.array([math.cos(t), math.sin(t), 1.0])
        self.rigidBodies = {"cf1": SimpleNamespace(position=pos, rotation=q)}


class _Clock:
    t = 0.0

    def __call__(self) -> float:
        return self.t


class _FakeCf:
    def __init__(self) -> None:
        self.sent = []
        self.extpos = SimpleNamespace(send_extpose=lambda *a: self.sent.append(a))


def test_motion_capture_source_converts_filters_and_forwards() -> None:
    clock = _Clock()
    fake = _FakeMocap(clock)
    module = SimpleNamespace(connect=lambda kind, opts: fake)
    src = MotionCapture("vicon", "10.0.0.1", "cf1", module=module, clock=clock)
    src.connect()
    cf = _FakeCf()
    src._cf = cf
    for _ in range(300):
        assert src.process_frame()
    meas = src.latest()
    t = clock.t
    # NED: x north = mocap x, y east = -mocap y, z down = -mocap z
    assert np.allclose(meas.z[:3], [math.cos(t), -math.sin(t), -1.0], atol=1e-9)
    v_true = np.array([-math.sin(t), -math.cos(t), 0.0])
    # the filter's velocity (its lag on this 1 m/s^2 turn at 100 Hz is ~ a dt (1 / beta - 1/2))
    assert np.linalg.norm(meas.z[3:6] - v_true) < 0.04
    assert meas.z[6] == pytest.approx(-0.5 * t, abs=1e-9)  # NED yaw = -(z-up yaw)
    # the pose went to the Crazyflie as external pose, in its own frame, quaternion x, y, z, w
    x, y, z, qx, qy, qz, qw = cf.sent[-1]
    assert (x, y, z) == pytest.approx((math.cos(t), math.sin(t), 1.0))
    assert (qw, qz) == pytest.approx((math.cos(0.25 * t), math.sin(0.25 * t)))
    # a body the system lost: nothing published, counted
    fake.hide_from = 0.0
    assert not src.process_frame()
    assert src.missing == 1 and src.latest().seq == meas.seq


def test_motion_capture_without_the_package() -> None:
    import importlib.util

    if importlib.util.find_spec("motioncapture") is not None:
        pytest.skip("motioncapture is installed")
    with pytest.raises(RuntimeError, match="motioncapture"):
        MotionCapture("vicon", "10.0.0.1", "cf1").connect()


def test_replay_publishes_against_the_clock() -> None:
    clock = _Clock()
    z = np.zeros((5, 7))
    z[:, 0] = np.arange(5)
    src = Replay([0.0, 0.1, 0.2, 0.3, 0.4], z, clock=clock)
    assert src.latest() is None
    clock.t = 10.0
    src.start()
    clock.t = 10.25
    m = src.latest()
    assert m.z[0] == 2.0 and m.t == pytest.approx(10.2)


def test_health_monitor_stale_frozen_jump() -> None:
    h = HealthMonitor(stale_timeout=0.1, frozen_timeout=0.15, jump_distance=0.25)
    z = np.array([0.0, 0.0, -1.0, 0.1, 0.0, 0.0, 0.0])
    assert not h.check(0.0, None).ok
    for k in range(10):  # live: moving with its velocity
        zk = z.copy()
        zk[0] = 0.1 * k * 0.01
        assert h.check(k * 0.01, Measurement(k * 0.01, zk, None, k + 1)).ok
    last = Measurement(0.09, zk, None, 10)
    assert h.check(0.15, last).ok
    stale = h.check(0.25, last)
    assert not stale.ok and stale.problem == "stale"
    # frozen: new packets with identical values
    h2 = HealthMonitor()
    results = [h2.check(k * 0.01, Measurement(k * 0.01, z.copy(), None, k + 1)) for k in range(30)]
    assert results[5].ok
    assert results[-1].problem == "frozen"
    # a jump the velocity does not explain
    h3 = HealthMonitor()
    assert h3.check(0.0, Measurement(0.0, z.copy(), None, 1)).ok
    z2 = z.copy()
    z2[1] += 0.5
    j = h3.check(0.01, Measurement(0.01, z2, None, 2))
    assert not j.ok and j.problem == "jump"
