"""State sources for the ground station: each gives manreg's NED z = [p; v; psi] with the
time it was measured (the ground station's perf_counter clock).

- CrazyflieEstimate: the Crazyflie's own estimate through cflib logging (Lighthouse,
  Flow deck, or an estimator fed by external pose).
- MotionCapture: the ``motioncapture`` package (Vicon, OptiTrack, Qualisys, VRPN); the
  velocity from an alpha-beta filter, the pose also sent to the Crazyflie as external pose.
- Replay: recorded samples played against the clock (tests, dry runs).

A HealthMonitor flags stale (no new sample), frozen (identical samples) and jumping
(a position step the filter did not predict) measurements.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

from . import convert


@dataclass
class Measurement:
    t: float  # s, perf_counter when it arrived
    z: np.ndarray  # [p; v; psi] NED SI
    rpy: Optional[np.ndarray] = None  # rad, when the source has the attitude
    seq: int = 0


class AlphaBetaFilter:
    """Position and velocity from position samples: predict x += v dt, residual r = y - x,
    correct x += alpha r, v += beta r / dt. beta defaults to alpha^2 / (2 - alpha) (the
    Benedict-Bordner choice); stable for 0 < alpha < 1, 0 < beta < 4 - 2 alpha."""

    def __init__(self, alpha: float = 0.5, beta: Optional[float] = None, dims: int = 3):
        if not (0.0 < alpha < 1.0):
            raise ValueError(f"alpha must be in (0, 1), got {alpha}")
        self.alpha = alpha
        self.beta = alpha * alpha / (2.0 - alpha) if beta is None else beta
        if not (0.0 < self.beta < 4.0 - 2.0 * alpha):
            raise ValueError(f"beta must be in (0, 4 - 2 alpha), got {self.beta}")
        self.x: Optional[np.ndarray] = None
        self.v = np.zeros(dims)
        self.t: Optional[float] = None

    def predict(self, t: float) -> Optional[np.ndarray]:
        if self.x is None or self.t is None:
            return None
        return self.x + self.v * (t - self.t)

    def update(self, t: float, y: Sequence[float]) -> None:
        y = np.asarray(y, dtype=float)
        if self.x is None or self.t is None:
            self.x, self.t = y.copy(), t
            return
        dt = t - self.t
        if not dt > 0.0:
            return
        pred = self.x + self.v * dt
        r = y - pred
        self.x = pred + self.alpha * r
        self.v = self.v + (self.beta / dt) * r
        self.t = t


class StateSource:
    """Base: latest() gives the newest Measurement or None."""

    name = "source"

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: Optional[Measurement] = None
        self._seq = 0

    def _publish(self, t: float, z: np.ndarray, rpy: Optional[np.ndarray] = None) -> None:
        with self._lock:
            self._seq += 1
            self._latest = Measurement(t, np.asarray(z, float), rpy, self._seq)

    def latest(self) -> Optional[Measurement]:
        with self._lock:
            return self._latest

    def start(self, cf: Any) -> None:  # cf: cflib Crazyflie (or None)
        pass

    def stop(self) -> None:
        pass


class CrazyflieEstimate(StateSource):
    """stateEstimate.* through two 100 Hz log blocks (a block carries at most 26 bytes)."""

    name = "crazyflie"

    def __init__(self, period_ms: int = 10, clock: Callable[[], float] = time.perf_counter):
        super().__init__()
        self.period_ms = period_ms
        self.clock = clock
        self._attitude: Dict[str, float] = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0}
        self._configs: List[Any] = []

    def start(self, cf: Any) -> None:
        from cflib.crazyflie.log import LogConfig

        pos = LogConfig(name="manreg_pv", period_in_ms=self.period_ms)
        for n in ("x", "y", "z", "vx", "vy", "vz"):
            pos.add_variable(f"stateEstimate.{n}", "float")
        att = LogConfig(name="manreg_att", period_in_ms=self.period_ms)
        for n in ("roll", "pitch", "yaw"):
            att.add_variable(f"stateEstimate.{n}", "float")
        for conf, cb in ((att, self._on_attitude), (pos, self._on_position)):
            cf.log.add_config(conf)
            conf.data_received_cb.add_callback(cb)
            conf.start()
            self._configs.append(conf)

    def _on_attitude(self, timestamp: int, data: Dict[str, float], conf: Any) -> None:
        self._attitude = {k.split(".")[1]: v for k, v in data.items()}

    def _on_position(self, timestamp: int, data: Dict[str, float], conf: Any) -> None:
        e = {k.split(".")[1]: v for k, v in data.items()}
        e.update(self._attitude)
        p, v, rpy = convert.estimate_to_ned(e)
        self._publish(self.clock(), np.concatenate([p, v, [rpy[2]]]), rpy)

    def stop(self) -> None:
        for conf in self._configs:
            try:
                conf.stop()
            except Exception:  # the link may already be gone
                pass
        self._configs = []


class MotionCapture(StateSource):
    """A rigid body from the ``motioncapture`` package (imported when started).

    motioncapture's API: ``mc = motioncapture.connect(type, {"hostname": host})``;
    ``mc.waitForNextFrame()``; ``mc.rigidBodies`` maps names to objects with ``position``
    (3, m) and ``rotation`` (a quaternion with w, x, y, z). The mocap frame is taken as the
    Crazyflie's world (x forward, y left, z up), the body frame as FLU.
    """

    name = "mocap"

    def __init__(self, system: str, hostname: str, body: str, *, send_extpose: bool = True,
                 alpha: float = 0.5, module: Any = None,
                 clock: Callable[[], float] = time.perf_counter):
        super().__init__()
        self.system, self.hostname, self.body = system, hostname, body
        self.send_extpose = send_extpose
        self.filter = AlphaBetaFilter(alpha)
        self.yaw_filter = AlphaBetaFilter(alpha, dims=1)
        self.module = module
        self.clock = clock
        self.frames = 0
        self.missing = 0
        self._running = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._cf: Any = None
        self._mc: Any = None
        self._yaw_prev: Optional[float] = None
        self._yaw_turns = 0.0

    def connect(self) -> None:
        mod = self.module
        if mod is None:
            try:
                import motioncapture as mod  # type: ignore
            except ImportError:
                raise RuntimeError("the motion-capture source needs the 'motioncapture' package "
                                   "(pip install motioncapture)") from None
        self._mc = mod.connect(self.system, {"hostname": self.hostname})

    def start(self, cf: Any) -> None:
        if self._mc is None:
            self.connect()
        self._cf = cf
        self._running.set()
        self._thread = threading.Thread(target=self._loop, name="mocap", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    def process_frame(self) -> bool:
        """One frame: filter, publish, forward to the Crazyflie. False if the body is missing."""
        self._mc.waitForNextFrame()
        t = self.clock()
        bodies = self._mc.rigidBodies
        obj = bodies.get(self.body) if hasattr(bodies, "get") else dict(bodies.items()).get(self.body)
        if obj is None:
            self.missing += 1
            return False
        pos_cf = np.asarray(obj.position, dtype=float).reshape(3)
        q = obj.rotation
        q_cf = np.array([q.w, q.x, q.y, q.z], dtype=float)
        if not (np.all(np.isfinite(pos_cf)) and np.all(np.isfinite(q_cf))):
            self.missing += 1
            return False
        self.frames += 1
        q_ned = convert.quat_cf_to_ned(q_cf)
        rpy = np.array(convert.rpy_from_quat(q_ned))
        # yaw unwrapped for the filter, wrapped again for z
        if self._yaw_prev is not None:
            d = rpy[2] - self._yaw_prev
            if d > math.pi:
                self._yaw_turns -= 2 * math.pi
            elif d < -math.pi:
                self._yaw_turns += 2 * math.pi
        self._yaw_prev = rpy[2]
        p_ned = convert.cf_to_ned(pos_cf)
        self.filter.update(t, p_ned)
        self.yaw_filter.update(t, [rpy[2] + self._yaw_turns])
        z = np.concatenate([p_ned, self.filter.v, [rpy[2]]])
        self._publish(t, z, rpy)
        if self.send_extpose and self._cf is not None:
            self._cf.extpos.send_extpose(pos_cf[0], pos_cf[1], pos_cf[2],
                                         q_cf[1], q_cf[2], q_cf[3], q_cf[0])
        return True

    def _loop(self) -> None:
        while self._running.is_set():
            try:
                self.process_frame()
            except Exception:  # a dropped mocap connection shows up as a stale source
                self.missing += 1
                time.sleep(0.01)


class Replay(StateSource):
    """Samples (t_k, z_k) published when the clock passes t_k after start()."""

    name = "replay"

    def __init__(self, t: Sequence[float], z: np.ndarray, clock: Callable[[], float] = time.perf_counter):
        super().__init__()
        self.t = np.asarray(t, float)
        self.z = np.asarray(z, float).reshape(-1, 7)
        if self.t.size != self.z.shape[0] or self.t.size == 0:
            raise ValueError("replay needs as many times as states, at least one")
        self.clock = clock
        self.t0: Optional[float] = None

    def start(self, cf: Any = None) -> None:
        self.t0 = self.clock()

    def latest(self) -> Optional[Measurement]:
        if self.t0 is None:
            return None
        k = int(np.searchsorted(self.t, self.clock() - self.t0, side="right")) - 1
        if k < 0:
            return None
        return Measurement(self.t0 + self.t[k], self.z[k].copy(), None, k + 1)


@dataclass
class Health:
    ok: bool
    problem: str = ""  # "stale", "frozen", "jump" or ""
    detail: str = ""


class HealthMonitor:
    """Stale: no new sample for `stale_timeout`. Frozen: the same values for
    `frozen_timeout` (a live sensor never repeats a float exactly). Jump: a position more
    than `jump_distance` from where the last sample and its velocity put it."""

    def __init__(self, stale_timeout: float = 0.1, frozen_timeout: float = 0.15,
                 jump_distance: float = 0.25):
        self.stale_timeout = stale_timeout
        self.frozen_timeout = frozen_timeout
        self.jump_distance = jump_distance
        self._last: Optional[Measurement] = None
        self._same_since: Optional[float] = None

    def check(self, now: float, m: Optional[Measurement]) -> Health:
        if m is None:
            return Health(False, "stale", "no measurement yet")
        if not np.all(np.isfinite(m.z)):
            return Health(False, "jump", "a non-finite measurement")
        age = now - m.t
        if age > self.stale_timeout:
            return Health(False, "stale", f"the newest measurement is {age * 1e3:.0f} ms old")
        last = self._last
        if last is not None and m.seq != last.seq:
            dt = m.t - last.t
            pred = last.z[:3] + last.z[3:6] * dt
            jump = float(np.linalg.norm(m.z[:3] - pred))
            if jump > self.jump_distance:
                self._last = m
                return Health(False, "jump", f"the position jumped {jump:.2f} m")
            if np.array_equal(m.z, last.z):
                if self._same_since is None:
                    self._same_since = last.t
            else:
                self._same_since = None
        self._last = m
        if self._same_since is not None and m.t - self._same_since > self.frozen_timeout:
            return Health(False, "frozen", f"identical measurements for "
                          f"{(m.t - self._same_since) * 1e3:.0f} ms")
        return Health(True)
