"""The grid port of every engine FMU (SPEC section 3, ``shaft_mode`` 1), without a power-system tool.

In shaft_mode 1 the FMU has no crankshaft: a machine model owns the rotor. The
same engine on the same rigid inertia must then give the same speed trace
whether the FMU integrates the crankshaft (mode 0, ``load_torque`` in) or the
master does (mode 1, `spool.microgrid.RigidShaft`: J dw/dt = T_brake - T_load,
semi-implicit per step), within a tolerance that shrinks with the
communication step. And a machine speed the FMU cannot take (zero, negative,
NaN) is an error with a message naming ``shaft_speed``, never a silent value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from exercise import LOAD_A_NM, LOAD_B_NM, RPM
from spool.cosim import FmuError, Instance, TimeGrid, simulate
from spool.microgrid import RigidShaft, couple
from spool.units import rpm_to_rads

SPEED = rpm_to_rads(RPM)
#: A genset's rotating train (engine + flywheel + alternator), as genset-load-step's default.
INERTIA = 100.0
T_STEP, STOP = 0.5, 4.0


def load(t: float) -> float:
    """Table 2-3's second ramp levels as a step: 2200 -> 3700 lb-ft at T_STEP."""
    return LOAD_A_NM if t < T_STEP - 1e-12 else LOAD_B_NM


def mode0_speed(engine, dt):
    trace = simulate(engine, STOP, dt, parameters={"shaft_inertia": INERTIA},
                     inputs=lambda t, y: {"speed_setpoint": SPEED, "load_torque": load(t)})
    return trace.time, trace["engine_speed"]


def mode1_speed(engine, dt):
    run = couple(engine, RigidShaft(INERTIA, SPEED, load), TimeGrid.from_seconds(0.0, STOP, dt), SPEED)
    return run.trace.time, run.trace["shaft_speed"]


def test_mode1_follows_mode0_and_converges_with_the_step(engine):
    """Max speed difference below 1 % of the dip per 10 ms of step, and smaller at 5 ms than at 20 ms (the
    largest difference moves along the recovery with the step, so one halving need not shrink it)."""
    errors = {}
    for dt in (0.02, 0.005):
        t0, w0 = mode0_speed(engine, dt)
        t1, w1 = mode1_speed(engine, dt)
        assert np.array_equal(t0, t1)
        dip = SPEED - float(np.min(w0))
        assert dip > 0.01 * SPEED, "the load step should pull the speed down by more than 1 %"
        errors[dt] = float(np.max(np.abs(w1 - w0)))
        assert errors[dt] < dip * dt / 1.0, (
            f"{engine.model_identifier} dt {dt}: mode 1 differs from mode 0 by {errors[dt]:.4g} rad/s "
            f"(dip {dip:.3g} rad/s)")
    assert errors[0.005] < 0.75 * errors[0.02], errors


def test_mode1_steady_start_holds_the_trimmed_torque(engine):
    """Initialised at shaft_speed with load_torque as the torque to trim to, the engine delivers it and stays put."""
    with Instance(engine, "trim") as inst:
        inst.initialize(parameters={"shaft_mode": 1},
                        inputs={"speed_setpoint": SPEED, "shaft_speed": SPEED, "load_torque": LOAD_A_NM})
        first = inst.get(["brake_torque", "mechanical_power"])
        for k in range(100):
            inst.do_step(0.01 * k, 0.01)
        last = inst.get(["brake_torque"])
    assert first["brake_torque"] == pytest.approx(LOAD_A_NM, rel=1e-6)
    assert first["mechanical_power"] == pytest.approx(LOAD_A_NM * SPEED, rel=1e-6)
    assert last["brake_torque"] == pytest.approx(LOAD_A_NM, rel=1e-4)


def test_mode1_outputs_follow_shaft_speed_at_once(engine):
    """engine_speed, brake_torque and mechanical_power declare a direct dependency on shaft_speed in
    ModelStructure: after fmi2SetReal(shaft_speed), fmi2GetReal shows the new speed without a step."""
    with Instance(engine, "feedthrough") as inst:
        inst.initialize(parameters={"shaft_mode": 1},
                        inputs={"speed_setpoint": SPEED, "shaft_speed": SPEED, "load_torque": LOAD_A_NM})
        inst.do_step(0.0, 0.01)
        inst.set({"shaft_speed": 0.95 * SPEED})
        out = inst.get(["engine_speed", "brake_torque", "mechanical_power"])
    assert out["engine_speed"] == pytest.approx(0.95 * SPEED, rel=1e-12)
    assert out["mechanical_power"] == pytest.approx(out["brake_torque"] * 0.95 * SPEED, rel=1e-12)


@pytest.mark.parametrize("bad", [0.0, -10.0, math.nan], ids=["zero", "negative", "nan"])
def test_mode1_refuses_a_bad_shaft_speed(engine, bad):
    with Instance(engine, "bad-speed") as inst:
        inst.initialize(parameters={"shaft_mode": 1},
                        inputs={"speed_setpoint": SPEED, "shaft_speed": SPEED, "load_torque": LOAD_A_NM})
        with pytest.raises(FmuError) as err:
            inst.set({"shaft_speed": bad})
            inst.do_step(0.0, 0.01)
    assert err.value.status == 3  # fmi2Error
    assert "shaft_speed" in str(err.value)


class _BrokenMachine(RigidShaft):
    """A machine model whose speed goes bad after a few steps (a diverged solver, a unit slip)."""

    def __init__(self, bad):
        super().__init__(INERTIA, SPEED, load)
        self.bad = bad
        self.steps = 0

    def advance(self, t_next):
        super().advance(t_next)
        self.steps += 1
        if self.steps == 3:
            self.omega = self.bad * SPEED


@pytest.mark.parametrize("bad", [0.0, -0.5, math.nan], ids=["zero", "negative", "nan"])
def test_master_surfaces_a_bad_machine_speed(simplified, bad):
    """The master hands the machine's speed over as it is, and the FMU's refusal comes back with context."""
    with pytest.raises(FmuError) as err:
        couple(simplified, _BrokenMachine(bad), TimeGrid.from_seconds(0.0, 0.1, 0.01), SPEED)
    text = str(err.value)
    assert "shaft_speed" in text and "machine model's speed" in text and "t = 0.03" in text
    assert err.value.trace is not None and len(err.value.trace.time) == 3
