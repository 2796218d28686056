"""DieselEngine validation through the packaged FMU and `spool run diesel-ramp`
(SPEC section 5 items 2 and 2b): the Table 2-6 experiment ramps and the
section 2.1.1 ramps (clear, smoke-limited and recovered, stall) with one
parameter set, the smoke limit as what binds,
the one-stage variant, and an infeasible load refused with the maximum named.
The steady-state items (rated power, peak torque, BSFC, balances) are checked
on the plant in `fmu-engine/tests/diesel_plant.rs`.
"""

from __future__ import annotations

import numpy as np
import pytest

from exercise import DIST
from spool.cosim import Fmu, FmuError, Instance
from spool.scenarios import run_scenario

FMU = DIST / "DieselEngine.fmu"
#: Table 2-6, experiment columns: (from lb-ft, to lb-ft, deviation %, recovery s).
TABLE_2_6 = ((700, 2200, 5.5, 6.7), (2200, 3700, 3.6, 4.6), (3700, 5200, 2.9, 4.5))


def ramp(a, b, rate, **extra):
    if not FMU.is_file():
        pytest.fail(f"{FMU} is missing: `make fmus` must build it")
    opts = {"fmu": str(FMU), "from-lbft": a, "to-lbft": b, "rate-lbft-s": rate, **extra}
    return run_scenario("diesel-ramp", opts).cases[0]


@pytest.mark.parametrize("a,b,dev_ref,rec_ref", TABLE_2_6, ids=[f"{a}-{b}lbft" for a, b, _, _ in TABLE_2_6])
def test_table_2_6_experiment_ramp(a, b, dev_ref, rec_ref):
    s = ramp(a, b, 833).summary
    got = f"deviation {s['max_speed_deviation_pct']:.2f} % (experiment {dev_ref} %), " \
          f"recovery {s['recovery_time_s']} s (experiment {rec_ref} s)"
    assert not s["stalled"] and s["recovery_time_s"] is not None, got
    assert abs(s["max_speed_deviation_pct"] - dev_ref) <= 1.0, got
    assert abs(s["recovery_time_s"] - rec_ref) <= 2.0, got
    assert s["regime"] == "clear", f"the 20 % ramps ran clear of the smoke limit in the tests; {got}"


#: Section 2.1.1 (SPEC 5 item 2b): 700 -> 3700 lb-ft at 1800 rpm; by ramp rate in lb-ft/s,
#: (smoke limit met, stalls, the band the speed deviation must fall in, %); experiment 2.7 % and 13.1 %.
SECTION_2_1_1 = {294: (False, False, (1.5, 4.5)), 500: (True, False, (8.0, 18.0)), 833: (True, True, None)}
_ramps: dict = {}


def smoke_ramp(rate):
    """The section 2.1.1 ramp at `rate` lb-ft/s, run once for every test that reads it."""
    if rate not in _ramps:
        _ramps[rate] = ramp(700, 3700, rate, **{"after-s": 20.0})
    return _ramps[rate]


@pytest.mark.parametrize("rate", list(SECTION_2_1_1), ids=[f"{r}lbft-s" for r in SECTION_2_1_1])
def test_section_2_1_1_ramp(rate):
    """Turbocharger lag, the smoke limit and the torque deficit that grows with the ramp rate."""
    limited, stalls, band = SECTION_2_1_1[rate]
    s = smoke_ramp(rate).summary
    got = (f"{rate} lb-ft/s: regime {s['regime']}, deviation {s['max_speed_deviation_pct']:.2f} %, "
           f"min AFR {s['min_air_fuel_ratio']:.2f}, smoke limit {s['smoke_limited_s']:.2f} s")
    assert (s["smoke_limited_s"] > 0.0) == limited, got
    assert s["stalled"] == stalls, got
    if stalls:
        assert s["regime"] == "stall", got
    else:
        assert s["regime"] == ("smoke-limited" if limited else "clear"), got
        assert band[0] <= s["max_speed_deviation_pct"] <= band[1], got
        assert s["recovery_time_s"] is not None, got
    assert s["reference"]["source"] == "section 2.1.1, experiment"


def test_speed_dip_grows_with_the_ramp_rate():
    devs = [smoke_ramp(rate).summary["max_speed_deviation_pct"] for rate in SECTION_2_1_1]
    afrs = [smoke_ramp(rate).summary["min_air_fuel_ratio"] for rate in (294, 500)]
    assert devs == sorted(devs) and devs[-1] > 50.0, devs
    assert afrs[0] > afrs[1], "the faster ramp runs richer"


def test_the_smoke_limit_is_what_binds():
    """While smoke_limited, the fuel is the smoke limit, and the smoke limit is air flow / afr_min."""
    case = smoke_ramp(500)
    tr = case.trace
    afr_min = case.fmu.variables["afr_min"].start
    on = tr["smoke_limited"] > 0.5
    assert on.sum() > 50, "held on the limit for more than 50 communication steps"
    fuel, limit = tr["fuel_mass_flow"][on], tr["fuel_limit_smoke"][on]
    assert np.max(np.abs(fuel / limit - 1.0)) < 0.005
    assert np.max(np.abs(tr["fuel_limit_smoke"] * afr_min / tr["air_mass_flow"] - 1.0)) < 1e-9
    assert np.all(tr["fuel_demand"][on] >= 0.995 * limit), "the governor asks for more than the limit gives"
    assert np.all(tr["fuel_limit_max_fueling"][on] > limit), "not the maximum-fueling curve"
    assert np.all(tr["air_fuel_ratio"][on] == pytest.approx(afr_min, rel=0.005))


def test_load_acceptance_figure(tmp_path):
    """Figures 2-2 / 2-3 style: speed and load, AFR against the limit, fuel against the smoke limit, rotors."""
    from spool.plots import load_acceptance_figure

    path = load_acceptance_figure(smoke_ramp(500), tmp_path / "load_acceptance.png")
    assert path.is_file() and path.stat().st_size > 20_000


def test_a_stall_keeps_answering_with_finite_outputs():
    case = smoke_ramp(833)
    tr = case.trace
    assert case.summary["smoke_limited_s"] > 0.5, "the stall comes through the smoke limit"
    assert all(np.all(np.isfinite(tr[n])) for n in tr.names)
    assert tr["engine_speed"][-1] < 0.1 * tr["speed_setpoint"][-1]
    assert tr["fuel_mass_flow"][-1] == 0.0


def test_one_stage_variant_starts_steady_and_takes_a_ramp():
    """One stage reaches less boost: it runs with the smoke limit its parameter description gives (20)."""
    s = ramp(700, 2200, 833, **{"param.turbo_stages": 1, "param.afr_min": 20.0}).summary
    assert not s["stalled"] and s["recovery_time_s"] is not None
    fmu = Fmu.open(FMU)
    with Instance(fmu, "one-stage") as inst:
        inst.initialize(parameters={"turbo_stages": 1, "afr_min": 20.0},
                        inputs={"speed_setpoint": 1800 * np.pi / 30, "load_torque": 5000.0})
        out = inst.outputs()
        assert out["turbo_speed_lp"] == 0.0 and out["turbo_speed"] > 1000.0
        assert abs(out["brake_torque"] - 5000.0) < 1e-3 * 5000.0


def test_infeasible_load_is_refused_naming_the_load_and_the_maximum():
    fmu = Fmu.open(FMU)
    with Instance(fmu, "too-much") as inst:
        with pytest.raises(FmuError) as e:
            inst.initialize(inputs={"speed_setpoint": 1800 * np.pi / 30, "load_torque": 12000.0})
    msg = str(e.value)
    assert "12000" in msg and "maximum torque" in msg and "9491" in msg, msg
