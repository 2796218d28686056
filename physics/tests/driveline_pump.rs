//! The pump against the dissertation's own component tests: one cylinder at
//! constant speed against 12000 psi (section 4.1.4, Figure 4-10) and five
//! cylinders 72 degrees apart (section 4.1.5, Figure 4-12: mean flow is the
//! displacement times the speed, less the compressibility loss).
#[path = "driveline_common/mod.rs"]
mod common;
use common::*;
use spool_numerics::integrator::{Integrator, IntegratorOptions, OdeSystem};
use spool_physics::driveline::components::pump_cylinder::{
    Chamber, ChamberMode, CylinderFlow, PumpCylinder,
};
use spool_physics::driveline::plant::{CYLINDERS, PSI};
use std::f64::consts::{PI, TAU};
use std::sync::Mutex;

const P_S: f64 = 60.0 * PSI;
const P_D: f64 = 12_000.0 * PSI;

/// Cylinders on a crank turning at a constant speed: theta = omega t, the
/// one state (the chambers are discrete, switched at their events).
struct Rig {
    cyl: PumpCylinder,
    n: usize,
    omega: f64,
    chambers: Mutex<Vec<Chamber>>,
}

impl Rig {
    fn new(cyl: PumpCylinder, n: usize, omega: f64) -> Self {
        // cylinders on their discharge stroke discharging, the others filling
        let chambers = (0..n)
            .map(|i| Chamber {
                mode: if Self::offset(i).sin() < 0.0 {
                    ChamberMode::Discharging
                } else {
                    ChamberMode::Filling
                },
                sealed_pressure: 0.0,
                sealed_volume: 1.0,
            })
            .collect();
        Rig {
            cyl,
            n,
            omega,
            chambers: Mutex::new(chambers),
        }
    }

    fn offset(i: usize) -> f64 {
        TAU * i as f64 / CYLINDERS as f64
    }

    fn flows(&self, theta: f64) -> Vec<CylinderFlow> {
        let ch = self.chambers.lock().unwrap();
        (0..self.n)
            .map(|i| {
                let th = theta + Self::offset(i);
                self.cyl
                    .evaluate(th.cos(), th.sin(), self.omega, &ch[i], P_S, P_D)
            })
            .collect()
    }
}

impl OdeSystem for Rig {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, _y: &[f64], dy: &mut [f64]) {
        dy[0] = self.omega;
    }
    fn event_count(&self) -> usize {
        2 * self.n
    }
    fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        let ch = self.chambers.lock().unwrap();
        for i in 0..self.n {
            let th = y[0] + Self::offset(i);
            let e = self
                .cyl
                .events(th.cos(), th.sin(), self.omega, &ch[i], P_S, P_D);
            g[2 * i] = e[0];
            g[2 * i + 1] = e[1];
        }
    }
}

/// Runs the rig from t = 0 to `t_end`, switching chambers at their events,
/// and calls `sample(t, flows)` every `dt` from `t_from` on.
fn run(rig: Rig, t_from: f64, t_end: f64, dt: f64, mut sample: impl FnMut(f64, &[CylinderFlow])) {
    let opts = IntegratorOptions::new(1e-10, vec![1e-10]);
    let mut integ = Integrator::new(rig, 0.0, &[0.0], opts).unwrap();
    let n = (t_end / dt).round() as usize;
    for k in 1..=n {
        let t = k as f64 * dt;
        while let Some(ev) = integ.advance_to_event(t, |_, _| {}).unwrap() {
            let y = integ.event_state().to_vec();
            let rig = integ.system();
            let (i, which) = (ev.index / 2, ev.index % 2);
            let f = rig.flows(y[0])[i];
            let mut ch = rig.chambers.lock().unwrap();
            ch[i] = rig.cyl.switch(&ch[i], which, &f, P_S, P_D);
            drop(ch);
            integ.reset(ev.t, &y).unwrap();
        }
        if t >= t_from - 1e-12 {
            let theta = integ.state()[0];
            sample(t, &integ.system().flows(theta));
        }
    }
}

/// Crank angle after BDC (pi) at which a chamber full at V_max compressed
/// from p_s reaches p_d + cracking: V(theta) = V_max (1 - dp / E).
fn angle_where_volume(cyl: &PumpCylinder, target: f64, from: f64, to: f64) -> f64 {
    let v = |th: f64| cyl.kinematics(th.cos(), th.sin()).volume;
    let (mut a, mut b) = (from, to);
    for _ in 0..80 {
        let m = 0.5 * (a + b);
        if (v(m) - target) * (v(a) - target) > 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

#[test]
fn figure_4_10_one_cylinder_against_12000_psi() {
    let cyl = *plant().cylinder();
    let omega = 50.0 * RPM; // Figure 4-10: BDC to TDC in about 0.6 s
    let period = TAU / omega;
    // start at TDC; skip one revolution, then sample 3600 times per revolution
    let mut samples = Vec::new(); // angle in [0, 2 pi), p, inlet opening, outlet opening, outlet flow
    let mut delivered = Trapz::new();
    run(
        Rig::new(cyl, 1, omega),
        period,
        2.0 * period,
        period / 3600.0,
        |t, f| {
            let f = f[0];
            let th = (omega * t).rem_euclid(TAU);
            samples.push((
                th,
                f.pressure,
                f.inlet.opening,
                f.outlet.opening,
                f.outlet.flow,
            ));
            delivered.add(t, f.outlet.flow);
        },
    );
    type Sample = (f64, f64, f64, f64, f64);
    let first = |pred: &dyn Fn(&Sample) -> bool, from: f64| {
        samples
            .iter()
            .filter(|s| s.0 >= from)
            .find(|s| pred(s))
            .map(|s| s.0)
            .unwrap()
    };
    let e = cyl.bulk_modulus;
    let v_max = cyl.clearance_volume + cyl.swept_volume();
    let crack_out = cyl.outlet.cracking_pressure();
    let crack_in = cyl.inlet.cracking_pressure();
    // outlet cracks once the stroke has compressed V_max by (p_d - p_s) / E
    let dp_c = P_D + crack_out - P_S;
    let open_expected = angle_where_volume(&cyl, v_max * (1.0 - dp_c / e), PI, TAU);
    let open = first(&|s| s.3 > 1e-3, PI);
    // inlet cracks once the clearance volume has re-expanded
    let dp_e = P_D - (P_S - crack_in);
    let inlet_expected = angle_where_volume(&cyl, cyl.clearance_volume * (1.0 + dp_e / e), 0.0, PI);
    let inlet_open = first(&|s| s.2 > 1e-3, 0.0);
    // during discharge the chamber sits just above the discharge pressure
    let disch: Vec<f64> = samples
        .iter()
        .filter(|s| s.0 > open + 0.2 && s.0 < TAU - 0.2)
        .map(|s| s.1)
        .collect();
    let p_max = disch.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let p_min = disch.iter().copied().fold(f64::INFINITY, f64::min);
    let outlet_at_tdc = samples
        .iter()
        .filter(|s| s.0 < 0.05 || s.0 > TAU - 0.002)
        .map(|s| s.3)
        .fold(0.0, f64::max);
    let swept = cyl.swept_volume();
    let expected = swept - v_max * (P_D - P_S) / e;
    println!(
        "outlet cracks {:.1} deg after BDC (compression {:.1}), inlet cracks {:.1} deg after TDC (re-expansion {:.1}); \
         discharge {:.0}..{:.0} psi; outlet opening at TDC {:.3}; delivered {:.4} L per rev (swept {:.4}, \
         less compressibility {:.4})",
        (open - PI).to_degrees(),
        (open_expected - PI).to_degrees(),
        inlet_open.to_degrees(),
        inlet_expected.to_degrees(),
        p_min / PSI,
        p_max / PSI,
        outlet_at_tdc,
        delivered.integral * 1e3,
        swept * 1e3,
        expected * 1e3
    );
    assert!((open - open_expected).abs() < 2f64.to_radians());
    assert!((inlet_open - inlet_expected).abs() < 2f64.to_radians());
    assert!(p_min > P_D + crack_out && p_max < P_D + crack_out + cyl.outlet.opening_band());
    assert!(outlet_at_tdc < 0.05, "outlet closed at TDC");
    assert!((delivered.integral - expected).abs() < 0.01 * expected);
}

#[test]
fn figure_4_12_five_cylinders_net_flow_and_torque() {
    let cyl = *plant().cylinder();
    let omega = 100.0 * RPM;
    let period = TAU / omega;
    let (mut q, mut tq, mut qs) = (Trapz::new(), Trapz::new(), Trapz::new());
    let mut trace = Vec::new();
    run(
        Rig::new(cyl, CYLINDERS, omega),
        2.0 * period,
        3.0 * period,
        period / 7200.0,
        |t, f| {
            let flow: f64 = f.iter().map(|c| c.outlet.flow).sum();
            let torque: f64 = -f.iter().map(|c| c.torque).sum::<f64>();
            q.add(t, flow);
            qs.add(t, f.iter().map(|c| c.inlet.flow).sum());
            tq.add(t, torque);
            trace.push((t, flow, torque));
        },
    );
    let disp = CYLINDERS as f64 * cyl.swept_volume();
    let ideal = disp * omega / TAU;
    let v_max = cyl.clearance_volume + cyl.swept_volume();
    let loss = CYLINDERS as f64 * v_max * (P_D - P_S) / cyl.bulk_modulus * omega / TAU;
    // count the flow dips per revolution (one per cylinder) on an even grid
    let grid: Vec<f64> = (0..720)
        .map(|k| {
            let t = 2.0 * period + period * k as f64 / 720.0;
            trace
                .iter()
                .find(|r| r.0 >= t)
                .map(|r| r.1)
                .unwrap_or(f64::NAN)
        })
        .collect();
    let mean = q.mean();
    if std::env::var("DUMP").is_ok() {
        for (k, g) in grid.iter().enumerate() {
            println!("{k} {:.4}", g * 1e3);
        }
    }
    // downward crossings of the mid level, with a hysteresis of 10 % of the range
    let (lo, hi) = (q.min, q.max);
    let (mid, hyst) = (0.5 * (lo + hi), 0.1 * (hi - lo));
    let mut below = grid[0] < mid;
    let mut dips = 0;
    for g in grid.iter().cycle().take(721) {
        if !below && *g < mid - hyst {
            below = true;
            dips += 1;
        } else if below && *g > mid + hyst {
            below = false;
        }
    }
    let hydraulic = (P_D - P_S) * mean;
    println!(
        "mean flow {:.3} L/s = {:.0} gpm; displacement x speed {:.3} L/s, less compressibility {:.3}; \
         suction {:.3} L/s; ripple {:.2}..{:.2} L/s, {dips} dips per rev; crank torque mean {:.1} kN.m \
         ({:.1}..{:.1}); shaft power {:.0} kW vs hydraulic {:.0} kW",
        mean * 1e3,
        mean / GPM,
        ideal * 1e3,
        (ideal - loss) * 1e3,
        qs.mean() * 1e3,
        q.min * 1e3,
        q.max * 1e3,
        tq.mean() / 1e3,
        tq.min / 1e3,
        tq.max / 1e3,
        tq.mean() * omega / 1e3,
        hydraulic / 1e3
    );
    assert!(mean < ideal, "compressibility loses flow");
    assert!(
        (mean - (ideal - loss)).abs() < 0.005 * ideal,
        "mean flow = displacement x speed - compressibility"
    );
    // volume is not conserved with a compressible fluid, mass is: the chambers
    // take in (p_d - p_s) / E more volume at suction than they deliver
    let gain = qs.mean() - mean;
    let expected_gain = (P_D - P_S) / cyl.bulk_modulus * ideal;
    assert!(
        (gain - expected_gain).abs() < 0.1 * expected_gain,
        "{gain} vs {expected_gain}"
    );
    assert_eq!(
        dips, CYLINDERS,
        "the pulsation is resolved, one dip per cylinder"
    );
    // energy: the shaft delivers p_d Q_out - p_s Q_in, plus the compression
    // energy of the swept fluid, (p_d^2 - p_s^2) / (2 E) per swept volume (the
    // clearance returns its share on re-expansion), plus the valve losses
    let shaft = tq.mean() * omega;
    let flow_work = P_D * mean - P_S * qs.mean();
    let compression = ideal * (P_D * P_D - P_S * P_S) / (2.0 * cyl.bulk_modulus);
    let valve_loss = shaft - flow_work - compression;
    println!(
        "shaft {:.1} kW = flow work {:.1} + compression {:.1} + valve losses {:.1} kW",
        shaft / 1e3,
        flow_work / 1e3,
        compression / 1e3,
        valve_loss / 1e3
    );
    assert!(valve_loss > 0.0 && valve_loss < 0.01 * hydraulic);
    // about 108 kN.m at the crank for 4 in plungers at 12000 psi (modeling notes)
    assert!((tq.mean() - 108e3).abs() < 0.08 * 108e3);
    assert!(tq.max - tq.min > 0.05 * tq.mean(), "torque ripple resolved");
}
