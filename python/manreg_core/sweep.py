"""Robustness sweeps: many flights over disturbances, time laws and trajectories.

A sweep is a design (a grid, or random points) over the parameters of PARAMETERS, crossed
with time laws, trajectories and seeds. Each cell is one flight, flown and measured in C++
(``_core.fly_batch``, the GIL released, no log kept); the table has one row per cell with
every metric ``manreg paper`` reports plus ``finished`` and ``finish_time``.

    >>> from manreg_core import sweep
    >>> spec = sweep.SweepSpec(trajectories=["hold-circle"], laws=["clock", "projection"],
    ...                        grid={"hold_time": [0.0, 5.0]}, seeds=[0])
    >>> table = sweep.run_sweep(spec)  # doctest: +SKIP

Results do not depend on how the sweep runs (threads, processes, a Dask cluster): each cell
is flown from its own parameters and seed, and the table is ordered by cell index. Finished
cells are appended to ``cells.jsonl`` in the output folder and kept, by a key of their
parameters, when an interrupted sweep is run again.
"""

from __future__ import annotations

import glob
import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from . import _core
from . import scenarios as _scenarios

# --- what a sweep can vary -----------------------------------------------------------------

TIME_LAWS: Dict[str, Any] = {
    "clock": _core.TimeSource.clock,
    "projection": _core.TimeSource.projection,
    "time_stretch": _core.TimeSource.time_stretch,
    "leash": _core.TimeSource.leash,
    "update_law": _core.TimeSource.update_law,
}


@dataclass(frozen=True)
class SweepParam:
    default: float
    help: str
    minimum: float = -math.inf
    maximum: float = math.inf
    integer: bool = False


PARAMETERS: Dict[str, SweepParam] = {
    "hold_time": SweepParam(0.0, "s, held by a hand after the switch to the maneuver", 0.0, 60.0),
    "wind_speed": SweepParam(0.0, "m/s, mean horizontal wind", 0.0, 20.0),
    "wind_direction": SweepParam(0.0, "deg from north, where the wind blows to", -360.0, 360.0),
    "gust": SweepParam(0.0, "m/s, std of the turbulent part of the wind", 0.0, 10.0),
    "payload_mass": SweepParam(0.0, "kg, a box dragged on a 1.05 m thread; 0 = none", 0.0, 0.02),
    "mass_scale": SweepParam(1.0, "true mass / the controller's", 0.5, 2.0),
    "thrust_scale": SweepParam(1.0, "true thrust / commanded", 0.5, 2.0),
    "latency": SweepParam(0.0, "s, mocap delay (rounded to the physics step, 2 ms by default)", 0.0, 0.2),
    "position_noise": SweepParam(0.0, "m, std of the mocap position", 0.0, 0.1),
    "velocity_noise": SweepParam(0.0, "m/s, std of the mocap velocity", 0.0, 1.0),
    "gain_scale": SweepParam(1.0, "factor on kp, kd, ki of the position loop", 0.3, 3.0),
    "max_thrust": SweepParam(0.0, "N, commanded-thrust ceiling; 0 = the scenario's", 0.0, 2.0),
    "leash_time": SweepParam(0.5, "s, the leash law's lead", 0.0, 10.0),
    "update_gain": SweepParam(10.0, "the update law's mu", 0.0, 1e4),
    "stretch_xy_error_max": SweepParam(2.0, "m, the PX4 law's horizontal error limit", 0.0, 100.0),
    # The time laws are compared on the paper's inner law and model by default; 1 flies the
    # library's defaults (the disturbance observer, rotor drag in the simulator).
    "observer": SweepParam(0.0, "1 = the disturbance-observer law, 0 = the paper's law", 0.0, 1.0, True),
    "rotor_drag": SweepParam(0.0, "1 = rotor drag in the simulator, 0 = none (the paper's model)",
                             0.0, 1.0, True),
}

ANALYTIC_TRAJECTORIES = ("hold-circle", "circle", "figure8", "turn", "payload-turn")
CRAZYSWARM_PREFIX = "cs:"
DEFAULT_DATA_DIR_CANDIDATES = (  # a source checkout: beside the package, or the working folder
    os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tests", "data", "crazyswarm"),
    os.path.join("tests", "data", "crazyswarm"),
)
METRIC_COLUMNS = ("peak_speed", "max_path_distance", "mean_path_distance", "thrust_saturated_time",
                  "command_saturated_time", "motor_saturated_time", "tilt_saturated_time",
                  "crashed", "crash_time", "crash_reason", "reconverge_time", "cruise_speed_ratio",
                  "final_speed", "final_reference_speed", "peak_thrust", "peak_tilt", "duration",
                  "finished", "finish_time", "final_tau")


class SweepError(ValueError):
    """A bad sweep specification (unknown name, empty range, wrong type, no scheduler)."""


def default_data_dir() -> Optional[str]:
    """The bundled Crazyswarm folder when this is a source checkout, else None."""
    env = os.environ.get("MANREG_DATA_DIR")
    if env:
        return env
    for d in DEFAULT_DATA_DIR_CANDIDATES:
        if os.path.isdir(d):
            return os.path.normpath(d)
    return None


_FILES: Dict[str, Any] = {}
_LOAD_ERRORS: Dict[str, str] = {}


def _load_file(path: str):
    """The Trajectory of a Crazyswarm file at 1 m altitude, or None when it does not load."""
    if path not in _FILES and path not in _LOAD_ERRORS:
        try:
            _FILES[path] = _core.Trajectory.from_crazyswarm_csv(path, np.array([0.0, 0.0, -1.0]))
        except ValueError as e:
            _LOAD_ERRORS[path] = str(e)
    return _FILES.get(path)


def crazyswarm_files(data_dir: Optional[str]) -> List[str]:
    """Sorted Crazyswarm CSV files of a folder."""
    if not data_dir:
        return []
    return sorted(f for f in glob.glob(os.path.join(data_dir, "*.csv")))


# --- the design ----------------------------------------------------------------------------


@dataclass
class SweepSpec:
    """What to fly. grid: {parameter: values} crossed; random: {parameter: (lo, hi)} drawn
    `samples` times (numpy's PCG64 seeded with `design_seed`); fixed: {parameter: value}.
    trajectories: names of ANALYTIC_TRAJECTORIES, "cs:<file stem>" or "cs:*" (every file of
    data_dir). laws: names of TIME_LAWS. seeds: the noise and turbulence seeds."""

    trajectories: Sequence[str] = ("hold-circle",)
    laws: Sequence[str] = ("clock", "projection")
    grid: Mapping[str, Sequence[float]] = field(default_factory=dict)
    random: Mapping[str, Tuple[float, float]] = field(default_factory=dict)
    samples: int = 0
    design_seed: int = 0
    fixed: Mapping[str, float] = field(default_factory=dict)
    seeds: Sequence[int] = (0,)
    data_dir: Optional[str] = None
    duration: Optional[float] = None  # s, replaces the scenario's
    # Hz. 500 (the attitude loop's rate) by default: RK4 at 2 ms matches the 1 kHz of
    # `manreg paper` (docs/sweep.md) at three quarters of the cost; a seed's gusts are the same path.
    physics_rate: float = 500.0
    metrics_rate: float = 500.0  # Hz, samples measured (500: the SimLog rows of manreg paper)


def _check_value(name: str, value: Any) -> float:
    if name not in PARAMETERS:
        raise SweepError(f"unknown sweep parameter {name!r}; known: {', '.join(sorted(PARAMETERS))}")
    p = PARAMETERS[name]
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise SweepError(f"sweep parameter {name}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < p.minimum or v > p.maximum:
        raise SweepError(f"sweep parameter {name}: {value!r} is outside [{p.minimum:g}, {p.maximum:g}]")
    return v


def _values(name: str, values: Any) -> List[float]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise SweepError(f"sweep parameter {name}: expected a list of numbers, got {values!r}")
    out = [_check_value(name, v) for v in values]
    if not out:
        raise SweepError(f"sweep parameter {name}: empty range")
    return out


def _trajectory_names(spec: SweepSpec) -> List[str]:
    names: List[str] = []
    if isinstance(spec.trajectories, str) or not spec.trajectories:
        raise SweepError(f"trajectories: expected a non-empty list of names, got {spec.trajectories!r}")
    files = None
    for t in spec.trajectories:
        if not isinstance(t, str):
            raise SweepError(f"trajectories: expected names, got {t!r}")
        if t in ANALYTIC_TRAJECTORIES:
            names.append(t)
        elif t.startswith(CRAZYSWARM_PREFIX):
            if files is None:
                files = {os.path.splitext(os.path.basename(f))[0]: f for f in crazyswarm_files(spec.data_dir)}
                if not files:
                    raise SweepError(f"trajectory {t!r}: no Crazyswarm files in data folder "
                                     f"{spec.data_dir!r} (use --data DIR)")
            stem = t[len(CRAZYSWARM_PREFIX):]
            if stem == "*":  # every file that loads (a few have jumps between pieces)
                names += [CRAZYSWARM_PREFIX + s for s in sorted(files) if _load_file(files[s]) is not None]
            elif stem in files:
                if _load_file(files[stem]) is None:
                    raise SweepError(f"trajectory {t!r}: {_LOAD_ERRORS[files[stem]]}")
                names.append(t)
            else:
                raise SweepError(f"trajectory {t!r}: no file {stem}.csv in {spec.data_dir!r}")
        else:
            raise SweepError(f"unknown trajectory {t!r}; expected one of {', '.join(ANALYTIC_TRAJECTORIES)}"
                             f" or {CRAZYSWARM_PREFIX}<file stem> / {CRAZYSWARM_PREFIX}*")
    return names


def cells(spec: SweepSpec) -> List[Dict[str, Any]]:
    """Every cell of the design, in its deterministic order; SweepError for a bad spec."""
    laws = list(spec.laws)
    if isinstance(spec.laws, str) or not laws:
        raise SweepError(f"laws: expected a non-empty list of time laws, got {spec.laws!r}")
    for law in laws:
        if law not in TIME_LAWS:
            raise SweepError(f"unknown time law {law!r}; expected one of {', '.join(TIME_LAWS)}")
    seeds = list(spec.seeds)
    if not seeds:
        raise SweepError("seeds: empty range")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise SweepError(f"seeds: expected integers >= 0, got {s!r}")
    if not (isinstance(spec.physics_rate, (int, float)) and spec.physics_rate in (500.0, 1000.0, 2000.0)):
        raise SweepError(f"physics_rate: expected 500, 1000 or 2000 Hz, got {spec.physics_rate!r}")
    if not (isinstance(spec.metrics_rate, (int, float)) and spec.metrics_rate > 0
            and float(spec.physics_rate / spec.metrics_rate).is_integer()):
        raise SweepError(f"metrics_rate: expected a divisor of physics_rate {spec.physics_rate:g} Hz, "
                         f"got {spec.metrics_rate!r}")
    if spec.duration is not None and not (isinstance(spec.duration, (int, float))
                                          and math.isfinite(spec.duration) and spec.duration > 0):
        raise SweepError(f"duration: expected a number > 0, got {spec.duration!r}")
    fixed = {k: _check_value(k, v) for k, v in spec.fixed.items()}
    grid = {k: _values(k, v) for k, v in spec.grid.items()}
    random = {}
    for k, r in spec.random.items():
        if not (isinstance(r, (tuple, list)) and len(r) == 2):
            raise SweepError(f"sweep parameter {k}: a random range is (lo, hi), got {r!r}")
        lo, hi = _check_value(k, r[0]), _check_value(k, r[1])
        if not lo < hi:
            raise SweepError(f"sweep parameter {k}: empty range {lo:g}:{hi:g}")
        random[k] = (lo, hi)
    overlap = (set(grid) & set(random)) | (set(fixed) & (set(grid) | set(random)))
    if overlap:
        raise SweepError(f"sweep parameter {sorted(overlap)[0]!r} given twice")
    if random and (isinstance(spec.samples, bool) or not isinstance(spec.samples, int) or spec.samples < 1):
        raise SweepError(f"samples: a random design needs samples >= 1, got {spec.samples!r}")
    trajectories = _trajectory_names(spec)

    points: List[Dict[str, float]] = []
    grid_points = [dict(zip(grid, combo)) for combo in itertools.product(*grid.values())] or [{}]
    if random:
        rng = np.random.Generator(np.random.PCG64(int(spec.design_seed)))
        draws = [{k: float(rng.uniform(lo, hi)) for k, (lo, hi) in random.items()}
                 for _ in range(spec.samples)]
        points = [{**g, **d} for g in grid_points for d in draws]
    else:
        points = grid_points
    out = []
    for traj, point, law, seed in itertools.product(trajectories, points, laws, seeds):
        params = {k: PARAMETERS[k].default for k in PARAMETERS}
        params.update(fixed)
        params.update(point)
        cell = {"trajectory": traj, "law": law, "seed": int(seed), **params,
                "duration_override": spec.duration, "physics_rate": float(spec.physics_rate),
                "metrics_rate": float(spec.metrics_rate)}
        cell["key"] = cell_key(cell)
        out.append(cell)
    return out


def cell_key(cell: Mapping[str, Any]) -> str:
    """A hash of a cell's parameters (the resume key)."""
    items = {k: cell[k] for k in sorted(cell) if k not in ("key", "index")}
    text = json.dumps(items, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:20]


# --- building one flight -------------------------------------------------------------------

_BASE_CACHE: Dict[Tuple[str, float, Optional[str]], Any] = {}
# Controllers built once per (trajectory, hold, law, controller options); cells are ordered
# trajectory first, so a short LRU keeps every reuse.
_PROTOTYPES: "OrderedDict[Tuple, Any]" = OrderedDict()
_PROTOTYPE_LIMIT = 24


@dataclass
class _Base:
    """What a cell's trajectory and hold fix: built once per (trajectory, hold, data)."""

    trajectory: Any
    disturbances: List[Any]
    controller_start: float
    t_eval: float
    duration: float
    controller_options: Dict[str, Any]
    initial_state: Any  # None or a RigidBodyState
    path: Any  # _core.PathDistance


def _base(name: str, hold: float, data_dir: Optional[str]) -> _Base:
    """The scenario of a cell with its hold applied (cached)."""
    key = (name, hold, data_dir)
    if key in _BASE_CACHE:
        return _BASE_CACHE[key]
    if name.startswith(CRAZYSWARM_PREFIX):
        path = os.path.join(data_dir or "", name[len(CRAZYSWARM_PREFIX):] + ".csv")
        traj = _load_file(path)
        if traj is None:
            raise SweepError(f"trajectory {name!r}: {_LOAD_ERRORS[path]}")
        setup = _scenarios.trajectory_scenario(traj, name=name).build()
    elif name == "hold-circle":
        setup = _scenarios.get_scenario(name).build(hold_time=hold)
        hold = 0.0  # the scenario's own hand
    elif name == "figure8":  # the sweep sets the wind
        setup = _scenarios.get_scenario(name).build(wind_mean=(0.0, 0.0, 0.0), gust=0.0)
    else:
        setup = _scenarios.get_scenario(name).build()
    if hold > 0.0:
        release = setup.controller_start + hold
        setup.disturbances = [_core.Hold(start=0.0, end=release)] + list(setup.disturbances)
        setup.duration += hold
        setup.t_eval = max(setup.t_eval, release)
    initial = None
    if setup.initial_state == "reference":
        initial = setup.trajectory.rigid_body_state(_core.VehicleParams(), 0.0)
    base = _Base(setup.trajectory, list(setup.disturbances), setup.controller_start, setup.t_eval,
                 setup.duration, dict(setup.controller_options), initial,
                 _core.PathDistance(_scenarios.trajectory_path(setup.trajectory)))
    _BASE_CACHE[key] = base
    return base

_PROJECTING_LAWS = ("projection", "leash")  # the laws that read their projector's table


def flight_spec(cell: Mapping[str, Any], data_dir: Optional[str] = None):
    """The _core.FlightSpec of a cell."""
    setup = _base(cell["trajectory"], cell["hold_time"], data_dir)
    gains = _core.Gains()
    scale = cell["gain_scale"]
    if scale != 1.0:
        gains = _core.Gains(kp=np.asarray(gains.kp) * scale, kd=np.asarray(gains.kd) * scale,
                            ki=np.asarray(gains.ki) * scale, kpsi=gains.kpsi)
    config = _core.ControllerConfig(gains=gains, time_source=TIME_LAWS[cell["law"]])
    for k, v in setup.controller_options.items():
        setattr(config, k, v)
    if cell["max_thrust"] > 0.0:
        config.max_thrust = cell["max_thrust"]
    config.leash_time = cell["leash_time"]
    config.update_gain = cell["update_gain"]
    config.stretch_xy_error_max = cell["stretch_xy_error_max"]
    config.disturbance_rejection = (_core.DisturbanceRejection.observer if cell["observer"]
                                    else _core.DisturbanceRejection.paper)
    if cell["law"] not in _PROJECTING_LAWS:
        # Its projector is only asked the cost at the law's tau (the trajectory, not the table):
        # the smallest table, as the simulator's hover model, builds in a tenth of the time.
        config.projector.table_size = 8
    seed = int(cell["seed"])
    rate = cell["physics_rate"]
    latency = round(cell["latency"] * rate) / rate
    sim = _core.SimulatorConfig(physics_rate=rate, latency=latency, seed=seed,
                                position_noise=cell["position_noise"],
                                velocity_noise=cell["velocity_noise"],
                                controller_start=setup.controller_start)
    sim.rotor_drag = bool(cell["rotor_drag"])
    disturbances = list(setup.disturbances)
    if cell["wind_speed"] > 0.0 or cell["gust"] > 0.0:
        a = math.radians(cell["wind_direction"])
        mean = cell["wind_speed"] * np.array([math.cos(a), math.sin(a), 0.0])
        disturbances.append(_core.Wind(mean=mean, gust_intensity=cell["gust"], seed=seed))
    if cell["payload_mass"] > 0.0:
        disturbances.append(_core.Payload(mass=cell["payload_mass"], friction_coefficient=0.4,
                                          thread_length=1.05))
    if cell["mass_scale"] != 1.0 or cell["thrust_scale"] != 1.0:
        disturbances.append(_core.ModelMismatch(mass_scale=cell["mass_scale"],
                                                thrust_scale=cell["thrust_scale"]))
    initial = setup.initial_state
    duration = cell["duration_override"] or setup.duration
    metrics = _core.FlightMetricsOptions(t_eval=setup.t_eval,
                                         sample_every=max(1, int(round(rate / cell["metrics_rate"]))))
    key = (cell["trajectory"], cell["hold_time"], data_dir, cell["law"], scale, cell["max_thrust"],
           cell["leash_time"], cell["update_gain"], cell["stretch_xy_error_max"], cell["observer"])
    prototype = _PROTOTYPES.get(key)
    if prototype is None:
        prototype = _core.ControllerPrototype(setup.trajectory, config)
        _PROTOTYPES[key] = prototype
        if len(_PROTOTYPES) > _PROTOTYPE_LIMIT:
            _PROTOTYPES.popitem(last=False)
    else:
        _PROTOTYPES.move_to_end(key)
    return _core.FlightSpec(setup.trajectory, controller=config, simulator=sim,
                            disturbances=disturbances, initial_state=initial, duration=duration,
                            metrics=metrics, path=setup.path, prototype=prototype)


def fly_cells(cells_: Sequence[Mapping[str, Any]], data_dir: Optional[str] = None,
              threads: int = 1) -> List[Dict[str, Any]]:
    """Fly cells (in C++, the GIL released) -> their metric dicts, in order."""
    specs = [flight_spec(c, data_dir) for c in cells_]
    return [m.as_dict() for m in _core.fly_batch(specs, threads)]


def _fly_chunk(chunk: Sequence[Mapping[str, Any]], data_dir: Optional[str]) -> List[Tuple[str, Dict[str, Any]]]:
    """One task for a worker: (key, metrics) of each cell."""
    return [(c["key"], m) for c, m in zip(chunk, fly_cells(chunk, data_dir, threads=1))]


# --- running -------------------------------------------------------------------------------


class _Progress:
    """tqdm when installed, else a line on stderr: done/total, rate, ETA."""

    def __init__(self, total: int, initial: int, enabled: bool):
        self.total, self.done, self.enabled = total, initial, enabled
        self.start = time.perf_counter()
        self.initial = initial
        self.bar = None
        if enabled:
            try:
                from tqdm import tqdm
                self.bar = tqdm(total=total, initial=initial, unit="flight", file=sys.stderr,
                                dynamic_ncols=True, smoothing=0.1)
            except ImportError:
                self.bar = None

    def update(self, n: int) -> None:
        self.done += n
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(n)
            return
        elapsed = time.perf_counter() - self.start
        rate = (self.done - self.initial) / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        sys.stderr.write(f"\r{self.done}/{self.total} flights  {rate:.0f}/s  ETA {eta:.0f} s ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.enabled:
            sys.stderr.write("\n")


def _read_done(path: str) -> Dict[str, Dict[str, Any]]:
    done: Dict[str, Dict[str, Any]] = {}
    if not os.path.exists(path):
        return done
    with open(path, "r", encoding="utf-8") as f:
        for line in f:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:  # a line cut by the interruption
                continue
            if isinstance(rec, dict) and "key" in rec and "metrics" in rec:
                done[rec["key"]] = rec["metrics"]
    return done


def connect(scheduler: Optional[str] = None, workers: Optional[int] = None, timeout: float = 5.0):
    """A dask.distributed Client: to `scheduler`, or a local cluster of `workers` processes
    on 127.0.0.1. SweepError when dask is missing or the scheduler cannot be reached."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise SweepError("--scheduler/--workers need dask[distributed]: pip install 'manreg[sweep]'") from None
    if scheduler is not None:
        try:
            return Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as e:
            raise SweepError(f"scheduler {scheduler!r} is unreachable: {e}") from None
    if workers is None or isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f"workers: expected an integer >= 1, got {workers!r}")
    # No dashboard, and the scheduler's HTTP server on a free port: its default, 8787, may be
    # taken (another cluster), and the fallback's warning is an error under -W error.
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    return Client(cluster)


def run_sweep(spec: SweepSpec, out_dir: Optional[str] = None, *, threads: int = 0,
              client: Any = None, chunk_size: int = 32, progress: bool = False,
              stop_after: Optional[int] = None) -> List[Dict[str, Any]]:
    """Fly every cell not already in out_dir/cells.jsonl -> the table (list of row dicts in
    cell order). threads: local threads (0: every core), ignored with a Dask `client`.
    stop_after: stop after that many newly flown cells (tests of resuming)."""
    all_cells = cells(spec)
    data_dir = spec.data_dir
    store = os.path.join(out_dir, "cells.jsonl") if out_dir else None
    done = _read_done(store) if store else {}
    todo = [c for c in all_cells if c["key"] not in done]
    if stop_after is not None:
        todo = todo[:stop_after]
    # Check every flight's configuration before any flies (ValueError names it).
    for c in todo[:1] + todo[-1:]:
        flight_spec(c, data_dir)
    chunks = [todo[i:i + chunk_size] for i in range(0, len(todo), chunk_size)]
    bar = _Progress(len(all_cells), len(all_cells) - len(todo), progress)
    sink = None
    if store:
        if os.path.exists(store) and os.path.getsize(store) > 0:
            with open(store, "rb") as f:  # a line cut by an interruption stays its own line
                f.seek(-1, os.SEEK_END)
                cut = f.read(1) != b"\n"
        else:
            cut = False
        sink = open(store, "a", encoding="utf-8")
        if cut:
            sink.write("\n")

    def keep(results: Sequence[Tuple[str, Dict[str, Any]]]) -> None:
        for key, m in results:
            done[key] = m
            if sink:
                sink.write(json.dumps({"key": key, "metrics": m}) + "\n")
        if sink:
            sink.flush()
        bar.update(len(results))

    try:
        if client is not None:
            from dask.distributed import as_completed
            futures = client.map(_fly_chunk, chunks, data_dir=data_dir, pure=False)
            for fut in as_completed(futures):
                keep(fut.result())
        else:
            n = threads if threads > 0 else (os.cpu_count() or 1)
            if n == 1 or len(chunks) <= 1:
                for chunk in chunks:
                    keep(_fly_chunk(chunk, data_dir))
            else:
                # Specs are built in Python (GIL held, cached); the flights in C++ release it.
                from concurrent.futures import ThreadPoolExecutor
                with ThreadPoolExecutor(n) as pool:
                    for results in pool.map(lambda ch: _fly_chunk(ch, data_dir), chunks):
                        keep(results)
    finally:
        bar.close()
        if sink:
            sink.close()
    return [_row(c, done[c["key"]], i) for i, c in enumerate(all_cells) if c["key"] in done]


def _row(cell: Mapping[str, Any], m: Mapping[str, Any], index: int) -> Dict[str, Any]:
    row = {"index": index, "key": cell["key"], "trajectory": cell["trajectory"], "law": cell["law"],
           "seed": cell["seed"]}
    row.update({k: cell[k] for k in PARAMETERS})
    row.update({k: m[k] for k in METRIC_COLUMNS})
    return row


# --- output --------------------------------------------------------------------------------


def write_table(rows: Sequence[Mapping[str, Any]], path: str) -> str:
    """Parquet (pyarrow) for .parquet, else CSV; returns the path."""
    if path.endswith(".parquet"):
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise SweepError("Parquet output needs pyarrow: pip install 'manreg[sweep]' or --format csv") from None
        columns = list(rows[0].keys()) if rows else []
        table = pa.table({k: [r[k] for r in rows] for k in columns})
        pq.write_table(table, path)
    else:
        from . import metrics as _metrics
        _metrics.write_csv(rows, path)
    return path


def _group(rows: Sequence[Mapping[str, Any]], by: Sequence[str]) -> Dict[Tuple, List[Mapping[str, Any]]]:
    out: Dict[Tuple, List[Mapping[str, Any]]] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in by), []).append(r)
    return out


def _nanmedian(values: Iterable[float]) -> float:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else math.nan


def ranking(rows: Sequence[Mapping[str, Any]]) -> List[Dict[str, Any]]:
    """Per time law: finish rate, crash rate, median max path distance and peak speed; best
    first (finish rate, then path distance)."""
    table = []
    for (law,), group in _group(rows, ["law"]).items():
        table.append({
            "law": law,
            "flights": len(group),
            "finish_rate": float(np.mean([bool(r["finished"]) for r in group])),
            "crash_rate": float(np.mean([bool(r["crashed"]) for r in group])),
            "median_max_path_distance": _nanmedian(r["max_path_distance"] for r in group),
            "median_peak_speed": _nanmedian(r["peak_speed"] for r in group),
        })
    table.sort(key=lambda r: (-r["finish_rate"], r["median_max_path_distance"]))
    return table


def format_ranking(rank: Sequence[Mapping[str, Any]]) -> str:
    from . import metrics as _metrics
    cols = (("law", "time law", "{}"), ("flights", "flights", "{}"),
            ("finish_rate", "finished", "{:.0%}"), ("crash_rate", "crashed", "{:.0%}"),
            ("median_max_path_distance", "median max dist. path [m]", "{:.3f}"),
            ("median_peak_speed", "median peak speed [m/s]", "{:.3f}"))
    return _metrics.format_table(rank, cols)


def robustness_map(rows: Sequence[Mapping[str, Any]], parameter: str, metric: str, path: str,
                   *, aggregate: str = "median", title: Optional[str] = None) -> Optional[str]:
    """A heat map: `parameter` values (x) by time law (y), coloured by the metric aggregated
    over the other cells (median, or mean for finish rates). None when it does not vary."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = sorted({r[parameter] for r in rows})
    laws = [law for law in TIME_LAWS if any(r["law"] == law for r in rows)]
    if len(xs) < 2 or not laws:
        return None
    grid = np.full((len(laws), len(xs)), np.nan)
    groups = _group(rows, ["law", parameter])
    for i, law in enumerate(laws):
        for j, x in enumerate(xs):
            vals = [r[metric] for r in groups.get((law, x), [])]
            if aggregate == "mean":
                grid[i, j] = float(np.mean([float(bool(v)) if isinstance(v, bool) else v for v in vals])) if vals else np.nan
            else:
                grid[i, j] = _nanmedian(vals)
    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * len(xs), 0.9 + 0.5 * len(laws)), constrained_layout=True)
    im = ax.imshow(grid, aspect="auto", cmap="viridis" if aggregate == "mean" else "magma_r")
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
    ax.set_yticks(range(len(laws)), laws)
    ax.set_xlabel(f"{parameter} ({PARAMETERS[parameter].help.split(',')[0]})")
    for i in range(len(laws)):
        for j in range(len(xs)):
            if np.isfinite(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center", fontsize=7,
                        color="white" if (aggregate == "mean") == (grid[i, j] < np.nanmean(grid)) else "black")
    fig.colorbar(im, ax=ax, label=f"{aggregate} {metric}")
    ax.set_title(title or f"{metric} by {parameter} and time law", fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# --- presets -------------------------------------------------------------------------------


def preset(name: str, data_dir: Optional[str] = None) -> SweepSpec:
    """Named sweeps: paper-robustness (400 flights at 1 kHz, the physics of manreg paper) and
    crazyswarm-wind (9,060 flights at the default 500 Hz)."""
    laws = ("clock", "projection", "time_stretch", "leash", "update_law")
    if name == "paper-robustness":
        return SweepSpec(trajectories=("hold-circle", "figure8"), laws=laws,
                         grid={"hold_time": [0.0, 2.5, 5.0, 7.5, 10.0],
                               "wind_speed": [0.0, 2.0, 4.0, 6.0]},
                         fixed={"gust": 0.3}, seeds=(0, 1), data_dir=data_dir,
                         physics_rate=1000.0)  # manreg paper's rate: the README's table
    if name == "crazyswarm-wind":
        return SweepSpec(trajectories=("cs:*",), laws=("clock", "projection", "time_stretch", "update_law"),
                         grid={"wind_speed": [0.0, 0.5, 1.0, 1.5, 2.0]}, fixed={"gust": 0.2},
                         seeds=(0, 1, 2), data_dir=data_dir)
    raise SweepError(f"unknown preset {name!r}; expected paper-robustness or crazyswarm-wind")


PRESETS = ("paper-robustness", "crazyswarm-wind")


def write_outputs(rows: Sequence[Mapping[str, Any]], out_dir: str, fmt: str = "parquet") -> List[str]:
    """The table, the robustness maps that the design varies, ranking.csv."""
    from . import metrics as _metrics
    files = [write_table(rows, os.path.join(out_dir, f"sweep.{fmt}"))]
    for parameter, metric, agg, stem in (
            ("hold_time", "peak_speed", "median", "map_hold_peak_speed"),
            ("wind_speed", "finished", "mean", "map_wind_finish_rate"),
            ("wind_speed", "max_path_distance", "median", "map_wind_path_distance")):
        sub = [r for r in rows if parameter != "hold_time" or r["trajectory"] == "hold-circle"] \
            if parameter == "hold_time" else [r for r in rows if r["hold_time"] == 0.0] or list(rows)
        p = robustness_map(sub, parameter, metric, os.path.join(out_dir, stem + ".png"), aggregate=agg)
        if p:
            files.append(p)
    rank = ranking(rows)
    path = os.path.join(out_dir, "ranking.csv")
    _metrics.write_csv(rank, path)
    files.append(path)
    return files


# --- command line --------------------------------------------------------------------------

SWEEP_EPILOG = """\
examples:
  manreg sweep --preset paper-robustness --out sweep-out
  manreg sweep --trajectory hold-circle --law clock,projection,time_stretch,leash,update_law \\
      --param hold_time=0:10:6 --seeds 2
  manreg sweep --trajectory 'cs:*' --law clock,projection --param wind_speed=0,1,2 --workers 2
  manreg sweep --trajectory figure8 --random 200 --param wind_speed=0:3 --param gust=0:0.5

--param NAME=V1,V2,... a list; NAME=LO:HI:N N values from LO to HI; with --random, NAME=LO:HI
a uniform range. parameters: """ + ", ".join(PARAMETERS) + """.
trajectories: """ + ", ".join(ANALYTIC_TRAJECTORIES) + """, cs:<file stem>, cs:* (every file of --data).
time laws: """ + ", ".join(TIME_LAWS) + "."


def add_parser(sub) -> None:
    """Register ``manreg sweep`` on the CLI's subparsers."""
    import argparse
    p = sub.add_parser("sweep", help="robustness sweeps: time laws x disturbances x trajectories",
                       description="Fly a grid or random design of flights (in C++, all cores) and "
                                   "write one table, robustness maps and a ranking.",
                       epilog=SWEEP_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", choices=PRESETS, help="a bundled sweep")
    p.add_argument("--trajectory", action="append", default=None,
                   help="trajectory name(s), comma separated (default hold-circle)")
    p.add_argument("--law", default=None, help="time laws, comma separated (default clock,projection)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUES")
    p.add_argument("--fixed", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--random", type=int, default=0, metavar="N", help="N random points over the ranges")
    p.add_argument("--design-seed", type=int, default=0)
    p.add_argument("--seeds", type=int, default=None, metavar="N", help="seeds 0..N-1 (default 1)")
    p.add_argument("--duration", type=float, default=None, help="s, replaces each scenario's length")
    p.add_argument("--physics-rate", type=float, default=None, choices=(500.0, 1000.0, 2000.0),
                   help="Hz (default 500; 1000 is manreg paper's)")
    p.add_argument("--data", default=None, metavar="DIR",
                   help="folder of Crazyswarm CSV files (default: the bundled tests/data/crazyswarm)")
    p.add_argument("--out", default="manreg-sweep", help="output folder (resumes what is there)")
    p.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    p.add_argument("--threads", type=int, default=0, help="local threads (default: every core)")
    p.add_argument("--workers", type=int, default=None, help="start a local Dask cluster of N workers")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786", help="an existing Dask scheduler")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_sweep)


def _parse_values(text: str, random: bool) -> Any:
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not values.strip():
        raise SweepError(f"--param {text!r}: expected NAME=VALUES")

    def num(s: str) -> float:
        try:
            return float(s)
        except ValueError:
            raise SweepError(f"sweep parameter {name}: {s!r} is not a number") from None
    if ":" in values:
        parts = values.split(":")
        if random and len(parts) == 2:
            return name, (num(parts[0]), num(parts[1]))
        if len(parts) != 3:
            raise SweepError(f"sweep parameter {name}: a range is LO:HI:N (or LO:HI with --random), got {values!r}")
        lo, hi, n = num(parts[0]), num(parts[1]), num(parts[2])
        if not float(n).is_integer() or n < 1:
            raise SweepError(f"sweep parameter {name}: N in LO:HI:N must be an integer >= 1, got {parts[2]!r}")
        if n > 1 and not lo <= hi:
            raise SweepError(f"sweep parameter {name}: empty range {values!r}")
        return name, [float(v) for v in np.linspace(lo, hi, int(n))]
    return name, [num(v) for v in values.split(",") if v.strip() != ""]


def spec_from_args(args) -> SweepSpec:
    data_dir = args.data if args.data is not None else default_data_dir()
    if args.data is not None and not os.path.isdir(args.data):
        raise SweepError(f"--data {args.data!r}: not a folder")
    if args.preset:
        spec = preset(args.preset, data_dir)
    else:
        spec = SweepSpec(data_dir=data_dir)
    if args.trajectory:
        spec.trajectories = [t.strip() for arg in args.trajectory for t in arg.split(",") if t.strip()]
    if args.law:
        spec.laws = [t.strip() for t in args.law.split(",") if t.strip()]
    grid, rnd = dict(spec.grid), dict(spec.random)
    for text in args.param:
        name, values = _parse_values(text, args.random > 0)
        (rnd if isinstance(values, tuple) else grid)[name] = values
    fixed = dict(spec.fixed)
    for text in args.fixed:
        name, values = _parse_values(text, False)
        if not isinstance(values, list) or len(values) != 1:
            raise SweepError(f"--fixed {text!r}: expected NAME=VALUE")
        fixed[name] = values[0]
    spec.grid, spec.random, spec.fixed = grid, rnd, fixed
    if args.random:
        spec.samples = args.random
        spec.design_seed = args.design_seed
    if args.seeds is not None:
        if args.seeds < 1:
            raise SweepError(f"--seeds {args.seeds}: must be >= 1")
        spec.seeds = tuple(range(args.seeds))
    if args.duration is not None:
        spec.duration = args.duration
    if args.physics_rate is not None:
        spec.physics_rate = args.physics_rate
    return spec


def cmd_sweep(args) -> int:
    from . import cli as _cli

    started = time.perf_counter()
    try:
        spec = spec_from_args(args)
        all_cells = cells(spec)  # every SweepError before any flight
        client = None
        if args.scheduler is not None or args.workers is not None:
            client = connect(args.scheduler, args.workers)
        if args.format == "parquet":
            try:
                import pyarrow  # noqa: F401
            except ImportError:
                raise SweepError("--format parquet needs pyarrow: pip install 'manreg[sweep]' or use --format csv") from None
    except SweepError as e:
        raise _cli.UsageError(str(e)) from None
    os.makedirs(args.out, exist_ok=True)
    try:
        rows = run_sweep(spec, args.out, threads=args.threads, client=client,
                         progress=not args.no_progress)
    except ValueError as e:  # a configuration the core rejected; it names the field
        raise _cli.UsageError(f"the simulator rejected a flight: {e}") from None
    finally:
        if client is not None:
            client.close()
    files = write_outputs(rows, args.out, args.format)
    elapsed = time.perf_counter() - started
    if not args.quiet:
        print(format_ranking(ranking(rows)))
        print(f"\n{len(rows)} flights ({len(all_cells)} cells) in {elapsed:.1f} s; wrote {len(files)} files to {args.out}:")
        for f in files:
            print(f"  {f}")
    return _cli.EXIT_OK
