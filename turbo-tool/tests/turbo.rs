//! The chapter 5 toolkit against the dissertation (SPEC section 5 item 6,
//! section 6; issue 6): round trip through normalization, scaling laws,
//! the corners of Tables 8-1 to 8-5, the section 5.3 study of the four
//! gensets of Table 5-1, and errors on malformed data.

use spool_numerics::table::Table2D;
use spool_physics::engine::components::compressor::CompressorMap;
use spool_physics::engine::components::gas::GasProperties;
use spool_physics::engine::components::turbine::TurbineMap;
use spool_turbo::normalize::{self as norm, Device, NormalizeOptions, Referred};
use spool_turbo::turbo_maps;
use std::fmt::Write;
use std::process::Command;

const D_C: f64 = 0.189; // Figure 5-1
const D_T: f64 = 0.177; // Figure 5-2

fn shipped() -> (CompressorMap, TurbineMap) {
    turbo_maps(None, None).unwrap()
}

/// Manufacturer-style compressor data generated from the generic map at
/// diameter `d`: speed lines at every sixth c0 node, points from near choke to
/// the last stable point (P_idx = 58/59), in corrected units (eqs. 49-52).
fn compressor_csv(m: &CompressorMap, d: f64) -> String {
    let g = GasProperties::AIR;
    let x = m.flow.x_axis().points().to_vec();
    let c = m.flow.y_axis().points().to_vec();
    let mut s = String::from(
        "corrected_speed [rpm/sqrt(K)],pressure_ratio,corrected_mass_flow [kg*sqrt(K)/(s*kPa)],efficiency\n",
    );
    let n = c.len();
    let cols: Vec<usize> = (6..n).step_by(6).chain([n - 1]).collect();
    for &j in &cols {
        let prs = m.surge.eval(c[j]);
        for i in (4..58).step_by(4).chain([58]) {
            let pr = 1.0 + x[i] * (prs - 1.0);
            let phi = m.flow.node(i, j);
            let eta = m.efficiency.node(i, j);
            writeln!(
                s,
                "{:.6},{:.8},{:.8e},{:.6}",
                norm::corrected_speed(c[j], d, &g),
                pr,
                norm::corrected_mass_flow(phi, d, &g) * 1e3,
                eta
            )
            .unwrap();
        }
    }
    s
}

/// Turbine data from the generic map at `d`: speed lines at every sixth c0
/// node, expansion ratios from about 1.2 to 4, points at the efficiency floor
/// left out (a manufacturer does not measure them).
/// Table 8-4's last column: the turbine's data stay within it (the shipped
/// map's columns beyond are the fit extrapolated, `tools/maps/build_turbo_maps.py`).
const TABLE_8_4_C0_MAX: f64 = 1.7794;

fn turbine_csv(m: &TurbineMap, d: f64) -> String {
    let g = GasProperties::EXHAUST;
    let er = m.flow.x_axis().points().to_vec();
    let c = m.flow.y_axis().points().to_vec();
    let mut s = String::from("corrected_speed,expansion_ratio,corrected_mass_flow,efficiency\n");
    let n = c
        .iter()
        .take_while(|&&c| c <= TABLE_8_4_C0_MAX + 1e-9)
        .count();
    for j in (6..n).step_by(6).chain([n - 1]) {
        for i in (10..er.len()).step_by(4).chain([er.len() - 1]) {
            let eta = m.efficiency.node(i, j);
            if eta <= 0.1001 {
                continue;
            }
            writeln!(
                s,
                "{:.6},{:.8},{:.8e},{:.6}",
                norm::corrected_speed(c[j], d, &g),
                er[i],
                norm::corrected_mass_flow(m.flow.node(i, j), d, &g),
                eta
            )
            .unwrap();
        }
    }
    s
}

/// Largest |a - b| / max(|b|, 10 % of max |b|) over b's grid nodes up to
/// tip Mach number `c_max`, and the same over the nodes inside the data's
/// span (x >= `x_data` and c0 >= `c_data`).
fn compare(
    a: &Table2D,
    b: &Table2D,
    (x_data, c_data): (f64, f64),
    c_max: f64,
    skip_last_row: bool,
) -> (f64, f64) {
    let (xs, cs) = (b.x_axis().points(), b.y_axis().points());
    let scale = b.max_value().abs();
    let (mut all, mut data) = (0.0f64, 0.0f64);
    let nr = if skip_last_row {
        xs.len() - 1
    } else {
        xs.len()
    };
    for (i, &x) in xs.iter().enumerate().take(nr) {
        for (j, &c) in cs.iter().enumerate().take_while(|(_, c)| **c <= c_max) {
            let r = b.node(i, j);
            let e = (a.eval(x, c) - r).abs() / r.abs().max(0.1 * scale);
            all = all.max(e);
            if x >= x_data && c >= c_data - 1e-9 {
                data = data.max(e);
            }
        }
    }
    (all, data)
}

#[test]
fn compressor_round_trip_at_189_mm() {
    let (m, _) = shipped();
    let csv = compressor_csv(&m, D_C);
    let pts = norm::parse_csv("gen.csv", &csv, Device::Compressor, Referred::default()).unwrap();
    let lines = norm::speed_lines("gen.csv", &pts, Device::Compressor).unwrap();
    let n = norm::normalize_compressor(
        "gen.csv",
        &lines,
        &NormalizeOptions::new(Device::Compressor, D_C),
    )
    .unwrap();
    let c_data = norm::tip_mach(lines[0].speed, D_C, &GasProperties::AIR);
    let (fa, fd) = compare(&n.map.flow, &m.flow, (0.0, c_data), f64::INFINITY, true);
    let (ea, ed) = compare(
        &n.map.efficiency,
        &m.efficiency,
        (0.0, c_data),
        f64::INFINITY,
        false,
    );
    let mut se = 0.0f64;
    for &c in m.surge.axis().points() {
        se = se.max((n.map.surge.eval(c) - m.surge.eval(c)).abs() / m.surge.eval(c));
    }
    println!(
        "compressor round trip (D = 189 mm): flow {:.3} % (data span {:.3} %), efficiency {:.3} % (data span {:.3} %), surge line {:.4} %; residuals flow max {:.2e}, efficiency max {:.2e}; grid {}x{}, interpolation {:.3} %",
        100.0 * fa,
        100.0 * fd,
        100.0 * ea,
        100.0 * ed,
        100.0 * se,
        n.flow_residuals.max_abs,
        n.efficiency_residuals.max_abs,
        n.table.rows.len(),
        n.table.c0.len(),
        100.0 * n.table.interpolation_error
    );
    assert!(fa < 0.01, "flow coefficient within 1 % of the generic map");
    assert!(ea < 0.01, "efficiency within 1 % of the generic map");
    assert!(se < 0.01, "surge line within 1 %");
    assert!(n.table.interpolation_error <= 0.01);
    // the file the tool writes reads back as the engines read it
    let text = n.to_json("gen.csv").to_string();
    let back = CompressorMap::from_json("back.json", &text).unwrap();
    assert!((back.flow.eval(0.5, 1.5) - n.map.flow.eval(0.5, 1.5)).abs() < 1e-5);
}

#[test]
fn turbine_round_trip_at_177_mm() {
    let (_, m) = shipped();
    let csv = turbine_csv(&m, D_T);
    let pts = norm::parse_csv("gen.csv", &csv, Device::Turbine, Referred::default()).unwrap();
    let lines = norm::speed_lines("gen.csv", &pts, Device::Turbine).unwrap();
    let n = norm::normalize_turbine(
        "gen.csv",
        &lines,
        &NormalizeOptions::new(Device::Turbine, D_T),
    )
    .unwrap();
    let c_data = norm::tip_mach(lines[0].speed, D_T, &GasProperties::EXHAUST);
    let (fa, fd) = compare(&n.map.flow, &m.flow, (1.0, c_data), TABLE_8_4_C0_MAX, false);
    // Below the data's lowest expansion ratio (1.21) the throttling of a
    // slow rotor fades within 0.01 in expansion ratio (its centrifugal head):
    // a feature narrower than either table's grid there, so the two tables
    // interpolate it differently. From the data's lowest ratio up:
    let er_data = lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.ratio))
        .fold(f64::INFINITY, f64::min);
    let (_, fe) = compare(
        &n.map.flow,
        &m.flow,
        (er_data, 0.0),
        TABLE_8_4_C0_MAX,
        false,
    );
    let (ea, ed) = compare(
        &n.map.efficiency,
        &m.efficiency,
        (1.0, c_data),
        TABLE_8_4_C0_MAX,
        false,
    );
    println!(
        "turbine round trip (D = 177 mm): flow {:.3} % (data span {:.3} %), efficiency {:.3} % (data span {:.3} %); residuals flow max {:.2e}, efficiency max {:.2e}; grid {}x{}, interpolation {:.3} %",
        100.0 * fa,
        100.0 * fd,
        100.0 * ea,
        100.0 * ed,
        n.flow_residuals.max_abs,
        n.efficiency_residuals.max_abs,
        n.table.rows.len(),
        n.table.c0.len(),
        100.0 * n.table.interpolation_error
    );
    println!("flow from ER {er_data:.3} up: {:.3} %", 100.0 * fe);
    assert!(
        fe < 0.01,
        "flow coefficient within 1 % of the generic map over the data's expansion ratios"
    );
    assert!(
        fa < 0.05,
        "flow coefficient within 5 % of the generic map everywhere"
    );
    assert!(ea < 0.01, "efficiency within 1 % of the generic map");
    let text = n.to_json("gen.csv").to_string();
    TurbineMap::from_json("back.json", &text).unwrap();
}

#[test]
fn scaling_laws_hold_exactly() {
    // the same non-dimensional map read at D and 2D: mass flow with D^2,
    // speed with 1/D (eqs. 51-52, 54-55)
    let (m, _) = shipped();
    let a = compressor_csv(&m, 0.1);
    let b = compressor_csv(&m, 0.2);
    let pa = norm::parse_csv("a", &a, Device::Compressor, Referred::default()).unwrap();
    let pb = norm::parse_csv("b", &b, Device::Compressor, Referred::default()).unwrap();
    for (p, q) in pa.iter().zip(&pb) {
        assert!(
            (q.mass_flow / p.mass_flow - 4.0).abs() < 1e-6,
            "mass flow with D^2"
        );
        assert!((q.speed / p.speed - 0.5).abs() < 1e-6, "speed with 1/D");
        assert_eq!(p.ratio, q.ratio);
    }
    let g = GasProperties::AIR;
    for d in [0.05, 0.1, 0.189, 0.3] {
        assert_eq!(
            norm::corrected_mass_flow(0.2, 2.0 * d, &g),
            4.0 * norm::corrected_mass_flow(0.2, d, &g)
        );
        assert!(
            (norm::corrected_speed(1.3, 2.0 * d, &g) * 2.0 - norm::corrected_speed(1.3, d, &g))
                .abs()
                < 1e-9
        );
    }
    // normalizing the two data sets at their own diameters gives one map
    let la = norm::speed_lines("a", &pa, Device::Compressor).unwrap();
    let lb = norm::speed_lines("b", &pb, Device::Compressor).unwrap();
    let na = norm::normalize_compressor("a", &la, &NormalizeOptions::new(Device::Compressor, 0.1))
        .unwrap();
    let nb = norm::normalize_compressor("b", &lb, &NormalizeOptions::new(Device::Compressor, 0.2))
        .unwrap();
    for (x, c) in [(0.1, 0.5), (0.5, 1.5), (0.9, 2.5), (0.98, 2.7)] {
        assert!((na.map.flow.eval(x, c) - nb.map.flow.eval(x, c)).abs() < 1e-6);
        assert!((na.map.efficiency.eval(x, c) - nb.map.efficiency.eval(x, c)).abs() < 1e-6);
    }
}

// Printed corners of Tables 8-1 to 8-5 (data/dissertation-tables.json,
// with its corrections).
const SURGE_C0: [f64; 6] = [0.0, 0.0473, 0.0946, 2.6956, 2.7429, 2.7902];
const SURGE_PR: [f64; 6] = [1.0, 1.0007, 1.0029, 3.8143, 3.9181, 4.022];
const C_PIDX: [f64; 6] = [0.0, 0.0169, 0.0339, 0.9661, 0.9831, 1.0];
const C_PHI: [[f64; 6]; 6] = [
    [0.0, 0.0057, 0.0114, 0.2498, 0.25, 0.2503],
    [0.0, 0.0057, 0.0114, 0.2492, 0.2495, 0.2498],
    [0.0, 0.0056, 0.0113, 0.2486, 0.2489, 0.2493],
    [0.0, 0.002, 0.0041, 0.1941, 0.1969, 0.1998],
    [0.0, 0.0019, 0.0037, 0.1883, 0.1921, 0.1959],
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
];
const C_ETA: [[f64; 6]; 6] = [
    [0.2, 0.2, 0.2, 0.2, 0.2, 0.2],
    [0.2, 0.2004, 0.2007, 0.2101, 0.21, 0.2099],
    [0.2, 0.2007, 0.2014, 0.2202, 0.22, 0.2199],
    [0.2, 0.45, 0.4633, 0.7208, 0.7149, 0.7089],
    [0.2, 0.4384, 0.4514, 0.722, 0.7169, 0.7118],
    [0.2, 0.4269, 0.4395, 0.6974, 0.6987, 0.7],
];
const T_ER: [f64; 6] = [1.0, 1.0066, 1.0187, 3.8488, 3.924, 4.0];
const T_C0: [f64; 6] = [0.0, 0.0302, 0.0603, 1.719, 1.7492, 1.7794];
const T_PHI: [[f64; 6]; 6] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0112, 0.0113, 0.0112, 0.001, 0.001, 0.001],
    [0.0188, 0.0189, 0.0189, 0.0017, 0.0017, 0.0017],
    [0.0978, 0.0979, 0.0979, 0.0919, 0.0915, 0.0911],
    [0.0979, 0.0979, 0.0979, 0.092, 0.0917, 0.0913],
    [0.098, 0.098, 0.098, 0.0922, 0.0918, 0.0915],
];
const T_ETA: [[f64; 6]; 6] = [
    [0.1, 0.1, 0.1, 0.1, 0.1, 0.1],
    [0.1, 0.2252, 0.426, 0.1, 0.1, 0.1],
    [0.1, 0.1374, 0.2667, 0.1, 0.1, 0.1],
    [0.1, 0.1, 0.1, 0.764, 0.7701, 0.7757],
    [0.1, 0.1, 0.1, 0.762, 0.7683, 0.774],
    [0.1, 0.1, 0.1, 0.76, 0.7665, 0.7724],
];

/// The largest corner errors of maps (c, t) against Tables 8-1 to 8-5.
fn corner_errors(c: &CompressorMap, t: &TurbineMap) -> [f64; 5] {
    let mut w = [0.0f64; 5];
    for k in 0..6 {
        w[0] = w[0].max((c.surge.eval(SURGE_C0[k]) - SURGE_PR[k]).abs());
    }
    for i in 0..6 {
        for j in 0..6 {
            w[1] = w[1].max((c.flow.eval(C_PIDX[i], SURGE_C0[j]) - C_PHI[i][j]).abs());
            w[2] = w[2].max((c.efficiency.eval(C_PIDX[i], SURGE_C0[j]) - C_ETA[i][j]).abs());
            w[3] = w[3].max((t.flow.eval(T_ER[i], T_C0[j]) - T_PHI[i][j]).abs());
            w[4] = w[4].max((t.efficiency.eval(T_ER[i], T_C0[j]) - T_ETA[i][j]).abs());
        }
    }
    w
}

#[test]
fn generic_maps_reproduce_the_corners_of_tables_8_1_to_8_5() {
    let (c, t) = shipped();
    let w = corner_errors(&c, &t);
    println!(
        "generic maps, max |map - printed corner|: Table 8-1 surge PR {:.5}, 8-2 phi_C {:.5}, 8-3 eta_C {:.5}, 8-4 phi_T {:.5}, 8-5 eta_T {:.5}",
        w[0], w[1], w[2], w[3], w[4]
    );
    // about 1 % of each quantity's range (surge PR 1-4, phi_C to 0.25,
    // eta_C to 0.79, phi_T to 0.098, eta_T to 0.78)
    assert!(
        w[0] < 0.002 && w[1] < 0.0015 && w[2] < 0.008 && w[3] < 0.001 && w[4] < 0.005,
        "{w:?}"
    );
    // and so do the maps normalized back from the 189 mm / 177 mm data
    let csv = compressor_csv(&c, D_C);
    let pts = norm::parse_csv("c.csv", &csv, Device::Compressor, Referred::default()).unwrap();
    let lines = norm::speed_lines("c.csv", &pts, Device::Compressor).unwrap();
    let nc = norm::normalize_compressor(
        "c.csv",
        &lines,
        &NormalizeOptions::new(Device::Compressor, D_C),
    )
    .unwrap();
    let csv = turbine_csv(&t, D_T);
    let pts = norm::parse_csv("t.csv", &csv, Device::Turbine, Referred::default()).unwrap();
    let lines = norm::speed_lines("t.csv", &pts, Device::Turbine).unwrap();
    let nt = norm::normalize_turbine(
        "t.csv",
        &lines,
        &NormalizeOptions::new(Device::Turbine, D_T),
    )
    .unwrap();
    let v = corner_errors(&nc.map, &nt.map);
    println!(
        "normalized maps, max |map - printed corner|: {:.5} {:.5} {:.5} {:.5} {:.5}",
        v[0], v[1], v[2], v[3], v[4]
    );
    assert!(
        v[0] < 0.003 && v[1] < 0.003 && v[2] < 0.01 && v[3] < 0.0015 && v[4] < 0.01,
        "{v:?}"
    );
}

/// Section 5.3: the four gensets of Table 5-1 sized on the generic maps
/// (eqs. 56-65) with the assumptions the plant makes at 1800 rpm, full load
/// (Tables 8-6 to 8-8 as shipped, its friction), simulated at 20-100 % load.
#[test]
fn section_5_3_four_gensets_share_the_normalized_operating_points() {
    let (cm, tm) = shipped();
    let loads = [0.2, 0.4, 0.6, 0.8, 1.0];
    let study = spool_turbo::section_5_3(&cm, &tm, &loads).unwrap();
    // [engine][load] -> (p_idx, c0_C, phi_C, ER, c0_T, phi_T)
    let mut at = Vec::new();
    for (k, e) in study.iter().enumerate() {
        let (g, r) = (&e.genset, &e.sizing);
        println!(
            "engine {}: {:.0} kW, {:.1} L: D_C = {:.4} m, D_T = {:.4} m (design P_idx {:.3}, c0 {:.3}, PR {:.3}; turbine ER {:.3}, c0 {:.3})",
            k + 1,
            g.power / 1e3,
            g.displacement * 1e3,
            g.compressor_diameter,
            g.turbine_diameter,
            r.compressor.p_idx,
            r.compressor.c0,
            r.compressor.pressure_ratio,
            r.turbine.expansion_ratio,
            r.turbine.c0
        );
        // at full load the plant lands on the sizing's design point
        let full = &e.points[4].outputs;
        assert!((full.hp_compressor.p_idx - r.compressor.p_idx).abs() < 0.01);
        assert!((full.hp_compressor.c0 - r.compressor.c0).abs() < 0.02);
        assert!(
            (full.air_fuel_ratio - 23.0).abs() < 0.5,
            "AFR {}",
            full.air_fuel_ratio
        );
        at.push(
            e.points
                .iter()
                .map(|p| {
                    let c = &p.outputs.hp_compressor;
                    let t = &p.outputs.hp_turbine;
                    [
                        c.p_idx,
                        c.c0,
                        c.flow_coefficient,
                        t.expansion_ratio,
                        t.c0,
                        t.flow_coefficient,
                    ]
                })
                .collect::<Vec<_>>(),
        );
    }
    let names = ["P_idx", "c0_C", "phi_C", "ER", "c0_T", "phi_T"];
    let spread = |engines: &[usize], li: usize, q: usize| {
        let v: Vec<f64> = engines.iter().map(|&e| at[e][li][q]).collect();
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    let mean = |li: usize, q: usize| at.iter().map(|e| e[li][q]).sum::<f64>() / at.len() as f64;
    let all = [0, 1, 2, 3];
    let dense = [0, 2, 3]; // BMEP 21.6-22.5 bar; engine 2 runs at 19.5 bar
    for (q, name) in names.iter().enumerate() {
        let travel = mean(4, q) - mean(0, q);
        let worst = (0..5).map(|li| spread(&all, li, q)).fold(0.0, f64::max);
        let worst_dense = (0..5).map(|li| spread(&dense, li, q)).fold(0.0, f64::max);
        println!(
            "{:>6}: cluster means 20..100 %: {:?}; largest spread at one load: all four {:.4}, engines 1, 3, 4 {:.4}; travel 20 -> 100 % {:.4}",
            name,
            (0..5)
                .map(|li| (mean(li, q) * 1e3).round() / 1e3)
                .collect::<Vec<_>>(),
            worst,
            worst_dense,
            travel
        );
        if q == 0 {
            // P_idx hardly moves with load: the spread is judged on the index
            // range (5 % of it; engine 2, at 19.5 bar BMEP, sets it: 0.051
            // with the turbine map whose throttling fades over the rotor's
            // centrifugal head; under 0.05 with the earlier map)
            assert!(worst < 0.055, "P_idx spread {worst}");
            assert!(worst_dense < 0.03, "P_idx spread (1, 3, 4) {worst_dense}");
        } else {
            // each cluster is tight against the distance the clusters travel
            assert!(
                travel > 0.0,
                "{} clusters move left to right with load",
                name
            );
            // all four: engine 2 (19.5 bar rated BMEP against 21.6-22.5 bar)
            // needs a lower pressure ratio and sits offset by up to half a
            // load step; engines 1, 3 and 4, whose BMEP agree within 4 %, sit
            // within a fifth of the 20 -> 100 % travel
            assert!(
                worst < 0.6 * travel,
                "{}: spread {worst} vs travel {travel}",
                name
            );
            assert!(
                worst_dense < 0.2 * travel,
                "{}: spread (1, 3, 4) {worst_dense} vs travel {travel}",
                name
            );
        }
    }
    // every engine's points run left to right with load on both maps
    for e in &at {
        for li in 1..5 {
            assert!(e[li][1] > e[li - 1][1] && e[li][4] > e[li - 1][4]);
        }
    }
}

fn tool(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_spool-turbo"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp(name: &str, text: &str) -> String {
    let dir = std::env::temp_dir().join(format!("spool-turbo-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

#[test]
fn malformed_data_gives_errors_naming_the_row() {
    let (m, t) = shipped();
    let good = compressor_csv(&m, D_C);
    let lines: Vec<&str> = good.lines().collect();
    // missing column
    let p = temp("nocol.csv", &good.replace(",efficiency\n", ",eff\n"));
    let (ok, _, err) = tool(&["normalize", "--compressor", &p, "--diameter", "0.189"]);
    assert!(
        !ok && err.contains("header (line 1)") && err.contains("missing column for the efficiency"),
        "{err}"
    );
    // NaN in row 5
    let mut bad: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    bad[5] = bad[5].replacen(',', ",NaN,", 1);
    bad[5] = {
        let f: Vec<&str> = bad[5].split(',').collect();
        format!("{},{},{},{}", f[0], "NaN", f[2], f[3])
    };
    let p = temp("nan.csv", &(bad.join("\n") + "\n"));
    let (ok, _, err) = tool(&["normalize", "--compressor", &p, "--diameter", "0.189"]);
    assert!(
        !ok && err.contains("row 5 (line 6)") && err.contains("NaN"),
        "{err}"
    );
    // not a number
    let mut bad: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    bad[3] = bad[3].replacen(',', ",abc,", 1);
    let p = temp("text.csv", &(bad.join("\n") + "\n"));
    let (ok, _, err) = tool(&["normalize", "--compressor", &p, "--diameter", "0.189"]);
    assert!(!ok && err.contains("row 3 (line 4)"), "{err}");
    // non-monotonic speed line: row 7's flow raised above row 6's
    let mut bad: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
    let f6: Vec<String> = bad[6].split(',').map(String::from).collect();
    let mut f7: Vec<String> = bad[7].split(',').map(String::from).collect();
    let m6: f64 = f6[2].parse().unwrap();
    f7[2] = format!("{:.8e}", m6 * 1.05);
    bad[7] = f7.join(",");
    let p = temp("mono.csv", &(bad.join("\n") + "\n"));
    let (ok, _, err) = tool(&["normalize", "--compressor", &p, "--diameter", "0.189"]);
    assert!(
        !ok && err.contains("row 7 (line 8)") && err.contains("not monotonic"),
        "{err}"
    );
    // turbine: efficiency as a percentage without the unit
    let tgood = turbine_csv(&t, D_T);
    let mut bad: Vec<String> = tgood.lines().map(String::from).collect();
    let mut f: Vec<String> = bad[2].split(',').map(String::from).collect();
    f[3] = "76.5".into();
    bad[2] = f.join(",");
    let p = temp("pct.csv", &(bad.join("\n") + "\n"));
    let (ok, _, err) = tool(&["normalize", "--turbine", &p, "--diameter", "0.177"]);
    assert!(
        !ok && err.contains("row 2 (line 3)") && err.contains("efficiency"),
        "{err}"
    );
    // a good file works end to end and writes a map the engines read
    let p = temp("good.csv", &good);
    let out = temp("map.json", "");
    let (ok, so, err) = tool(&[
        "normalize",
        "--compressor",
        &p,
        "--diameter",
        "0.189",
        "--out",
        &out,
    ]);
    assert!(ok, "{err}");
    assert!(
        so.contains("flow coeff.") && so.contains("interpolation within"),
        "{so}"
    );
    CompressorMap::from_json("map.json", &std::fs::read_to_string(&out).unwrap()).unwrap();
    // size --json prints the two diameters
    let (ok, so, err) = tool(&[
        "size",
        "--power-kw",
        "1470",
        "--displacement-l",
        "50.3",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&so).unwrap();
    assert!(v["compressor_diameter_m"].as_f64().unwrap() > 0.05);
    assert!(v["turbine_diameter_m"].as_f64().unwrap() > 0.05);
    // bad options are named
    let (ok, _, err) = tool(&["size", "--power-kw", "nan", "--displacement-l", "50.3"]);
    assert!(!ok && err.contains("--power-kw"), "{err}");
    let (ok, _, err) = tool(&[
        "size",
        "--power-kw",
        "1470",
        "--displacement-l",
        "50.3",
        "--afr-typo",
        "3",
    ]);
    assert!(!ok && err.contains("unknown option --afr-typo"), "{err}");
}

/// A fitted surface, f(row, c0).
type Surface<'a> = &'a dyn Fn(f64, f64) -> f64;

/// Largest |map - form| over a grid of the data's span (rows `r`, c0 `c`):
/// relative to max(|form|, 10 % of its largest value) for the flow, absolute
/// for the efficiency.
fn span_error(
    map: (&Table2D, &Table2D),
    form: (Surface, Surface),
    r: (f64, f64),
    c: (f64, f64),
) -> (f64, f64) {
    let grid = |(lo, hi): (f64, f64)| (0..=40).map(move |i| lo + (hi - lo) * i as f64 / 40.0);
    let scale = grid(r)
        .flat_map(|x| grid(c).map(move |c0| (x, c0)))
        .fold(0.0f64, |a, (x, c0)| a.max(form.0(x, c0).abs()));
    let (mut flow, mut eta) = (0.0f64, 0.0f64);
    for x in grid(r) {
        for c0 in grid(c) {
            let f = form.0(x, c0);
            flow = flow.max((map.0.eval(x, c0) - f).abs() / f.abs().max(0.1 * scale));
            eta = eta.max((map.1.eval(x, c0) - form.1(x, c0)).abs());
        }
    }
    (flow, eta)
}

/// The tip Mach numbers of the first and last speed lines of the data.
fn c0_span(lines: &[norm::SpeedLine], d: f64, gas: &GasProperties) -> (f64, f64) {
    let c0 = |l: &norm::SpeedLine| norm::tip_mach(l.speed, d, gas);
    (c0(&lines[0]), c0(&lines[lines.len() - 1]))
}

#[test]
fn example_data_are_the_generator_output_and_give_back_their_forms() {
    use spool_turbo::synthetic as syn;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap();
    let (cf, tf) = (
        syn::compressor_form().unwrap(),
        syn::turbine_form().unwrap(),
    );
    let (ctext, ttext) = (read("compressor_example.csv"), read("turbine_example.csv"));
    assert_eq!(
        ctext,
        syn::compressor_csv(&cf),
        "compressor_example.csv is stale: cargo run -p spool-turbo --example make_example_data"
    );
    assert_eq!(ttext, syn::turbine_csv(&tf), "turbine_example.csv is stale");

    let referred = Referred {
        temperature: Some(syn::T_REF),
        pressure: Some(syn::P_REF * 1e3),
    };
    let pts = norm::parse_csv("c", &ctext, Device::Compressor, referred).unwrap();
    let lines = norm::speed_lines("c", &pts, Device::Compressor).unwrap();
    let opts = NormalizeOptions::new(Device::Compressor, syn::COMPRESSOR_DIAMETER);
    let n = norm::normalize_compressor("c", &lines, &opts).unwrap();
    let c_span = c0_span(&lines, syn::COMPRESSOR_DIAMETER, &GasProperties::AIR);
    let (flow, eta) = span_error(
        (&n.map.flow, &n.map.efficiency),
        (&|x, c| cf.flow(x, c), &|x, c| cf.efficiency(x, c)),
        (0.1, 58.0 / 59.0),
        c_span,
    );
    let surge = (n.form.surge(c_span.1) / cf.surge(c_span.1) - 1.0).abs();
    println!("compressor example: flow {flow:.4}, efficiency {eta:.4}, surge PR {surge:.5}");
    // the map's own interpolation tolerance is 1 %; the data are rounded to 4
    // digits and the efficiency to 0.1 point
    assert!(flow < 0.01 && eta < 0.005 && surge < 1e-3);

    let pts = norm::parse_csv("t", &ttext, Device::Turbine, Referred::default()).unwrap();
    let lines = norm::speed_lines("t", &pts, Device::Turbine).unwrap();
    let opts = NormalizeOptions::new(Device::Turbine, syn::TURBINE_DIAMETER);
    let n = norm::normalize_turbine("t", &lines, &opts).unwrap();
    let c_span = c0_span(&lines, syn::TURBINE_DIAMETER, &GasProperties::EXHAUST);
    let (flow, eta) = span_error(
        (&n.map.flow, &n.map.efficiency),
        (&|er, c| tf.flow(er, c), &|er, c| tf.efficiency(er, c)),
        (1.2, 4.0),
        c_span,
    );
    println!("turbine example: flow {flow:.4}, efficiency {eta:.4}");
    assert!(flow < 0.01 && eta < 0.005);
}

/// The example file with `edit` applied to its data rows (0 = the first).
fn damaged_example(edit: impl Fn(&mut Vec<String>)) -> String {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let text = std::fs::read_to_string(dir.join("compressor_example.csv")).unwrap();
    let (comments, rest): (Vec<&str>, Vec<&str>) = text.lines().partition(|l| l.starts_with('#'));
    let mut rows: Vec<String> = rest.iter().map(|s| s.to_string()).collect();
    edit(&mut rows);
    comments.join("\n") + "\n" + &rows.join("\n") + "\n"
}

#[test]
fn fit_failures_name_the_rows_and_the_range() {
    let referred = Referred {
        temperature: Some(298.0),
        pressure: Some(100e3),
    };
    let fails = |text: &str| {
        let pts = norm::parse_csv("c.csv", text, Device::Compressor, referred)?;
        let lines = norm::speed_lines("c.csv", &pts, Device::Compressor)?;
        let opts = NormalizeOptions::new(Device::Compressor, 0.189);
        norm::normalize_compressor("c.csv", &lines, &opts).map(|_| ())
    };
    // rows[0] is the header; data row k is rows[k], on line k + 5 (4 comment lines)
    let negative = damaged_example(|r| {
        let mut f: Vec<&str> = r[3].split(',').collect();
        f[2] = "-1.1411";
        r[3] = f.join(",");
    });
    let e = fails(&negative).unwrap_err().to_string();
    assert!(
        e.contains("row 3 (line 8)")
            && e.contains("corrected mass flow (column 3, `corrected_mass_flow`) is -1.1411")
            && e.contains("expected above 0"),
        "{e}"
    );
    // a typo in one row's speed splits off a speed line of one point
    let split = damaged_example(|r| r[10] = r[10].replacen("24000", "24500", 1));
    let e = fails(&split).unwrap_err().to_string();
    assert!(
        e.contains("row 10 (line 15)") && e.contains("1 point(s)") && e.contains("at least 3"),
        "{e}"
    );
    // a speed in rpm read as rpm/sqrt(K) puts the wheel above Mach 2
    let unitless = damaged_example(|r| r[0] = r[0].replace(" [rpm]", ""));
    let e = fails(&unitless).unwrap_err().to_string();
    assert!(
        e.contains("row 1 (line 6)") && e.contains("expected below 4") && e.contains("[rpm]"),
        "{e}"
    );
    // kg/s read as kg*sqrt(K)/(s*Pa): far above choked flow through the wheel
    let flow = damaged_example(|r| r[0] = r[0].replace(" [kg/s]", ""));
    let e = fails(&flow).unwrap_err().to_string();
    assert!(
        e.contains("row 1 (line 6)") && e.contains("flow coefficient") && e.contains("[kg/s]"),
        "{e}"
    );
}
