"""`manreg fly` against the emulator on loopback, no hardware: whole flights with both
controllers, the faults, and the errors before take-off. Real time on a shared machine:
flights are short and timing assertions loose (timing is measured in bench/)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("cflib")
pytestmark = pytest.mark.realtime  # tools/run-tests runs these alone, after the parallel part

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
    # the emulator's physics has no rotor drag (docs/crazyflie.md): nor has this simulation
    sim = scenarios.run_scenario(scen, controller, disturbances=[], sim={"rotor_drag": False})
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


# --- faults: the flights run concurrently in two waves (the suite's time budget), each
# checked by its own test ---------------------------------------------------------------

CIRCLE = ["--scenario", "circle", "--set", "speed=0.5"]
FAULT_FLIGHTS = {
    # name: (emulator config, extra fly arguments, SIGINT after arming at S)
    "link": (dict(faults=Faults(drop_link_after=2.5)), [], None),
    "stale": (dict(faults=Faults(stop_log_after=2.5)), [], None),
    "frozen": (dict(faults=Faults(freeze_estimate_after=2.5)), [], None),
    "geofence": (dict(faults=Faults(push_force=(0.0, 0.15, 0.0), push_after=2.5, push_duration=1.0)),
                 ["--geofence=-0.5,-0.5,-1.5,0.5,0.5,0.1"], None),
    "jump": (dict(faults=Faults(jump_estimate_after=2.5)), [], None),
    "battery": (dict(battery_voltage=3.75, battery_drain=0.12), [], None),
    "sigint_stop": (dict(), ["--on-interrupt", "stop"], 2.0),
    "sigint_land": (dict(), [], 2.0),
}
WAVES = (("link", "stale", "frozen", "geofence"), ("jump", "battery", "sigint_stop", "sigint_land"))


@pytest.fixture(scope="module")
def fault_flights(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("faults")
    results = {}
    for wave in WAVES:
        emus, procs, signalled = {}, {}, set()
        try:
            for name in wave:
                config, extra, _ = FAULT_FLIGHTS[name]
                emus[name] = Emulator(EmulatorConfig(port=0, **config)).start()
                procs[name] = subprocess.Popen(_fly_cmd(emus[name].port, tmp / f"{name}.npz", *CIRCLE, *extra),
                                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            t_end = time.monotonic() + 60.0
            while any(p.poll() is None for p in procs.values()) and time.monotonic() < t_end:
                for name in wave:
                    after = FAULT_FLIGHTS[name][2]
                    emu = emus[name]
                    if after is not None and name not in signalled and emu.armed_at is not None \
                            and emu.time - emu.armed_at >= after:
                        procs[name].send_signal(signal.SIGINT)
                        signalled.add(name)
                time.sleep(0.02)
            outputs = {n: p.communicate(timeout=10) for n, p in procs.items()}
            if "link" in wave:
                time.sleep(2.3)  # the firmware's watchdog: level at 0.5 s, motors off at 2 s
            time.sleep(0.1)
        finally:
            for e in emus.values():
                e.stop()
        for name in wave:
            log = tmp / f"{name}.npz"
            results[name] = SimpleNamespace(
                returncode=procs[name].returncode, stdout=outputs[name][0], stderr=outputs[name][1],
                emu=emus[name], log=commands.load_log(str(log)) if log.exists() else None)
    return results


def _fault(results, name):
    r = results[name]
    assert r.returncode == 3, r.stderr + r.stdout
    return r, r.log[0], r.log[1]


def test_link_killed_mid_flight(fault_flights) -> None:
    r, cols, meta = _fault(fault_flights, "link")
    assert "link lost" in r.stdout and meta["reason"].startswith("link lost")
    emu = r.emu
    ev = {e["event"]: e["t"] for e in emu.events}
    t_last = emu.last_legacy_time
    assert ev["watchdog_level"] - t_last == pytest.approx(0.5, abs=0.01)
    assert ev["watchdog_shutdown"] - t_last == pytest.approx(2.0, abs=0.01)
    assert emu.locked and emu.thrust_n == 0.0


@pytest.mark.parametrize("name", ["stale", "frozen", "jump"])
def test_state_source_lost_lands(fault_flights, name: str) -> None:
    r, cols, meta = _fault(fault_flights, name)
    assert f"state source {name}" in meta["reason"], meta["reason"]
    assert 6 in set(cols["phase"].tolist())  # the blind descent
    _landed_and_disarmed(r.emu)
    assert "touchdown" in _names(r.emu)


def test_geofence_violation_lands(fault_flights) -> None:
    r, cols, meta = _fault(fault_flights, "geofence")
    assert meta["reason"].startswith("geofence"), meta["reason"]
    assert 5 in set(cols["phase"].tolist())
    _landed_and_disarmed(r.emu)


def test_low_battery_lands(fault_flights) -> None:
    # 3.75 V at rest passes the pre-flight check; under load and draining it falls below 3.2 V
    r, cols, meta = _fault(fault_flights, "battery")
    assert meta["reason"].startswith("battery"), meta["reason"]
    _landed_and_disarmed(r.emu)


def test_sigint_stops_within_one_period(fault_flights) -> None:
    r, cols, meta = _fault(fault_flights, "sigint_stop")
    assert "interrupted" in meta["reason"] and "stopped" in meta["reason"]
    period = 1.0 / meta["rate"]
    # the next loop wake-up sends it (the signal wakes the sleep); slack for a loaded machine
    assert meta["stop_sent_at"] - meta["interrupts"][0] <= period + 0.02
    assert r.emu.last_stop_seq > r.emu.last_legacy_seq
    assert r.emu.thrust_n == 0.0


def test_sigint_default_lands(fault_flights) -> None:
    r, cols, meta = _fault(fault_flights, "sigint_land")
    assert meta["reason"].startswith("interrupted (Ctrl-C): landing")
    assert 5 in set(cols["phase"].tolist())
    _landed_and_disarmed(r.emu)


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


def test_motion_capture_source_flies_and_feeds_external_pose(tmp_path: Path) -> None:
    """The ground station in this process on a stand-in of the motioncapture API that
    reports the emulator's true pose (z up) at 100 Hz."""
    from manreg_core.crazyflie import convert
    from manreg_core.crazyflie.ground_station import FlightConfig, GroundStation

    emu = _emulator()

    class Mocap:
        def __init__(self):
            self.rigidBodies = {}

        def waitForNextFrame(self):
            time.sleep(0.01)
            with emu.lock:
                p, rpy = emu.p.copy(), emu.rpy.copy()
            q = convert.quat_ned_to_cf(convert.quat_from_rpy(*rpy))
            self.rigidBodies = {"cf1": SimpleNamespace(
                position=convert.ned_to_cf(p), rotation=SimpleNamespace(w=q[0], x=q[1], y=q[2], z=q[3]))}

    module = SimpleNamespace(connect=lambda kind, options: Mocap())
    try:
        traj = scenarios.get_scenario("circle").build(speed=0.5).trajectory
        cfg = FlightConfig(uri=f"udp://127.0.0.1:{emu.port}", trajectory=traj, source="mocap",
                           mocap_module=module, mocap_body="cf1", install_sigint=False,
                           takeoff_time=1.5, hover_before=1.0, settle=0.5, landing_time=1.5)
        log = GroundStation(cfg).fly()
        time.sleep(0.1)
    finally:
        emu.stop()
    assert log.meta["reason"] == "completed", log.meta["reason"]
    _landed_and_disarmed(emu)
    assert emu.counters.get("extpose", 0) > 500  # the pose went to the vehicle all flight
    assert [e["value"] for e in emu.events if e["event"] == "param"
            and e["param"] == "kalman.resetEstimation"] == [1, 0]  # its estimator restarted on it
    summary = commands.summarize(log.columns, log.meta)
    assert summary["max_path_distance"] < 0.07, summary


def test_core_install_does_not_import_cflib() -> None:
    code = ("import sys; sys.modules['cflib'] = None\n"
            "from manreg_core import cli\n"
            "import manreg_core.crazyflie.convert, manreg_core.crazyflie.emulator\n"
            "cli.build_parser().parse_args(['fly', '--uri', 'udp://127.0.0.1:1'])\n"
            "assert cli.main(['list']) == 0\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
