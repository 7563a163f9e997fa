"""The paper's experiments, and more, as named scenarios run with either controller.

A scenario is a maneuver, a disturbance list, an initial state and a time line. Both
controllers fly it with the same gains and the same vehicle: ``Gains()`` (the Crazyflie
firmware's Mellinger position PID in acceleration units) and ``VehicleParams()`` (a
Crazyflie 2.x). Nothing here is tuned per scenario; the only difference between the two
runs is the controller's time source: the clock (tracking) or the projection pi(z)
(maneuver regulation).

    >>> from manreg_core import scenarios
    >>> res = scenarios.run_scenario("hold-circle", "maneuver-regulation", hold_time=3.0)
    >>> res.metrics["peak_speed"]  # doctest: +SKIP

Time line: the vehicle hovers at rest at p_d(0) from t = 0 and the task switches to the
maneuver at ``controller_start`` (= ``hover_time``), except in ``figure8``, which starts
on its reference (at rest at its start, or in flight with ``start_time``); metrics that say
"after release" start at ``t_eval`` (the release of a hold, else the switch).

The paper's maneuvers start in motion (its circle at 0.1 m/s, its turn at 0.2 m/s), and
so do these: with the paper's law a maneuver that starts at rest cannot be started by
maneuver regulation (on z_d(0) at rest the projection gives tau = 0 and the law asks for
a_d(0) = 0: staying is a valid solution; the controller's ``rest_speed`` rule lets tau
advance with the clock there). ``start_at`` cuts a maneuver's start.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core
from . import metrics as _metrics

CONTROLLERS: Tuple[str, ...] = ("tracking", "maneuver-regulation")
_CONTROLLER_ALIASES = {
    "tracking": "tracking",
    "track": "tracking",
    "tt": "tracking",
    "maneuver-regulation": "maneuver-regulation",
    "maneuver_regulation": "maneuver-regulation",
    "manreg": "maneuver-regulation",
    "mr": "maneuver-regulation",
}

DEFAULT_LOG_DECIMATION = 2  # of the 1 kHz physics steps

# Bytes one logged sample takes in memory: 38 doubles and 6 bytes of flags in the C++ log,
# about three times that once copied into numpy arrays and the metrics' derived columns.
LOG_BYTES_PER_SAMPLE = 3 * (38 * 8 + 6)
# A run whose log would need more than this is refused before it starts (MemoryError
# otherwise, after minutes). MANREG_MAX_LOG_BYTES overrides it.
MAX_LOG_BYTES = 2 * 2**30


class RunTooLarge(ValueError):
    """A run whose log would not fit in memory: refused before it starts."""


def check_log_size(duration: float, sim_config: Any) -> int:
    """The number of samples a run of `duration` s logs; RunTooLarge when the log would take
    more than MAX_LOG_BYTES (or MANREG_MAX_LOG_BYTES) of memory."""
    limit = float(os.environ.get("MANREG_MAX_LOG_BYTES", MAX_LOG_BYTES))
    steps = float(duration) * float(sim_config.physics_rate)
    samples = steps / max(1, int(sim_config.log_decimation)) + 2
    size = samples * LOG_BYTES_PER_SAMPLE
    if not (math.isfinite(size) and size <= limit):
        raise RunTooLarge(
            f"a run of duration {duration:g} s at physics_rate {sim_config.physics_rate:g} Hz, "
            f"logged every {sim_config.log_decimation} steps, would log {samples:.3g} samples "
            f"(about {size / 2**30:.3g} GiB), more than the {limit / 2**30:.3g} GiB allowed "
            f"(MANREG_MAX_LOG_BYTES); shorten it, lower physics_rate or raise log_decimation")
    return int(samples)


# run_scenario keyword arguments of the paper's setting: its law (eqs. 13-14 with the
# integrator, no disturbance feedforward) on its model (no rotor drag). `manreg paper` uses it.
PAPER_SETUP: Dict[str, Any] = {
    "sim": {"rotor_drag": False},
    "controller_options": {"disturbance_rejection": _core.DisturbanceRejection.paper},
}

DATA_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data")


def controller_name(name: str) -> str:
    """The canonical controller name ("tracking" or "maneuver-regulation")."""
    key = str(name).strip().lower()
    if key not in _CONTROLLER_ALIASES:
        raise ValueError(f"unknown controller {name!r}; expected one of: {', '.join(CONTROLLERS)}")
    return _CONTROLLER_ALIASES[key]


def time_source(controller: str):
    """TimeSource of a controller name: the clock for tracking, the projection otherwise."""
    c = controller_name(controller)
    return _core.TimeSource.clock if c == "tracking" else _core.TimeSource.projection


# --- parameters -----------------------------------------------------------------------


@dataclass(frozen=True)
class Param:
    """One scenario parameter: default value, unit/meaning, and the check on its value."""

    default: Any
    help: str
    kind: str = "float"  # float | int | vec3 | str
    minimum: Optional[float] = None  # inclusive
    positive: bool = False  # strictly > 0
    choices: Optional[Tuple[Any, ...]] = None

    def convert(self, name: str, value: Any) -> Any:
        """The value in this parameter's type, checked; ValueError names the parameter."""
        try:
            if self.kind == "vec3":
                if isinstance(value, str):
                    value = [v for v in value.replace(" ", "").split(",") if v != ""]
                vec = tuple(float(v) for v in value)
                if len(vec) != 3:
                    raise ValueError
                if not all(math.isfinite(v) for v in vec):
                    raise ValueError
                return vec
            if self.kind == "int":
                f = float(value)
                if not f.is_integer():
                    raise ValueError
                out = int(f)
            elif self.kind == "str":
                out = str(value)
            else:
                out = float(value)
                if not math.isfinite(out):
                    raise ValueError
        except (TypeError, ValueError):
            expect = {"vec3": "three numbers x,y,z", "int": "an integer",
                      "str": "a string"}.get(self.kind, "a finite number")
            raise ValueError(f"parameter {name}: expected {expect}, got {value!r}") from None
        if self.choices is not None and out not in self.choices:
            raise ValueError(f"parameter {name}: must be one of {self.choices}, got {out!r}")
        if self.positive and not out > 0:
            raise ValueError(f"parameter {name}: must be > 0, got {out!r}")
        if self.minimum is not None and not out >= self.minimum:
            raise ValueError(f"parameter {name}: must be >= {self.minimum}, got {out!r}")
        return out


@dataclass
class Setup:
    """A scenario with its parameters filled in: what the simulator needs."""

    trajectory: Any  # manreg_core.Trajectory
    duration: float  # s, whole run
    disturbances: List[Any]
    controller_start: float = 0.0  # s, switch from hovering at p_d(0) to the maneuver
    t_eval: float = 0.0  # s, start of the "after release" metrics
    # None: hovering at rest at p_d(0); "reference": on z_d(0) (by flatness); or a dict
    # with p, v, R, omega.
    initial_state: Union[None, str, Dict[str, np.ndarray]] = None
    phases: List[Tuple[float, float, str]] = field(default_factory=list)  # shaded in plots
    # ControllerConfig fields of the experiment's setup, the same for both controllers.
    controller_options: Dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    """A named experiment; ``build(**params)`` gives its Setup."""

    name: str
    description: str
    params: Mapping[str, Param]
    builder: Callable[[Dict[str, Any]], Setup]
    layout: str = "comparison"  # plotting layout: "hold" (paper Fig. 2), "payload" (Fig. 3)

    def resolve(self, overrides: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
        """Defaults updated with the overrides, each checked; unknown names raise ValueError."""
        values = {k: p.default for k, p in self.params.items()}
        for key, value in (overrides or {}).items():
            if key not in self.params:
                raise ValueError(f"scenario {self.name!r} has no parameter {key!r}; "
                                 f"known: {', '.join(sorted(self.params))}")
            values[key] = self.params[key].convert(key, value)
        return values

    def build(self, **overrides: Any) -> Setup:
        return self.builder(self.resolve(overrides))


# --- small helpers ------------------------------------------------------------------------


def trajectory_duration(trajectory: Any) -> float:
    """The period of a periodic trajectory, the length in time of a finite one."""
    return float(trajectory.duration)


def trajectory_periodic(trajectory: Any) -> bool:
    return bool(trajectory.periodic)


def trajectory_path(trajectory: Any, spacing: float = 0.005) -> np.ndarray:
    """The geometric path (m, 3) of a trajectory: one period, or the whole finite maneuver."""
    return _metrics.sample_path(lambda taus: np.asarray(trajectory.states(taus))[:, :3],
                                trajectory_duration(trajectory), spacing=spacing)


def reference_state(trajectory: Any, vehicle: Any, tau: float = 0.0) -> Dict[str, np.ndarray]:
    """The rigid-body state exactly on the reference at tau, by differential flatness
    (``Trajectory.rigid_body_state``): p, v from z_d(tau); R from the reference roll, pitch,
    yaw; omega their exact body rates (from the jerk and the yaw rate)."""
    x = trajectory.rigid_body_state(vehicle, float(tau))
    return {"p": np.array(x.p), "v": np.array(x.v), "R": np.array(x.R), "omega": np.array(x.omega)}


def start_at(trajectory: Any, tau0: float):
    """The finite maneuver tau -> trajectory(tau0 + tau) (``Trajectory.starting_at``): a
    piecewise-polynomial trajectory cut at tau0, its first piece re-expanded about the cut."""
    if trajectory.kind != _core.TrajectoryKind.piecewise_polynomial or trajectory.periodic:
        raise ValueError("start_at needs a finite piecewise-polynomial trajectory")
    return trajectory.starting_at(float(tau0))


def _hover_phase(hover_time: float) -> List[Tuple[float, float, str]]:
    return [(0.0, hover_time, "hover")] if hover_time > 0.0 else []


# --- the scenarios ------------------------------------------------------------------------

_HOVER = Param(1.0, "s, hovering at p_d(0) before the switch to the maneuver", minimum=0.0)


def _circle_trajectory(p: Mapping[str, Any]):
    # p_d(0) = center + r [1, 0, 0] with phase 0: the paper's [0.25, 0, -1.0] m.
    start = np.array(p["start"], dtype=float)
    center = start - np.array([p["radius"], 0.0, 0.0])
    return _core.Trajectory.circle(center, p["radius"], p["speed"], 0.0, 0.0, int(p["direction"]))


_CIRCLE_PARAMS = {
    "start": Param((0.25, 0.0, -1.0), "m NED, p_d(0) (the paper's)", kind="vec3"),
    "radius": Param(0.25, "m, circle radius (the paper's)", positive=True),
    "speed": Param(0.1, "m/s, reference speed (the paper's)", positive=True),
    "direction": Param(1, "+1 north to east (clockwise from above), -1 the other way",
                       kind="int", choices=(1, -1)),
    "hover_time": _HOVER,
}


def _build_hold_circle(p: Dict[str, Any]) -> Setup:
    traj = _circle_trajectory(p)
    start = p["hover_time"]
    release = start + p["hold_time"]
    # The hand closes on the hovering vehicle at t = 0 (it is at rest at p_d(0)), the task
    # switches to the circle while it is held, and the hand opens at `release`. The hand
    # model (stiffness, damping, force limit) is the simulator's default human grip.
    hold = _core.Hold(start=0.0, end=release)
    return Setup(trajectory=traj, duration=release + p["after_release"], disturbances=[hold],
                 controller_start=start, t_eval=release,
                 phases=_hover_phase(start) + [(start, release, "held")],
                 controller_options={"max_thrust": p["max_thrust"]})


def _build_circle(p: Dict[str, Any]) -> Setup:
    traj = _circle_trajectory(p)
    start = p["hover_time"]
    return Setup(trajectory=traj, duration=start + p["laps"] * trajectory_duration(traj),
                 disturbances=[], controller_start=start, t_eval=start,
                 phases=_hover_phase(start))


# The paper's setup capped the commanded thrust: 'the thrust increases and saturates at the
# value of 0.31 N' (Sec. IV). Both controllers get the same cap.
_PAPER_MAX_THRUST = Param(0.31, "N, commanded-thrust ceiling of the paper's setup (Sec. IV)",
                          positive=True)


# The paper gives only the start [0.5, 0, -1.0] m, the speed 0.2 m/s and psi_d = 0; the
# geometry is ours: 0.6 m toward -x (south, back across the arena), a 90 degree right turn
# with a 0.15 m corner, 0.6 m toward -y (west), stopping in 0.5 s. The legs are long
# enough that the thread is taut for most of the maneuver, as in the paper ("drags the
# payload during all its motion").
_TURN_PARAMS = {
    "start": Param((0.5, 0.0, -1.0), "m NED, p_d(0) (the paper's)", kind="vec3"),
    "speed": Param(0.2, "m/s, reference speed (the paper's)", positive=True),
    "heading": Param(math.pi, "rad from north, direction of the first leg"),
    "turn_angle": Param(math.pi / 2, "rad, +pi/2 = 90 degrees to the right seen from above"),
    "leg_in": Param(0.6, "m, start to the corner vertex", positive=True),
    "leg_out": Param(0.6, "m, corner vertex to the end", positive=True),
    "corner_radius": Param(0.15, "m, about the radius of the rounded corner", positive=True),
    "ramp_time": Param(0.5, "s, slow-down to rest at the end", positive=True),
    "settle": Param(3.0, "s, flown after the maneuver's end", minimum=0.0),
    "hover_time": _HOVER,
}


def _turn_trajectory(p: Mapping[str, Any]):
    # The paper's turn has "reference speed 0.2 m/s" from p_d(0), like its circle, so the
    # hovering vehicle starts with a 0.2 m/s velocity error under either controller (and
    # maneuver regulation needs no rule for a start at rest). The maneuver is
    # Trajectory.turn without its speed-up piece: it starts at p_d(0) at full speed and
    # ends at rest (a vehicle has to stop somewhere).
    start = np.array(p["start"], dtype=float)
    d1 = np.array([math.cos(p["heading"]), math.sin(p["heading"]), 0.0])
    ramp_length = 0.5 * p["speed"] * p["ramp_time"]
    full = _core.Trajectory.turn(start - ramp_length * d1, p["heading"], p["turn_angle"],
                                 p["speed"], p["leg_in"] + ramp_length, p["leg_out"],
                                 p["corner_radius"], p["ramp_time"], 0.0)
    return start_at(full, p["ramp_time"])


def _build_turn(p: Dict[str, Any], disturbances: Optional[list] = None) -> Setup:
    traj = _turn_trajectory(p)
    start = p["hover_time"]
    return Setup(trajectory=traj, duration=start + trajectory_duration(traj) + p["settle"],
                 disturbances=list(disturbances or []), controller_start=start, t_eval=start,
                 phases=_hover_phase(start))


def _build_payload_turn(p: Dict[str, Any]) -> Setup:
    # A small cardboard box (5 g) on the floor right below p_d(0), on a nylon thread a
    # little longer than the 1 m height, so it is slack while hovering (the paper: "no
    # traction through the cable during this phase") and goes taut after
    # sqrt(L^2 - h^2) = 0.32 m of the first leg. Cardboard on a floor slides with a
    # Coulomb coefficient of about 0.4. Dragged at a thread angle a from the vertical, the
    # tension is T = mu m g / (sin a + mu cos a) = 0.03 N: a horizontal pull of 0.3 m/s^2
    # and a vertical one of 0.9 m/s^2 on the 29 g vehicle, a load a Crazyflie can carry.
    box = _core.Payload(mass=p["box_mass"], friction_coefficient=p["friction"],
                        thread_length=p["thread_length"])
    return _build_turn(p, [box])


_PAYLOAD_PARAMS = dict(_TURN_PARAMS)
_PAYLOAD_PARAMS.update({
    "box_mass": Param(0.005, "kg, the box on the floor", positive=True),
    "friction": Param(0.4, "Coulomb friction coefficient of the box on the floor", minimum=0.0),
    "thread_length": Param(1.05, "m, nylon thread (> the 1 m height: slack at the start)",
                           positive=True),
})


def _figure8_trajectory(p: Mapping[str, Any]):
    path = p["file"] or os.path.join(DATA_DIR, "figure8.csv")
    full = _core.Trajectory.from_crazyswarm_csv(path, np.array(p["offset"], dtype=float))
    # The file starts at rest and ends at rest where it started. Arriving there with a lag,
    # a vehicle is as close to the curve's start (speeding up along the same line) as to
    # its end (slowing down); pi alone would take the start and fly a second lap, and the
    # controller's max_rewind keeps it on the end. start_time > 0 enters the figure in
    # flight, on the reference at that time.
    return start_at(full, p["start_time"]) if p["start_time"] > 0.0 else full


def _build_figure8(p: Dict[str, Any]) -> Setup:
    traj = _figure8_trajectory(p)
    dist = []
    if p["wind_mean"] != (0.0, 0.0, 0.0) or p["gust"] > 0.0:
        dist.append(_core.Wind(mean=np.array(p["wind_mean"]), gust_intensity=p["gust"],
                               seed=int(p["seed"])))
    return Setup(trajectory=traj, duration=trajectory_duration(traj) + p["settle"],
                 disturbances=dist, controller_start=0.0, t_eval=0.0,
                 initial_state="reference")


_FIGURE8_PARAMS = {
    "file": Param("", "Crazyswarm CSV (empty: the bundled Crazyswarm2 figure8.csv)", kind="str"),
    "offset": Param((0.0, 0.0, -1.0), "m NED added to the file's curve (1 m altitude)",
                    kind="vec3"),
    "start_time": Param(0.0, "s into the file where the vehicle enters the figure8, on the "
                        "reference (0: hovering at its start)", minimum=0.0),
    # An indoor breeze: a room fan a few metres away gives 1-2 m/s; turbulence of a few
    # tenths of a m/s.
    "wind_mean": Param((1.0, 0.0, 0.0), "m/s NED, mean air velocity", kind="vec3"),
    "gust": Param(0.3, "m/s, std of the turbulent part of the wind", minimum=0.0),
    "seed": Param(1, "seed of the turbulence", kind="int", minimum=0),
    "settle": Param(2.0, "s, flown after the maneuver's end", minimum=0.0),
}

# Steady wind relative to the maneuver's first heading (the direction of p_d(1 s) - p_d(0)):
# head = against it, tail = with it, cross = 90 degrees to its right (seen from above). On a
# circle every direction is met once a lap; the start fixes which one is met first.
WIND_DIRECTIONS: Tuple[str, ...] = ("head", "tail", "cross")
WIND_SPEEDS: Tuple[float, ...] = (0.5, 1.0, 1.5)  # m/s, the table's (tools/disturbance_table.py)


def steady_wind(trajectory: Any, direction: str, speed: float):
    """A Wind of `speed` m/s from `direction` (head, tail, cross) of the trajectory's first
    heading, no gusts; it acts through the simulator's rotor drag."""
    if direction not in WIND_DIRECTIONS:
        raise ValueError(f"wind direction must be one of {WIND_DIRECTIONS}, got {direction!r}")
    states = np.asarray(trajectory.states(np.array([0.0, min(1.0, trajectory_duration(trajectory))])))
    heading = states[1, :2] - states[0, :2]
    heading = heading / np.linalg.norm(heading)
    right = np.array([-heading[1], heading[0]])  # NED: x north, y east; right of north is east
    air = {"head": -heading, "tail": heading, "cross": right}[direction]
    return _core.Wind(mean=np.array([air[0] * speed, air[1] * speed, 0.0]))


def _wind_params(direction: str) -> Dict[str, Param]:
    return {"wind_speed": Param(1.0, f"m/s, steady {direction} wind (0.5, 1, 1.5 in the table)",
                                minimum=0.0)}


def _build_circle_wind(direction: str):
    def build(p: Dict[str, Any]) -> Setup:
        setup = _build_circle(p)
        if p["wind_speed"] > 0.0:
            setup.disturbances = [steady_wind(setup.trajectory, direction, p["wind_speed"])]
        return setup
    return build


def _build_figure8_wind(direction: str):
    def build(p: Dict[str, Any]) -> Setup:
        setup = _build_figure8({**p, "wind_mean": (0.0, 0.0, 0.0), "gust": 0.0})
        if p["wind_speed"] > 0.0:
            setup.disturbances = [steady_wind(setup.trajectory, direction, p["wind_speed"])]
        return setup
    return build


_FIGURE8_STEADY_PARAMS = {k: v for k, v in _FIGURE8_PARAMS.items()
                          if k not in ("wind_mean", "gust", "seed")}

SCENARIOS: Dict[str, Scenario] = {}



def register(scenario: Scenario) -> Scenario:
    """Add a scenario to SCENARIOS (the command line lists and runs them by name)."""
    SCENARIOS[scenario.name] = scenario
    return scenario


register(Scenario(
    name="hold-circle",
    description="Paper Fig. 2: circle r = 0.25 m at 0.1 m/s from [0.25, 0, -1] m; the vehicle "
                "is held by a hand while the task switches to the circle, released after "
                "hold_time",
    params={**_CIRCLE_PARAMS,
            "hold_time": Param(5.0, "s, held after the switch to the circle", minimum=0.0),
            "max_thrust": _PAPER_MAX_THRUST,
            "after_release": Param(10.0, "s, flown after the release", positive=True)},
    builder=_build_hold_circle, layout="hold"))

register(Scenario(
    name="payload-turn",
    description="Paper Fig. 3: a 90 degree turn at 0.2 m/s from [0.5, 0, -1] m dragging a 5 g "
                "box on a 1.05 m nylon thread",
    params=_PAYLOAD_PARAMS, builder=_build_payload_turn, layout="payload"))

register(Scenario(
    name="figure8",
    description="The Crazyswarm2 figure8 at 1 m altitude in a 1 m/s breeze with 0.3 m/s gusts",
    params=_FIGURE8_PARAMS, builder=_build_figure8))

register(Scenario(
    name="circle",
    description="The hold-circle maneuver without the hand (one lap)",
    params={**_CIRCLE_PARAMS, "laps": Param(1.0, "number of laps flown", positive=True)},
    builder=_build_circle))

register(Scenario(
    name="turn",
    description="The payload-turn maneuver without the payload",
    params=_TURN_PARAMS, builder=lambda p: _build_turn(p), layout="payload"))


for _direction in WIND_DIRECTIONS:
    register(Scenario(
        name=f"circle-{_direction}-wind",
        description=f"The circle (two laps) in a steady {_direction} wind (relative to its "
                    f"first heading), with rotor drag",
        params={**_CIRCLE_PARAMS, "laps": Param(2.0, "number of laps flown", positive=True),
                **_wind_params(_direction)},
        builder=_build_circle_wind(_direction)))
    register(Scenario(
        name=f"figure8-{_direction}-wind",
        description=f"The Crazyswarm2 figure8 in a steady {_direction} wind (relative to its "
                    f"first heading), no gusts, with rotor drag",
        params={**_FIGURE8_STEADY_PARAMS, **_wind_params(_direction)},
        builder=_build_figure8_wind(_direction)))

# A box twice the paper's: its horizontal pull while sliding (mu m g sin a / (sin a + mu cos a),
# a = acos(1 / 1.05) the thread's angle) is 17 mN, below the 22 mN along-path bound of the
# default disturbance rejection (ControllerConfig.along_path_limit 0.75 m/s^2 on 29 g).
register(Scenario(
    name="payload-turn-heavy",
    description="payload-turn with a 10 g box (twice the paper's)",
    params={**_PAYLOAD_PARAMS, "box_mass": Param(0.010, "kg, the box on the floor", positive=True)},
    builder=_build_payload_turn, layout="payload"))


def get_scenario(name: Union[str, Scenario]) -> Scenario:
    if isinstance(name, Scenario):
        return name
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; expected one of: {', '.join(SCENARIOS)}")
    return SCENARIOS[name]


def trajectory_scenario(trajectory: Any, name: str = "trajectory", *, hover_time: float = 1.0,
                        settle: float = 2.0, disturbances: Sequence[Any] = ()) -> Scenario:
    """A scenario around any Trajectory (e.g. a Crazyswarm CSV): hover, fly it, settle."""

    def build(p: Dict[str, Any]) -> Setup:
        start = p["hover_time"]
        tail = 0.0 if trajectory_periodic(trajectory) else p["settle"]
        return Setup(trajectory=trajectory, duration=start + trajectory_duration(trajectory) + tail,
                     disturbances=list(disturbances), controller_start=start, t_eval=start,
                     phases=_hover_phase(start))

    return Scenario(name=name, description=f"the trajectory {name}",
                    params={"hover_time": dataclasses.replace(_HOVER, default=hover_time),
                            "settle": Param(settle, "s, flown after a finite maneuver's end",
                                            minimum=0.0)},
                    builder=build)


# --- running ------------------------------------------------------------------------------


@dataclass
class ScenarioResult:
    """One run: the log (dict of numpy arrays, keys of SimLog.as_dict()) and its metrics."""

    scenario: Scenario
    controller: str
    params: Dict[str, Any]
    setup: Setup
    simlog: Any  # manreg_core.SimLog (to_npz / to_csv)
    log: Dict[str, np.ndarray]
    path: np.ndarray  # the desired geometric path, polyline (m, 3)
    metrics: Dict[str, Any]
    vehicle: Any
    gains: Any
    sim_config: Any  # the SimulatorConfig of the run
    thrust_limit: float = math.inf  # N, the commanded-thrust limit the controller applied

    @property
    def crashed(self) -> bool:
        return bool(self.metrics["crashed"])

    def row(self) -> Dict[str, Any]:
        """scenario, controller and the metrics, for tables."""
        return {"scenario": self.scenario.name, "controller": self.controller, **self.metrics}


def _sim_config(sim: Union[None, Mapping[str, Any], Any], controller_start: float):
    """A fresh SimulatorConfig: the defaults, or a copy of `sim` (a SimulatorConfig or a dict
    of its fields), with the scenario's controller_start."""
    # Logged at 500 Hz, the attitude loop's rate (every command change is seen); a
    # SimulatorConfig passed in keeps its own log_decimation.
    cfg = _core.SimulatorConfig(log_decimation=DEFAULT_LOG_DECIMATION)
    names = _core.SimulatorConfig.fields()
    if sim is None:
        items: Mapping[str, Any] = {}
    elif isinstance(sim, Mapping):
        items = sim
    else:
        items = {k: getattr(sim, k) for k in names}
    for key, value in items.items():
        if key not in names:
            raise ValueError(f"SimulatorConfig has no field {key!r}")
        setattr(cfg, key, value)
    cfg.controller_start = float(controller_start)
    return cfg


def run_scenario(scenario: Union[str, Scenario], controller: str = "maneuver-regulation", *,
                 disturbances: Optional[Sequence[Any]] = None,
                 duration: Optional[float] = None,
                 initial_state: Union[None, str, Mapping[str, Any]] = None,
                 gains: Any = None, vehicle: Any = None, true_vehicle: Any = None,
                 sim: Union[None, Mapping[str, Any], Any] = None,
                 controller_options: Optional[Mapping[str, Any]] = None,
                 path_spacing: float = 0.005,
                 **params: Any) -> ScenarioResult:
    """Fly a scenario with one controller and measure it.

    scenario: a name in SCENARIOS or a Scenario. controller: "tracking" or
    "maneuver-regulation". disturbances: replaces the scenario's own list ([] flies
    undisturbed). duration: replaces the scenario's length (s). initial_state: None (the
    scenario's: hovering at rest at p_d(0)), "reference" (exactly on z_d(0) with the
    reference attitude, by flatness) or a dict with p, v, R, omega. gains, vehicle:
    default ``Gains()``, ``VehicleParams()``, the same for both controllers. true_vehicle:
    the simulated vehicle if it differs from the controller's. sim: SimulatorConfig or a
    dict of its fields (copied; controller_start is the scenario's; a dict's
    log_decimation defaults to 2, 500 Hz). controller_options: other ControllerConfig
    fields (max_thrust, rest_speed, integral_limit, ...), the same for both controllers.
    Other keyword arguments are the scenario's parameters.
    """
    scen = get_scenario(scenario)
    name = controller_name(controller)
    values = scen.resolve(params)
    setup = scen.builder(values)
    if disturbances is not None:
        setup.disturbances = list(disturbances)
    if duration is not None:
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration must be finite and > 0, got {duration}")
        setup.duration = float(duration)
    gains = _core.Gains() if gains is None else gains
    vehicle = _core.VehicleParams() if vehicle is None else vehicle
    config = _core.ControllerConfig(vehicle=vehicle, gains=gains, time_source=time_source(name))
    for key, value in {**setup.controller_options, **(controller_options or {})}.items():
        if key in ("vehicle", "gains", "time_source") or key not in config.fields():
            raise ValueError(f"ControllerConfig has no option {key!r} (vehicle, gains and "
                             f"time_source are set by run_scenario)")
        setattr(config, key, value)
    config.validate()

    chosen = setup.initial_state if initial_state is None else initial_state
    if isinstance(chosen, str):
        if chosen == "reference":
            state = reference_state(setup.trajectory, vehicle, 0.0)
        elif chosen == "hover":
            state = None
        else:
            raise ValueError(f"initial_state must be 'reference', 'hover', a dict or None, "
                             f"got {chosen!r}")
    elif chosen is not None:
        state = {k: np.asarray(v, dtype=float) for k, v in chosen.items()}
    else:
        state = None
    setup.initial_state = state

    sim_config = _sim_config(sim, setup.controller_start)
    check_log_size(setup.duration, sim_config)
    simulator = _core.Simulator(setup.trajectory, config, sim_config, list(setup.disturbances),
                                true_vehicle)
    if state is None:
        simulator.reset()
    else:
        simulator.reset(state)
    simlog = simulator.run(setup.duration)
    log = {k: np.asarray(v) for k, v in simlog.as_dict().items()}
    path = trajectory_path(setup.trajectory, path_spacing)
    m = _metrics.flight_metrics(log, path, t_eval=setup.t_eval, crashed=bool(simlog.crashed),
                                crash_time=float(simlog.crash_time),
                                crash_reason=str(simlog.crash_reason))
    return ScenarioResult(scenario=scen, controller=name, params=values, setup=setup,
                          simlog=simlog, log=log, path=path, metrics=m, vehicle=vehicle,
                          gains=gains, sim_config=sim_config,
                          thrust_limit=float(config.max_thrust or vehicle.thrust_max))


def run_both(scenario: Union[str, Scenario], **kwargs: Any) -> Dict[str, ScenarioResult]:
    """The scenario with each controller, same everything else: {controller: result}."""
    return {c: run_scenario(scenario, c, **kwargs) for c in CONTROLLERS}


def config_dict(config: Any) -> Dict[str, Any]:
    """The fields of a bound configuration struct (``fields()``, in order) as plain values:
    arrays as lists, enums by name, nested structs as dicts."""
    out: Dict[str, Any] = {}
    for key in type(config).fields():
        value = getattr(config, key)
        if hasattr(type(value), "fields"):
            value = config_dict(value)
        elif isinstance(value, np.ndarray):
            value = value.astype(float).tolist()
        elif isinstance(value, enum.Enum):
            value = value.name
        out[key] = value
    return out


def gains_dict(gains: Any) -> Dict[str, Any]:
    return config_dict(gains)


def simulator_dict(config: Any) -> Dict[str, Any]:
    return config_dict(config)


def vehicle_dict(vehicle: Any) -> Dict[str, Any]:
    return config_dict(vehicle)
