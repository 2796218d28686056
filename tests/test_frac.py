"""The frac upshift of dissertation section 4.3 (SPEC section 5 item 5): DieselEngine or GasEngine
(engine_size 1, 2500 hp) coupled with FracDriveline, through `spool run frac-shift`'s master."""

from __future__ import annotations

import numpy as np
import pytest

from exercise import DIST
from spool.frac import (CLUTCH_CLOSED_S, GAS_2500HP, GEAR_COMMAND_S, GEAR_ENGAGED_S, choose_gears, run_frac,
                        start_coupled)
from spool.cosim import Fmu, TimeGrid, run_coupled
from spool.scenarios import run_scenario
from spool.metrics import running_mean
from spool.units import PA_PER_PSI, rads_to_rpm, rpm_to_rads

NEEDED = ("FracDriveline", "DieselEngine", "GasEngine")


@pytest.fixture(scope="module", autouse=True)
def _fmus():
    missing = [n for n in NEEDED if not (DIST / f"{n}.fmu").is_file()]
    if missing:
        pytest.skip(f"not built yet: {', '.join(missing)}")


_cache: dict = {}


def outcome(engine: str, psi: float) -> dict:
    key = (engine, psi)
    if key not in _cache:
        _cache[key] = run_scenario("frac-shift", {"engine": engine, "pressure-psi": psi, "fmu": str(DIST)}).summary
    return _cache[key]


def test_gear_choice_is_realistic():
    drv = Fmu.open(DIST / "FracDriveline.fmu")
    dp = lambda psi: (psi - 60.0) * PA_PER_PSI  # noqa: E731
    assert choose_gears(drv, dp(3000.0)) == 7   # top gears at 3000 psi
    assert choose_gears(drv, dp(12000.0)) == 3  # only low gears carry 12000 psi


def test_coupled_start_is_consistent():
    eng, drv = Fmu.open(DIST / "DieselEngine.fmu"), Fmu.open(DIST / "FracDriveline.fmu")
    w = rpm_to_rads(1600.0)
    e, d, _, rounds = start_coupled(eng, drv, {}, {}, w, {"gear_command": 3, "discharge_pressure": 12000 * PA_PER_PSI,
                                                          "suction_pressure": 60 * PA_PER_PSI})
    try:
        ye, yd = e.get(["engine_speed", "brake_torque"]), d.get(["impeller_torque", "gear", "lockup_engaged"])
    finally:
        e.free()
        d.free()
    assert rounds == 2  # the isochronous engine's start speed does not depend on its load
    assert ye["engine_speed"] == pytest.approx(w, rel=1e-12)
    assert ye["brake_torque"] == pytest.approx(yd["impeller_torque"], rel=1e-6)
    assert yd["gear"] == 3 and yd["lockup_engaged"]


#: engine -> (FMU, its parameters in the frac study, bound on the revolution-mean speed's drift).
START_ENGINES = {"diesel": ("DieselEngine", {}, 5e-4), "gas": ("GasEngine", GAS_2500HP, 1e-3)}


@pytest.mark.parametrize("engine", sorted(START_ENGINES))
@pytest.mark.parametrize("psi", [3000.0, 12000.0])
def test_loop_solving_start_is_steady(psi, engine):
    """Started as a loop-solving host starts them (outputs read in initialization mode, the loop
    iterated before the exit), engine + FracDriveline then hold with the speed setpoint and the gear
    held: over the first 5 s the engine speed's mean over a pump revolution stays within 0.05 % of
    the start speed (the diesel) or 0.1 % (the gas engine), and the ripple does not hold the gas
    engine's throttle wide open (at most 5 % of the samples). What remains is the pump's torque
    ripple (about +-8 % at 12000 psi, 5 pulses per revolution on the crankshaft: +-0.14 % of speed,
    bounded here by 0.3 %), which the governor's proportional path follows: at 12000 psi the
    throttle swings between 0.67 and 1 and touches wide open in 1.9 % of the samples. Started at
    the instantaneous torque of an arbitrary crank phase, the diesel's mean fell by 0.6 %; with a
    derivative filter of 50 1/s the gas governor chased the ripple to a wide-open throttle half of
    the time and its mean fell by 1.1 %."""
    name, params, bound = START_ENGINES[engine]
    eng_fmu, drv_fmu = Fmu.open(DIST / f"{name}.fmu"), Fmu.open(DIST / "FracDriveline.fmu")
    p_d, p_s = psi * PA_PER_PSI, 60.0 * PA_PER_PSI
    gear = choose_gears(drv_fmu, p_d - p_s)
    w0 = rpm_to_rads(1600.0)
    e, d, links, _ = start_coupled(eng_fmu, drv_fmu, params, {}, w0, {"gear_command": gear, "discharge_pressure": p_d,
                                                                      "suction_pressure": p_s})
    grid = TimeGrid.from_seconds(0.0, 5.0, 0.005)
    try:
        trace = run_coupled(grid, [e, d], lambda t, ys: [{}, {}], connections=links)
    finally:
        e.free()
        d.free()
    speeds, pump = trace["engine_speed"], trace["pump_speed"]
    w = np.array(speeds) / speeds[0] - 1.0
    mean_dev = np.nanmax(np.abs(running_mean(trace.time, w, 2 * np.pi / np.mean(pump))))
    assert speeds[0] == pytest.approx(w0, rel=1e-9)
    assert mean_dev < bound, f"{psi} psi, gear {gear}: mean speed moved {100 * mean_dev:.3f} %"
    assert np.max(np.abs(w)) < 3e-3, f"{psi} psi: speed moved {100 * np.max(np.abs(w)):.3f} %"
    if "throttle_position" in trace:
        wide_open = np.mean(np.asarray(trace["throttle_position"]) >= 0.999)
        assert wide_open <= 0.05, f"the governor chased the pump's ripple to wide open {100 * wide_open:.0f} % of the time"


@pytest.mark.parametrize("engine", ["diesel", "gas"])
def test_3000_psi_both_engines_complete_the_upshift(engine):
    s = outcome(engine, 3000.0)
    assert (s["from_gear"], s["to_gear"]) == (7, 8)
    assert not s["stalled"], s["line"]
    assert s["pump_speed_held"], s["line"]
    assert s["recovery_time_s"] is not None, s["line"]
    assert "fmu_warnings" not in s, s["fmu_warnings"]
    # the converter is open during the shift: the pump slows and pumps less, and the summary says by how much
    assert 0.5 * s["pump_speed_before_rpm"] < s["min_pump_speed_during_shift_rpm"] < 0.95 * s["pump_speed_before_rpm"]
    assert 0.3 * s["pump_flow_before_gpm"] < s["min_pump_flow_during_shift_gpm"] < 0.95 * s["pump_flow_before_gpm"]
    assert s["volume_not_pumped_gal"] > 0.0
    # the commanded speed's cut is not an overspeed: after it the engine stays near its new command
    assert s["max_overspeed_pct"] < 3.0, s["max_overspeed_pct"]


def test_the_3000_psi_gas_upshift_is_only_slightly_slower_than_the_diesel():
    """Section 4.3 at 3000 psi: "During the shift the natural gas engine response is slightly slower than
    the diesel, but the engine is able to recover". The issue's bounds: at most 5 % below the commanded
    speed after the gear change, and back within 1 % no more than 3 s after the diesel; and slower than
    the diesel, which is back first."""
    diesel, gas = outcome("diesel", 3000.0), outcome("gas", 3000.0)
    assert not gas["stalled"], gas["line"]
    assert gas["min_engine_speed_after_shift_rpm"] >= 0.95 * gas["commanded_rpm_after_shift"], gas["line"]
    assert gas["recovery_time_s"] is not None and gas["settled"], gas["line"]
    assert diesel["recovery_time_s"] < gas["recovery_time_s"] <= diesel["recovery_time_s"] + 3.0, (
        gas["recovery_time_s"], diesel["recovery_time_s"])


def test_12000_psi_diesel_follows_the_commanded_speed():
    s = outcome("diesel", 12000.0)
    assert (s["from_gear"], s["to_gear"]) == (3, 4)
    assert not s["stalled"]
    assert s["pump_speed_held"], s["line"]
    # follows: never more than 3 % under the commanded speed after the cut, and back within 1 %
    assert s["min_engine_speed_after_shift_rpm"] > 0.97 * s["commanded_rpm_after_shift"], s["line"]
    assert s["recovery_time_s"] is not None and s["recovery_time_s"] < 5.0, s["line"]


def test_12000_psi_gas_engine_stalls_with_its_throttle_wide_open():
    s = outcome("gas", 12000.0)
    assert s["stalled"], s["line"]
    assert s["max_throttle_after_shift"] >= 0.999
    assert s["wide_open_throttle_s"] > 0.5
    assert not s["pump_speed_held"]


def test_halving_the_communication_step_moves_the_minimum_engine_speed_by_less_than_half_a_percent():
    """The chosen 5 ms coupling step against 2.5 ms, on the case with the deepest speed dip that
    recovers (the gas engine at 3000 psi) and on the diesel at 12000 psi."""
    for engine, psi in (("gas", 3000.0), ("diesel", 12000.0)):
        mins = []
        for dt in (0.005, 0.0025):
            trace, *_ = run_frac(engine, psi, dt=dt, fmu_option=str(DIST))
            mins.append(float(rads_to_rpm(np.min(trace["engine_speed"][trace.time >= GEAR_COMMAND_S]))))
        assert abs(mins[1] - mins[0]) < 0.005 * mins[1], (engine, psi, mins)


def test_driveline_periodic_start_holds_its_cycle_means():
    """The driveline's steady start is periodic (the pump pulsation is resolved): with held inputs the
    means over whole pump revolutions stay put, although the instantaneous outputs pulsate (which is why
    the generic test_steady_start, 1e-6 on every instantaneous output, cannot hold for it)."""
    from spool.cosim import simulate

    drv = Fmu.open(DIST / "FracDriveline.fmu")
    w = rpm_to_rads(1800.0)
    inputs = {"engine_speed": w, "gear_command": 3, "discharge_pressure": 12000 * PA_PER_PSI,
              "suction_pressure": 60 * PA_PER_PSI}
    tr = simulate(drv, 10.0, 0.001, inputs=lambda t, y: inputs)
    rev = 2 * np.pi / np.mean(tr["pump_speed"])  # one crank revolution, s
    n = round(3 * rev / 0.001)
    for name in ("pump_speed", "impeller_torque", "pump_flow_rate", "pump_torque"):
        y = tr[name]
        first, last = np.mean(y[:n]), np.mean(y[-n:])
        assert last == pytest.approx(first, rel=2e-3), name
    assert not tr.warnings


def test_the_gas_throttle_closes_before_the_new_gear_and_reopens_after_it():
    """Section 4.3 at 3000 psi: "The throttle closes slightly to slow the engine in preparation for the
    shift, and reopens after the new gear is engaged." Between the gear command (the converter opens,
    the engine is unloaded) and the engagement the throttle closes from its opening before the shift
    but keeps more than half of it (0.61 -> 0.35 here); after the clutch closes it opens again,
    further than before (the engine must take the pump at a lower speed)."""
    case = run_scenario("frac-shift", {"engine": "gas", "pressure-psi": 3000.0, "stop-s": 40.0,
                                       "fmu": str(DIST)}).cases[0]
    t, x = case.trace.time, case.trace["throttle_position"]
    before = np.mean(x[(t >= GEAR_COMMAND_S - 1.0) & (t < GEAR_COMMAND_S)])
    closing = np.min(x[(t >= GEAR_COMMAND_S) & (t < GEAR_ENGAGED_S)])
    assert 0.5 * before < closing < before - 0.05, (before, closing)
    assert np.max(x[t >= CLUTCH_CLOSED_S]) > before


#: The split-range boost control (GasEngine ``boost_override_gain``, default 0) at the smallest gain its
#: documentation names.
OVERRIDE = {"param.boost_override_gain": 0.05}


def test_the_split_range_override_carries_the_12000_psi_upshift_and_ramp_b_through():
    """Why the default has no override: once the throttle demand beyond wide open closes the wastegate,
    even at a small gain, the two cases SPEC section 5 items 4 and 5 require to stall recover."""
    frac = run_scenario("frac-shift", {"engine": "gas", "pressure-psi": 12000.0, **OVERRIDE,
                                       "fmu": str(DIST)}).summary
    ramp_b = run_scenario("gas-ramp", {"from-pct": 40.0, "to-pct": 65.0, **OVERRIDE, "fmu": str(DIST)}).summary
    assert not frac["stalled"], frac["line"]
    assert not ramp_b["stalled"], ramp_b["line"]


#: frac-shift at c60773a, before the turbocharger assist (an idle machine and its energy store added to
#: both engines' states, through the turbocharger train they share) and the discharge relief: (engine,
#: psi) -> (lowest speed after the shift in rpm, recovery time in s). The GasEngine has been recalibrated
#: since, so only the diesel's cases can still be compared with that build.
BEFORE_SUPPORTS = {("diesel", 3000.0): (1520.1760561764995, 1.227359683943341),
                   ("diesel", 12000.0): (1566.645846086727, 2.98063937110647)}


@pytest.mark.parametrize("case", sorted(BEFORE_SUPPORTS))
def test_idle_supports_leave_the_upshift_as_it_was(case):
    """Idle supports change nothing but the solver's error norm (one more state, at rest): the upshift's
    lowest speed and recovery time within 0.05 % of what they were before the supports existed."""
    s = outcome(*case)
    low, recovery = BEFORE_SUPPORTS[case]
    assert s["min_engine_speed_after_shift_rpm"] == pytest.approx(low, rel=5e-4)
    assert s["recovery_time_s"] == pytest.approx(recovery, rel=5e-4)
