"""`manreg fly` against the emulator on loopback, no hardware: whole flights with both
controllers, the faults, and the errors before take-off. Real time on a shared machine:
flights are short and timing assertions loose (timing is measured in bench/)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cflib")

import manreg_core as m  # noqa: E402
from manreg_core import scenarios  # noqa: E402
from manreg_core.crazyflie import commands  # noqa: E402
from manreg_core.crazyflie.emulator import Emulator, EmulatorConfig, Faults  # noqa: E402

FIGURE8 = Path(__file__).resolve().parents[1] / "data" / "crazyswarm" / \
    "crazyswarm2__crazyflie_examples__crazyflie_examples__data__figure8.csv"
SHORT = ["--takeoff-time", "1.5", "--hover", "1.0", "--settle", "0.5", "--landing-time", "1.5"]


def _emulator(**faults) -> Emulator:
    return Emulator(EmulatorConfig(port=0, faults=Faults(**faults))).start()


def _fly_cmd(port: int, log: Path, *extra: str):
    return [sys.executable, "-m", "manreg_core", "fly", "--uri", f"udp://127.0.0.1:{port}",
            "--log", str(log), "--quiet", *SHORT, *extra]


def _fly(port: int, log: Path, *extra: str, timeout: float = 60.0):
    return subprocess.run(_fly_cmd(port, log, *extra), capture_output=True, text=True,
                          timeout=timeout)


def _names(emu: Emulator):
    return [e["event"] for e in emu.events]


def _landed_and_disarmed(emu: Emulator) -> None:
    names = _names(emu)
    assert "crash" not in names, emu.events
    assert emu.on_ground and not emu.armed and emu.thrust_n == 0.0
    assert names[-1] == "disarmed", emu.events
    # the setpoint stream ended with the stop setpoint
    assert emu.last_stop_seq > emu.last_legacy_seq
    assert emu.counters.get("nonfinite_setpoint", 0) == 0


@pytest.mark.parametrize("maneuver", ["circle", "figure8"])
def test_fly_whole_flight_and_agree_with_simulate(tmp_path: Path, maneuver: str) -> None:
    # both controllers fly at once, each against its own emulator (the suite's time budget)
    src = ["--scenario", "circle", "--set", "speed=0.5"] if maneuver == "circle" \
        else ["--trajectory", str(FIGURE8)]
    flights = [("tracking", "attitude"), ("maneuver-regulation", "attitude")]
    if maneuver == "circle":
        flights.append(("maneuver-regulation", "rate"))  # thrust and body rates, the paper's
    emus, procs = {}, {}
    try:
        for controller, mode in flights:
            key = f"{controller}-{mode}"
            emus[key] = _emulator()
            procs[key] = subprocess.Popen(
                _fly_cmd(emus[key].port, tmp_path / f"{key}.npz", *src, "--controller", controller,
                         "--mode", mode),
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        outputs = {k: p.communicate(timeout=60) for k, p in procs.items()}
        time.sleep(0.1)
    finally:
        for e in emus.values():
            e.stop()
    for controller, mode in flights:
        key = f"{controller}-{mode}"
        out, err = outputs[key]
        assert procs[key].returncode == 0, err + out
        assert "completed" in out
        _check_flight(emus[key], tmp_path / f"{key}.npz", maneuver, controller, tmp_path)
        if mode == "rate":
            assert [e["value"] for e in emus[key].events if e["event"] == "param"
                    and e["param"] == "flightmode.stabModeRoll"] == [0, 1]


def _check_flight(emu: Emulator, log: Path, maneuver: str, controller: str, tmp_path: Path) -> None:
    _landed_and_disarmed(emu)
    cols, meta = commands.load_log(str(log))
    assert meta["reason"] == "completed" and meta["controller"] == controller
    fly_summary = commands.summarize(cols, meta)
    # within a few centimetres of the path over the whole maneuver (the figure8's sharpest
    # turns take the simulated vehicle itself 10-12 cm off with these gains)
    assert fly_summary["max_path_distance"] < (0.06 if maneuver == "circle" else 0.15), fly_summary
    assert fly_summary["mean_path_distance"] < 0.03, fly_summary
    # the true vehicle (the emulator's physics) at the end: on the floor below the end point
    truth = emu.truth_log()
    assert -truth["p"][-1, 2] < 0.01
    # the same flight in `manreg simulate`: hover at p_d(0), the maneuver, the settle time
    if maneuver == "circle":
        traj = scenarios.get_scenario("circle").build(speed=0.5).trajectory
    else:
        traj = m.Trajectory.from_crazyswarm_csv(str(FIGURE8), np.array([0.0, 0.0, -1.0]))
    scen = scenarios.trajectory_scenario(traj, name=maneuver, hover_time=1.0, settle=0.5)
    sim = scenarios.run_scenario(scen, controller, disturbances=[])
    sim_npz = tmp_path / f"sim_{controller}.npz"
    sim.simlog.to_npz(str(sim_npz))
    res = commands.compare_logs((cols, meta), commands.load_log(str(sim_npz)), start_b=1.0)
    # stated tolerance (docs/crazyflie.md): the emulated flight's distance to the path within
    # 2 cm (largest) and 1 cm (mean) of the simulated one's, its cruise speed within 10 %;
    # tracking (clock-timed) also within 4 cm rms in position at equal times. Maneuver
    # regulation is timed by the vehicle, not the clock: a start a few centimetres off p_d(0)
    # shifts its progress, so its positions at equal times are not compared.
    a, b = res["a"], res["b"]
    assert res["overlap"] > 0.9 * traj.duration
    assert abs(a["max_path_distance"] - b["max_path_distance"]) < 0.02, (a, b)
    assert abs(a["mean_path_distance"] - b["mean_path_distance"]) < 0.01, (a, b)
    assert a["cruise_speed_ratio"] == pytest.approx(b["cruise_speed_ratio"], rel=0.1)
    if controller == "tracking":
        assert res["position_difference_rms"] < 0.04, res


def test_link_killed_mid_flight(tmp_path: Path) -> None:
    emu = _emulator(drop_link_after=2.5)
    log = tmp_path / "flight.npz"
    try:
        proc = _fly(emu.port, log, "--scenario", "circle", "--set", "speed=0.5")
        time.sleep(2.2)  # the firmware's watchdog: level at 0.5 s, motors off at 2 s
    finally:
        emu.stop()
    assert proc.returncode == 3, proc.stderr + proc.stdout
    assert "link lost" in proc.stdout
    cols, meta = commands.load_log(str(log))
    assert meta["reason"].startswith("link lost")
    ev = {e["event"]: e["t"] for e in emu.events}
    t_last = emu.last_legacy_time
    assert ev["watchdog_level"] - t_last == pytest.approx(0.5, abs=0.01)
    assert ev["watchdog_shutdown"] - t_last == pytest.approx(2.0, abs=0.01)
    assert emu.locked and emu.thrust_n == 0.0


@pytest.mark.parametrize("fault,problem", [("stop_log_after", "stale"),
                                           ("freeze_estimate_after", "frozen")])
def test_state_source_lost_lands(tmp_path: Path, fault: str, problem: str) -> None:
    emu = _emulator(**{fault: 2.5})
    log = tmp_path / "flight.npz"
    try:
        proc = _fly(emu.port, log, "--scenario", "circle", "--set", "speed=0.5")
        time.sleep(0.1)
    finally:
        emu.stop()
    assert proc.returncode == 3, proc.stderr + proc.stdout
    cols, meta = commands.load_log(str(log))
    assert f"state source {problem}" in meta["reason"]
    _landed_and_disarmed(emu)
    assert "touchdown" in _names(emu)


def test_geofence_violation_lands(tmp_path: Path) -> None:
    emu = Emulator(EmulatorConfig(port=0, faults=Faults(push_force=(0.0, 0.15, 0.0), push_after=2.5,
                                                        push_duration=1.0))).start()
    log = tmp_path / "flight.npz"
    try:
        proc = _fly(emu.port, log, "--scenario", "circle", "--set", "speed=0.5",
                    "--geofence=-0.5,-0.5,-1.5,0.5,0.5,0.1")
        time.sleep(0.1)
    finally:
        emu.stop()
    assert proc.returncode == 3, proc.stderr + proc.stdout
    cols, meta = commands.load_log(str(log))
    assert meta["reason"].startswith("geofence"), meta["reason"]
    _landed_and_disarmed(emu)


def test_sigint_stops_within_one_period(tmp_path: Path) -> None:
    emu = _emulator()
    log = tmp_path / "flight.npz"
    try:
        proc = subprocess.Popen(_fly_cmd(emu.port, log, "--scenario", "circle", "--set", "speed=0.5",
                                         "--on-interrupt", "stop"),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t_end = time.monotonic() + 20.0
        while emu.armed_at is None or emu.time - emu.armed_at < 2.0:
            assert time.monotonic() < t_end and proc.poll() is None, "the flight did not start"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
        time.sleep(0.1)
    finally:
        emu.stop()
    assert proc.returncode == 3, err + out
    cols, meta = commands.load_log(str(log))
    assert "interrupted" in meta["reason"]
    period = 1.0 / meta["rate"]
    assert meta["stop_sent_at"] - meta["interrupts"][0] <= period + 0.005
    assert emu.last_stop_seq > emu.last_legacy_seq
    assert emu.thrust_n == 0.0


def test_errors_before_take_off(tmp_path: Path) -> None:
    log = tmp_path / "never.npz"
    bad = subprocess.run([sys.executable, "-m", "manreg_core", "fly", "--uri", "foo://nowhere",
                          "--log", str(log)], capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and "not a cflib URI" in bad.stderr
    # nobody listening: a free port
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    free = s.getsockname()[1]
    s.close()
    none = _fly(free, log, "--scenario", "circle")
    assert none.returncode == 1 and "cannot connect" in none.stderr, none.stderr
    outside = _fly(free, log, "--scenario", "circle", "--geofence=-0.1,-0.1,-1.5,0.1,0.1,0.1")
    assert outside.returncode == 2 and "leaves the geofence" in outside.stderr, outside.stderr
    assert not log.exists()
