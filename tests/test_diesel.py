"""DieselEngine validation through the packaged FMU and `spool run diesel-ramp`
(SPEC section 5 item 2, issue 3): the Table 2-6 experiment ramps, the three
regimes (clear, smoke-limited and recovered, stall) from one parameter set,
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


def test_three_regimes_come_out_of_one_parameter_set():
    clear = ramp(700, 3700, 833).summary
    limited = ramp(700, 6300, 60000).summary
    stall = ramp(700, 6650, 66500)
    assert clear["regime"] == "clear" and clear["min_air_fuel_ratio"] > 20.0
    assert limited["regime"] == "smoke-limited" and limited["smoke_limited_s"] > 0.2
    assert limited["recovery_time_s"] is not None and not limited["stalled"]
    assert abs(limited["min_air_fuel_ratio"] - 20.0) < 0.05, "held at afr_min while smoke-limited"
    assert stall.summary["regime"] == "stall" and stall.summary["stalled"]
    # The stall comes through the smoke limit, outputs stay finite, the FMU keeps answering.
    assert stall.summary["smoke_limited_s"] > 0.1
    tr = stall.trace
    assert all(np.all(np.isfinite(tr[n])) for n in tr.names)
    assert tr["engine_speed"][-1] < 0.1 * tr["speed_setpoint"][-1]
    assert tr["fuel_mass_flow"][-1] == 0.0


def test_one_stage_variant_starts_steady_and_takes_a_ramp():
    s = ramp(700, 2200, 833, **{"param.turbo_stages": 1}).summary
    assert not s["stalled"] and s["recovery_time_s"] is not None
    fmu = Fmu.open(FMU)
    with Instance(fmu, "one-stage") as inst:
        inst.initialize(parameters={"turbo_stages": 1},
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
