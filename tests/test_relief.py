"""FracDriveline's discharge relief (the "transient support" issue: a relief valve from the pump's
discharge header back to its suction, opened by `relief_command`, unloads the pump during a gear shift).

* Shut (relief_command 0, the default), the driveline is the one before the relief was added: every
  output of short runs with a gear change, at 12000 and 3000 psi, against numbers recorded from the
  FMU built before the change (`tests/data/driveline_relief_shut.json`).
* Stepped 0 -> 1 -> 0 at 12000 psi in 4th, engine speed held at 1800 rpm: at every sample the pump's
  flow is the well's plus the relief's, the header is at the discharge pressure while the well takes
  flow and below it only with the check valve shut; fully open, the pump torque and the engine's load
  fall to under 1 % of the shut values (the header falls to within a few psi of the suction); shut
  again, they come back.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from exercise import DIST
from spool.cosim import Fmu, FmuError, Instance, simulate
from spool.units import PA_PER_PSI, rpm_to_rads

REFERENCE = Path(__file__).with_name("data") / "driveline_relief_shut.json"
#: case name -> (start gear, gear commanded at 0.1 s, discharge psi)
SHUT_CASES = {"gear 4, 12000 psi, shift to 3 at 0.1 s": (4, 3, 12000.0),
              "gear 8, 3000 psi, shift to 7 at 0.1 s": (8, 7, 3000.0)}
SHUT_STEP_S, SHUT_RUN_S = 0.005, 0.7
SUCTION = 60.0 * PA_PER_PSI
DISCHARGE = 12000.0 * PA_PER_PSI
#: relief_command 1 over [OPEN_AT, SHUT_AT), 0 otherwise
OPEN_AT, SHUT_AT, RUN_S, STEP_S = 1.0, 3.0, 5.0, 0.001


@pytest.fixture(scope="module")
def driveline() -> Fmu:
    path = DIST / "FracDriveline.fmu"
    if not path.is_file():
        pytest.skip("FracDriveline.fmu not built yet")
    return Fmu.open(path)


def shut_run(fmu: Fmu, gear: int, then: int, psi: float) -> dict[str, list[float]]:
    """Every output of a run with a gear change at 0.1 s, relief_command left at its default."""
    def inputs(t, y):
        return {"engine_speed": rpm_to_rads(1800.0), "gear_command": gear if t < 0.1 - 1e-9 else then,
                "discharge_pressure": psi * PA_PER_PSI, "suction_pressure": SUCTION}
    tr = simulate(fmu, SHUT_RUN_S, SHUT_STEP_S, inputs=inputs)
    return {"time": tr.time.tolist(), **{n: tr[n].tolist() for n in fmu.names("output", ["Real", "Integer", "Boolean"])}}


@pytest.mark.parametrize("case", list(SHUT_CASES))
def test_relief_shut_is_the_driveline_before_the_relief(driveline, case):
    recorded = json.loads(REFERENCE.read_text())["cases"][case]
    now = shut_run(driveline, *SHUT_CASES[case])
    assert len(now["time"]) == len(recorded["time"])
    exact = total = 0
    for name, values in recorded.items():
        got = np.asarray(now[name])
        want = np.asarray(values)
        # bit for bit on the machine it was recorded on; 1e-12 leaves room for another libm
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300, err_msg=name)
        exact += int(np.sum(got == want))
        total += want.size
    print(f"{case}: {exact} of {total} values bit for bit")


def relief_run(fmu: Fmu):
    """0 -> 1 -> 0 at 12000 psi, 4th gear, engine speed held at 1800 rpm."""
    def inputs(t, y):
        u = 1.0 if OPEN_AT - 1e-9 <= t < SHUT_AT - 1e-9 else 0.0
        return {"engine_speed": rpm_to_rads(1800.0), "gear_command": 4, "discharge_pressure": DISCHARGE,
                "suction_pressure": SUCTION, "relief_command": u}
    return simulate(fmu, RUN_S, STEP_S, inputs=inputs)


@pytest.fixture(scope="module")
def stepped(driveline):
    return relief_run(driveline)


def test_pump_flow_is_well_flow_plus_relief_flow_at_every_sample(stepped):
    tr = stepped
    q, well, relief = tr["pump_flow_rate"], tr["well_flow_rate"], tr["relief_flow_rate"]
    assert np.all(q > 0.0)
    assert np.all(np.abs(q - well - relief) <= 1e-9 * np.abs(q)), np.max(np.abs(q - well - relief) / q)
    assert np.all(well >= 0.0) and np.all(relief >= 0.0)
    p_h = tr["discharge_header_pressure"]
    assert np.all(p_h <= DISCHARGE) and np.all(p_h >= SUCTION)
    # the check valve: flow to the well only at the discharge pressure
    assert np.all(well[p_h < DISCHARGE] == 0.0)
    # a row's outputs end the step the previous row's inputs were held over
    held = np.r_[tr["relief_command"][0], tr["relief_command"][:-1]]
    shut = held == 0.0
    assert 0 < np.sum(~shut) < len(held)
    assert np.all(relief[shut] == 0.0) and np.all(p_h[shut] == DISCHARGE) and np.all(well[shut] == q[shut])
    assert np.all(well[~shut] == 0.0) and np.all(relief[~shut] == q[~shut])


def revolution_means(tr, t_end: float) -> dict[str, float]:
    """Means over the last whole pump revolution before `t_end`."""
    before = tr.time < t_end - 1e-9
    n = round(2 * np.pi / np.mean(tr["pump_speed"][before]) / STEP_S)
    last = np.flatnonzero(before)[-n:]
    return {name: float(np.mean(tr[name][last])) for name in
            ("pump_torque", "impeller_torque", "discharge_header_pressure", "pump_flow_rate", "relief_flow_rate")}


def test_a_fully_open_relief_unloads_the_pump_and_shut_it_loads_it_again(stepped):
    shut = revolution_means(stepped, OPEN_AT)
    opened = revolution_means(stepped, SHUT_AT)
    again = revolution_means(stepped, RUN_S)
    for name, m in (("shut", shut), ("open", opened), ("shut again", again)):
        print(f"{name:>10}: pump torque {m['pump_torque']:.0f} N.m, impeller torque {m['impeller_torque']:.1f} N.m, "
              f"header {m['discharge_header_pressure'] / PA_PER_PSI:.1f} psi, pump flow "
              f"{m['pump_flow_rate'] * 1e3:.2f} L/s, relief {m['relief_flow_rate'] * 1e3:.2f} L/s")
    # 12000 psi x 8.24 L per revolution: about 100 kN.m at the crank, 7.3 kN.m from the engine
    assert shut["pump_torque"] > 9e4 and shut["impeller_torque"] > 6e3
    # the 3 in relief takes all of the flow a few psi above the suction; the valves' drops are the rest
    assert opened["discharge_header_pressure"] - SUCTION < 5 * PA_PER_PSI
    assert opened["relief_flow_rate"] == pytest.approx(opened["pump_flow_rate"], rel=1e-12)
    assert opened["pump_torque"] < 0.01 * shut["pump_torque"]
    assert opened["impeller_torque"] < 0.01 * shut["impeller_torque"]
    assert again["pump_torque"] == pytest.approx(shut["pump_torque"], rel=0.03)
    assert again["impeller_torque"] == pytest.approx(shut["impeller_torque"], rel=0.03)


@pytest.mark.parametrize("bad", [1.5, -0.1, float("nan"), float("inf")])
def test_relief_command_outside_zero_to_one_is_refused(driveline, bad):
    with Instance(driveline, "relief") as inst:
        inst.initialize(inputs={"gear_command": 4, "discharge_pressure": DISCHARGE})
        inst.do_step(0.0, 0.01)
        with pytest.raises(FmuError, match="relief_command"):
            inst.set({"relief_command": bad})
        inst.set({"relief_command": 1.0})
        inst.do_step(0.01, 0.01)


if __name__ == "__main__" and sys.argv[1:2] == ["--record"]:
    # `.venv/bin/python tests/test_relief.py --record [FMU]`: only when the shut driveline changes on purpose
    fmu = Fmu.open(Path(sys.argv[2]) if sys.argv[2:] else DIST / "FracDriveline.fmu")
    REFERENCE.parent.mkdir(exist_ok=True)
    REFERENCE.write_text(json.dumps({
        "what": "FracDriveline's outputs with the relief shut: every output every 5 ms over 0.7 s, engine speed held "
                "at 1800 rpm, suction 60 psi, a gear command at 0.1 s; first recorded from the FMU built before the "
                "discharge relief was added (driveline sources of commit c60773a). tests/test_relief.py checks the model against it.",
        "step_s": SHUT_STEP_S, "run_s": SHUT_RUN_S,
        "cases": {case: shut_run(fmu, *args) for case, args in SHUT_CASES.items()}}) + "\n")
    print(f"-> {REFERENCE}")
