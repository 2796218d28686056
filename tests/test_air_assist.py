"""GasEngine's compressed-air boost of section 4.4 (Figures 4-20, 4-21): a tank feeding the intake
manifold through a valve commanded by ``air_assist_command``."""

from __future__ import annotations

import numpy as np
import pytest

from exercise import DIST, rated_torque
from spool.cosim import Fmu, simulate
from spool.units import rpm_to_rads

R_AIR = 287.0  # J/(kg.K): GasProperties::AIR.r (the tank's air)
OPEN_S, STOP_S = 1.0, 8.0


@pytest.fixture(scope="module")
def fmu():
    path = DIST / "GasEngine.fmu"
    if not path.is_file():
        pytest.skip("GasEngine.fmu not built")
    return Fmu.open(path)


def run(fmu, command=1.0, **parameters):
    """A loaded genset (40 % of rated torque at 1800 rpm) with the valve at `command` from OPEN_S on."""
    load = 0.4 * rated_torque(fmu)
    inputs = lambda t, y: {"speed_setpoint": rpm_to_rads(1800.0), "load_torque": load,  # noqa: E731
                           "air_assist_command": command if t >= OPEN_S - 1e-9 else 0.0}
    return simulate(fmu, STOP_S, 0.005, inputs=inputs, parameters={"shaft_inertia": 100.0, **parameters})


@pytest.fixture(scope="module")
def small_tank(fmu):
    """50 L at 10 bar: empty (down to the manifold's pressure) within a second of opening."""
    return run(fmu, air_tank_volume=0.05, air_tank_initial_pressure=10e5)


def test_the_air_used_is_the_tanks_mass_loss(small_tank, fmu):
    """The air the manifold received equals the tank's loss, m0 - p V / (R T), within 1e-6 of the
    tank's initial mass at every sample."""
    tr = small_tank
    volume, temperature = 0.05, float(fmu.variables["air_tank_temperature"].start)
    mass = lambda p: p * volume / (R_AIR * temperature)  # noqa: E731
    m0 = mass(10e5)
    loss = m0 - mass(tr["air_tank_pressure"])
    assert np.max(np.abs(tr["air_assist_mass_used"] - loss)) < 1e-6 * m0
    assert tr["air_assist_mass_used"][-1] > 0.9 * (m0 - mass(2e5)), "the tank hardly emptied"


def test_an_empty_tank_stops_assisting_without_a_solver_failure(small_tank):
    """The tank falls to the manifold's pressure and the flow to zero; the run goes on (no error) and no
    air flows back into the tank when the manifold's pressure rises again."""
    tr = small_tank
    t, flow = tr.time, tr["air_assist_mass_flow"]
    assert np.all(flow >= 0.0)
    assert flow[(t > OPEN_S) & (t < OPEN_S + 0.1)].max() > 0.5
    assert flow[-1] < 1e-3 * flow.max()
    assert np.min(tr["air_tank_pressure"] / tr["intake_manifold_pressure"]) < 1.02
    assert np.all(np.diff(tr["air_tank_pressure"]) <= 1e-6 * tr["air_tank_pressure"][0])
    assert not tr["stalled"].any()


def test_the_extra_air_is_fuelled_and_a_shut_valve_changes_nothing(fmu, small_tank):
    """The fuel valve meters on the cylinders' air, so while the tank blows into the manifold the engine
    makes more torque than it needs and speeds up; with the valve shut nothing moves from the start."""
    shut = run(fmu, command=0.0, air_tank_volume=0.05, air_tank_initial_pressure=10e5)
    assert small_tank["engine_speed"].max() > shut["engine_speed"].max() + rpm_to_rads(5.0)
    assert np.all(small_tank["air_fuel_ratio"] == pytest.approx(27.5, rel=1e-6))
    assert np.all(shut["air_assist_mass_used"] == 0.0)
    assert np.ptp(shut["engine_speed"]) < 1e-6 * shut["engine_speed"][0]
