"""The ``manreg`` command: the paper's experiments and any other simulation.

Exit codes: 0 success (a crashed vehicle is a result, reported in the table, not an
error), 1 a runtime failure (unreadable or malformed file, a failed simulation or
write), 2 a usage error (bad argument; the message names it).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence, Tuple

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2

PAPER_EPILOG = """\
example:
  manreg paper                         # figures, metrics.csv and metrics.json in ./manreg-out
  manreg paper --out results --hold-time 3 --format pdf
"""

SIMULATE_EPILOG = """\
examples:
  manreg simulate --scenario hold-circle --set hold_time=3
  manreg simulate --scenario figure8 --controller maneuver-regulation \\
      --disturbance wind:mean=1.5,0,0,gust=0.5,seed=2
  manreg simulate --trajectory my.csv --offset 0,0,-1.2 --start-time 1 --controller both \\
      --disturbance payload:mass=0.005,length=1.3 --disturbance mismatch:mass_scale=1.1
  manreg simulate --scenario circle --gain kp=10,10,30 --set sim.latency=0.01

disturbance specs (NED, SI; vectors as x,y,z; several --disturbance add up):
  hold:start=S,end=S[,point=X,Y,Z,stiffness=N/m,damping=N s/m,angular_damping=N m s,force_limit=N]
  wind:mean=X,Y,Z[,gust=M/S,length_scale=M,seed=N,drag=N s/m]
  payload:mass=KG[,friction=MU,length=M,box=X,Y,Z,floor=M]
  mismatch:[mass_scale=K,thrust_scale=K,attitude_bias=R,P,Y]
  none                                  (fly without the scenario's disturbances)
--set NAME=VALUE sets a scenario parameter (see `manreg list`), sim.FIELD=VALUE a
SimulatorConfig field (controller_start is the scenario's), vehicle.FIELD=VALUE a
VehicleParams field (the same vehicle for both controllers and for the physics),
controller.FIELD=VALUE a ControllerConfig option for both controllers (max_thrust,
rest_speed, integral_limit, project_with_integral), e.g. controller.max_thrust=0.31,
the thrust ceiling the paper reports.
"""

MAIN_EPILOG = """\
examples:
  manreg paper                     # the paper's two experiments, both controllers
  manreg simulate --scenario figure8 --controller both
  manreg list                      # scenarios and their parameters
"""


class UsageError(Exception):
    """A bad argument found after parsing: exit code 2."""


# --- argument types -----------------------------------------------------------------------


def _float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _positive(text: str) -> float:
    v = _float(text)
    if v <= 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return v


def _nonnegative(text: str) -> float:
    v = _float(text)
    if v < 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


def _gap(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or inf, got {text!r}") from None
    if not v >= 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0 (inf: no check), got {text!r}")
    return v


def _vec3(text: str) -> Tuple[float, float, float]:
    parts = [p for p in text.replace(" ", "").split(",") if p != ""]
    try:
        vec = tuple(float(p) for p in parts)
    except ValueError:
        vec = ()
    if len(vec) != 3 or not all(math.isfinite(v) for v in vec):
        raise argparse.ArgumentTypeError(f"expected three numbers x,y,z, got {text!r}")
    return vec  # type: ignore[return-value]


def _assignment(text: str) -> Tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    key = key.strip()
    if not key or not value.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    return key, value.strip()


def _controller(text: str) -> str:
    from .scenarios import controller_name

    if text.strip().lower() == "both":
        return "both"
    try:
        return controller_name(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected tracking, maneuver-regulation or both, got {text!r}") from None


_DISTURBANCE_CLASSES = {"hold": "Hold", "wind": "Wind", "payload": "Payload",
                        "mismatch": "ModelMismatch"}
# Short names accepted beside the fields' own (the fields come from the class's fields()).
_DISTURBANCE_ALIASES: Dict[str, Dict[str, str]] = {
    "wind": {"gust": "gust_intensity", "drag": "drag_coefficient"},
    "payload": {"friction": "friction_coefficient", "mu": "friction_coefficient",
                "length": "thread_length", "box": "box_position", "floor": "floor_altitude"},
    "mismatch": {"mass": "mass_scale", "thrust": "thrust_scale", "bias": "attitude_bias"},
}


def _disturbance_keys(kind: str) -> Dict[str, Tuple[str, str]]:
    """{key or alias: (constructor keyword, value kind)} of a disturbance kind: its fields,
    kinds float, int, vec3 or optional_vec3 (None allowed) from their default values."""
    import numpy as np

    from . import _core

    cls = getattr(_core, _DISTURBANCE_CLASSES[kind])
    default = cls()
    kinds: Dict[str, str] = {}
    for name in cls.fields():
        value = getattr(default, name)
        kinds[name] = ("optional_vec3" if value is None else "vec3" if isinstance(value, np.ndarray)
                       else "int" if isinstance(value, int) else "float")
    keys = {name: (name, k) for name, k in kinds.items()}
    keys.update({alias: (name, kinds[name])
                 for alias, name in _DISTURBANCE_ALIASES.get(kind, {}).items()})
    return keys


@dataclass(frozen=True)
class DisturbanceSpec:
    """A parsed --disturbance: the kind and the constructor's keyword arguments."""

    text: str
    kind: str
    kwargs: Tuple[Tuple[str, Any], ...]

    def build(self):
        from . import _core

        cls = getattr(_core, _DISTURBANCE_CLASSES[self.kind])
        try:
            return cls(**dict(self.kwargs))
        except (ValueError, TypeError) as e:
            raise UsageError(f"argument --disturbance {self.text!r}: {e}") from None


def parse_disturbance(text: str) -> Optional[DisturbanceSpec]:
    """KIND[:key=value,...] -> DisturbanceSpec; "none" -> None. Vectors continue over commas
    (``mean=1,0,0,gust=0.3``)."""
    raw = text.strip()
    kind, _, rest = raw.partition(":")
    kind = kind.strip().lower()
    if kind == "none":
        if rest.strip():
            raise argparse.ArgumentTypeError(f"'none' takes no parameters, got {text!r}")
        return None
    if kind not in _DISTURBANCE_CLASSES:
        raise argparse.ArgumentTypeError(
            f"unknown disturbance {kind!r} in {text!r}; expected one of: "
            f"{', '.join(list(_DISTURBANCE_CLASSES) + ['none'])}")
    keys = _disturbance_keys(kind)
    items: List[List[str]] = []  # [key, value parts...]
    for token in [t.strip() for t in rest.split(",")] if rest.strip() else []:
        if "=" in token:
            key, value = token.split("=", 1)
            items.append([key.strip().lower(), value.strip()])
        elif items and token:
            items[-1].append(token)
        else:
            raise argparse.ArgumentTypeError(f"expected key=value in {text!r}, got {token!r}")
    kwargs: Dict[str, Any] = {}
    for key, *values in items:
        if key not in keys:
            names = sorted({k for k in keys})
            raise argparse.ArgumentTypeError(
                f"{kind} has no parameter {key!r} in {text!r}; known: {', '.join(names)}")
        name, vkind = keys[key]
        joined = ",".join(values)
        try:
            if vkind in ("vec3", "optional_vec3"):
                if joined.lower() == "none" and vkind == "optional_vec3":
                    value: Any = None
                else:
                    value = _vec3(joined)
            elif len(values) != 1:
                raise argparse.ArgumentTypeError("expected one number")
            elif vkind == "int":
                f = float(values[0])
                if not f.is_integer():
                    raise ValueError
                value = int(f)
            else:
                value = _float(values[0])
        except (argparse.ArgumentTypeError, ValueError):
            raise argparse.ArgumentTypeError(
                f"bad value for {kind} {key} in {text!r}: {joined!r}") from None
        kwargs[name] = value
    return DisturbanceSpec(text=raw, kind=kind, kwargs=tuple(kwargs.items()))


def _disturbance(text: str):
    return parse_disturbance(text)


# --- parser -------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def __init__(self, *a, **kw):
        kw.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*a, **kw)


def _version() -> str:
    try:
        from . import __version__
    except ImportError:  # pragma: no cover - the compiled core is missing
        __version__ = "unknown"
    return f"manreg {__version__}"


def _add_output(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR", default="manreg-out",
                   help="output folder, created if needed (default: ./manreg-out)")
    p.add_argument("--format", choices=("png", "pdf", "svg"), default="png",
                   help="figure file format (default: png)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="print only errors")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="manreg", description="Trajectory tracking vs maneuver regulation on a "
                     "simulated Crazyflie (Spedicato, Franchi, Notarstefano).",
                     epilog=MAIN_EPILOG)
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    paper = sub.add_parser("paper", help="run the paper's two experiments with both controllers",
                           description="The paper's experiments (hold-circle: Fig. 2, "
                           "payload-turn: Fig. 3), each flown by trajectory tracking and by "
                           "maneuver regulation with the same Crazyflie gains. Writes the "
                           "figures, metrics.csv and metrics.json and prints the table.",
                           epilog=PAPER_EPILOG)
    _add_output(paper)
    paper.add_argument("--hold-time", metavar="S", type=_nonnegative, default=None,
                       help="seconds the vehicle is held after the switch (default: 5)")
    paper.add_argument("--save-logs", action="store_true",
                       help="also write each run's log (npz) into DIR/logs")

    sim = sub.add_parser("simulate", help="any scenario or trajectory file, controller and "
                         "disturbances", description="Fly one scenario or a Crazyswarm "
                         "trajectory file and write the logs, figures and metrics.",
                         epilog=SIMULATE_EPILOG)
    src = sim.add_mutually_exclusive_group()
    src.add_argument("--scenario", metavar="NAME", default=None,
                     help="a named scenario (default: hold-circle; see `manreg list`)")
    src.add_argument("--trajectory", metavar="FILE.csv", default=None,
                     help="a Crazyswarm uav_trajectory CSV (z-up; converted to NED)")
    sim.add_argument("--offset", metavar="X,Y,Z", type=_vec3, default=(0.0, 0.0, -1.0),
                     help="NED shift of --trajectory (default: 0,0,-1 = 1 m altitude)")
    sim.add_argument("--max-gap", metavar="M", type=_gap, default=1e-3,
                     help="largest jump in position between two pieces of --trajectory, m "
                     "(default: 0.001; inf: load a discontinuous file anyway)")
    sim.add_argument("--start-time", metavar="S", type=_nonnegative, default=0.0,
                     help="enter --trajectory S seconds into it, in flight, on the reference "
                     "(default: 0, hover at its start)")
    sim.add_argument("--controller", type=_controller, default="both",
                     help="tracking, maneuver-regulation or both (default: both)")
    sim.add_argument("--duration", metavar="S", type=_positive, default=None,
                     help="simulated seconds (default: the scenario's)")
    sim.add_argument("--disturbance", metavar="SPEC", type=_disturbance, action="append",
                     default=None, help="replaces the scenario's disturbances; repeat to "
                     "combine; 'none' for none (specs below)")
    sim.add_argument("--gain", metavar="NAME=VALUE", type=_assignment, action="append",
                     default=[], help="kp, kd, ki (one value or x,y,z), kpsi; the same for "
                     "both controllers (default: Gains(), the Crazyflie firmware's)")
    sim.add_argument("--set", metavar="NAME=VALUE", type=_assignment, action="append",
                     default=[], dest="settings",
                     help="a scenario parameter, sim.FIELD, vehicle.FIELD or controller.FIELD")
    sim.add_argument("--initial", choices=("hover", "reference"), default=None,
                     help="start hovering at p_d(0) (default) or exactly on z_d(0)")
    sim.add_argument("--log-format", choices=("npz", "csv"), default="npz",
                     help="log file format (default: npz)")
    _add_output(sim)

    sub.add_parser("list", help="list the scenarios and their parameters",
                   description="The scenarios and their parameters with defaults.")
    from .crazyflie import commands as crazyflie_commands  # fly, emulate, compare (no cflib import)

    crazyflie_commands.add_parsers(sub, {"vec3": _vec3, "assignment": _assignment,
                                         "positive": _positive, "nonnegative": _nonnegative})
    from . import sweep as _sweep  # its parser and command live in sweep.py

    _sweep.add_parser(sub)
    return parser


# --- helpers ------------------------------------------------------------------------------


def _say(args, *lines: str) -> None:
    if not getattr(args, "quiet", False):
        for line in lines:
            print(line)


def _make_out(path: str) -> str:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise RuntimeError(f"--out {path!r}: cannot create the folder: {e.strerror or e}") from None
    if not os.access(path, os.W_OK):
        raise RuntimeError(f"--out {path!r}: the folder is not writable")
    return path


def _convert_like(current: Any, text: str, what: str) -> Any:
    import enum

    if isinstance(current, enum.Enum):  # e.g. controller.disturbance_rejection=paper
        names = [m.name for m in type(current)]
        if text not in names:
            raise UsageError(f"{what}: expected one of {', '.join(names)}, got {text!r}")
        return type(current)[text]
    if isinstance(current, bool):
        low = text.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise UsageError(f"{what}: expected true or false, got {text!r}")
    if isinstance(current, int):
        try:
            f = float(text)
        except ValueError:
            f = math.nan
        if not f.is_integer():
            raise UsageError(f"{what}: expected an integer, got {text!r}")
        return int(f)
    if isinstance(current, float):
        try:
            return float(text)
        except ValueError:
            raise UsageError(f"{what}: expected a number, got {text!r}") from None
    try:  # a vector
        import numpy as np

        n = len(np.asarray(current).reshape(-1))
        parts = [float(v) for v in text.split(",")]
        if len(parts) != n:
            raise ValueError
        return np.array(parts)
    except (TypeError, ValueError):
        raise UsageError(f"{what}: expected {len(current)} numbers separated by commas, "
                         f"got {text!r}") from None


def _gains(assignments: Sequence[Tuple[str, str]]):
    import numpy as np

    from . import _core

    gains = _core.Gains()
    names = _core.Gains.fields()
    for key, text in assignments:
        what = f"argument --gain {key}={text}"
        if key not in names:
            raise UsageError(f"{what}: unknown gain {key!r}; expected {', '.join(names[:-1])} "
                             f"or {names[-1]}")
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            raise UsageError(f"{what}: expected numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise UsageError(f"{what}: expected finite numbers")
        if isinstance(getattr(gains, key), float):  # a scalar gain (kpsi)
            if len(values) != 1:
                raise UsageError(f"{what}: {key} is one number")
            setattr(gains, key, values[0])
        else:
            if len(values) not in (1, 3):
                raise UsageError(f"{what}: expected one number or three (x,y,z)")
            setattr(gains, key, np.array(values * 3 if len(values) == 1 else values))
    try:
        gains.validate()
    except ValueError as e:
        raise UsageError(f"argument --gain: {e}") from None
    return gains


def _split_settings(scenario, settings: Sequence[Tuple[str, str]]):
    """--set values -> (scenario params, SimulatorConfig, VehicleParams, ControllerConfig
    options)."""
    from . import _core
    from .scenarios import DEFAULT_LOG_DECIMATION

    params: Dict[str, Any] = {}
    sim_cfg = _core.SimulatorConfig(log_decimation=DEFAULT_LOG_DECIMATION)
    vehicle = _core.VehicleParams()
    options: Dict[str, Any] = {}
    probe = _core.ControllerConfig()
    for key, text in settings:
        what = f"argument --set {key}={text}"
        if key.startswith("controller."):
            field = key.split(".", 1)[1]
            if field not in _controller_options(probe):
                raise UsageError(f"{what}: not a ControllerConfig option; known: "
                                 f"{', '.join(_controller_options(probe))}")
            try:
                setattr(probe, field, _convert_like(getattr(probe, field), text, what))
                probe.validate()
            except (AttributeError, TypeError, ValueError) as e:
                raise UsageError(f"{what}: {e}") from None
            options[field] = getattr(probe, field)
        elif key.startswith("sim.") or key.startswith("vehicle."):
            prefix, field = key.split(".", 1)
            target = sim_cfg if prefix == "sim" else vehicle
            if field not in type(target).fields():
                raise UsageError(f"{what}: {type(target).__name__} has no field {field!r}; known: "
                                 f"{', '.join(type(target).fields())}")
            try:
                setattr(target, field, _convert_like(getattr(target, field), text, what))
                target.validate()
            except (AttributeError, TypeError, ValueError) as e:
                raise UsageError(f"{what}: {e}") from None
        else:
            if key not in scenario.params:
                raise UsageError(f"{what}: scenario {scenario.name!r} has no parameter {key!r}; "
                                 f"known: {', '.join(sorted(scenario.params))} "
                                 f"(or sim.FIELD, vehicle.FIELD, controller.FIELD)")
            try:
                params[key] = scenario.params[key].convert(key, text)
            except ValueError as e:
                raise UsageError(f"{what}: {e}") from None
    return params, sim_cfg, vehicle, options


def _controller_options(config) -> List[str]:
    """The ControllerConfig fields --set controller.FIELD may change (not the ones that
    define the comparison: vehicle, gains, time source)."""
    return [k for k in type(config).fields()
            if k not in ("vehicle", "gains", "time_source", "projector")]


def _fmt(v: float, unit: str = "") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3g}{unit}"


def _verdict(name: str, res: Dict[str, Any]) -> List[str]:
    if "tracking" not in res or "maneuver-regulation" not in res:
        return []
    t, m = res["tracking"].metrics, res["maneuver-regulation"].metrics
    ratio = t["peak_speed"] / m["peak_speed"] if m["peak_speed"] > 0 else math.inf
    lines = [f"{name}: peak speed tracking {_fmt(t['peak_speed'], ' m/s')} vs maneuver "
             f"regulation {_fmt(m['peak_speed'], ' m/s')} ({ratio:.1f}x); largest distance from "
             f"the path {_fmt(t['max_path_distance'], ' m')} vs {_fmt(m['max_path_distance'], ' m')}"]
    for c, mm in (("tracking", t), ("maneuver regulation", m)):
        if mm["crashed"]:
            lines.append(f"{name}: {c} crashed ({mm['crash_reason']}) at t = {mm['crash_time']:.2f} s")
    return lines


def _write_figures(name: str, results: Dict[str, Any], out: str, fmt: str) -> List[str]:
    from . import plotting

    ordered = [results[c] for c in ("tracking", "maneuver-regulation") if c in results]
    files = []
    layout = ordered[0].scenario.layout
    path = os.path.join(out, f"{name}.{fmt}")
    files.append(plotting.save(plotting.figure_columns(ordered, title=name), path))
    if layout == "payload":
        for r in ordered:
            path = os.path.join(out, f"{name}_{r.controller}.{fmt}")
            files.append(plotting.save(plotting.figure_payload(r), path))
    return files


def _write_metrics(rows: List[Dict[str, Any]], out: str, setup: Dict[str, Any]) -> List[str]:
    from . import metrics

    csv_path = os.path.join(out, "metrics.csv")
    json_path = os.path.join(out, "metrics.json")
    metrics.write_csv(rows, csv_path)
    metrics.write_json({"setup": setup, "results": rows}, json_path)
    return [csv_path, json_path]


def _setup_info(results: Dict[str, Dict[str, Any]]) -> Dict[str, Any]:
    from . import scenarios

    first = next(iter(next(iter(results.values())).values()))
    return {
        "version": _version(),
        "gains": scenarios.gains_dict(first.gains),
        "vehicle": scenarios.vehicle_dict(first.vehicle),
        "scenarios": {name: {"description": next(iter(r.values())).scenario.description,
                             "parameters": next(iter(r.values())).params,
                             "simulator": scenarios.simulator_dict(next(iter(r.values())).sim_config)}
                      for name, r in results.items()},
    }


# --- commands -----------------------------------------------------------------------------


def cmd_paper(args) -> int:
    from . import metrics, scenarios

    started = time.perf_counter()
    params: Dict[str, Dict[str, Any]] = {"hold-circle": {}, "payload-turn": {}}
    if args.hold_time is not None:
        params["hold-circle"]["hold_time"] = args.hold_time
    out = _make_out(args.out)
    results: Dict[str, Dict[str, Any]] = {}
    for name, p in params.items():
        # The paper's law on the paper's model (no rotor drag): docs/paper reproduces.
        try:
            results[name] = scenarios.run_both(name, **scenarios.PAPER_SETUP, **p)
        except ValueError as e:  # a setting the run cannot take (too long for memory, ...)
            if args.hold_time is not None and name == "hold-circle":
                raise UsageError(f"argument --hold-time {args.hold_time:g}: {e}") from None
            raise
    rows = [r.row() for res in results.values() for r in res.values()]
    files = _write_metrics(rows, out, _setup_info(results))
    if args.save_logs:
        logs = _make_out(os.path.join(out, "logs"))
        for name, res in results.items():
            for c, r in res.items():
                path = os.path.join(logs, f"{name}_{c}.npz")
                r.simlog.to_npz(path)
                files.append(path)
    if not args.no_figures:
        for name, res in results.items():
            files += _write_figures(name, res, out, args.format)
    _say(args, metrics.format_table(rows), "")
    for name, res in results.items():
        _say(args, *_verdict(name, res))
    _say(args, "", f"wrote {len(files)} files to {out} in {time.perf_counter() - started:.1f} s:",
         *[f"  {f}" for f in files])
    return EXIT_OK


def _load_trajectory(path: str, offset, max_gap: float = 1e-3):
    import numpy as np

    from . import _core

    if not os.path.exists(path):
        raise RuntimeError(f"--trajectory {path!r}: no such file")
    if not os.path.isfile(path):
        raise RuntimeError(f"--trajectory {path!r}: not a file")
    try:
        with open(path, "r", encoding="utf-8") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as e:
        raise RuntimeError(f"--trajectory {path!r}: cannot read it: {e}") from None
    try:
        return _core.Trajectory.from_crazyswarm_text(text, np.array(offset, dtype=float), max_gap)
    except (ValueError, RuntimeError) as e:
        raise RuntimeError(f"--trajectory {path!r}: not a valid Crazyswarm trajectory: {e}") from None


def cmd_simulate(args) -> int:
    from . import metrics, scenarios

    started = time.perf_counter()
    if args.trajectory is not None:
        traj = _load_trajectory(args.trajectory, args.offset, args.max_gap)
        stem = os.path.splitext(os.path.basename(args.trajectory))[0] or "trajectory"
        if args.start_time > 0.0:
            try:
                traj = scenarios.start_at(traj, args.start_time)
            except ValueError as e:
                raise UsageError(f"argument --start-time: {e}") from None
            scenario = scenarios.trajectory_scenario(traj, name=stem, hover_time=0.0)
            if args.initial is None:
                args.initial = "reference"
        else:
            scenario = scenarios.trajectory_scenario(traj, name=stem)
    else:
        if args.start_time > 0.0:
            raise UsageError("argument --start-time: only with --trajectory")
        try:
            scenario = scenarios.get_scenario("hold-circle" if args.scenario is None
                                              else args.scenario)
        except ValueError as e:
            raise UsageError(f"argument --scenario: {e}") from None
    params, sim_cfg, vehicle, options = _split_settings(scenario, args.settings)
    gains = _gains(args.gain)
    disturbances = None
    if args.disturbance is not None:
        disturbances = [d.build() for d in args.disturbance if d is not None]
    controllers = scenarios.CONTROLLERS if args.controller == "both" else (args.controller,)
    try:
        scenario.builder(scenario.resolve(params))
    except ValueError as e:
        raise UsageError(f"argument --set: {e}") from None
    results: Dict[str, Any] = {}
    for c in controllers:
        try:
            results[c] = scenarios.run_scenario(scenario, c, disturbances=disturbances,
                                                duration=args.duration, initial_state=args.initial,
                                                gains=gains, vehicle=vehicle, sim=sim_cfg,
                                                controller_options=options, **params)
        except ValueError as e:  # the simulator rejected the configuration; it names the field
            raise UsageError(f"the simulator rejected the configuration: {e}") from None
    out = _make_out(args.out)
    files = []
    for c, r in results.items():
        path = os.path.join(out, f"{scenario.name}_{c}.{args.log_format}")
        (r.simlog.to_npz if args.log_format == "npz" else r.simlog.to_csv)(path)
        files.append(path)
    rows = [r.row() for r in results.values()]
    files += _write_metrics(rows, out, _setup_info({scenario.name: results}))
    if not args.no_figures:
        files += _write_figures(scenario.name, results, out, args.format)
    _say(args, metrics.format_table(rows), "", *_verdict(scenario.name, results))
    _say(args, f"wrote {len(files)} files to {out} in {time.perf_counter() - started:.1f} s:",
         *[f"  {f}" for f in files])
    return EXIT_OK


def cmd_list(args) -> int:
    from . import scenarios

    for name, s in scenarios.SCENARIOS.items():
        print(f"{name}: {s.description}")
        for key, p in s.params.items():
            if p.kind == "vec3":
                default = ",".join(f"{v:g}" for v in p.default)
            elif p.kind == "float":
                default = f"{p.default:.6g}"
            else:
                default = str(p.default) if p.default != "" else "''"
            print(f"    {key + ' = ' + default:<28} {p.help}")
        print()
    return EXIT_OK


def cmd_sweep(args) -> int:
    from . import sweep

    return sweep.cmd_sweep(args)


_COMMANDS = {"paper": cmd_paper, "simulate": cmd_simulate, "list": cmd_list, "sweep": cmd_sweep}
from .crazyflie.commands import COMMANDS as _CRAZYFLIE_COMMANDS  # noqa: E402

_COMMANDS.update(_CRAZYFLIE_COMMANDS)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``manreg`` and ``python -m manreg_core``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)  # exits with 2 and names the argument on usage errors
    sub = parser._subparsers._group_actions[0].choices[args.command]  # type: ignore[union-attr]
    try:
        return _COMMANDS[args.command](args)
    except UsageError as e:
        sub.print_usage(sys.stderr)
        print(f"{sub.prog}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("manreg: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `manreg list | head`: the reader left, not an error here
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAILURE
    except (RuntimeError, OSError, ValueError) as e:
        print(f"{sub.prog}: error: {e}", file=sys.stderr)
        return EXIT_FAILURE
    except MemoryError:  # the size estimate missed: still no traceback
        print(f"{sub.prog}: error: out of memory; shorten the run or log less often "
              f"(--set sim.log_decimation=N)", file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
