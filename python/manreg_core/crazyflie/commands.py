"""`manreg fly`, `manreg emulate` and `manreg compare` (registered by cli.py)."""

from __future__ import annotations

import argparse
import math
import os
from typing import Any, Dict, Optional, Tuple

import numpy as np

FLY_EPILOG = """\
examples:
  manreg emulate --port 19850 &                                  # a Crazyflie on loopback
  manreg fly --uri udp://127.0.0.1:19850 --scenario circle --set speed=0.5
  manreg fly --uri radio://0/80/2M/E7E7E7E7E7 --source mocap --mocap-system vicon \\
      --mocap-host 192.168.1.10 --mocap-body cf1 --trajectory figure8.csv --controller tracking

exit codes: 0 flown and landed; 1 nothing took off (no link, a pre-flight check failed);
2 usage (bad URI or option, a flight that leaves the geofence); 3 it flew and a safety
action (landing or motor stop) ended the flight; the log says why.
geofence and positions are NED (x north, y east, z down; altitude is -z), metres.
"""


def _floats(text: str, n: int) -> Tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"expected {n} comma-separated numbers, got {text!r}")
    return vals


def _geofence(text: str):
    return _floats(text, 6)


def add_parsers(sub: Any, helpers: Dict[str, Any]) -> None:
    fly = sub.add_parser("fly", help="fly a Crazyflie (real, or the emulator) through cflib",
                         description="The ground station: a state source in, the outer loop at "
                         "100 Hz, legacy attitude (or rate) setpoints out; take-off, the "
                         "maneuver, landing. See docs/crazyflie.md.",
                         epilog=FLY_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    fly.add_argument("--uri", required=True, help="cflib URI: radio://0/80/2M/E7E7E7E7E7, "
                     "udp://127.0.0.1:19850 (the emulator), ...")
    src = fly.add_mutually_exclusive_group()
    src.add_argument("--scenario", metavar="NAME", default=None,
                     help="a scenario's trajectory (default: circle; see `manreg list`)")
    src.add_argument("--trajectory", metavar="FILE.csv", default=None,
                     help="a Crazyswarm uav_trajectory CSV (z-up; converted to NED)")
    fly.add_argument("--offset", metavar="X,Y,Z", type=helpers["vec3"], default=(0.0, 0.0, -1.0),
                     help="NED shift of --trajectory (default: 0,0,-1 = 1 m altitude)")
    fly.add_argument("--set", metavar="NAME=VALUE", type=helpers["assignment"], action="append",
                     default=[], dest="settings", help="a scenario parameter (e.g. speed=0.5)")
    fly.add_argument("--controller", default="maneuver-regulation",
                     help="tracking or maneuver-regulation (default)")
    fly.add_argument("--gain", metavar="NAME=VALUE", type=helpers["assignment"], action="append",
                     default=[], help="kp, kd, ki, kpsi as for `manreg simulate`")
    fly.add_argument("--mode", choices=("attitude", "rate"), default="attitude",
                     help="legacy setpoint in attitude mode (default) or rate mode")
    fly.add_argument("--source", choices=("crazyflie", "mocap"), default="crazyflie",
                     help="the Crazyflie's own estimate (default) or motion capture")
    fly.add_argument("--mocap-system", default="vicon",
                     help="motioncapture type: vicon, optitrack, qualisys, vrpn, ...")
    fly.add_argument("--mocap-host", default="", help="motion-capture server address")
    fly.add_argument("--mocap-body", default="cf", help="rigid body name")
    fly.add_argument("--laps", type=helpers["positive"], default=1.0, help="periods of a periodic maneuver")
    fly.add_argument("--settle", type=helpers["nonnegative"], default=1.0, metavar="S",
                     help="seconds flown after the maneuver (default 1)")
    fly.add_argument("--hover", type=helpers["nonnegative"], default=1.0, metavar="S",
                     help="seconds at p_d(0) before the maneuver (default 1)")
    fly.add_argument("--takeoff-time", type=helpers["positive"], default=2.0, metavar="S")
    fly.add_argument("--landing-time", type=helpers["positive"], default=2.0, metavar="S")
    fly.add_argument("--geofence", type=_geofence, default=(-2.0, -2.0, -2.5, 2.0, 2.0, 0.1),
                     metavar="XLO,YLO,ZLO,XHI,YHI,ZHI", help="NED box, m (default 4 x 4 m, 2.5 m high)")
    fly.add_argument("--max-tilt", type=helpers["positive"], default=30.0, metavar="DEG")
    fly.add_argument("--max-speed", type=helpers["positive"], default=2.0, metavar="M/S")
    fly.add_argument("--min-battery", type=helpers["positive"], default=3.2, metavar="V",
                     help="in flight; below it the vehicle lands (pre-flight: 3.7 V)")
    fly.add_argument("--on-interrupt", choices=("land", "stop"), default="land",
                     help="Ctrl-C: land (a second Ctrl-C stops the motors) or stop")
    fly.add_argument("--on-state-loss", choices=("land", "stop"), default="land",
                     help="stale, frozen or jumping state: blind descent or motor stop")
    fly.add_argument("--rate", type=helpers["positive"], default=100.0, metavar="HZ")
    fly.add_argument("--realtime", action="store_true",
                     help="run the outer loop under SCHED_FIFO (Linux; needs the permission)")
    fly.add_argument("--log", metavar="FILE.npz", default=None,
                     help="the flight log (default: manreg-out/fly_<name>_<controller>.npz)")
    fly.add_argument("--quiet", action="store_true", help="print only errors and the summary")

    emu = sub.add_parser("emulate", help="a Crazyflie emulator on loopback (CRTP over UDP)",
                         description="Serves CRTP over UDP as a Crazyflie would, so that an "
                         "unmodified cflib connects (udp://127.0.0.1:PORT); manreg's simulator "
                         "flies the vehicle in real time behind it.")
    from . import emulator

    emulator.add_arguments(emu)

    cmp_ = sub.add_parser("compare", help="compare two flight logs (real, emulated or simulated)",
                          description="The metrics of two logs (`manreg fly` or `manreg "
                          "simulate` npz) over their maneuvers, and how far apart their "
                          "positions are, aligned at the maneuver start.")
    cmp_.add_argument("log_a", metavar="LOG_A")
    cmp_.add_argument("log_b", metavar="LOG_B")
    cmp_.add_argument("--start-a", type=float, default=None, metavar="S",
                      help="maneuver start in LOG_A (default: from the log)")
    cmp_.add_argument("--start-b", type=float, default=None, metavar="S")


def _trajectory(args, usage_error):
    from .. import scenarios
    from ..cli import _load_trajectory

    if args.trajectory is not None:
        if args.settings:
            raise usage_error("argument --set: only with --scenario")
        name = os.path.splitext(os.path.basename(args.trajectory))[0] or "trajectory"
        return _load_trajectory(args.trajectory, args.offset), name
    try:
        scen = scenarios.get_scenario(args.scenario or "circle")
    except ValueError as e:
        raise usage_error(f"argument --scenario: {e}") from None
    try:
        values = scen.resolve(dict(args.settings))
        setup = scen.builder(values)
    except ValueError as e:
        raise usage_error(f"argument --set: {e}") from None
    return setup.trajectory, scen.name


def cmd_fly(args) -> int:
    from .. import cli
    from .ground_station import (
        EXIT_ABORTED,
        FlightConfig,
        FlightSetupError,
        Geofence,
        GroundStation,
    )

    traj, name = _trajectory(args, cli.UsageError)
    gains = cli._gains(args.gain)
    g = args.geofence
    try:
        config = FlightConfig(
            uri=args.uri, trajectory=traj, controller=args.controller, gains=gains,
            mode=args.mode, rate=args.rate, laps=args.laps, settle=args.settle,
            hover_before=args.hover, takeoff_time=args.takeoff_time,
            landing_time=args.landing_time, geofence=Geofence(g[:3], g[3:]),
            max_tilt=math.radians(args.max_tilt), max_speed=args.max_speed,
            min_battery=args.min_battery, on_interrupt=args.on_interrupt,
            on_state_loss=args.on_state_loss, source=args.source,
            mocap_system=args.mocap_system, mocap_host=args.mocap_host,
            mocap_body=args.mocap_body, realtime=args.realtime,
            print_fn=None if args.quiet else (lambda s: print(s, flush=True)))
        station = GroundStation(config)
        log = station.fly()
    except FlightSetupError as e:
        raise cli.UsageError(str(e)) from None
    path = args.log or os.path.join("manreg-out", f"fly_{name}_{config.controller}.npz")
    if os.path.dirname(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
    log.save(path)
    summary = summarize(log.columns, log.meta)
    timing = log.timing()
    print(f"manreg fly: {log.meta['reason']}; max distance to the path {summary['max_path_distance']:.3f} m, "
          f"loop period p50 {timing['period_p50_ms']:.2f} ms, p99 {timing['period_p99_ms']:.2f} ms, "
          f"missed {timing['missed_deadlines']}; log {path}", flush=True)
    return EXIT_ABORTED if log.meta["aborted"] else 0


def cmd_emulate(args) -> int:
    from . import emulator

    return emulator.run_from_args(args)


# --- logs ---------------------------------------------------------------------------------


def load_log(path: str) -> Tuple[Dict[str, np.ndarray], Dict[str, Any]]:
    """A `manreg fly` or `manreg simulate` npz: (columns, meta)."""
    import json

    if not os.path.isfile(path):
        raise RuntimeError(f"{path!r}: no such file")
    try:
        with np.load(path, allow_pickle=False) as z:
            cols = {k: z[k] for k in z.files}
    except (OSError, ValueError) as e:
        raise RuntimeError(f"{path!r}: not a manreg log: {e}") from None
    meta = json.loads(str(cols.pop("meta"))) if "meta" in cols else {}
    for k in ("t", "p", "p_ref"):
        if k not in cols:
            raise RuntimeError(f"{path!r}: not a manreg log (no column {k!r})")
    return cols, meta


def maneuver_part(cols: Dict[str, np.ndarray], meta: Dict[str, Any],
                  start: Optional[float] = None) -> Tuple[Dict[str, np.ndarray], float]:
    """The maneuver's rows (a fly log: phase 3; a simulate log: from the controller's start,
    where tau first leaves 0) and the start time."""
    t = np.asarray(cols["t"], float)
    n = t.size
    keep = np.ones(n, bool)
    if "phase" in cols:
        keep = np.asarray(cols["phase"]) == 3
        if start is None:
            start = float(meta.get("maneuver_start", t[keep][0] if keep.any() else 0.0))
    if start is None:
        tau = np.asarray(cols.get("tau", np.zeros(n)), float)
        moving = np.nonzero(tau > 0.0)[0]
        start = float(t[moving[0]] - tau[moving[0]]) if moving.size else 0.0
    keep &= t >= start - 1e-9
    part = {k: v[keep] for k, v in cols.items() if getattr(v, "shape", ()) and v.shape[0] == n}
    return part, start


def summarize(cols: Dict[str, np.ndarray], meta: Dict[str, Any], start: Optional[float] = None) -> Dict[str, Any]:
    from .. import metrics

    part, start = maneuver_part(cols, meta, start)
    if part["t"].size < 2:
        return {"max_path_distance": math.nan, "mean_path_distance": math.nan, "start": start}
    ref = np.asarray(part["p_ref"], float)
    ok = np.all(np.isfinite(ref), axis=1)
    path = ref[ok] if ok.sum() >= 2 else np.asarray(part["p"], float)[:2]
    m = metrics.flight_metrics(part, path, t_eval=start)
    m["start"] = start
    return m


def compare_logs(a: Tuple[Dict, Dict], b: Tuple[Dict, Dict], start_a: Optional[float] = None,
                 start_b: Optional[float] = None) -> Dict[str, Any]:
    """Metrics of both maneuvers and their position difference at common times after the
    start (B interpolated at A's times)."""
    ma, mb = summarize(*a, start=start_a), summarize(*b, start=start_b)
    pa, sa = maneuver_part(*a, start=start_a)
    pb, sb = maneuver_part(*b, start=start_b)
    ta, tb = pa["t"] - sa, pb["t"] - sb
    end = min(ta[-1], tb[-1]) if ta.size and tb.size else 0.0
    sel = (ta >= 0.0) & (ta <= end)
    xa = np.asarray(pa["p"], float)[sel]
    xb = np.column_stack([np.interp(ta[sel], tb, np.asarray(pb["p"], float)[:, i]) for i in range(3)])
    d = np.linalg.norm(xa - xb, axis=1)
    return {"a": ma, "b": mb, "overlap": float(end),
            "position_difference_rms": float(np.sqrt(np.mean(d ** 2))) if d.size else math.nan,
            "position_difference_max": float(np.max(d)) if d.size else math.nan}


def cmd_compare(args) -> int:
    res = compare_logs(load_log(args.log_a), load_log(args.log_b), args.start_a, args.start_b)
    keys = ("max_path_distance", "mean_path_distance", "peak_speed", "cruise_speed_ratio",
            "peak_tilt", "peak_thrust", "final_speed", "duration")
    print(f"{'metric':<22} {'A':>12} {'B':>12}")
    for k in keys:
        print(f"{k:<22} {res['a'].get(k, math.nan):>12.4f} {res['b'].get(k, math.nan):>12.4f}")
    print(f"position difference over {res['overlap']:.2f} s: rms {res['position_difference_rms']:.4f} m, "
          f"max {res['position_difference_max']:.4f} m")
    return 0


COMMANDS = {"fly": cmd_fly, "emulate": cmd_emulate, "compare": cmd_compare}
