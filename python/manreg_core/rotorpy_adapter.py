"""manreg's controller as a rotorpy controller (rotorpy 3 on PyPI; ``pip install ".[rotorpy]"``).

rotorpy's contract (rotorpy/controllers/quadrotor_control.py): ``update(t, state,
flat_output) -> dict`` with ``state`` in a z-up world (x, v, and q = [x, y, z, w], body
FLU to world) and the command under the vehicle's control abstraction; this adapter fills
``cmd_thrust`` (N) and ``cmd_q`` (desired attitude, [x, y, z, w]) for
``Multirotor(..., control_abstraction="cmd_ctatt")``, and the other keys rotorpy's
controllers return (zeros) so its logging works. rotorpy's ``flat_output`` is ignored: the
reference is manreg's Trajectory (NED), whose time is the clock (tracking) or the
projection pi(z) (maneuver regulation).

Frames: with W = diag(1, -1, -1), p_ned = W x, v_ned = W v, R_ned = W R W (FRD <-> FLU).
The thrust direction is manreg's command (roll, pitch at the measured yaw); the heading of
the desired attitude is ``ControlOutput.yaw_setpoint`` (psi_d(tau)).
"""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Optional

import numpy as np

from . import _core

W = np.diag([1.0, -1.0, -1.0])


def _quat_xyzw_to_matrix(q) -> np.ndarray:
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_quat()


def vehicle_from_rotorpy(quad_params: Mapping[str, Any]):
    """manreg VehicleParams of a rotorpy parameter dict: mass and motor limits (the outer
    loop uses no inertia; rotorpy's Crazyflie inertia is not a physical one, Izz > Ixx + Iyy)."""
    v = _core.VehicleParams()
    v.mass = float(quad_params["mass"])
    k = float(quad_params["k_eta"])
    v.motor_thrust_max = k * float(quad_params["rotor_speed_max"]) ** 2
    v.motor_thrust_min = max(k * float(quad_params["rotor_speed_min"]) ** 2, 1e-4)
    v.validate()
    return v


def ned_state(state: Mapping[str, Any]):
    """(z = [p; v; psi] NED, R_ned) of a rotorpy state."""
    p = W @ np.asarray(state["x"], float)
    v = W @ np.asarray(state["v"], float)
    R = W @ _quat_xyzw_to_matrix(state["q"]) @ W
    psi = float(_core.rpy_from_rotation(R)[2])
    return np.concatenate([p, v, [psi]]), R


def desired_attitude_ned(roll: float, pitch: float, yaw_now: float, yaw_setpoint: float) -> np.ndarray:
    """The attitude with manreg's thrust direction (body z of Rz(yaw_now) Ry(pitch) Rx(roll))
    and the heading yaw_setpoint."""
    # ZYX angles put body x in the vertical plane of the heading: b1 is normal to b3 and to
    # that plane's normal n = [sin psi, -cos psi, 0]; with yaw_setpoint = yaw_now this is
    # exactly Rz(yaw) Ry(pitch) Rx(roll).
    b3 = np.array(_core.rotation_from_rpy(roll, pitch, yaw_now))[:, 2]
    n = np.array([math.sin(yaw_setpoint), -math.cos(yaw_setpoint), 0.0])
    b1 = np.cross(b3, n)
    norm = np.linalg.norm(b1)
    if not norm > 1e-9:  # thrust axis horizontal along the heading's normal: keep the command
        return np.array(_core.rotation_from_rpy(roll, pitch, yaw_setpoint))
    b1 /= norm
    b2 = np.cross(b3, b1)
    return np.column_stack([b1, b2, b3])


class ManregController:
    """A rotorpy controller running manreg's Controller on a manreg Trajectory (NED)."""

    def __init__(self, trajectory: Any, controller: str = "maneuver-regulation", *,
                 vehicle: Any = None, gains: Any = None,
                 options: Optional[Dict[str, Any]] = None, t_start: float = 0.0):
        from .scenarios import time_source

        config = _core.ControllerConfig(vehicle=vehicle or _core.VehicleParams(),
                                        gains=gains or _core.Gains(),
                                        time_source=time_source(controller))
        for k, val in (options or {}).items():
            setattr(config, k, val)
        config.validate()
        self.controller = _core.Controller(trajectory, config)
        self.controller.reset(t_start)
        self.last: Any = None

    def update(self, t: float, state: Mapping[str, Any], flat_output: Any = None) -> Dict[str, Any]:
        z, _ = ned_state(state)
        out = self.controller.step(float(t), z)
        self.last = out
        cmd = out.command
        R_des = W @ desired_attitude_ned(cmd.roll, cmd.pitch, float(z[6]), out.yaw_setpoint) @ W
        return {"cmd_thrust": float(cmd.thrust), "cmd_q": _matrix_to_quat_xyzw(R_des),
                "cmd_motor_speeds": np.zeros(4), "cmd_motor_thrusts": np.zeros(4),
                "cmd_moment": np.zeros(3), "cmd_w": np.zeros(3),
                "cmd_v": W @ np.asarray(out.z_ref[3:6]), "cmd_acc": np.zeros(3)}
