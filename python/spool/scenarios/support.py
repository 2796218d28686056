"""`spool run frac-support`: the section 4.3 upshift (frac-shift's master and summary) with one of section
4.4's transient supports, which the gas engine at 12000 psi needs: without one it stalls in the upshift with
its throttle wide open, the turbocharger unable to supply the air.

Each support is switched by the shift command (the gear command at 31.0 s), at full command while on:

* ``turbo-assist``: the electric machine on the high-pressure rotor (`turbo_assist_power`, its rating
  `turbo_assist_rating` set to the same power) from ``--lead-s`` before the gear command (the shift is the
  controller's own, so it can be forecast) until `HOLD_S` after the lock-up clutch closes;
* ``air-assist``: the valve from a compressed-air tank into the intake manifold (`air_assist_command` 1,
  GasEngine only) from the gear command to the end of the run, until the tank is empty: its blowdown is
  the boost's own fade, and the FMU's non-return valve stops the flow when the tank is down to the
  manifold pressure (shut at a fixed time instead, the engine stalls after it shuts whatever the tank).
  The tank is ``--tank-l`` litres charged to ``--tank-bar`` bar gauge (atmosphere `ATMOSPHERE_PA` added
  for the FMU's absolute `air_tank_initial_pressure`; the tank temperature is the FMU's default);
* ``relief``: the pump's discharge relief (`relief_command` 1 on FracDriveline) from the gear command for
  ``--relief-s`` seconds: the pump unloads, the well takes nothing meanwhile;
* ``none``: nothing; the run is frac-shift's.

With ``--fade-s`` the turbo assist's or the relief's command then falls to nothing in a straight line over
that time instead of at once: a turbo assist cut at once leaves the engine on a turbocharger whose
wastegate the boost controller has opened while the assist overboosted it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cosim import ENGINE_FMUS, Fmu, find_fmu
from ..frac import CLUTCH_CLOSED_S, GEAR_COMMAND_S, run_frac
from ..units import M3_PER_GALLON, PA_PER_BAR, RADS_PER_RPM, W_PER_KW, rads_to_rpm
from .base import Case, Option
from .frac import FracShift, frac_summary

#: The turbo assist stays on this long after the lock-up clutch closes, s: the engine
#: takes the new gear's full load only then, and its turbocharger needs a few seconds to carry it alone.
HOLD_S = 3.0
SUPPORT_END_S = CLUTCH_CLOSED_S + HOLD_S
ATMOSPHERE_PA = 101325.0
L_PER_M3 = 1000.0
RADS_PER_KRPM = 1e3 * RADS_PER_RPM
#: The commands before and after a support is on: FMI's defaults, the FMUs without the support.
OFF = 0.0


@dataclass(frozen=True)
class Support:
    """One support: its commands while on (FMI input -> value), when it is on, and the parameters sizing it."""

    kind: str
    size: float | None = None
    unit: str | None = None
    on_s: float = GEAR_COMMAND_S
    #: full command until off_s, then down to nothing in a straight line over fade_s
    off_s: float = GEAR_COMMAND_S
    fade_s: float = 0.0
    engine_command: dict = field(default_factory=dict)
    driveline_command: dict = field(default_factory=dict)
    engine_parameters: dict = field(default_factory=dict)

    def level(self, t: float) -> float:
        """The fraction of the full command at `t`, sampled at the communication points as the schedule is."""
        if t < self.on_s - 1e-9:
            return OFF
        if t < self.off_s - 1e-9:
            return 1.0
        return max(OFF, 1.0 - (t - self.off_s) / self.fade_s) if self.fade_s > 0 else OFF

    def __call__(self, t: float) -> tuple[dict, dict]:
        """(engine inputs, driveline inputs) at `t`."""
        level = self.level(t)
        return ({k: v * level for k, v in self.engine_command.items()},
                {k: v * level for k, v in self.driveline_command.items()})

    def check(self, eng_fmu, drv_fmu):
        """ValueError naming the variable an FMU lacks (one built before the support was added)."""
        for fmu, names in ((eng_fmu, [*self.engine_command, *self.engine_parameters]),
                           (drv_fmu, list(self.driveline_command))):
            missing = [n for n in names if not fmu.has(n)]
            if not missing:
                continue
            diesel_air = self.kind == "air-assist" and fmu.model_identifier == "DieselEngine"
            hint = "only GasEngine has an air boost: use --engine gas" if diesel_air else "rebuild it (`make fmus`)"
            raise ValueError(f"--support {self.kind} needs {', '.join(missing)}, which {fmu.path} lacks: {hint}")


def support_of(opts: dict) -> Support:
    """The support the options describe."""
    kind, fade = opts["support"], opts["fade_s"]
    if kind == "turbo-assist":
        if opts["lead_s"] > GEAR_COMMAND_S:
            raise ValueError(f"--lead-s must be at most {GEAR_COMMAND_S:g} (the gear command's time), "
                             f"got {opts['lead_s']:g}")
        power = opts["assist_kw"] * W_PER_KW
        return Support(kind, opts["assist_kw"], "kW", GEAR_COMMAND_S - opts["lead_s"], SUPPORT_END_S, fade,
                       engine_command={"turbo_assist_power": power},
                       engine_parameters={"turbo_assist_rating": power})
    if kind == "air-assist":
        return Support(kind, opts["tank_l"], "L", GEAR_COMMAND_S, opts["stop_s"],
                       engine_command={"air_assist_command": 1.0},
                       engine_parameters={"air_tank_volume": opts["tank_l"] / L_PER_M3,
                                          "air_tank_initial_pressure": opts["tank_bar"] * PA_PER_BAR + ATMOSPHERE_PA})
    if kind == "relief":
        return Support(kind, opts["relief_s"], "s", GEAR_COMMAND_S, GEAR_COMMAND_S + opts["relief_s"], fade,
                       driveline_command={"relief_command": 1.0})
    return Support(kind)


def last(trace, name: str, scale: float = 1.0) -> float | None:
    """A cumulative output's value at the end over `scale`; None if the FMU has no such output."""
    return float(trace[name][-1]) / scale if name in trace else None


def support_summary(trace, support: Support, shift: dict, dt: float) -> dict:
    """The support's own fields (docs/summary.md): its size and timing, what it used, whether the
    upshift completed, when the engine stalled, and how fast engine and turbocharger ran after the gear
    command (a support can carry the engine through and still overspeed either)."""
    stalled = trace["stalled"] > 0.5
    relief = trace["relief_flow_rate"] if "relief_flow_rate" in trace else None
    after = trace.time >= GEAR_COMMAND_S
    return {
        "max_engine_speed_after_shift_rpm": float(rads_to_rpm(np.max(trace["engine_speed"][after]))),
        "max_turbo_speed_krpm": float(rads_to_rpm(np.max(trace["turbo_speed"][after]))) / 1e3,
        "turbo_speed_limit_krpm": last(trace, "turbo_assist_speed_limit", RADS_PER_KRPM),
        "support": support.kind, "support_size": support.size, "support_size_unit": support.unit,
        "support_on_s": support.on_s if support.size is not None else None,
        "support_off_s": support.off_s + support.fade_s if support.size is not None else None,
        "completed": bool(shift["pump_speed_held"]),
        "stalled_at_s": float(trace.time[np.argmax(stalled)]) if stalled.any() else None,
        "assist_energy_kj": last(trace, "turbo_assist_energy", 1e3),
        "air_used_kg": last(trace, "air_assist_mass_used"),
        "relief_volume_gal": None if relief is None else float(np.sum(relief) * dt) / M3_PER_GALLON,
    }


class FracSupport(FracShift):
    name = "frac-support"
    help = "frac-shift's upshift with a transient support: turbo assist, air boost or discharge relief"
    description = (
        "frac-shift's upshift (default: the 2500 hp gas engine at 12000 psi, which stalls without support) "
        "with one transient support switched by the shift command at 31.0 s: turbo-assist (an electric machine "
        "on the turbocharger, --assist-kw, from --lead-s before the gear command until "
        f"{HOLD_S:g} s after the clutch closes at {CLUTCH_CLOSED_S:g} s), air-assist (a compressed-air tank into the "
        "intake manifold, --tank-l at --tank-bar gauge, from the gear command until the tank is empty) or relief "
        "(the pump's discharge bypass, for --relief-s from the gear command); turbo assist and relief then off at "
        "once, or faded out over --fade-s. Reports frac-shift's outcome, whether the upshift completed (no stall, "
        "pump speed held), the engine's and turbocharger's top speeds, and the energy, air or fluid the support used."
    )
    options = (
        Option("support", str, "none", "transient support", ("none", "turbo-assist", "air-assist", "relief")),
        Option("assist-kw", float, 100.0, "turbo assist: electrical power commanded, also its rating [kW]",
               at_least=0.0),
        Option("lead-s", float, 1.0, f"turbo assist: how long before the gear command ({GEAR_COMMAND_S:g} s) it "
               "starts [s]", at_least=0.0),
        Option("tank-l", float, 1000.0, "air assist: tank volume [L]", above=0.0),
        Option("tank-bar", float, 30.0, "air assist: tank pressure at the start, gauge [bar]", above=0.0),
        Option("relief-s", float, 1.0, "relief: how long it is open from the gear command [s]", at_least=0.0),
        Option("fade-s", float, 0.0, "turbo assist, relief: then the command falls to nothing in a straight line "
               "over this long [s] (0: off at once)", at_least=0.0),
        Option("engine", str, "gas", "engine FMU", ("diesel", "gas")),
        *(dataclasses.replace(o, default=12000.0) if o.name == "pressure-psi" else o
          for o in FracShift.options if o.name != "engine"),
    )

    def support(self, opts) -> Support:
        """The support of normalized `opts`, checked against the FMUs it will run on."""
        support = support_of(opts)
        support.check(Fmu.open(find_fmu(ENGINE_FMUS[opts["engine"]], opts["fmu"])),
                      Fmu.open(find_fmu("FracDriveline", opts["fmu"])))
        return support

    def cases(self, opts):
        support = self.support(opts)
        trace, info, eng_fmu, drv_fmu = run_frac(
            opts["engine"], opts["pressure_psi"], opts["dt_s"], opts["fmu"], opts["from_gear"],
            start_rpm=opts["start_rpm"], ramp_rate_rpm_s=opts["ramp_rate_rpm_s"], stop_s=opts["stop_s"],
            suction_psi=opts["suction_psi"], eng_params={**opts["param"], **support.engine_parameters},
            extra_inputs=support)
        summary = frac_summary(eng_fmu, trace, info, opts["pressure_psi"], opts["dt_s"])
        summary.update(support_summary(trace, support, summary, opts["dt_s"]), driveline_fmu=str(drv_fmu.path))
        name = f"{opts['engine']}-{opts['pressure_psi']:g}psi-{support.kind}"
        summary["case"] = name
        return [Case(name, eng_fmu, trace, summary, GEAR_COMMAND_S, CLUTCH_CLOSED_S, info["engine_parameters"], "frac")]

    def run(self, options=None):
        from ..plots import support_figure  # plots imports the scenarios
        result = super().run(options)
        case = result.cases[0]
        result.figures = lambda out: [support_figure(case, Path(out) / "support.png")]
        return result

    def line(self, cases, summary):
        s = cases[0].summary
        size = "" if s["support_size"] is None else f" {s['support_size']:g} {s['support_size_unit']}"
        used = ", ".join(f"{text} {s[key]:.1f}" for key, text in (
            ("assist_energy_kj", "assist kJ"), ("air_used_kg", "air kg"), ("relief_volume_gal", "relief gal"))
            if s[key])
        out = f"STALLED at {s['stalled_at_s']:.2f} s" if s["stalled"] else \
            ("completed" if s["completed"] else "pump speed NOT held")
        return (f"{self.name} ({s['engine']}, {s['pressure_psi']:g} psi, gear {s['from_gear']} -> {s['to_gear']}, "
                f"{s['support']}{size}): min {s['min_engine_speed_after_shift_rpm']:.0f} rpm after the gear command, "
                f"pump {s['pump_speed_before_rpm']:.1f} -> {s['pump_speed_after_rpm']:.1f} rpm"
                + (f", used {used}" if used else "") + f"; {out}")
