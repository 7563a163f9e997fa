"""The emulator's side of each protocol, as an unmodified cflib uses it, and its supervisor
(the firmware's setpoint watchdog) stepped deterministically."""

from __future__ import annotations

import errno
import math
import threading
import time

import numpy as np
import pytest

import manreg_core as m
from manreg_core.crazyflie import convert
from manreg_core.crazyflie.emulator import (
    COMMANDER_WDT_TIMEOUT_SHUTDOWN,
    COMMANDER_WDT_TIMEOUT_STABILIZE,
    LOG_VARIABLES,
    PARAMETERS,
    Emulator,
    EmulatorConfig,
)


def _wait(cond, timeout=3.0):
    t_end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > t_end:
            return False
        time.sleep(0.01)
    return True


def test_cflib_connects_and_uses_every_service() -> None:
    pytest.importorskip("cflib")
    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.log import LogConfig
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    emu = Emulator(EmulatorConfig(port=0, start=(0.3, -0.2, 0.0), estimate_noise=0.0)).start()
    try:
        cflib.crtp.init_drivers()
        with SyncCrazyflie(f"udp://127.0.0.1:{emu.port}", cf=Crazyflie(rw_cache=None)) as scf:
            cf = scf.cf
            assert cf.platform.get_protocol_version() == 12
            # the tables of contents, with their types
            toc = cf.log.toc.toc
            assert sum(len(v) for v in toc.values()) == len(LOG_VARIABLES)
            assert toc["stateEstimate"]["x"].ctype == "float"
            assert toc["pm"]["state"].ctype == "int8_t"
            ptoc = cf.param.toc.toc
            assert ptoc["flightmode"]["stabModeRoll"].ctype == "uint8_t"
            assert ptoc["pm"]["lowVoltage"].get_readable_access() == "RO"
            # parameter reads (all fetched at connection) and a write echoed back
            for g, n, _type, default, _ in PARAMETERS:
                assert float(cf.param.get_value(f"{g}.{n}")) == pytest.approx(default, rel=1e-6)
            written = threading.Event()
            cf.param.add_update_callback(group="flightmode", name="stabModePitch",
                                         cb=lambda name, value: written.set())
            cf.param.set_value("flightmode.stabModePitch", 0)
            assert written.wait(2.0)
            assert emu.params["flightmode.stabModePitch"] == 0
            assert cf.param.get_value("flightmode.stabModePitch") == "0"
            # a log block: the estimate in the Crazyflie's frame (z up, y left)
            got = []
            conf = LogConfig(name="pos", period_in_ms=10)
            for v in ("x", "y", "z", "yaw"):
                conf.add_variable(f"stateEstimate.{v}", "float")
            conf.add_variable("pm.vbat", "float")
            cf.log.add_config(conf)
            conf.data_received_cb.add_callback(lambda ts, data, c: got.append((ts, data)))
            conf.start()
            assert _wait(lambda: len(got) >= 20)
            ts, data = got[-1]
            assert data["stateEstimate.x"] == pytest.approx(0.3, abs=1e-6)
            assert data["stateEstimate.y"] == pytest.approx(0.2, abs=1e-6)
            assert data["stateEstimate.z"] == pytest.approx(0.0, abs=1e-6)
            assert data["pm.vbat"] == pytest.approx(4.1, abs=1e-3)
            dts = np.diff([g[0] for g in got])
            assert np.median(dts) == pytest.approx(10, abs=1)  # ms, the firmware's timestamps
            # external pose, arming through the supervisor port
            cf.extpos.send_extpose(1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0)
            assert _wait(lambda: emu.counters.get("extpose", 0) == 1)
            assert np.allclose(emu.ext_pose[1], [1.0, 2.0, 3.0])
            cf.supervisor.send_arming_request(True)
            assert _wait(lambda: emu.armed)
            assert cf.supervisor.is_armed
            cf.commander.send_setpoint(0, 0, 0, 0)
            cf.commander.send_stop_setpoint()
            assert _wait(lambda: emu.counters.get("stop_setpoint", 0) == 1)
    finally:
        emu.stop()


def test_log_block_errors_as_the_firmware() -> None:
    emu = Emulator(EmulatorConfig(port=0))
    replies = []
    emu._send = lambda port, channel, payload: replies.append((port, channel, bytes(payload)))
    x = [i for i, (g, n, t) in enumerate(LOG_VARIABLES) if (g, n) == ("stateEstimate", "x")][0]
    ops = b"".join(bytes([7, (x + i) & 0xFF, 0]) for i in range(8))  # 8 floats: 32 bytes
    emu._log(1, bytes([6, 1]) + ops)
    assert replies[-1] == (5, 1, bytes([6, 1, errno.E2BIG]))
    emu._log(1, bytes([6, 2]) + ops[:9])
    assert replies[-1] == (5, 1, bytes([6, 2, 0]))
    emu._log(1, bytes([6, 2]) + ops[:3])
    assert replies[-1] == (5, 1, bytes([6, 2, errno.EEXIST]))
    emu._log(1, bytes([3, 9, 10]))
    assert replies[-1] == (5, 1, bytes([3, 9, errno.ENOENT]))
    emu._log(1, bytes([6, 3, 7, 0xFF, 0x7F]))  # no such variable
    assert replies[-1] == (5, 1, bytes([6, 3, errno.ENOENT]))


def _armed_emulator() -> Emulator:
    emu = Emulator(EmulatorConfig(port=0, start=(0.0, 0.0, -1.0)))
    emu.on_ground = False
    emu._arm(True)
    emu._legacy_setpoint(convert.pack_legacy(convert.LegacySetpoint(0, 0, 0, 0)))
    return emu


def test_watchdog_levels_then_stops_the_motors() -> None:
    emu = _armed_emulator()
    hover = convert.DEFAULT_THRUST_MAP.counts(m.VehicleParams().hover_thrust)
    emu._legacy_setpoint(convert.pack_legacy(convert.LegacySetpoint(8.0, 0.0, 0.0, hover)))
    t_last = emu.time
    for _ in range(400):
        emu.step()
    assert emu.rpy[0] == pytest.approx(math.radians(8.0), abs=math.radians(1.5))
    while emu.time < t_last + 2.2:
        emu.step()
    ev = {e["event"]: e["t"] for e in emu.events}
    assert ev["watchdog_level"] - t_last == pytest.approx(COMMANDER_WDT_TIMEOUT_STABILIZE, abs=0.003)
    assert ev["watchdog_shutdown"] - t_last == pytest.approx(COMMANDER_WDT_TIMEOUT_SHUTDOWN, abs=0.003)
    truth = emu.truth_log() if emu.truth["t"] else None
    assert truth is None  # recorded only by the real-time loop
    assert emu.thrust_n == 0.0 and emu.locked
    assert not emu._arm(True)  # locked until restarted, as the firmware


def test_watchdog_levels_the_attitude() -> None:
    emu = _armed_emulator()
    hover = convert.DEFAULT_THRUST_MAP.counts(m.VehicleParams().hover_thrust)
    emu._legacy_setpoint(convert.pack_legacy(convert.LegacySetpoint(8.0, 0.0, 0.0, hover)))
    t_last = emu.time
    while emu.time < t_last + 1.5:
        emu.step()
    assert abs(emu.rpy[0]) < math.radians(1.0)  # levelled, thrust kept
    assert emu.thrust_n > 0.0


def test_stop_setpoint_nonfinite_and_unsupported() -> None:
    emu = _armed_emulator()
    hover = convert.DEFAULT_THRUST_MAP.counts(m.VehicleParams().hover_thrust)
    emu._legacy_setpoint(convert.pack_legacy(convert.LegacySetpoint(0.0, 0.0, 0.0, hover)))
    for _ in range(10):
        emu.step()
    assert emu.thrust_n > 0.0
    emu._legacy_setpoint(convert.pack_legacy(convert.LegacySetpoint(math.nan, 0.0, 0.0, hover)))
    assert emu.counters["nonfinite_setpoint"] == 1
    emu._generic(0, bytes([7]) + bytes(16))  # a position setpoint: not emulated
    assert emu.counters["unsupported_generic"] == 1
    emu._generic(0, b"\x00")
    for _ in range(2):
        emu.step()
    assert emu.thrust_n == 0.0 and emu.stopped


def test_disarmed_motors_never_run() -> None:
    emu = Emulator(EmulatorConfig(port=0))
    emu._legacy_setpoint(convert.pack_legacy(convert.LegacySetpoint(0, 0, 0, 0)))
    emu._legacy_setpoint(convert.pack_legacy(convert.LegacySetpoint(0, 0, 0, 50000)))
    for _ in range(100):
        emu.step()
    assert emu.thrust_n == 0.0 and emu.on_ground and emu.p[2] == 0.0


def test_emulate_and_compare_commands(tmp_path) -> None:
    """`manreg emulate` serves cflib and writes its events on SIGTERM; `manreg compare`
    compares two logs."""
    import signal
    import subprocess
    import sys

    pytest.importorskip("cflib")
    import socket

    import cflib.crtp
    from cflib.crazyflie import Crazyflie
    from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    events = tmp_path / "events.json"
    proc = subprocess.Popen([sys.executable, "-m", "manreg_core", "emulate", "--port", str(port),
                             "--events", str(events), "--truth-log", str(tmp_path / "truth.npz")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert f"udp://127.0.0.1:{port}" in proc.stdout.readline()
        cflib.crtp.init_drivers()
        with SyncCrazyflie(f"udp://127.0.0.1:{port}", cf=Crazyflie(rw_cache=None)) as scf:
            assert scf.cf.param.get_value("stabilizer.estimator") == "2"
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=10)
    assert proc.returncode == 0
    import json

    names = [e["event"] for e in json.loads(events.read_text())["events"]]
    assert "listening" in names and "client" in names
    assert np.load(tmp_path / "truth.npz")["t"].size > 0
    # compare: a simulated flight against itself
    out = tmp_path / "sim"
    sim = subprocess.run([sys.executable, "-m", "manreg_core", "simulate", "--scenario", "circle",
                          "--controller", "tracking", "--duration", "3", "--no-figures", "--quiet",
                          "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert sim.returncode == 0, sim.stderr
    log = str(out / "circle_tracking.npz")
    cmp_ = subprocess.run([sys.executable, "-m", "manreg_core", "compare", log, log, "--start-a", "1",
                           "--start-b", "1"], capture_output=True, text=True, timeout=60)
    assert cmp_.returncode == 0, cmp_.stderr
    assert "rms 0.0000 m" in cmp_.stdout and "max_path_distance" in cmp_.stdout
    missing = subprocess.run([sys.executable, "-m", "manreg_core", "compare", log, str(tmp_path / "none.npz")],
                             capture_output=True, text=True, timeout=60)
    assert missing.returncode == 1 and "no such file" in missing.stderr
