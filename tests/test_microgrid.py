"""Engine FMUs under the synchronous machine of an islanded ANDES grid (scenario `microgrid`).

Each engine takes three load steps from no load (15, 35 and 60 % of its rated
power) on the default island; the checks are against the runs' own physics:
the nadir is below nominal and deepens with the step, a bigger step never gets
a better ISO 8528-5 class, a moderate step recovers. The same FMU through fmpy
with the project's own generator model (genset-load-step, shaft_mode 0) must
agree with the ANDES route on the frequency dip within 10 % for the 15 % step
(one every engine takes clear of its limits), with the same rotating inertia
and the same electrical load (see docs/grid-port.md for what still differs
between the two machine models).

The runs are 8.5 s long (step at 0.5 s) to keep the suite short: a class
whose recovery needs longer is not granted, for every step alike.
"""

from __future__ import annotations

import json

import pytest

from exercise import DIST
from spool.metrics import class_rank
from spool.microgrid import GridError
from spool.results import write_result
from spool.scenarios import run_scenario

STEPS_PCT = (15.0, 35.0, 60.0)
MODERATE_PCT = 35.0
#: The step on which the two machine routes are compared: one that every engine takes clear of its
#: limits (at 35 % DieselEngine meets its smoke limit, GasEngine opens its throttle wide, and the
#: routes' different loads, P / omega against GENROU's, are amplified by the torque ceiling).
PORT_CHECK_PCT = 15.0
TIMING = {"step-at-s": 0.5, "after-s": 15.0}  # the lean-burn gas engine recovers in about 10 s
ENGINES = {"simplified": "SimplifiedDiesel", "diesel": "DieselEngine", "gas": "GasEngine"}


@pytest.fixture(scope="module", params=list(ENGINES))
def steps(request):
    """engine option -> {step %: summary} of the three load steps on the ANDES island."""
    name = ENGINES[request.param]
    if not (DIST / f"{name}.fmu").is_file():
        pytest.skip(f"{name}.fmu not built yet")
    results = {}
    for pct in STEPS_PCT:
        results[pct] = run_scenario("microgrid", {"engine": request.param, "to-pct": pct, "fmu": str(DIST),
                                                  **TIMING})
    return request.param, results


def test_summary_has_the_spec_and_grid_fields(steps):
    _, results = steps
    s = results[MODERATE_PCT].summary
    for key in ("max_speed_deviation_pct", "recovery_time_s", "min_speed_rpm", "stalled", "frequency_nadir_hz",
                "frequency_dip_pct", "iso8528_class", "machine_mva", "inertia_h_s", "rated_power_kw"):
        assert key in s, key
    trace = results[MODERATE_PCT].cases[0].trace
    for column in ("frequency_hz", "terminal_voltage_pu", "shaft_speed", "brake_torque", "electrical_torque"):
        assert column in trace
    assert s["step_pct_of_rated"] == pytest.approx(MODERATE_PCT)
    assert s["equivalent_inertia_kgm2"] == pytest.approx(100.0)


def test_nadir_below_nominal_and_deeper_for_bigger_steps(steps):
    _, results = steps
    dips = []
    for pct in STEPS_PCT:
        s = results[pct].summary
        assert s["frequency_nadir_hz"] < s["rated_frequency_hz"]
        assert s["frequency_dip_pct"] == pytest.approx(
            100 * (1 - s["frequency_nadir_hz"] / s["rated_frequency_hz"]), rel=1e-9)
        # the machine's frequency and the shaft speed the engine was given are one signal
        assert s["frequency_dip_pct"] == pytest.approx(s["max_speed_deviation_pct"], rel=1e-9)
        dips.append(s["frequency_dip_pct"])
    assert dips == sorted(dips) and dips[0] < dips[-1], dips


def test_bigger_step_never_gets_a_better_class(steps):
    engine, results = steps
    classes = [results[pct].summary["iso8528_class"] for pct in STEPS_PCT]
    ranks = [class_rank(c) for c in classes]
    assert ranks == sorted(ranks, reverse=True), f"{engine}: classes at {STEPS_PCT} %: {classes}"


def test_class_agrees_with_the_dip_limits(steps):
    """A class is only granted when the dip is inside its limit (the recovery is checked in test_metrics)."""
    limits = {"G3": 7.0, "G2": 10.0, "G1": 15.0}
    _, results = steps
    for pct in STEPS_PCT:
        s = results[pct].summary
        if s["iso8528_class"]:
            assert s["frequency_dip_pct"] <= limits[s["iso8528_class"]]
        if s["frequency_dip_pct"] > 15.0:
            assert s["iso8528_class"] is None


def test_moderate_step_recovers(steps):
    engine, results = steps
    s = results[MODERATE_PCT].summary
    assert not s["stalled"] and s["grid_collapsed_at_s"] is None
    assert s["recovery_time_s"] is not None and s["recovery_time_s"] < TIMING["after-s"]
    assert abs(s["final_speed_rpm"] - s["commanded_speed_rpm"]) < 0.01 * s["commanded_speed_rpm"]


def test_fmpy_generator_route_agrees_on_the_dip(steps):
    """genset-load-step (the FMU's own crankshaft, load torque P / omega) against ANDES's GENROU.

    Matched: the rotating inertia (ANDES's H is the same 100 kg m^2, H = J w^2 / 2S),
    the load (the same constant power, stepped at the same time from no load),
    the engine, its parameters and the communication step.
    """
    engine, results = steps
    andes = results[PORT_CHECK_PCT].summary
    fmpy = run_scenario("genset-load-step", {"engine": engine, "fmu": str(DIST), "from-kw": andes["from_kw"],
                                             "to-kw": andes["to_kw"], "step-at-s": TIMING["step-at-s"],
                                             "after-s": TIMING["after-s"],
                                             "inertia-kgm2": andes["equivalent_inertia_kgm2"]}).summary
    ratio = andes["frequency_dip_pct"] / fmpy["frequency_dip_pct"]
    assert 0.9 <= ratio <= 1.1, (andes["frequency_dip_pct"], fmpy["frequency_dip_pct"])


def test_nadir_converges_with_the_communication_step(steps):
    """The chosen 10 ms step: halving it moves the nadir by less than 0.05 Hz."""
    engine, _ = steps
    nadirs = {}
    for dt in (0.01, 0.005):
        nadirs[dt] = run_scenario("microgrid", {"engine": engine, "to-pct": MODERATE_PCT, "fmu": str(DIST),
                                                "dt-s": dt, "step-at-s": 0.5, "after-s": 1.5}
                                  ).summary["frequency_nadir_hz"]
    assert abs(nadirs[0.01] - nadirs[0.005]) < 0.05, nadirs


def test_writes_trace_summary_and_plots(steps, tmp_path):
    engine, results = steps
    if engine != "simplified":
        pytest.skip("the files are the same for every engine")
    out = write_result(results[MODERATE_PCT], tmp_path)
    for name in ("summary.json", "trace.csv", "speed.png", "torque.png", "frequency.png", "grid.png"):
        assert (out / name).is_file(), name
    # the machine's columns carry their units too, in the header and in the summary
    units = json.loads((out / "summary.json").read_text())["trace_units"]
    assert (units["frequency_hz"], units["terminal_voltage_pu"], units["electrical_power_w"]) == ("Hz", "pu", "W")
    assert "frequency_hz [Hz]" in (out / "trace.csv").read_text().partition("\n")[0]


def test_island_that_cannot_initialise_stops_with_andes_message(simplified):
    """1.5 MW on a 50 kVA machine: ANDES's power flow fails, and the run stops saying so."""
    with pytest.raises(GridError) as err:
        run_scenario("microgrid", {"engine": "simplified", "fmu": str(DIST), "machine-mva": 0.05,
                                   "from-kw": 1500.0, "to-kw": 1600.0})
    text = str(err.value)
    assert "power flow" in text and "ANDES says" in text and "engine state" in text


def test_load_step_must_land_on_a_communication_point(simplified):
    with pytest.raises(ValueError, match="communication point"):
        run_scenario("microgrid", {"engine": "simplified", "fmu": str(DIST), "step-at-s": 0.505, "dt-s": 0.01})


def test_largest_step_per_class_and_anomalies():
    from spool.metrics import largest_step_per_class, steps_worse_than_bigger

    steps = [10, 20, 30, 40, 50]
    classes = [None, "G3", "G2", "G3", None]
    assert largest_step_per_class(steps, classes) == {"G3": 40.0, "G2": 40.0, "G1": 40.0}
    assert steps_worse_than_bigger(steps, classes) == [10.0, 30.0]
    assert largest_step_per_class(steps, [None] * 5) == {"G3": None, "G2": None, "G1": None}


def test_state_based_diesel_refuses_what_the_simplified_model_accepts():
    """Section 2.4: simplified models "provide a false sense of system integrity". The same 300 -> 1100 kW
    step on the same island: DieselEngine's turbocharger lags, its smoke limit caps the fuel and it dips
    deeper than SimplifiedDiesel, which takes the step."""
    runs = {}
    for engine in ("simplified", "diesel"):
        if not (DIST / f"{ENGINES[engine]}.fmu").is_file():
            pytest.skip(f"{ENGINES[engine]}.fmu not built yet")
        runs[engine] = run_scenario("microgrid", {"engine": engine, "from-kw": 300.0, "to-kw": 1100.0,
                                                  "fmu": str(DIST), **TIMING}).summary
    simplified, diesel = runs["simplified"], runs["diesel"]
    got = (f"dip: DieselEngine {diesel['frequency_dip_pct']:.2f} %, SimplifiedDiesel "
           f"{simplified['frequency_dip_pct']:.2f} %; DieselEngine on the smoke limit {diesel['smoke_limited_s']:.2f} s")
    assert diesel["smoke_limited_s"] > 0.1, got
    assert diesel["frequency_dip_pct"] > simplified["frequency_dip_pct"] + 1.0, got
    assert simplified["iso8528_class"] is not None and simplified["recovery_time_s"] is not None, got
