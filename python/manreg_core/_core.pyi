"""
manreg C++ core: vectored-thrust model, feedback linearization, trajectories, projection operator and the tracking / maneuver-regulation controller.
"""
from __future__ import annotations
import collections.abc
import enum
import numpy
import numpy.typing
import typing
__all__: list[str] = ['AttitudeCommand', 'AttitudeController', 'AttitudeGains', 'AttitudeOutput', 'ControlOutput', 'Controller', 'ControllerConfig', 'ControllerPrototype', 'DisturbanceRejection', 'FlatOutput', 'FlightMetrics', 'FlightMetricsOptions', 'FlightSpec', 'Gains', 'Hold', 'LyapunovMetric', 'ManeuverModel', 'Mixer', 'MixerOutput', 'MixerStatus', 'ModelMismatch', 'PathDistance', 'Payload', 'ProjectionResult', 'ProjectionStatus', 'Projector', 'ProjectorOptions', 'RigidBody', 'RigidBodyState', 'SimLog', 'Simulator', 'SimulatorConfig', 'Status', 'TimeSource', 'Trajectory', 'TrajectoryKind', 'UniquenessTube', 'VehicleParams', 'Wind', 'achieved_virtual_input', 'body_z_axis', 'failed', 'feedback_linearize', 'feedback_linearize_exact', 'fly_batch', 'lyapunov_metric', 'pd_axis_metric', 'pid_axis_metric', 'reduced_dynamics', 'rigid_body_dynamics', 'rotation_from_rpy', 'rpy_from_rotation', 'wrap_angle']
class Status(enum.IntFlag):
    """
    Flags returned by the real-time calls; several can be set at once.
    """
    arrived: typing.ClassVar[Status]
    integrator_saturated: typing.ClassVar[Status]
    invalid_input: typing.ClassVar[Status]
    non_finite_output: typing.ClassVar[Status]
    ok: typing.ClassVar[Status]
    projection_clamped: typing.ClassVar[Status]
    projection_degenerate: typing.ClassVar[Status]
    projection_fallback: typing.ClassVar[Status]
    projection_not_converged: typing.ClassVar[Status]
    reference_at_rest: typing.ClassVar[Status]
    rewind_held: typing.ClassVar[Status]
    thrust_saturated_high: typing.ClassVar[Status]
    thrust_saturated_low: typing.ClassVar[Status]
    tilt_saturated: typing.ClassVar[Status]
    @classmethod
    def __new__(cls, value):
        ...
    def __and__(self, other):
        ...
    def __format__(self, format_spec):
        ...
    def __invert__(self):
        ...
    def __or__(self, other):
        ...
    def __rand__(self, other):
        ...
    def __ror__(self, other):
        ...
    def __rxor__(self, other):
        ...
    def __xor__(self, other):
        ...
class VehicleParams:
    """
    Physical parameters of a vectored-thrust vehicle (SI), Crazyflie 2.x defaults. Checked by validate() and by every constructor that takes one.
    """
    @staticmethod
    def crazyflie() -> VehicleParams:
        """
        Crazyflie 2.x defaults.
        """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, mass: typing.SupportsFloat | typing.SupportsIndex = 0.029, inertia: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., gravity: typing.SupportsFloat | typing.SupportsIndex = 9.81, arm_length: typing.SupportsFloat | typing.SupportsIndex = 0.046, thrust_to_torque: typing.SupportsFloat | typing.SupportsIndex = 0.006993, motor_thrust_min: typing.SupportsFloat | typing.SupportsIndex = 0.0128, motor_thrust_max: typing.SupportsFloat | typing.SupportsIndex = 0.12, max_tilt: typing.SupportsFloat | typing.SupportsIndex = 0.5235987755982988, rotor_drag: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., thrust_coefficient: typing.SupportsFloat | typing.SupportsIndex = 2.3e-08) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def arm_length(self) -> float:
        """
        m
        """
    @arm_length.setter
    def arm_length(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def gravity(self) -> float:
        """
        m/s^2
        """
    @gravity.setter
    def gravity(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def hover_thrust(self) -> float:
        """
        N, m g
        """
    @property
    def inertia(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        principal inertia, kg m^2
        """
    @inertia.setter
    def inertia(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def mass(self) -> float:
        """
        kg
        """
    @mass.setter
    def mass(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_tilt(self) -> float:
        """
        rad, tilt limit of the commands
        """
    @max_tilt.setter
    def max_tilt(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def motor_thrust_max(self) -> float:
        """
        N per motor
        """
    @motor_thrust_max.setter
    def motor_thrust_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def motor_thrust_min(self) -> float:
        """
        N per motor
        """
    @motor_thrust_min.setter
    def motor_thrust_min(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rotor_drag(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        kg/rad, [k_d, k_d, k_z]: rotor drag per rad/s of rotor speed (simulator; rotorpy's Crazyflie values)
        """
    @rotor_drag.setter
    def rotor_drag(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def thrust_coefficient(self) -> float:
        """
        N/(rad/s)^2, rotor thrust f = k_eta w^2 (gives the rotor speed for rotor_drag)
        """
    @thrust_coefficient.setter
    def thrust_coefficient(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def thrust_max(self) -> float:
        """
        N, four motors
        """
    @property
    def thrust_min(self) -> float:
        """
        N, four motors
        """
    @property
    def thrust_to_torque(self) -> float:
        """
        m, yaw torque per newton of motor thrust
        """
    @thrust_to_torque.setter
    def thrust_to_torque(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class AttitudeCommand:
    """
    Command u = [thrust (N), roll (rad), pitch (rad), yaw_rate (rad/s)].
    """
    def __init__(self, thrust: typing.SupportsFloat | typing.SupportsIndex = 0.0, roll: typing.SupportsFloat | typing.SupportsIndex = 0.0, pitch: typing.SupportsFloat | typing.SupportsIndex = 0.0, yaw_rate: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def as_array(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
        """
        [thrust, roll, pitch, yaw_rate]
        """
    @property
    def pitch(self) -> float:
        ...
    @pitch.setter
    def pitch(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def roll(self) -> float:
        ...
    @roll.setter
    def roll(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def thrust(self) -> float:
        ...
    @thrust.setter
    def thrust(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def yaw_rate(self) -> float:
        ...
    @yaw_rate.setter
    def yaw_rate(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class RigidBodyState:
    """
    Full rigid-body state (p, v, R, omega).
    """
    def __init__(self, p: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., v: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 3]"] = ..., omega: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ...) -> None:
        ...
    def linear_state(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[7, 1]"]:
        """
        z = [p; v; yaw]
        """
    @property
    def R(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]:
        """
        body to NED rotation
        """
    @R.setter
    def R(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 3]"]) -> None:
        ...
    @property
    def omega(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        body angular velocity, rad/s
        """
    @omega.setter
    def omega(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def p(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        position, NED, m
        """
    @p.setter
    def p(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def v(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        velocity, NED, m/s
        """
    @v.setter
    def v(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
class Gains:
    """
    Gains of mu_p = a_d - kp e_p - kd e_v - ki eta, mu_psi = psi_d' - kpsi e_psi (per-axis kp, kd, ki). Defaults: the Crazyflie firmware Mellinger position PID in acceleration units.
    """
    @staticmethod
    def crazyflie() -> Gains:
        """
        The default PID gains.
        """
    @staticmethod
    def crazyflie_pd() -> Gains:
        """
        The default gains without integral action.
        """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, kp: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., kd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., ki: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., kpsi: typing.SupportsFloat | typing.SupportsIndex = 3.0) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a non-Hurwitz gain.
        """
    @property
    def has_integral(self) -> bool:
        ...
    @property
    def kd(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        1/s, per axis
        """
    @kd.setter
    def kd(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def ki(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        1/s^3, per axis
        """
    @ki.setter
    def ki(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def kp(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        1/s^2, per axis
        """
    @kp.setter
    def kp(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def kpsi(self) -> float:
        """
        1/s, yaw
        """
    @kpsi.setter
    def kpsi(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class LyapunovMetric:
    """
    The metric P of the tracking loop.
    """
    @property
    def P_full(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[m, n]"]:
        """
        P over [e_p; e_v; e_psi] (7x7), or [eta; e_p; e_v; e_psi] (10x10) with PID
        """
    @property
    def P_z(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[7, 7]"]:
        """
        block on z = [p; v; psi] used by the projection
        """
    @property
    def W(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[7, 7]"]:
        """
        upper triangular, W^T W = P_z
        """
    @property
    def integral_shift(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[7, 3]"]:
        """
        S: with PID the projection minimizes ||z + S eta - z_d(tau)||_{P_z}
        """
class TrajectoryKind(enum.Enum):
    """
    How a Trajectory is represented.
    """
    circle: typing.ClassVar[TrajectoryKind]
    lemniscate: typing.ClassVar[TrajectoryKind]
    line: typing.ClassVar[TrajectoryKind]
    piecewise_polynomial: typing.ClassVar[TrajectoryKind]
    @classmethod
    def __new__(cls, value):
        ...
class FlatOutput:
    """
    The flat output at one tau: position p (NED) with derivatives v, a, j (jerk), s (snap), and yaw with its first two derivatives.
    """
    def __init__(self) -> None:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def a(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        acceleration [m/s^2]
        """
    @property
    def j(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        jerk [m/s^3]
        """
    @property
    def p(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        position, NED [m]
        """
    @property
    def s(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        snap [m/s^4]
        """
    @property
    def v(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        velocity [m/s]
        """
    @property
    def yaw(self) -> float:
        """
        yaw [rad]
        """
    @property
    def yaw_accel(self) -> float:
        """
        yaw acceleration [rad/s^2]
        """
    @property
    def yaw_rate(self) -> float:
        """
        yaw rate [rad/s]
        """
class Trajectory:
    """
    A maneuver as a flat-output curve (p(tau), yaw(tau)) with derivatives up to snap. Build it with a static factory. Periodic curves take tau modulo the period; finite ones hold their end points at rest outside [0, duration].
    """
    @staticmethod
    def circle(center: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], radius: typing.SupportsFloat | typing.SupportsIndex, speed: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex = 0.0, phase: typing.SupportsFloat | typing.SupportsIndex = 0.0, direction: typing.SupportsInt | typing.SupportsIndex = 1) -> Trajectory:
        """
        Horizontal circle at constant speed, periodic: p = center + radius [cos a, sin a, 0], a = phase + direction (speed / radius) tau. direction +1 turns from north to east (clockwise seen from above), -1 the other way.
        """
    @staticmethod
    def from_crazyswarm_csv(path: typing.Any, offset_ned: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., max_gap: typing.SupportsFloat | typing.SupportsIndex = 0.001) -> Trajectory:
        """
        Load a Crazyswarm / Crazyswarm2 uav_trajectory CSV (z-up), converted to NED (x, -y, -z, -yaw) and shifted by offset_ned. A piece starting more than max_gap (m) from the previous one's end raises ValueError (inf: no check).
        """
    @staticmethod
    def from_crazyswarm_text(text: str, offset_ned: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., max_gap: typing.SupportsFloat | typing.SupportsIndex = 0.001) -> Trajectory:
        """
        Like from_crazyswarm_csv, from the file's text.
        """
    @staticmethod
    def from_samples(times: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], positions: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], yaw: typing.Annotated[numpy.typing.ArrayLike, numpy.float64] | None = None) -> Trajectory:
        """
        Interpolating quintic spline (C^4, not-a-knot ends) through samples: times (N,) strictly increasing, N >= 6, positions (N, 3), yaw (N,) or None (unwrapped before interpolation). tau = 0 is the first sample.
        """
    @staticmethod
    def hover(point: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], yaw: typing.SupportsFloat | typing.SupportsIndex = 0.0, duration: typing.SupportsFloat | typing.SupportsIndex = ...) -> Trajectory:
        """
        At rest at `point` with heading `yaw`: finite of length `duration`, or periodic (period 1 s) when duration is inf.
        """
    @staticmethod
    def lemniscate(center: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], half_length_x: typing.SupportsFloat | typing.SupportsIndex, half_width_y: typing.SupportsFloat | typing.SupportsIndex, period: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> Trajectory:
        """
        Lemniscate of Gerono, periodic: p = center + [ax sin(w tau), ay sin(2 w tau) / 2, 0], w = 2 pi / period; crosses itself at the centre.
        """
    @staticmethod
    def line(start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], end: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], speed: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> Trajectory:
        """
        Straight segment at constant speed; finite.
        """
    @staticmethod
    def piecewise_polynomial(durations: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], coefficients: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], periodic: bool = False) -> Trajectory:
        """
        Pieces of polynomials in local time. durations (P,), coefficients (P, 4, K) with channels x, y, z, yaw and K <= 10 ascending powers (or flat, P*40). A periodic curve must close with continuous p, v, a.
        """
    @staticmethod
    def turn(start: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], heading: typing.SupportsFloat | typing.SupportsIndex, turn_angle: typing.SupportsFloat | typing.SupportsIndex, speed: typing.SupportsFloat | typing.SupportsIndex, leg_in: typing.SupportsFloat | typing.SupportsIndex, leg_out: typing.SupportsFloat | typing.SupportsIndex, corner_radius: typing.SupportsFloat | typing.SupportsIndex, ramp_time: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> Trajectory:
        """
        A horizontal turn from rest to rest: ramp up along `heading` (rad from north) to `speed` in `ramp_time`, straight, a smooth corner of about `corner_radius` turning by `turn_angle` (positive = right seen from above), straight, ramp down. leg_in / leg_out: start to vertex, vertex to end. Piecewise polynomial, C^4.
        """
    def __repr__(self) -> str:
        ...
    def body_rate(self, vehicle: VehicleParams, tau: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        omega_d(tau), rad/s: the body rates of the reference attitude of input(), exact from the jerk and the yaw rate.
        """
    def body_rates(self, vehicle: VehicleParams, taus: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        omega_d at each tau: (N,) -> (N, 3).
        """
    def evaluate(self, tau: typing.SupportsFloat | typing.SupportsIndex) -> FlatOutput:
        """
        The FlatOutput at tau.
        """
    def input(self, vehicle: VehicleParams, tau: typing.SupportsFloat | typing.SupportsIndex) -> AttitudeCommand:
        """
        u_d(tau) by differential flatness (exact, no limits), an AttitudeCommand.
        """
    def inputs(self, vehicle: VehicleParams, taus: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        u_d at each tau: (N,) -> (N, 4) rows [thrust, roll, pitch, yaw_rate].
        """
    def rigid_body_state(self, vehicle: VehicleParams, tau: typing.SupportsFloat | typing.SupportsIndex) -> RigidBodyState:
        """
        The RigidBodyState exactly on the reference at tau: p_d, v_d, the reference attitude R_d and its body rates omega_d.
        """
    def starting_at(self, tau0: typing.SupportsFloat | typing.SupportsIndex) -> Trajectory:
        """
        The same curve started late, tau -> self(tau0 + tau): a finite maneuver keeps what is left after tau0, a periodic one starts its period there. Polynomial pieces are cut at tau0 and re-expanded; a circle shifts its phase, a line its start; a lemniscate raises ValueError.
        """
    def state(self, tau: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[7, 1]"]:
        """
        z_d(tau) = [p; v; yaw], (7,).
        """
    def state_jets(self, taus: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64]]:
        """
        (z, dz, ddz), each (N, 7): z_d and its first two tau-derivatives.
        """
    def states(self, taus: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.float64]:
        """
        z_d at each tau: (N,) -> (N, 7).
        """
    @property
    def duration(self) -> float:
        """
        The period (periodic) or the length in time (finite) [s].
        """
    @property
    def kind(self) -> TrajectoryKind:
        """
        The TrajectoryKind.
        """
    @property
    def periodic(self) -> bool:
        """
        Whether tau wraps.
        """
    @property
    def piece_coefficients(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Coefficients (P, 4, 10): [piece][x, y, z, yaw][power], ascending, local time (a copy).
        """
    @property
    def piece_count(self) -> int:
        """
        Number of polynomial pieces (0 for analytic curves).
        """
    @property
    def piece_durations(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Durations of the pieces, (P,) [s] (a copy).
        """
class ProjectionStatus(enum.Enum):
    """
    How a projection ended.
    """
    clamped_end: typing.ClassVar[ProjectionStatus]
    clamped_start: typing.ClassVar[ProjectionStatus]
    converged: typing.ClassVar[ProjectionStatus]
    degenerate: typing.ClassVar[ProjectionStatus]
    fell_back_to_global: typing.ClassVar[ProjectionStatus]
    invalid_input: typing.ClassVar[ProjectionStatus]
    not_converged: typing.ClassVar[ProjectionStatus]
    @classmethod
    def __new__(cls, value):
        ...
class ProjectionResult:
    """
    The answer of one projection.
    """
    def __init__(self) -> None:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def cost(self) -> float:
        """
        ||z - z_d(tau)||_P^2, yaw wrapped
        """
    @property
    def evaluations(self) -> int:
        """
        trajectory evaluations
        """
    @property
    def gradient(self) -> float:
        """
        d cost / d tau / 2 = -(z - z_d)^T P z_d'
        """
    @property
    def iterations(self) -> int:
        """
        Newton iterations
        """
    @property
    def status(self) -> ProjectionStatus:
        ...
    @property
    def tau(self) -> float:
        """
        s; unwrapped for periodic maneuvers (near the hint or tau_prev)
        """
class ProjectorOptions:
    """
    Settings of a Projector, checked when it is built.
    """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, table_size: typing.SupportsInt | typing.SupportsIndex = 0, max_iterations: typing.SupportsInt | typing.SupportsIndex = 8, tau_tolerance: typing.SupportsFloat | typing.SupportsIndex = 1e-10, gradient_tolerance: typing.SupportsFloat | typing.SupportsIndex = 1e-13, warm_window: typing.SupportsFloat | typing.SupportsIndex = 0.0, hysteresis: typing.SupportsFloat | typing.SupportsIndex = 1e-09, hysteresis_cost: typing.SupportsFloat | typing.SupportsIndex = 0.0, degenerate_speed: typing.SupportsFloat | typing.SupportsIndex = 1e-09) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def degenerate_speed(self) -> float:
        """
        ||z_d'||_P below this is degenerate
        """
    @degenerate_speed.setter
    def degenerate_speed(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def gradient_tolerance(self) -> float:
        """
        where the cost is flat in tau, stop when |g| <= tol (1 + ||z_d'||_P^2)
        """
    @gradient_tolerance.setter
    def gradient_tolerance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def hysteresis(self) -> float:
        """
        relative cost; ties within it go to the candidate nearest the hint
        """
    @hysteresis.setter
    def hysteresis(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def hysteresis_cost(self) -> float:
        """
        absolute cost; with a hint, a minimum within it of the best is kept when it lies nearer the hint (branch hysteresis)
        """
    @hysteresis_cost.setter
    def hysteresis_cost(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_iterations(self) -> int:
        """
        warm Newton cap
        """
    @max_iterations.setter
    def max_iterations(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def table_size(self) -> int:
        """
        samples over one duration; 0 = auto (2000)
        """
    @table_size.setter
    def table_size(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def tau_tolerance(self) -> float:
        """
        s, stop when the Newton step is below
        """
    @tau_tolerance.setter
    def tau_tolerance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def warm_window(self) -> float:
        """
        s, half-width of the warm bracket; 0 = max(4 table spacings, 0.05 s)
        """
    @warm_window.setter
    def warm_window(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class UniquenessTube:
    """
    Where pi is unique: ||z - z_d||_P^2 < c_star (inf: everywhere).
    """
    def __repr__(self) -> str:
        ...
    @property
    def bottleneck(self) -> float:
        """
        smallest P-distance between parts of the curve far apart along it
        """
    @property
    def c_star(self) -> float:
        """
        min(rho_local, bottleneck / 2)^2
        """
    @property
    def rho_local(self) -> float:
        """
        smallest radius of curvature of the whitened curve W z_d
        """
class Projector:
    """
    pi(z) = argmin_tau ||z - z_d(tau)||_P^2 over a trajectory: a table scan for the global answer, safeguarded Newton for the warm one.
    """
    def __init__(self, trajectory: Trajectory, P: typing.Any, options: ProjectorOptions = ...) -> None:
        """
        P: (7, 7) symmetric positive definite metric on z = [p; v; psi].
        """
    def __repr__(self) -> str:
        ...
    def cost(self, z: typing.Any, tau: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        ||z - z_d(tau)||_P^2 with the yaw error wrapped.
        """
    def project_after(self, z: typing.Any, tau_min: typing.SupportsFloat | typing.SupportsIndex) -> ProjectionResult:
        """
        The global search restricted to tau >= tau_min on a finite maneuver (the plain global search on a periodic one, or when tau_min <= 0).
        """
    def project_batch(self, Z: typing.Any, warm: bool = True, tau0: typing.SupportsFloat | typing.SupportsIndex | None = None) -> dict:
        """
        Project the rows of Z (N, 7). warm: each from the previous answer, the first globally near tau0; otherwise every row globally with hint tau0. Returns a dict of arrays: tau, cost, gradient (float64), status (uint8, ProjectionStatus values), iterations, evaluations (int32). Runs without the GIL.
        """
    def project_global(self, z: typing.Any, tau_hint: typing.SupportsFloat | typing.SupportsIndex | None = None) -> ProjectionResult:
        """
        Global search over the whole table, then Newton polish. Ties go to tau_hint; periodic answers are unwrapped near it.
        """
    def project_warm(self, z: typing.Any, tau_prev: typing.SupportsFloat | typing.SupportsIndex) -> ProjectionResult:
        """
        Newton from tau_prev (the control-loop mode); global when that fails.
        """
    def uniqueness_tube(self) -> UniquenessTube:
        """
        The tube ||z - z_d||_P^2 < c_star where pi is unique.
        """
    @property
    def metric(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[7, 7]"]:
        """
        P (7, 7), symmetrized
        """
    @property
    def options(self) -> ProjectorOptions:
        ...
    @property
    def table_size(self) -> int:
        """
        samples in the table
        """
    @property
    def table_spacing(self) -> float:
        """
        s between samples
        """
    @property
    def trajectory(self) -> Trajectory:
        ...
class TimeSource(enum.Enum):
    """
    Where the controller's reference time comes from.
    """
    clock: typing.ClassVar[TimeSource]
    leash: typing.ClassVar[TimeSource]
    projection: typing.ClassVar[TimeSource]
    time_stretch: typing.ClassVar[TimeSource]
    update_law: typing.ClassVar[TimeSource]
    @classmethod
    def __new__(cls, value):
        ...
class DisturbanceRejection(enum.Enum):
    """
    How the law rejects steady disturbances (docs/disturbance-rejection.md).
    """
    conditional_integration: typing.ClassVar[DisturbanceRejection]
    observer: typing.ClassVar[DisturbanceRejection]
    paper: typing.ClassVar[DisturbanceRejection]
    split_integrator: typing.ClassVar[DisturbanceRejection]
    @classmethod
    def __new__(cls, value):
        ...
class ControllerConfig:
    """
    Configuration of a Controller.
    """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, vehicle: VehicleParams = ..., gains: Gains = ..., time_source: TimeSource = ..., projector: ProjectorOptions = ..., integral_limit: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., project_with_integral: bool = True, max_thrust: typing.SupportsFloat | typing.SupportsIndex = 0.0, rest_speed: typing.SupportsFloat | typing.SupportsIndex = 0.02, branch_hysteresis: typing.SupportsFloat | typing.SupportsIndex = 0.05, max_rewind: typing.SupportsFloat | typing.SupportsIndex = 1.0, arrival_radius: typing.SupportsFloat | typing.SupportsIndex = 0.05, stretch_xy_error_max: typing.SupportsFloat | typing.SupportsIndex = 2.0, stretch_z_error_max: typing.SupportsFloat | typing.SupportsIndex = 1.0, leash_time: typing.SupportsFloat | typing.SupportsIndex = 0.5, update_gain: typing.SupportsFloat | typing.SupportsIndex = 10.0, update_rate_max: typing.SupportsFloat | typing.SupportsIndex = 2.0, disturbance_rejection: DisturbanceRejection = ..., observer_bandwidth: typing.SupportsFloat | typing.SupportsIndex = 4.0, along_path_limit: typing.SupportsFloat | typing.SupportsIndex = 0.75, feedforward_limit: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., integration_band: typing.SupportsFloat | typing.SupportsIndex = 0.1) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def along_path_limit(self) -> float:
        """
        m/s^2, bound on the along-path part of the disturbance feedforward
        """
    @along_path_limit.setter
    def along_path_limit(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def arrival_radius(self) -> float:
        """
        m; within this of the end point, with less path left, a finite maneuver has arrived and the clock finishes it; 0 = never
        """
    @arrival_radius.setter
    def arrival_radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def branch_hysteresis(self) -> float:
        """
        m; keep the part of the curve until another is closer by the cost of this position error; 0 = exact argmin
        """
    @branch_hysteresis.setter
    def branch_hysteresis(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def disturbance_rejection(self) -> DisturbanceRejection:
        """
        DisturbanceRejection; paper = the paper's law
        """
    @disturbance_rejection.setter
    def disturbance_rejection(self, arg0: DisturbanceRejection) -> None:
        ...
    @property
    def feedforward_limit(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        m/s^2, per-axis bound on the observer's estimate
        """
    @feedforward_limit.setter
    def feedforward_limit(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def gains(self) -> Gains:
        """
        Gains of the tracking loop
        """
    @gains.setter
    def gains(self, arg0: Gains) -> None:
        ...
    @property
    def integral_limit(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        per-axis bound on the integrator state eta, m s
        """
    @integral_limit.setter
    def integral_limit(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def integration_band(self) -> float:
        """
        m; except with paper, the integrators run only within it of p_d(tau) and unsaturated (inf: no band)
        """
    @integration_band.setter
    def integration_band(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def leash_time(self) -> float:
        """
        s; leash: how far tau may run ahead of pi(z)
        """
    @leash_time.setter
    def leash_time(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_rewind(self) -> float:
        """
        s; on a finite maneuver tau never falls more than this behind the furthest tau reached; inf = pi over the whole curve
        """
    @max_rewind.setter
    def max_rewind(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_thrust(self) -> float:
        """
        N, limit on the commanded total thrust; 0 = the vehicle's
        """
    @max_thrust.setter
    def max_thrust(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def observer_bandwidth(self) -> float:
        """
        rad/s, bandwidth of the disturbance observer
        """
    @observer_bandwidth.setter
    def observer_bandwidth(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def project_with_integral(self) -> bool:
        """
        with PID, project z + S eta (exact minimizer of the full cost)
        """
    @project_with_integral.setter
    def project_with_integral(self, arg0: bool) -> None:
        ...
    @property
    def projector(self) -> ProjectorOptions:
        """
        ProjectorOptions of the projection
        """
    @projector.setter
    def projector(self, arg0: ProjectorOptions) -> None:
        ...
    @property
    def rest_speed(self) -> float:
        """
        m/s; where the maneuver is at rest tau advances with the clock
        """
    @rest_speed.setter
    def rest_speed(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def stretch_xy_error_max(self) -> float:
        """
        m; time_stretch stops tau at this horizontal error (PX4 MPC_XY_ERR_MAX); 0 = no horizontal stretch
        """
    @stretch_xy_error_max.setter
    def stretch_xy_error_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def stretch_z_error_max(self) -> float:
        """
        m; time_stretch stops tau at this vertical error (PX4 MPC_Z_ERR_MAX); 0 = no vertical stretch
        """
    @stretch_z_error_max.setter
    def stretch_z_error_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def time_source(self) -> TimeSource:
        """
        TimeSource: the clock, the projection, ...
        """
    @time_source.setter
    def time_source(self, arg0: TimeSource) -> None:
        ...
    @property
    def update_gain(self) -> float:
        """
        update_law: mu in tau' = 1 - mu dV/dtau
        """
    @update_gain.setter
    def update_gain(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def update_rate_max(self) -> float:
        """
        update_law: tau' is clamped to [0, update_rate_max]
        """
    @update_rate_max.setter
    def update_rate_max(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def vehicle(self) -> VehicleParams:
        """
        VehicleParams the law inverts
        """
    @vehicle.setter
    def vehicle(self, arg0: VehicleParams) -> None:
        ...
class ControlOutput:
    """
    What one control step writes.
    """
    def __init__(self) -> None:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def command(self) -> AttitudeCommand:
        ...
    @property
    def feedforward(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        m/s^2, disturbance feedforward f (mu_p -= f)
        """
    @property
    def integral(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        integrator state eta
        """
    @property
    def lyapunov(self) -> float:
        """
        error in the metric P
        """
    @property
    def mu(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
        """
        virtual input asked for
        """
    @property
    def mu_applied(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
        """
        virtual input after limits
        """
    @property
    def projection(self) -> ProjectionResult:
        ...
    @property
    def status(self) -> Status:
        ...
    @property
    def tau(self) -> float:
        """
        reference time used
        """
    @property
    def yaw_setpoint(self) -> float:
        """
        rad, psi_d(tau): the heading for attitude interfaces
        """
    @property
    def z_ref(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[7, 1]"]:
        """
        z_d(tau)
        """
class Controller:
    """
    The paper's tracking law and its maneuver-regulation form: the same gains, the time source is the clock or the projection pi(z).
    """
    time_source: TimeSource
    @typing.overload
    def __init__(self, trajectory: Trajectory, config: ControllerConfig = ...) -> None:
        ...
    @typing.overload
    def __init__(self, model: ManeuverModel) -> None:
        """
        One more flight of a shared ManeuverModel: builds no table.
        """
    def remaining_length(self, tau: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        Path length of a finite maneuver from tau to its end (0 for a periodic one), m.
        """
    @typing.overload
    def reset(self, t_start: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        """
        Restart the maneuver at t_start (clears the integrator; next projection global).
        """
    @typing.overload
    def reset(self, t_start: typing.SupportsFloat | typing.SupportsIndex, z: typing.Any) -> Status:
        """
        Restart at t_start and project z globally now (at arming), so that the first step starts warm. Returns the Status (invalid_input for a non-finite z).
        """
    def step(self, t: typing.SupportsFloat | typing.SupportsIndex, z: typing.Any) -> ControlOutput:
        """
        One control step from the measured z = [p; v; psi] at time t -> ControlOutput.
        """
    @property
    def config(self) -> ControllerConfig:
        ...
    @property
    def metric(self) -> LyapunovMetric:
        ...
    @property
    def projector(self) -> Projector:
        ...
    @property
    def reference_rate(self) -> float:
        """
        d tau / dt of the last step
        """
    @property
    def trajectory(self) -> Trajectory:
        ...
class ManeuverModel:
    """
    What is fixed for a maneuver flown with one configuration (trajectory, metric P, the projector's table, the arc-length table), built once and shared by Controller(model).
    """
    def __init__(self, trajectory: Trajectory, config: ControllerConfig = ...) -> None:
        ...
    def remaining_length(self, tau: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        Path length of a finite maneuver from tau to its end (0 for a periodic one), m.
        """
    @property
    def config(self) -> ControllerConfig:
        ...
    @property
    def trajectory(self) -> Trajectory:
        ...
class AttitudeGains:
    """
    Gains of the onboard cascaded attitude loop (SI): angle PI (roll, pitch) -> Euler-rate setpoint, rate PID (x, y, z) -> angular acceleration, torque = I alpha + omega x I omega. Defaults: the crazyflie-firmware PID attitude controller converted to SI (see attitude_controller.hpp for the derivation).
    """
    @staticmethod
    def crazyflie() -> AttitudeGains:
        """
        The defaults.
        """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, attitude_kp: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"] = ..., attitude_ki: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"] = ..., attitude_integral_limit: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"] = ..., rate_kp: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., rate_ki: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., rate_kd: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., rate_integral_limit: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ...) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad gain.
        """
    @property
    def attitude_integral_limit(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        rad s
        """
    @attitude_integral_limit.setter
    def attitude_integral_limit(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]) -> None:
        ...
    @property
    def attitude_ki(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        1/s^2, [roll, pitch]
        """
    @attitude_ki.setter
    def attitude_ki(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]) -> None:
        ...
    @property
    def attitude_kp(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 1]"]:
        """
        1/s, [roll, pitch]
        """
    @attitude_kp.setter
    def attitude_kp(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[2, 1]"]) -> None:
        ...
    @property
    def rate_integral_limit(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        rad
        """
    @rate_integral_limit.setter
    def rate_integral_limit(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def rate_kd(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        dimensionless, on the measured rate
        """
    @rate_kd.setter
    def rate_kd(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def rate_ki(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        1/s^2
        """
    @rate_ki.setter
    def rate_ki(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def rate_kp(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        1/s, body [x, y, z]
        """
    @rate_kp.setter
    def rate_kp(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
class AttitudeOutput:
    """
    What one attitude-loop step writes.
    """
    def __init__(self) -> None:
        ...
    @property
    def angular_acceleration(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        rad/s^2 asked for
        """
    @property
    def rate_setpoint(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        rad/s, body
        """
    @property
    def thrust(self) -> float:
        """
        N
        """
    @property
    def torque(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        N m, body
        """
    @property
    def valid(self) -> bool:
        """
        False: non-finite input, zero torque
        """
class AttitudeController:
    """
    The onboard attitude/rate loop at a fixed rate (Crazyflie style).
    """
    def __init__(self, vehicle: VehicleParams = ..., gains: AttitudeGains = ..., rate: typing.SupportsFloat | typing.SupportsIndex = 500.0) -> None:
        """
        ValueError for bad gains or a rate loop too fast for `rate` (Hz).
        """
    def reset(self) -> None:
        """
        Clear the integrators.
        """
    def step(self, rpy: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], omega: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], command: AttitudeCommand) -> AttitudeOutput:
        """
        One loop from the measured [roll, pitch, yaw] and body rate -> AttitudeOutput.
        """
    @property
    def gains(self) -> AttitudeGains:
        ...
    @property
    def period(self) -> float:
        """
        s
        """
class MixerStatus(enum.IntFlag):
    """
    What the mixer's clipping gave up.
    """
    invalid_input: typing.ClassVar[MixerStatus]
    ok: typing.ClassVar[MixerStatus]
    roll_pitch_scaled: typing.ClassVar[MixerStatus]
    thrust_lowered: typing.ClassVar[MixerStatus]
    thrust_raised: typing.ClassVar[MixerStatus]
    yaw_reduced: typing.ClassVar[MixerStatus]
    @classmethod
    def __new__(cls, value):
        ...
    def __and__(self, other):
        ...
    def __format__(self, format_spec):
        ...
    def __invert__(self):
        ...
    def __or__(self, other):
        ...
    def __rand__(self, other):
        ...
    def __ror__(self, other):
        ...
    def __rxor__(self, other):
        ...
    def __xor__(self, other):
        ...
class MixerOutput:
    """
    Motor forces and the wrench they give.
    """
    def __init__(self) -> None:
        ...
    @property
    def forces(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
        """
        N per motor, M1..M4
        """
    @property
    def saturated(self) -> bool:
        ...
    @property
    def status(self) -> MixerStatus:
        ...
    @property
    def wrench(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
        """
        [thrust, tau_x, tau_y, tau_z]
        """
class Mixer:
    """
    Crazyflie X mixer (FRD body; M1 front-right, M2 back-right, M3 back-left, M4 front-left) with per-motor limits. Clipping priority: roll/pitch, yaw, thrust.
    """
    def __init__(self, vehicle: VehicleParams = ...) -> None:
        ...
    def forces_from_wrench(self, wrench: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[4, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
        """
        The exact inverse, no limits.
        """
    def mix(self, thrust: typing.SupportsFloat | typing.SupportsIndex, torque: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> MixerOutput:
        """
        Motor forces within the limits -> MixerOutput.
        """
    def wrench_from_forces(self, forces: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[4, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
        """
        [thrust, tau_x, tau_y, tau_z] of four motor forces (exact).
        """
    @property
    def vehicle(self) -> VehicleParams:
        ...
class RigidBody:
    """
    The rigid body alone, RK4 on a unit quaternion: p' = v, v' = g e3 - (f/m) R e3 + F/m, R' = R hat(omega), omega' = I^-1 (tau - omega x I omega).
    """
    def __init__(self, vehicle: VehicleParams = ...) -> None:
        ...
    def angular_momentum(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        R I omega (inertial)
        """
    def rotational_energy(self) -> float:
        """
        omega^T I omega / 2
        """
    def set_state(self, state: RigidBodyState) -> None:
        ...
    def state(self) -> RigidBodyState:
        """
        The RigidBodyState now.
        """
    def step(self, dt: typing.SupportsFloat | typing.SupportsIndex, thrust: typing.SupportsFloat | typing.SupportsIndex, torque: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], external_force: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ...) -> None:
        """
        One RK4 step with constant thrust (N), body torque (N m) and inertial force (N).
        """
class SimulatorConfig:
    """
    Rates, motors, crash limits, mocap measurement model, logging. Checked at construction (ValueError naming the field).
    """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, physics_rate: typing.SupportsFloat | typing.SupportsIndex = 1000.0, attitude_rate: typing.SupportsFloat | typing.SupportsIndex = 500.0, controller_rate: typing.SupportsFloat | typing.SupportsIndex = 100.0, motor_time_constant: typing.SupportsFloat | typing.SupportsIndex = 0.0, floor_altitude: typing.SupportsFloat | typing.SupportsIndex = 0.0, max_tilt_crash: typing.SupportsFloat | typing.SupportsIndex = 1.5707963267948966, max_distance: typing.SupportsFloat | typing.SupportsIndex = 10000.0, max_speed: typing.SupportsFloat | typing.SupportsIndex = 1000.0, position_noise: typing.SupportsFloat | typing.SupportsIndex = 0.0, velocity_noise: typing.SupportsFloat | typing.SupportsIndex = 0.0, attitude_noise: typing.SupportsFloat | typing.SupportsIndex = 0.0, latency: typing.SupportsFloat | typing.SupportsIndex = 0.0, seed: typing.SupportsInt | typing.SupportsIndex = 0, log_decimation: typing.SupportsInt | typing.SupportsIndex = 1, stop_on_crash: bool = True, rotor_drag: bool = True, controller_start: typing.SupportsFloat | typing.SupportsIndex = 0.0, attitude_gains: AttitudeGains = ...) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def attitude_gains(self) -> AttitudeGains:
        """
        AttitudeGains of the onboard loop
        """
    @attitude_gains.setter
    def attitude_gains(self, arg0: AttitudeGains) -> None:
        ...
    @property
    def attitude_noise(self) -> float:
        """
        rad, std of the mocap yaw
        """
    @attitude_noise.setter
    def attitude_noise(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def attitude_rate(self) -> float:
        """
        Hz, divides physics_rate
        """
    @attitude_rate.setter
    def attitude_rate(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def controller_rate(self) -> float:
        """
        Hz, divides physics_rate
        """
    @controller_rate.setter
    def controller_rate(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def controller_start(self) -> float:
        """
        s; hover at p_d(0) before, the maneuver controller (restarted) from it on
        """
    @controller_start.setter
    def controller_start(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def floor_altitude(self) -> float:
        """
        m; crash when -p3 < it
        """
    @floor_altitude.setter
    def floor_altitude(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def latency(self) -> float:
        """
        s, mocap delay, a multiple of the physics step
        """
    @latency.setter
    def latency(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def log_decimation(self) -> int:
        """
        log every N physics steps
        """
    @log_decimation.setter
    def log_decimation(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def max_distance(self) -> float:
        """
        m; crash (out_of_bounds) when |p| is beyond it
        """
    @max_distance.setter
    def max_distance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_speed(self) -> float:
        """
        m/s; crash (out_of_bounds) when |v| is beyond it
        """
    @max_speed.setter
    def max_speed(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_tilt_crash(self) -> float:
        """
        rad; crash beyond this tilt
        """
    @max_tilt_crash.setter
    def max_tilt_crash(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def motor_time_constant(self) -> float:
        """
        s, 0 = no lag
        """
    @motor_time_constant.setter
    def motor_time_constant(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def physics_rate(self) -> float:
        """
        Hz (RK4 step)
        """
    @physics_rate.setter
    def physics_rate(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def position_noise(self) -> float:
        """
        m, std
        """
    @position_noise.setter
    def position_noise(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def rotor_drag(self) -> bool:
        """
        rotor drag -R D R^T (v - v_air) on the vehicle (VehicleParams.rotor_drag); the winds act through it
        """
    @rotor_drag.setter
    def rotor_drag(self, arg0: bool) -> None:
        ...
    @property
    def seed(self) -> int:
        """
        measurement noise seed
        """
    @seed.setter
    def seed(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def stop_on_crash(self) -> bool:
        """
        end the run at a crash
        """
    @stop_on_crash.setter
    def stop_on_crash(self, arg0: bool) -> None:
        ...
    @property
    def velocity_noise(self) -> float:
        """
        m/s, std
        """
    @velocity_noise.setter
    def velocity_noise(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Hold:
    """
    A stiff hand: spring-damper toward `point` (None: the position when the hold starts), velocity and body-rate damping, force magnitude limited; active for start <= t < end, then released.
    """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, start: typing.SupportsFloat | typing.SupportsIndex = 0.0, end: typing.SupportsFloat | typing.SupportsIndex = 5.0, point: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None = None, stiffness: typing.SupportsFloat | typing.SupportsIndex = 20.0, damping: typing.SupportsFloat | typing.SupportsIndex = 1.5, angular_damping: typing.SupportsFloat | typing.SupportsIndex = 0.0002, force_limit: typing.SupportsFloat | typing.SupportsIndex = 1.0) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def angular_damping(self) -> float:
        """
        N m s
        """
    @angular_damping.setter
    def angular_damping(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def damping(self) -> float:
        """
        N s/m
        """
    @damping.setter
    def damping(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def end(self) -> float:
        """
        s (inf: never released)
        """
    @end.setter
    def end(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def force_limit(self) -> float:
        """
        N
        """
    @force_limit.setter
    def force_limit(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def point(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"] | None:
        """
        NED m, or None
        """
    @point.setter
    def point(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None) -> None:
        ...
    @property
    def start(self) -> float:
        """
        s
        """
    @start.setter
    def start(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def stiffness(self) -> float:
        """
        N/m
        """
    @stiffness.setter
    def stiffness(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Payload:
    """
    A box on the floor (Coulomb friction, static = kinetic) dragged through a thread tied to the vehicle: slack, or taut as a stiff unilateral spring-damper (tension >= 0). box_position None: on the floor right below the vehicle at reset.
    """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, mass: typing.SupportsFloat | typing.SupportsIndex = 0.005, friction_coefficient: typing.SupportsFloat | typing.SupportsIndex = 0.5, thread_length: typing.SupportsFloat | typing.SupportsIndex = 1.2, box_position: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None = None, floor_altitude: typing.SupportsFloat | typing.SupportsIndex = 0.0, thread_stiffness: typing.SupportsFloat | typing.SupportsIndex = 500.0, thread_damping_ratio: typing.SupportsFloat | typing.SupportsIndex = 0.5) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def box_position(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"] | None:
        """
        NED m, or None
        """
    @box_position.setter
    def box_position(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] | None) -> None:
        ...
    @property
    def floor_altitude(self) -> float:
        """
        m
        """
    @floor_altitude.setter
    def floor_altitude(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def friction_coefficient(self) -> float:
        """
        static = kinetic
        """
    @friction_coefficient.setter
    def friction_coefficient(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def mass(self) -> float:
        """
        kg
        """
    @mass.setter
    def mass(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def thread_damping_ratio(self) -> float:
        """
        of the taut thread's box-vehicle mode
        """
    @thread_damping_ratio.setter
    def thread_damping_ratio(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def thread_length(self) -> float:
        """
        m
        """
    @thread_length.setter
    def thread_length(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def thread_stiffness(self) -> float:
        """
        N/m when taut
        """
    @thread_stiffness.setter
    def thread_stiffness(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Wind:
    """
    Air velocity = mean + gusts (per axis an Ornstein-Uhlenbeck process, std gust_intensity, correlation time length_scale / max(|mean|, 1 m/s), seeded); force = drag_coefficient (air velocity - vehicle velocity).
    """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, mean: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ..., gust_intensity: typing.SupportsFloat | typing.SupportsIndex = 0.0, length_scale: typing.SupportsFloat | typing.SupportsIndex = 1.0, seed: typing.SupportsInt | typing.SupportsIndex = 0, drag_coefficient: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def drag_coefficient(self) -> float:
        """
        N s/m
        """
    @drag_coefficient.setter
    def drag_coefficient(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def gust_intensity(self) -> float:
        """
        m/s, std
        """
    @gust_intensity.setter
    def gust_intensity(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def length_scale(self) -> float:
        """
        m
        """
    @length_scale.setter
    def length_scale(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def mean(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        m/s NED
        """
    @mean.setter
    def mean(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def seed(self) -> int:
        """
        gust seed
        """
    @seed.setter
    def seed(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class ModelMismatch:
    """
    The true vehicle vs the controllers' model: mass scaled (same inertia), motor thrust scaled, measured attitude biased [roll, pitch, yaw].
    """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, mass_scale: typing.SupportsFloat | typing.SupportsIndex = 1.0, thrust_scale: typing.SupportsFloat | typing.SupportsIndex = 1.0, attitude_bias: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ...) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def attitude_bias(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
        """
        rad
        """
    @attitude_bias.setter
    def attitude_bias(self, arg0: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> None:
        ...
    @property
    def mass_scale(self) -> float:
        """
        true mass / model mass
        """
    @mass_scale.setter
    def mass_scale(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def thrust_scale(self) -> float:
        """
        true motor thrust / commanded
        """
    @thrust_scale.setter
    def thrust_scale(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class SimLog:
    """
    Time series of a run. Row k: the state at t[k] and what was applied over the next physics step; a crash adds a last row at the crash.
    """
    @staticmethod
    def csv_columns() -> list[str]:
        """
        The CSV header, in order.
        """
    def __getitem__(self, key: str) -> numpy.ndarray:
        """
        One column as a numpy array.
        """
    def __len__(self) -> int:
        ...
    def as_dict(self) -> dict:
        """
        dict of numpy arrays (copies), n samples each.
        """
    def keys(self) -> list[str]:
        """
        The column names of as_dict().
        """
    def to_csv(self, path: typing.Any) -> None:
        """
        Write a CSV: a header line (t, p_x, p_y, p_z, ..., see csv_columns), one row per sample.
        """
    def to_npz(self, path: typing.Any) -> None:
        """
        Save the columns (and crashed, crash_time, crash_reason) with numpy.savez.
        """
    @property
    def crash_reason(self) -> str:
        """
        '', 'floor', 'tilt', 'non_finite' or 'out_of_bounds'
        """
    @property
    def crash_time(self) -> float:
        """
        s, nan if none
        """
    @property
    def crashed(self) -> bool:
        ...
class Simulator:
    """
    Closed-loop Crazyflie simulation: RK4 rigid body at physics_rate, motors, the onboard attitude loop at attitude_rate, the outer Controller at controller_rate (zero-order hold), mocap measurements, disturbances, crash detection.
    Not thread-safe: run() releases the GIL, and while it runs any other call on the same Simulator (from another thread) raises RuntimeError. Use one Simulator per thread.
    """
    def __init__(self, trajectory: Trajectory, controller_config: ControllerConfig = ..., config: SimulatorConfig = ..., disturbances: collections.abc.Sequence[Hold | Payload | Wind | ModelMismatch] = [], vehicle: VehicleParams | None = None, *, controller_start: typing.SupportsFloat | typing.SupportsIndex | None = None) -> None:
        """
        `vehicle`: the true vehicle (None: controller_config.vehicle). `disturbances`: a list of Hold, Payload, Wind, ModelMismatch. `controller_start` overrides config.controller_start. ValueError for any bad configuration, naming it.
        """
    def reset(self, initial_state: typing.Any = None) -> None:
        """
        Back to t = 0. initial_state: a RigidBodyState or a dict with p, v, omega and R or rpy (missing keys: zero, identity); None: at rest, level, at p_d(0) with yaw psi_d(0).
        """
    def run(self, duration: typing.SupportsFloat | typing.SupportsIndex) -> SimLog:
        """
        Advance `duration` seconds (or until a crash stops it) from where it is -> SimLog. Releases the GIL; RuntimeError if the Simulator is already in use by another thread.
        """
    def step(self) -> bool:
        """
        One physics step, not logged; False once a crash stopped the run.
        """
    @property
    def config(self) -> SimulatorConfig:
        ...
    @property
    def control_output(self) -> ControlOutput:
        """
        the outer loop's last output
        """
    @property
    def controller(self) -> Controller:
        ...
    @property
    def crash_reason(self) -> str:
        ...
    @property
    def crash_time(self) -> float:
        ...
    @property
    def crashed(self) -> bool:
        ...
    @property
    def motor_forces(self) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
        """
        N per motor, now
        """
    @property
    def state(self) -> RigidBodyState:
        """
        RigidBodyState now
        """
    @property
    def stopped(self) -> bool:
        ...
    @property
    def time(self) -> float:
        """
        s
        """
    @property
    def true_vehicle(self) -> VehicleParams:
        """
        the physics (mass scaled)
        """
class PathDistance:
    """
    Exact distance from points to a polyline (the desired path).
    """
    def __init__(self, vertices: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None:
        ...
    def distance(self, point: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"]) -> float:
        """
        min over the segments of ||point - segment||, m
        """
    @property
    def size(self) -> int:
        """
        number of vertices
        """
class FlightMetricsOptions:
    """
    How a flight is measured (metrics.flight_metrics' options).
    """
    @staticmethod
    def fields() -> list[str]:
        """
        The field names in order: each a keyword of the constructor and a read-write property.
        """
    def __init__(self, *, t_eval: typing.SupportsFloat | typing.SupportsIndex = 0.0, distance_tolerance: typing.SupportsFloat | typing.SupportsIndex = 0.02, speed_tolerance: typing.SupportsFloat | typing.SupportsIndex = 0.2, speed_floor: typing.SupportsFloat | typing.SupportsIndex = 0.02, final_window: typing.SupportsFloat | typing.SupportsIndex = 1.0, finish_radius: typing.SupportsFloat | typing.SupportsIndex = 0.05, sample_every: typing.SupportsInt | typing.SupportsIndex = 2) -> None:
        """
        Every field by keyword (the defaults as shown); ValueError names a bad value.
        """
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        """
        Raise ValueError naming a bad field.
        """
    @property
    def distance_tolerance(self) -> float:
        """
        m
        """
    @distance_tolerance.setter
    def distance_tolerance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def final_window(self) -> float:
        """
        s
        """
    @final_window.setter
    def final_window(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def finish_radius(self) -> float:
        """
        m
        """
    @finish_radius.setter
    def finish_radius(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def sample_every(self) -> int:
        """
        physics steps per sample (SimLog log_decimation)
        """
    @sample_every.setter
    def sample_every(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def speed_floor(self) -> float:
        """
        m/s
        """
    @speed_floor.setter
    def speed_floor(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def speed_tolerance(self) -> float:
        """
        relative
        """
    @speed_tolerance.setter
    def speed_tolerance(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def t_eval(self) -> float:
        """
        s, start of the after-release metrics
        """
    @t_eval.setter
    def t_eval(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class FlightMetrics:
    """
    The metrics of one flight (see metrics.py).
    """
    def __init__(self) -> None:
        ...
    def as_dict(self) -> dict:
        """
        every metric by its metrics.py name, plus finished, finish_time, final_tau, samples
        """
    @property
    def crashed(self) -> bool:
        ...
    @property
    def cruise_speed_ratio(self) -> float:
        ...
    @property
    def final_tau(self) -> float:
        ...
    @property
    def finish_time(self) -> float:
        ...
    @property
    def finished(self) -> bool:
        ...
    @property
    def max_path_distance(self) -> float:
        ...
    @property
    def mean_path_distance(self) -> float:
        ...
    @property
    def peak_speed(self) -> float:
        ...
    @property
    def reconverge_time(self) -> float:
        ...
    @property
    def samples(self) -> int:
        ...
    @property
    def thrust_saturated_time(self) -> float:
        ...
class ControllerPrototype:
    """
    A Controller built once (projection tables and all) that FlightSpecs copy.
    """
    def __init__(self, trajectory: Trajectory, config: ControllerConfig) -> None:
        ...
class FlightSpec:
    """
    One flight for fly_batch.
    """
    def __init__(self, trajectory: Trajectory, *, controller: ControllerConfig = ..., simulator: SimulatorConfig = ..., disturbances: collections.abc.Sequence[Hold | Payload | Wind | ModelMismatch] = [], true_vehicle: VehicleParams | None = None, initial_state: RigidBodyState | None = None, duration: typing.SupportsFloat | typing.SupportsIndex = 20.0, metrics: FlightMetricsOptions = ..., path: PathDistance, prototype: ControllerPrototype = None) -> None:
        ...
    @property
    def controller(self) -> ControllerConfig:
        ...
    @property
    def duration(self) -> float:
        ...
    @property
    def metrics(self) -> FlightMetricsOptions:
        ...
    @property
    def simulator(self) -> SimulatorConfig:
        ...
def achieved_virtual_input(vehicle: VehicleParams, yaw: typing.SupportsFloat | typing.SupportsIndex, command: AttitudeCommand) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]:
    """
    The mu that `command` achieves at `yaw` (inverse map).
    """
def body_z_axis(roll: typing.SupportsFloat | typing.SupportsIndex, pitch: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
    """
    R e3 (paper eq. 6); thrust acts along -R e3.
    """
def failed(status: Status) -> bool:
    """
    True when the status is a failure (invalid_input or non_finite_output): the output is the safe level hover, not the control law's.
    """
def feedback_linearize(vehicle: VehicleParams, yaw: typing.SupportsFloat | typing.SupportsIndex, mu: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[4, 1]"]) -> tuple[AttitudeCommand, Status, typing.Annotated[numpy.typing.NDArray[numpy.float64], "[4, 1]"]]:
    """
    Virtual input mu = [mu_p (3); mu_psi] -> (AttitudeCommand, Status, mu_applied).
    Applies the vertical, tilt and thrust limits of `vehicle`; mu_applied is what the command achieves. Never NaN: non-finite input gives a level hover and Status.invalid_input.
    """
def feedback_linearize_exact(vehicle: VehicleParams, yaw: typing.SupportsFloat | typing.SupportsIndex, mu: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[4, 1]"]) -> tuple[AttitudeCommand, Status]:
    """
    The paper's map without limits (needs mu3 < g) -> (AttitudeCommand, Status).
    """
def fly_batch(specs: collections.abc.Sequence[FlightSpec], threads: typing.SupportsInt | typing.SupportsIndex = 1) -> list[FlightMetrics]:
    """
    Fly every spec (GIL released) on `threads` threads (0: all cores) -> [FlightMetrics], in spec order, identical whatever the thread count. ValueError names a bad flight before any flies.
    """
def lyapunov_metric(gains: Gains) -> LyapunovMetric:
    """
    Closed-form P for the gains (ValueError when not Hurwitz).
    """
def pd_axis_metric(kp: typing.SupportsFloat | typing.SupportsIndex, kd: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[2, 2]"]:
    """
    P solving A^T P + P A = -I for A = [[0, 1], [-kp, -kd]] (closed form).
    """
def pid_axis_metric(kp: typing.SupportsFloat | typing.SupportsIndex, kd: typing.SupportsFloat | typing.SupportsIndex, ki: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]:
    """
    P for A = [[0, 1, 0], [0, 0, 1], [-ki, -kp, -kd]] (closed form).
    """
def reduced_dynamics(vehicle: VehicleParams, x: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[7, 1]"], u: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[4, 1]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[7, 1]"]:
    """
    x' of the reduced model x = [p; v; psi], u = [f; roll; pitch; yaw_rate].
    """
def rigid_body_dynamics(vehicle: VehicleParams, state: RigidBodyState, thrust: typing.SupportsFloat | typing.SupportsIndex, torque: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"], external_force: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 1]"] = ...) -> dict:
    """
    Paper eqs. 1-4: dict with p_dot, v_dot, R_dot, omega_dot.
    """
def rotation_from_rpy(roll: typing.SupportsFloat | typing.SupportsIndex, pitch: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 3]"]:
    """
    R = Rz(yaw) Ry(pitch) Rx(roll), body to NED.
    """
def rpy_from_rotation(R: typing.Annotated[numpy.typing.ArrayLike, numpy.float64, "[3, 3]"]) -> typing.Annotated[numpy.typing.NDArray[numpy.float64], "[3, 1]"]:
    """
    [roll, pitch, yaw] of R.
    """
def wrap_angle(angle: typing.SupportsFloat | typing.SupportsIndex) -> float:
    """
    Wrap an angle to (-pi, pi].
    """
__version__: str = '0.1.0'
