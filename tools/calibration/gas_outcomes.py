"""Can one GasEngine calibration give the dissertation's four gas outcomes at once?

Samples the controller gains, the throttle pressure reserve, the rotor inertia
and the wastegate bore (the parameters that were calibrated or estimated) at
random over wide ranges, runs each set on the four cases of SPEC section 5 items 4 and 5 and of
section 4.3's text, and counts the sets that meet each outcome and all of them:

- ramp A (`gas-ramp`, 15 -> 40 %): recovers, minimum within 40 rpm of 1711 rpm;
- ramp B (`gas-ramp --from-pct 40 --to-pct 65`): stalls;
- the 12000 psi upshift (`frac-shift --engine gas --pressure-psi 12000`): stalls;
- the 3000 psi upshift: at most 5 % below the commanded speed after the gear
  change and back within 1 % no more than 3 s after the diesel.

Usage (from the repository, after `make fmus setup`):

    .venv/bin/python tools/calibration/gas_outcomes.py --samples 180 --out out/gas-outcomes

It writes `outcomes.csv` (one row per parameter set and case) and prints the
counts. A calibration study, not a test: `make test` does not run it.
"""

from __future__ import annotations

import argparse
import csv
import math
import random
from pathlib import Path

from spool.sweep import run_points

#: Parameter -> (low, high) of its log-uniform sampling range (the default lies inside each).
RANGES = {
    "throttle_pressure_reserve": (0.03, 0.2),
    "boost_kp": (0.3, 16.0),
    "boost_ki": (0.3, 16.0),
    "rotor_inertia_factor": (0.6, 3.2),
    "governor_kp": (0.05, 0.6),
    "governor_kd": (0.02, 0.12),
    "wastegate_diameter_factor": (0.7, 1.3),
}
#: The four cases: name -> (scenario, options).
CASES = {
    "ramp_a": ("gas-ramp", {}),
    "ramp_b": ("gas-ramp", {"from-pct": 40.0, "to-pct": 65.0}),
    "frac_3000": ("frac-shift", {"engine": "gas", "pressure-psi": 3000.0}),
    "frac_12000": ("frac-shift", {"engine": "gas", "pressure-psi": 12000.0, "stop-s": 45.0}),
}
RAMP_A_RPM, RAMP_A_TOLERANCE_RPM = 1711.0, 40.0
DIP_LIMIT_PCT, BEHIND_DIESEL_S = 5.0, 3.0


def sample(rng: random.Random) -> dict[str, float]:
    return {k: round(math.exp(rng.uniform(math.log(lo), math.log(hi))), 4) for k, (lo, hi) in RANGES.items()}


def met(case: str, row: dict, diesel_recovery_s: float) -> bool:
    """Whether a case's summary row shows the dissertation's outcome."""
    if row.get("error"):
        return False
    stalled = bool(row["stalled"])
    if case == "ramp_a":
        return not stalled and abs(row["min_speed_rpm"] - RAMP_A_RPM) <= RAMP_A_TOLERANCE_RPM
    if case in ("ramp_b", "frac_12000"):
        return stalled
    rec = row["recovery_time_s"]
    return (not stalled and rec is not None and row["max_speed_deviation_pct"] <= DIP_LIMIT_PCT
            and rec <= diesel_recovery_s + BEHIND_DIESEL_S)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=60, help="parameter sets to try (default 60)")
    ap.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    ap.add_argument("--fmu", default="dist", help="folder holding the FMUs (default dist)")
    ap.add_argument("--out", type=Path, default=Path("out/gas-outcomes"), help="output folder")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    sets = [sample(rng) for _ in range(args.samples)]
    diesel = run_points("frac-shift", [{"engine": "diesel", "pressure-psi": 3000.0}], {"fmu": args.fmu})[0]
    diesel_recovery_s = diesel["recovery_time_s"]
    rows = {}
    for case, (scenario, options) in CASES.items():
        points = [{"param": [f"{k}={v}" for k, v in s.items()]} for s in sets]
        rows[case] = run_points(scenario, points, {**options, "fmu": args.fmu},
                                progress=lambda done, total, _r, c=case: print(f"\r{c}: {done}/{total}", end=""))
        print()
    args.out.mkdir(parents=True, exist_ok=True)
    outcome = [{case: met(case, rows[case][i], diesel_recovery_s) for case in CASES} for i in range(len(sets))]
    with open(args.out / "outcomes.csv", "w", newline="") as f:
        fields = list(RANGES) + ["case", "met", "stalled", "min_speed_rpm", "max_speed_deviation_pct",
                                 "recovery_time_s", "error"]
        w = csv.DictWriter(f, fields, extrasaction="ignore")
        w.writeheader()
        for i, s in enumerate(sets):
            for case in CASES:
                w.writerow({**s, **rows[case][i], "case": case, "met": outcome[i][case]})
    print(f"diesel at 3000 psi: back within 1 % {diesel_recovery_s:.2f} s after the gear command")
    for case in CASES:
        print(f"{case}: met by {sum(o[case] for o in outcome)} of {len(sets)}")
    b_and_3k = sum(o["ramp_b"] and o["frac_3000"] for o in outcome)
    print(f"ramp B stalls and the 3000 psi bounds hold: {b_and_3k}; all four: {sum(all(o.values()) for o in outcome)}")
    stalls_b = [i for i, o in enumerate(outcome) if o["ramp_b"] and not rows["frac_3000"][i]["stalled"]]
    if stalls_b:
        best = min(stalls_b, key=lambda i: rows["frac_3000"][i]["max_speed_deviation_pct"])
        r = rows["frac_3000"][best]
        rec = "never" if r["recovery_time_s"] is None else f"{r['recovery_time_s']:.1f} s"
        print(f"where ramp B stalls, the smallest 3000 psi dip: {r['max_speed_deviation_pct']:.1f} % "
              f"(back within 1 % after {rec}) at {sets[best]}")
    print(f"-> {args.out / 'outcomes.csv'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
