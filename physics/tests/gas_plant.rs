//! Validation of the gas engine plant (SPEC section 5 item 4; issue 4).
#[path = "engine_common/mod.rs"]
mod common;
use common::checks::{assert_at_rest, assert_finite_rates, wild_states};
use common::{LBFT, RAMP_START, RPM, Rk4, SpeedWatch, ramp_load};
use spool_numerics::steady::{FreeStates, least_damped_mode};
use spool_physics::engine::gas::*;

fn qsk60g() -> GasPlant {
    GasPlant::qsk60g().unwrap()
}

/// What a ramp did.
#[derive(Debug, Clone, Copy)]
pub struct GasRamp {
    pub min_rpm: f64,
    pub t_min_s: f64,
    pub max_dev_pct: f64,
    pub recovery_s: Option<f64>,
    pub stalled: bool,
    /// Time from the ramp start to the stall (speed below the stall speed).
    pub stall_s: Option<f64>,
    /// Time from the ramp start the throttle first reached wide open.
    pub wot_s: Option<f64>,
    /// Smallest p1 - p2 while wide open, Pa.
    pub min_dp_wot: f64,
    /// Peak rotor speed and the rotor speed at the end (or the stall), rad/s.
    pub peak_turbo: f64,
    pub end_turbo: f64,
    pub min_afr: f64,
    pub max_afr: f64,
}

/// Fixed-step RK4 at `h` from the steady state at `from` N.m; the load ramps
/// to `to` at `rate` N.m/s from t = 1 s. Stops at the stall.
pub fn ramp(p: &GasPlant, rpm: f64, from: f64, to: f64, rate: f64, t_end: f64, h: f64) -> GasRamp {
    let w_set = rpm * RPM;
    let inp = p.inputs(w_set, from);
    let mut y = p.steady_state(&inp).unwrap_or_else(|e| panic!("{e}"));
    let n = p.dim();
    let mut rk4 = Rk4::new(n);
    let load_at = ramp_load(from, to, rate);
    let steps = (t_end / h).round() as usize;
    let mut r = GasRamp {
        min_rpm: f64::INFINITY,
        t_min_s: 0.0,
        max_dev_pct: 0.0,
        recovery_s: None,
        stalled: false,
        stall_s: None,
        wot_s: None,
        min_dp_wot: f64::INFINITY,
        peak_turbo: 0.0,
        end_turbo: 0.0,
        min_afr: f64::INFINITY,
        max_afr: 0.0,
    };
    let mut watch = SpeedWatch::new(w_set);
    let at = |l: f64| p.inputs(w_set, l);
    let trace = std::env::var("TRACE").is_ok();
    for k in 0..steps {
        let t = k as f64 * h;
        let (i1, i2, i4) = (at(load_at(t)), at(load_at(t + 0.5 * h)), at(load_at(t + h)));
        rk4.step(|y, i, dy| p.rhs(y, i, dy), (&i1, &i2, &i4), &mut y, h);
        let tn = t + h;
        assert!(
            y.iter().all(|v| v.is_finite()),
            "state not finite at t = {tn}"
        );
        let o = p.outputs(&y, &i4);
        let w = o.engine_speed;
        if trace && k % (0.25 / h).round() as usize == 0 {
            println!(
                "t {:5.2} rpm {:6.0} load {:4.2} x {:.3} wg {:.3} p1 {:.3} p2 {:.3} p3 {:.3} turbo {:6.0} rpm",
                tn - RAMP_START,
                w / RPM,
                load_at(tn) / p.max_torque(w_set),
                o.throttle_position,
                o.wastegate_position,
                o.compressor_outlet_pressure / 1e5,
                o.intake_manifold_pressure / 1e5,
                o.exhaust_manifold_pressure / 1e5,
                o.turbo_speed / RPM
            );
        }
        if w / RPM < r.min_rpm {
            r.min_rpm = w / RPM;
            r.t_min_s = tn - RAMP_START;
        }
        r.peak_turbo = r.peak_turbo.max(o.turbo_speed);
        r.end_turbo = o.turbo_speed;
        if tn >= RAMP_START {
            watch.record(tn, w);
            if o.throttle_wide_open {
                r.wot_s.get_or_insert(tn - RAMP_START);
                r.min_dp_wot = r
                    .min_dp_wot
                    .min(o.compressor_outlet_pressure - o.intake_manifold_pressure);
            }
            r.min_afr = r.min_afr.min(o.air_fuel_ratio);
            r.max_afr = r.max_afr.max(o.air_fuel_ratio);
        }
        if w < p.params().stall_speed {
            r.stalled = true;
            r.stall_s = Some(tn - RAMP_START);
            break;
        }
    }
    r.max_dev_pct = watch.max_dev_pct();
    if !r.stalled {
        r.recovery_s = watch.recovery(t_end);
    }
    r
}

fn pct(p: &GasPlant, x: f64) -> f64 {
    x * p.max_torque(1800.0 * RPM)
}

fn steady(p: &GasPlant, rpm: f64, load: f64) -> (Vec<f64>, GasInputs, GasOutputs) {
    let inp = p.inputs(rpm * RPM, load);
    let y = p.steady_state(&inp).unwrap_or_else(|e| panic!("{e}"));
    let o = p.outputs(&y, &inp);
    (y, inp, o)
}

const RATE: f64 = 833.0 * LBFT; // N.m/s, section 3.2

// ------------------------------------------------------- steady state (3.2)

/// QSK60G data used (modeling notes): 1456 kWm at 1800 rpm, intake air
/// 2.39 kg/s and fuel energy 4021 kW (LHV) at full load; part-load brake
/// efficiency from the 1349 kWm rating's curve (38.0 / 37.6 / 36.8 / 34.8 %)
/// scaled to the 1456 kWm rating's 36.2 %. Fuel mass = fuel energy / LHV
/// (46.3 MJ/kg, `GasParams::lhv`), air = AFR 27.5 x fuel below full load.
fn qsk60g_data(load: f64) -> (f64, f64) {
    let eff_1349 = |l: f64| match l {
        l if l >= 0.99 => 0.380,
        l if l >= 0.89 => 0.376,
        l if l >= 0.74 => 0.368,
        _ => 0.348,
    };
    let eff = 1456.0 / 4021.0 * eff_1349(load) / 0.380;
    let fuel = load * 1456e3 / (eff * 46.3e6);
    let air = if load >= 0.99 { 2.39 } else { 27.5 * fuel };
    (air, fuel)
}

#[test]
fn steady_state_air_and_fuel_within_5_percent_of_qsk60g_data() {
    let p = qsk60g();
    for load in [0.5, 0.75, 0.9, 0.999] {
        let (_, _, o) = steady(&p, 1800.0, pct(&p, load));
        let (air, fuel) = qsk60g_data(load);
        let ea = o.air_mass_flow / air - 1.0;
        let ef = o.fuel_mass_flow / fuel - 1.0;
        println!(
            "{:>5.1} %: air {:.3} kg/s (data {air:.3}, {:+.1} %), fuel {:.4} kg/s (data {fuel:.4}, {:+.1} %), AFR {:.2}, throttle {:.3}, p1 {:.2} bar, p2 {:.2} bar, p3 {:.2} bar, turbo {:.0} rpm, {:.0} kW",
            load * 100.0,
            o.air_mass_flow,
            100.0 * ea,
            o.fuel_mass_flow,
            100.0 * ef,
            o.air_fuel_ratio,
            o.throttle_position,
            o.compressor_outlet_pressure / 1e5,
            o.intake_manifold_pressure / 1e5,
            o.exhaust_manifold_pressure / 1e5,
            o.turbo_speed / RPM,
            o.mechanical_power / 1e3
        );
        assert!(ea.abs() < 0.05 && ef.abs() < 0.05, "load {load}");
        assert!((o.air_fuel_ratio - 27.5).abs() < 1e-9, "AFR at its command");
        assert!(o.throttle_position > 0.0 && o.throttle_position < 1.0);
        assert!(o.compressor_outlet_pressure > o.intake_manifold_pressure);
    }
}

#[test]
fn rates_vanish_and_balances_close_at_steady_state() {
    for stages in [1, 2] {
        let params = GasParams {
            turbo_stages: stages,
            ..Default::default()
        };
        let p = GasPlant::new(params, GasMaps::shipped().unwrap()).unwrap();
        assert_eq!(p.dim(), if stages == 1 { 13 } else { 18 });
        for (rpm, frac) in [(1800.0, 0.15), (1800.0, 0.5), (1800.0, 0.8), (1500.0, 0.5)] {
            let (y, inp, o) = steady(&p, rpm, frac * p.max_torque(rpm * RPM));
            let mut dy = vec![0.0; p.dim()];
            p.rhs(&y, &inp, &mut dy);
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-9);
            assert!(rel(o.hp_compressor.mass_flow, o.air_mass_flow) < 1e-6);
            assert!(rel(o.throttle_mass_flow, o.air_mass_flow) < 1e-6);
            assert!(
                rel(
                    o.hp_turbine.mass_flow + o.wastegate_mass_flow,
                    o.exhaust_mass_flow
                ) < 1e-6
            );
            assert!((0.0..=1.0).contains(&o.wastegate_position));
            assert!(rel(o.hp_turbine.power, o.hp_compressor.power) < 1e-6);
            if stages == 2 {
                assert!(rel(o.lp_compressor.mass_flow, o.air_mass_flow) < 1e-6);
                assert!(rel(o.lp_turbine.power, o.lp_compressor.power) < 1e-6);
                assert!(o.turbo_speed_lp > 0.0);
            } else {
                assert_eq!(o.turbo_speed_lp, 0.0);
            }
            assert!(rel(o.engine_speed, rpm * RPM) < 1e-9);
            assert!(rel(o.brake_torque, inp.load_torque) < 1e-6);
            assert!(rel(y[p.layout().x_i], o.throttle_position) < 1e-6);
            assert!(
                (o.intake_manifold_temperature - 323.0).abs() < 1e-6,
                "isenthalpic throttle"
            );
            let at = format!("{stages} stages, {rpm} rpm {frac}");
            assert_at_rest(&dy, p.state_nominal(), p.state_names(), 1e-7, &at);
        }
    }
}

#[test]
fn infeasible_loads_are_explained() {
    let p = qsk60g();
    let w = 1800.0 * RPM;
    let msg = p
        .steady_state(&p.inputs(w, 9000.0))
        .unwrap_err()
        .to_string();
    println!("{msg}");
    assert!(
        msg.contains("9000 N.m") && msg.contains("7724 N.m") && msg.contains("maximum torque"),
        "{msg}"
    );
    // a turbocharger too weak for rated torque: the throttle would have to open beyond wide open
    let mut params = GasParams::default();
    params.single.turbine_diameter = 0.19;
    let weak = GasPlant::new(params, GasMaps::shipped().unwrap()).unwrap();
    let msg = weak
        .steady_state(&weak.inputs(w, pct(&weak, 0.999)))
        .unwrap_err()
        .to_string();
    println!("{msg}");
    assert!(
        msg.contains("beyond wide open") && msg.contains("7724 N.m"),
        "{msg}"
    );
    assert!(matches!(
        p.steady_state(&p.inputs(f64::NAN, 100.0)),
        Err(SteadyStateError::InvalidInput { .. })
    ));
    assert!(
        p.steady_state(&p.inputs(w, -20_000.0)).is_err(),
        "needs motoring"
    );
}

#[test]
fn wide_open_torque_exceeds_rated_slightly_at_1800_rpm() {
    let p = qsk60g();
    let w = 1800.0 * RPM;
    let t = p.wide_open_torque(w).unwrap() / p.max_torque(w);
    println!("wide open at 1800 rpm: {:.1} % of rated torque", 100.0 * t);
    assert!((1.0..1.1).contains(&t));
}

#[test]
fn compressor_wheel_is_the_chapter_5_match() {
    let p = qsk60g();
    let m = p
        .match_turbocharger(1456e3, 1800.0 * RPM, 1456.0 / 4021.0)
        .unwrap();
    println!("{m:#?}");
    assert!(
        (m.compressor.air_mass_flow - 2.39).abs() < 0.01,
        "eq. 56 gives the data sheet air flow"
    );
    assert!((m.compressor.diameter / p.params().single.compressor_diameter - 1.0).abs() < 0.005);
    // eqs. 61-65 land within a few percent of the calibrated turbine wheel
    assert!((m.turbine.diameter / p.params().single.turbine_diameter - 1.0).abs() < 0.05);
}

#[test]
fn throttle_map_errors_name_the_file() {
    let e = GasMaps::load(|n| {
        if n == "gas_throttle_area.json" {
            Ok(r#"{"kind":"throttle_area","position":{"values":[0,0.5]},"area_fraction":{"unit":"1","values":[0,1]}}"#.into())
        } else {
            std::fs::read_to_string(spool_physics::engine::shipped_maps_dir().join(n)).map_err(|e| e.to_string())
        }
    })
    .unwrap_err();
    assert_eq!(e.file, "gas_throttle_area.json");
    assert_eq!(e.field, "position.values");
}

#[test]
fn rhs_is_finite_for_any_finite_state() {
    let p = qsk60g();
    let (y0, inp, _) = steady(&p, 1800.0, pct(&p, 0.4));
    let mut dy = vec![0.0; p.dim()];
    for y in wild_states(&y0, 20_000) {
        let o = p.rhs_outputs(&y, &inp, &mut dy);
        assert_finite_rates(&dy, &y);
        assert!(
            o.brake_torque.is_finite()
                && o.throttle_position.is_finite()
                && o.air_fuel_ratio.is_finite()
        );
        assert!((0.0..=1.0).contains(&o.throttle_position));
    }
}

// ------------------------------------------------------ closed-loop stability

/// The governor, the wastegate controller and the turbocharger make one
/// closed loop: linearized at every steady point from 35 to 95 % load, both
/// engine sizes, 1800 and 1900 rpm, on a genset shaft (J 100 kg m^2), every
/// mode decays. With the PI governor of the dissertation's "guess" (kd 0) the
/// least-damped pair grew at up to 0.25 1/s, and a genset hunted by about 1 %
/// with a period of 4-7 s. Where the wastegate is saturated wide open its
/// integrator is frozen (clamping anti-windup: its rate is zero at and near
/// the point), which adds an eigenvalue of exactly 0 and nothing else; the
/// modes are then those of the other states, the integrator held.
#[test]
fn the_closed_loop_is_stable_at_every_loaded_steady_point() {
    for (name, base) in [
        ("QSK60G", GasParams::default()),
        ("2500 hp", GasParams::frac_2500hp()),
    ] {
        let p = GasPlant::new(
            GasParams {
                crank_inertia: 100.0,
                ..base
            },
            GasMaps::shipped().unwrap(),
        )
        .unwrap();
        let x_wg = p.state_names().iter().position(|&n| n == "x_wg").unwrap();
        let mut worst = (f64::NEG_INFINITY, 0.0, 0.0, 0.0);
        let mut saturated = 0;
        for rpm in [1800.0, 1900.0] {
            for k in 7..=19 {
                let load = 0.05 * k as f64;
                let inp = p.inputs(rpm * RPM, load * p.max_torque(rpm * RPM));
                let y = p.steady_state(&inp).unwrap();
                let wide_open = p.outputs(&y, &inp).wastegate_position >= 1.0 - 1e-6;
                let held: &[usize] = if wide_open { &[x_wg] } else { &[] };
                saturated += usize::from(wide_open);
                let (re, im) = modes_with_held(&p, &inp, &y, held);
                if re > worst.0 {
                    worst = (re, im, rpm, load);
                }
            }
        }
        let (re, im, rpm, load) = worst;
        println!(
            "{name}: least-damped mode {re:.3} +- {im:.2}i 1/s at {rpm} rpm, {load:.2} load \
             ({saturated} of 26 points with the wastegate wide open)"
        );
        assert!(
            re < -0.05,
            "{name}: the mode {re:.3} +- {im:.2}i 1/s at {rpm} rpm, {:.0} % load decays too slowly or grows",
            100.0 * load
        );
    }
}

/// The least-damped mode at steady state `y` of the states other than
/// `held`, which keep their values (the Jacobian without their rows and
/// columns).
fn modes_with_held(p: &GasPlant, inp: &GasInputs, y: &[f64], held: &[usize]) -> (f64, f64) {
    let mut states = FreeStates::new(y.to_vec(), held);
    let z0 = states.free_part(y);
    let scale = states.free_part(p.state_nominal());
    least_damped_mode(
        |z, dz| states.rhs(z, dz, |y, dy| p.steady_rhs(y, inp, dy)),
        &z0,
        &scale,
    )
}

// ------------------------------------------------------ transients (3.2)

#[test]
fn ramp_a_recovers_with_a_minimum_near_1711_rpm() {
    let p = qsk60g();
    let r = ramp(&p, 1800.0, pct(&p, 0.15), pct(&p, 0.40), RATE, 12.0, 1e-4);
    println!("ramp A 15 -> 40 %: {r:#?}");
    assert!(!r.stalled);
    assert!(
        (r.min_rpm - 1711.0).abs() < 40.0,
        "minimum {:.0} rpm",
        r.min_rpm
    );
    assert!(r.recovery_s.is_some());
    assert!(
        r.peak_turbo
            > 1.02
                * p.outputs(
                    &p.steady_state(&p.inputs(1800.0 * RPM, pct(&p, 0.15)))
                        .unwrap(),
                    &p.inputs(1800.0 * RPM, 0.0)
                )
                .turbo_speed,
        "the rotor spools up"
    );
    assert!(
        (r.min_afr - 27.5).abs() < 1e-6 && (r.max_afr - 27.5).abs() < 1e-6,
        "constant AFR"
    );
}

/// SPEC 5 item 4: ramp B (40 -> 65 %) stalls after the throttle saturates
/// wide open, the intake manifold pressure approaching the compressor outlet
/// pressure and the rotor decelerating (section 3.2). At 40 % load the
/// wastegate holds the compressor outlet only 4 % above the manifold
/// (`boost_pressure_ratio_setpoint`), so there is no boost reserve; wide
/// open, the boost controller's error is at most that margin, so the
/// wastegate closes slowly while the falling engine speed starves the
/// turbine.
#[test]
fn ramp_b_stalls_after_the_throttle_saturates() {
    let p = qsk60g();
    let r = ramp(&p, 1800.0, pct(&p, 0.40), pct(&p, 0.65), RATE, 20.0, 1e-4);
    println!("ramp B 40 -> 65 %: {r:#?}");
    assert!(r.wot_s.is_some(), "throttle saturates");
    assert!(r.stalled, "stalls");
    assert!(r.wot_s.unwrap() < r.stall_s.unwrap());
    assert!(
        r.min_dp_wot < 0.02e5,
        "p2 approaches p1: {:.0} Pa",
        r.min_dp_wot
    );
    assert!(
        r.end_turbo < 0.95 * r.peak_turbo,
        "the rotor decelerates: peak {:.0}, at the stall {:.0} rad/s",
        r.peak_turbo,
        r.end_turbo
    );
}

#[test]
fn frac_2500hp_reaches_rated_power_at_1900_rpm() {
    let p = GasPlant::new(GasParams::frac_2500hp(), GasMaps::shipped().unwrap()).unwrap();
    let w = 1900.0 * RPM;
    let (_, _, o) = steady(&p, 1900.0, 0.999 * FRAC_POWER / w);
    println!(
        "frac 2500 hp at 1900 rpm: {:.0} kW, air {:.2} kg/s, fuel {:.4} kg/s, throttle {:.2}, p1 {:.2} bar, p2 {:.2} bar, p3 {:.2} bar, turbo {:.0} rpm, P_idx {:.2}",
        o.mechanical_power / 1e3,
        o.air_mass_flow,
        o.fuel_mass_flow,
        o.throttle_position,
        o.compressor_outlet_pressure / 1e5,
        o.intake_manifold_pressure / 1e5,
        o.exhaust_manifold_pressure / 1e5,
        o.turbo_speed / RPM,
        o.hp_compressor.p_idx
    );
    assert!((o.mechanical_power / FRAC_POWER - 1.0).abs() < 0.01);
    assert!((o.air_fuel_ratio - 27.5).abs() < 1e-9);
    assert!(o.throttle_position < 1.0);
    assert!((2.0e5..4.0e5).contains(&o.intake_manifold_pressure));
    assert!(
        (2.7..3.8).contains(&o.air_mass_flow),
        "air scales with power"
    );
    assert!((20_000.0..90_000.0).contains(&(o.turbo_speed / RPM)));
}

/// A number from the environment variable `k`, else `d` (calibration aids).
fn env_or(k: &str, d: f64) -> f64 {
    std::env::var(k)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(d)
}

/// The default parameters with the calibration aids' overrides from the
/// environment: DT, DC, ITC (single rotor), ITCHP, ITCLP, STAGES, J, KP, KI, KD,
/// DTH, WGD, WGR, WGKP, WGKI.
fn params_from_env() -> GasParams {
    let get = env_or;
    let mut par = GasParams::default();
    par.single.turbine_diameter = get("DT", par.single.turbine_diameter);
    par.single.compressor_diameter = get("DC", par.single.compressor_diameter);
    par.single.inertia = get("ITC", par.single.inertia);
    par.crank_inertia = get("J", par.crank_inertia);
    par.governor_kp = get("KP", par.governor_kp);
    par.governor_ki = get("KI", par.governor_ki);
    par.governor_kd = get("KD", par.governor_kd);
    par.throttle_diameter = get("DTH", par.throttle_diameter);
    par.wastegate_diameter = get("WGD", par.wastegate_diameter);
    par.boost_pressure_ratio_setpoint = get("WGR", par.boost_pressure_ratio_setpoint);
    par.boost_kp = get("WGKP", par.boost_kp);
    par.boost_ki = get("WGKI", par.boost_ki);
    par.turbo_stages = get("STAGES", 1.0) as u32;
    par.hp.inertia = get("ITCHP", par.hp.inertia);
    par.lp.inertia = get("ITCLP", par.lp.inertia);
    par
}

/// Calibration aid: parameters from the environment (see `params_from_env`),
/// prints steady states, the wide-open curve and both ramps.
#[test]
#[ignore]
fn explore() {
    let maps = GasMaps::shipped().unwrap();
    let par = params_from_env();
    let p = GasPlant::new(par, maps).unwrap();
    let w = 1800.0 * RPM;
    if env_or("MATCH", 0.0) > 0.0 {
        println!(
            "{:#?}",
            p.match_turbocharger(1456e3, w, 1456.0 / 4021.0).unwrap()
        );
    }
    for frac in [0.15, 0.4, 0.65, 0.999] {
        let inp = p.inputs(w, frac * p.max_torque(w));
        match p.steady_state(&inp) {
            Ok(y) => {
                let o = p.outputs(&y, &inp);
                println!(
                    "{frac}: air {:.3} fuel {:.4} x {:.3} wg {:.3} ({:.3} kg/s) p1 {:.3} p2 {:.3} p3 {:.3} t3 {:.0} turbo {:.0} rpm pidx {:.2} eff_c {:.2} eff_t {:.2}",
                    o.air_mass_flow,
                    o.fuel_mass_flow,
                    o.throttle_position,
                    o.wastegate_position,
                    o.wastegate_mass_flow,
                    o.compressor_outlet_pressure / 1e5,
                    o.intake_manifold_pressure / 1e5,
                    o.exhaust_manifold_pressure / 1e5,
                    o.exhaust_manifold_temperature,
                    o.turbo_speed / RPM,
                    o.hp_compressor.p_idx,
                    o.hp_compressor.efficiency,
                    o.hp_turbine.efficiency
                );
            }
            Err(e) => println!("{frac}: {e}"),
        }
    }
    for rpm in [1800.0, 1500.0, 1200.0, 900.0] {
        if let Some((_, o)) = p.wide_open_point(rpm * RPM) {
            println!(
                "WOT {rpm}: tq {:.0} % air {:.3} p1 {:.3} p2 {:.3} p3 {:.3} turbo {:.0} pidx {:.2} c0 {:.2} er {:.2}",
                100.0 * o.brake_torque / p.max_torque(1800.0 * RPM),
                o.air_mass_flow,
                o.compressor_outlet_pressure / 1e5,
                o.intake_manifold_pressure / 1e5,
                o.exhaust_manifold_pressure / 1e5,
                o.turbo_speed / RPM,
                o.hp_compressor.p_idx,
                o.hp_compressor.c0,
                o.hp_turbine.expansion_ratio
            );
        } else {
            println!("WOT {rpm}: none");
        }
    }
    if env_or("RAMP", 1.0) > 0.0 {
        let rate = 833.0 * LBFT;
        for (a, b) in [(0.15, 0.40), (0.40, 0.65)] {
            let r = ramp(
                &p,
                1800.0,
                pct(&p, a),
                pct(&p, b),
                rate,
                env_or("T", 12.0),
                env_or("H", 1e-4),
            );
            println!("{a}->{b}: {r:?}");
        }
    }
}

/// Calibration aid: a slow load change followed in time.
#[test]
#[ignore]
fn settle() {
    let maps = GasMaps::shipped().unwrap();
    let par = params_from_env();
    let p = GasPlant::new(par, maps).unwrap();
    let w = 1800.0 * RPM;
    let inp0 = p.inputs(w, pct(&p, 0.4));
    let mut y = p.steady_state(&inp0).unwrap();
    let target = pct(&p, env_or("TO", 0.15));
    let h = 1e-4;
    let n = p.dim();
    let mut dy = vec![0.0; n];
    let mut rk4 = Rk4::new(n);
    for k in 0..(env_or("T", 40.0) / h) as usize {
        let t = k as f64 * h;
        let l = inp0.load_torque + (target - inp0.load_torque) * (t / 5.0).min(1.0);
        let i = p.inputs(w, l);
        rk4.step(|y, i, dy| p.rhs(y, i, dy), (&i, &i, &i), &mut y, h);
        if k % 20000 == 0 {
            let o = p.outputs(&y, &i);
            println!(
                "t {t:.1} rpm {:.1} x {:.4} p1 {:.4} p2 {:.4} turbo {:.0} pidx {:.3} phi {:.4}",
                y[0] / RPM,
                o.throttle_position,
                o.compressor_outlet_pressure / 1e5,
                o.intake_manifold_pressure / 1e5,
                o.turbo_speed / RPM,
                o.hp_compressor.p_idx,
                o.hp_compressor.flow_coefficient
            );
        }
    }
    let i = p.inputs(w, target);
    p.rhs(&y, &i, &mut dy);
    println!("y {y:?}\ndy {dy:?}");
    match p.steady_state(&i) {
        Ok(_) => println!("steady ok"),
        Err(e) => println!("{e}"),
    }
}

/// Cost of one right-hand-side evaluation (run with `--release --ignored`).
#[test]
#[ignore]
fn rhs_timing() {
    for stages in [1, 2] {
        let params = GasParams {
            turbo_stages: stages,
            ..Default::default()
        };
        let p = GasPlant::new(params, GasMaps::shipped().unwrap()).unwrap();
        let (y, inp, _) = steady(&p, 1800.0, pct(&p, 0.5));
        let mut dy = vec![0.0; p.dim()];
        let n = 1_000_000;
        let t = std::time::Instant::now();
        let mut acc = 0.0;
        for k in 0..n {
            let mut yk = y.clone();
            yk[0] += 1e-9 * (k % 7) as f64;
            p.rhs(std::hint::black_box(&yk), &inp, &mut dy);
            acc += dy[0];
        }
        let ns = t.elapsed().as_nanos() as f64 / n as f64;
        println!("GasPlant::rhs, {stages} stage(s): {ns:.0} ns per call ({acc:e})");
    }
}

/// Every load from no load to the maximum at 700-2000 rpm, one and two
/// stages, both engine sizes, has a steady state or an explained refusal
/// (SPEC section 4: steady start at any feasible input), and the steady
/// state carries the load at the speed.
#[test]
fn steady_state_exists_over_the_whole_load_and_speed_range() {
    let mut failures = vec![];
    let (mut count, mut refused) = (0, 0);
    for (size, stages) in [(0, 1), (0, 2), (1, 1)] {
        let base = if size == 0 {
            GasParams::default()
        } else {
            GasParams::frac_2500hp()
        };
        let params = GasParams {
            turbo_stages: stages,
            ..base
        };
        let p = GasPlant::new(params, GasMaps::shipped().unwrap()).unwrap();
        for rpm in (700..=2000).step_by(100) {
            let tmax = p.max_torque(rpm as f64 * RPM);
            for k in 0..=10 {
                let load = 0.999 * tmax * k as f64 / 10.0;
                count += 1;
                let inp = p.inputs(rpm as f64 * RPM, load);
                match p.steady_state(&inp) {
                    Ok(y) => {
                        let o = p.outputs(&y, &inp);
                        if (o.brake_torque - load).abs() > 1e-3 * load.max(100.0)
                            || (o.engine_speed / (rpm as f64 * RPM) - 1.0).abs() > 1e-6
                        {
                            failures.push(format!(
                                "size {size}, {stages} stages, {rpm} rpm, {load:.0} N.m: steady state off ({:.0} N.m, {:.1} rpm)",
                                o.brake_torque,
                                o.engine_speed / RPM
                            ));
                        }
                    }
                    Err(SteadyStateError::InfeasibleLoad { reason, .. })
                        if reason.contains("wide open") =>
                    {
                        // the turbocharger cannot supply the air: explained
                        refused += 1;
                    }
                    Err(e) => {
                        failures.push(format!("size {size}, {stages} stages, {rpm} rpm: {e}"))
                    }
                }
            }
        }
    }
    println!(
        "{count} operating points, {refused} refused as beyond wide open, {} failures",
        failures.len()
    );
    assert!(failures.is_empty(), "{failures:#?}");
}
