"""The master's parts: time grid, input functions, option and grid parsing (no FMU needed), and the
coupled loop's Gauss-Seidel order and stop condition (on the engine FMUs)."""

import numpy as np
import pytest

from exercise import LOAD_A_NM, LOAD_B_NM, RPM
from spool.cosim import Connection, Instance, TimeGrid, run_coupled, simulate
from spool.microgrid import MachineAdapter, RigidShaft, couple
from spool.scenarios import SCENARIOS, ConstantPowerLoad, LoadRamp, parse_params, step_profile
from spool.sweep import expand, parse_grid
from spool.units import NM_PER_LBFT, lbft_to_nm, rpm_to_rads

SPEED = rpm_to_rads(RPM)
INERTIA = 100.0  # kg m^2: a genset's rotating train
STOP, DT = 3.0, 0.01


def load_step(t: float) -> float:
    return LOAD_A_NM if t < 0.5 - 1e-12 else LOAD_B_NM


def test_time_grid_counts_integer_nanoseconds_like_libcosim():
    g = TimeGrid.from_seconds(0.0, 10.0, 0.01)
    assert g.steps == 1000 and g.step_ns == 10_000_000
    assert g.time(1000) == 10.0 and g.time(7) == 7 * 10_000_000 / 1e9
    assert TimeGrid.from_seconds(0.0, 1.005, 0.01).steps == 101  # a partial last step is completed
    with pytest.raises(ValueError):
        TimeGrid.from_seconds(0.0, 1.0, 0.0)


def test_load_ramp_holds_ramps_and_holds():
    r = LoadRamp(lbft_to_nm(700), lbft_to_nm(2200), lbft_to_nm(833), t_start=2.0)
    assert r.duration == pytest.approx(1500 / 833)
    assert r(0.0) == r(2.0) == lbft_to_nm(700)
    assert r(3.0) == pytest.approx(lbft_to_nm(700 + 833))
    assert r(10.0) == lbft_to_nm(2200)
    down = LoadRamp(lbft_to_nm(2200), lbft_to_nm(700), lbft_to_nm(833), t_start=0.0)
    assert down(1.0) == pytest.approx(lbft_to_nm(2200 - 833))


def test_constant_power_load_divides_by_speed_and_guards_zero():
    w = rpm_to_rads(1800)
    load = ConstantPowerLoad(w, step_profile(2.0, 0.0, 750e3))
    assert load(0.0, None) == {"speed_setpoint": w, "load_torque": 0.0}
    assert load(2.0, {"engine_speed": w})["load_torque"] == pytest.approx(750e3 / w)
    assert load(2.0, {"engine_speed": 0.9 * w})["load_torque"] == pytest.approx(750e3 / (0.9 * w))
    assert load(2.0, {"engine_speed": 0.0})["load_torque"] == pytest.approx(750e3 / (0.1 * w))


def test_grid_and_params_parsing():
    grid = parse_grid(["to-lbft=2200,3700", "engine=diesel,gas"])
    assert grid == {"to-lbft": [2200, 3700], "engine": ["diesel", "gas"]}
    assert expand(grid)[1] == {"to-lbft": 2200, "engine": "gas"}
    assert len(expand(grid)) == 4
    assert parse_params(["shaft_inertia=12.5", "turbo_stages=1"]) == {"shaft_inertia": 12.5, "turbo_stages": 1}
    for bad in (["to-lbft"], ["=1,2"], ["x=1", "x=2"]):
        with pytest.raises(ValueError):
            parse_grid(bad)
    with pytest.raises(ValueError):
        parse_params(["no_equals_sign"])


def test_scenario_options_are_checked():
    s = SCENARIOS["genset-load-step"]
    opts = s.normalize({"to-kw": "500", "param.shaft_inertia": "80"})
    assert opts["to_kw"] == 500.0 and opts["param"] == {"shaft_inertia": 80}
    with pytest.raises(ValueError, match="no option --pressure-psi"):
        s.normalize({"pressure-psi": 3000})
    with pytest.raises(ValueError, match="engine"):
        s.normalize({"engine": "steam"})


def test_lbft_factor():
    assert NM_PER_LBFT == pytest.approx(0.3048 * 4.4482216152605)
    assert lbft_to_nm(7000) == pytest.approx(9491, abs=1)  # the brief's 1 pu


def mode0(engine):
    """The FMU's own crankshaft (shaft_mode 0) with `load_step` as its load torque."""
    return simulate(engine, STOP, DT, parameters={"shaft_inertia": INERTIA},
                    inputs=lambda t, y: {"speed_setpoint": SPEED, "load_torque": load_step(t)})


def jacobi_rigid_shaft_speed(engine):
    """`couple`'s exchange in the other order: the shaft integrates the engine's torque at the start of the step."""
    shaft = RigidShaft(INERTIA, SPEED, load_step)
    [(_, torque0)] = shaft.start(0.0)
    port = MachineAdapter(shaft, SPEED)
    with Instance(engine, "jacobi") as inst:
        inst.initialize(parameters={"shaft_mode": 1},
                        inputs={"speed_setpoint": SPEED, "shaft_speed": SPEED, "load_torque": torque0})
        trace = run_coupled(TimeGrid.from_seconds(0.0, STOP, DT), [inst, port], lambda t, ys: [{}, {}],
                            connections=[Connection(inst, "brake_torque", port, "torque"),
                                         Connection(port, "speed", inst, "shaft_speed")],
                            recorded=["shaft_speed"])
    return trace["shaft_speed"]


def test_gauss_seidel_order_follows_the_fmus_own_crankshaft(engine):
    """A rigid shaft the master integrates (shaft_mode 1, `couple`: Gauss-Seidel, engine first) follows the
    FMU's crankshaft within a quarter of the largest speed change over one communication step of mode 0
    (h max|dw/dt|, the first-order term of an exchange that lags by a step); the same exchange in Jacobi
    order, which hands the shaft the torque from the start of the step, lags by more than that."""
    w0 = mode0(engine)["engine_speed"]
    one_step = float(np.max(np.abs(np.diff(w0))))
    gauss_seidel = couple(engine, RigidShaft(INERTIA, SPEED, load_step), TimeGrid.from_seconds(0.0, STOP, DT),
                          SPEED).trace["shaft_speed"]
    error = float(np.max(np.abs(gauss_seidel - w0)))
    jacobi = float(np.max(np.abs(jacobi_rigid_shaft_speed(engine) - w0)))
    assert error < 0.25 * one_step < jacobi, (
        f"{engine.model_identifier}: Gauss-Seidel {error:.4g}, Jacobi {jacobi:.4g} rad/s, one step {one_step:.4g}")


def test_run_stops_at_the_first_point_where_the_condition_holds(simplified):
    """`until` ends the run on the row where it first holds; the rows up to it are the full run's, to the bit."""
    threshold = 0.98 * SPEED
    full = mode0(simplified)
    grid = TimeGrid.from_seconds(0.0, STOP, DT)
    with Instance(simplified, "until") as inst:
        inst.initialize(parameters={"shaft_inertia": INERTIA},
                        inputs={"speed_setpoint": SPEED, "load_torque": LOAD_A_NM})
        stopped = run_coupled(grid, [inst], lambda t, ys: [{"speed_setpoint": SPEED, "load_torque": load_step(t)}],
                              recorded=["speed_setpoint", "load_torque"],
                              until=lambda t, ys: ys[0]["engine_speed"] < threshold)
    first = int(np.argmax(full["engine_speed"] < threshold))
    assert 0 < first < grid.steps, "the load step should pull the speed below the threshold inside the run"
    assert len(stopped.time) == first + 1
    assert np.array_equal(stopped.data, full.data[:first + 1])
