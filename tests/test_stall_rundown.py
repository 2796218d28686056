"""After a stall the air path runs down (issue 15): with no gas flow the turbocharger rotors
coast down against their bearing friction with the time constant `turbo_rundown_time`, and the
compressors' backflow beyond surge lets the manifolds fall to ambient as the rotors slow.

One long run per engine: the diesel's section 2.1.1 ramp at 833 lb-ft/s and the gas engine's
ramp B of section 3.2, both of which stall, followed for 150 s.
"""

from __future__ import annotations

import numpy as np
import pytest

from exercise import DIST
from spool.cosim import Fmu
from spool.scenarios import run_scenario

AFTER_S = 150.0
STALLS = {
    "diesel": ("diesel-ramp", {"from-lbft": 700, "to-lbft": 3700, "rate-lbft-s": 833}, "DieselEngine"),
    "gas": ("gas-ramp", {"from-pct": 40.0, "to-pct": 65.0}, "GasEngine"),
}


@pytest.fixture(scope="module", params=list(STALLS))
def stall(request):
    scenario, opts, model = STALLS[request.param]
    case = run_scenario(scenario, {**opts, "after-s": AFTER_S, "fmu": str(DIST)}).cases[0]
    assert case.summary["stalled"], "the case must stall for this test to mean anything"
    fmu = Fmu.open(DIST / f"{model}.fmu")
    return request.param, case, fmu


def test_rotors_coast_down_with_the_rundown_time(stall):
    name, case, fmu = stall
    tr = case.trace
    t_stall = tr.time[np.argmax(tr["stalled"] > 0.5)]
    assert tr.time[-1] - t_stall > 100.0, "long enough after the stall to see the coast-down"
    late = tr.time >= t_stall + 10.0
    tau = fmu.variables["turbo_rundown_time"].start
    rotors = ["turbo_speed"] + (["turbo_speed_lp"] if name == "diesel" else [])
    for rotor in rotors:
        w = tr[rotor][late]
        assert np.all(np.diff(w) <= 0.0), f"{rotor} never speeds up again"
        slope = np.polyfit(tr.time[late], np.log(w), 1)[0]
        assert -1.0 / slope == pytest.approx(tau, rel=0.05), f"{rotor}: coast-down time constant"


def test_manifolds_fall_to_ambient(stall):
    name, case, fmu = stall
    tr = case.trace
    p_amb = fmu.variables["ambient_pressure"].start
    at_stall = int(np.argmax(tr["stalled"] > 0.5))
    boost = tr["intake_manifold_pressure"] - p_amb
    assert boost[at_stall] > 0.15 * p_amb, "the manifold was boosted when the engine stalled"
    assert boost[-1] < 0.05 * boost[at_stall], f"{name}: boost left {boost[-1]:.0f} Pa of {boost[at_stall]:.0f}"
    assert abs(tr["exhaust_manifold_pressure"][-1] / p_amb - 1.0) < 0.005
    assert tr["load_fraction"][-1] < 0.01 and tr["engine_speed"][-1] == pytest.approx(0.0, abs=0.1)


def test_a_stalled_engine_stays_shut_down(stall):
    """From the stall on the controller keeps the fuel off whatever its governor asks: the
    derivative on a falling speed would otherwise fuel an engine coasting down under its load (a
    tripped frac unit's diesel did, at 1000-4000 N.m, before the fuel was cut at the latch)."""
    name, case, fmu = stall
    tr = case.trace
    after = tr["stalled"] > 0.5
    assert np.all(tr["fuel_mass_flow"][after] == 0.0)
    # friction only (at rest a residue under 1 N.m of the thousands of N.m the engines make)
    assert np.all(tr["brake_torque"][after] <= 1.0)
