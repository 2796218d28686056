#!/usr/bin/env python3
"""Gas engine (QSK60G-class) maps for fmu-engine/resources/gas_*.json.
Pure python (no numpy). Every number is documented in the map's source field."""
import json, math, os
OUT = "/work/main/fmu-engine/resources"
RPM = math.pi / 30
SPEEDS = [600.0, 900.0, 1200.0, 1500.0, 1800.0, 1900.0, 2100.0]
LOADS = [0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.75, 0.9, 1.0]

# --- data (modeling notes, QSK60G data sheets) ---
RATED_KW = 1456.0            # QSK60 gas rating with the intake-air figure
FUEL_KW = 4021.0             # fuel energy (LHV) at that rating
BRAKE_EFF_1349 = {1.0: 0.380, 0.9: 0.376, 0.75: 0.368, 0.5: 0.348}  # 1349 kWm rating
FRICTION_KW_1800 = 100.0     # GasParams default friction at 1800 rpm

def brake_eff(L):
    # 36.2 % at full load (1456 kWm / 4021 kW); part-load shape of the 1349 kWm curve
    return RATED_KW / FUEL_KW * BRAKE_EFF_1349[L] / BRAKE_EFF_1349[1.0]

# indicated efficiency at 1800 rpm: data points from brake efficiency + friction
eta_i_1800 = {}
for L in [0.5, 0.75, 0.9, 1.0]:
    pb = L * RATED_KW
    eta_i_1800[L] = brake_eff(L) * (pb + FRICTION_KW_1800) / pb
# below 50 %: estimate (pumping losses of a throttled engine grow as the manifold pressure falls)
eta_i_1800.update({0.05: 0.300, 0.1: 0.325, 0.2: 0.348, 0.3: 0.362, 0.4: 0.371})
SPEED_FACTOR = {600.0: 0.95, 900.0: 0.97, 1200.0: 0.99, 1500.0: 1.0, 1800.0: 1.0, 1900.0: 1.0, 2100.0: 0.98}

def speed_load(name, unit, desc, source, f):
    return {"kind": "speed_load_map", "name": name, "description": desc, "source": source,
            "speed": {"unit": "rpm", "values": SPEEDS},
            "load": {"unit": "1", "values": LOADS},
            "values": {"unit": unit, "layout": "rows: load, columns: speed",
                       "data": [[round(f(n, L), 5) for n in SPEEDS] for L in LOADS]}}

maps = {}
maps["gas_thermal_efficiency"] = speed_load(
    "gas_thermal_efficiency", "1",
    "Indicated thermal efficiency eta_th(N, L) of the lean-burn gas engine (eq. 26); brake torque = indicated - friction (eq. 27).",
    "At 1800 rpm, 50/75/90/100 %% load: from the QSK60G data sheets (modeling notes): brake efficiency 36.2 %% at the "
    "1456 kWm rating (1456 kW / 4021 kW fuel energy LHV), with the part-load shape of the 1349 kWm rating's mechanical "
    "efficiency (38.0 / 37.6 / 36.8 / 34.8 %% at 100 / 90 / 75 / 50 %%) scaled to it, turned into indicated efficiency with "
    "the GasParams default friction (100 kW at 1800 rpm): eta_i = eta_b (P_b + P_f) / P_b, giving %s. Below 50 %% load: "
    "estimate 0.371 / 0.362 / 0.348 / 0.325 / 0.300 at 40 / 30 / 20 / 10 / 5 %% (throttling losses grow as the manifold "
    "pressure falls). Other speeds: the 1800 rpm column times an estimated speed factor 0.95 / 0.97 / 0.99 / 1 / 1 / 1 / 0.98 "
    "at 600 / 900 / 1200 / 1500 / 1800 / 1900 / 2100 rpm (a constant-speed genset engine: no data off 1800 rpm)."
    " Tabulated from these formulas (the build script is quoted in the GasEngine issue note)." % ", ".join("%.4f at %g" % (eta_i_1800[L], L) for L in [0.5, 0.75, 0.9, 1.0]),
    lambda n, L: eta_i_1800[L] * SPEED_FACTOR[n])

EV = {0.05: 0.80, 0.1: 0.82, 0.2: 0.85, 0.3: 0.87, 0.4: 0.88, 0.5: 0.89, 0.75: 0.90, 0.9: 0.90, 1.0: 0.90}
EV_SPEED = {600.0: 1.03, 900.0: 1.03, 1200.0: 1.02, 1500.0: 1.01, 1800.0: 1.0, 1900.0: 0.99, 2100.0: 0.97}
maps["gas_volumetric_efficiency"] = speed_load(
    "gas_volumetric_efficiency", "1",
    "Volumetric efficiency eta_v(N, L) of the speed-density air flow (eqs. 23, 73), referred to the intake manifold (downstream of the throttle) density.",
    "Estimate (no QSK60G data): 0.90 at 1800 rpm from 75 % load up, the full-load value of a turbocharged 4-stroke (the "
    "diesel's Table 8-6 gives 0.82-0.85 at 1800-1900 rpm; a gas engine's lower compression ratio 11.4 vs 15 gives a "
    "larger clearance volume, but it runs with scavenging overlap at full boost), falling to 0.80 at 5 % load because the "
    "throttled manifold lies below the exhaust pressure and more residual gas stays in the cylinder (Heywood ch. 6); "
    "speed factor 1.03 at 600-900 rpm to 0.97 at 2100 rpm (the diesel map's trend). With this map the speed-density air "
    "flow of 2.39 kg/s at 1800 rpm and full load needs 2.7 bar in the intake manifold at 323 K.",
    lambda n, L: EV[L] * EV_SPEED[n])

TX = {0.05: 700.0, 0.1: 715.0, 0.2: 735.0, 0.3: 750.0, 0.4: 760.0, 0.5: 770.0, 0.75: 785.0, 0.9: 795.0, 1.0: 800.0}
TX_SPEED = {600.0: -60.0, 900.0: -40.0, 1200.0: -20.0, 1500.0: -10.0, 1800.0: 0.0, 1900.0: 5.0, 2100.0: 15.0}
maps["gas_exhaust_temperature"] = speed_load(
    "gas_exhaust_temperature", "K",
    "Gas temperature leaving the cylinders T_exh(N, L) (eq. 75) of the lean-burn gas engine.",
    "Estimate (no QSK60G data): 800 K (527 degC) turbine-inlet temperature at 1800 rpm and full load, typical of "
    "lean-burn gas gensets at lambda 1.6-1.9 (turbine inlet 500-580 degC); at constant air-fuel ratio the exhaust "
    "temperature changes little with load: 770 K at 50 %, 715 K at 10 % (more heat to the walls at low load); 60 K "
    "lower at 600 rpm, 15 K higher at 2100 rpm.",
    lambda n, L: TX[L] + TX_SPEED[n])

T_RATED = RATED_KW * 1e3 / (1800 * RPM)
anchors = [(600.0, 0.40), (900.0, 0.55), (1200.0, 0.80), (1500.0, 1.0), (1800.0, 1.0)]
curve_rpm = [600.0, 700.0, 800.0, 900.0, 1000.0, 1100.0, 1200.0, 1300.0, 1400.0, 1500.0, 1600.0, 1700.0, 1800.0, 1900.0, 2000.0, 2070.0, 2100.0]
def tmax(n):
    if n <= 1800.0:
        for (a, fa), (b, fb) in zip(anchors, anchors[1:]):
            if a <= n <= b:
                return T_RATED * (fa + (fb - fa) * (n - a) / (b - a))
    if n <= 2070.0:
        return RATED_KW * 1e3 / (n * RPM)
    return RATED_KW * 1e3 / (2070.0 * RPM) * 0.8
maps["gas_max_torque"] = {
    "kind": "curve", "name": "gas_max_torque",
    "description": "Maximum brake torque against engine speed tau_max(N) of the gas engine (eq. 21); defines the load L = tau_B / tau_max (eq. 22).",
    "source": "1456 kWm at 1800 rpm (QSK60 gas rating with the intake-air figure, modeling notes) = %.1f N.m (%.0f lb-ft), held "
              "flat down to 1500 rpm (BMEP-limited); below, an estimate of a turbo-limited lean-burn engine: 80 %% at 1200, "
              "55 %% at 900, 40 %% at 600 rpm; above 1800 rpm constant power to the 2070 rpm overspeed, 80 %% of that at 2100 rpm. "
              "Only the 1800 rpm value rests on data (the engine is a constant-speed genset engine)." % (T_RATED, T_RATED / 1.3558179483314004),
    "speed": {"unit": "rpm", "values": curve_rpm},
    "values": {"unit": "N.m", "data": [round(tmax(n), 2) for n in curve_rpm]},
}

# butterfly throttle: A/A_max = 1 - cos(theta)/cos(theta0), theta0 = 5 deg, plus leakage 0.3 %
th0 = math.radians(5.0)
pos = [i / 20 for i in range(21)]
def frac(x):
    th = th0 + x * (math.pi / 2 - th0)
    return min(1.0, 0.003 + (1 - 0.003) * (1 - math.cos(th) / math.cos(th0)) / (1 - 0.0))
vals = [round(frac(x), 6) for x in pos]
vals[-1] = 1.0
maps["gas_throttle_area"] = {
    "kind": "throttle_area", "name": "gas_throttle_area",
    "description": "Open-area fraction A / A_max of the throttle against its position x_T (0 closed .. 1 wide open), section 3.1.1: A = A_max f(x_T), A_max = pi D^2 / 4 (GasParams.throttle_diameter).",
    "source": "Butterfly valve geometry: plate angle theta = theta_0 + x_T (90 deg - theta_0) with theta_0 = 5 deg at closed, "
              "open area 1 - cos(theta) / cos(theta_0) (the projected-gap formula, e.g. Heywood 7.3 / Moskwa's throttle "
              "models), plus a 0.3 %% leakage floor so a closed throttle still passes idle air; tabulated every 0.05.",
    "position": {"unit": "1", "values": pos},
    "area_fraction": {"unit": "1", "values": vals},
}

for k, m in maps.items():
    with open(os.path.join(OUT, k + ".json"), "w") as f:
        json.dump(m, f, indent=1)
        f.write("\n")
    print("wrote", k)
print({L: round(v, 4) for L, v in eta_i_1800.items()})
print("T_rated", T_RATED)
