"""frac-spread (issue 19): pump units on one FracManifold, the operator's rate controller, a unit
trip, and the same run in one process and as HELICS federates."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from exercise import DIST
from spool.scenarios import run_scenario
from spool.frac import PumpData
from spool.spread import MAX_SPREAD_RPM
from spool.cosim import Fmu
from spool.units import BBL_MIN_PER_M3S, PA_PER_PSI, rpm_to_rads

NEEDS = ("DieselEngine", "GasEngine", "FracDriveline", "FracManifold")
pytestmark = pytest.mark.skipif(any(not (DIST / f"{n}.fmu").is_file() for n in NEEDS),
                                reason="the spread's FMUs are not built yet")


def spread(**options):
    return run_scenario("frac-spread", {"fmu": str(DIST), **options}).cases[0]


@pytest.fixture(scope="module")
def diesel_upshift():
    """4 diesel units at 3000 psi: 35 bbl/min in 6th gear, then the 40 bbl/min stage, which needs 1983 rpm
    in 6th (above the 1950 rpm ceiling) and so an upshift of every unit to 7th (1594 rpm)."""
    return spread(units=4, engine="diesel", pressure_psi=3000.0, rate_bbl_min=40.0, start_rate_pct=87.5,
                  step_s=5.0, stop_s=15.0)


def test_four_diesel_units_hold_a_40_bbl_min_stage_through_an_upshift(diesel_upshift):
    s = diesel_upshift.summary
    assert (s["from_gear"], s["to_gear"]) == (6, 7)
    assert [g["gear"] for g in s["gear_commands"]] == [7]
    assert s["rate_held"] and not s["stalled_units"] and not s["units_at_limit"]
    assert abs(s["final_rate_bbl_min"] - 40.0) < 0.4
    assert all(u["gear"] == 7 for u in s["units"])
    # the shift unlocks every converter at once: the rate dips, the manifold keeps it from collapsing
    assert 0.75 * 40.0 < s["min_rate_bbl_min"] < 39.5
    # and the pressure the well gives at the rate is the stage's
    assert abs(s["max_discharge_pressure_psi"] - 3000.0) < 300.0


def test_the_units_run_at_the_speed_their_share_of_the_rate_needs(diesel_upshift):
    """Each unit's engine runs at the feed-forward speed of its share in its gear (the pump's
    displacement and volumetric efficiency at the stage's pressure), within the little the PI trims:
    8.75 bbl/min in 6th before the step, 10 bbl/min in 7th at the end."""
    tr = diesel_upshift.trace
    pump = PumpData.of(Fmu.open(DIST / "FracDriveline.fmu"))
    dp = (3000.0 - 60.0) * PA_PER_PSI
    for window, share, gear in (((3.0, 5.0), 8.75, 6), ((13.0, 15.0), 10.0, 7)):
        inside = (tr.time > window[0]) & (tr.time <= window[1])
        expected = pump.engine_speed(share / BBL_MIN_PER_M3S, gear, dp)
        for i in range(1, 5):
            assert np.mean(tr[f"u{i}.engine_speed"][inside]) == pytest.approx(expected, rel=0.02)


def test_the_manifold_conserves_what_the_pumps_put_in(diesel_upshift):
    tr = diesel_upshift.trace
    pumped, well, stored = tr["manifold.pumped_volume"], tr["manifold.well_volume"], tr["manifold.stored_volume"]
    assert np.max(np.abs(pumped - well - stored)) <= 1e-6 * pumped[-1]


def test_gas_units_at_12000_psi_stall_in_the_upshift_as_one_unit_does():
    """Section 4.3 on one unit: the gas engine cannot carry the 12000 psi upshift. Four gas units on
    one manifold fail the same way: every unit stalls after the shift and the rate collapses."""
    c = spread(units=4, engine="gas", pressure_psi=12000.0, step_s=5.0, stop_s=15.0)
    s = c.summary
    assert (s["from_gear"], s["to_gear"]) == (3, 4)
    assert s["stalled_units"] == [1, 2, 3, 4]
    assert not s["rate_held"] and s["final_rate_bbl_min"] < 0.1 * s["rate_setpoint_bbl_min"]
    for i in range(1, 5):
        stalled = c.trace[f"u{i}.stalled"] > 0.5
        assert c.trace.time[np.argmax(stalled)] > 5.0


def test_after_a_trip_the_others_take_its_share():
    """4 diesel units at 3000 psi, 40 bbl/min in 7th: unit 2 trips. The other three each pump a third
    more, which needs 2125 rpm in 7th: the operator shifts them to 8th (1673 rpm) and the rate holds,
    none at a limit."""
    c = spread(units=4, engine="diesel", pressure_psi=3000.0, rate_bbl_min=40.0, step_s=0.0,
               trip_unit=2, trip_s=4.0, stop_s=14.0)
    s = c.summary
    assert s["rate_held"] and not s["units_at_limit"] and not s["stalled_units"]
    assert (s["from_gear"], s["to_gear"]) == (7, 8)
    assert s["units"][1]["tripped"] and s["units"][1]["final_engine_speed_rpm"] < 1.0
    tr = c.trace
    # the tripped engine stops: once stalled it makes no torque against the pump (friction only)
    assert np.all(tr["u2.brake_torque"][tr["u2.stalled"] > 0.5] <= 1.0)
    pump = PumpData.of(Fmu.open(DIST / "FracDriveline.fmu"))
    dp = (3000.0 - 60.0) * PA_PER_PSI
    ratio = pump.engine_speed(40.0 / 3, 8, dp) / pump.engine_speed(10.0, 7, dp)
    before = (tr.time > 2.0) & (tr.time < 4.0)
    after = tr.time > 12.0
    for i in (1, 3, 4):
        w = tr[f"u{i}.engine_speed"]
        assert np.mean(w[after]) / np.mean(w[before]) == pytest.approx(ratio, rel=0.02)


def test_a_trip_beyond_the_others_limits_says_which_units_and_how_much_rate_was_lost():
    """At 12000 psi only gears 1-4 carry the pressure, and the stage runs in 4th: after a trip the
    other three would need 2180 rpm and stop at the 1950 rpm ceiling. The report names them and
    the rate lost, the setpoint less what three units pump at that speed."""
    c = spread(units=4, engine="diesel", pressure_psi=12000.0, step_s=0.0, trip_unit=1, trip_s=4.0,
               stop_s=14.0)
    s = c.summary
    assert s["max_gear"] == 4 and s["to_gear"] == 4
    assert not s["rate_held"]
    assert s["units_at_limit"] == [2, 3, 4] and not s["stalled_units"]
    pump = PumpData.of(Fmu.open(DIST / "FracDriveline.fmu"))
    dp = (12000.0 - 60.0) * PA_PER_PSI
    three = 3 * rpm_to_rads(MAX_SPREAD_RPM) / pump.engine_speed(1.0, 4, dp)
    assert s["final_rate_bbl_min"] == pytest.approx(three * BBL_MIN_PER_M3S, rel=0.02)
    assert s["rate_lost_bbl_min"] == pytest.approx(s["rate_setpoint_bbl_min"] - s["final_rate_bbl_min"], abs=1e-9)


def test_in_process_and_helics_runs_agree():
    """The same spread (4 units, a shift) in one process and as HELICS federates in separate
    processes: the same rate within 0.1 % at every point (bit for bit, every column), the same outcome."""
    options = dict(units=4, engine="diesel", pressure_psi=3000.0, rate_bbl_min=40.0, start_rate_pct=87.5,
                   step_s=1.0, stop_s=3.0)
    local = spread(**options)
    federated = spread(**options, helics=True, federates_per_process=2)
    assert federated.summary["mode"] == "helics"
    a, b = local.trace["manifold.well_flow_rate"], federated.trace["manifold.well_flow_rate"]
    assert len(a) == len(b)
    assert np.max(np.abs(a - b)) <= 1e-3 * np.max(np.abs(a))  # the bound
    # and in fact the same numbers: both are Jacobi on one grid with the same start (spool.federation)
    for name in federated.trace.names:
        np.testing.assert_array_equal(federated.trace[name], local.trace[name], err_msg=name)
    assert local.summary["stalled_units"] == federated.summary["stalled_units"]
    assert local.summary["rate_held"] == federated.summary["rate_held"]


def test_units_started_elsewhere_with_spool_federate_join_the_run(tmp_path):
    """A user on three machines: a broker (tcp_ss, with the --maxsize the README gives), the command
    running all but two units, and `spool federate` in two other processes (the other machines'
    parts) running one each from the federation's file: their rows come to the recorder over
    HELICS. The run is the in-process one, to the digits trace.csv keeps."""
    options = dict(units=4, engine="diesel", pressure_psi=3000.0, rate_bbl_min=40.0, step_s=0.0, stop_s=1.0)
    with socket.socket() as s:
        s.bind(("", 0))
        port = s.getsockname()[1]
    broker = subprocess.Popen([str(Path(sys.executable).with_name("helics_broker")), "-f", "7", "-t", "tcp_ss",
                               "--maxsize=65536", "--port", str(port), "--loglevel=no_print"])
    address = f"tcp://127.0.0.1:{port}"
    spec = tmp_path / "federation.json"
    spool = [str(Path(sys.executable).with_name("spool"))]
    run = subprocess.Popen(spool + ["run", "frac-spread", "--units", "4", "--rate-bbl-min", "40", "--step-s", "0",
                                    "--stop-s", "1", "--fmu", str(DIST), "--helics", "--broker", address,
                                    "--external", "unit3+unit4", "--helics-dir", str(tmp_path),
                                    "--no-plots",
                                    "--out", str(tmp_path / "out")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    others = None
    try:
        deadline = time.monotonic() + 60
        while not spec.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        others = [subprocess.Popen(spool + ["federate", "--spec", str(spec), "--broker", address, "--names", name],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                  for name in ("unit3", "unit4")]
        ended = [p.communicate(timeout=120) for p in others]
        out, err = run.communicate(timeout=120)
    finally:
        for p in (run, broker, *(others or [])):
            p.kill()
            p.wait()
    assert [p.returncode for p in others] == [0, 0], [e for _, e in ended]
    assert run.returncode == 0, err
    assert "--names unit3\n" in err and "--names unit4\n" in err
    from spool.cosim import Trace

    federated = Trace.read_csv(tmp_path / "out" / "trace.csv")
    local = spread(**options).trace
    for name in federated.names:  # trace.csv holds 10 significant digits
        np.testing.assert_allclose(federated[name], local[name], rtol=1e-9, atol=0, err_msg=name)
