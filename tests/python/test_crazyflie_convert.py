"""Units, frames and signs between manreg and a Crazyflie: each checked against an
independent reference (Bitcraze's thrust measurements, rotation matrices, cflib's own
packing) and against how the emulator, following the firmware, reads one packet."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import manreg_core as m
from manreg_core.crazyflie import convert
from manreg_core.crazyflie.emulator import Emulator, EmulatorConfig

W = np.diag([1.0, -1.0, -1.0])


def test_thrust_map_matches_bitcraze_thrust_stand() -> None:
    # crazyflie-firmware docs/functional-areas/pwm-to-thrust.md, 2015 table (total thrust, g,
    # at a PWM percentage); an independent measurement of the Foerster fit's motors.
    table = [(50.0, 24.4), (75.0, 41.7), (93.75, 57.9)]
    tm = convert.DEFAULT_THRUST_MAP
    for pwm, grams in table:
        newtons = tm.newtons(pwm / 100.0 * 65535)
        assert newtons / 9.81 * 1000 == pytest.approx(grams, rel=0.06)


def test_thrust_counts_limits_and_non_finite() -> None:
    tm = convert.DEFAULT_THRUST_MAP
    assert tm.counts(10.0) == convert.MAX_THRUST
    assert tm.counts(0.0) == convert.MIN_THRUST
    assert tm.newtons(0) == 0.0
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="finite"):
            tm.counts(bad)
    with pytest.raises(ValueError):
        convert.ThrustMap(a=-1.0)
    # the hover of the 29 g Crazyflie 2.x needs about 58% of the command range
    hover = tm.counts(m.VehicleParams().hover_thrust)
    assert 33000 < hover < 42000


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=convert.MIN_THRUST, max_value=convert.MAX_THRUST))
def test_thrust_counts_round_trip(counts: int) -> None:
    tm = convert.DEFAULT_THRUST_MAP
    assert tm.counts(tm.newtons(counts)) == counts


def test_thrust_map_overridable() -> None:
    linear = convert.ThrustMap(a=0.0, b=1e-5, c=0.0, motors=4)
    assert linear.newtons(10000) == pytest.approx(0.4)
    assert linear.counts(0.4) == 10000


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-3.1, 3.1))
def test_frames_against_rotation_matrices(roll: float, pitch: float, yaw: float) -> None:
    R_ned = np.array(m.rotation_from_rpy(roll, pitch, yaw))
    R_cf = W @ R_ned @ W
    q_cf = convert.quat_ned_to_cf(convert.quat_from_rpy(roll, pitch, yaw))
    w, x, y, z = q_cf
    # the quaternion's matrix, written out (Hamilton, body to world)
    Rq = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                   [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                   [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    assert np.allclose(Rq, R_cf, atol=1e-12)
    # right-handed FLU angles: roll, -pitch, -yaw
    assert np.allclose(np.array(m.rotation_from_rpy(roll, -pitch, -yaw)), R_cf, atol=1e-12)
    back = convert.rpy_from_quat(convert.quat_cf_to_ned(q_cf))
    assert np.allclose(back, (roll, pitch, yaw), atol=1e-9)
    p = np.array([0.3, -0.7, -1.1])
    assert np.allclose(convert.ned_to_cf(p), W @ p)
    assert np.allclose(convert.cf_to_ned(convert.ned_to_cf(p)), p)


def test_logged_estimate_uses_the_firmware_legacy_pitch() -> None:
    # kalman_core.c: stateEstimate.pitch = -(right-handed pitch); the FLU pitch is -NED pitch
    e = convert.estimate_from_ned([1.0, 2.0, -3.0], [0.1, 0.2, -0.3], [0.1, -0.2, 0.3])
    assert (e["x"], e["y"], e["z"]) == (1.0, -2.0, 3.0)
    assert (e["vx"], e["vy"], e["vz"]) == (0.1, -0.2, 0.3)
    assert e["roll"] == pytest.approx(math.degrees(0.1))
    assert e["pitch"] == pytest.approx(math.degrees(-0.2))  # = -(FLU pitch 0.2)
    assert e["yaw"] == pytest.approx(-math.degrees(0.3))
    p, v, rpy = convert.estimate_to_ned(e)
    assert np.allclose(p, [1, 2, -3]) and np.allclose(v, [0.1, 0.2, -0.3])
    assert np.allclose(rpy, [0.1, -0.2, 0.3])


class _FakeCf:
    """What cflib's Commander needs of a Crazyflie: send_packet."""

    def __init__(self) -> None:
        self.packets = []

    def send_packet(self, pk) -> None:
        self.packets.append(pk)


def _cflib_payload(sp: convert.LegacySetpoint) -> bytes:
    cflib_commander = pytest.importorskip("cflib.crazyflie.commander")
    cf = _FakeCf()
    cflib_commander.Commander(cf).send_setpoint(sp.roll, sp.pitch, sp.yawrate, sp.thrust)
    pk = cf.packets[-1]
    assert pk.port == 3 and pk.channel == 0
    return bytes(pk.data)


def test_cflib_packs_what_pack_legacy_says() -> None:
    sp = convert.attitude_setpoint(0.3, 0.1, -0.05, 0.4)
    assert _cflib_payload(sp) == convert.pack_legacy(sp)
    roll_w, pitch_w, yaw_w, thrust = struct.unpack("<fffH", _cflib_payload(sp))
    assert pitch_w == pytest.approx(math.degrees(-0.05), rel=1e-6)  # the wire carries -pitch arg
    assert roll_w == pytest.approx(math.degrees(0.1), rel=1e-6)
    assert yaw_w == pytest.approx(math.degrees(0.4), rel=1e-6)


def test_firmware_decoding_of_cflib_packet() -> None:
    sp = convert.attitude_setpoint(0.3, 0.1, -0.05, 0.4)
    dec = convert.LegacyDecoder()
    locked = dec.decode(_cflib_payload(sp))
    assert locked.thrust == 0.0  # thrustLocked until a zero-thrust packet
    dec.decode(_cflib_payload(convert.LegacySetpoint(0.0, 0.0, 0.0, 0)))
    fw = dec.decode(_cflib_payload(sp))
    assert fw.thrust == sp.thrust
    assert fw.yaw_rate_enu == pytest.approx(-math.degrees(0.4), rel=1e-6)  # "legacy rate input is inverted"
    thrust, roll, pitch, yaw_rate = convert.firmware_to_ned(fw)
    assert thrust == pytest.approx(0.3, abs=2e-5)  # one count is ~7 uN at hover
    assert (roll, pitch, yaw_rate) == pytest.approx((0.1, -0.05, 0.4), rel=1e-6)
    low = dec.decode(_cflib_payload(convert.LegacySetpoint(0.0, 0.0, 0.0, 999)))
    assert low.thrust == 0.0  # below MIN_THRUST
    with pytest.raises(ValueError):
        convert.attitude_setpoint(math.nan, 0.0, 0.0, 0.0)


# --- one packet, read by the emulator as the firmware does, flown by its physics -------------


def _emulator_after(sp: convert.LegacySetpoint, seconds: float, rate_mode: bool = False,
                    start=(0.0, 0.0, -1.0)) -> Emulator:
    emu = Emulator(EmulatorConfig(port=0, start=start))
    emu.on_ground = False  # starts in the air, level, at rest
    if rate_mode:
        emu._set_param("flightmode.stabModeRoll", 0)
        emu._set_param("flightmode.stabModePitch", 0)
    emu._arm(True)
    emu._legacy_setpoint(convert.pack_legacy(convert.LegacySetpoint(0.0, 0.0, 0.0, 0)))
    for _ in range(int(seconds * 1000)):
        emu._legacy_setpoint(convert.pack_legacy(sp))  # a fresh setpoint every step
        emu.step()
    return emu


HOVER = convert.DEFAULT_THRUST_MAP.counts(m.VehicleParams().hover_thrust)


def test_roll_right_goes_east() -> None:
    emu = _emulator_after(convert.attitude_setpoint(m.VehicleParams().hover_thrust, math.radians(10), 0.0, 0.0), 0.5)
    assert emu.rpy[0] == pytest.approx(math.radians(10), abs=math.radians(2))  # right wing down
    assert emu.v[1] > 0.2  # NED y: east, to the right of a north-facing vehicle


def test_pitch_nose_down_goes_north() -> None:
    # cflib's pitch argument positive = nose down (it is -NED pitch)
    sp = convert.LegacySetpoint(0.0, 10.0, 0.0, HOVER)
    assert convert.attitude_setpoint(m.VehicleParams().hover_thrust, 0.0, math.radians(-10), 0.0).pitch == pytest.approx(10.0)
    emu = _emulator_after(sp, 0.5)
    assert emu.rpy[1] == pytest.approx(math.radians(-10), abs=math.radians(2))  # NED pitch < 0: nose down
    assert emu.v[0] > 0.2  # forward, north
    assert emu.variables()[emu.log_toc.index(("stateEstimate", "pitch", 7))] < -8.0


def test_yaw_rate_clockwise_from_above() -> None:
    sp = convert.attitude_setpoint(m.VehicleParams().hover_thrust, 0.0, 0.0, math.radians(30))
    emu = _emulator_after(sp, 1.0)
    assert emu.rpy[2] == pytest.approx(math.radians(30), abs=math.radians(8))  # NED yaw grows
    est_yaw = emu.variables()[emu.log_toc.index(("stateEstimate", "yaw", 7))]
    assert est_yaw < -20.0  # the Crazyflie's yaw (z up) turns the other way


def test_thrust_counts_hover_and_climb() -> None:
    hover = _emulator_after(convert.LegacySetpoint(0.0, 0.0, 0.0, HOVER), 0.5)
    assert abs(hover.v[2]) < 0.02  # one count off the weight at most
    climb = _emulator_after(convert.LegacySetpoint(0.0, 0.0, 0.0, HOVER + 6000), 0.5)
    assert climb.v[2] < -0.5  # NED z down: climbing
    # the acceleration the thrust map predicts
    a = convert.DEFAULT_THRUST_MAP.newtons(HOVER + 6000) / m.VehicleParams().mass - 9.81
    assert -climb.v[2] / 0.5 == pytest.approx(a, rel=0.1)


def test_rate_mode_body_rates() -> None:
    sp = convert.rate_setpoint(m.VehicleParams().hover_thrust, (0.5, 0.0), 0.0)
    assert sp.roll == pytest.approx(math.degrees(0.5))
    emu = _emulator_after(sp, 0.3, rate_mode=True)
    assert emu.omega[0] == pytest.approx(0.5, abs=0.05)
    assert emu.rpy[0] == pytest.approx(0.15, abs=0.03)
    sp = convert.rate_setpoint(m.VehicleParams().hover_thrust, (0.0, 0.5), 0.0)  # nose up
    assert sp.pitch == pytest.approx(-math.degrees(0.5))
    emu = _emulator_after(sp, 0.3, rate_mode=True)
    assert emu.omega[1] == pytest.approx(0.5, abs=0.05)
    assert emu.rpy[1] > 0.1
