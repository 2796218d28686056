"""`spool run frac-support`: the gas engine's 12000 psi upshift (dissertation section 4.3) with a transient
support of section 4.4, and the study `make demo` runs over their sizes (`spool.support_study.run_support_study`).

* With no support the run is frac-shift's: the same stall at the same time, the same trace.
* A support at the size the study (README) reports completes the upshift; the relief at the largest
  size studied still stalls (the study finds none that completes).
* The commands follow the shift schedule; bad sizes and a support the FMU lacks are one-line errors.

The supports' physics (energy = integral of power, the tank's and the relief's mass balances) is tested
with the FMUs (physics/tests, tests/test_relief.py), not here.
"""

from __future__ import annotations

import numpy as np
import pytest

from exercise import DIST
import test_plots
from test_cli import spool
from spool.support_study import SUPPORT_SERIES, completing, refined_points, support_verdict
from spool.frac import CLUTCH_CLOSED_S, GEAR_COMMAND_S
from spool.plots import support_study_figure
from spool.scenarios import SCENARIOS, run_scenario
from spool.scenarios.support import HOLD_S, support_of

NEEDED = ("GasEngine", "FracDriveline")
#: (options, whether the upshift completes): sizes the study reports (README, "Transient support")
STUDY_CASES = (
    pytest.param({"support": "turbo-assist", "assist-kw": 40.0}, True, id="turbo-assist 40 kW completes"),
    # cut at once after it overboosted the engine: its wastegate is open, the turbocharger cannot carry on
    pytest.param({"support": "turbo-assist", "assist-kw": 100.0}, False, id="turbo-assist 100 kW stalls"),
    pytest.param({"support": "turbo-assist", "assist-kw": 100.0, "fade-s": 10.0}, True,
                 id="turbo-assist 100 kW faded out completes"),
    pytest.param({"support": "air-assist", "tank-l": 500.0}, True, id="air-assist 500 L completes"),
    pytest.param({"support": "air-assist", "tank-l": 250.0}, False, id="air-assist 250 L stalls"),
    # the full load comes back as a step when it shuts
    pytest.param({"support": "relief", "relief-s": 3.0}, False, id="relief 3 s stalls"),
)
SCENARIO = SCENARIOS["frac-support"]
drawn = test_plots.drawn  # the figures saved, a fixture


@pytest.fixture(scope="module", autouse=True)
def _fmus():
    missing = [n for n in NEEDED if not (DIST / f"{n}.fmu").is_file()]
    if missing:
        pytest.skip(f"not built yet: {', '.join(missing)}")


def run(options: dict):
    return run_scenario("frac-support", {**options, "fmu": str(DIST)})


@pytest.fixture(scope="module")
def unsupported():
    return run({"support": "none"})


@pytest.fixture(scope="module")
def frac_shift():
    return run_scenario("frac-shift", {"engine": "gas", "pressure-psi": 12000.0, "fmu": str(DIST)})


def test_without_support_the_gas_engine_stalls_as_frac_shift_does(unsupported, frac_shift):
    s, ref = unsupported.summary, frac_shift.summary
    assert s["stalled"] and not s["completed"]
    for key in ("min_engine_speed_after_shift_rpm", "min_speed_rpm", "volume_not_pumped_gal",
                "wide_open_throttle_s", "pump_speed_after_rpm", "peak_impeller_torque_lbft"):
        assert s[key] == ref[key], key
    mine, theirs = unsupported.cases[0].trace, frac_shift.cases[0].trace
    assert mine.names == theirs.names  # no support: no extra input recorded
    np.testing.assert_array_equal(mine.data, theirs.data)
    assert s["stalled_at_s"] == float(theirs.time[np.argmax(theirs["stalled"] > 0.5)])
    assert s["support_size"] is None and s["relief_volume_gal"] == 0.0


def available(kind: str) -> bool:
    try:
        SCENARIO.support(SCENARIO.normalize({"support": kind, "fmu": str(DIST)}))
    except ValueError:
        return False
    return True


@pytest.mark.parametrize("options, completes", STUDY_CASES)
def test_the_study_sizes_give_the_study_outcome(options, completes):
    if not available(options["support"]):
        pytest.skip(f"the FMUs in {DIST} have no {options['support']} yet")
    s = run(options).summary
    assert s["completed"] is completes and s["stalled"] is not completes
    used = {"turbo-assist": "assist_energy_kj", "air-assist": "air_used_kg", "relief": "relief_volume_gal"}
    assert s[used[options["support"]]] > 0


def test_the_commands_follow_the_shift():
    opts = SCENARIO.normalize({"support": "turbo-assist", "assist-kw": 80.0, "lead-s": 1.5})
    assist = support_of(opts)
    assert assist.engine_parameters == {"turbo_assist_rating": 80e3}
    on = [t for t in np.arange(0.0, 40.0, 0.005) if assist(t)[0]["turbo_assist_power"] > 0]
    assert on[0] == pytest.approx(GEAR_COMMAND_S - 1.5) and on[-1] == pytest.approx(CLUTCH_CLOSED_S + HOLD_S - 0.005)
    relief = support_of(SCENARIO.normalize({"support": "relief", "relief-s": 0.5}))
    assert relief(GEAR_COMMAND_S) == ({}, {"relief_command": 1.0})
    assert relief(GEAR_COMMAND_S + 0.5) == ({}, {"relief_command": 0.0})
    faded = support_of(SCENARIO.normalize({"support": "relief", "relief-s": 0.5, "fade-s": 2.0}))
    assert [faded.level(GEAR_COMMAND_S + dt) for dt in (0.5, 1.5, 2.5, 3.0)] == pytest.approx([1.0, 0.5, 0.0, 0.0])
    air = support_of(SCENARIO.normalize({"support": "air-assist", "tank-l": 250.0, "tank-bar": 30.0}))
    assert air.engine_parameters["air_tank_volume"] == 0.25
    assert air.engine_parameters["air_tank_initial_pressure"] == pytest.approx(31.01325e5)  # gauge + 1 atm
    assert support_of(SCENARIO.normalize({}))(GEAR_COMMAND_S) == ({}, {})


@pytest.mark.parametrize("args, message", [
    (("--support", "turbo-assist", "--assist-kw", "-5"), "--assist-kw must be at least 0"),
    (("--support", "turbo-assist", "--lead-s", "40"), "--lead-s must be at most 31"),
    (("--support", "air-assist", "--tank-l", "0"), "--tank-l must be above 0"),
    (("--support", "relief", "--relief-s", "-1"), "--relief-s must be at least 0"),
    (("--support", "air-assist", "--engine", "diesel"), "only GasEngine has an air boost"),
])
def test_a_bad_support_is_a_one_line_error(args, message, tmp_path):
    r = spool("run", "frac-support", *args, "--fmu", DIST, "--out", tmp_path)
    assert r.returncode == 1 and message in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def rows(outcomes: dict) -> list[dict]:
    return [{"relief-s": size, "completed": done} for size, done in outcomes.items()]


def test_the_study_reports_the_smallest_size_that_completes_and_refines_below_it():
    assert completing(rows({0.5: False, 1.0: True, 2.0: True}), "relief-s") == [1.0, 2.0]
    assert completing(rows({0.5: False, 2.0: False}), "relief-s") == []
    relief = next(s for s in SUPPORT_SERIES if s.support == "relief")
    sizes = [p["relief-s"] for p in refined_points(relief, rows({0.5: False, 1.5: True, 2.0: False}))]
    assert sizes == pytest.approx([0.75, 1.0, 1.25])
    assert refined_points(relief, rows({0.5: False, 2.0: False})) == []


def test_the_study_says_which_size_completes_and_why_the_others_fail():
    turbo = SUPPORT_SERIES[0]
    stalled = {"completed": False, "stalled": True, "support_size_unit": "kW", "support_off_s": 35.0}
    done = {"completed": True, "stalled": False, "support_size_unit": "kW", "min_engine_speed_after_shift_rpm": 1300.0,
            "max_engine_speed_after_shift_rpm": 1977.0, "max_turbo_speed_krpm": 46.6, "assist_energy_kj": 200.0}
    line, size = support_verdict(turbo, [{"assist-kw": 20.0, **stalled, "stalled_at_s": 36.0},
                                         {"assist-kw": 40.0, **done},
                                         {"assist-kw": 100.0, **stalled, "stalled_at_s": 38.1}])
    assert size == 40.0 and "completes from 40 kW" in line and "electrical energy used 200.0 kJ" in line
    assert "larger sizes fail (100 kW: they stall +3.1 to +3.1 s from the support going off)" in line
    line, size = support_verdict(turbo, [{"assist-kw": 20.0, **stalled, "stalled_at_s": 36.0}])
    assert size == 20.0 and "no size from 20 to 20 kW completes" in line and "+1.0 to +1.0 s" in line


def test_the_study_figure_has_labelled_axes_with_units(drawn, tmp_path):
    cases = [{"assist-kw": kw, "completed": kw >= 40, "stalled": kw < 40, "min_engine_speed_after_shift_rpm":
              1400.0 if kw >= 40 else 0.0, "commanded_rpm_after_shift": 1595.0, "gear_command_s": 31.0,
              "support_off_s": 35.0, "stalled_at_s": None if kw >= 40 else 34.5, "assist_energy_kj": 4.0 * kw}
             for kw in (20.0, 40.0, 60.0)]
    support_study_figure([{"title": "turbo-assist", "xlabel": "turbo assist power [kW]", "key": "assist-kw",
                           "rows": cases, "used": "assist_energy_kj", "used_label": "energy [kJ]", "smallest": 40.0}],
                         tmp_path / "study.png", baseline_rpm=0.0)
    test_plots.assert_axes_labelled(drawn)
