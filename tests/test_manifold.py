"""FracManifold (issue 19) through the packaged FMU: the fluid pumped in is what the well took plus
what compression stored, the pressure settles to p_well + k Q^2 with the time constant
(V / K) 2 k Q after a flow step, and bad inputs are clear errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from exercise import DIST
from federation_toys import Lag
from spool.cosim import Connection, Fmu, FmuError, Instance, TimeGrid, run_coupled, simulate
from spool.units import M3_PER_BBL, PA_PER_PSI

#: m3/s in one bbl/min.
BBL_MIN = M3_PER_BBL / 60.0
STEP = 0.01


@pytest.fixture(scope="module")
def manifold() -> Fmu:
    path = DIST / "FracManifold.fmu"
    if not path.is_file():
        pytest.skip("FracManifold.fmu not built yet")
    return Fmu.open(path)


def capacitance(fmu: Fmu) -> float:
    """V / K, m3/Pa, from the FMU's own resources/manifold.json."""
    data = json.loads((fmu.unzip_dir / "resources" / "manifold.json").read_text())
    assert (data["volume"]["unit"], data["bulk_modulus"]["unit"]) == ("m3", "Pa")
    return data["volume"]["value"] / data["bulk_modulus"]["value"]


def flows(units: int, bbl_min: float) -> dict:
    return {f"pump_flow[{i}]": bbl_min * BBL_MIN for i in range(1, units + 1)}


def test_the_default_well_takes_100_bbl_min_at_12000_psi(manifold):
    with Instance(manifold, "default") as inst:
        inst.initialize(parameters={"pump_units": 4}, inputs=flows(4, 25.0))
        y = inst.get(["discharge_pressure", "well_flow_rate", "friction_pressure"])
    assert y["discharge_pressure"] == pytest.approx(12000.0 * PA_PER_PSI, rel=1e-9)
    assert y["well_flow_rate"] == pytest.approx(100.0 * BBL_MIN, rel=1e-9)
    assert y["friction_pressure"] == pytest.approx(5000.0 * PA_PER_PSI, rel=1e-9)


def test_pumped_volume_is_well_volume_plus_stored_volume_with_pulsating_flows(manifold):
    """Four units pulsating out of phase (+-40 %, 1.3 Hz) and a rate cut at 6 s, for 10 s: at every
    communication point pumped = well + stored within 1e-6 of the volume pumped."""

    def inputs(t, y):
        cut = 1.0 if t < 6.0 else 0.5
        return {f"pump_flow[{i}]": cut * 10.0 * BBL_MIN * (1.0 + 0.4 * math.sin(2 * math.pi * 1.3 * t + i))
                for i in range(1, 5)}

    tr = simulate(manifold, 10.0, STEP, inputs=inputs, parameters={"pump_units": 4})
    pumped, well, stored = tr["pumped_volume"], tr["well_volume"], tr["stored_volume"]
    assert pumped[-1] > 10.0 * 40.0 * BBL_MIN * 0.7
    # the pulsation and the cut move the pressure: the stored volume is not a rounding error
    assert np.ptp(stored) > 1e-3 * pumped[-1], np.ptp(stored)
    imbalance = np.abs(pumped - well - stored)[1:] / pumped[1:]
    assert np.max(imbalance) < 1e-6, f"worst imbalance {np.max(imbalance):.2e} of the pumped volume"
    assert not tr.warnings, tr.warnings


def test_the_pressure_settles_to_p_well_plus_k_q2_with_the_time_constant_of_c_times_dp_dq(manifold):
    """4 x 10 bbl/min stepped by 2 % at 0.5 s: the pressure's distance to p_well + k Q^2 decays as
    exp(-t / tau), tau = (V / K) 2 k Q (0.2 s with the default well) within 5 %, and it gets there."""
    q0, q1 = 40.0 * BBL_MIN, 40.8 * BBL_MIN
    t_step = 0.5

    def inputs(t, y):
        return flows(4, (q1 if t >= t_step - 1e-9 else q0) / 4 / BBL_MIN)

    tr = simulate(manifold, 5.0, STEP, inputs=inputs, parameters={"pump_units": 4})
    p_well, k = manifold.start("well_pressure"), manifold.start("friction_coefficient")
    p0, p1 = p_well + k * q0**2, p_well + k * q1**2
    p = tr["discharge_pressure"]
    assert p[0] == pytest.approx(p0, rel=1e-9)
    assert p[-1] == pytest.approx(p1, rel=1e-7)
    assert tr["well_flow_rate"][-1] == pytest.approx(q1, rel=1e-6)
    left = (p1 - p) / (p1 - p0)
    fit = (tr.time > t_step) & (left < 0.5) & (left > 0.02)
    assert np.count_nonzero(fit) > 20
    tau = -1.0 / np.polyfit(tr.time[fit], np.log(left[fit]), 1)[0]
    expected = capacitance(manifold) * 2.0 * k * q1
    assert tau == pytest.approx(expected, rel=0.05), (tau, expected)


@pytest.mark.parametrize("units", [0, 33])
def test_pump_units_outside_1_to_32_is_refused(manifold, units):
    with Instance(manifold, "units") as inst:
        inst.instantiate()
        with pytest.raises(FmuError) as e:
            inst.set({"pump_units": units})
    text = str(e.value)
    assert "pump_units" in text and "[1, 32]" in text, text


@pytest.mark.parametrize("value, says", [(-0.01, "out of range"), (math.nan, "not a finite number")])
def test_negative_and_nan_flows_are_refused(manifold, value, says):
    with Instance(manifold, "flow") as inst:
        inst.initialize(parameters={"pump_units": 2}, inputs=flows(2, 10.0))
        with pytest.raises(FmuError) as e:
            inst.set({"pump_flow[2]": value})
    text = str(e.value)
    assert "pump_flow[2]" in text and says in text and "[0, 1]" in text, text


def test_a_nan_flow_from_a_coupled_source_names_the_manifold_its_sources_and_the_fmus_reason(manifold):
    """A master sets all of a target's inputs in one call: the error of that call names every
    connection into it and carries the FMU's own explanation."""
    q = 10.0 * BBL_MIN
    good, bad = Lag("a", tau=1.0, bias=q, y0=q), Lag("b", tau=1.0, bias=math.nan, y0=q)
    with Instance(manifold, "manifold") as inst:
        inst.initialize(parameters={"pump_units": 2}, inputs=flows(2, 10.0))
        with pytest.raises(FmuError) as e:
            run_coupled(TimeGrid.from_seconds(0.0, 5 * STEP, STEP), [good, bad, inst], lambda t, ys: [{}, {}, {}],
                        connections=[Connection(good, "a.y", inst, "pump_flow[1]"),
                                     Connection(bad, "b.y", inst, "pump_flow[2]")])
    text = str(e.value)
    assert text.startswith(f"at t = {STEP:g} s, manifold's inputs from a's a.y as pump_flow[1], b's b.y as "
                           "pump_flow[2]: "), text
    assert "pump_flow[2]" in text.split(": ", 1)[1] and "not a finite number" in text, text
    assert len(e.value.trace.time) == 1  # the row at t_0; the failure came setting t_1's inputs


def test_a_flow_on_a_port_not_in_use_is_refused_at_the_exit_and_at_a_step(manifold):
    with Instance(manifold, "exit") as inst:
        with pytest.raises(FmuError) as e:
            inst.initialize(parameters={"pump_units": 2}, inputs={**flows(2, 10.0), "pump_flow[3]": 10.0 * BBL_MIN})
    assert e.value.function == "fmi2ExitInitializationMode"
    text = str(e.value)
    assert "pump_flow[3]" in text and "pump_units = 2" in text, text

    with Instance(manifold, "step") as inst:
        inst.initialize(parameters={"pump_units": 2}, inputs=flows(2, 10.0))
        inst.do_step(0.0, STEP)
        inst.set({"pump_flow[32]": 1.0 * BBL_MIN})
        with pytest.raises(FmuError) as e:
            inst.do_step(STEP, STEP)
    assert e.value.function == "fmi2DoStep"
    text = str(e.value)
    assert "pump_flow[32]" in text and "pump_units = 2" in text, text
