"""The transient-support study of `make demo` (dissertation section 4.4, issue 20): for each support of
`spool run frac-support`, the smallest size with which the gas engine completes the 12000 psi upshift,
found by a sweep of its sizes on Dask and a refinement below the smallest that completes; a chart of
outcome against size and what each support used."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .plots import option_label, support_study_figure
from .results import write_json, write_result
from .scenarios import SCENARIOS, run_scenario
from .sweep import run_points, write_table

#: The transient-support study (dissertation section 4.4): the gas engine's 12000 psi upshift, which stalls
#: unsupported, with each support over sizes within realistic bounds (`spool run frac-support`).
SUPPORT_FOLDER = "frac-support"
SUPPORT_OPTIONS = {"engine": "gas", "pressure-psi": 12000.0}
TURBO_KW = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0, 125.0, 150.0)
AIR_TANK_L = (25.0, 50.0, 100.0, 150.0, 250.0, 500.0, 1000.0, 2000.0, 3000.0)


@dataclass(frozen=True, eq=False)
class SupportSeries:
    """One line of the study: a support over its sizes, with the other options fixed (each one its own key)."""

    label: str          # its name in the chart, the table and OUT/frac-support/
    support: str
    key: str            # the size option
    sizes: tuple
    fixed: dict
    used: str           # the summary field of what it used
    used_label: str     # that field's axis label
    log_x: bool = False

    def point(self, size: float) -> dict:
        return {"support": self.support, self.key: float(size), **self.fixed}


SUPPORT_SERIES = (
    # an electric machine on a 2500 hp engine's turbochargers (two or four of them): up to 150 kW in all,
    # started 1 s before the gear command (the shift controller knows when it will shift), off at once
    # 3 s after the clutch closes, or faded out over 10 s from then
    SupportSeries("turbo-assist", "turbo-assist", "assist-kw", TURBO_KW, {"lead-s": 1.0},
                  "assist_energy_kj", "electrical energy used [kJ]"),
    SupportSeries("turbo-assist-fade-10s", "turbo-assist", "assist-kw", TURBO_KW,
                  {"lead-s": 1.0, "fade-s": 10.0}, "assist_energy_kj", "electrical energy used [kJ]"),
    # an air receiver charged to 30 bar gauge (an engine room's air-start receiver), its valve open from the
    # gear command until the tank is empty: 25 L to 3 m3
    SupportSeries("air-assist", "air-assist", "tank-l", AIR_TANK_L, {"tank-bar": 30.0}, "air_used_kg",
                  "air used [kg]", log_x=True),
    # open from the gear command: the shift takes 1 s to the clutch closing; up to 3 s
    SupportSeries("relief", "relief", "relief-s", (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0), {},
                  "relief_volume_gal", "fluid bypassed to the suction [gal]"),
)
#: Sizes run between the smallest that completes and the largest below it that fails, after the first pass.
SUPPORT_REFINE = 3
#: Fields of each study row kept in support_study.json.
SUPPORT_FIELDS = ("completed", "stalled", "stalled_at_s", "gear_command_s", "support_on_s", "support_off_s",
                  "min_engine_speed_after_shift_rpm", "max_engine_speed_after_shift_rpm", "commanded_rpm_after_shift",
                  "recovery_time_s", "pump_speed_change_pct", "max_turbo_speed_krpm", "turbo_speed_limit_krpm",
                  "assist_energy_kj", "air_used_kg", "relief_volume_gal", "error")


def completing(rows: list[dict], key: str) -> list[float]:
    """The sizes with which the upshift completed, smallest first."""
    return sorted(float(r[key]) for r in rows if not r.get("error") and r["completed"])


def refined_points(series: SupportSeries, rows: list[dict]) -> list[dict]:
    """Sizes between the smallest that completes and the largest below it that fails (or 0)."""
    done = completing(rows, series.key)
    if not done:
        return []
    below = max((float(r[series.key]) for r in rows if float(r[series.key]) < done[0]), default=0.0)
    return [series.point(v) for v in np.linspace(below, done[0], SUPPORT_REFINE + 2)[1:-1]]


def stall_text(rows: list[dict]) -> str:
    """When the runs that stalled did, from the support going (fully) off: why a size fails."""
    after = [r["stalled_at_s"] - r["support_off_s"] for r in rows if r["stalled"]]
    return f"stall {min(after):+.1f} to {max(after):+.1f} s from the support going off" if after else "do not stall"


def support_verdict(series: SupportSeries, rows: list[dict]) -> tuple[str, float | None]:
    """The study's line for one series, and the size whose run it writes (the smallest completing, else the
    largest run)."""
    ok = [r for r in rows if not r.get("error")]
    if not ok:
        return f"frac-support {series.label}: no case ran", None
    key, unit = series.key, ok[0]["support_size_unit"]
    name = f"frac-support {series.label}" + "".join(f", {k} {v:g}" for k, v in series.fixed.items())
    done = completing(ok, key)
    if not done:
        sizes = sorted(float(r[key]) for r in ok)
        return (f"{name}: no size from {sizes[0]:g} to {sizes[-1]:g} {unit} completes the upshift; the runs "
                f"{stall_text(ok)}"), sizes[-1]
    first = next(r for r in ok if float(r[key]) == done[0])
    used, used_unit = series.used_label.rstrip("]").rsplit(" [", 1)
    failed_above = [r for r in ok if float(r[key]) > done[0] and not r["completed"]]
    above = (f"; larger sizes fail ({', '.join(f'{float(r[key]):g}' for r in failed_above)} {unit}: they "
             f"{stall_text(failed_above)})") if failed_above else "; every larger size completes"
    return (f"{name}: the upshift completes from {done[0]:.3g} {unit} (after the gear command "
            f"{first['min_engine_speed_after_shift_rpm']:.0f}-{first['max_engine_speed_after_shift_rpm']:.0f} rpm, "
            f"turbocharger up to {first['max_turbo_speed_krpm']:.1f} krpm; "
            f"{used} {first[series.used]:.1f} {used_unit}){above}"), done[0]


def available_series(options: dict, skipped: list) -> list[SupportSeries]:
    """The study's series whose support the FMUs have (the others are listed as skipped)."""
    scenario, studied = SCENARIOS["frac-support"], []
    for series in SUPPORT_SERIES:
        try:
            scenario.support(scenario.normalize({**options, **series.point(series.sizes[0])}))
        except (ValueError, FileNotFoundError) as e:
            skipped.append(f"{SUPPORT_FOLDER} {series.label} ({e})")
            continue
        studied.append(series)
    return studied


def sweep_series(studied: list[SupportSeries], options: dict) -> tuple[dict, dict]:
    """The run without support and each series' rows by size: every size on Dask, then the refinement
    below each series' smallest that completes (a second Dask run)."""
    labelled = [(None, {"support": "none"})] + [(s, s.point(v)) for s in studied for v in s.sizes]
    rows = run_points("frac-support", [p for _, p in labelled], options)
    by_series = {s: [r for (o, _), r in zip(labelled, rows) if o is s] for s in studied}
    refine = [(s, p) for s in studied for p in refined_points(s, by_series[s])]
    for (s, _), r in zip(refine, run_points("frac-support", [p for _, p in refine], options) if refine else []):
        by_series[s].append(r)
    return rows[0], {s: sorted(rs, key=lambda r: float(r[s.key])) for s, rs in by_series.items()}


def series_result(series: SupportSeries, rows: list[dict]) -> tuple[dict, dict, float | None]:
    """One series' entry in support_study.json, its column of the chart, and the size whose run to write."""
    line, size = support_verdict(series, rows)
    done = completing(rows, series.key)
    smallest = done[0] if done else None
    record = {"support": series.support, "size_option": series.key, "fixed": series.fixed,
              "smallest_completing": smallest, "completing": done, "line": line,
              "cases": [{series.key: r[series.key], **{f: r.get(f) for f in SUPPORT_FIELDS}} for r in rows]}
    panel = {"title": series.label, "xlabel": option_label(series.key, SCENARIOS["frac-support"].all_options()),
             "key": series.key, "rows": rows, "used": series.used, "used_label": series.used_label,
             "smallest": smallest, "log_x": series.log_x}
    return record, panel, size


def run_support_study(out: Path, dist: Path, skipped: list, failed: list) -> list[str]:
    """For each transient support the smallest size with which the gas engine completes the 12000 psi
    upshift (`sweep_series`); the chart, the table and each series' run at that size (or at its largest if
    none completes) into OUT/frac-support/."""
    options = {**SUPPORT_OPTIONS, "fmu": str(dist)}
    studied = available_series(options, skipped)
    if not studied:
        return []
    baseline, by_series = sweep_series(studied, options)
    rows = [baseline] + [r for rs in by_series.values() for r in rs]
    failed.extend(f"{SUPPORT_FOLDER}: {r['support']}: {r['error']}" for r in rows if r.get("error"))
    folder = out / SUPPORT_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    lines, panels = [], []
    study = {"options": SUPPORT_OPTIONS, "no_support": {f: baseline.get(f) for f in SUPPORT_FIELDS}}
    for series, mine in by_series.items():
        study[series.label], panel, size = series_result(series, mine)
        lines.append(study[series.label]["line"])
        panels.append(panel)
        if size is not None:
            write_result(run_scenario("frac-support", {**options, **series.point(size)}), folder / series.label)
    write_table(rows, ["support"] + sorted({s.key for s in studied}), folder / "support_study.csv")
    write_json(folder / "support_study.json", study)
    support_study_figure(panels, folder / "support_study.png", baseline.get("min_engine_speed_after_shift_rpm"),
                         title="gas engine, 12000 psi upshift (3 -> 4): transient supports")
    lines.append(f"support study {folder / 'support_study.png'}")
    return lines
