"""The ground station of the paper's architecture on a Crazyflie: a state source in, the
outer loop (manreg's Controller, tracking or maneuver regulation with the same gains) at
100 Hz, legacy attitude (or rate) setpoints out through cflib, the onboard 500 Hz loop
doing the rest.

The flight: connect, pre-flight checks (link, battery, estimator settled, the geofence
contains the whole flight), arm, take off to p_d(0), hover, the maneuver, hover, land,
stop, disarm. Every command is checked before it is sent; anything wrong ends the flight
with a landing (or a motor stop, configurable) and the log says why. The setpoint stream
always ends with the generic commander's stop setpoint.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import convert
from .sources import (
    CrazyflieEstimate,
    HealthMonitor,
    Measurement,
    MotionCapture,
    Replay,
    StateSource,
)

# Exit codes of `manreg fly` (cli.py: 0 ok, 1 runtime failure, 2 usage).
EXIT_OK = 0
EXIT_FAILURE = 1  # nothing flew: no link, a failed pre-flight check
EXIT_USAGE = 2    # bad URI, options, a trajectory outside the geofence
EXIT_ABORTED = 3  # it flew, and a safety action (landing or motor stop) ended the flight

PHASES = {"takeoff": 1, "hover_start": 2, "maneuver": 3, "hover_end": 4, "landing": 5,
          "blind_descent": 6, "stopped": 7}
URI_PATTERN = re.compile(r"^(radio|udp|usb|tcp|serial|prrt)://\S+$")


class FlightSetupError(ValueError):
    """The flight cannot be attempted as configured (exit 2)."""


class FlightError(RuntimeError):
    """Nothing took off: the link or a pre-flight check failed (exit 1)."""


@dataclass
class Geofence:
    """An axis-aligned box in NED (m). The default: 4 m x 4 m, floor to 2.5 m altitude."""

    lo: Tuple[float, float, float] = (-2.0, -2.0, -2.5)
    hi: Tuple[float, float, float] = (2.0, 2.0, 0.1)

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise FlightSetupError(f"geofence corners must be 3 finite numbers each, got {self.lo}, {self.hi}")
        if not np.all(lo < hi):
            raise FlightSetupError(f"geofence: every lower corner value must be below the upper one, "
                                   f"got lo={tuple(lo)}, hi={tuple(hi)}")

    def contains(self, p: Sequence[float], margin: float = 0.0) -> bool:
        p = np.asarray(p, float)
        return bool(np.all(p >= np.asarray(self.lo) + margin) and np.all(p <= np.asarray(self.hi) - margin))

    def first_outside(self, points: np.ndarray, margin: float = 0.0) -> Optional[np.ndarray]:
        pts = np.asarray(points, float).reshape(-1, 3)
        bad = np.any(pts < np.asarray(self.lo) + margin, axis=1) | np.any(pts > np.asarray(self.hi) - margin, axis=1)
        return pts[np.argmax(bad)] if bad.any() else None


@dataclass
class FlightConfig:
    uri: str
    trajectory: Any  # manreg_core.Trajectory (NED)
    controller: str = "maneuver-regulation"  # or "tracking"
    gains: Any = None
    vehicle: Any = None
    controller_options: Dict[str, Any] = field(default_factory=dict)
    mode: str = "attitude"  # or "rate": thrust and body rates (flightmode.stabMode* = 0)
    rate: float = 100.0  # Hz, the outer loop
    attitude_gain: float = 6.0  # 1/s, the angle loop on the ground in rate mode (firmware's Kp)
    laps: float = 1.0  # periods of a periodic maneuver
    settle: float = 1.0  # s flown after a finite maneuver's end, hover after a periodic one
    hover_before: float = 1.0  # s at p_d(0) before the maneuver
    takeoff_time: float = 2.0  # s
    landing_time: float = 2.0  # s
    geofence: Geofence = field(default_factory=Geofence)
    fence_margin: float = 0.05  # m the planned flight keeps inside the fence
    max_tilt: float = math.radians(30.0)  # rad, command limit
    max_speed: float = 2.0  # m/s, measured; above it the vehicle lands
    min_battery: float = 3.2  # V in flight (below: land)
    preflight_battery: float = 3.7  # V before take-off
    on_interrupt: str = "land"  # Ctrl-C: "land" (a second one stops) or "stop"
    on_state_loss: str = "land"  # stale/frozen/jumping state: "land" (blind descent) or "stop"
    stale_timeout: float = 0.25  # s (25 periods at 100 Hz: a loaded ground station is not a lost sensor)
    frozen_timeout: float = 0.15  # s
    jump_distance: float = 0.25  # m
    link_timeout: float = 0.5  # s without any packet from the vehicle: the link is lost
    connect_timeout: float = 10.0  # s
    max_variance: float = 1e-3  # m^2, kalman.varP* below it: the estimator has settled
    link_min_rate: float = 0.8  # fraction of the expected log packets in the link check
    source: str = "crazyflie"  # "crazyflie", "mocap" or "replay"
    mocap_system: str = "vicon"
    mocap_host: str = ""
    mocap_body: str = "cf"
    mocap_module: Any = None  # a stand-in for the motioncapture package (tests)
    replay: Optional[Tuple[np.ndarray, np.ndarray]] = None
    thrust_map: convert.ThrustMap = convert.DEFAULT_THRUST_MAP
    install_sigint: bool = True
    # Run the outer loop's thread under SCHED_FIFO (Linux, needs the permission) so that a
    # loaded machine does not delay it; it sleeps between periods, so it cannot starve others.
    realtime: bool = False
    print_fn: Optional[Callable[[str], None]] = None

    def validate(self) -> None:
        if not isinstance(self.uri, str) or not URI_PATTERN.match(self.uri):
            raise FlightSetupError(f"--uri {self.uri!r}: not a cflib URI (radio://0/80/2M/E7E7E7E7E7, "
                                   f"udp://127.0.0.1:19850, usb://0, ...)")
        if self.uri.startswith("udp://"):
            m = re.match(r"^udp://([^:/]+):(\d+)$", self.uri)
            if not m or not (0 < int(m.group(2)) < 65536):
                raise FlightSetupError(f"--uri {self.uri!r}: a UDP URI is udp://HOST:PORT")
        from ..scenarios import controller_name

        try:
            self.controller = controller_name(self.controller)
        except ValueError as e:
            raise FlightSetupError(str(e)) from None
        if self.controller not in ("tracking", "maneuver-regulation"):
            raise FlightSetupError(f"controller must be tracking or maneuver-regulation, got {self.controller!r}")
        for name, allowed in (("mode", ("attitude", "rate")), ("on_interrupt", ("land", "stop")),
                              ("on_state_loss", ("land", "stop")),
                              ("source", ("crazyflie", "mocap", "replay"))):
            if getattr(self, name) not in allowed:
                raise FlightSetupError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        for name in ("rate", "takeoff_time", "landing_time", "max_speed", "laps", "attitude_gain",
                     "stale_timeout", "frozen_timeout", "jump_distance", "link_timeout", "connect_timeout"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise FlightSetupError(f"{name} must be finite and > 0, got {v}")
        for name in ("settle", "hover_before", "fence_margin"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise FlightSetupError(f"{name} must be finite and >= 0, got {v}")
        if not (0 < self.max_tilt < math.pi / 2):
            raise FlightSetupError(f"max_tilt must be in (0, 90) degrees, got {math.degrees(self.max_tilt)}")
        if self.source == "mocap" and not self.mocap_host and self.mocap_module is None:
            raise FlightSetupError("the mocap source needs --mocap-host")
        if self.source == "replay" and self.replay is None:
            raise FlightSetupError("the replay source needs recorded samples")


# --- small trajectory helpers -------------------------------------------------------------


def min_jerk(start: Sequence[float], end: Sequence[float], duration: float, yaw0: float = 0.0,
             yaw1: float = 0.0):
    """A rest-to-rest quintic (minimum jerk) from start to end (NED), yaw from yaw0 to yaw1."""
    from .. import _core

    T = float(duration)
    coeffs = np.zeros((1, 4, 10))
    # s(u) = 10 u^3 - 15 u^4 + 6 u^5, u = t / T
    shape = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0]) / (T ** np.arange(6))
    for c, (a, b) in enumerate(zip(list(start) + [yaw0], list(end) + [yaw1])):
        coeffs[0, c, 0] = a
        coeffs[0, c, :6] += (b - a) * shape
    return _core.Trajectory.piecewise_polynomial([T], coeffs, False)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def planned_points(cfg: FlightConfig, start: Sequence[float]) -> np.ndarray:
    """Every point the flight plans to pass: take-off, the maneuver, landing (NED)."""
    from ..scenarios import trajectory_path

    traj = cfg.trajectory
    path = trajectory_path(traj, 0.01)
    p0 = np.asarray(traj.state(0.0)[:3])
    pts = [np.asarray(start, float).reshape(1, 3), path]
    for s in np.linspace(0.0, 1.0, 21):
        pts.append((np.asarray(start) + s * (p0 - np.asarray(start))).reshape(1, 3))
    end = path[-1]
    pts.append(np.array([[end[0], end[1], 0.0]]))
    return np.vstack(pts)


# --- the flight ---------------------------------------------------------------------------


class _Interrupted(Exception):
    pass


class GroundStation:
    """One flight. ``fly()`` returns the FlightLog (also on an aborted flight); it raises
    FlightSetupError / FlightError when nothing took off."""

    def __init__(self, config: FlightConfig):
        config.validate()
        self.cfg = config
        from .. import _core

        self._core = _core
        self.vehicle = config.vehicle or _core.VehicleParams()
        if self.vehicle.max_tilt > config.max_tilt:
            self.vehicle.max_tilt = config.max_tilt
        self.gains = config.gains or _core.Gains()
        self.period = 1.0 / config.rate
        self.events: List[Dict[str, Any]] = []
        self.reason = ""
        self.aborted = False
        self.interrupts: List[float] = []
        self._wake = threading.Event()
        self._link_lost = threading.Event()
        self._link_error = ""
        self._last_packet = 0.0
        self._last_log = 0.0
        self._telemetry: Dict[str, float] = {}
        self.cf: Any = None
        self.source: Optional[StateSource] = None
        self.t0 = time.perf_counter()
        self.rows: Dict[str, List[Any]] = {}
        self.stop_sent_at: Optional[float] = None
        self.sent = 0

    # --- reporting -----------------------------------------------------------------------

    def say(self, text: str) -> None:
        if self.cfg.print_fn is not None:
            self.cfg.print_fn(text)

    def event(self, name: str, **info: Any) -> None:
        e = {"t": round(time.perf_counter() - self.t0, 4), "event": name, **info}
        self.events.append(e)
        self.say(f"[{e['t']:7.3f} s] {name}" + ("" if not info else " " + json.dumps(info)))

    # --- link ----------------------------------------------------------------------------

    def _packet_received(self, pk: Any) -> None:
        now = time.perf_counter()
        self._last_packet = now
        if pk.port == 5 and pk.channel == 2:
            self._last_log = now

    def connect(self) -> None:
        try:
            import cflib.crtp
            from cflib.crazyflie import Crazyflie
        except ImportError:
            raise FlightError("manreg fly needs cflib: pip install \".[crazyflie]\"") from None
        # without a cache directory cflib warns on every TOC; that is the intended setup
        logging.getLogger("cflib.crazyflie.toccache").setLevel(logging.ERROR)
        cflib.crtp.init_drivers()
        cf = Crazyflie(rw_cache=None)
        done = threading.Event()
        failure: List[str] = []

        def failed(uri, msg):
            failure.append(str(msg).strip().splitlines()[0] if str(msg).strip() else "failed")
            done.set()

        def lost(uri, msg):
            self._link_error = str(msg).strip().splitlines()[0] if str(msg).strip() else "lost"
            self._link_lost.set()
            self._wake.set()

        cf.fully_connected.add_callback(lambda uri: done.set())
        cf.connection_failed.add_callback(failed)
        cf.connection_lost.add_callback(lost)
        cf.packet_received.add_callback(self._packet_received)
        self.event("connecting", uri=self.cfg.uri)
        cf.open_link(self.cfg.uri)
        if not done.wait(self.cfg.connect_timeout) or failure or not cf.is_connected():
            why = failure[0] if failure else f"no answer within {self.cfg.connect_timeout:g} s"
            try:
                cf.close_link()
            except Exception:
                pass
            raise FlightError(f"cannot connect to {self.cfg.uri}: {why}")
        self.cf = cf
        self.event("connected", protocol=cf.platform.get_protocol_version())

    def _telemetry_cb(self, timestamp: int, data: Dict[str, float], conf: Any) -> None:
        self._telemetry.update(data)
        self._telemetry["_count"] = self._telemetry.get("_count", 0) + 1

    def _start_telemetry(self) -> None:
        from cflib.crazyflie.log import LogConfig

        conf = LogConfig(name="manreg_health", period_in_ms=100)
        for name, kind in (("pm.vbat", "float"), ("pm.state", "int8_t"), ("kalman.varPX", "float"),
                           ("kalman.varPY", "float"), ("kalman.varPZ", "float")):
            conf.add_variable(name, kind)
        self.cf.log.add_config(conf)
        conf.data_received_cb.add_callback(self._telemetry_cb)
        conf.start()

    def _make_source(self) -> StateSource:
        c = self.cfg
        if c.source == "crazyflie":
            return CrazyflieEstimate(period_ms=int(round(1000.0 / c.rate)))
        if c.source == "mocap":
            return MotionCapture(c.mocap_system, c.mocap_host, c.mocap_body, module=c.mocap_module)
        t, z = c.replay  # type: ignore[misc]
        return Replay(t, z)

    # --- pre-flight ----------------------------------------------------------------------

    def check_plan(self, start: Sequence[float]) -> None:
        c = self.cfg
        bad = c.geofence.first_outside(planned_points(c, start), c.fence_margin)
        if bad is not None:
            raise FlightSetupError(
                f"the flight leaves the geofence lo={tuple(c.geofence.lo)} hi={tuple(c.geofence.hi)} "
                f"(margin {c.fence_margin:g} m) at {np.round(bad, 3).tolist()} m NED")

    def preflight(self) -> np.ndarray:
        c = self.cfg
        t_end = time.perf_counter() + 3.0
        m = None
        while time.perf_counter() < t_end:
            m = self.source.latest()
            if m is not None and self._telemetry.get("_count", 0) >= 2:
                break
            time.sleep(0.02)
        if m is None:
            raise FlightError(f"pre-flight: no state from the {self.source.name} source within 3 s")
        # link: the log packets of 0.5 s against what was asked for
        seq0 = m.seq
        time.sleep(0.5)
        m = self.source.latest()
        got = (m.seq - seq0) if m else 0
        want = 0.5 * c.rate if c.source == "crazyflie" else 1
        if got < c.link_min_rate * want:
            raise FlightError(f"pre-flight: link quality: {got} of {want:.0f} state packets in 0.5 s")
        vbat = self._telemetry.get("pm.vbat", math.nan)
        if not (vbat >= c.preflight_battery):
            raise FlightError(f"pre-flight: battery {vbat:.2f} V, below {c.preflight_battery:.2f} V")
        var = max(self._telemetry.get(f"kalman.varP{a}", math.inf) for a in "XYZ")
        t_end = time.perf_counter() + 2.0
        while not var < c.max_variance and time.perf_counter() < t_end:
            time.sleep(0.05)
            var = max(self._telemetry.get(f"kalman.varP{a}", math.inf) for a in "XYZ")
        if not var < c.max_variance:
            raise FlightError(f"pre-flight: estimator not settled (position variance {var:.2g} m^2)")
        p = m.z[:3]
        if not c.geofence.contains(p):
            raise FlightError(f"pre-flight: the vehicle at {np.round(p, 3).tolist()} m NED is outside the geofence")
        self.check_plan([p[0], p[1], min(p[2], 0.0)])
        self.event("preflight_ok", battery=round(vbat, 3), variance=var, state_packets=got)
        return m.z.copy()

    # --- commands ------------------------------------------------------------------------

    def _setpoint(self, cmd: Any, m: Optional[Measurement]) -> convert.LegacySetpoint:
        c = self.cfg
        thrust, roll, pitch, yaw_rate = cmd.thrust, cmd.roll, cmd.pitch, cmd.yaw_rate
        if not all(math.isfinite(v) for v in (thrust, roll, pitch, yaw_rate)):
            raise ValueError("a non-finite command")
        tilt = math.acos(max(-1.0, min(1.0, math.cos(roll) * math.cos(pitch))))
        if tilt > c.max_tilt + 1e-6:
            s = c.max_tilt / tilt
            roll, pitch = roll * s, pitch * s
        if c.mode == "attitude":
            return convert.attitude_setpoint(thrust, roll, pitch, yaw_rate, c.thrust_map)
        # rate mode: the angle loop on the ground (P, the firmware's gain) and exact Euler
        # kinematics omega = W(roll, pitch) [roll', pitch', yaw']
        rpy = m.rpy if (m is not None and m.rpy is not None) else np.zeros(3)
        k = c.attitude_gain
        dr, dp = k * (roll - rpy[0]), k * (pitch - rpy[1])
        sr, cr, sp, cp = math.sin(rpy[0]), math.cos(rpy[0]), math.sin(rpy[1]), math.cos(rpy[1])
        p_rate = dr - sp * yaw_rate
        q_rate = cr * dp + sr * cp * yaw_rate
        return convert.rate_setpoint(thrust, (p_rate, q_rate), yaw_rate, c.thrust_map)

    def _send(self, sp: convert.LegacySetpoint) -> None:
        if not sp.finite():
            raise ValueError(f"refusing to send a non-finite setpoint {sp}")
        if self.cf is not None and not self._link_lost.is_set():
            self.cf.commander.send_setpoint(sp.roll, sp.pitch, sp.yawrate, sp.thrust)
            self.sent += 1

    def send_stop(self) -> None:
        if self.cf is not None and not self._link_lost.is_set():
            self.cf.commander.send_stop_setpoint()
        self.stop_sent_at = time.perf_counter()
        self.event("stop_setpoint")

    # --- the loop ------------------------------------------------------------------------

    def _controller(self, trajectory: Any, time_source: str) -> Any:
        core = self._core
        config = core.ControllerConfig(vehicle=self.vehicle, gains=self.gains,
                                       time_source=core.TimeSource.clock if time_source == "tracking"
                                       else core.TimeSource.projection)
        for k, v in self.cfg.controller_options.items():
            setattr(config, k, v)
        config.validate()
        return core.Controller(trajectory, config)

    def _log_row(self, now: float, phase: str, m: Optional[Measurement], out: Any,
                 sp: Optional[convert.LegacySetpoint], period: float, cmd: Any) -> None:
        r = self.rows
        nan3 = [math.nan] * 3

        def put(k, v):
            r.setdefault(k, []).append(v)

        put("t", now - self.t0)
        put("p", m.z[:3].tolist() if m else nan3)
        put("v", m.z[3:6].tolist() if m else nan3)
        put("rpy", (m.rpy.tolist() if m is not None and m.rpy is not None
                    else ([math.nan, math.nan, float(m.z[6])] if m else nan3)))
        put("omega", nan3)
        put("tau", out.tau if out is not None else math.nan)
        put("p_ref", out.z_ref[:3].tolist() if out is not None else nan3)
        put("v_ref", out.z_ref[3:6].tolist() if out is not None else nan3)
        put("yaw_ref", float(out.z_ref[6]) if out is not None else math.nan)
        put("thrust_cmd", cmd.thrust if cmd is not None else 0.0)
        put("roll_cmd", cmd.roll if cmd is not None else 0.0)
        put("pitch_cmd", cmd.pitch if cmd is not None else 0.0)
        put("yaw_rate_cmd", cmd.yaw_rate if cmd is not None else 0.0)
        put("thrust", self.cfg.thrust_map.newtons(sp.thrust) if sp is not None else 0.0)
        put("motor_forces", [math.nan] * 4)
        put("motor_saturated", False)
        put("status", int(out.status) if out is not None else 0)
        put("projection_status", int(getattr(out.projection.status, "value", 0)) if out is not None else 0)
        put("lyapunov", out.lyapunov if out is not None else math.nan)
        put("disturbance_force", [0.0, 0.0, 0.0])
        put("payload_position", nan3)
        put("thread_tension", math.nan)
        put("phase", PHASES[phase])
        put("period", period)
        put("state_age", (now - m.t) if m else math.nan)
        put("thrust_counts", sp.thrust if sp is not None else 0)

    def _sleep_until(self, deadline: float) -> None:
        while True:
            left = deadline - time.perf_counter()
            if left <= 0 or self._wake.is_set():
                return
            self._wake.wait(left)

    def _on_sigint(self, signum, frame) -> None:
        self.interrupts.append(time.perf_counter())
        self._wake.set()

    def _realtime(self) -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
            self.event("realtime", policy="SCHED_FIFO")
        except (AttributeError, OSError, PermissionError) as e:
            self.event("realtime_unavailable", error=str(e))

    def fly(self) -> "FlightLog":
        c = self.cfg
        if c.realtime:
            self._realtime()
        old_handler = None
        if c.install_sigint and threading.current_thread() is threading.main_thread():
            old_handler = signal.signal(signal.SIGINT, self._on_sigint)
        try:
            # The geofence against the maneuver itself is checked before anything connects.
            p0 = np.asarray(c.trajectory.state(0.0)[:3])
            self.check_plan([p0[0], p0[1], 0.0])
            self.connect()
            try:
                self.source = self._make_source()
                self.source.start(self.cf)
                self._start_telemetry()
                if c.source == "mocap":
                    self._reset_estimator()
                z0 = self.preflight()
                return self._flight(z0)
            finally:
                self._shutdown()
        finally:
            if old_handler is not None:
                signal.signal(signal.SIGINT, old_handler)

    def _reset_estimator(self) -> None:
        """Restart the Crazyflie's Kalman filter once external poses arrive, so that it starts
        from the motion-capture position (as cflib's examples do)."""
        t_end = time.perf_counter() + 2.0
        while self.source.latest() is None and time.perf_counter() < t_end:
            time.sleep(0.02)
        self.cf.param.set_value("kalman.resetEstimation", "1")
        time.sleep(0.1)
        self.cf.param.set_value("kalman.resetEstimation", "0")
        self.event("estimator_reset")

    def _set_stab_mode(self, value: int) -> None:
        """flightmode.stabModeRoll/Pitch: 0 rate, 1 angle (crtp_commander_rpyt.c); waits for
        the vehicle to echo both writes."""
        echoed = threading.Event()
        seen: Dict[str, str] = {}

        def cb(name, val):
            seen[name] = val
            if all(seen.get(f"flightmode.stabMode{a}") == str(value) for a in ("Roll", "Pitch")):
                echoed.set()

        for axis in ("Roll", "Pitch"):
            self.cf.param.add_update_callback(group="flightmode", name=f"stabMode{axis}", cb=cb)
            self.cf.param.set_value(f"flightmode.stabMode{axis}", value)
        if not echoed.wait(2.0):
            raise FlightError(f"the vehicle did not confirm flightmode.stabModeRoll/Pitch = {value}")
        self.event("stab_mode", value=value)

    def _shutdown(self) -> None:
        if self.source is not None:
            self.source.stop()
        cf = self.cf
        if cf is None:
            return
        if not self._link_lost.is_set() and cf.link is not None:
            if self.sent and self.stop_sent_at is None:  # e.g. an exception in the loop
                try:
                    self.send_stop()
                except Exception:
                    pass
            if self.cfg.mode == "rate":  # back to the firmware's default, angle mode
                try:
                    self._set_stab_mode(1)
                except Exception:
                    pass
            try:
                cf.supervisor.send_arming_request(False)
            except Exception:
                pass
            time.sleep(0.05)
            # The packet thread stops while log packets still arrive (it waits up to 1 s on
            # an idle link). cflib's close_link sends a zero legacy setpoint when its link is
            # still open; closing the driver first keeps the stop setpoint the last one.
            try:
                cf.incoming.stop()
                cf.incoming.join(timeout=1.0)
            except Exception:
                pass
            try:
                cf.link.close()
            except Exception:
                pass
            cf.link = None
        try:
            cf.close_link()
        except Exception:
            pass
        self.event("disconnected")

    def _flight(self, z0: np.ndarray) -> "FlightLog":
        c = self.cfg
        core = self._core
        traj = c.trajectory
        zd0 = np.asarray(traj.state(0.0))
        start = z0[:3].copy()
        yaw0 = float(z0[6])
        yaw_d0 = yaw0 + _wrap(float(zd0[6]) - yaw0)
        if c.mode == "rate":
            self._set_stab_mode(0)
        # arm, unlock the thrust (one zero setpoint), take off
        self.cf.supervisor.send_arming_request(True)
        time.sleep(0.05)
        # the supervisor port (its bitfield) exists from CRTP protocol 12 on
        if self.cf.platform.get_protocol_version() >= 12 and not self.cf.supervisor.is_armed:
            raise FlightError("arming refused (supervisor bitfield says not armed)")
        self.event("armed")
        for _ in range(3):
            self.cf.commander.send_setpoint(0.0, 0.0, 0.0, 0)
            time.sleep(0.01)
        periodic = bool(traj.periodic)
        T = float(traj.duration)
        plan: List[Tuple[str, Any, float]] = [
            ("takeoff", min_jerk(start, zd0[:3], c.takeoff_time, yaw0, yaw_d0), c.takeoff_time),
            ("hover_start", core.Trajectory.hover(zd0[:3], float(zd0[6])), c.hover_before),
        ]
        maneuver_time = c.laps * T if periodic else T
        monitor = HealthMonitor(c.stale_timeout, c.frozen_timeout, c.jump_distance)
        phase, ptraj, pdur = plan[0]
        ctrl = self._controller(ptraj, "tracking")
        t_phase = time.perf_counter()
        ctrl.reset(0.0)
        self.maneuver_start = math.nan
        self.maneuver_end = math.nan
        blind: Optional[Tuple[float, float]] = None  # (start, duration) of a blind descent
        landing_low_since: Optional[float] = None
        deadline = time.perf_counter()
        last_send = math.nan
        missed = 0
        handled = 0
        self.event("takeoff", start=np.round(start, 3).tolist())
        while True:
            now = time.perf_counter()
            period = now - last_send if math.isfinite(last_send) else math.nan
            m = self.source.latest()
            # --- events that end or change the flight --------------------------------
            if self._link_lost.is_set() or (now - self._last_packet > c.link_timeout):
                why = self._link_error or f"no packet from the vehicle for {now - self._last_packet:.2f} s"
                self._link_lost.set()
                # a lost link also silences the state: it explains an earlier stale state
                self._abort(f"link lost: {why}; the Crazyflie's setpoint watchdog levels it after "
                            f"0.5 s and stops its motors after 2 s", override=True)
                self._log_row(now, "stopped", m, None, None, period, None)
                break
            if self._wake.is_set():
                self._wake.clear()
            if len(self.interrupts) > handled:
                handled = len(self.interrupts)
                if c.on_interrupt == "stop" or handled > 1:
                    self.send_stop()
                    self._abort("interrupted (Ctrl-C): motors stopped")
                    self._log_row(now, "stopped", m, None, None, period, None)
                    break
                if phase not in ("landing", "blind_descent"):
                    self._abort("interrupted (Ctrl-C): landing (Ctrl-C again stops the motors)")
                    phase, ctrl, pdur, t_phase = self._begin_landing(m, now)
            health = monitor.check(now, m)
            if not health.ok and phase not in ("blind_descent",):
                reason = f"state source {health.problem}: {health.detail}"
                if c.on_state_loss == "stop":
                    self.send_stop()
                    self._abort(reason + "; motors stopped")
                    self._log_row(now, "stopped", m, None, None, period, None)
                    break
                self._abort(reason + "; blind descent")
                last_alt = max(0.0, -float(m.z[2])) if m is not None else 1.0
                blind = (now, math.sqrt(2.0 * max(last_alt, 0.05) / (0.08 * self.vehicle.gravity)) + 0.3)
                phase = "blind_descent"
            if m is not None and health.ok and phase not in ("landing", "blind_descent"):
                speed = float(np.linalg.norm(m.z[3:6]))
                vbat = self._telemetry.get("pm.vbat", math.inf)
                why = ""
                if not c.geofence.contains(m.z[:3]):
                    why = f"geofence: the vehicle at {np.round(m.z[:3], 3).tolist()} m NED left the box"
                elif speed > c.max_speed:
                    why = f"speed {speed:.2f} m/s above {c.max_speed:g} m/s"
                elif vbat < c.min_battery:
                    why = f"battery {vbat:.2f} V below {c.min_battery:g} V"
                if why:
                    self._abort(why + "; landing")
                    phase, ctrl, pdur, t_phase = self._begin_landing(m, now)
            # --- the command ---------------------------------------------------------
            out, cmd, sp = None, None, None
            if phase == "blind_descent":
                b0, bdur = blind  # type: ignore[misc]
                if now - b0 > bdur:
                    self.send_stop()
                    self._log_row(now, "stopped", m, None, None, period, None)
                    break
                cmd = core.AttitudeCommand(0.92 * self.vehicle.hover_thrust, 0.0, 0.0, 0.0)
            else:
                if m is None:
                    raise FlightError("no state")  # unreachable: health says stale first
                out = ctrl.step(now - t_phase, m.z)
                bad = int(out.status) & int(core.Status.invalid_input)
                cmd = out.command
                if bad or not all(math.isfinite(v) for v in (cmd.thrust, cmd.roll, cmd.pitch, cmd.yaw_rate)):
                    self._abort("the controller reported invalid input; motors stopped")
                    self.send_stop()
                    self._log_row(now, "stopped", m, out, None, period, None)
                    break
            try:
                sp = self._setpoint(cmd, m)
                self._send(sp)
            except ValueError as e:
                self._abort(f"command check: {e}; motors stopped")
                self.send_stop()
                self._log_row(now, "stopped", m, out, None, period, None)
                break
            last_send = now
            self._log_row(now, phase, m, out, sp, period, cmd)
            # --- phase transitions ----------------------------------------------------
            elapsed = now - t_phase
            if phase == "landing":
                alt = -float(m.z[2]) if m is not None else math.inf
                if elapsed > pdur and alt < 0.03:
                    landing_low_since = landing_low_since or now
                if (landing_low_since is not None and now - landing_low_since > 0.2) or elapsed > pdur + 1.5:
                    self.send_stop()
                    self.event("landed", altitude=round(alt, 3))
                    self._log_row(time.perf_counter(), "stopped", m, None, None, math.nan, None)
                    break
            elif phase != "blind_descent":
                done = False
                if phase == "maneuver":
                    if periodic:
                        done = elapsed >= maneuver_time
                    else:
                        if out.tau >= T - 1e-6 and not math.isfinite(self.maneuver_end):
                            self.maneuver_end = now
                            self.event("maneuver_end", tau=round(out.tau, 3))
                        done = (math.isfinite(self.maneuver_end) and now - self.maneuver_end >= c.settle) \
                            or elapsed > 2.0 * T + 5.0
                else:
                    done = elapsed >= pdur
                if done:
                    if phase == "hover_start":
                        phase = "maneuver"
                        ctrl = self._controller(traj, c.controller)
                        t_phase = now
                        ctrl.reset(0.0)
                        self.maneuver_start = now - self.t0
                        self.event("maneuver_start", controller=c.controller)
                    elif phase == "takeoff":
                        phase, ptraj, pdur = plan[1]
                        ctrl = self._controller(ptraj, "tracking")
                        t_phase = now
                        ctrl.reset(0.0)
                    elif phase == "maneuver" and periodic and c.settle > 0:
                        phase, pdur = "hover_end", c.settle
                        ctrl = self._controller(core.Trajectory.hover(out.z_ref[:3], float(out.z_ref[6])), "tracking")
                        t_phase = now
                        ctrl.reset(0.0)
                    else:
                        phase, ctrl, pdur, t_phase = self._begin_landing(m, now)
            # --- timing ----------------------------------------------------------------
            deadline += self.period
            if time.perf_counter() > deadline + self.period:
                missed += int((time.perf_counter() - deadline) / self.period)
                deadline += self.period * int((time.perf_counter() - deadline) / self.period)
            self._sleep_until(deadline)
        self.missed = missed
        return self._result()

    def _begin_landing(self, m: Optional[Measurement], now: float):
        p = m.z[:3] if m is not None else np.zeros(3)
        yaw = float(m.z[6]) if m is not None else 0.0
        alt = max(0.0, -float(p[2]))
        duration = max(0.5, self.cfg.landing_time * min(1.0, alt / 1.0) + 0.5)
        target = np.array([p[0], p[1], 0.05])  # 5 cm below the floor: it presses down
        ctrl = self._controller(min_jerk(p, target, duration, yaw, yaw), "tracking")
        ctrl.reset(0.0)
        self.event("landing", frm=np.round(p, 3).tolist(), duration=round(duration, 2))
        return "landing", ctrl, duration, now

    def _abort(self, reason: str, override: bool = False) -> None:
        if not self.aborted or override:
            self.aborted = True
            self.reason = reason
        self.event("abort", reason=reason)

    def _result(self) -> "FlightLog":
        cols = {}
        for k, v in self.rows.items():
            cols[k] = np.asarray(v)
        return FlightLog(cols, meta={
            "t0_perf_counter": self.t0, "uri": self.cfg.uri, "controller": self.cfg.controller, "mode": self.cfg.mode,
            "source": self.cfg.source, "rate": self.cfg.rate,
            "maneuver_start": self.maneuver_start, "maneuver_end": self.maneuver_end,
            "reason": self.reason or "completed", "aborted": self.aborted,
            "missed_deadlines": getattr(self, "missed", 0), "events": self.events,
            "setpoints_sent": self.sent,
            "stop_sent_at": (self.stop_sent_at - self.t0) if self.stop_sent_at else math.nan,
            "interrupts": [t - self.t0 for t in self.interrupts],
        })


# --- the log ------------------------------------------------------------------------------


class FlightLog:
    """The columns of ``manreg simulate``'s SimLog (one row per outer-loop period) plus
    phase, period (s, since the previous command), state_age (s) and thrust_counts; and
    meta data (why it ended, events, timing)."""

    def __init__(self, columns: Dict[str, np.ndarray], meta: Dict[str, Any]):
        self.columns = columns
        self.meta = meta

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    def timing(self) -> Dict[str, float]:
        """Period statistics of the outer loop: p50, p99 and the p99 of |period - T| (ms)."""
        per = np.asarray(self.columns.get("period", []), float)
        per = per[np.isfinite(per)]
        T = 1.0 / float(self.meta["rate"])
        if per.size == 0:
            return {"period_p50_ms": math.nan, "period_p99_ms": math.nan,
                    "period_error_p99_ms": math.nan, "missed_deadlines": self.meta.get("missed_deadlines", 0)}
        return {"period_p50_ms": float(np.percentile(per, 50) * 1e3),
                "period_p99_ms": float(np.percentile(per, 99) * 1e3),
                "period_error_p99_ms": float(np.percentile(np.abs(per - T), 99) * 1e3),
                "missed_deadlines": int(self.meta.get("missed_deadlines", 0))}

    def save(self, path: str) -> None:
        data = dict(self.columns)
        data["crashed"] = np.array(False)
        data["crash_time"] = np.array(math.nan)
        data["crash_reason"] = np.array("")
        meta = dict(self.meta)
        meta.update(self.timing())
        data["meta"] = np.array(json.dumps(meta, default=float))
        np.savez(path, **data)


def fly(config: FlightConfig) -> FlightLog:
    """Fly once (see GroundStation)."""
    return GroundStation(config).fly()
