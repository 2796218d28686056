#!/usr/bin/env python3
"""Build the generic non-dimensional compressor and turbine maps (dissertation
chapter 5, Appendix I Tables 8-1 to 8-5) from physically shaped fits.

The dissertation prints only the first and last three rows and columns of each
table.  This script fits a physical form to those printed corners (least
squares), tabulates the fit on the dissertation's own axes (60 x 60, the
spacings the printed axes imply), and writes:

  fmu-engine/resources/compressor_map.json
  fmu-engine/resources/turbine_map.json

Forms (the compressor's roll-off to surge after the zero-slope-line / ellipse
model of Leufven & Eriksson and Llamas & Eriksson, SAE 2017-01-1032):

Compressor, on the surge-normalized pressure index x = P_idx (eq. 67) and the
tip Mach number c0 = omega D / sqrt(gamma R T_in) (eq. 10):
  surge line   PR_surge(c0) = (1 + c0^2 (s0 + s1 c0 + s2 c0^2))^(g/(g-1))
               (isentropic pressure rise of a work coefficient that falls
               with speed: the Euler head of a centrifugal wheel)
  flow         phi = phi0(c0) * (1 - a(c0) x - b(c0) x^n) * (1 - x^K)^(1/K)
               phi0 = k c0 / (1 + (k c0 / phi_ch)^p)^(1/p)   (flow at PR = 1,
               linear in tip speed at low speed, choking at phi_ch);
               the last factor is the ellipse (zero-slope-line) roll-off that
               takes the flow to zero at surge, x = 1 (section 5.1.3);
               a, b move from a low-speed to a high-speed value with
               g(c0) = 1 / (1 + (c0 / c_g)^m) (flat low-speed speed lines,
               steep high-speed speed lines)
  efficiency   eta = 0.2 + (eta_line(c0) - 0.2) * S(x, c0), floor 0.2 as printed
               eta_line: a skewed bowl in speed around the best-efficiency
               speed; S rises from 0 at PR = 1 (no work: the printed floor) to
               1 near surge and falls slightly at surge.
Turbine, on the expansion ratio ER = p_in / p_out and c0 (exhaust gas):
  flow         nozzle, phi = phi_max (1 - ER^-K)^m * (1 - B (c0/c0_max)^2)
                             * (1 - A(c0) exp(-(ER - 1)/lam(c0)))
               the last factor is the centrifugal head of the spinning rotor
               that throttles the flow at low expansion ratio and high speed;
               A(c0) = A_max (c0/c_a)^q / (1 + (c0/c_a)^q). The throttling
               fades over the centrifugal head itself, in expansion-ratio
               terms lam(c0) = k_head (ER_c - 1) with
               ER_c = (1 + (g-1)/2 (U/a)^2)^(g/(g-1)) and U/a = c0/2 (the
               isentropic pressure ratio of the tip speed): negligible for a
               slow rotor, about 0.71 at the map's top speed. k_head = 1.25:
               at 1 the throttling changes so fast with rotor speed that the
               two-stage diesel's turbochargers have two steady branches at
               part load below 1500 rpm (the boost jumps between them); at 2
               the fit misses the printed corners at ER >= 3.85 by 0.0015
               (the suite's tolerance is 0.001). The printed corners fix the flow only at ER <= 1.0187
               and ER >= 3.85; a decay length that does not grow with speed
               (an earlier fit: 1.09 at every speed, pinned by the 6 % lower
               choked flow at high speed) throttled a fast rotor up to
               ER 2-3, so that a turbine at light load needed a high
               expansion ratio to pass any flow and held the boost up (1.9 bar
               at 10 % load on the diesel). The small drop of the choked flow
               with speed is its own factor, B (c0/c0_max)^2.
  efficiency   parabola in blade speed ratio, eta = eta_max - c (BSR - BSR_opt)^2,
               BSR = U / sqrt(2 cp T (1 - ER^(-(g-1)/g)))
                   = c0 sqrt((g - 1)/8) / sqrt(1 - ER^(-(g-1)/g)),
               floored at 0.1 as printed.

The gas properties are those of modeling-notes.md (Wahlstrom & Eriksson): air
gamma 1.396 for the compressor, exhaust gamma 1.273 for the turbine.

Run: python3 tools/maps/build_turbo_maps.py  (numpy, scipy)
"""

import json
import os
import sys

import numpy as np
from scipy.optimize import least_squares

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
TABLES = os.path.join(ROOT, "data", "dissertation-tables.json")
OUT = os.path.join(ROOT, "fmu-engine", "resources")

G_AIR = 1.396
G_EXH = 1.273
N = 60  # the printed axes are 60-point grids (spacings 0.0473 = 2.7902/59, 1/59)


def load_tables():
    with open(TABLES) as f:
        return json.load(f)


CORNER_IDX = [0, 1, 2, N - 3, N - 2, N - 1]


# ---------------------------------------------------------------- compressor
def pr_surge(c0, s):
    s0, s1, s2 = s
    e = G_AIR / (G_AIR - 1.0)
    return (1.0 + c0**2 * (s0 + s1 * c0 + s2 * c0**2)) ** e


def phi0(c0, k, phi_ch, p):
    return k * c0 / (1.0 + (k * c0 / phi_ch) ** p) ** (1.0 / p)


def comp_phi(x, c0, q):
    k, phi_ch, p, a_lo, a_hi, b_lo, b_hi, c_g, m, n, K = q
    g = 1.0 / (1.0 + (c0 / c_g) ** m)
    a = a_hi + (a_lo - a_hi) * g
    b = b_hi + (b_lo - b_hi) * g
    xc = np.clip(x, 0.0, 1.0)
    roll = np.clip(1.0 - xc**K, 0.0, 1.0) ** (1.0 / K)
    return phi0(c0, k, phi_ch, p) * (1.0 - a * xc - b * xc**n) * roll


X_REF = 0.9661  # the printed near-surge row each speed line's efficiency is pinned to
C_W, M_W = 0.4, 3.0  # speed (c0) where the low-speed efficiency shape gives way to the high-speed one


def eta_line(c0, e):
    """Efficiency along the near-surge row (x = X_REF) against speed: a skewed
    bowl around the best-efficiency speed c_opt, peak e_max (0.74-0.79 in the
    modeling notes)."""
    e_max, c_opt, kl, pl, kh = e
    dc = c0 - c_opt
    return np.where(dc < 0, e_max - kl * np.abs(dc) ** pl, e_max - kh * dc**2)


def s_lo(x, p):
    a, q, d, r = p  # low speed: a small linear rise, a steep climb near surge, a fall at surge
    f = lambda xx: xx * (a + xx**q) * (1.0 - d * xx**r)
    return f(x) / f(X_REF)


def s_hi(x, p):
    d1, d2, r = p  # high speed: nearly linear rise, slight fall at surge
    f = lambda xx: xx * (1.0 - d1 * xx - d2 * xx**r)
    return f(x) / f(X_REF)


def comp_eta(x, c0, q):
    e, plo, phi_ = q
    g = 1.0 / (1.0 + (c0 / C_W) ** M_W)
    xc = np.clip(x, 0.0, 1.0)
    shape = g * s_lo(xc, plo) + (1.0 - g) * s_hi(xc, phi_)
    # no speed, no work: the efficiency falls to the printed 0.2 floor at c0 = 0
    # over the first speed step of the table (0.0473)
    zero_speed = np.minimum(1.0, c0 / 0.0473)
    return np.maximum(0.2, 0.2 + (eta_line(c0, e) - 0.2) * shape * zero_speed)


def fit_compressor(t):
    c0p = np.array(t["table_8_1_surge_line"]["c0"])
    prs = np.array(t["table_8_1_surge_line"]["pr_surge"])
    s = least_squares(lambda s: (pr_surge(c0p, s) - prs) / prs, [0.33, -0.05, 0.0]).x

    xg = np.array(t["table_8_2_compressor_flow_coefficient"]["p_idx"])
    cg = np.array(t["table_8_2_compressor_flow_coefficient"]["c0"])
    phi = np.array(t["table_8_2_compressor_flow_coefficient"]["phi"])
    X, C = np.meshgrid(xg, cg, indexing="ij")

    def rf(q):
        return ((comp_phi(X, C, q) - phi) / (0.002 + 0.02 * phi)).ravel()

    q0 = [0.12, 0.251, 10.0, 0.5, 0.14, 0.15, 0.08, 0.5, 2.0, 6.5, 60.0]
    lb = [0.05, 0.2, 2.0, 0.0, 0.0, 0.0, 0.0, 0.05, 0.5, 2.0, 10.0]
    ub = [0.3, 0.4, 40.0, 1.0, 1.0, 1.0, 1.0, 3.0, 8.0, 30.0, 400.0]
    qf = least_squares(rf, q0, bounds=(lb, ub)).x

    eta = np.array(t["table_8_3_compressor_efficiency"]["eta"])
    # speed-line level: the near-surge row (x = X_REF, row 3 of the printed table)
    el = eta[3, :]
    ok = cg > 0
    e = least_squares(lambda e: (eta_line(cg[ok], e) - el[ok]) / 0.002,
                      [0.78, 2.3, 0.06, 2.0, 0.5],
                      bounds=([0.74, 1.0, 0.0, 1.0, 0.0], [0.79, 2.69, 5.0, 3.0, 20.0])).x
    rel = (eta - 0.2) / (el - 0.2 + 1e-12)
    lo = least_squares(lambda p: (s_lo(xg[1:], p)[:, None] - rel[1:, 1:3]).ravel() * 100,
                       [0.1, 20.0, 0.1, 40.0], bounds=([0.0, 1.0, 0.0, 2.0], [5.0, 400.0, 0.9, 400.0])).x
    hi = least_squares(lambda p: (s_hi(xg[1:], p)[:, None] - rel[1:, 3:]).ravel() * 100,
                       [0.1, 0.1, 30.0], bounds=([-1.0, 0.0, 2.0], [1.0, 0.9, 400.0])).x
    qe = (e, lo, hi)
    return s, qf, qe


# ------------------------------------------------------------------- turbine
C0T_MAX = 1.7794  # the turbine map's top tip Mach number (Table 8-4)
# The tabulated turbine map goes on past Table 8-4's last column with the same
# fit and the same spacing, to c0 = 80 x 1.7794 / 59 = 2.413. Table 8-4 ends
# at the top speed of the turbocharger the maps came from, whose turbine wheel
# was about the size of its compressor wheel (177 and 189 mm, Figures 5-1 and
# 5-2). The chapter-5 match of this turbine family to an engine (eqs. 61-65,
# exhaust at 840 K) gives a turbine wheel about 1.2-1.3 times the compressor
# wheel at the compressor's design speed, c0 of about 2.0: the family's flow
# coefficient chokes at 0.098 while the compressor runs at 0.19-0.21, so only
# a larger wheel passes the exhaust at the low expansion ratio (2.6-3.0) that
# balances the compressor's torque. A tip speed of c0 / 2 x a = 550 m/s at
# 840 K is at the limit of a nickel-alloy wheel; 2.41 leaves room for a
# transient beyond it.
C0T_TABLE_COLUMNS = 81
K_HEAD = 1.25  # the throttling's decay length in centrifugal heads (docstring); also in turbo-tool/src/normalize.rs


def centrifugal_head(c0):
    """Decay length of the throttling in expansion ratio: K_HEAD times the
    expansion ratio that the rotor's tip speed alone would take up, less one
    (the isentropic pressure ratio of U^2/2 with U/a = c0/2)."""
    g = G_EXH
    er_c = (1.0 + 0.5 * (g - 1.0) * (c0 / 2.0) ** 2) ** (g / (g - 1.0))
    return K_HEAD * np.maximum(er_c - 1.0, 1e-6)


def turb_phi(er, c0, q):
    phi_max, K, m, a_max, c_a, qa, b = q
    er = np.maximum(er, 1.0)
    nozzle = np.maximum(1.0 - er ** (-K), 0.0) ** m
    choke = 1.0 - b * (c0 / C0T_MAX) ** 2
    A = a_max * (c0 / c_a) ** qa / (1.0 + (c0 / c_a) ** qa)
    return phi_max * nozzle * choke * (1.0 - A * np.exp(-(er - 1.0) / centrifugal_head(c0)))


def bsr(er, c0):
    k = (G_EXH - 1.0) / G_EXH
    drop = np.maximum(1.0 - np.maximum(er, 1.0) ** (-k), 1e-12)
    return c0 * np.sqrt((G_EXH - 1.0) / 8.0) / np.sqrt(drop)


def turb_eta(er, c0, q):
    e_max, b_opt, c, pw = q
    return np.maximum(0.1, e_max - c * np.abs(bsr(er, c0) - b_opt) ** pw)


def fit_turbine(t):
    erg = np.array(t["table_8_4_turbine_flow_coefficient"]["expansion_ratio"])
    cg = np.array(t["table_8_4_turbine_flow_coefficient"]["c0"])
    phi = np.array(t["table_8_4_turbine_flow_coefficient"]["phi"])
    E, C = np.meshgrid(erg, cg, indexing="ij")

    def rf(q):
        return ((turb_phi(E, C, q) - phi) / (0.0003 + 0.01 * phi)).ravel()

    q0 = [0.1, 2.0, 0.5, 0.92, 0.6, 4.0, 0.05]
    lb = [0.05, 0.5, 0.2, 0.0, 0.05, 1.0, 0.0]
    ub = [0.2, 6.0, 1.5, 1.0, 3.0, 20.0, 0.5]
    qf = least_squares(rf, q0, bounds=(lb, ub)).x

    eta = np.array(t["table_8_5_turbine_efficiency"]["eta"])
    mask = eta > 0.1001

    def re(q):
        r = (turb_eta(E, C, q) - eta) / 0.005
        # printed floor values only need to stay at or under the floor
        return np.where(mask, r, np.maximum(r, 0.0)).ravel()

    qe = least_squares(re, [0.8, 0.8, 1.1, 2.0], bounds=([0.6, 0.3, 0.1, 1.2], [0.82, 2.0, 5.0, 4.0])).x
    return qf, qe


def grid_axes(t):
    c0c = np.linspace(0.0, 2.7902, N)
    xc = np.linspace(0.0, 1.0, N)
    c0t = C0T_MAX / (N - 1) * np.arange(C0T_TABLE_COLUMNS)
    ert = 1.0 + 3.0 * (np.arange(N) / (N - 1)) ** 1.5
    return c0c, xc, c0t, ert


def corner_report(name, full, printed, rows, cols):
    sub = full[np.ix_(rows, cols)]
    err = np.abs(sub - np.array(printed))
    return float(err.max())


def r4(a):
    return [[round(float(v), 6) for v in row] for row in a]


def main():
    t = load_tables()
    s, qf, qe = fit_compressor(t)
    tf, te = fit_turbine(t)
    c0c, xc, c0t, ert = grid_axes(t)

    prs = pr_surge(c0c, s)
    X, C = np.meshgrid(xc, c0c, indexing="ij")
    phic = comp_phi(X, C, qf)
    phic[-1, :] = 0.0  # exactly zero at surge (x = 1)
    phic[:, 0] = 0.0  # no speed, no flow
    etac = comp_eta(X, C, qe)
    E, CT = np.meshgrid(ert, c0t, indexing="ij")
    phit = turb_phi(E, CT, tf)
    phit[0, :] = 0.0  # no expansion, no flow
    etat = turb_eta(E, CT, te)

    ci = CORNER_IDX
    res = {
        "surge": float(np.abs(prs[ci] - np.array(t["table_8_1_surge_line"]["pr_surge"])).max()),
        "comp_phi": corner_report("phi", phic, t["table_8_2_compressor_flow_coefficient"]["phi"], ci, ci),
        "comp_eta": corner_report("eta", etac, t["table_8_3_compressor_efficiency"]["eta"], ci, ci),
        "turb_phi": corner_report("phi", phit, t["table_8_4_turbine_flow_coefficient"]["phi"], ci, ci),
        "turb_eta": corner_report("eta", etat, t["table_8_5_turbine_efficiency"]["eta"], ci, ci),
    }
    print("max |fit - printed corner|:", json.dumps(res, indent=1))
    print("surge params", s)
    print("comp phi params", qf)
    print("comp eta params", qe)
    print("turb phi params", tf)
    print("turb eta params", te)
    print("comp eta max in map", etac.max(), "turb eta max", etat.max())

    comp = {
        "kind": "compressor_map",
        "description": "Generic non-dimensional, surge-normalized compressor map (dissertation chapter 5; Appendix I eqs. 66-67, Tables 8-1 to 8-3). Scale by wheel diameter D: mdot = N_TC * phi * D^2 * p_in / sqrt(R T_in), c0 = omega D / sqrt(gamma R T_in).",
        "source": "Fit by tools/maps/build_turbo_maps.py to the printed corners of dissertation Tables 8-1, 8-2, 8-3 (data/dissertation-tables.json, with its corrections); surge line: isentropic Euler-head form; flow: choke-limited linear-in-speed flow at PR = 1 times a speed-line shape and an ellipse (zero-slope-line, Leufven & Eriksson) roll-off to zero at surge; efficiency: 0.2 floor as printed, skewed bowl in speed, rising with P_idx to near surge. Interior of the map (not printed) is the fit.",
        "fit_max_abs_error_at_printed_corners": {k: round(v, 6) for k, v in res.items() if k.startswith("comp") or k == "surge"},
        "fit_parameters": {"surge": list(map(float, s)), "flow": list(map(float, qf)), "efficiency": {"speed_line": list(map(float, qe[0])), "low_speed_shape": list(map(float, qe[1])), "high_speed_shape": list(map(float, qe[2])), "transition_c0": C_W, "transition_exponent": M_W}},
        "gas": {"gamma": G_AIR, "R_J_per_kgK": 287.0},
        "surge_line": {"c0": {"unit": "1", "values": [round(float(v), 6) for v in c0c]},
                        "pr_surge": {"unit": "1", "values": [round(float(v), 6) for v in prs]}},
        "p_idx": {"unit": "1", "values": [round(float(v), 6) for v in xc]},
        "c0": {"unit": "1", "values": [round(float(v), 6) for v in c0c]},
        "flow_coefficient": {"unit": "1", "layout": "rows: p_idx, columns: c0", "values": r4(phic)},
        "efficiency": {"unit": "1", "layout": "rows: p_idx, columns: c0", "values": r4(etac)},
    }
    turb = {
        "kind": "turbine_map",
        "description": "Generic non-dimensional turbine map (dissertation chapter 5; Appendix I eq. 70, Tables 8-4, 8-5). Scale by wheel diameter D: mdot = N_TC * phi * D^2 * p_in / sqrt(R T_in), c0 = omega D / sqrt(gamma R T_in).",
        "source": "Fit by tools/maps/build_turbo_maps.py to the printed corners of dissertation Tables 8-4, 8-5: nozzle flow with a centrifugal-head throttling term that fades over the rotor's own centrifugal head (the isentropic pressure ratio of the tip speed) and a small drop of the choked flow with speed; efficiency a parabola in blade speed ratio (modeling notes), 0.1 floor as printed. Expansion-ratio axis 1 + 3 (i/59)^1.5, the spacing the printed axis implies. The c0 axis keeps the printed spacing (1.7794 / 59) past Table 8-4's last column (1.7794, columns 0-59 as printed) to 2.413 (80 x 1.7794 / 59): the same fitted forms extrapolated, because the chapter-5 match of this turbine family to Table 5-1's engines puts the turbine at c0 of about 2.0 (see the script's C0T_TABLE_COLUMNS).",
        "printed_c0_max": C0T_MAX,
        "fit_max_abs_error_at_printed_corners": {k: round(v, 6) for k, v in res.items() if k.startswith("turb")},
        "fit_parameters": {"flow": list(map(float, tf)), "efficiency": list(map(float, te))},
        "gas": {"gamma": G_EXH, "R_J_per_kgK": 286.0},
        "expansion_ratio": {"unit": "1", "values": [round(float(v), 6) for v in ert]},
        "c0": {"unit": "1", "values": [round(float(v), 6) for v in c0t]},
        "flow_coefficient": {"unit": "1", "layout": "rows: expansion_ratio, columns: c0", "values": r4(phit)},
        "efficiency": {"unit": "1", "layout": "rows: expansion_ratio, columns: c0", "values": r4(etat)},
    }
    os.makedirs(OUT, exist_ok=True)
    if "--dry" not in sys.argv:
        with open(os.path.join(OUT, "compressor_map.json"), "w") as f:
            json.dump(comp, f, indent=1)
        with open(os.path.join(OUT, "turbine_map.json"), "w") as f:
            json.dump(turb, f, indent=1)


if __name__ == "__main__":
    main()
