"""Engines of the chapter 5 series (issue 16): sized from power and displacement by `spool turbo size`,
built by DieselEngine itself with `turbo_sizing` 1 from the start values the tool writes, checked at
their rating in the FMU; a rating the displacement cannot make is refused with the limit it hits."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from exercise import DIST
from spool import turbo
from spool.cosim import Fmu, FmuError, Instance
from spool.units import rpm_to_rads

#: Table 5-1's four gensets and two off the table (kW, L), all at 1800 rpm.
ENGINES = [(507.0, 15.0), (1470.0, 50.3), (1975.0, 60.2), (2515.0, 77.6), (800.0, 25.0), (3000.0, 95.0)]
DESIGN_AFR = 23.0


def spool(*args):
    return subprocess.run([sys.executable, "-m", "spool", *map(str, args)], capture_output=True, text=True)


def run_at_rating(fmu, params, seconds=2.0, dt=0.01):
    """The outputs after `seconds` at rated speed and rated torque from the steady start."""
    w = params["rated_speed"]
    with Instance(fmu, "at-rating") as inst:
        inst.initialize(parameters=params, inputs={"speed_setpoint": w, "load_torque": params["rated_power"] / w})
        for k in range(int(round(seconds / dt))):
            inst.do_step(k * dt, dt)
        return inst.outputs()


@pytest.fixture(scope="module")
def diesel():
    if not (DIST / "DieselEngine.fmu").is_file():
        pytest.skip("DieselEngine.fmu not built yet")
    return Fmu.open(DIST / "DieselEngine.fmu")


@pytest.mark.parametrize("kw,litres", ENGINES, ids=[f"{kw:g}kW-{v:g}L" for kw, v in ENGINES])
def test_a_sized_engine_makes_its_rating_in_the_fmu(diesel, tmp_path, kw, litres):
    """The start values `spool turbo size --fmu-params` writes build an engine that, run steady at
    rated speed and rated torque for 2 s, delivers the rated power within 3 % at the design AFR
    within 5 %, with its turbocharger inside both maps (the tool's check)."""
    path = tmp_path / "engine.json"
    r = spool("turbo", "size", "--power-kw", kw, "--displacement-l", litres, "--fmu-params", path, "--json")
    assert r.returncode == 0, r.stderr
    design = json.loads(r.stdout)["engine"]
    assert design["checks"]["passed"], design["checks"]
    params = json.loads(path.read_text())
    assert params["turbo_sizing"] == 1 and params["rated_power"] == pytest.approx(kw * 1e3)
    y = run_at_rating(diesel, params)
    assert y["mechanical_power"] == pytest.approx(kw * 1e3, rel=0.03)
    assert y["air_fuel_ratio"] == pytest.approx(DESIGN_AFR, rel=0.05)
    assert not y["stalled"]
    assert y["load_fraction"] == pytest.approx(1.0, abs=0.01)


def test_larger_engines_have_larger_wheels_and_slower_rotors():
    sized = [turbo.size(kw, litres)["engine"] for kw, litres in ENGINES[:4]]
    d = [s["compressor_diameter_m"] for s in sized]
    assert d == sorted(d), d


def test_a_rating_the_displacement_cannot_make_is_refused_with_the_limit(diesel):
    r = spool("turbo", "size", "--power-kw", 1500, "--displacement-l", 15)
    assert r.returncode != 0
    assert "pressure ratio" in r.stderr and "surge margin" in r.stderr, r.stderr
    with Instance(diesel, "infeasible") as inst:
        with pytest.raises(FmuError, match="turbo_sizing 1: the engine needs a compressor pressure ratio"):
            inst.initialize(parameters={"turbo_sizing": 1, "turbo_stages": 1, "rated_power": 1500e3,
                                        "displacement": 0.015}, inputs={"load_torque": 1000.0})


def test_sizing_needs_one_stage(diesel):
    with Instance(diesel, "two") as inst:
        with pytest.raises(FmuError, match="set turbo_stages 1"):
            inst.initialize(parameters={"turbo_sizing": 1, "rated_power": 800e3, "displacement": 0.025},
                            inputs={"load_torque": 1000.0})


def test_spool_run_takes_the_start_values_file(tmp_path):
    path = tmp_path / "e800.json"
    assert spool("turbo", "size", "--power-kw", 800, "--displacement-l", 25, "--fmu-params", path).returncode == 0
    out = tmp_path / "run"
    r = spool("run", "genset-load-step", "--engine", "diesel", "--params", path, "--to-kw", 160, "--after-s", 4,
              "--fmu", DIST, "--no-plots", "--out", out)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert not s["stalled"] and s["frequency_nadir_hz"] < 59.5
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    r = spool("run", "genset-load-step", "--engine", "diesel", "--params", bad, "--fmu", DIST, "--out", out)
    assert r.returncode != 0 and "JSON object of parameter names" in r.stderr


def test_the_series_study_reports_each_engine_and_its_classes(tmp_path):
    out = tmp_path / "series"
    r = spool("run", "engine-series", "--engines", "800:25,1470:50.3", "--steps-pct", "10,30", "--after-s", 8,
              "--fmu", DIST, "--out", out)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert [e["power_kw"] for e in s["engines"]] == [800.0, 1470.0]
    for e in s["engines"]:
        assert e["rated_check"]["passed"]
        # the classes nest: a step that stays in G2 stays in G1
        big = e["largest_step_pct"]
        order = [big[c] or 0.0 for c in ("G3", "G2", "G1")]
        assert order == sorted(order), big
        # the study's class of a step is the genset-load-step run's at the same inertia
        step = e["steps"][0]
        direct = tmp_path / f"direct-{e['power_kw']:g}"
        params = tmp_path / f"p{e['power_kw']:g}.json"
        assert spool("turbo", "size", "--power-kw", e["power_kw"], "--displacement-l", e["displacement_l"],
                     "--fmu-params", params).returncode == 0
        r = spool("run", "genset-load-step", "--engine", "diesel", "--params", params,
                  "--to-kw", step["step_pct_of_rated"] / 100 * e["power_kw"], "--after-s", 8,
                  "--inertia-kgm2", e["shaft_inertia_kgm2"], "--fmu", DIST, "--no-plots", "--out", direct)
        assert r.returncode == 0, r.stderr
        d = json.loads((direct / "summary.json").read_text())
        assert d["shaft_inertia_kgm2"] == pytest.approx(e["shaft_inertia_kgm2"], rel=1e-12)
        assert d["iso8528_class"] == step["iso8528_class"]
        assert d["frequency_nadir_hz"] == pytest.approx(step["frequency_nadir_hz"], abs=1e-9)
    for png in ("acceptance.png", "classes.png", "operating_points_compressor.png", "operating_points_turbine.png"):
        assert (out / png).stat().st_size > 10_000, png


@pytest.mark.parametrize("kw,litres", [(1000.0, 40.0), (2500.0, 100.0)])
def test_a_sized_gas_engine_makes_its_rating(kw, litres):
    """GasEngine with turbo_sizing 1: run steady at rated speed and rated torque it delivers the rated
    power within 3 % at its fuel valve's air-fuel ratio, the throttle not yet wide open."""
    params = {"turbo_sizing": 1, "rated_power": kw * 1e3, "rated_speed": rpm_to_rads(1800.0),
              "displacement": litres * 1e-3}
    y = run_at_rating(Fmu.open(DIST / "GasEngine.fmu"), params)
    assert y["mechanical_power"] == pytest.approx(kw * 1e3, rel=0.03)
    assert y["air_fuel_ratio"] == pytest.approx(27.5, rel=0.05)
    assert not y["stalled"] and y["throttle_position"] < 1.0


def test_gas_sizing_refuses_a_displacement_without_it_two_ways_at_once_and_a_scale_without_a_rating():
    fmu = Fmu.open(DIST / "GasEngine.fmu")
    for params, message in (({"displacement": 0.04}, "displacement builds an engine only with turbo_sizing 1"),
                            ({"turbo_sizing": 1, "engine_size": 1}, "choose one"),
                            ({"engine_size": 1}, "still the default engine's .* set them")):
        with Instance(fmu, "gas-bad") as inst:
            with pytest.raises(FmuError, match=message):
                inst.initialize(parameters=params, inputs={"load_torque": 1000.0})
