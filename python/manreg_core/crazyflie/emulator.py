"""A Crazyflie on loopback: a CRTP server over UDP that an unmodified cflib connects to
(``udp://127.0.0.1:19850``), with manreg's rigid body, onboard attitude loop and mixer
flying the vehicle in real time behind it.

Wire: one CRTP packet per UDP datagram, header byte then payload (cflib crtp/udpdriver.py).
What is served (CRTP protocol version 12, as crazyflie-firmware crtp.h):

| port | what | as the firmware / cflib does it |
| --- | --- | --- |
| 15 link | source channel answers "Bitcraze Crazyflie"; echo; null packets | link service |
| 13 platform | protocol version, firmware version, legacy arming request | platformservice.c |
| 9 supervisor | state bitfield, arm / disarm, emergency stop | supervisor port (cflib supervisor.py) |
| 5 log | TOC v2 (info with CRC, items), create / append / start / stop / delete / reset blocks, data | log.c |
| 2 param | TOC v2, read, write | param.c |
| 4 mem | no memories | mem.c |
| 3 commander | legacy roll/pitch/yaw-rate/thrust, attitude or rate mode (flightmode.stabMode*) | crtp_commander_rpyt.c |
| 7 generic commander | the stop setpoint (others are refused and counted) | crtp_commander_generic.c |
| 6 localization | external position and external pose | crtp_localization_service.c |

Supervisor (crazyflie-firmware supervisor.c): motors only when armed; the setpoint
watchdog levels the vehicle after COMMANDER_WDT_TIMEOUT_STABILIZE = 500 ms without a
setpoint (roll = pitch = 0, yaw rate 0, thrust kept) and stops the motors after
COMMANDER_WDT_TIMEOUT_SHUTDOWN = 2000 ms (then the vehicle is locked until restarted).
The estimator is the true state (stateEstimate.* = the physics, optionally noisy), its
variances (kalman.varP*) settle within a second of a start or a kalman.resetEstimation.
A battery: pm.vbat sags with the thrust and drains while the motors run.
"""

from __future__ import annotations

import errno
import json
import math
import os
import signal
import socket
import struct
import sys
import threading
import time
import zlib
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import convert

PROTOCOL_VERSION = 12
FIRMWARE_NAME = b"manreg-emulator"
# crazyflie-firmware supervisor.c
COMMANDER_WDT_TIMEOUT_STABILIZE = 0.5  # s
COMMANDER_WDT_TIMEOUT_SHUTDOWN = 2.0  # s

PORT_CONSOLE, PORT_PARAM, PORT_COMMANDER, PORT_MEM, PORT_LOG = 0, 2, 3, 4, 5
PORT_LOCALIZATION, PORT_GENERIC, PORT_SUPERVISOR, PORT_PLATFORM, PORT_LINK = 6, 7, 9, 13, 15

# log.c / cflib log.py type codes -> struct format
LOG_TYPES = {1: "B", 2: "H", 3: "I", 4: "b", 5: "h", 6: "i", 7: "f", 8: "e"}
# param.c / cflib param.py type codes -> struct format
PARAM_TYPES = {0x08: "B", 0x09: "H", 0x0A: "I", 0x00: "b", 0x01: "h", 0x02: "i", 0x06: "f"}
PARAM_RO = 0x40

LOG_FLOAT, LOG_UINT8, LOG_UINT16, LOG_INT8 = 7, 1, 2, 4
P_UINT8, P_FLOAT = 0x08, 0x06

LOG_VARIABLES: Tuple[Tuple[str, str, int], ...] = tuple(
    [("stateEstimate", n, LOG_FLOAT) for n in convert.ESTIMATE_VARIABLES]
    + [("stabilizer", n, LOG_FLOAT) for n in ("roll", "pitch", "yaw", "thrust")]
    + [("pm", "vbat", LOG_FLOAT), ("pm", "state", LOG_INT8), ("pm", "batteryLevel", LOG_UINT8)]
    + [("kalman", n, LOG_FLOAT) for n in ("varPX", "varPY", "varPZ")]
    + [("supervisor", "info", LOG_UINT16)]
    + [("motor", n, LOG_UINT16) for n in ("m1", "m2", "m3", "m4")]
    + [("locSrv", n, LOG_FLOAT) for n in ("x", "y", "z")]
)

# (group, name, type, default, read-only)
PARAMETERS: Tuple[Tuple[str, str, int, float, bool], ...] = (
    ("flightmode", "althold", P_UINT8, 0, False),
    ("flightmode", "poshold", P_UINT8, 0, False),
    ("flightmode", "posSet", P_UINT8, 0, False),
    ("flightmode", "yawMode", P_UINT8, 2, False),
    ("flightmode", "stabModeRoll", P_UINT8, 1, False),
    ("flightmode", "stabModePitch", P_UINT8, 1, False),
    ("flightmode", "stabModeYaw", P_UINT8, 0, False),
    ("stabilizer", "estimator", P_UINT8, 2, False),
    ("stabilizer", "controller", P_UINT8, 1, False),
    ("commander", "enHighLevel", P_UINT8, 0, False),
    ("kalman", "resetEstimation", P_UINT8, 0, False),
    ("locSrv", "extPosStdDev", P_FLOAT, 0.01, False),
    ("locSrv", "extQuatStdDev", P_FLOAT, 0.05, False),
    ("supervisor", "tmblChckEn", P_UINT8, 1, False),
    ("pm", "lowVoltage", P_FLOAT, 3.2, True),
)

# supervisor bitfield (cflib supervisor.py)
BIT_CAN_BE_ARMED, BIT_IS_ARMED, BIT_CAN_FLY, BIT_IS_FLYING = 0, 1, 3, 4
BIT_IS_TUMBLED, BIT_IS_LOCKED, BIT_IS_CRASHED = 5, 6, 7


def _toc_crc(entries: Sequence[Tuple[str, str, int]]) -> int:
    text = ";".join(f"{g}.{n}:{t}" for g, n, t in entries).encode()
    return zlib.crc32(text) & 0xFFFFFFFF


def _header(port: int, channel: int) -> int:
    return ((port & 0x0F) << 4) | (3 << 2) | (channel & 0x03)


@dataclass
class Faults:
    """Faults injected after the first arming (s; inf = never)."""

    drop_link_after: float = math.inf    # stop answering and stop listening: a lost radio
    freeze_estimate_after: float = math.inf  # stateEstimate.* keeps its last value
    stop_log_after: float = math.inf     # no more log packets (the link still works)
    jump_estimate_after: float = math.inf  # stateEstimate.x/y/z offset by jump_offset
    jump_offset: Tuple[float, float, float] = (0.5, 0.0, 0.0)  # m, NED
    push_force: Tuple[float, float, float] = (0.0, 0.0, 0.0)  # N, NED
    push_after: float = math.inf
    push_duration: float = 0.0


@dataclass
class EmulatorConfig:
    host: str = "127.0.0.1"
    port: int = 19850
    start: Tuple[float, float, float] = (0.0, 0.0, 0.0)  # m NED, on the floor (altitude 0)
    start_yaw: float = 0.0  # rad
    physics_rate: float = 1000.0  # Hz
    attitude_rate: float = 500.0  # Hz
    battery_voltage: float = 4.1  # V at rest, full
    battery_drain: float = 0.001  # V per second of motors running
    battery_sag: float = 0.35  # V at full thrust
    # m, std added to the logged position: a live estimator never repeats a value exactly
    # (the ground station's frozen-measurement check relies on it)
    estimate_noise: float = 0.0005
    settle_time: float = 0.15  # s, time constant of the estimator variances (below 1e-3 after 1 s)
    truth_rate: float = 100.0  # Hz of the recorded true state
    faults: Faults = field(default_factory=Faults)
    vehicle: Any = None  # manreg_core.VehicleParams (default: the Crazyflie 2.x)
    attitude_gains: Any = None  # manreg_core.AttitudeGains
    thrust_map: convert.ThrustMap = convert.DEFAULT_THRUST_MAP


class Emulator:
    """The emulated Crazyflie. ``start()`` binds the socket and runs two threads (packets,
    physics); ``stop()`` ends them. ``events`` lists what happened, with emulator times."""

    def __init__(self, config: Optional[EmulatorConfig] = None):
        from .. import _core

        self.config = cfg = config or EmulatorConfig()
        if not (cfg.physics_rate > 0 and cfg.attitude_rate > 0
                and abs(cfg.physics_rate / cfg.attitude_rate - round(cfg.physics_rate / cfg.attitude_rate)) < 1e-9):
            raise ValueError("physics_rate must be a positive multiple of attitude_rate")
        self._core = _core
        self.vehicle = cfg.vehicle or _core.VehicleParams()
        gains = cfg.attitude_gains or _core.AttitudeGains()
        self.gains = gains
        self.body = _core.RigidBody(self.vehicle)
        self.attitude = _core.AttitudeController(self.vehicle, gains, cfg.attitude_rate)
        self.mixer = _core.Mixer(self.vehicle)
        self.dt = 1.0 / cfg.physics_rate
        self.attitude_every = int(round(cfg.physics_rate / cfg.attitude_rate))
        self.lock = threading.RLock()
        self.events: List[Dict[str, Any]] = []
        self.counters: Dict[str, int] = {}
        self.log_toc = list(LOG_VARIABLES)
        self.log_crc = _toc_crc(self.log_toc)
        self.param_toc = [(g, n, t) for g, n, t, _, _ in PARAMETERS]
        self.param_crc = _toc_crc(self.param_toc)
        self.params: Dict[str, float] = {f"{g}.{n}": d for g, n, _, d, _ in PARAMETERS}
        self.decoder = convert.LegacyDecoder()
        self.blocks: Dict[int, Dict[str, Any]] = {}
        self.sock: Optional[socket.socket] = None
        self.client: Optional[Tuple[str, int]] = None
        self._threads: List[threading.Thread] = []
        self._running = threading.Event()
        self.truth: Dict[str, List[Any]] = {k: [] for k in ("t", "p", "v", "rpy", "thrust",
                                                              "motors_on")}
        self._reset_vehicle()

    # --- state -------------------------------------------------------------------------

    def _reset_vehicle(self) -> None:
        cfg = self.config
        R = np.array(self._core.rotation_from_rpy(0.0, 0.0, cfg.start_yaw))
        self.body.set_state(self._core.RigidBodyState(np.array(cfg.start, float), np.zeros(3),
                                                      R, np.zeros(3)))
        self.step_count = 0
        self.t_wall0 = time.perf_counter()
        self.armed = False
        self.locked = False
        self.on_ground = True
        self.crashed = False
        self.flying_time = 0.0
        self.armed_at: Optional[float] = None
        self.link_dropped = False
        self.setpoint: Optional[convert.FirmwareSetpoint] = None
        self.setpoint_time = -math.inf
        self.stopped = True  # a stop setpoint (or none yet): motors off
        self.wdt_state = "ok"
        self.thrust_n = 0.0
        self.torque = np.zeros(3)
        self.forces = np.zeros(4)
        self._rate_integral = np.zeros(3)
        self.variance_t0 = 0.0
        self.ext_pose: Optional[Tuple[float, np.ndarray]] = None
        self.last_legacy_time = -math.inf
        self.last_stop_time = -math.inf
        # arrival order of the packets (several can arrive within one physics step)
        self.packet_seq = 0
        self.last_legacy_seq = -1
        self.last_stop_seq = -1
        self.frozen_estimate: Optional[Dict[str, float]] = None
        self.rng = np.random.default_rng(0)
        self._update_measurement()

    @property
    def time(self) -> float:
        return self.step_count * self.dt

    def event(self, name: str, **info: Any) -> None:
        with self.lock:
            self.events.append({"t": round(self.time, 4), "event": name, **info})

    def _count(self, name: str) -> None:
        self.counters[name] = self.counters.get(name, 0) + 1

    def _update_measurement(self) -> None:
        s = self.body.state()
        self.p = np.array(s.p)
        self.v = np.array(s.v)
        self.R = np.array(s.R)
        self.omega = np.array(s.omega)
        self.rpy = np.array(self._core.rpy_from_rotation(self.R))

    # --- networking --------------------------------------------------------------------

    def start(self) -> "Emulator":
        cfg = self.config
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((cfg.host, cfg.port))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self._running.set()
        self.t_wall0 = time.perf_counter()
        for target, name in ((self._receive_loop, "emulator-crtp"),
                             (self._physics_loop, "emulator-physics")):
            th = threading.Thread(target=target, name=name, daemon=True)
            th.start()
            self._threads.append(th)
        self.event("listening", port=self.port)
        return self

    def stop(self) -> None:
        self._running.clear()
        for th in self._threads:
            th.join(timeout=2.0)
        self._threads = []
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def _send(self, port: int, channel: int, payload: bytes) -> None:
        if self.sock is None or self.client is None or self.link_dropped:
            return
        try:
            self.sock.sendto(bytes([_header(port, channel)]) + bytes(payload), self.client)
        except OSError:
            pass

    def _receive_loop(self) -> None:
        while self._running.is_set():
            try:
                data, addr = self.sock.recvfrom(64)
            except socket.timeout:
                continue
            except OSError:
                if not self._running.is_set():
                    return
                continue
            if self.link_dropped or not data:
                continue
            if self.client != addr:
                self.client = addr
                self.event("client", address=f"{addr[0]}:{addr[1]}")
            try:
                with self.lock:
                    self._handle(data[0], bytes(data[1:]))
            except Exception as e:  # a malformed packet never stops the vehicle's loop
                self._count("malformed")
                self.event("malformed_packet", header=data[0], error=str(e))

    # --- packets -----------------------------------------------------------------------

    def _handle(self, header: int, payload: bytes) -> None:
        self.packet_seq += 1
        port, channel = (header >> 4) & 0x0F, header & 0x03
        if header == 0xFF or (port == PORT_LINK and channel == 3):
            self._send(PORT_LINK, 3, b"")
        elif port == PORT_LINK:
            if channel == 0:  # echo (cflib's latency ping)
                self._send(PORT_LINK, 0, payload)
            elif channel == 1:  # source: the magic string that says "protocol versioning"
                self._send(PORT_LINK, 1, b"Bitcraze Crazyflie")
        elif port == PORT_PLATFORM:
            self._platform(channel, payload)
        elif port == PORT_SUPERVISOR:
            self._supervisor(channel, payload)
        elif port == PORT_LOG:
            self._log(channel, payload)
        elif port == PORT_PARAM:
            self._param(channel, payload)
        elif port == PORT_MEM:
            if channel == 0 and payload[:1] == b"\x01":  # CMD_INFO_NBR: no memories
                self._send(PORT_MEM, 0, b"\x01\x00")
        elif port == PORT_COMMANDER and channel == 0:
            self._legacy_setpoint(payload)
        elif port == PORT_GENERIC:
            self._generic(channel, payload)
        elif port == PORT_LOCALIZATION:
            self._localization(channel, payload)
        else:
            self._count(f"unhandled_port_{port}")

    def _platform(self, channel: int, payload: bytes) -> None:
        if channel == 1 and payload:
            if payload[0] == 0:
                self._send(PORT_PLATFORM, 1, bytes([0, PROTOCOL_VERSION]))
            elif payload[0] == 1:
                self._send(PORT_PLATFORM, 1, b"\x01" + FIRMWARE_NAME)
        elif channel == 0 and len(payload) >= 2 and payload[0] == 1:
            self._arm(bool(payload[1]))

    def _bitfield(self) -> int:
        bits = 0
        if not self.locked and not self.crashed:
            bits |= 1 << BIT_CAN_BE_ARMED
        if self.armed:
            bits |= 1 << BIT_IS_ARMED
            if not self.locked:
                bits |= 1 << BIT_CAN_FLY
        if not self.on_ground:
            bits |= 1 << BIT_IS_FLYING
        if self.locked:
            bits |= 1 << BIT_IS_LOCKED
        if self.crashed:
            bits |= 1 << BIT_IS_CRASHED
        return bits

    def _arm(self, arm: bool) -> bool:
        if arm and (self.locked or self.crashed):
            self.event("arm_refused", locked=self.locked, crashed=self.crashed)
            return False
        if arm != self.armed:
            self.armed = arm
            self.event("armed" if arm else "disarmed")
            if arm and self.armed_at is None:
                self.armed_at = self.time
        return True

    def _supervisor(self, channel: int, payload: bytes) -> None:
        if not payload:
            return
        cmd = payload[0]
        if channel == 0 and cmd == 0x0C:
            self._send(PORT_SUPERVISOR, 0, bytes([0x8C]) + struct.pack("<H", self._bitfield()))
        elif channel == 1 and cmd == 0x01 and len(payload) >= 2:
            ok = self._arm(bool(payload[1]))
            self._send(PORT_SUPERVISOR, 1, bytes([0x81, int(ok), int(self.armed)]))
        elif channel == 1 and cmd in (0x03, 0x04):
            self._emergency_stop("emergency stop request")
        elif channel == 1 and cmd == 0x02:
            self._send(PORT_SUPERVISOR, 1, bytes([0x82, 0, 0]))

    def _emergency_stop(self, why: str) -> None:
        self.locked = True
        self.armed = False
        self.event("emergency_stop", reason=why)

    # log: TOC and blocks (log.c)
    def _toc(self, port: int, payload: bytes, entries, crc: int, type_byte) -> None:
        cmd = payload[0]
        if cmd == 3:  # info v2
            extra = bytes([16, 128]) if port == PORT_LOG else b""
            self._send(port, 0, struct.pack("<BHI", 3, len(entries), crc) + extra)
        elif cmd == 2 and len(payload) >= 3:  # item v2
            ident = payload[1] | (payload[2] << 8)
            if ident < len(entries):
                g, n, t = entries[ident]
                self._send(port, 0, struct.pack("<BH", 2, ident) + bytes([type_byte(ident, t)])
                           + g.encode() + b"\0" + n.encode() + b"\0")
        elif cmd == 1:  # info v1 (protocol < 4)
            self._send(port, 0, struct.pack("<BBI", 1, len(entries), crc))
        elif cmd == 0 and len(payload) >= 2:
            ident = payload[1]
            if ident < len(entries):
                g, n, t = entries[ident]
                self._send(port, 0, bytes([0, ident, type_byte(ident, t)]) + g.encode() + b"\0"
                           + n.encode() + b"\0")

    def _log(self, channel: int, payload: bytes) -> None:
        if not payload:
            return
        if channel == 0:
            self._toc(PORT_LOG, payload, self.log_toc, self.log_crc, lambda i, t: t)
            return
        if channel != 1:
            return
        cmd = payload[0]
        bid = payload[1] if len(payload) > 1 else 0
        if cmd == 5:  # reset
            self.blocks.clear()
            self._send(PORT_LOG, 1, bytes([5, 0, 0]))
        elif cmd in (6, 7, 0, 1):  # create / append (v2: 6, 7; v1: 0, 1)
            v2 = cmd in (6, 7)
            create = cmd in (6, 0)
            if create and bid in self.blocks:
                self._send(PORT_LOG, 1, bytes([cmd, bid, errno.EEXIST]))
                return
            if not create and bid not in self.blocks:
                self._send(PORT_LOG, 1, bytes([cmd, bid, errno.ENOENT]))
                return
            ops = [] if create else list(self.blocks[bid]["ops"])
            i, step = 2, 3 if v2 else 2
            while i + step <= len(payload):
                type_byte = payload[i]
                ident = (payload[i + 1] | (payload[i + 2] << 8)) if v2 else payload[i + 1]
                fetch = type_byte & 0x0F
                if ident >= len(self.log_toc) or fetch not in LOG_TYPES:
                    self._send(PORT_LOG, 1, bytes([cmd, bid, errno.ENOENT]))
                    return
                ops.append((ident, fetch))
                i += step
            size = sum(struct.calcsize("<" + LOG_TYPES[f]) for _, f in ops)
            if size > 26:
                self._send(PORT_LOG, 1, bytes([cmd, bid, errno.E2BIG]))
                return
            block = self.blocks.get(bid, {"period": 0.1, "next": 0.0, "running": False})
            block["ops"] = ops
            block["format"] = "<" + "".join(LOG_TYPES[f] for _, f in ops)
            self.blocks[bid] = block
            self._send(PORT_LOG, 1, bytes([cmd, bid, 0]))
        elif cmd == 3 and len(payload) >= 3:  # start, period in 10 ms
            if bid not in self.blocks:
                self._send(PORT_LOG, 1, bytes([3, bid, errno.ENOENT]))
                return
            b = self.blocks[bid]
            b["period"] = max(payload[2], 1) * 0.01
            b["next"] = self.time
            b["running"] = True
            self._send(PORT_LOG, 1, bytes([3, bid, 0]))
        elif cmd == 4:  # stop
            if bid in self.blocks:
                self.blocks[bid]["running"] = False
            self._send(PORT_LOG, 1, bytes([4, bid, 0 if bid in self.blocks else errno.ENOENT]))
        elif cmd == 2:  # delete
            known = self.blocks.pop(bid, None) is not None
            self._send(PORT_LOG, 1, bytes([2, bid, 0 if known else errno.ENOENT]))

    def _param_type(self, ident: int, t: int) -> int:
        return t | (PARAM_RO if PARAMETERS[ident][4] else 0)

    def _param(self, channel: int, payload: bytes) -> None:
        if channel == 0:
            if payload:
                self._toc(PORT_PARAM, payload, self.param_toc, self.param_crc, self._param_type)
            return
        if len(payload) < 2:
            return
        ident = payload[0] | (payload[1] << 8)
        if ident >= len(PARAMETERS):
            if channel == 1:
                self._send(PORT_PARAM, 1, payload[:2] + bytes([errno.ENOENT]))
            return
        g, n, t, _, ro = PARAMETERS[ident]
        name = f"{g}.{n}"
        fmt = "<" + PARAM_TYPES[t]
        if channel == 1:  # read
            self._send(PORT_PARAM, 1, payload[:2] + b"\0" + struct.pack(fmt, self._param_value(name, t)))
        elif channel == 2:  # write: echo the value now held
            if not ro:
                value = struct.unpack(fmt, payload[2:2 + struct.calcsize(fmt)])[0]
                self._set_param(name, value)
            self._send(PORT_PARAM, 2, payload[:2] + struct.pack(fmt, self._param_value(name, t)))

    def _param_value(self, name: str, t: int):
        v = self.params[name]
        return float(v) if t == P_FLOAT else int(v)

    def _set_param(self, name: str, value: float) -> None:
        self.params[name] = value
        self.event("param", param=name, value=value)
        if name == "kalman.resetEstimation" and value:
            self.variance_t0 = self.time
            self.params[name] = 0
        if name in ("flightmode.althold", "flightmode.poshold", "flightmode.posSet") and value:
            self.event("unsupported_mode", param=name)

    def _legacy_setpoint(self, payload: bytes) -> None:
        rate_roll = int(self.params["flightmode.stabModeRoll"]) == 0
        rate_pitch = int(self.params["flightmode.stabModePitch"]) == 0
        sp = self.decoder.decode(payload, rate_roll, rate_pitch)
        if not all(math.isfinite(v) for v in (sp.roll, sp.pitch, sp.yaw_rate_enu)):
            self._count("nonfinite_setpoint")
            self.event("nonfinite_setpoint")
            return
        self._count("legacy_setpoint")
        self.last_legacy_time = self.time
        self.last_legacy_seq = self.packet_seq
        first = self.setpoint is None or self.stopped
        self.setpoint = sp
        self.setpoint_time = self.time
        self.stopped = False
        if self.wdt_state != "ok":
            self.event("watchdog_cleared")
            self.wdt_state = "ok" if not self.locked else self.wdt_state
        if first:
            self.event("setpoint_stream", thrust_locked=self.decoder.thrust_locked)

    def _generic(self, channel: int, payload: bytes) -> None:
        if channel == 0 and payload[:1] == b"\x00":
            self._count("stop_setpoint")
            self.last_stop_time = self.time
            self.last_stop_seq = self.packet_seq
            self.setpoint = None
            self.setpoint_time = self.time
            if not self.stopped:
                self.event("stop_setpoint")
            self.stopped = True
        elif channel == 0:
            self._count("unsupported_generic")
        elif channel == 1:
            self._count("meta_command")

    def _localization(self, channel: int, payload: bytes) -> None:
        if channel == 0 and len(payload) >= 12:
            pos = np.array(struct.unpack("<fff", payload[:12]))
            self.ext_pose = (self.time, pos)
            self._count("extpos")
        elif channel == 1 and payload:
            if payload[0] == 8 and len(payload) >= 29:
                vals = struct.unpack("<7f", payload[1:29])
                self.ext_pose = (self.time, np.array(vals[:3]))
                self._count("extpose")
            elif payload[0] in (3, 4):
                self._emergency_stop("emergency stop (localization port)")

    # --- physics -----------------------------------------------------------------------

    def _since_armed(self) -> float:
        return -math.inf if self.armed_at is None else self.time - self.armed_at

    def _command(self):
        """(thrust N, mode, a, b, psi') the onboard loop flies now, after the supervisor."""
        if not self.armed or self.locked or self.stopped or self.setpoint is None:
            return None
        age = self.time - self.setpoint_time
        if age > COMMANDER_WDT_TIMEOUT_SHUTDOWN:
            if self.wdt_state != "shutdown":
                self.wdt_state = "shutdown"
                self.locked = True
                self.event("watchdog_shutdown", age=round(age, 3))
            return None
        thrust, a, b, yaw_rate = convert.firmware_to_ned(self.setpoint, self.config.thrust_map)
        rate = (self.setpoint.rate_mode_roll, self.setpoint.rate_mode_pitch)
        if age > COMMANDER_WDT_TIMEOUT_STABILIZE:
            if self.wdt_state != "level":
                self.wdt_state = "level"
                self.event("watchdog_level", age=round(age, 3))
            return thrust, (False, False), 0.0, 0.0, 0.0
        return thrust, rate, a, b, yaw_rate

    def _attitude_step(self, cmd) -> Tuple[float, np.ndarray, np.ndarray]:
        thrust, (rate_roll, rate_pitch), a, b, yaw_rate = cmd
        core = self._core
        if not (rate_roll or rate_pitch):
            out = self.attitude.step(self.rpy, self.omega,
                                     core.AttitudeCommand(thrust, a, b, yaw_rate))
            torque = np.array(out.torque)
        else:
            # Rate mode: the rate PI of the onboard loop on the commanded body rates, the
            # angle loop skipped (an axis in angle mode keeps its angle loop's rate).
            g = self.gains
            out = self.attitude.step(self.rpy, self.omega,
                                     core.AttitudeCommand(thrust, 0.0 if rate_roll else a,
                                                          0.0 if rate_pitch else b, yaw_rate))
            sp = np.array(out.rate_setpoint)
            if rate_roll:
                sp[0] = a
            if rate_pitch:
                sp[1] = b
            err = sp - self.omega
            T = 1.0 / self.config.attitude_rate
            lim = np.array(g.rate_integral_limit)
            self._rate_integral = np.clip(self._rate_integral + err * T, -lim, lim)
            alpha = np.array(g.rate_kp) * err + np.array(g.rate_ki) * self._rate_integral
            inertia = np.array(self.vehicle.inertia)
            torque = inertia * alpha + np.cross(self.omega, inertia * self.omega)
        mix = self.mixer.mix(thrust, torque)
        return float(mix.wrench[0]), np.array(mix.wrench[1:4]), np.array(mix.forces)

    def step(self) -> None:
        """One physics step (the attitude loop every attitude_every steps)."""
        f = self.config.faults
        since = self._since_armed()
        if since >= f.drop_link_after and not self.link_dropped:
            self.link_dropped = True
            self.event("link_dropped")
        if self.step_count % self.attitude_every == 0:
            cmd = self._command()
            if cmd is None or cmd[0] <= 0.0:
                self.thrust_n, self.torque, self.forces = 0.0, np.zeros(3), np.zeros(4)
                self.attitude.reset()
                self._rate_integral = np.zeros(3)
            else:
                self.thrust_n, self.torque, self.forces = self._attitude_step(cmd)
        force = np.zeros(3)
        if f.push_after <= since < f.push_after + f.push_duration:
            force = np.array(f.push_force, float)
        weight = self.vehicle.mass * self.vehicle.gravity
        if self.on_ground and self.thrust_n <= weight and force[2] >= -1e-12:
            pass  # resting on the floor
        else:
            self.body.step(self.dt, self.thrust_n, self.torque, force)
            self._update_measurement()
            if self.on_ground:
                self.on_ground = False
                self.event("takeoff")
            if self.p[2] >= 0.0:  # at or below the floor: touch down
                speed = float(np.linalg.norm(self.v))
                tilt = math.degrees(math.acos(max(-1.0, min(1.0, self.R[2, 2]))))
                self._touch_down(speed, tilt)
        if self.thrust_n > 0.0:
            self.flying_time += self.dt
        self.step_count += 1

    def _touch_down(self, speed: float, tilt: float) -> None:
        core = self._core
        yaw = self.rpy[2]
        p = np.array([self.p[0], self.p[1], 0.0])
        self.body.set_state(core.RigidBodyState(p, np.zeros(3),
                                                np.array(core.rotation_from_rpy(0.0, 0.0, yaw)),
                                                np.zeros(3)))
        self._update_measurement()
        self.on_ground = True
        crash = speed > 1.5 or tilt > 60.0
        if crash:
            self.crashed = True
            self.locked = True
            self.armed = False
        self.event("crash" if crash else "touchdown", speed=round(speed, 3), tilt=round(tilt, 1))

    # --- the logged variables ------------------------------------------------------------

    def _estimate(self) -> Dict[str, float]:
        p = self.p
        if self._since_armed() >= self.config.faults.jump_estimate_after:
            p = p + np.asarray(self.config.faults.jump_offset, float)
            if not getattr(self, "_jumped", False):
                self._jumped = True
                self.event("estimate_jump")
        e = convert.estimate_from_ned(p, self.v, self.rpy)
        if self.config.estimate_noise > 0.0:
            for k, n in zip(("x", "y", "z"), self.rng.normal(0.0, self.config.estimate_noise, 3)):
                e[k] += n
        if self._since_armed() >= self.config.faults.freeze_estimate_after:
            if self.frozen_estimate is None:
                self.frozen_estimate = e
                self.event("estimate_frozen")
            return self.frozen_estimate
        return e

    def battery_voltage(self) -> float:
        c = self.config
        frac = self.thrust_n / self.vehicle.thrust_max
        return c.battery_voltage - c.battery_drain * self.flying_time - c.battery_sag * frac

    def variables(self) -> Dict[int, float]:
        est = self._estimate()
        var = 1.0 * math.exp(-(self.time - self.variance_t0) / self.config.settle_time) + 1e-5
        vbat = self.battery_voltage()
        legacy_thrust = float(self.setpoint.thrust) if (self.setpoint and self.thrust_n > 0) else 0.0
        values = {f"stateEstimate.{k}": v for k, v in est.items()}
        values.update({
            "stabilizer.roll": est["roll"], "stabilizer.pitch": est["pitch"],
            "stabilizer.yaw": est["yaw"], "stabilizer.thrust": legacy_thrust,
            "pm.vbat": vbat, "pm.state": 3 if vbat < self.params["pm.lowVoltage"] else 0,
            "pm.batteryLevel": max(0.0, min(100.0, (vbat - 3.0) / 1.1 * 100.0)),
            "kalman.varPX": var, "kalman.varPY": var, "kalman.varPZ": var,
            "supervisor.info": self._bitfield(),
        })
        for i in range(4):
            values[f"motor.m{i + 1}"] = 0.0 if self.thrust_n <= 0 else \
                self.config.thrust_map.counts(self.forces[i] * self.config.thrust_map.motors)
        ext = self.ext_pose[1] if self.ext_pose is not None else np.zeros(3)
        values.update({"locSrv.x": ext[0], "locSrv.y": ext[1], "locSrv.z": ext[2]})
        return {i: values[f"{g}.{n}"] for i, (g, n, _) in enumerate(self.log_toc)}

    def _send_logs(self) -> None:
        if self._since_armed() >= self.config.faults.stop_log_after:
            if not getattr(self, "_log_stopped", False):
                self._log_stopped = True
                self.event("log_stopped")
            return
        due = [(bid, b) for bid, b in self.blocks.items() if b["running"] and b["next"] <= self.time]
        if not due:
            return
        values = self.variables()
        ts = int(self.time * 1000.0) & 0xFFFFFF
        for bid, b in due:
            vals = []
            for ident, fetch in b["ops"]:
                v = values[ident]
                if LOG_TYPES[fetch] in "fe":
                    vals.append(float(v))
                else:
                    lo, hi = {"B": (0, 255), "H": (0, 65535), "I": (0, 2**32 - 1),
                              "b": (-128, 127), "h": (-32768, 32767),
                              "i": (-2**31, 2**31 - 1)}[LOG_TYPES[fetch]]
                    vals.append(int(min(max(round(v), lo), hi)))
            self._send(PORT_LOG, 2, bytes([bid]) + ts.to_bytes(3, "little")
                       + struct.pack(b["format"], *vals))
            b["next"] += b["period"]
            if b["next"] <= self.time:
                b["next"] = self.time + b["period"]

    def _record_truth(self) -> None:
        tr = self.truth
        tr["t"].append(self.time)
        tr["p"].append(self.p.copy())
        tr["v"].append(self.v.copy())
        tr["rpy"].append(self.rpy.copy())
        tr["thrust"].append(self.thrust_n)
        tr["motors_on"].append(self.thrust_n > 0.0)

    def _physics_loop(self) -> None:
        truth_every = max(1, int(round(self.config.physics_rate / self.config.truth_rate)))
        while self._running.is_set():
            due = int((time.perf_counter() - self.t_wall0) * self.config.physics_rate)
            n = 0
            with self.lock:
                while self.step_count < due and n < 100:
                    self.step()
                    if self.step_count % truth_every == 0:
                        self._record_truth()
                    n += 1
                if self.step_count < due - 100:  # far behind (a stalled machine): skip ahead
                    self._count("physics_skipped")
                    self.t_wall0 = time.perf_counter() - self.step_count / self.config.physics_rate
                self._send_logs()
            time.sleep(0.002)

    # --- results -----------------------------------------------------------------------

    def truth_log(self) -> Dict[str, np.ndarray]:
        with self.lock:
            return {k: np.array(v) for k, v in self.truth.items()}

    def save(self, truth_path: Optional[str] = None, events_path: Optional[str] = None) -> None:
        if truth_path:
            np.savez(truth_path, **self.truth_log())
        if events_path:
            with self.lock:
                data = {"events": list(self.events), "counters": dict(self.counters)}
            tmp = events_path + ".tmp"
            with open(tmp, "w", encoding="utf-8") as fh:
                json.dump(data, fh, indent=1)
            os.replace(tmp, events_path)


def _triple(text: str) -> Tuple[float, float, float]:
    parts = [float(x) for x in text.split(",")]
    if len(parts) != 3:
        raise ValueError(f"expected X,Y,Z, got {text!r}")
    return (parts[0], parts[1], parts[2])


def add_arguments(p) -> None:
    """`manreg emulate` options."""
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default loopback)")
    p.add_argument("--port", type=int, default=19850, help="UDP port (cflib's: 19850-19859)")
    p.add_argument("--start", type=_triple, default=(0.0, 0.0, 0.0), metavar="X,Y,Z",
                   help="m NED where the vehicle stands (altitude 0 is the floor)")
    p.add_argument("--battery", type=float, default=4.1, metavar="V", help="battery voltage")
    p.add_argument("--battery-drain", type=float, default=0.001, metavar="V/S",
                   help="voltage lost per second of motors running")
    p.add_argument("--estimate-noise", type=float, default=0.0005, metavar="M",
                   help="std of the noise on the logged position (m)")
    p.add_argument("--duration", type=float, default=math.inf, metavar="S",
                   help="exit after this long (default: until SIGINT/SIGTERM)")
    p.add_argument("--truth-log", metavar="FILE.npz", help="write the true state on exit")
    p.add_argument("--events", metavar="FILE.json", help="write the events on exit (and every second)")
    p.add_argument("--drop-link-after", type=float, default=math.inf, metavar="S",
                   help="fault: stop answering S seconds after the first arming")
    p.add_argument("--freeze-estimate-after", type=float, default=math.inf, metavar="S",
                   help="fault: stateEstimate.* frozen S seconds after the first arming")
    p.add_argument("--stop-log-after", type=float, default=math.inf, metavar="S",
                   help="fault: no log packets S seconds after the first arming")
    p.add_argument("--jump-estimate-after", type=float, default=math.inf, metavar="S",
                   help="fault: stateEstimate.x/y/z jump by --jump-offset S seconds after the first arming")
    p.add_argument("--jump-offset", type=_triple, default=(0.5, 0.0, 0.0), metavar="X,Y,Z")
    p.add_argument("--push", type=_triple, default=None, metavar="FX,FY,FZ",
                   help="fault: a force (N, NED) on the vehicle, see --push-after/--push-for")
    p.add_argument("--push-after", type=float, default=math.inf, metavar="S")
    p.add_argument("--push-for", type=float, default=1.0, metavar="S")


def run_from_args(args) -> int:
    faults = Faults(drop_link_after=args.drop_link_after,
                    freeze_estimate_after=args.freeze_estimate_after,
                    stop_log_after=args.stop_log_after,
                    jump_estimate_after=args.jump_estimate_after, jump_offset=args.jump_offset,
                    push_force=args.push or (0.0, 0.0, 0.0), push_after=args.push_after,
                    push_duration=args.push_for)
    cfg = EmulatorConfig(host=args.host, port=args.port, start=args.start,
                         battery_voltage=args.battery, battery_drain=args.battery_drain,
                         estimate_noise=args.estimate_noise, faults=faults)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"manreg emulate: listening on {args.host} (not loopback)", file=sys.stderr)
    try:
        emu = Emulator(cfg).start()
    except OSError as e:
        raise RuntimeError(f"cannot listen on udp://{args.host}:{args.port}: {e}") from None
    stop = threading.Event()

    def _stop(signum, frame):
        stop.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    print(f"manreg emulate: a Crazyflie on udp://{args.host}:{emu.port}", flush=True)
    t0 = time.monotonic()
    try:
        while not stop.wait(1.0):
            if args.events:
                emu.save(events_path=args.events)
            if time.monotonic() - t0 >= args.duration:
                break
    finally:
        emu.stop()
        emu.save(args.truth_log, args.events)
    return 0
