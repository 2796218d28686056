"""The `spool` command as a user runs it: files written, one-line summary, errors with a message."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exercise import DIST
from spool.cosim import Trace
from spool.units import nm_to_lbft, rads_to_rpm
from spool.scenarios import SCENARIOS

SPOOL = Path(sys.executable).with_name("spool")


def spool(*args, timeout=300, env=None):
    cmd = [str(SPOOL)] if SPOOL.exists() else [sys.executable, "-m", "spool"]
    return subprocess.run(cmd + [str(a) for a in args], capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture
def simplified_fmu():
    path = DIST / "SimplifiedDiesel.fmu"
    if not path.is_file():
        pytest.fail(f"{path} is missing: `make fmus` must build it")
    return path


def test_genset_load_step_writes_summary_trace_and_plots(simplified_fmu, tmp_path):
    out = tmp_path / "genset"
    run = spool("run", "genset-load-step", "--engine", "simplified", "--fmu", simplified_fmu, "--out", out)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.strip().splitlines()
    assert len(lines) == 1 and "Hz" in lines[0], run.stdout
    summary = json.loads((out / "summary.json").read_text())
    for key in ("max_speed_deviation_pct", "recovery_time_s", "min_speed_rpm", "stalled",
                "frequency_nadir_hz", "frequency_dip_pct", "iso8528_class"):
        assert key in summary, key
    assert isinstance(summary["stalled"], bool)
    assert summary["rated_frequency_hz"] == pytest.approx(60.0)
    assert summary["frequency_dip_pct"] == pytest.approx(summary["max_speed_deviation_pct"])
    assert summary["shaft_inertia_kgm2"] == 100.0
    assert summary["frequency_nadir_hz"] < 60.0
    for png in ("speed.png", "torque.png", "frequency.png"):
        assert (out / png).stat().st_size > 10_000, png
    with open(out / "trace.csv") as f:
        header = next(csv.reader(f))
    # each heading carries its unit (a flag has none); summary.json lists the same units
    assert header[:3] == ["time [s]", "speed_setpoint [rad/s]", "load_torque [N.m]"]
    assert {"engine_speed [rad/s]", "brake_torque [N.m]", "stalled"} <= set(header)
    assert summary["trace_units"]["engine_speed"] == "rad/s"


def test_units_display_writes_the_trace_in_rpm_and_lbft(simplified_fmu, tmp_path):
    """`--units display` converts every column with a display unit by the FMU's own factor."""
    args = ("run", "simplified-ramp", "--from-lbft", "700", "--to-lbft", "2200", "--after-s", "2",
            "--fmu", simplified_fmu, "--no-plots")
    assert spool(*args, "--out", tmp_path / "si").returncode == 0
    run = spool(*args, "--units", "display", "--out", tmp_path / "shown")
    assert run.returncode == 0, run.stderr
    si, shown = (Trace.read_csv(tmp_path / d / "trace.csv") for d in ("si", "shown"))
    assert si.units["engine_speed"] == "rad/s" and shown.units["engine_speed"] == "rpm"
    assert shown.units["load_torque"] == "lbf.ft" and shown.units["time"] == "s"
    np.testing.assert_allclose(shown["engine_speed"], rads_to_rpm(si["engine_speed"]), rtol=1e-9)
    np.testing.assert_allclose(shown["load_torque"], nm_to_lbft(si["load_torque"]), rtol=1e-9)
    np.testing.assert_array_equal(shown.time, si.time)
    summary = json.loads((tmp_path / "shown" / "summary.json").read_text())
    assert {k: u for k, u in summary["trace_units"].items() if u} == shown.units
    # 10 significant digits, not 17
    with open(tmp_path / "si" / "trace.csv") as f:
        next(f)
        assert max(len(v.lstrip("-").replace(".", "").lstrip("0").split("e")[0]) for v in next(f).split(",")) <= 10


def test_run_reports_a_refused_load_with_the_fmus_message(simplified_fmu, tmp_path):
    run = spool("run", "simplified-ramp", "--fmu", simplified_fmu, "--from-lbft", "20000", "--to-lbft", "21000",
                "--out", tmp_path / "x")
    assert run.returncode == 1
    assert "fmi2ExitInitializationMode" in run.stderr, run.stderr


def test_run_names_a_missing_fmu(tmp_path):
    run = spool("run", "diesel-ramp", "--fmu", tmp_path / "nowhere", "--out", tmp_path / "x")
    assert run.returncode == 1 and "make fmus" in run.stderr, run.stderr


def test_unknown_option_is_a_usage_error(tmp_path):
    run = spool("run", "simplified-ramp", "--pressure-psi", "3000", "--out", tmp_path)
    assert run.returncode == 2
    # the scenario's own usage, not the top-level one
    assert "spool run simplified-ramp" in run.stderr and "--pressure-psi" in run.stderr, run.stderr


@pytest.mark.parametrize("command", ["run", "sweep", "sensitivity"])
def test_an_abbreviated_option_is_not_taken_for_another(command, tmp_path):
    """`--rat 3` is a typo, not --rate-lbft-s 3: argparse's prefix matching would run 3 lb-ft/s."""
    run = spool(command, "gas-ramp", "--rat", "3", "--out", tmp_path)
    assert run.returncode == 2 and "--rat" in run.stderr, run.stderr


def _help_commands():
    yield ("--help",)
    for command in ("run", "sweep", "sensitivity", "demo", "turbo"):
        yield (command, "--help")
    for name in SCENARIOS:
        yield ("run", name, "--help")
        yield ("sweep", name, "--help")
        yield ("sensitivity", name, "--help")
    for tool in ("normalize", "size", "points", "plot"):
        yield ("turbo", tool, "--help")


@pytest.mark.parametrize("args", list(_help_commands()), ids=" ".join)
def test_every_help_prints_without_a_traceback(args):
    run = spool(*args, timeout=60)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    assert "usage:" in run.stdout


@pytest.mark.parametrize("value", ["0", "-500", "nan"])
def test_a_non_positive_rate_is_refused_before_running(value, tmp_path):
    run = spool("run", "diesel-ramp", "--rate-lbft-s", value, "--out", tmp_path / "x", timeout=60)
    assert run.returncode == 1 and "--rate-lbft-s must be above 0" in run.stderr, run.stderr
    assert not (tmp_path / "x").exists(), "refused before anything ran or was written"


def test_an_out_that_is_a_file_is_refused_before_running(tmp_path):
    f = tmp_path / "taken"
    f.write_text("")
    run = spool("run", "diesel-ramp", "--out", f, timeout=60)
    assert run.returncode == 1 and "is a file, not a folder" in run.stderr, run.stderr


def test_a_parameter_that_is_not_a_number_is_named(simplified_fmu, tmp_path):
    run = spool("run", "simplified-ramp", "--fmu", simplified_fmu, "--param", "shaft_inertia=abc",
                "--out", tmp_path / "x", timeout=60)
    assert run.returncode == 1 and "shaft_inertia = 'abc'" in run.stderr and "Real" in run.stderr, run.stderr
    assert "Traceback" not in run.stderr


def test_an_fmu_error_names_its_function_once(simplified_fmu, tmp_path):
    run = spool("run", "simplified-ramp", "--fmu", simplified_fmu, "--from-lbft", "20000", "--to-lbft", "21000",
                "--out", tmp_path / "x", timeout=60)
    assert run.returncode == 1 and run.stderr.count("fmi2ExitInitializationMode") == 1, run.stderr


def test_sweep_on_a_2x1_grid_with_two_workers(simplified_fmu, tmp_path):
    out = tmp_path / "sweep"
    run = spool("sweep", "simplified-ramp", "--grid", "rate-lbft-s=833,1666", "--grid", "rpm=1800",
                "--from-lbft", "2200", "--to-lbft", "3700", "--after-s", "8", "--workers", "2",
                "--fmu", simplified_fmu, "--out", out)
    assert run.returncode == 0, run.stderr
    assert "2 cases" in run.stdout
    with open(out / "sweep.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["rate-lbft-s"] for r in rows] == ["833", "1666"]
    assert all(r["rpm"] == "1800" and r["error"] == "" for r in rows), rows
    devs = [float(r["max_speed_deviation_pct"]) for r in rows]
    assert devs[0] < devs[1], "a faster ramp must dip deeper"
    assert (out / "sweep.png").stat().st_size > 5_000
    progress = [line for line in run.stderr.splitlines() if line.startswith("sweep: ")]
    assert [p.split()[1] for p in progress] == ["1/2", "2/2"], run.stderr


def test_sweep_with_a_failed_case_says_why_and_exits_1(simplified_fmu, tmp_path):
    run = spool("sweep", "simplified-ramp", "--grid", "from-lbft=700,20000", "--to-lbft", "2200", "--after-s", "4",
                "--workers", "1", "--fmu", simplified_fmu, "--out", tmp_path / "sweep")
    assert run.returncode == 1, run.stderr
    assert "case from-lbft=20000 failed" in run.stderr and "fmi2ExitInitializationMode" in run.stderr, run.stderr
    assert "1 failed" in run.stdout


def test_sweep_checks_every_grid_value_before_starting(tmp_path):
    run = spool("sweep", "simplified-ramp", "--grid", "rate-lbft-s=833,0", "--out", tmp_path / "sweep", timeout=60)
    assert run.returncode == 1 and "--rate-lbft-s must be above 0" in run.stderr, run.stderr
    assert "sweep: " not in run.stderr, "nothing ran"


def test_demo_writes_the_simplified_results(simplified_fmu, tmp_path):
    """What `make demo` runs: the simplified-ramp and genset results with plots, and a table; on a
    folder holding only SimplifiedDiesel.fmu, so that the runs of the other FMUs are listed as skipped
    (the whole demo takes minutes: each of its scenarios has its own tests)."""
    fmus = tmp_path / "fmus"
    fmus.mkdir()
    shutil.copy(simplified_fmu, fmus)
    run = spool("demo", "--out", tmp_path, "--fmu", fmus)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "skipped" in run.stdout and "FracManifold.fmu not built" in run.stdout, run.stdout
    assert "3700-5200lbft" in run.stdout and "0-750kW" in run.stdout, run.stdout
    for case in ("700-2200lbft", "2200-3700lbft", "3700-5200lbft"):
        assert (tmp_path / "simplified-ramp" / case / "speed.png").is_file()
    assert (tmp_path / "simplified-ramp" / "ramps.png").is_file()
    assert json.loads((tmp_path / "genset-load-step" / "summary.json").read_text())["engine"] == "SimplifiedDiesel"


#: One short run of every scenario, options as a user gives them (a few seconds each).
SHORT_RUNS = {
    "diesel-ramp": ("--from-lbft", "700", "--to-lbft", "2200", "--after-s", "1"),
    "simplified-ramp": ("--hold-s", "0.5", "--after-s", "1"),
    "gas-ramp": ("--after-s", "1"),
    "genset-load-step": ("--engine", "simplified", "--after-s", "2"),
    "microgrid": ("--engine", "simplified", "--step-at-s", "0.5", "--after-s", "1.5"),
    "frac-shift": ("--engine", "gas", "--stop-s", "35"),
    "frac-support": ("--support", "relief", "--relief-s", "0.5", "--stop-s", "35"),
    "frac-spread": ("--units", "2", "--step-s", "1", "--stop-s", "3", "--trip-unit", "1", "--trip-s", "2"),
    "engine-series": ("--engines", "800:25", "--steps-pct", "20", "--after-s", "2"),
}


def documented_summary_fields() -> set[str]:
    """The backticked names in the first column of docs/summary.md's tables."""
    text = (Path(__file__).parents[1] / "docs" / "summary.md").read_text()
    fields = set()
    for line in text.splitlines():
        if line.startswith("| `"):
            fields.update(f.strip() for f in line.split("|")[1].replace("`", "").split(","))
    return fields


def test_every_summary_field_a_scenario_writes_is_documented(tmp_path):
    assert set(SHORT_RUNS) == set(SCENARIOS)
    documented = documented_summary_fields()
    for name, args in SHORT_RUNS.items():
        run = spool("run", name, *args, "--fmu", DIST, "--no-plots", "--out", tmp_path / name)
        assert run.returncode == 0, run.stderr
        summary = json.loads((tmp_path / name / "summary.json").read_text())
        written = set(summary).union(*(set(c) for c in summary.get("cases", [])))
        assert written <= documented, f"{name}: not in docs/summary.md: {sorted(written - documented)}"
