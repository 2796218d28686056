"""`make bench`: the speed and memory targets of SPEC section 7, measured
through fmpy on the packaged FMUs, one core, and printed as a table.

* real-time factor: a 60 s load ramp integrated in 1 s communication steps
  (at that step the host's overhead is negligible, so this is the model's own
  cost), at the FMU's own tolerance and, beside it, at a host's looser
  ``LOOSE_TOLERANCE``; targets (at the FMU's own): DieselEngine and GasEngine
  20 000 x, SimplifiedDiesel 10 000 x, FracDriveline 1000 x in every gear 1-8
  at 3000 psi and at 12000 psi discharge (its own table, converter locked);
* cost of one 1 ms doStep plus reading every output, next to the same loop on
  ``dist/bench/Trivial.fmu`` (a do-nothing FMU of the kit) measured in the
  same run: the host's own per-step overhead. Target: the engines' own cost
  (their loop minus the trivial loop) below half the host's overhead, the
  driveline's below the host's overhead in every gear of its table; a stalled engine (the stall latched
  by a load far above its maximum torque) costs no more per step than a
  running one (10 % and 0.2 us of timing noise allowed);
* memory: resident set size before and after 10^6 steps of 1 ms;
* the frac spread's scaling (both cores): wall time per simulated second at 1-16
  units in one process and on HELICS in one and two processes (`spread_table`).

Heap allocations inside doStep are counted in Rust, by
``cargo bench -p fmu-engine --bench step_alloc`` (the Makefile runs both).
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from .units import NM_PER_LBFT as LBFFT
from .units import PA_PER_PSI

#: What each FMU is benchmarked on: input name -> (value at t=0, value at t=60 s).
RAMPS = {
    "SimplifiedDiesel": {"load_torque": (700 * LBFFT, 5200 * LBFFT)},
    "DieselEngine": {"load_torque": (700 * LBFFT, 5200 * LBFFT)},
    "GasEngine": {"load_torque": (700 * LBFFT, 3000 * LBFFT)},
    # Engine speed 1700 -> 1900 rpm into the pump at its default gear and pressures.
    "FracDriveline": {"engine_speed": (1700 * 0.10471975511965977, 1900 * 0.10471975511965977)},
}
TARGET_RTF = {"FracDriveline": 1000.0, "SimplifiedDiesel": 10_000.0}
#: A host's looser tolerance (fmi2SetupExperiment), reported beside the FMU's own: what it buys.
LOOSE_TOLERANCE = 1e-4
DEFAULT_TARGET_RTF = 20_000.0
#: Own cost per 1 ms step as a fraction of the host's overhead (SPEC section 7).
TARGET_OWN_FRACTION = {"FracDriveline": 1.0}
DEFAULT_OWN_FRACTION = 0.5
#: A load that stalls an engine: far above its maximum torque.
STALL_LOAD_NM = 50_000.0
#: The driveline's table: its ramp in every gear at each discharge pressure (SPEC section 7).
DRIVELINE_GEARS = range(1, 9)
DRIVELINE_PSI = (3000.0, 12000.0)


class Bench:
    """One instance of one packaged FMU, driven through fmpy's FMU2Slave."""

    def __init__(self, path: Path, start: dict[str, float] | None = None):
        """`start`: values set before initialization (variable name -> value)."""
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables
                        if v.causality == "output" and v.type == "Real"]
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.name = self.md.coSimulation.modelIdentifier
        self.ramp = RAMPS.get(self.name, {})
        self.start_values = start or {}

    def start(self, tolerance: float | None = None):
        """An initialized instance; `tolerance`: the relative tolerance fmi2SetupExperiment gives."""
        f = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.name, instanceName="bench")
        f.instantiate()
        f.setupExperiment(tolerance=tolerance, startTime=0.0)
        for name, (a, _) in self.ramp.items():
            f.setReal([self.vr[name]], [a])
        for name, value in self.start_values.items():
            match self.types[name]:
                case "Integer":
                    f.setInteger([self.vr[name]], [round(value)])
                case "Boolean":
                    f.setBoolean([self.vr[name]], [bool(value)])
                case _:
                    f.setReal([self.vr[name]], [value])
        f.enterInitializationMode()
        f.exitInitializationMode()
        return f

    def inputs(self, t: float):
        vrs, vals = [], []
        for name, (a, b) in self.ramp.items():
            vrs.append(self.vr[name])
            vals.append(a + (b - a) * min(t / 60.0, 1.0))
        return vrs, vals

    def realtime_factor(self, tolerance: float | None = None) -> float:
        """60 s ramp in 1 s steps; the best of three runs."""
        best = float("inf")
        for _ in range(3):
            f = self.start(tolerance)
            t0 = time.perf_counter()
            for k in range(60):
                vrs, vals = self.inputs(float(k))
                if vrs:
                    f.setReal(vrs, vals)
                f.doStep(float(k), 1.0)
            best = min(best, time.perf_counter() - t0)
            f.terminate()
            f.freeInstance()
        return 60.0 / best

    def stall(self, f) -> float:
        """Drive a started engine into a stall; the time it latched, s."""
        t = 0.0
        f.setReal([self.vr["load_torque"]], [STALL_LOAD_NM])
        stalled = self.vr["stalled"]
        while not f.getBoolean([stalled])[0]:
            f.doStep(t, 0.1)
            t += 0.1
            if t > 60.0:
                raise RuntimeError(f"{self.name} did not stall under {STALL_LOAD_NM} N.m")
        return t

    def step_cost_us(self, n_inputs: int, n_outputs: int, steps: int = 20000, stalled: bool = False) -> float:
        """Wall time of one 1 ms step: set `n_inputs` inputs, doStep, read
        `n_outputs` outputs (the Trivial FMU repeats its one input and output
        so that the host does the same work as for the FMU it is compared with).
        With `stalled`, measured after the engine has stalled, its load held."""
        f = self.start()
        t0_sim = t = self.stall(f) if stalled else 0.0
        h = 1e-3
        outputs = (self.outputs * n_outputs)[:n_outputs]
        t0 = time.perf_counter()
        for k in range(steps):
            vrs, vals = self.inputs(t)
            if self.name == "Trivial":
                vrs, vals = [self.vr["u"]] * n_inputs, [t] * n_inputs
            if stalled:
                vals = [STALL_LOAD_NM] * len(vrs)
            if vrs:
                f.setReal(vrs, vals)
            f.doStep(t, h)
            f.getReal(outputs)
            t = t0_sim + (k + 1) * h
        dt = time.perf_counter() - t0
        f.terminate()
        f.freeInstance()
        return dt / steps * 1e6

    def memory_growth_kib(self, steps: int = 1_000_000) -> tuple[float, float]:
        """Resident set size (KiB) after 10^4 and after 10^6 steps of 1 ms."""
        f = self.start()
        t, h = 0.0, 1e-3
        rss = []
        for k in range(steps):
            f.doStep(t, h)
            t = (k + 1) * h
            if k + 1 in (10_000, steps):
                rss.append(current_rss_kib())
        f.terminate()
        f.freeInstance()
        return rss[0], rss[1]


def driveline_table(path: Path, trivial: Bench) -> bool:
    """FracDriveline's real-time factor and own 1 ms step cost in every gear at each pressure,
    printed as a table; whether every cell meets its targets. Each cell's host overhead is
    measured next to it (the machine may be shared)."""
    target = TARGET_RTF["FracDriveline"]
    cells = {}
    for psi in DRIVELINE_PSI:
        for gear in DRIVELINE_GEARS:
            b = Bench(path, {"gear_command": gear, "discharge_pressure": psi * PA_PER_PSI})
            shape = (len(b.ramp), len(b.outputs))
            host_us = trivial.step_cost_us(*shape)
            own_us = max(b.step_cost_us(*shape) - host_us, 0.0)
            cells[psi, gear] = (b.realtime_factor(), own_us, host_us)
    print(f"FracDriveline, engine 1700 -> 1900 rpm over 60 s, converter locked, per gear: "
          f"real-time factor (target {target:.0f} x) and own cost of a 1 ms step (target: "
          f"below the host's, measured beside it)")
    print(f"{'gear':<18}" + "".join(f"{g:>9}" for g in DRIVELINE_GEARS))
    ok = True
    for psi in DRIVELINE_PSI:
        row = [cells[psi, g] for g in DRIVELINE_GEARS]
        print(f"{f'{psi:.0f} psi RTF':<18}" + "".join(f"{rtf:>8.0f}x" for rtf, _, _ in row))
        print(f"{f'{psi:.0f} psi own':<18}" + "".join(f"{own:>7.2f}us" for _, own, _ in row))
        print(f"{f'{psi:.0f} psi host':<18}" + "".join(f"{host:>7.2f}us" for _, _, host in row))
        missed = [g for g, (rtf, own, host) in zip(DRIVELINE_GEARS, row) if rtf < target or own >= host]
        ok &= not missed
        print(f"{'':<18}{'ok' if not missed else 'MISSED in gear ' + ', '.join(map(str, missed))}")
    return ok


def current_rss_kib() -> float:
    with open("/proc/self/statm") as s:
        pages = int(s.read().split()[1])
    return pages * resource.getpagesize() / 1024


#: Gensets per island in the fleet's scaling table, and the simulated time of each run [s].
FLEET_UNITS = (1, 2, 4, 8)
FLEET_SIM_S = 10.0


def fleet_table(dist: Path):
    """Wall time of `spool run microgrid --gensets diesel,...` per simulated second and per unit, at
    1, 2, 4 and 8 diesel units (a 200 -> 400 kW step per unit): the cost should grow linearly with
    the units (reported, no target)."""
    from .scenarios import run_scenario

    def run(n):
        opts = {"gensets": ",".join(["diesel"] * n), "from-kw": 200.0 * n, "to-kw": 400.0 * n,
                "step-at-s": 1.0, "after-s": FLEET_SIM_S - 1.0, "fmu": str(dist)}
        t0 = time.perf_counter()
        run_scenario("microgrid", opts)
        return time.perf_counter() - t0

    run(1)  # ANDES's first import and code generation
    print(f"fleet on one ANDES island, {FLEET_SIM_S:g} s simulated, 10 ms steps (wall time, set-up included):")
    print(f"{'units':>6}{'wall s':>9}{'per sim s':>11}{'per sim s and unit':>20}")
    for n in FLEET_UNITS:
        wall = run(n)
        print(f"{n:>6}{wall:>9.2f}{wall / FLEET_SIM_S:>10.3f}s{wall / FLEET_SIM_S / n:>19.3f}s")


#: Units in the spread's scaling table, and the two simulated times whose difference is measured [s]
#: (start-up, the federate processes and the coupled start, cancels out).
SPREAD_UNITS = (1, 4, 8, 16)
SPREAD_SIM_S = (1.0, 9.0)
#: Rounds of runs at each unit count, each round every way and time once (so that a slow spell of
#: the machine falls on all three ways alike); the fastest run of each is taken.
SPREAD_REPEATS = 3
#: In-process cost per unit and simulated second at the most units, against at 4: "no worse than linear".
SPREAD_LINEAR_SLACK = 1.25


def spread_table(dist: Path, cores: set[int]) -> bool:
    """Wall time of `spool run frac-spread` (diesel units at 12000 psi, a steady stage) per simulated
    second at 1, 4, 8 and 16 units: in one process, and on HELICS with every federate in one process
    and in two; and HELICS's overhead per communication step and federate (the one-process HELICS
    run against the in-process one). Each figure is the difference of a 9 s and a 1 s run over 8 s,
    so start-up is not in it, each run the fastest of SPREAD_REPEATS rounds. Targets: the in-process
    cost per unit at 16 units within 1.25 x that at 4 (linear), and two processes faster than one
    from 8 units on. Printed with it, from the one-unit row: what a step's synchronization costs
    two processes against one unit's work, hence from how many units they can win. Runs on
    `cores` (the table needs both of a two-core machine)."""
    from .scenarios import run_scenario

    def run(n, stop, **helics):
        opts = {"units": n, "engine": "diesel", "pressure-psi": 12000.0, "step-s": 0.0, "stop-s": stop,
                "fmu": str(dist), **helics}
        return run_scenario("frac-spread", opts).summary

    def per_sim_s(n):
        """(in one process, HELICS in one process, in two) per simulated second; a summary."""
        first = run(n, SPREAD_SIM_S[0])
        federates = first["federates"]
        ways = [{}, {"helics": True, "federates-per-process": federates},
                {"helics": True, "federates-per-process": -(-federates // 2)}]
        best = {}
        for _ in range(SPREAD_REPEATS):
            for w, helics in enumerate(ways):
                for stop in SPREAD_SIM_S:
                    wall = run(n, stop, **helics)["wall_s"]
                    best[w, stop] = min(best.get((w, stop), math.inf), wall)
        span = SPREAD_SIM_S[1] - SPREAD_SIM_S[0]
        return [(best[w, SPREAD_SIM_S[1]] - best[w, SPREAD_SIM_S[0]]) / span for w in range(len(ways))], first

    mask = os.sched_getaffinity(0)
    os.sched_setaffinity(0, cores)
    try:
        run(1, SPREAD_SIM_S[0])  # the FMUs' first extraction
        rows = []
        for n in SPREAD_UNITS:
            (local, one, two), s = per_sim_s(n)
            overhead_us = (one - local) * s["dt_s"] / s["federates"] * 1e6
            rows.append((n, local, one, two, overhead_us))
            dt_s = s["dt_s"]
    finally:
        os.sched_setaffinity(0, mask)
    per_unit = {n: local / n for n, local, *_ in rows}
    # Where two processes can start to beat one: they halve the units' work and pay for a
    # synchronization through the broker each step, which the one-unit spread (next to no work) shows.
    n1, _, one1, two1, _ = rows[0]
    sync_us = (two1 - one1) * dt_s * 1e6
    unit_us = rows[-1][2] / rows[-1][0] * dt_s * 1e6
    linear = per_unit[SPREAD_UNITS[-1]] <= SPREAD_LINEAR_SLACK * per_unit[4]
    parallel = all(two < one for n, _, one, two, _ in rows if n >= 8)
    print(f"frac-spread, diesel units at 12000 psi, 5 ms steps, {len(cores)} cores: wall s per simulated s "
          f"(a {SPREAD_SIM_S[1]:g} s run less a {SPREAD_SIM_S[0]:g} s run, each the fastest of {SPREAD_REPEATS}); "
          "HELICS (its default core) overhead per step and federate:")
    print(f"{'units':>6}{'in-process':>12}{'per unit':>10}{'HELICS 1 proc':>15}{'HELICS 2 proc':>15}{'overhead':>11}")
    for n, local, one, two, overhead in rows:
        print(f"{n:>6}{local:>11.3f}s{per_unit[n]:>9.3f}s{one:>14.3f}s{two:>14.3f}s{overhead:>9.0f}us")
    print(f"linear in units in-process (per unit at {SPREAD_UNITS[-1]} <= {SPREAD_LINEAR_SLACK:g} x at 4): "
          f"{'ok' if linear else 'MISSED'}; 2 processes beat 1 from 8 units: {'ok' if parallel else 'MISSED'}")
    print(f"two processes pay about {sync_us:.0f} us a step more than one to synchronize (HELICS 2 proc less "
          f"1 proc at {n1} unit) and take half of {unit_us:.0f} us a step per unit off it (1 proc at "
          f"{rows[-1][0]} units): they can beat one from about {2 * sync_us / unit_us:.0f} units at best, before "
          "two busy cores slow each other")
    return linear and parallel


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dist", default=os.environ.get("SPOOL_DIST", "dist"))
    p.add_argument("--memory-steps", type=int, default=1_000_000)
    p.add_argument("--only", nargs="+", metavar="MODEL",
                   help="benchmark only these models (modelIdentifier), e.g. FracDriveline; frac-spread: the "
                        "spread's scaling table")
    a = p.parse_args(argv)
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(cores)})  # one core
    dist = Path(a.dist)
    trivial = Bench(dist / "bench" / "Trivial.fmu")
    rows, stalls, ok = [], [], True
    paths = [p for p in sorted(dist.glob("*.fmu")) if not a.only or p.stem in a.only]
    for path in paths:
        b = Bench(path)
        rtf = b.realtime_factor()
        loose_rtf = b.realtime_factor(LOOSE_TOLERANCE)
        shape = (len(b.ramp), len(b.outputs))
        step_us = b.step_cost_us(*shape)
        host_us = trivial.step_cost_us(*shape)
        own_us = max(step_us - host_us, 0.0)
        rss0, rss1 = b.memory_growth_kib(a.memory_steps)
        target = TARGET_RTF.get(b.name, DEFAULT_TARGET_RTF)
        own_max = TARGET_OWN_FRACTION.get(b.name, DEFAULT_OWN_FRACTION) * host_us
        row_ok = rtf >= target and own_us < own_max and rss1 - rss0 < 1024
        ok &= row_ok
        rows.append((b.name, rtf, loose_rtf, target, step_us, host_us, own_us, rss1 - rss0, row_ok))
        if "stalled" in b.vr and "load_torque" in b.vr:
            stalled_us = b.step_cost_us(*shape, stalled=True)
            stalled_own = max(stalled_us - host_us, 0.0)
            stall_ok = stalled_own <= 1.1 * own_us + 0.2
            ok &= stall_ok
            stalls.append((b.name, stalled_own, own_us, stall_ok))
    print("fmpy on one core; 'host' is the same calls on the do-nothing Trivial FMU; "
          "'own' = 1 ms step - host; RSS growth from 10^4 to "
          f"{a.memory_steps} steps; the RTF at the FMU's own tolerance (the target's) and at "
          f"fmi2SetupExperiment tolerance {LOOSE_TOLERANCE:g}")
    print(f"{'FMU':<18}{'RTF 60 s/1 s':>14}{f'at {LOOSE_TOLERANCE:g}':>10}{'target':>8}{'1 ms step':>12}"
          f"{'host':>10}{'own':>10}{'RSS growth':>12}  verdict")
    for name, rtf, loose_rtf, target, step_us, host_us, own_us, growth, row_ok in rows:
        print(f"{name:<18}{rtf:>13.0f}x{loose_rtf:>9.0f}x{target:>7.0f}x{step_us:>10.2f}us{host_us:>8.2f}us"
              f"{own_us:>8.2f}us{growth:>9.0f} KiB  {'ok' if row_ok else 'MISSED'}")
    print("own cost of a 1 ms step once the engine has stalled, against running:")
    for name, stalled_own, own_us, stall_ok in stalls:
        print(f"{name:<18}stalled {stalled_own:.2f}us, running {own_us:.2f}us  {'ok' if stall_ok else 'MISSED'}")
    driveline = dist / "FracDriveline.fmu"
    if driveline in paths:
        ok &= driveline_table(driveline, trivial)
    if not a.only:
        fleet_table(dist)
    if not a.only or "frac-spread" in a.only:
        ok &= spread_table(dist, cores)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
