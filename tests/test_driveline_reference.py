"""FracDriveline's pump over one revolution, against numbers recorded from the model before its
solver is made faster (the 1000 x real-time issue: "the mean pump flow, mean crank torque and the
peak chamber pressure ... agree within 0.5 % over a revolution at gears 3 and 8, 3000 and 12000 psi").

The driveline alone, engine speed held at 1800 rpm, converter locked, from its periodic steady start;
over the last whole pump revolution of a 3 s run sampled every 0.5 ms: the mean pump flow, the mean
pump (crank) torque, the mean impeller torque and the peak pressure of chamber 1 (the one the FMU
shows; the five are alike, 72 degrees apart). Record again only when the physics changes on purpose:
`.venv/bin/python tests/test_driveline_reference.py --record`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from exercise import DIST
from spool.cosim import Fmu, simulate
from spool.units import PA_PER_PSI, rpm_to_rads

REFERENCE = Path(__file__).with_name("data") / "driveline_revolution.json"
CASES = [(gear, psi) for gear in (3, 8) for psi in (3000.0, 12000.0)]
STEP_S, RUN_S = 0.0005, 3.0
TOLERANCE = 0.005


def revolution(gear: int, psi: float) -> dict[str, float]:
    """The pump's figures over the last whole revolution of the run."""
    inputs = {"engine_speed": rpm_to_rads(1800.0), "gear_command": gear,
              "discharge_pressure": psi * PA_PER_PSI, "suction_pressure": 60.0 * PA_PER_PSI}
    tr = simulate(Fmu.open(DIST / "FracDriveline.fmu"), RUN_S, STEP_S, inputs=lambda t, y: inputs)
    n = round(2 * np.pi / np.mean(tr["pump_speed"]) / STEP_S)
    last = slice(len(tr.time) - n, None)
    return {"mean_pump_flow_rate": float(np.mean(tr["pump_flow_rate"][last])),
            "mean_pump_torque": float(np.mean(tr["pump_torque"][last])),
            "mean_impeller_torque": float(np.mean(tr["impeller_torque"][last])),
            "peak_chamber_pressure_1": float(np.max(tr["chamber_pressure_1"][last]))}


def key(gear: int, psi: float) -> str:
    return f"gear {gear}, {psi:g} psi"


@pytest.mark.parametrize("gear, psi", CASES, ids=[key(*c) for c in CASES])
def test_the_pump_over_a_revolution_is_what_was_recorded(gear, psi):
    recorded = json.loads(REFERENCE.read_text())["cases"][key(gear, psi)]
    now = revolution(gear, psi)
    for name, value in recorded.items():
        assert now[name] == pytest.approx(value, rel=TOLERANCE), name


if __name__ == "__main__" and sys.argv[1:] == ["--record"]:
    REFERENCE.parent.mkdir(exist_ok=True)
    REFERENCE.write_text(json.dumps({
        "what": __doc__.split("\n\n")[1].replace("\n", " "),
        "units": {"mean_pump_flow_rate": "m3/s", "mean_pump_torque": "N.m", "mean_impeller_torque": "N.m",
                  "peak_chamber_pressure_1": "Pa"},
        "cases": {key(g, p): revolution(g, p) for g, p in CASES}}, indent=2) + "\n")
    print(f"-> {REFERENCE}")
