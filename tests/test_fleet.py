"""Several gensets on one ANDES island (`spool run microgrid --gensets ...`): droop and isochronous
load sharing, a mixed fleet, and the communication step (the genset-fleet issue's "must hold").

Each run is made once and shared by the tests that read it.
"""

from __future__ import annotations

import pytest

from exercise import DIST
from spool.frac import GAS_2500HP
from spool.scenarios import run_scenario

_runs: dict = {}


def fleet(key, **opts):
    """The summary of one fleet run, made once per `key`."""
    if key not in _runs:
        _runs[key] = run_scenario("microgrid", {"fmu": str(DIST), **opts}).cases[0]
    return _runs[key]


def droop_run():
    # 150 s after the step: the units' split settles with the governors' integral action (a time
    # constant of about 35 s for these droops), the frequency within seconds
    return fleet("droop", gensets="diesel,diesel", droop="0.04,0.02", **{"from-kw": 0.0, "to-kw": 800.0,
                                                                           "after-s": 150.0})


def test_droop_units_share_in_inverse_proportion_to_their_droops():
    s = droop_run().summary
    a, b = s["units"]
    assert not s["stalled"]
    ratio = a["final_power_kw"] / b["final_power_kw"]
    assert ratio == pytest.approx(0.02 / 0.04, rel=0.01), f"power split {ratio:.4f}"
    assert s["sharing"] == "droop" and (a["droop"], b["droop"]) == (0.04, 0.02)


def test_droop_frequency_offset_is_droop_times_load():
    case = droop_run()
    s, tr = case.summary, case.trace
    f_nom = s["rated_frequency_hz"]
    for i, unit in enumerate(s["units"]):
        # the governor's reference falls by droop x rated speed x its load estimate (torque over the
        # maximum torque): in frequency, f_nom x droop x (rated / commanded speed) x that fraction
        load = float(tr[f"u{i + 1}.load_fraction"][-1])
        rated = 1900.0 / s["rpm"]  # DieselEngine's rated_speed, 1900 rpm
        expected = f_nom * unit["droop"] * rated * load
        assert f_nom - s["final_frequency_hz"] == pytest.approx(expected, abs=0.05), f"unit {i + 1}"


def test_isochronous_units_of_different_ratings_share_equally_at_nominal_frequency():
    s = fleet("iso", gensets="diesel,gas", **{"from-kw": 0.0, "to-kw": 800.0, "after-s": 60.0}).summary
    a, b = s["units"]
    assert a["rated_power_kw"] > 1.2 * b["rated_power_kw"], "the units must differ in rating"
    assert not s["stalled"] and s["sharing"] == "isochronous"
    mean = 0.5 * (a["final_load_fraction"] + b["final_load_fraction"])
    assert abs(a["final_load_fraction"] - b["final_load_fraction"]) <= 0.01 * mean
    assert s["final_frequency_hz"] == pytest.approx(s["rated_frequency_hz"], abs=0.01)


#: 27 % -> 54 % of two 2500 hp units. From no load the diesels' light-load boost is low and their
#: smoke limit binds, and a gas unit in place of one of them dips less (0 -> 1100 kW: 55.3 Hz
#: against 54.2 Hz); from a loaded start the gas engine's throttle and turbocharger lag show.
STEP = {"from-kw": 1000.0, "to-kw": 2000.0, "after-s": 8.0}


def test_a_gas_engine_in_place_of_a_diesel_of_the_same_rating_deepens_the_nadir():
    diesels = fleet("two-diesels", gensets="diesel,diesel", **STEP).summary
    mixed = fleet("mixed", gensets="diesel,gas", param=[GAS_2500HP], **STEP).summary
    d, g = mixed["units"]
    assert g["rated_power_kw"] == pytest.approx(d["rated_power_kw"], rel=0.03), "the same rating"
    assert mixed["frequency_nadir_hz"] < diesels["frequency_nadir_hz"] - 1.0, \
        f"nadir {mixed['frequency_nadir_hz']:.2f} Hz with the gas engine, {diesels['frequency_nadir_hz']:.2f} Hz without"


def test_halving_the_communication_step_moves_the_nadir_by_less_than_0_05_hz():
    coarse = fleet("two-diesels", gensets="diesel,diesel", **STEP).summary
    fine = fleet("two-diesels-fine", gensets="diesel,diesel", **{**STEP, "dt-s": 0.005}).summary
    assert abs(coarse["frequency_nadir_hz"] - fine["frequency_nadir_hz"]) < 0.05


def test_fleet_options_are_checked_before_running():
    for opts, what in (({"gensets": "diesel,steam"}, "--gensets"), ({"gensets": "diesel,diesel", "droop": "0.04,0.02,0.01"}, "--droop"),
                       ({"gensets": "diesel,diesel", "sharing": "droop", "droop": "0.04,0"}, "--sharing droop"),
                       ({"gensets": "diesel,diesel", "droop": "0.2"}, "--droop")):
        with pytest.raises(ValueError, match=what):
            run_scenario("microgrid", {"fmu": str(DIST), **opts})


def test_every_fleet_summary_field_is_documented():
    from test_cli import documented_summary_fields

    s = droop_run().summary
    documented = documented_summary_fields()
    assert set(s) <= documented, sorted(set(s) - documented)
    assert set(s["units"][0]) <= documented, sorted(set(s["units"][0]) - documented)


def test_a_pv_drop_is_picked_up_by_the_gensets():
    """Half of a 30 % PV share lost over 1 s (a cloud) on two diesels: the gensets take it up."""
    case = fleet("pv", gensets="diesel,diesel", **{"from-kw": 1500.0, "to-kw": 1500.0, "pv-kw": 450.0,
                                                   "pv-drop-pct": 50.0, "pv-drop-s": 1.0, "after-s": 15.0})
    s, tr = case.summary, case.trace
    assert not s["stalled"]
    assert tr["pv_power_w"][0] == pytest.approx(450e3, rel=1e-3)
    assert tr["pv_power_w"][-1] == pytest.approx(225e3, rel=1e-3), "the plant rode through the dip"
    picked_up = sum(u["final_power_kw"] for u in s["units"])
    assert picked_up == pytest.approx(1500.0 - 225.0, rel=0.02)
    assert s["frequency_nadir_hz"] < s["rated_frequency_hz"] - 0.1
    assert s["frequency_recovery_time_s"] is not None and s["iso8528_class"] in ("G1", "G2", "G3")
