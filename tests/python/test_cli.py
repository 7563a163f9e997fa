"""The manreg command line: outputs, error messages and exit codes."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from manreg_core import cli

FIGURE8 = Path(cli.__file__).resolve().parent / "data" / "figure8.csv"


def run(capsys, *argv):
    """main(argv) -> (exit code, stdout, stderr); argparse's SystemExit becomes the code."""
    try:
        code = cli.main(list(argv))
    except SystemExit as e:  # argparse: --help, --version, usage errors
        code = e.code if isinstance(e.code, int) else 1
    out, err = capsys.readouterr()
    return code, out, err


def test_help_shows_examples(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "manreg paper" in out and "simulate" in out
    for sub in ("paper", "simulate"):
        code, out, _ = run(capsys, sub, "--help")
        assert code == 0 and "example" in out and f"manreg {sub}" in out


def test_version(capsys):
    import manreg_core

    code, out, _ = run(capsys, "--version")
    assert code == 0 and out.strip() == f"manreg {manreg_core.__version__}"


def test_python_dash_m_runs_the_cli():
    proc = subprocess.run([sys.executable, "-m", "manreg_core", "--version"], capture_output=True,
                          text=True, timeout=60, env=os.environ.copy())
    assert proc.returncode == 0 and proc.stdout.startswith("manreg ")


@pytest.mark.parametrize("argv,names", [
    (["simulate", "--controller", "pid"], ["--controller", "pid"]),
    (["simulate", "--scenario", "loop"], ["--scenario", "loop"]),
    (["simulate", "--duration", "-1"], ["--duration"]),
    (["simulate", "--offset", "1,2"], ["--offset"]),
    (["simulate", "--disturbance", "storm:mean=1,0,0"], ["--disturbance", "storm"]),
    (["simulate", "--disturbance", "wind:speed=3"], ["--disturbance", "speed"]),
    (["simulate", "--disturbance", "wind:mean=1,0"], ["--disturbance", "mean"]),
    (["simulate", "--disturbance", "payload:mass=-0.005"], ["--disturbance", "mass"]),
    (["simulate", "--set", "hold_tme=3"], ["--set", "hold_tme"]),
    (["simulate", "--set", "hold_time=soon"], ["--set", "hold_time"]),
    (["simulate", "--set", "sim.warp=2"], ["--set", "warp"]),
    (["simulate", "--set", "vehicle.mass=-1"], ["--set", "mass"]),
    (["simulate", "--gain", "kq=3"], ["--gain", "kq"]),
    (["simulate", "--gain", "kp=-1"], ["--gain", "kp"]),
    (["simulate", "--scenario", "circle", "--trajectory", "x.csv"], ["--trajectory"]),
    (["simulate", "--scenario", "circle", "--start-time", "1"], ["--start-time"]),
    (["simulate", "--set", "sim.physics_rate=0"], ["--set", "physics_rate"]),
    (["simulate", "--disturbance", "hold:angular_damping=0.05"], ["angular_damping"]),
    (["simulate", "--scenario", "payload-turn", "--set", "thread_length=0.5"], ["thread_length"]),
    (["paper", "--hold-time", "-2"], ["--hold-time"]),
    (["paper", "--format", "gif"], ["--format"]),
    (["fly"], ["fly"]),
])
def test_usage_errors_name_the_argument_and_exit_2(capsys, tmp_path, argv, names):
    code, out, err = run(capsys, *argv, *(["--out", str(tmp_path)] if argv[0] != "fly" else []))
    assert code == 2, err
    for n in names:
        assert n in err, (n, err)
    assert not list(tmp_path.iterdir())  # nothing written


def test_unreadable_and_malformed_trajectory_files_exit_1(capsys, tmp_path):
    missing = tmp_path / "missing.csv"
    code, _, err = run(capsys, "simulate", "--trajectory", str(missing), "--out", str(tmp_path / "o"))
    assert code == 1 and "--trajectory" in err and "missing.csv" in err and "no such file" in err
    bad = tmp_path / "bad.csv"
    bad.write_text("duration,x^0\n1.0,zero\n")
    code, _, err = run(capsys, "simulate", "--trajectory", str(bad), "--out", str(tmp_path / "o"))
    assert code == 1 and "bad.csv" in err and "not a valid Crazyswarm trajectory" in err
    # Two pieces that do not join: refused, named, unless --max-gap allows the jump.
    jump = tmp_path / "jump.csv"
    jump.write_text("duration\n" + "1," + "0," * 16 + "1" + ",0" * 15 + "\n"
                    + "1,0.4" + ",0" * 15 + ",1" + ",0" * 15 + "\n")
    code, _, err = run(capsys, "simulate", "--trajectory", str(jump), "--out", str(tmp_path / "o"))
    assert code == 1 and "jump.csv" in err and "piece 2 starts 0.4 m" in err and "max_gap" in err
    code, _, err = run(capsys, "simulate", "--trajectory", str(jump), "--max-gap", "inf",
                       "--controller", "tracking", "--no-figures", "--quiet",
                       "--out", str(tmp_path / "o"))
    assert code == 0, err
    code, _, err = run(capsys, "simulate", "--trajectory", str(jump), "--max-gap", "-1",
                       "--out", str(tmp_path / "o"))
    assert code == 2 and "--max-gap" in err


def test_parse_disturbance_specs():
    w = cli.parse_disturbance("wind:mean=0.5,0,0,gust=0.3,seed=1")
    assert w.kind == "wind" and dict(w.kwargs) == {"mean": (0.5, 0.0, 0.0), "gust_intensity": 0.3,
                                                   "seed": 1}
    h = cli.parse_disturbance("hold:start=0,end=5")
    assert dict(h.kwargs) == {"start": 0.0, "end": 5.0}
    p = cli.parse_disturbance("payload:mass=0.005,length=1.0")
    assert dict(p.kwargs) == {"mass": 0.005, "thread_length": 1.0}
    m = cli.parse_disturbance("mismatch:mass_scale=1.1")
    assert dict(m.kwargs) == {"mass_scale": 1.1}
    assert cli.parse_disturbance("none") is None
    import manreg_core as mc

    built = w.build()
    assert isinstance(built, mc.Wind) and built.gust_intensity == 0.3 and built.seed == 1


def assert_close(want, got, where="$"):
    """Equal structure and text; numbers (also numeric csv text) to 1e-9 relative: libm's last digit."""
    assert type(want) is type(got), where
    if isinstance(want, dict):
        assert want.keys() == got.keys(), where
        for k in want:
            assert_close(want[k], got[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert len(want) == len(got), where
        for i, (w, g) in enumerate(zip(want, got)):
            assert_close(w, g, f"{where}[{i}]")
    elif isinstance(want, (int, float)) and not isinstance(want, bool):
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12, nan_ok=True), where
    elif isinstance(want, str) and want != got:
        assert float(got) == pytest.approx(float(want), rel=1e-9, abs=1e-12, nan_ok=True), where
    else:
        assert want == got, where


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_paper_writes_metrics_and_figures(capsys, tmp_path):
    code, out, err = run(capsys, "paper", "--out", str(tmp_path))
    assert code == 0, err
    rows = read_rows(tmp_path / "metrics.csv")
    assert [(r["scenario"], r["controller"]) for r in rows] == [
        ("hold-circle", "tracking"), ("hold-circle", "maneuver-regulation"),
        ("payload-turn", "tracking"), ("payload-turn", "maneuver-regulation")]
    for key in ("peak_speed", "max_path_distance", "thrust_saturated_time", "crashed",
                "reconverge_time"):
        assert key in rows[0]
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert len(data["results"]) == 4
    assert data["setup"]["gains"]["kp"] == pytest.approx([12.5, 12.5, 39.0625])
    assert data["setup"]["scenarios"]["hold-circle"]["parameters"]["hold_time"] == 5.0
    # the table is printed
    assert "hold-circle" in out and "maneuver-regulation" in out and "peak speed" in out
    for name in ("hold-circle.png", "payload-turn.png", "payload-turn_maneuver-regulation.png",
                 "payload-turn_tracking.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    # docs/paper holds this command's output (`manreg paper --out docs/paper`): it must not lag.
    docs = Path(__file__).resolve().parents[2] / "docs" / "paper"
    assert_close(read_rows(docs / "metrics.csv"), rows)
    assert_close(json.loads((docs / "metrics.json").read_text()), data)


def test_paper_hold_time_option(capsys, tmp_path):
    code, _, err = run(capsys, "paper", "--out", str(tmp_path), "--hold-time", "2", "--no-figures",
                       "--quiet")
    assert code == 0, err
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert data["setup"]["scenarios"]["hold-circle"]["parameters"]["hold_time"] == 2.0
    assert not list(tmp_path.glob("*.png"))


def test_simulate_trajectory_file_writes_log_and_figures(capsys, tmp_path):
    code, out, err = run(capsys, "simulate", "--trajectory", str(FIGURE8), "--offset", "0,0,-1.2",
                         "--start-time", "1.05", "--controller", "maneuver-regulation",
                         "--duration", "3", "--disturbance", "wind:mean=0.5,0,0,gust=0.2,seed=3",
                         "--log-format", "csv", "--format", "pdf", "--out", str(tmp_path))
    assert code == 0, err
    log = read_rows(tmp_path / "figure8_maneuver-regulation.csv")
    assert len(log) > 100
    assert float(log[0]["p_z"]) == pytest.approx(-1.2, abs=1e-9)  # the offset, NED
    assert (tmp_path / "figure8.pdf").read_bytes()[:4] == b"%PDF"
    rows = read_rows(tmp_path / "metrics.csv")
    assert [r["controller"] for r in rows] == ["maneuver-regulation"]
    assert float(rows[0]["peak_speed"]) > 1.0  # entered in flight: the figure8's speed


def test_simulate_controller_options(capsys, tmp_path):
    """controller.FIELD reaches both controllers: without the rest rule maneuver regulation
    cannot leave the file's start at rest (pi = 0, a_d(0) = 0), with it it flies."""
    speeds = {}
    for rest in ("0", "0.02"):
        out = tmp_path / rest
        code, _, err = run(capsys, "simulate", "--trajectory", str(FIGURE8), "--duration", "3",
                           "--controller", "maneuver-regulation", "--no-figures",
                           "--set", f"controller.rest_speed={rest}", "--out", str(out))
        assert code == 0, err
        speeds[rest] = float(read_rows(out / "metrics.csv")[0]["peak_speed"])
    assert speeds["0"] < 1e-3 < 0.5 < speeds["0.02"]
    code, _, err = run(capsys, "simulate", "--set", "controller.max_thrust=0.1",
                       "--out", str(tmp_path / "x"))
    assert code == 2 and "max_thrust" in err  # below the hover thrust
    code, _, err = run(capsys, "simulate", "--set", "controller.gains=1", "--out", str(tmp_path / "x"))
    assert code == 2 and "not a ControllerConfig option" in err


def test_simulate_scenario_with_settings(capsys, tmp_path):
    code, out, err = run(capsys, "simulate", "--scenario", "hold-circle", "--set", "hold_time=1",
                         "--set", "after_release=2", "--set", "sim.log_decimation=5",
                         "--gain", "kpsi=2", "--no-figures", "--out", str(tmp_path))
    assert code == 0, err
    import numpy as np

    log = np.load(tmp_path / "hold-circle_tracking.npz")
    t = log["t"]
    assert t[-1] == pytest.approx(1.0 + 1.0 + 2.0, abs=0.01)  # hover + hold + after
    assert np.median(np.diff(t)) == pytest.approx(0.005)
    data = json.loads((tmp_path / "metrics.json").read_text())
    assert data["setup"]["gains"]["kpsi"] == 2.0
    assert {r["controller"] for r in data["results"]} == {"tracking", "maneuver-regulation"}


def test_a_crash_is_a_result_not_an_error(capsys, tmp_path):
    """A vehicle far too heavy for its motors falls: exit 0 and 'crashed' in the table."""
    code, out, err = run(capsys, "simulate", "--scenario", "circle", "--controller", "tracking",
                         "--disturbance", "mismatch:mass_scale=2.5", "--duration", "4",
                         "--no-figures", "--out", str(tmp_path))
    assert code == 0, err
    rows = read_rows(tmp_path / "metrics.csv")
    assert rows[0]["crashed"] == "True"
    assert "crashed" in out
