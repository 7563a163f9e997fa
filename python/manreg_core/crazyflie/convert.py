"""Units and frames between manreg (NED world, FRD body, SI) and a Crazyflie.

manreg's world is NED (z down) with ZYX Euler angles (roll phi, pitch theta, yaw psi) of
the FRD body. The Crazyflie's world is x forward, y left, z up and its body is FLU; both
are manreg's frames turned by pi about x, W = diag(1, -1, -1):

    p_cf = W p_ned,  v_cf = W v_ned,  R_cf = W R_ned W,
    roll_cf = roll_ned,  pitch_cf = -pitch_ned,  yaw_cf = -yaw_ned  (right-handed FLU angles)

The firmware's attitude is "legacy": its pitch is the negated right-handed pitch
(crazyflie-firmware kalman_core.c, kalmanCoreExternalizeState: ``.pitch = -pitch``), so
the logged ``stateEstimate.pitch`` is manreg's NED pitch, in degrees.

The legacy setpoint (cflib ``Commander.send_setpoint(roll, pitch, yawrate, thrust)``):
cflib packs ``<fffH`` with the pitch negated (cflib commander.py); the firmware
(crtp_commander_rpyt.c, crtpCommanderRpytDecodeSetpoint) takes roll and pitch as they
arrive (legacy angles, degrees, or rates in rate mode), the yaw rate negated ("legacy rate
input is inverted") and the thrust as a 16-bit command, 0 below MIN_THRUST = 1000, at
most MAX_THRUST = 60000, and 0 until one setpoint with thrust 0 unlocks it. So in
cflib's arguments: roll = roll_ned, pitch = -pitch_ned, yawrate = psi'_ned (degrees).

Thrust: the legacy power distribution gives every motor the same base command, so the
collective thrust is motors * F(cmd) with the per-motor thrust F of the Crazyflie 2.0
identified by Foerster (2015), "System Identification of the Crazyflie 2.0 Nano
Quadrocopter", ETH Zurich (cited by the firmware's docs, functional-areas/pwm-to-thrust):
F(cmd) = 2.130295e-11 cmd^2 + 1.032633e-6 cmd + 5.484560e-4 N, cmd in 0..65535.
Other motors and propellers: pass your own ThrustMap.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np

# crazyflie-firmware crtp_commander_rpyt.c
MIN_THRUST = 1000
MAX_THRUST = 60000
THRUST_COUNTS_MAX = 0xFFFF  # what cflib accepts

# W = diag(1, -1, -1): NED <-> Crazyflie world, FRD <-> FLU.
W = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class ThrustMap:
    """Per-motor thrust F(cmd) = a cmd^2 + b cmd + c (N) of a 16-bit motor command."""

    a: float = 2.130295e-11
    b: float = 1.032633e-6
    c: float = 5.484560e-4
    motors: int = 4
    source: str = "Foerster 2015, Crazyflie 2.0 system identification (ETH Zurich)"

    def __post_init__(self) -> None:
        for name in ("a", "b", "c"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"ThrustMap.{name} must be finite, got {getattr(self, name)}")
        if not (self.a >= 0.0 and self.b >= 0.0 and self.a + self.b > 0.0):
            raise ValueError(f"ThrustMap must increase with the command (a, b >= 0, not both "
                             f"0), got a={self.a}, b={self.b}")
        if self.motors < 1:
            raise ValueError(f"ThrustMap.motors must be >= 1, got {self.motors}")

    def newtons(self, counts: float) -> float:
        """Collective thrust (N) of a base command of `counts` on every motor (0 is off)."""
        cmd = float(counts)
        if cmd <= 0.0:
            return 0.0
        return self.motors * (self.a * cmd * cmd + self.b * cmd + self.c)

    def counts(self, newtons: float) -> int:
        """The 16-bit command closest to a collective thrust, within [MIN_THRUST, MAX_THRUST].

        Raises ValueError for a thrust that is not finite: a command is never guessed.
        """
        f = float(newtons)
        if not math.isfinite(f):
            raise ValueError(f"thrust must be finite, got {newtons}")
        per_motor = f / self.motors - self.c
        if self.a > 0.0:
            cmd = (-self.b + math.sqrt(max(self.b * self.b + 4.0 * self.a * per_motor, 0.0))) / (
                2.0 * self.a)
        else:
            cmd = per_motor / self.b
        return int(min(max(round(cmd), MIN_THRUST), MAX_THRUST))


DEFAULT_THRUST_MAP = ThrustMap()


def deg(rad: float) -> float:
    return float(rad) * (180.0 / math.pi)


def rad(degrees: float) -> float:
    return float(degrees) * (math.pi / 180.0)


# --- frames ---------------------------------------------------------------------------


def ned_to_cf(vec: Sequence[float]) -> np.ndarray:
    """A position or velocity (or FRD body vector) in the Crazyflie's frame (FLU / z up)."""
    x, y, z = (float(v) for v in vec)
    return np.array([x, -y, -z])


cf_to_ned = ned_to_cf  # W is its own inverse


def yaw_ned_to_cf(yaw: float) -> float:
    return -float(yaw)


yaw_cf_to_ned = yaw_ned_to_cf


def quat_ned_to_cf(q_wxyz: Sequence[float]) -> np.ndarray:
    """Body-to-world quaternion [w, x, y, z] of R_ned -> that of R_cf = W R_ned W."""
    w, x, y, z = (float(v) for v in q_wxyz)
    return np.array([w, x, -y, -z])


quat_cf_to_ned = quat_ned_to_cf


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """[w, x, y, z] of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def rpy_from_quat(q_wxyz: Sequence[float]) -> Tuple[float, float, float]:
    """ZYX Euler angles of a unit quaternion [w, x, y, z]."""
    w, x, y, z = (float(v) for v in q_wxyz)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f"quaternion must be finite and non-zero, got {list(q_wxyz)}")
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


# --- the legacy setpoint ----------------------------------------------------------------


@dataclass(frozen=True)
class LegacySetpoint:
    """The arguments of cflib ``Commander.send_setpoint``: degrees (or deg/s), counts."""

    roll: float
    pitch: float
    yawrate: float
    thrust: int

    def finite(self) -> bool:
        return all(math.isfinite(v) for v in (self.roll, self.pitch, self.yawrate)) and \
            0 <= self.thrust <= THRUST_COUNTS_MAX


def attitude_setpoint(thrust: float, roll: float, pitch: float, yaw_rate: float,
                      thrust_map: ThrustMap = DEFAULT_THRUST_MAP) -> LegacySetpoint:
    """manreg's command (N, rad NED, rad/s psi') -> cflib's send_setpoint arguments in
    attitude mode. ValueError on any non-finite value."""
    for name, v in (("thrust", thrust), ("roll", roll), ("pitch", pitch),
                    ("yaw_rate", yaw_rate)):
        if not math.isfinite(float(v)):
            raise ValueError(f"{name} must be finite, got {v}")
    return LegacySetpoint(deg(roll), -deg(pitch), deg(yaw_rate), thrust_map.counts(thrust))


def rate_setpoint(thrust: float, body_rate_frd: Sequence[float], yaw_rate: float,
                  thrust_map: ThrustMap = DEFAULT_THRUST_MAP) -> LegacySetpoint:
    """Thrust (N) and FRD body rates p, q (rad/s) plus psi' (rad/s) -> send_setpoint
    arguments when flightmode.stabModeRoll = stabModePitch = 0 (rate). The firmware's
    rate loop reads roll rate = gyro x and pitch rate = -gyro y of the FLU gyro, i.e.
    FRD p and q, and cflib negates the pitch."""
    p, q = float(body_rate_frd[0]), float(body_rate_frd[1])
    for name, v in (("thrust", thrust), ("p", p), ("q", q), ("yaw_rate", yaw_rate)):
        if not math.isfinite(float(v)):
            raise ValueError(f"{name} must be finite, got {v}")
    return LegacySetpoint(deg(p), -deg(q), deg(yaw_rate), thrust_map.counts(thrust))


def pack_legacy(sp: LegacySetpoint) -> bytes:
    """The payload cflib sends for this setpoint (port 3, channel 0): ``<fffH``, pitch
    negated (cflib commander.py send_setpoint)."""
    return struct.pack("<fffH", sp.roll, -sp.pitch, sp.yawrate, sp.thrust)


@dataclass
class FirmwareSetpoint:
    """What crtpCommanderRpytDecodeSetpoint makes of a packet (firmware conventions):
    legacy roll/pitch in degrees (attitude mode) or deg/s (rate mode), the ENU yaw rate
    in deg/s, the thrust command after the lock and limits."""

    rate_mode_roll: bool
    rate_mode_pitch: bool
    roll: float
    pitch: float
    yaw_rate_enu: float
    thrust: float


class LegacyDecoder:
    """The firmware's decoding of the legacy setpoint, with its thrust lock: every thrust
    is 0 until one packet with thrust 0 arrives (crtp_commander_rpyt.c thrustLocked)."""

    def __init__(self) -> None:
        self.thrust_locked = True

    def decode(self, payload: bytes, rate_roll: bool = False,
               rate_pitch: bool = False) -> FirmwareSetpoint:
        if len(payload) < 14:
            raise ValueError(f"legacy setpoint needs 14 bytes, got {len(payload)}")
        roll, pitch, yaw, raw = struct.unpack("<fffH", bytes(payload[:14]))
        if raw == 0:
            self.thrust_locked = False
        thrust = 0.0 if (self.thrust_locked or raw < MIN_THRUST) else float(min(raw, MAX_THRUST))
        return FirmwareSetpoint(rate_roll, rate_pitch, roll, pitch, -yaw, thrust)


def firmware_to_ned(sp: FirmwareSetpoint, thrust_map: ThrustMap = DEFAULT_THRUST_MAP):
    """(thrust N, roll rad or p rad/s, pitch rad or q rad/s, psi' rad/s) in manreg's frames.
    Legacy roll and pitch are the NED roll and pitch (and FRD p, q in rate mode); the ENU
    yaw rate is -psi'."""
    return (thrust_map.newtons(sp.thrust), rad(sp.roll), rad(sp.pitch), -rad(sp.yaw_rate_enu))


# --- the logged estimate ------------------------------------------------------------------

# The stateEstimate log variables, in the Crazyflie's units: m, m/s, legacy degrees.
ESTIMATE_VARIABLES = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw")


def estimate_from_ned(p: Sequence[float], v: Sequence[float],
                      rpy: Sequence[float]) -> dict:
    """stateEstimate.* of a NED state: world x, -y, -z; legacy roll = roll, legacy pitch =
    NED pitch, yaw = -yaw (degrees)."""
    pc, vc = ned_to_cf(p), ned_to_cf(v)
    return {"x": pc[0], "y": pc[1], "z": pc[2], "vx": vc[0], "vy": vc[1], "vz": vc[2],
            "roll": deg(rpy[0]), "pitch": deg(rpy[1]), "yaw": -deg(rpy[2])}


def estimate_to_ned(e: dict) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p, v, rpy) NED, SI, of stateEstimate.* values (the inverse of estimate_from_ned)."""
    p = cf_to_ned((e["x"], e["y"], e["z"]))
    v = cf_to_ned((e["vx"], e["vy"], e["vz"]))
    rpy = np.array([rad(e["roll"]), rad(e["pitch"]), -rad(e["yaw"])])
    return p, v, rpy
