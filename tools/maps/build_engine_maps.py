#!/usr/bin/env python3
"""Build the diesel combustion maps (dissertation Appendix I, Tables 8-6 to 8-9)
and the derived maximum-fueling curve for the QSK50-class DieselEngine.

The dissertation prints only the first and last three speeds and loads of its
speed/load maps.  The interior (900-1800 rpm, 40-70 % load) is not printed; it
is filled here by linear interpolation between the printed edge rows and
columns (bilinear between the printed corners), the least-assuming fill, and
checked against the Cummins QSK50-G4 data sheet's BSFC (0.211 / 0.224 / 0.245 /
0.275 kg/kWh at 100 / 75 / 50 / 25 % load, 1800 rpm) by the Rust tests (brake efficiency at 1800 rpm, 25-100 % load).

Writes into fmu-engine/resources/:
  volumetric_efficiency.json  (Table 8-6)
  thermal_efficiency.json     (Table 8-8, indicated thermal efficiency)
  exhaust_temperature.json    (Table 8-7, K)
  max_torque.json             (Table 8-9 + Table 2-1, monotone cubic, N.m)
  max_fueling.json            (derived: fuel that gives the maximum torque)

Run: python3 tools/maps/build_engine_maps.py  (numpy, scipy)
"""

import json
import os

import numpy as np
from scipy.interpolate import PchipInterpolator

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
OUT = os.path.join(ROOT, "fmu-engine", "resources")
LBFT = 1.3558179483314004  # N.m per lbf.ft
RPM = np.pi / 30.0  # rad/s per rpm

# Must match DieselParams::default() in fmu-engine/src/diesel_engine.rs:
LHV = 42.8e6  # J/kg, modeling notes (diesel 42.8-42.9 MJ/kg)
FRICTION_POWER_RATED_W = 100.0e3  # at 1900 rpm: FMEP 1.25 bar on 50.3 L
FRICTION_POWER_IDLE_W = 20.0e3  # at 600 rpm: FMEP 0.8 bar
RATED_RPM, IDLE_RPM = 1900.0, 600.0


def tables():
    with open(os.path.join(ROOT, "data", "dissertation-tables.json")) as f:
        return json.load(f)


SPEEDS = np.arange(600.0, 2101.0, 100.0)  # rpm, 16 points
LOADS = np.round(np.arange(0.1, 1.0001, 0.1), 6)  # 10 points


def fill(printed_speeds, printed_loads, values):
    """Bilinear fill between the printed edge rows/columns.

    values[i][j]: load printed_loads[i], speed printed_speeds[j]."""
    v = np.array(values, dtype=float)
    ps, pl = np.array(printed_speeds, float), np.array(printed_loads, float)
    # first along speed for each printed load, then along load
    by_load = np.array([np.interp(SPEEDS, ps, row) for row in v])  # 6 x 16
    out = np.array([np.interp(LOADS, pl, by_load[:, j]) for j in range(len(SPEEDS))]).T
    return out  # 10 x 16, rows load, columns speed


def friction_torque(rpm):
    w = rpm * RPM
    t_r = FRICTION_POWER_RATED_W / (RATED_RPM * RPM)
    t_i = FRICTION_POWER_IDLE_W / (IDLE_RPM * RPM)
    return t_i + (t_r - t_i) * (rpm - IDLE_RPM) / (RATED_RPM - IDLE_RPM) + 0.0 * w


def map2(name, unit, desc, source, z):
    return {
        "kind": "speed_load_map",
        "name": name,
        "description": desc,
        "source": source,
        "speed": {"unit": "rpm", "values": SPEEDS.tolist()},
        "load": {"unit": "1", "values": LOADS.tolist()},
        "values": {"unit": unit, "layout": "rows: load, columns: speed",
                   "data": [[round(float(x), 6) for x in row] for row in z]},
    }


def main():
    t = tables()
    fill_note = ("Interior rows and columns not printed: filled by linear interpolation in speed "
                 "between 800 and 1900 rpm and in load between 0.3 and 0.8 "
                 "(tools/maps/build_engine_maps.py); outside the table the lookup clamps.")
    ve = t["table_8_6_volumetric_efficiency"]
    te = t["table_8_7_exhaust_temperature"]
    th = t["table_8_8_thermal_efficiency"]
    # JSON tables are printed as rows = load for 8-6..8-8
    maps = {
        "volumetric_efficiency": map2(
            "volumetric_efficiency", "1", "Volumetric efficiency eta_v(N, L) of the speed-density air flow (eqs. 23, 73).",
            "Dissertation Table 8-6 (QSK50 steady-state data), printed corners as in "
            "data/dissertation-tables.json (0.575 at 600 rpm / 0.3 read as 0.9575). " + fill_note,
            fill(ve["speed_rpm"], ve["load"], ve["eta_v"])),
        "exhaust_temperature": map2(
            "exhaust_temperature", "K", "Exhaust gas temperature leaving the cylinders T_exh(N, L) (eq. 75).",
            "Dissertation Table 8-7 (unit K assumed: the values 388-850 are plausible exhaust-manifold "
            "temperatures in kelvin). " + fill_note,
            fill(te["speed_rpm"], te["load"], te["T"])),
        "thermal_efficiency": map2(
            "thermal_efficiency", "1", "Indicated thermal efficiency eta_th(N, L) (eq. 26); brake torque = indicated - friction (eq. 27).",
            "Dissertation Table 8-8. " + fill_note,
            fill(th["speed_rpm"], th["load"], th["eta_th"])),
    }

    mt = t["table_8_9_max_torque"]
    anchors_rpm = list(mt["speed_rpm"][:3]) + [1500.0, 1800.0, 1900.0] + list(mt["speed_rpm"][3:])
    anchors_lbft = list(mt["torque_lbft"][:3]) + [7081.0, 7000.0, 2500.0 * 745.69987 / (1900 * RPM) / LBFT] + list(mt["torque_lbft"][3:])
    order = np.argsort(anchors_rpm)
    ar = np.array(anchors_rpm)[order]
    at = np.array(anchors_lbft)[order]
    speeds_t = np.arange(600.0, 2101.0, 50.0)
    tq = PchipInterpolator(ar, at)(speeds_t)
    maps["max_torque"] = {
        "kind": "curve",
        "name": "max_torque",
        "description": "Maximum brake torque against engine speed tau_max(N) (eq. 21); defines the load L = tau_B / tau_max (eq. 22).",
        "source": "Dissertation Table 8-9 (600, 700, 800, 1950, 2000, 2100 rpm printed) plus Table 2-1 "
                  "(7081 lb-ft peak at 1500 rpm; 2500 hp at 1900 rpm = 6911 lb-ft) and the about 7000 lb-ft at "
                  "1800 rpm that the percentages of Tables 2-2, 2-3, 2-6 imply; monotone cubic (PCHIP) through "
                  "these anchors, tabulated every 50 rpm, converted at 1.35582 N.m per lbf.ft.",
        "anchors_lbft": {"speed_rpm": ar.tolist(), "torque_lbft": [round(float(x), 1) for x in at]},
        "speed": {"unit": "rpm", "values": speeds_t.tolist()},
        "values": {"unit": "N.m", "data": [round(float(x * LBFT), 3) for x in tq]},
    }

    # max fueling: the fuel that gives the maximum torque at full load (L = 1)
    eta1 = fill(th["speed_rpm"], th["load"], th["eta_th"])[-1, :]
    eta1_t = np.interp(speeds_t, SPEEDS, eta1)
    w = speeds_t * RPM
    mf = (tq * LBFT + friction_torque(speeds_t)) * w / (eta1_t * LHV)
    maps["max_fueling"] = {
        "kind": "curve",
        "name": "max_fueling",
        "description": "Maximum fueling against engine speed m_f,tau_max(omega) (section 2.2.7, Figure 2-6): the governor's speed-dependent upper fuel limit.",
        "source": "Derived by tools/maps/build_engine_maps.py: the fuel that gives the maximum torque of max_torque.json "
                  "at full load, m_f = (tau_max + tau_F) omega / (eta_th(N, 1) LHV), with LHV 42.8 MJ/kg and the "
                  "default linear friction (100 kW at 1900 rpm, 20 kW at 600 rpm) of DieselParams.",
        "speed": {"unit": "rpm", "values": speeds_t.tolist()},
        "values": {"unit": "kg/s", "data": [round(float(x), 7) for x in mf]},
    }
    os.makedirs(OUT, exist_ok=True)
    for name, m in maps.items():
        with open(os.path.join(OUT, name + ".json"), "w") as f:
            json.dump(m, f, indent=1)
    i1800 = list(speeds_t).index(1800.0)
    print("max torque at 1800 rpm: %.0f lb-ft, max fuel %.4f kg/s" % (tq[i1800], mf[i1800]))
    print("max torque curve (lb-ft):", dict(zip(speeds_t[::2].astype(int).tolist(), np.round(tq[::2]).tolist())))


if __name__ == "__main__":
    main()
