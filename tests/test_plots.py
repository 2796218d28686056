"""spool.plots on synthetic traces: the panels of the richer engines appear when their outputs exist.

DieselEngine and GasEngine are built later; this draws their outputs (SPEC
section 3 names) from a made-up trace, so the plotting code is exercised now.
"""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from exercise import DIST
from spool import metrics, plots
from spool.cosim import Trace, Variable
from spool.results import write_result
from spool.scenarios import SCENARIOS, Case, run_scenario
from spool.units import rpm_to_rads

OUTPUTS = {  # name: (unit, type)
    "engine_speed": ("rad/s", "Real"), "brake_torque": ("N.m", "Real"), "mechanical_power": ("W", "Real"),
    "fuel_mass_flow": ("kg/s", "Real"), "air_mass_flow": ("kg/s", "Real"), "air_fuel_ratio": ("1", "Real"),
    "load_fraction": ("1", "Real"), "intake_manifold_pressure": ("Pa", "Real"),
    "exhaust_manifold_pressure": ("Pa", "Real"), "turbo_speed": ("rad/s", "Real"),
    "turbo_speed_lp": ("rad/s", "Real"), "throttle_position": ("1", "Real"),
    "smoke_limited": (None, "Boolean"), "stalled": (None, "Boolean"),
}


def fake_engine():
    def var(name, causality, unit, type_="Real", start=None):
        return Variable(name, 0, type_, causality, "continuous", None, start, None, None, unit, None, None)
    variables = {n: var(n, "output", u, t) for n, (u, t) in OUTPUTS.items()}
    variables["speed_setpoint"] = var("speed_setpoint", "input", "rad/s")
    variables["load_torque"] = var("load_torque", "input", "N.m")
    variables["afr_min"] = var("afr_min", "parameter", "1", start=20.0)
    return SimpleNamespace(model_identifier="DieselEngine", variables=variables)


def fake_case(tmp_path=None):
    t = np.arange(0, 12.0, 0.01)
    w0 = rpm_to_rads(1800)
    dip = np.where(t < 2, 0, 0.04 * np.exp(-(t - 2) / 1.0) * np.sin(np.clip(t - 2, 0, None) * 2))
    cols = {
        "time": t, "speed_setpoint": np.full_like(t, w0), "load_torque": np.where(t < 2, 3000.0, 5000.0),
        "engine_speed": w0 * (1 - dip), "brake_torque": np.where(t < 2.3, 3000.0, 5000.0),
        "mechanical_power": 5000.0 * w0 * (1 - dip), "fuel_mass_flow": np.full_like(t, 0.05),
        "air_mass_flow": np.full_like(t, 1.2), "air_fuel_ratio": 24 - 6 * np.exp(-(t - 2).clip(0)),
        "load_fraction": np.full_like(t, 0.5), "intake_manifold_pressure": np.full_like(t, 2.5e5),
        "exhaust_manifold_pressure": np.full_like(t, 2.2e5), "turbo_speed": np.full_like(t, 9000.0),
        "turbo_speed_lp": np.full_like(t, 6000.0), "throttle_position": np.full_like(t, 0.8),
        "smoke_limited": ((t > 2) & (t < 3)).astype(float), "stalled": np.zeros_like(t),
    }
    trace = Trace(list(cols), np.column_stack(list(cols.values())))
    summary = metrics.speed_summary(t, cols["engine_speed"], w0, 2.0)
    return Case("3000-5000Nm", fake_engine(), trace, summary, 2.0, 2.0, {}, "ramp")


def test_engine_panels_follow_the_outputs():
    case = fake_case()
    _, panels = plots._extra_panels(case)
    titles = [p[0] for p in panels]
    assert titles[:4] == ["air-fuel ratio", "pressures", "rotor speeds", "throttle"]
    afr = panels[0]
    assert afr[3]["hline"] == 20.0 and afr[3]["shade"] == "smoke_limited"
    pressures = dict(panels[1][1])
    assert np.allclose(pressures["intake manifold pressure"], 2.5)  # bar
    rotors = dict(panels[2][1])
    assert np.allclose(rotors["turbo speed"], 9000 * 30 / np.pi / 1000)  # krpm


def test_case_figures_are_written(tmp_path):
    paths = plots.case_figures(fake_case(), tmp_path)
    assert {p.name for p in paths} == {"speed.png", "torque.png", "engine.png"}
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_sweep_figure_one_and_two_dimensions(tmp_path):
    rows = [{"rpm": r, "to-kw": k, "max_speed_deviation_pct": r / 1000 + k / 100, "recovery_time_s": 1.0,
             "stalled": k > 800, "error": ""} for r in (1500, 1800) for k in (300, 900)]
    assert plots.sweep_figure(rows, ["rpm", "to-kw"], tmp_path / "map.png").stat().st_size > 5_000
    line = [r for r in rows if r["rpm"] == 1800]
    assert plots.sweep_figure(line, ["to-kw"], tmp_path / "line.png").stat().st_size > 5_000


def test_sweep_axes_are_labelled_with_the_options_words_and_units():
    assert plots.option_label("rate-lbft-s", SCENARIOS["diesel-ramp"].all_options()) == "ramp rate [lb-ft/s]"
    assert plots.option_label("to-kw", SCENARIOS["microgrid"].all_options()) == "electrical load after the step [kW]"
    assert plots.option_label("param.shaft_inertia") == "shaft_inertia (FMU parameter)"


def test_each_regime_has_its_own_colour():
    assert len(set(plots.REGIME_COLORS.values())) == len(plots.REGIME_COLORS)


def test_the_afr_panel_does_not_scale_to_a_fuel_cut():
    case = fake_case()
    case.trace["air_fuel_ratio"][-1] = 1000.0  # the fuel cut's value
    _, panels = plots._extra_panels(case)
    assert max(np.max(y) for _, y in panels[0][1]) <= 100.0


def test_class_figure_draws_stalls_and_the_marker_legend(tmp_path):
    rows = [{"step_pct_of_rated": p, "frequency_dip_pct": d, "iso8528_class": c, "stalled": s, "error": ""}
            for p, d, c, s in ((10, 3.0, "G3", False), (30, 9.0, "G2", False), (60, 90.0, None, True))]
    path = plots.class_figure({"engine": rows}, tmp_path / "classes.png")
    assert path.stat().st_size > 20_000


#: Short runs of every scenario (the figures, not the physics, are under test).
SCENARIO_RUNS = {  # scenario: (options, FMUs it needs)
    "diesel-ramp": ({"after-s": 2.0}, ("DieselEngine",)),
    "simplified-ramp": ({"after-s": 2.0}, ("SimplifiedDiesel",)),
    "gas-ramp": ({"after-s": 2.0}, ("GasEngine",)),
    "genset-load-step": ({"engine": "diesel", "after-s": 2.0}, ("DieselEngine",)),
    "microgrid": ({"engine": "simplified", "step-at-s": 0.5, "after-s": 2.0}, ("SimplifiedDiesel",)),
    "frac-shift": ({"engine": "diesel"}, ("DieselEngine", "FracDriveline")),
    "frac-support": ({"support": "relief", "relief-s": 0.5, "stop-s": 35.0}, ("GasEngine", "FracDriveline")),
    "engine-series": ({"engines": "800:25", "steps-pct": "20", "after-s": 2.0}, ("DieselEngine",)),
    "frac-spread": ({"units": 2, "step-s": 1.0, "stop-s": 3.0, "trip-unit": 2, "trip-s": 2.0},
                    ("DieselEngine", "FracDriveline", "FracManifold")),
}
#: Axis labels that are counts or names, not quantities with a unit.
DIMENSIONLESS = {"gear", "class reached", "parameter (nominal)"}
UNIT = re.compile(r"\[[^\]]+\]|\(FMU parameter\)")


@pytest.fixture
def drawn(monkeypatch):
    """Every figure the plot functions save, as (file name, figure), recorded just before saving."""
    figures = []
    finish = plots._finish

    def record(fig, path):
        figures.append((Path(path).name, fig))
        return finish(fig, path)

    monkeypatch.setattr(plots, "_finish", record)
    return figures


def assert_axes_labelled(figures):
    """Every axes with data has x and y labels, each with a unit in brackets or known to be dimensionless.
    Stacked panels and twins share the x label of the axes they share x with; a colour bar has only its y label."""
    assert figures
    for name, fig in figures:
        for ax in fig.axes:
            if not ax.get_visible() or not (ax.lines or ax.collections or ax.patches or ax.images):
                continue
            xlabels = [a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax) if a.get_xlabel()]
            labels = [ax.get_ylabel()] + ([] if hasattr(ax, "_colorbar") else xlabels[:1] or [""])
            for label in labels:
                assert label, f"{name}: an axes ({ax.get_title() or ax.get_ylabel()!r}) lacks a label"
                assert UNIT.search(label) or label in DIMENSIONLESS, f"{name}: {label!r} has no unit"


@pytest.mark.parametrize("scenario", list(SCENARIO_RUNS))
def test_every_figure_of_a_scenario_has_labelled_axes_with_units(scenario, drawn, tmp_path):
    options, needs = SCENARIO_RUNS[scenario]
    missing = [n for n in needs if not (DIST / f"{n}.fmu").is_file()]
    if missing:
        pytest.skip(f"{', '.join(missing)}.fmu not built yet")
    out = write_result(run_scenario(scenario, {**options, "fmu": str(DIST)}), tmp_path)
    written = {p.relative_to(out) for p in out.rglob("*.png")}
    assert len(drawn) == len(written)
    assert_axes_labelled(drawn)


def test_sweep_and_class_figures_have_labelled_axes_with_units(drawn, tmp_path):
    options = SCENARIOS["diesel-ramp"].all_options()
    rows = [{"to-lbft": k, "rate-lbft-s": r, "max_speed_deviation_pct": r / 100, "recovery_time_s": 1.0,
             "stalled": r > 800, "regime": "stall" if r > 800 else "clear", "error": ""}
            for k in (2200.0, 3700.0) for r in (294.0, 833.0)]
    plots.sweep_figure(rows, ["to-lbft", "rate-lbft-s"], tmp_path / "sweep.png", options=options)
    plots.sweep_figure(rows[:2], ["rate-lbft-s"], tmp_path / "line.png", options=options)
    plots.regimes_figure(rows, ["to-lbft", "rate-lbft-s"], tmp_path / "regimes.png", options=options)
    classes = [{"step_pct_of_rated": p, "frequency_dip_pct": d, "iso8528_class": c, "stalled": False, "error": ""}
               for p, d, c in ((10, 3.0, "G3"), (30, 9.0, "G2"))]
    plots.class_figure({"engine": classes}, tmp_path / "classes.png")
    assert_axes_labelled(drawn)


def test_the_fleet_figure_has_labelled_axes_with_units(drawn, tmp_path):
    out = write_result(run_scenario("microgrid", {"gensets": "simplified,simplified", "step-at-s": 0.5,
                                                  "after-s": 1.0, "fmu": str(DIST)}), tmp_path)
    assert [p.name for p in out.rglob("*.png")] == ["fleet.png"] == [name for name, _ in drawn]
    assert_axes_labelled(drawn)
