"""Outer-loop timing of the ground station at 100 Hz against the emulator on loopback.

    PYTHONPATH=build/dev/pkg python bench/fly_loop_timing.py [--laps 3] [--rate 100]

Flies the circle scenario (0.5 m/s) through `manreg fly`'s GroundStation with the emulator
(`manreg emulate`) in its own process, and reports the command period: median, p99,
p99 of |period - 1/rate|, the largest, and missed deadlines (a whole period late). The
goal: p99 period error under 2 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys

import numpy as np


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laps", type=float, default=3.0)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    ap.add_argument("--no-realtime", action="store_true",
                    help="leave the loop at the normal priority (default: SCHED_FIFO if allowed)")
    args = ap.parse_args()

    from manreg_core import scenarios
    from manreg_core.crazyflie.ground_station import FlightConfig, GroundStation

    port = _free_port()
    emu = subprocess.Popen([sys.executable, "-m", "manreg_core", "emulate", "--port", str(port)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        emu.stdout.readline()  # "a Crazyflie on udp://..."
        traj = scenarios.get_scenario("circle").build(speed=0.5).trajectory
        cfg = FlightConfig(uri=f"udp://127.0.0.1:{port}", trajectory=traj, rate=args.rate,
                           laps=args.laps, install_sigint=False,
                           realtime=not args.no_realtime)
        log = GroundStation(cfg).fly()
    finally:
        emu.terminate()
        emu.communicate(timeout=10)
    period = np.asarray(log["period"], float)
    period = period[np.isfinite(period)]
    T = 1.0 / args.rate
    err = np.abs(period - T)
    res = {
        "rate_hz": args.rate, "samples": int(period.size), "reason": log.meta["reason"],
        "period_p50_ms": float(np.percentile(period, 50) * 1e3),
        "period_p99_ms": float(np.percentile(period, 99) * 1e3),
        "period_error_p50_ms": float(np.percentile(err, 50) * 1e3),
        "period_error_p99_ms": float(np.percentile(err, 99) * 1e3),
        "period_max_ms": float(period.max() * 1e3),
        "missed_deadlines": int(log.meta["missed_deadlines"]),
        "cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0],
        "realtime": not args.no_realtime,
    }
    for k, v in res.items():
        print(f"{k:<22} {v:.3f}" if isinstance(v, float) else f"{k:<22} {v}")
    print("p99 period error under 2 ms:", "yes" if res["period_error_p99_ms"] < 2.0 else "NO")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
