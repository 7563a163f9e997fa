"""Configuration structs bound from one field table: every field is a keyword, a read-write
property and part of the repr; fields() lists them; bad values still raise ValueError
naming them; the command line reads fields() instead of a list of its own."""

from __future__ import annotations

import enum
import inspect
import math
import re

import numpy as np
import pytest

import manreg_core as m
from manreg_core import _core, cli, scenarios

CONFIGS = [m.VehicleParams, m.Gains, m.ControllerConfig, m.ProjectorOptions, m.SimulatorConfig,
           m.AttitudeGains, m.Hold, m.Payload, m.Wind, m.ModelMismatch, m.FlightMetricsOptions]


def same(a, b) -> bool:
    if hasattr(type(a), "fields"):
        return type(a) is type(b) and all(same(getattr(a, f), getattr(b, f))
                                          for f in type(a).fields())
    if a is None or b is None:
        return a is b
    return np.array_equal(np.asarray(a), np.asarray(b))


def candidates(value):
    """Values other than `value` of its type, the likely valid ones first."""
    if hasattr(type(value), "fields"):
        first = type(value).fields()[0]
        return [type(value)(**{first: other_value(type(value), first)})]
    if isinstance(value, enum.Enum):
        return [v for v in type(value) if v != value]
    if isinstance(value, bool):
        return [not value]
    if isinstance(value, int):
        return [value + 1, 2 * value, value + 100]
    if value is None:
        return [np.array([0.1, -0.2, -0.9])]
    if isinstance(value, np.ndarray):
        return [value * 1.25 + 0.125, value * 0.75 + 0.5, value + 1.0]
    return [value * 1.25 + 0.125, value * 0.8, value + 1.0, value * 2.0, value * 0.5]


def other_value(cls, name):
    """A value of field `name` different from the default that the constructor accepts."""
    default = getattr(cls(), name)
    for value in candidates(default):
        try:
            cls(**{name: value})
        except ValueError:
            continue
        return value
    pytest.fail(f"{cls.__name__}.{name}: no valid value other than {default!r} found")


def test_every_struct_with_validate_is_bound_from_a_field_table():
    with_validate = {name for name, obj in vars(_core).items()
                     if inspect.isclass(obj) and hasattr(obj, "validate")}
    assert with_validate == {c.__name__ for c in CONFIGS}
    for cls in CONFIGS:
        names = cls.fields()
        assert len(names) == len(set(names)) > 0, cls
        # every settable property is in the table, and nothing else is
        settable = {k for k, v in vars(cls).items()
                    if isinstance(v, property) and v.fset is not None}
        assert settable == set(names), cls


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda c: c.__name__)
def test_every_field_is_a_keyword_a_property_and_in_the_repr(cls):
    signature = cls.__init__.__doc__.splitlines()[0]
    assert re.findall(r"(\w+): ", signature.split("*,", 1)[1]) == list(cls.fields()), signature
    for name in cls.fields():
        value = other_value(cls, name)
        by_keyword = cls(**{name: value})
        assert same(getattr(by_keyword, name), value), name
        by_property = cls()
        setattr(by_property, name, value)
        assert same(getattr(by_property, name), value), name
        by_property.validate()
        assert same(by_keyword, by_property), name
        text = repr(by_keyword)
        assert text.startswith(cls.__name__ + "(") and f"{name}=" in text, text
        if isinstance(value, float):
            assert f"{name}={value!r}" in text, text


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda c: c.__name__)
def test_the_repr_rebuilds_the_struct(cls):
    changed = cls(**{name: other_value(cls, name) for name in cls.fields()[:1]})
    for obj in (cls(), changed):
        rebuilt = eval(repr(obj), dict(vars(_core)), {"inf": math.inf, "nan": math.nan})
        assert same(rebuilt, obj), repr(obj)


@pytest.mark.parametrize(("cls", "kwargs", "named"), [
    (m.VehicleParams, {"mass": -1.0}, "mass"),
    (m.Gains, {"kpsi": -1.0}, "kpsi"),
    (m.ControllerConfig, {"rest_speed": -1.0}, "rest_speed"),
    (m.ControllerConfig, {"max_thrust": 0.1}, "max_thrust"),
    (m.ProjectorOptions, {"max_iterations": -1}, "max_iterations"),
    (m.SimulatorConfig, {"physics_rate": -5.0}, "physics_rate"),
    (m.AttitudeGains, {"rate_kp": [-1.0, 1.0, 1.0]}, "rate_kp"),
    (m.Hold, {"stiffness": -1.0}, "stiffness"),
    (m.Payload, {"mass": -1.0}, "mass"),
    (m.Wind, {"gust_intensity": -1.0}, "gust_intensity"),
    (m.ModelMismatch, {"mass_scale": 0.0}, "mass_scale"),
    (m.FlightMetricsOptions, {"final_window": -1.0}, "final_window"),
], ids=lambda v: v.__name__ if inspect.isclass(v) else None)
def test_a_bad_keyword_raises_value_error_naming_it(cls, kwargs, named):
    with pytest.raises(ValueError, match=named):
        cls(**kwargs)


def test_config_dicts_are_every_field_by_name():
    d = scenarios.simulator_dict(m.SimulatorConfig(latency=0.002))
    assert list(d) == list(m.SimulatorConfig.fields())
    assert d["latency"] == 0.002 and list(d["attitude_gains"]) == list(m.AttitudeGains.fields())
    assert scenarios.vehicle_dict(m.VehicleParams())["inertia"] == list(m.VehicleParams().inertia)
    assert scenarios.config_dict(m.ControllerConfig())["time_source"] == "projection"


# --- the command line -----------------------------------------------------------------------


def text_of(value) -> str:
    if isinstance(value, enum.Enum):
        return value.name
    if isinstance(value, np.ndarray):
        return ",".join(repr(float(v)) for v in value)
    return str(value)


def test_the_cli_sets_every_plain_field_it_reads_from_fields():
    scenario = scenarios.get_scenario("circle")
    for prefix, cls in (("sim", m.SimulatorConfig), ("vehicle", m.VehicleParams)):
        for name in cls.fields():
            value = other_value(cls, name)
            if hasattr(type(value), "fields"):
                continue  # a nested struct has no text form
            _, sim, vehicle, _ = cli._split_settings(scenario, [(f"{prefix}.{name}", text_of(value))])
            got = getattr(sim if prefix == "sim" else vehicle, name)
            assert np.allclose(got, value), (prefix, name, got, value)
    options = cli._controller_options(m.ControllerConfig())
    assert options == [f for f in m.ControllerConfig.fields()
                       if f not in ("vehicle", "gains", "time_source", "projector")]
    for name in options:
        value = other_value(m.ControllerConfig, name)
        _, _, _, chosen = cli._split_settings(scenario, [(f"controller.{name}", text_of(value))])
        assert same(chosen[name], value), name
    gains = cli._gains([(name, text_of(other_value(m.Gains, name))) for name in m.Gains.fields()])
    for name in m.Gains.fields():
        assert same(getattr(gains, name), other_value(m.Gains, name)), name


def test_the_cli_knows_only_what_fields_lists(monkeypatch):
    monkeypatch.setattr(m.Gains, "fields", staticmethod(lambda: ["kp", "kpsi"]))
    with pytest.raises(cli.UsageError, match="unknown gain 'kd'; expected kp or kpsi"):
        cli._gains([("kd", "1")])
    monkeypatch.setattr(m.SimulatorConfig, "fields", staticmethod(lambda: ["latency"]))
    scenario = scenarios.get_scenario("circle")
    with pytest.raises(cli.UsageError, match="no field 'seed'; known: latency"):
        cli._split_settings(scenario, [("sim.seed", "3")])


@pytest.mark.parametrize(("kind", "cls"), [("hold", m.Hold), ("wind", m.Wind),
                                           ("payload", m.Payload), ("mismatch", m.ModelMismatch)])
def test_every_disturbance_field_is_a_key_of_its_spec(kind, cls):
    for name in cls.fields():
        value = other_value(cls, name)
        spec = cli.parse_disturbance(f"{kind}:{name}={text_of(value)}")
        assert same(getattr(spec.build(), name), value), (kind, name)
