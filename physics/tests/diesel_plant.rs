//! Validation of the diesel plant and its components (SPEC section 5 items 1,
//! 2 and 6; issues 3 and 6).
#[path = "engine_common/mod.rs"]
mod common;
use common::checks::{assert_at_rest, assert_finite_rates, wild_states};
use common::corners::*;
use common::*;
use spool_physics::engine::components::combustion::SpeedCurve;
use spool_physics::engine::components::compressor::CompressorMap;
use spool_physics::engine::components::governor::GainSchedule;
use spool_physics::engine::components::turbine::TurbineMap;
use spool_physics::engine::diesel::*;
use spool_units::NEWTON_METRE;

use spool_units::W_PER_HP as HP;

fn qsk50() -> DieselPlant {
    DieselPlant::qsk50().unwrap()
}

fn steady(p: &DieselPlant, rpm: f64, load: f64) -> (Vec<f64>, DieselInputs, DieselOutputs) {
    let inp = p.inputs(rpm * RPM, load);
    let y = p.steady_state(&inp).unwrap_or_else(|e| panic!("{e}"));
    let o = p.outputs(&y, &inp);
    (y, inp, o)
}

// ------------------------------------------------------------ maps (chapter 5)

#[test]
fn turbo_map_corners_match_tables_8_1_to_8_5() {
    let m = DieselMaps::shipped().unwrap();
    let mut worst = [0.0f64; 5];
    for (k, c0) in SURGE_C0.iter().enumerate() {
        worst[0] = worst[0].max((m.compressor.surge.eval(*c0) - SURGE_PR[k]).abs());
    }
    for (i, x) in C_PIDX.iter().enumerate() {
        for (j, c0) in C_C0.iter().enumerate() {
            worst[1] = worst[1].max((m.compressor.flow.eval(*x, *c0) - C_PHI[i][j]).abs());
            worst[2] = worst[2].max((m.compressor.efficiency.eval(*x, *c0) - C_ETA[i][j]).abs());
        }
    }
    for (i, er) in T_ER.iter().enumerate() {
        for (j, c0) in T_C0.iter().enumerate() {
            worst[3] = worst[3].max((m.turbine.flow.eval(*er, *c0) - T_PHI[i][j]).abs());
            worst[4] = worst[4].max((m.turbine.efficiency.eval(*er, *c0) - T_ETA[i][j]).abs());
        }
    }
    println!(
        "max |map - printed|: surge {:.5}, comp phi {:.5}, comp eta {:.5}, turb phi {:.5}, turb eta {:.5}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    // tolerances: about 1 % of each quantity's range (phi_C up to 0.25, phi_T up to 0.098)
    assert!(worst[0] < 0.002, "surge line");
    assert!(worst[1] < 0.0015, "compressor flow coefficient");
    assert!(worst[2] < 0.01, "compressor efficiency");
    assert!(worst[3] < 0.001, "turbine flow coefficient");
    assert!(worst[4] < 0.005, "turbine efficiency");
}

#[test]
fn compressor_flow_rolls_off_to_zero_at_surge_and_is_defined_everywhere() {
    let m = DieselMaps::shipped().unwrap();
    for c0 in [0.0, 0.3, 1.0, 1.8, 2.5, 2.79, 5.0] {
        assert_eq!(m.compressor.flow.eval(1.0, c0), 0.0);
        assert_eq!(
            m.compressor.flow.eval(1.7, c0),
            0.0,
            "above surge: clamped to the surge row"
        );
        let mut prev = f64::INFINITY;
        for k in 0..=100 {
            let x = k as f64 / 100.0;
            let phi = m.compressor.flow.eval(x, c0);
            assert!(
                phi.is_finite() && phi >= 0.0 && phi <= prev + 1e-12,
                "flow falls monotonically to surge"
            );
            prev = phi;
        }
    }
    // efficiency peak in the modeling notes' range 0.74-0.79; turbine 0.71-0.82
    assert!((0.74..=0.80).contains(&m.compressor.efficiency.max_value()));
    assert!((0.71..=0.82).contains(&m.turbine.efficiency.max_value()));
}

#[test]
fn map_errors_name_file_and_field() {
    let good = include_str!("/work/main/fmu-engine/resources/compressor_map.json");
    let e = CompressorMap::from_json("compressor_map.json", "{ not json").unwrap_err();
    assert_eq!(e.file, "compressor_map.json");
    assert!(e.to_string().contains("compressor_map.json"));
    let bad = good.replacen("\"p_idx\"", "\"p_index\"", 1);
    let e = CompressorMap::from_json("compressor_map.json", &bad).unwrap_err();
    assert_eq!(e.field, "p_idx.values", "{e}");
    // NaN is not JSON; a string in a number's place is caught as not finite
    let t = include_str!("/work/main/fmu-engine/resources/turbine_map.json");
    let bad = t.replacen("\"values\": [\n   1.0,", "\"values\": [\n   \"NaN\",", 1);
    assert_ne!(bad, t);
    let e = TurbineMap::from_json("turbine_map.json", &bad).unwrap_err();
    assert!(
        e.field == "expansion_ratio.values" && e.message.contains("finite"),
        "{e}"
    );
    // non-monotonic axis
    let curve = r#"{"kind":"curve","speed":{"unit":"rpm","values":[600,800,700]},"values":{"unit":"N.m","data":[1,2,3]}}"#;
    let e = SpeedCurve::from_json("max_torque.json", curve, NEWTON_METRE, 0.0, 1e9).unwrap_err();
    assert!(e.message.contains("strictly increasing"), "{e}");
    // wrong sizes
    let curve = r#"{"kind":"curve","speed":{"unit":"rpm","values":[600,800]},"values":{"unit":"N.m","data":[1,2,3]}}"#;
    assert!(SpeedCurve::from_json("max_torque.json", curve, NEWTON_METRE, 0.0, 1e9).is_err());
    // unknown unit
    let curve = r#"{"kind":"curve","speed":{"unit":"rps","values":[600,800]},"values":{"unit":"N.m","data":[1,2]}}"#;
    let e = SpeedCurve::from_json("max_torque.json", curve, NEWTON_METRE, 0.0, 1e9).unwrap_err();
    assert_eq!(e.field, "speed.unit");
    // gain schedule without integral action
    let g = r#"{"kind":"gain_schedule","load":{"values":[0,1]},"kp":{"values":[1,1]},"ki":{"values":[0,0]},"kd":{"values":[0,0]}}"#;
    assert_eq!(
        GainSchedule::from_json("gain_schedule.json", g)
            .unwrap_err()
            .field,
        "ki.values"
    );
    // a missing file is reported by name
    let e = DieselMaps::load(|n| {
        if n == "turbine_map.json" {
            Err("no such file".into())
        } else {
            Ok(String::new())
        }
    })
    .unwrap_err();
    assert_eq!(e.file, "compressor_map.json"); // the first file read, empty: not JSON
    let e = DieselMaps::load(|n| {
        if n == "compressor_map.json" {
            Ok(good.to_string())
        } else {
            Err("no such file".into())
        }
    })
    .unwrap_err();
    assert_eq!(e.file, "turbine_map.json");
    assert!(e.message.contains("no such file"));
}

// ------------------------------------------------------- steady state (SPEC 5.1)

#[test]
fn rated_power_and_peak_torque_within_5_percent() {
    let p = qsk50();
    // 2500 hp at 1900 rpm
    let w = 1900.0 * RPM;
    let rated = 2500.0 * HP / w;
    let (_, _, o) = steady(&p, 1900.0, 0.97 * rated);
    assert!(!o.fuel_limited);
    assert!(
        p.steady_state(&p.inputs(w, 1.03 * rated)).is_err(),
        "the engine must not make 3 % over rated"
    );
    let (_, _, o) = steady(&p, 1900.0, p.max_torque(w) * 0.999);
    println!(
        "1900 rpm: max brake power {:.0} hp (2500)",
        o.mechanical_power / HP
    );
    assert!((o.mechanical_power / HP / 2500.0 - 1.0).abs() < 0.05);
    // 7081 lb-ft at 1500 rpm
    let w = 1500.0 * RPM;
    let peak = 7081.0 * LBFT;
    steady(&p, 1500.0, 0.97 * peak);
    assert!(p.steady_state(&p.inputs(w, 1.03 * peak)).is_err());
    let (_, _, o) = steady(&p, 1500.0, p.max_torque(w) * 0.999);
    println!(
        "1500 rpm: max brake torque {:.0} lb-ft (7081)",
        o.brake_torque / LBFT
    );
    assert!((o.brake_torque / LBFT / 7081.0 - 1.0).abs() < 0.05);
}

#[test]
fn brake_efficiency_matches_qsk50_bsfc_at_1800_rpm() {
    let p = qsk50();
    let w = 1800.0 * RPM;
    // QSK50-G4 BSFC 0.211 / 0.224 / 0.245 / 0.275 kg/kWh at 100 / 75 / 50 / 25 % load, LHV 42.8 MJ/kg
    for (load, bsfc) in [(0.999, 0.211), (0.75, 0.224), (0.5, 0.245), (0.25, 0.275)] {
        let (_, _, o) = steady(&p, 1800.0, load * p.max_torque(w));
        let eff = o.mechanical_power / (o.fuel_mass_flow * 42.8e6);
        let target = 3.6e6 / (bsfc * 42.8e6);
        println!(
            "1800 rpm {:>3.0} %: brake efficiency {:.3} (QSK50 {:.3}), BSFC {:.3} kg/kWh",
            load * 100.0,
            eff,
            target,
            3.6e6 / (eff * 42.8e6)
        );
        assert!(
            (eff - target).abs() < 0.03,
            "load {load}: {eff} vs {target}"
        );
    }
}

#[test]
fn full_load_operating_point_is_plausible_for_a_50_l_two_stage_engine() {
    let p = qsk50();
    let (_, _, o) = steady(&p, 1900.0, 0.999 * p.max_torque(1900.0 * RPM));
    let bar = 1e5;
    println!("{o:#?}");
    assert!(
        (3.0 * bar..4.5 * bar).contains(&o.intake_manifold_pressure),
        "boost"
    );
    assert!(
        (1.8 * bar..2.8 * bar).contains(&o.compressor_interstage_pressure),
        "interstage"
    );
    assert!(
        o.exhaust_manifold_pressure > o.turbine_interstage_pressure
            && o.turbine_interstage_pressure > p.params().ambient.pressure
    );
    assert!((700.0..950.0).contains(&o.exhaust_manifold_temperature));
    assert!((380.0..470.0).contains(&o.compressor_interstage_temperature));
    assert!((2.2..3.4).contains(&o.air_mass_flow), "air flow kg/s");
    assert!((0.09..0.13).contains(&o.fuel_mass_flow), "fuel kg/s");
    assert!((20.0..32.0).contains(&o.air_fuel_ratio));
    for w in [o.turbo_speed, o.turbo_speed_lp] {
        assert!(
            (30_000.0..90_000.0).contains(&(w / RPM)),
            "rotor speed {} rpm",
            w / RPM
        );
    }
    for x in [o.hp_compressor.p_idx, o.lp_compressor.p_idx] {
        assert!(
            x > 0.3 && x < 0.95,
            "compressors off surge and off choke: P_idx {x}"
        );
    }
}

/// The air path at part load (issue 11): a large two-stage genset diesel's
/// boost rises from little at light load to its full value at full load, so
/// a ramp from light load starts with the turbochargers slow and the air
/// short of what the final fuel needs.
#[test]
fn part_load_boost_rises_from_little_at_light_load() {
    let p = qsk50();
    let amb = p.params().ambient.pressure;
    let tmax = p.max_torque(1800.0 * RPM);
    let mut gauge = vec![];
    let mut afr = vec![];
    for frac in [0.1, 0.3, 0.53, 0.75, 0.999] {
        let (_, _, o) = steady(&p, 1800.0, frac * tmax);
        gauge.push(o.intake_manifold_pressure - amb);
        afr.push(o.air_fuel_ratio);
    }
    println!("1800 rpm, 10-100 % load: gauge boost {gauge:.0?} Pa, AFR {afr:.1?}");
    assert!(
        gauge.windows(2).all(|w| w[1] > w[0]),
        "boost rises with load"
    );
    assert!(
        gauge[0] < 0.25 * gauge[4],
        "light-load boost is a small part of the full-load boost"
    );
    // the air at 10 % load cannot burn the 53 % fuel at the smoke limit
    let (_, _, light) = steady(&p, 1800.0, 0.1 * tmax);
    let (_, _, mid) = steady(&p, 1800.0, 0.53 * tmax);
    assert!(light.air_mass_flow / p.params().afr_min < 0.75 * mid.fuel_mass_flow);
}

#[test]
fn mass_and_power_balances_close_at_steady_state() {
    for stages in [2, 1] {
        let p =
            DieselPlant::new(one_stage_or_default(stages), DieselMaps::shipped().unwrap()).unwrap();
        // Both carry these; one stage is smoke-limited at part load below
        // 1700 rpm (see `one_stage_or_default`), two only below 1500 rpm.
        let mut points = vec![
            (1800.0, 0.1),
            (1800.0, 0.5),
            (1800.0, 0.9),
            (1200.0, 0.3),
            (1900.0, 0.3),
        ];
        if stages == 2 {
            points.extend([(1500.0, 0.6), (1500.0, 1.0)]);
        }
        for (rpm, frac) in points {
            let frac = frac * 0.999;
            let (y, inp, o) = steady(&p, rpm, frac * p.max_torque(rpm * RPM));
            let mut dy = vec![0.0; p.dim()];
            p.rhs(&y, &inp, &mut dy);
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-9);
            // intake path: every compressor passes the cylinders' air
            assert!(rel(o.hp_compressor.mass_flow, o.air_mass_flow) < 1e-6);
            if stages == 2 {
                assert!(rel(o.lp_compressor.mass_flow, o.air_mass_flow) < 1e-6);
                assert!(rel(o.lp_turbine.mass_flow, o.exhaust_mass_flow) < 1e-6);
                assert!(
                    rel(o.lp_turbine.power, o.lp_compressor.power) < 1e-6,
                    "LP rotor power balance"
                );
            }
            assert!(rel(o.hp_turbine.mass_flow, o.exhaust_mass_flow) < 1e-6);
            assert!(
                rel(o.hp_turbine.power, o.hp_compressor.power) < 1e-6,
                "HP rotor power balance"
            );
            assert!(rel(o.exhaust_mass_flow, o.air_mass_flow + o.fuel_mass_flow) < 1e-12);
            // governor: at the setpoint, integrator = fuel, load met
            assert!(rel(o.engine_speed, rpm * RPM) < 1e-9);
            assert!(rel(o.brake_torque, inp.load_torque) < 1e-6);
            assert!(rel(y[p.layout().x_i], o.fuel_mass_flow) < 1e-6);
            let at = format!("{stages} stages, {rpm} rpm {frac}");
            assert_at_rest(&dy, p.state_nominal(), p.state_names(), 1e-8, &at);
        }
    }
}

#[test]
fn infeasible_load_errors_name_the_load_and_the_maximum() {
    let p = qsk50();
    let w = 1800.0 * RPM;
    let e = p.steady_state(&p.inputs(w, 12_000.0)).unwrap_err();
    let msg = e.to_string();
    println!("{msg}");
    assert!(
        msg.contains("12000 N.m") && msg.contains("9491 N.m") && msg.contains("7000 lb-ft"),
        "{msg}"
    );
    assert!(matches!(
        p.steady_state(&p.inputs(f64::NAN, 100.0)),
        Err(SteadyStateError::InvalidInput { .. })
    ));
    assert!(matches!(
        p.steady_state(&p.inputs(w, f64::INFINITY)),
        Err(SteadyStateError::InvalidInput { .. })
    ));
    assert!(
        p.steady_state(&p.inputs(w, -5000.0)).is_err(),
        "needs motoring"
    );
}

/// The defaults, with the smoke limit of a one-stage engine when `stages` is
/// 1 (see `DieselParams::single`: one stage cannot reach the two-stage boost).
fn one_stage_or_default(stages: u32) -> DieselParams {
    DieselParams {
        turbo_stages: stages,
        afr_min: if stages == 1 {
            DieselParams::ONE_STAGE_AFR_MIN
        } else {
            DieselParams::default().afr_min
        },
        ..Default::default()
    }
}

#[test]
fn one_stage_engine_reaches_a_plausible_steady_state() {
    let params = one_stage_or_default(1);
    let p = DieselPlant::new(params, DieselMaps::shipped().unwrap()).unwrap();
    assert_eq!(p.dim(), 8);
    let (_, _, o) = steady(&p, 1800.0, 0.9 * p.max_torque(1800.0 * RPM));
    println!(
        "one stage, 1800 rpm 90 %: p2 {:.2} bar, p3 {:.2} bar, AFR {:.1}, turbo {:.0} rpm",
        o.intake_manifold_pressure / 1e5,
        o.exhaust_manifold_pressure / 1e5,
        o.air_fuel_ratio,
        o.turbo_speed / RPM
    );
    assert_eq!(o.turbo_speed_lp, 0.0);
    assert!(o.intake_manifold_pressure > 2.0e5 && o.air_fuel_ratio > 18.0);
}

// ---------------------------------------------------------------- robustness

#[test]
fn rhs_is_finite_for_any_finite_state() {
    let p = qsk50();
    let (y0, inp, _) = steady(&p, 1800.0, 3000.0);
    let mut dy = vec![0.0; p.dim()];
    for y in wild_states(&y0, 20_000) {
        p.rhs(&y, &inp, &mut dy);
        let o = p.outputs(&y, &inp);
        assert_finite_rates(&dy, &y);
        assert!(
            o.brake_torque.is_finite()
                && o.air_fuel_ratio.is_finite()
                && o.load_fraction.is_finite()
        );
    }
}

// ------------------------------------------------------------ transients (SPEC 5.2)

#[test]
fn twenty_percent_ramp_dips_a_few_percent_and_recovers() {
    let p = qsk50();
    let r = ramp(
        &p,
        1800.0,
        0.10 * 7000.0 * LBFT,
        0.30 * 7000.0 * LBFT,
        833.0 * LBFT,
        16.0,
        1e-4,
    );
    println!(
        "10 -> 30 %: dev {:.2} %, recovery {:?} s",
        r.max_dev_pct, r.recovery_s
    );
    assert!(!r.stalled);
    assert!(r.max_dev_pct > 1.0 && r.max_dev_pct < 10.0);
    assert!(r.recovery_s.is_some());
}

#[test]
fn a_huge_fast_step_stalls_the_engine_through_the_smoke_limit() {
    let p = qsk50();
    // 10 % to 95 % of 7000 lb-ft in 0.1 s
    let r = ramp(
        &p,
        1800.0,
        0.10 * 7000.0 * LBFT,
        0.95 * 7000.0 * LBFT,
        60_000.0 * LBFT,
        20.0,
        1e-4,
    );
    println!(
        "10 -> 95 % step: stalled {}, min {:.0} rpm, smoke-limited {:.2} s",
        r.stalled, r.min_rpm, r.smoke_time_s
    );
    assert!(r.stalled);
    assert!(r.smoke_time_s > 0.1, "the smoke limit cut the fuel");
}

#[test]
fn table_2_6_ramps() {
    let p = qsk50();
    let mut rows = vec![];
    for (a, b, d, rec) in [
        (0.10, 0.31, 5.5, 6.7),
        (0.31, 0.53, 3.6, 4.6),
        (0.53, 0.74, 2.9, 4.5),
    ] {
        let r = ramp(
            &p,
            1800.0,
            a * 7000.0 * LBFT,
            b * 7000.0 * LBFT,
            833.0 * LBFT,
            18.0,
            1e-4,
        );
        println!(
            "{:.0} -> {:.0} %: deviation {:.2} % (experiment {d}), recovery {:.2} s (experiment {rec}), smoke-limited {:.2} s, min AFR {:.1}",
            a * 100.0,
            b * 100.0,
            r.max_dev_pct,
            r.recovery_s.unwrap_or(f64::NAN),
            r.smoke_time_s,
            r.min_afr
        );
        assert!(!r.stalled);
        assert_eq!(
            r.smoke_time_s, 0.0,
            "section 2.1.2: these ramps stay clear of the smoke limit"
        );
        rows.push((r.max_dev_pct, r.recovery_s.unwrap_or(f64::INFINITY), d, rec));
    }
    for (dev, rec, d, r) in rows {
        assert!((dev - d).abs() <= 1.0, "deviation {dev} vs {d}");
        assert!((rec - r).abs() <= 2.0, "recovery {rec} vs {r}");
    }
}

/// Every load from 0 to the maximum at 600-2000 rpm, one and two stages,
/// has a steady state (section 4 of the SPEC: steady start at any feasible
/// input).
#[test]
fn steady_state_exists_over_the_whole_load_and_speed_range() {
    let mut failures = vec![];
    let mut count = 0;
    let mut smoke_refused = vec![];
    for stages in [2, 1] {
        let p =
            DieselPlant::new(one_stage_or_default(stages), DieselMaps::shipped().unwrap()).unwrap();
        let mut loads: Vec<(f64, f64)> = vec![(1800.0, 531.0)];
        for rpm in (600..=2000).step_by(100) {
            let tmax = p.max_torque(rpm as f64 * RPM);
            for k in 0..=20 {
                loads.push((rpm as f64, 0.999 * tmax * k as f64 / 20.0));
            }
        }
        for (rpm, load) in loads {
            count += 1;
            let inp = p.inputs(rpm * RPM, load);
            match p.steady_state(&inp) {
                Ok(y) => {
                    let o = p.outputs(&y, &inp);
                    assert!((o.brake_torque - load).abs() < 1e-3 * load.max(100.0));
                }
                Err(SteadyStateError::InfeasibleLoad { reason, .. })
                    if reason.contains("smoke") || reason.contains("maximum-fueling") =>
                {
                    // the smoke limit binds where the boost is low for the
                    // fuel: part load below 1500 rpm with two stages (the
                    // lug region), near the maximum at low speed with one:
                    // explained, not a solver failure
                    smoke_refused.push((stages, rpm, load / p.max_torque(rpm * RPM)));
                }
                Err(e) => failures.push(format!("{stages} stages: {e}")),
            }
        }
    }
    println!(
        "{count} operating points, {} failures, {} refused at the smoke limit: {smoke_refused:.2?}",
        failures.len(),
        smoke_refused.len()
    );
    assert!(failures.is_empty(), "{failures:#?}");
    // The speeds a genset and a frac driveline run at carry every load.
    assert!(
        smoke_refused
            .iter()
            .all(|&(stages, rpm, _)| stages == 1 || rpm < 1500.0),
        "two stages refuse no load at 1500-2000 rpm"
    );
}
