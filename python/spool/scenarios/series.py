"""`spool run engine-series`: engines of any size from their power and displacement (chapter 5).

Each engine is sized by `spool turbo size` (the chapter 5 method with DieselEngine's own assumptions,
checked at its rating) and built by DieselEngine itself from the start values the tool writes
(``turbo_sizing`` 1). For each one the study reports its design point, its steady operating points on
the normalized maps (Figures 5-9 to 5-11) and, on a genset of matching inertia, the ISO 8528-5 class
of load steps from no load: the largest step that stays in each class.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .. import metrics, turbo
from ..units import rpm_to_rads
from .base import Option, Result, Scenario, combine
from .engine import GensetLoadStep

#: Table 5-1's four gensets (kW:L).
TABLE_5_1 = "507:15,1470:50.3,1975:60.2,2515:77.6"
#: The genset's inertia constant H (engine, flywheel and alternator), s, and its power factor: the
#: alternator's apparent power is the engine's rating / 0.8 (modeling notes: H 0.7-1.1 s).
INERTIA_H_S = 0.9
POWER_FACTOR = 0.8


def parse_engines(text: str) -> list[tuple[float, float]]:
    """``"507:15,1470:50.3"`` -> [(507.0, 15.0), (1470.0, 50.3)] (kW, litres)."""
    out = []
    for item in str(text).split(","):
        kw, sep, litres = item.strip().partition(":")
        try:
            pair = (float(kw), float(litres))
        except ValueError:
            pair = None
        if not sep or pair is None or not all(v > 0 for v in pair):
            raise ValueError(f"--engines wants POWER_KW:DISPLACEMENT_L,... (positive numbers), got {item!r}")
        out.append(pair)
    return out


def parse_steps(text: str) -> list[float]:
    steps = sorted({float(s) for s in str(text).split(",") if s.strip()})
    if not steps or not all(0.0 < s <= 100.0 for s in steps):
        raise ValueError(f"--steps-pct wants percentages in (0, 100], got {text!r}")
    return steps


def genset_inertia(rated_power_w: float, rated_speed: float, h_s: float = INERTIA_H_S) -> float:
    """J = 2 H S / omega^2 with S = P / power factor, kg m^2."""
    return 2.0 * h_s * rated_power_w / POWER_FACTOR / rated_speed ** 2


class EngineSeries(Scenario):
    name = "engine-series"
    help = "engines sized by the chapter 5 method from power and displacement: maps and load acceptance"
    description = (
        "Each engine of --engines is sized by `spool turbo size` (DieselEngine, one stage, turbo_sizing 1: "
        "wheels, rotor inertia, volumes, friction, torque and fueling curves and governor gains from its "
        "rating) and checked at its rating; its steady points at 20-100 % load are drawn on the normalized "
        "maps, and load steps from no load on a genset of matching inertia (H = 0.9 s, S = rating / 0.8) "
        "give the largest step in each ISO 8528-5 class.")
    options = (
        Option("engines", str, TABLE_5_1, "engines as POWER_KW:DISPLACEMENT_L,... (default: Table 5-1's four)"),
        Option("rpm", float, 1800.0, "rated speed of every engine [rpm]", above=0.0),
        Option("steps-pct", str, "5,10,15,20,25,30,35,40,50,60",
               "load steps from no load, percent of each engine's rating"),
        Option("inertia-h", float, INERTIA_H_S, "genset inertia constant H [s]", above=0.0),
        Option("after-s", float, 15.0, "time simulated after each step [s]", above=0.0),
    )

    def run(self, options=None) -> Result:
        opts = self.normalize(options or {})
        engines = parse_engines(opts["engines"])
        steps = parse_steps(opts["steps_pct"])
        speed = rpm_to_rads(opts["rpm"])
        rows, cases, points = [], [], []
        for k, (kw, litres) in enumerate(engines):
            label = f"{kw:g} kW, {litres:g} L"
            print(f"engine-series: {k + 1}/{len(engines)} {label}: sizing", file=sys.stderr, flush=True)
            row, case, pts = self._engine(label, kw, litres, speed, steps, opts)
            rows.append(row)
            if case is not None:
                cases.append(case)
            if pts is not None:
                points.append(pts)
        if not cases:
            raise ValueError("engine-series: no engine could be sized: " +
                             "; ".join(f"{r['label']}: {r['error']}" for r in rows))
        # the SPEC fields over the runs kept (each engine's largest G2 step), then the study
        summary = combine(cases) if len(cases) > 1 else dict(cases[0].summary)
        summary.update(scenario=self.name, engines=rows,
                       options={k: v for k, v in opts.items() if k != "fmu" or v is not None})
        summary["line"] = self._line(rows)
        result = Result(self.name, summary, cases)
        result.figures = lambda out: self._figures(out, rows, points)
        return result

    def _engine(self, label, kw, litres, speed, steps, opts):
        """One engine: its sizing and checks, the class of each step, the case of its largest G2 step."""
        row = {"label": label, "power_kw": kw, "displacement_l": litres}
        try:
            sized = turbo.size(kw, litres, speed_rpm=opts["rpm"])
        except turbo.TurboError as e:
            return {**row, "error": str(e)}, None, None
        engine = sized["engine"]
        if "error" in engine or not engine["checks"]["passed"]:
            return {**row, "error": engine.get("error") or engine["checks"]["error"]}, None, None
        params = dict(engine["fmu_params"])
        inertia = genset_inertia(kw * 1e3, speed, opts["inertia_h"])
        row.update(bmep_bar=engine["bmep_bar"], compressor_diameter_m=engine["compressor_diameter_m"],
                   turbine_diameter_m=engine["turbine_diameter_m"], rotor_inertia_kgm2=engine["rotor_inertia_kgm2"],
                   rated_check=engine["checks"], shaft_inertia_kgm2=inertia)
        runs = []
        for s in steps:
            options = {"engine": "diesel", "from-kw": 0.0, "to-kw": s / 100.0 * kw, "rpm": opts["rpm"],
                       "inertia-kgm2": inertia, "after-s": opts["after_s"], "dt-s": opts["dt_s"],
                       "fmu": opts["fmu"], "param": [params]}
            runs.append((s, GensetLoadStep().run(options).cases[0]))
            print(f"engine-series: {label}: step {s:g} % -> {runs[-1][1].summary['iso8528_class'] or 'no class'}",
                  file=sys.stderr, flush=True)
        classes = [c.summary["iso8528_class"] for _, c in runs]
        pcts = [s for s, _ in runs]
        row["steps"] = [{"step_pct_of_rated": s, "iso8528_class": c.summary["iso8528_class"],
                         "frequency_nadir_hz": c.summary["frequency_nadir_hz"],
                         "frequency_dip_pct": c.summary["frequency_dip_pct"], "stalled": c.summary["stalled"]}
                        for s, c in runs]
        row["largest_step_pct"] = metrics.largest_step_per_class(pcts, classes)
        row["stalled_steps_pct"] = [s for s, c in runs if c.summary["stalled"]]
        # the case kept with its trace: the largest step in G2, else the smallest step
        g2 = row["largest_step_pct"].get("G2")
        s_kept, case = next(((s, c) for s, c in runs if s == g2), runs[0])
        case.name = f"{kw:g}kW-{litres:g}L-{s_kept:g}pct"
        case.summary.update(case=case.name, series_engine=label)
        pts = json.loads(turbo.call(["points", "--power-kw", str(kw), "--displacement-l", str(litres),
                                     "--speed-rpm", str(opts["rpm"]), "--label", label, "--json"]))
        return row, case, pts

    @staticmethod
    def _line(rows) -> str:
        parts = []
        for r in rows:
            if "error" in r:
                parts.append(f"{r['label']}: not sized ({r['error']})")
                continue
            cls = ", ".join(f"{c} {v:g} %" if v is not None else f"{c} none"
                            for c, v in r["largest_step_pct"].items() if c.startswith("G"))
            parts.append(f"{r['label']}: D_C {r['compressor_diameter_m'] * 1e3:.0f} mm, "
                         f"D_T {r['turbine_diameter_m'] * 1e3:.0f} mm, largest step {cls}")
        return "engine-series: " + "; ".join(parts)

    @staticmethod
    def _figures(out: Path, rows, points) -> list[Path]:
        from ..plots import class_figure, series_figure  # plots imports the scenarios package

        files = [series_figure(rows, out / "acceptance.png")]
        steps = {r["label"]: r["steps"] for r in rows if "steps" in r}
        if steps:
            files.append(class_figure(steps, out / "classes.png", title="engines of the chapter 5 series"))
        if points:
            (out / "operating_points.json").write_text(
                json.dumps({"kind": "operating_points_set", "engines": points}, indent=1))
            files += turbo.plot_operating_points(points, out)
        return files
