"""Droop and speed bias on every engine FMU (the genset-fleet issue's engine part): the governor's
reference is speed_setpoint + speed_bias - droop * rated speed * its load-fraction estimate.

Each engine in shaft_mode 0: the steady start with droop sits below the setpoint by droop x rated
speed x load fraction; after a load step it settles at the new load's drooped speed, not back at
the setpoint; a speed bias moves an isochronous engine's speed by the bias. The defaults (droop 0,
bias 0) leave every other test's result as it was: the rest of the suite runs on them.
"""

from __future__ import annotations

import numpy as np
import pytest

from exercise import DIST
from spool.cosim import Fmu, Instance
from spool.frac import GAS_2500HP
from spool.units import rpm_to_rads

SETPOINT = rpm_to_rads(1800.0)
#: A load step each engine takes at the genset inertia, N.m.
ENGINES = {
    "DieselEngine": (2000.0, 4000.0),
    "GasEngine": (2000.0, 3000.0),
    "SimplifiedDiesel": (2000.0, 4000.0),
}
#: Each engine's rating (rated_power, rated_speed), from its data: 2500 hp at 1900 rpm (QSK50),
#: 1456 kW at 1800 rpm (QSK60G), 7000 lbf.ft at 1800 rpm (the simplified model's 1 per unit).
RATINGS = {
    "DieselEngine": (1864e3, rpm_to_rads(1900.0)),
    "GasEngine": (1456e3, rpm_to_rads(1800.0)),
    "SimplifiedDiesel": (9491.0 * rpm_to_rads(1800.0), rpm_to_rads(1800.0)),
}
DROOP = 0.04


def run(model, droop, bias, loads, step_s=2.0, stop_s=40.0, dt=0.01):
    """The outputs and rating at the start and the outputs at the end of a run whose load steps
    from loads[0] to loads[1]."""
    fmu = Fmu.open(DIST / f"{model}.fmu")
    with Instance(fmu, "droop") as inst:
        inst.initialize(parameters={"droop": droop, "shaft_inertia": 100.0},
                        inputs={"speed_setpoint": SETPOINT, "speed_bias": bias, "load_torque": loads[0]})
        start = {**inst.outputs(), **inst.get(["rated_power", "rated_speed"])}
        t = 0.0
        for k in range(int(round(stop_s / dt))):
            inst.set({"load_torque": loads[1] if t >= step_s else loads[0]})
            inst.do_step(t, dt)
            t = (k + 1) * dt
        end = inst.outputs()
    return start, end


@pytest.mark.parametrize("model", list(ENGINES))
def test_droop_sets_the_steady_speed_by_the_load(model):
    a, b = ENGINES[model]
    start, end = run(model, DROOP, 0.0, (a, b))
    rated = start["rated_speed"]
    assert not end["stalled"]
    for out, load in ((start, a), (end, b)):
        expected = SETPOINT - DROOP * rated * out["load_fraction" if "load_fraction" in out else "governor_output"]
        assert out["engine_speed"] == pytest.approx(expected, rel=2e-4), f"{model} at {load} N.m"
    drop_pct = 100.0 * (1.0 - end["engine_speed"] / start["engine_speed"])
    assert drop_pct > 0.5, f"{model}: the heavier load runs {drop_pct:.2f} % slower, droop must show"


@pytest.mark.parametrize("model", list(ENGINES))
def test_speed_bias_moves_an_isochronous_engine(model):
    a, b = ENGINES[model]
    bias = 0.02 * SETPOINT
    start, end = run(model, 0.0, bias, (a, b))
    for out in (start, end):
        assert out["engine_speed"] == pytest.approx(SETPOINT + bias, rel=2e-4)


def test_droop_is_tunable_on_every_engine():
    for model in ENGINES:
        fmu = Fmu.open(DIST / f"{model}.fmu")
        v = fmu.variables["droop"]
        assert (v.causality, v.variability, v.start, v.min, v.max) == ("parameter", "tunable", 0.0, 0.0, 0.1), model
        b = fmu.variables["speed_bias"]
        assert (b.causality, b.unit, b.start) == ("input", "rad/s", 0.0), model
        assert np.isfinite(b.min) and b.min < 0.0 < b.max


@pytest.mark.parametrize("model", list(ENGINES))
def test_the_rating_is_a_fixed_parameter_within_what_the_engine_makes(model):
    """rated_power and rated_speed are fixed parameters whose defaults are the engine's data; the
    default rating starts (it is at most what the engine makes at its rated speed, plus 3 %) and
    reads back as set."""
    fmu = Fmu.open(DIST / f"{model}.fmu")
    power, speed = RATINGS[model]
    for name, unit, value in (("rated_power", "W", power), ("rated_speed", "rad/s", speed)):
        v = fmu.variables[name]
        assert (v.causality, v.variability, v.unit) == ("parameter", "fixed", unit), f"{model} {name}"
        assert v.start == pytest.approx(value, rel=1e-3), f"{model} {name}"
    start, _ = run(model, 0.0, 0.0, ENGINES[model], stop_s=0.01)
    assert start["rated_power"] == fmu.variables["rated_power"].start


@pytest.mark.parametrize("model", list(ENGINES))
def test_a_rating_beyond_the_engine_is_refused_with_what_it_makes(model):
    from spool.cosim import FmuError

    fmu = Fmu.open(DIST / f"{model}.fmu")
    power, _ = RATINGS[model]
    with Instance(fmu, "over") as inst:
        with pytest.raises(FmuError, match="rated_power .* is more than this engine makes"):
            inst.initialize(parameters={"rated_power": 1.2 * power},
                            inputs={"speed_setpoint": SETPOINT, "load_torque": 1000.0})


def test_engine_size_1_scales_the_gas_engine_to_its_rating():
    """engine_size 1 at 2500 hp and 1900 rpm (the frac study's engine) carries its rated torque."""
    fmu = Fmu.open(DIST / "GasEngine.fmu")
    torque = 0.98 * GAS_2500HP["rated_power"] / GAS_2500HP["rated_speed"]
    with Instance(fmu, "size") as inst:
        inst.initialize(parameters=GAS_2500HP,
                        inputs={"speed_setpoint": GAS_2500HP["rated_speed"], "load_torque": torque})
        got = inst.outputs()
    assert got["mechanical_power"] == pytest.approx(0.98 * 1864e3, rel=1e-3)
    assert got["load_fraction"] == pytest.approx(0.98, abs=0.01)
