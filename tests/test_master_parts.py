"""The master's parts that need no FMU: time grid, input functions, option and grid parsing."""

import pytest

from spool.cosim import TimeGrid
from spool.scenarios import SCENARIOS, ConstantPowerLoad, LoadRamp, parse_params, step_profile
from spool.sweep import expand, parse_grid
from spool.units import NM_PER_LBFT, lbft_to_nm, rpm_to_rads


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
