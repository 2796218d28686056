"""GasEngine's speed governor settles after a load step it survives (a genset that hunts by +-1 %
forever is a defect an engineer sees at once): the speed stays within +-0.25 % of the commanded
speed for the last 20 s of a 60 s run, for both engine sizes, on the genset shaft (J 100 kg m^2,
a constant-power electrical load).

The PI throttle governor of the dissertation's "guess" made a closed loop with the wastegate
controller and the turbocharger rotor that was unstable at every steady point from 35 % to 95 %
load (linearized growth rates up to 0.25 1/s, periods of 3-6 s); the governor's derivative action
on the measured speed damps it.
"""

import numpy as np
import pytest

from conftest import DIST
from spool.frac import GAS_2500HP
from spool.scenarios import run_scenario

#: Rated brake power of each engine size, kW (engine_size 0: QSK60G-class 1456 kWm at 1800 rpm;
#: 1: the same engine scaled to 2500 hp for the frac study).
RATED_KW = {0: 1456.0, 1: 1864.0}
SIZES = {0: {"engine_size": 0}, 1: GAS_2500HP}
STEP_AT_S = 2.0
RUN_S = 60.0
TAIL_S = 20.0
BAND_PCT = 0.25

#: Steps that stall the engine: the constant-power load's torque rises as the speed falls faster
#: than the turbocharger spools up (the throttle is wide open within 0.25 s). Listed so the test
#: says which ones, and fails when one of them starts surviving (then it must settle too).
STALLS = {(0, 0, 50), (1, 0, 50), (0, 20, 60), (1, 20, 60)}
STEPS = [(size, a, b) for size in RATED_KW for a, b in ((0, 40), (0, 50), (20, 60))]


@pytest.fixture(scope="module")
def steps():
    """(engine_size, from %, to %) -> the genset-load-step case, each run once."""
    if not (DIST / "GasEngine.fmu").is_file():
        pytest.skip("GasEngine.fmu not built yet")
    out = {}
    for size, a, b in STEPS:
        rated = RATED_KW[size]
        result = run_scenario("genset-load-step", {
            "engine": "gas", "from-kw": a / 100 * rated, "to-kw": b / 100 * rated, "step-at-s": STEP_AT_S,
            "after-s": RUN_S - STEP_AT_S, "fmu": str(DIST), "param": [SIZES[size]]})
        out[(size, a, b)] = result.cases[0]
    return out


@pytest.mark.parametrize("step", STEPS, ids=lambda s: f"size{s[0]}-{s[1]}to{s[2]}pct")
def test_the_speed_settles_after_every_step_it_survives(steps, step):
    case = steps[step]
    s = case.summary
    assert s["stalled"] == (step in STALLS), f"stalled {s['stalled']}: update STALLS"
    if s["stalled"]:
        return
    t, w, cmd = case.trace.time, case.trace["engine_speed"], case.trace["speed_setpoint"]
    tail = np.abs(100.0 * (w - cmd) / cmd)[t >= t[-1] - TAIL_S]
    assert tail.max() <= BAND_PCT, f"the speed still moves by {tail.max():.2f} % in the last {TAIL_S:g} s"
    assert s["settled"] and s["recovery_time_s"] is not None


def test_a_stalled_gas_engine_is_shut_down():
    """Ramp B (section 3.2) stalls the engine; from the stall on its controller keeps the gas off and the
    throttle shut, so it never fires again (the governor's derivative on the falling speed used to open
    the throttle, and the fuel valve, which follows the air, kept the engine firing below stall speed)."""
    case = run_scenario("gas-ramp", {"from-pct": 40.0, "to-pct": 65.0, "after-s": 5.0, "fmu": str(DIST)}).cases[0]
    tr = case.trace
    assert case.summary["stalled"]
    after = tr["stalled"] > 0.5
    assert np.all(tr["fuel_mass_flow"][after] == 0.0)
    assert np.all(tr["throttle_position"][after] == 0.0)
    # only friction once shut down (at rest a residue under 1 N.m of the 7700 N.m rated torque)
    assert np.all(tr["brake_torque"][after] <= 1.0)
    assert np.all(tr["load_fraction"][after] <= 1.0)
