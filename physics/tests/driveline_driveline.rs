//! The whole driveline (section 4.2, Figure 4-13) at 1800 rpm engine speed:
//! steady (periodic) start at 3000 and 12000 psi, realistic pump loading for a
//! 2500 hp quintuplex (at 12000 psi only the low gears can carry it), and the
//! gear change sequence of section 4.3 (unlock on command, new ratio at
//! +0.5 s, relock at +1 s).
#[path = "driveline_common/mod.rs"]
mod common;
use common::*;
use spool_numerics::integrator::Integrator;
use spool_physics::driveline::plant::*;
use std::f64::consts::TAU;

const ENGINE: f64 = 1800.0 * RPM;
const SUCTION: f64 = 60.0 * PSI;
/// QSK50-class engine: 7081 lb-ft peak torque, 2500 hp rated (Table 2-1).
const ENGINE_MAX_TORQUE: f64 = 7081.0 * LBFT;

#[derive(Debug, Clone)]
struct Means {
    impeller_torque: Trapz,
    engine_power: Trapz,
    hydraulic_power: Trapz,
    pump_speed: Trapz,
    pump_flow: Trapz,
    pump_torque: Trapz,
}

impl Means {
    fn new() -> Self {
        Means {
            impeller_torque: Trapz::new(),
            engine_power: Trapz::new(),
            hydraulic_power: Trapz::new(),
            pump_speed: Trapz::new(),
            pump_flow: Trapz::new(),
            pump_torque: Trapz::new(),
        }
    }
    fn add(&mut self, t: f64, o: &DrivelineOutputs) {
        self.impeller_torque.add(t, o.impeller_torque);
        self.engine_power
            .add(t, o.impeller_torque * o.impeller_speed);
        self.hydraulic_power.add(t, o.hydraulic_power);
        self.pump_speed.add(t, o.pump_speed);
        self.pump_flow.add(t, o.pump_flow_rate);
        self.pump_torque.add(t, o.pump_torque);
    }
}

/// Steady start in `gear` at `psi`, then the means over two windows of a
/// whole number of cylinder periods (about 1 s each), 1 s apart.
fn steady_run(p: &DrivelinePlant, gear: i64, psi: f64) -> (Vec<f64>, Means, Means) {
    let inp = p.inputs(ENGINE, gear, SUCTION, psi * PSI);
    let (y0, chambers) = p.initial_state(&inp).unwrap_or_else(|e| panic!("{e}"));
    let w_p = ENGINE / (p.gear_ratio(gear as u8) * p.params().reduction_ratio);
    let pulse = TAU / (CYLINDERS as f64 * w_p);
    let window = (1.0 / pulse).ceil() * pulse;
    let mut integ = integrator(p, inp, chambers, 0.0, &y0, p.integrator_options());
    let (mut a, mut b) = (Means::new(), Means::new());
    sample(&mut integ, window, &mut a);
    run_to(&mut integ, window + 1.0, |_, _| {});
    sample(&mut integ, 2.0 * window + 1.0, &mut b);
    (y0, a, b)
}

/// Means of the outputs from the integrator's time to `t_end`, sampled every
/// 0.1 ms (the solver's own steps are far apart between valve events).
fn sample(integ: &mut Integrator<DrivelineOde>, t_end: f64, m: &mut Means) {
    let t0 = integ.time();
    let n = ((t_end - t0) / 1e-4).round() as usize;
    m.add(t0, &integ.system().outputs(t0, integ.state()));
    for k in 1..=n {
        let t = t0 + (t_end - t0) * k as f64 / n as f64;
        run_to(integ, t, |_, _| {});
        m.add(t, &integ.system().outputs(t, integ.state()));
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn steady_start_stays_put_and_loads_like_a_2500_hp_quintuplex() {
    let p = plant();
    let disp = p.displacement_per_revolution();
    let c = *p.cylinder();
    for (gear, psi) in [(2, 3000.0), (2, 12000.0)] {
        let (_, a, b) = steady_run(&p, gear, psi);
        let g = p.gear_ratio(gear as u8);
        let n = p.params().reduction_ratio;
        let w_p = ENGINE / (g * n);
        let dp = psi * PSI - SUCTION;
        let v_max = c.clearance_volume + c.swept_volume();
        let flow_expected =
            disp * w_p / TAU * (1.0 - v_max / c.swept_volume() * dp / c.bulk_modulus);
        println!(
            "gear {gear} at {psi} psi: impeller torque {:.0} N.m = {:.0} lb-ft ({:.0}..{:.0}), engine power {:.0} hp, \
             hydraulic {:.0} hp, pump {:.2} rpm ({:.2} expected), flow {:.2} L/s = {:.0} gpm ({:.2} expected), \
             crank torque {:.1} kN.m ({:.1}..{:.1}); means of [2, 3] s against [0, 1] s: torque {:.1e}, speed {:.1e}",
            a.impeller_torque.mean(),
            a.impeller_torque.mean() / LBFT,
            a.impeller_torque.min,
            a.impeller_torque.max,
            a.engine_power.mean() / HP,
            a.hydraulic_power.mean() / HP,
            a.pump_speed.mean() / RPM,
            w_p / RPM,
            a.pump_flow.mean() * 1e3,
            a.pump_flow.mean() / GPM,
            flow_expected * 1e3,
            a.pump_torque.mean() / 1e3,
            a.pump_torque.min / 1e3,
            a.pump_torque.max / 1e3,
            rel(b.impeller_torque.mean(), a.impeller_torque.mean()),
            rel(b.pump_speed.mean(), a.pump_speed.mean()),
        );
        // periodic start: the means do not drift
        assert!(rel(b.impeller_torque.mean(), a.impeller_torque.mean()) < 2e-3);
        assert!(rel(b.pump_speed.mean(), a.pump_speed.mean()) < 5e-4);
        // locked converter, rigid reduction: pump speed by the ratios
        assert!(rel(a.pump_speed.mean(), w_p) < 5e-4);
        assert!(rel(a.pump_flow.mean(), flow_expected) < 0.01);
        // the engine supplies the hydraulic power plus compression and valve losses
        let eff = a.hydraulic_power.mean() / a.engine_power.mean();
        assert!(eff > 0.95 && eff < 1.0, "efficiency {eff}");
        // mean crank torque ~ dp x displacement / 2 pi (108 kN.m at 12000 psi)
        let ideal = dp * disp / TAU;
        assert!(rel(a.pump_torque.mean(), ideal) < 0.08);
        // the ripple is resolved: 5 cylinders on the crank
        assert!(a.pump_torque.max - a.pump_torque.min > 0.05 * a.pump_torque.mean());
        assert!(a.engine_power.mean() < 2500.0 * HP);
    }
}

#[test]
fn at_12000_psi_only_the_low_gears_carry_the_pump() {
    let p = plant();
    let mut rows = Vec::new();
    for gear in 1..=8 {
        let (_, a, _) = steady_run(&p, gear, 12000.0);
        let torque = a.impeller_torque.mean();
        let power = a.engine_power.mean();
        println!(
            "12000 psi, gear {gear} (G {:.2}): impeller torque {:.0} lb-ft, engine power {:.0} hp, flow {:.0} gpm",
            p.gear_ratio(gear as u8),
            torque / LBFT,
            power / HP,
            a.pump_flow.mean() / GPM
        );
        rows.push((gear, torque, power));
    }
    for (gear, torque, power) in rows {
        let carries = torque < ENGINE_MAX_TORQUE && power < 2500.0 * HP;
        if gear <= 4 {
            assert!(carries, "gear {gear} should carry 12000 psi");
        }
        if gear >= 6 {
            assert!(
                !carries,
                "gear {gear} should be beyond a 2500 hp engine at 12000 psi"
            );
        }
    }
    // and at 3000 psi every gear can
    let (_, a, _) = steady_run(&p, 8, 3000.0);
    assert!(a.impeller_torque.mean() < ENGINE_MAX_TORQUE && a.engine_power.mean() < 2500.0 * HP);
}

fn upshift(psi: f64, from: i64, to: i64) {
    let p = plant();
    let mut inp = p.inputs(ENGINE, from, SUCTION, psi * PSI);
    let (y0, chambers) = p.initial_state(&inp).unwrap();
    let mut integ = integrator(&p, inp, chambers, 0.0, &y0, p.integrator_options());
    let mut before = Means::new();
    sample(&mut integ, 1.0, &mut before);
    // the gear command at t = 1 s
    let t_cmd = 1.0;
    assert!(inp.shift.command(p.shift_logic(), t_cmd, to));
    integ.system().set_inputs(inp);
    let y = integ.state().to_vec();
    integ.reset(t_cmd, &y).unwrap();
    let mut trace: Vec<(f64, DrivelineOutputs)> = Vec::new();
    // 1 ms communication steps, stopping at the shift events
    for k in 1..=5000 {
        let t = t_cmd + k as f64 * 1e-3;
        run_to(&mut integ, t, |_, _| {});
        trace.push((t, integ.system().outputs(t, integ.state())));
    }
    let at = |t: f64| trace.iter().find(|r| r.0 >= t - 1e-9).unwrap().1;
    let window = |a: f64, b: f64| {
        trace
            .iter()
            .filter(move |r| r.0 > a && r.0 < b)
            .map(|r| r.1)
    };
    // the sequence
    assert!(!at(t_cmd + 0.001).lockup_engaged, "unlocked on the command");
    assert_eq!(at(t_cmd + 0.499).gear as i64, from);
    assert_eq!(at(t_cmd + 0.5).gear as i64, to, "new ratio at +0.5 s");
    assert!(!at(t_cmd + 0.999).lockup_engaged);
    assert!(at(t_cmd + 1.0).lockup_engaged, "relocked at +1 s");
    // unlocked, the converter slips and the impeller torque falls away
    let t0 = before.impeller_torque.mean();
    let slip_min = window(t_cmd, t_cmd + 0.5)
        .map(|o| o.impeller_torque)
        .fold(f64::INFINITY, f64::min);
    let sr_min = window(t_cmd, t_cmd + 1.0)
        .map(|o| o.speed_ratio)
        .fold(f64::INFINITY, f64::min);
    let pump_min = window(t_cmd, t_cmd + 1.0)
        .map(|o| o.pump_speed)
        .fold(f64::INFINITY, f64::min);
    // relocking slams the engine with the torque that spins the driveline up
    let before_relock = at(t_cmd + 0.999).impeller_torque;
    let slam = window(t_cmd + 1.0, t_cmd + 2.0)
        .map(|o| o.impeller_torque)
        .fold(f64::NEG_INFINITY, f64::max);
    let g_new = p.gear_ratio(to as u8);
    let w_p_new = ENGINE / (g_new * p.params().reduction_ratio);
    let mut after = Means::new();
    for r in trace.iter().filter(|r| r.0 > t_cmd + 4.0) {
        after.add(r.0, &r.1);
    }
    println!(
        "{psi} psi, gear {from} -> {to}: impeller torque {:.0} lb-ft before, {:.0} min while slipping, \
         speed ratio down to {sr_min:.3}, pump down to {:.1} rpm (from {:.1}), {:.0} lb-ft before the relock, \
         slam {:.0} lb-ft on relock, \
         {:.0} lb-ft after; pump {:.2} rpm (expected {:.2})",
        t0 / LBFT,
        slip_min / LBFT,
        pump_min / RPM,
        before.pump_speed.mean() / RPM,
        before_relock / LBFT,
        slam / LBFT,
        after.impeller_torque.mean() / LBFT,
        after.pump_speed.mean() / RPM,
        w_p_new / RPM
    );
    assert!(slip_min < 0.8 * t0, "the converter lets go");
    assert!(sr_min < 0.95, "the turbine slips");
    assert!(pump_min < 0.95 * before.pump_speed.mean(), "the pump slows");
    assert!(slam > 1.1 * before_relock, "the relock slams the engine");
    assert!(
        slam > 1.03 * after.impeller_torque.mean(),
        "beyond the new steady torque"
    );
    assert!(
        rel(after.pump_speed.mean(), w_p_new) < 2e-3,
        "new steady pump speed"
    );
    assert!(
        after.impeller_torque.mean() > t0,
        "an upshift loads the engine more"
    );
}

#[test]
fn upshift_sequence_at_3000_psi() {
    upshift(3000.0, 5, 6);
}

#[test]
fn upshift_sequence_at_12000_psi() {
    upshift(12000.0, 2, 3);
}

#[test]
fn unlocked_start_is_steady_and_converter_stall_is_an_error() {
    let prm = DrivelineParams {
        start_locked: false,
        ..DrivelineParams::default()
    };
    let p = DrivelinePlant::new(prm).unwrap();
    let inp = p.inputs(ENGINE, 1, SUCTION, 3000.0 * PSI);
    let (y0, chambers) = p.initial_state(&inp).unwrap();
    let o = p.outputs(0.0, &y0, &inp, &chambers);
    assert!(!o.lockup_engaged);
    assert!(
        o.speed_ratio > 0.5 && o.speed_ratio < 0.99,
        "{}",
        o.speed_ratio
    );
    let mut integ = integrator(&p, inp, chambers, 0.0, &y0, p.integrator_options());
    let mut m = Means::new();
    sample(&mut integ, 1.0, &mut m);
    let o1 = integ.system().outputs(1.0, integ.state());
    println!(
        "unlocked start, gear 1 at 3000 psi: speed ratio {:.4} -> {:.4}, impeller torque mean {:.0} lb-ft",
        o.speed_ratio,
        o1.speed_ratio,
        m.impeller_torque.mean() / LBFT
    );
    assert!((o1.speed_ratio - o.speed_ratio).abs() < 5e-3);
    // gear 8 at 12000 psi needs more than the converter's stall torque
    let bad = p.inputs(ENGINE, 8, SUCTION, 12000.0 * PSI);
    let e = p.initial_state(&bad).unwrap_err();
    assert!(matches!(e, SteadyStateError::ConverterStall { .. }), "{e}");
    assert!(e.to_string().contains("stall"));
    // an engine at rest is a steady point too
    let rest = p.inputs(0.0, 2, SUCTION, 3000.0 * PSI);
    let (y, chambers) = p.initial_state(&rest).unwrap();
    let o = p.outputs(0.0, &y, &rest, &chambers);
    assert!(
        o.pump_speed.abs() < 1e-3 && o.impeller_torque.is_finite(),
        "{o:?}"
    );
    let nan = p.inputs(f64::NAN, 1, SUCTION, 3000.0 * PSI);
    assert!(
        p.initial_state(&nan)
            .unwrap_err()
            .to_string()
            .contains("engine_speed")
    );
}

#[test]
fn communication_step_does_not_change_the_answer() {
    let p = plant();
    let inp = p.inputs(ENGINE, 3, SUCTION, 12000.0 * PSI);
    let (y0, chambers) = p.initial_state(&inp).unwrap();
    let mut coarse = integrator(&p, inp, chambers, 0.0, &y0, p.integrator_options());
    let mut fine = integrator(&p, inp, chambers, 0.0, &y0, p.integrator_options());
    run_to(&mut coarse, 1.0, |_, _| {});
    for k in 1..=1000 {
        run_to(&mut fine, k as f64 * 1e-3, |_, _| {});
    }
    let oa = coarse.system().outputs(1.0, coarse.state());
    let ob = fine.system().outputs(1.0, fine.state());
    println!(
        "after 1 s: crank angle {:.4} vs {:.4} rad, pump speed {:.5} vs {:.5} rad/s, impeller torque {:.1} vs {:.1}",
        oa.crank_angle,
        ob.crank_angle,
        oa.pump_speed,
        ob.pump_speed,
        oa.impeller_torque,
        ob.impeller_torque
    );
    assert!((oa.crank_angle - ob.crank_angle).abs() < 1e-3);
    assert!(rel(oa.pump_speed, ob.pump_speed) < 1e-3);
    assert!((oa.impeller_torque - ob.impeller_torque).abs() < 0.01 * oa.impeller_torque);
}
