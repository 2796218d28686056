"""The turbocharger assist of section 4.4 (Figure 4-19) on both state-based engines: an electric
machine on the high-pressure rotor through a one-way clutch, commanded by ``turbo_assist_power``."""

from __future__ import annotations

import numpy as np
import pytest

from exercise import DIST, rated_torque
from spool.cosim import Fmu, simulate
from spool.units import rpm_to_rads

ENGINES = ("DieselEngine", "GasEngine")
#: A loaded genset shaft at 1800 rpm: 40 % of each engine's rated torque.
LOAD_FRACTION = 0.4
ON_S, OFF_S, STOP_S = 1.0, 3.0, 5.0


def run(name: str, command_w: float, **parameters) -> tuple:
    fmu = Fmu.open(DIST / f"{name}.fmu")
    setpoint = rpm_to_rads(1800.0)
    load = LOAD_FRACTION * rated_torque(fmu)
    inputs = lambda t, y: {"speed_setpoint": setpoint, "load_torque": load,  # noqa: E731
                           "turbo_assist_power": command_w if ON_S - 1e-9 <= t < OFF_S - 1e-9 else 0.0}
    trace = simulate(fmu, STOP_S, 0.001, inputs=inputs, parameters={"shaft_inertia": 100.0, **parameters})
    return fmu, trace


@pytest.fixture(scope="module", params=ENGINES)
def engine(request):
    if not (DIST / f"{request.param}.fmu").is_file():
        pytest.skip(f"{request.param}.fmu not built")
    return request.param


def test_the_energy_is_the_integral_of_the_drawn_power(engine):
    """50 kW for 2 s below the rating and the speed limit: the machine draws its command, so it has used
    exactly 100 kJ (within 1e-6), and its shaft power is the efficiency times that."""
    fmu, tr = run(engine, 50e3)
    eta = float(fmu.variables["turbo_assist_efficiency"].start)
    assert tr["turbo_assist_energy"][-1] == pytest.approx(50e3 * (OFF_S - ON_S), rel=1e-6)
    t, shaft = tr.time, tr["turbo_assist_shaft_power"]
    on = (t > ON_S + 0.01) & (t < OFF_S - 0.01)
    assert np.allclose(shaft[on], eta * 50e3, rtol=1e-9)
    assert np.all(shaft[(t < ON_S - 0.01) | (t > OFF_S + 0.01)] == 0.0)


def test_the_assist_spins_the_rotor_up_and_never_past_its_limit(engine):
    """A 2 MW machine commanded at full power with a tip-speed limit that puts the rotor's limit 10 % above
    its speed: the rotor rises to the limit and stays at or below it, and the machine never takes power
    from the rotor."""
    fmu, idle = run(engine, 0.0)
    start = float(idle["turbo_speed"][0])
    # omega_max = v_tip / r: the wheel radius from the default tip speed and the limit it gives
    radius = float(fmu.variables["turbo_assist_tip_speed_limit"].start) / float(idle["turbo_assist_speed_limit"][0])
    _, tr = run(engine, 2e6, turbo_assist_rating=2e6, turbo_assist_tip_speed_limit=1.1 * start * radius)
    limit = float(tr["turbo_assist_speed_limit"][0])
    assert limit == pytest.approx(1.1 * start, rel=1e-9)
    speed = tr["turbo_speed"]
    assert speed.max() <= limit * (1.0 + 1e-6)
    assert speed.max() > start + 0.8 * (limit - start), "the assist did not spin the rotor up"
    assert np.all(tr["turbo_assist_shaft_power"] >= 0.0)
    assert idle["turbo_assist_energy"][-1] == 0.0 and np.all(idle["turbo_assist_shaft_power"] == 0.0)
