//! Torque converter against the dissertation's own component test (section
//! 4.1.1, Figures 4-5 and 4-6): impeller driven at 1800 rpm, 6000 lb-ft on the
//! turbine, lock-up clutch engaged at 5 s and released at 10 s.
#[path = "driveline_common/mod.rs"]
mod common;
use common::*;
use spool_numerics::integrator::{Integrator, IntegratorOptions, OdeSystem};
use spool_physics::driveline::components::torque_converter::TorqueConverter;
use spool_physics::driveline::plant::DrivelineParams;

struct Rig {
    tc: TorqueConverter,
    omega_i: f64,
    load: f64,
}

fn locked(t: f64) -> bool {
    (5.0..10.0).contains(&t)
}

impl OdeSystem for Rig {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let f = self
            .tc
            .evaluate(self.omega_i, y[0], y[1], self.load, locked(t));
        dy[0] = f.turbine_acceleration;
        dy[1] = f.torque_ratio_rate;
    }
}

#[test]
fn figures_4_5_and_4_6_lock_at_5_s_unlock_at_10_s() {
    let p = plant();
    let tc = p.converter().clone();
    let prm = DrivelineParams::default();
    let (w_i, load) = (1800.0 * RPM, 6000.0 * LBFT);
    let rig = Rig {
        tc: tc.clone(),
        omega_i: w_i,
        load,
    };
    // from rest, at the stall torque ratio
    let y0 = [0.0, tc.torque_ratio_target(0.0)];
    let opts = IntegratorOptions::new(1e-7, vec![1e-6, 1e-8]);
    let mut integ = Integrator::new(rig, 0.0, &y0, opts).unwrap();
    let mut trace: Vec<(f64, f64, f64, f64, f64)> = Vec::new(); // t, R_w, R_t, tau_i, w_t
    let mut rec = |t: f64, y: &[f64]| {
        let f = tc.evaluate(w_i, y[0], y[1], load, locked(t));
        trace.push((t, f.speed_ratio, f.torque_ratio, f.impeller_torque, y[0]));
    };
    for (t_end, reset) in [(5.0, true), (10.0, true), (15.0, false)] {
        integ.advance_to(t_end, &mut rec).unwrap();
        if reset {
            let y = integ.state().to_vec();
            integ.reset(t_end, &y).unwrap();
        }
    }
    let at = |t: f64| *trace.iter().find(|r| r.0 >= t).unwrap();

    // steady slip before the lock: R_t* C omega_I^2 = 6000 lb-ft
    let r_star = tc.steady_speed_ratio(w_i, load).unwrap();
    let tr_star = tc.torque_ratio_target(r_star);
    let s = at(4.99);
    println!(
        "unlocked steady: speed ratio {:.4} (expected {r_star:.4}), turbine {:.0} rpm, torque ratio {:.4}, \
         impeller torque {:.0} lb-ft (expected {:.0})",
        s.1,
        s.4 / RPM,
        s.2,
        s.3 / LBFT,
        load / tr_star / LBFT
    );
    assert!((s.1 - r_star).abs() < 1e-3);
    assert!((s.3 - load / tr_star).abs() < 1e-3 * load);
    // the impeller absorbs less than the load: torque multiplication
    assert!(s.3 < 0.8 * load && s.3 > 0.7 * load);

    // locked: turbine speed to the impeller's with k2, torque ratio to 1 with
    // k1, impeller torque rises to the load
    let k2 = prm.converter_clutch_time_constant;
    let l = at(5.0 + 5.0 * k2);
    let end_lock = at(9.99);
    println!(
        "locked: after 5 k2 speed ratio {:.4}; at 10 s speed ratio {:.5}, torque ratio {:.5}, impeller torque {:.0} lb-ft",
        l.1,
        end_lock.1,
        end_lock.2,
        end_lock.3 / LBFT
    );
    let slip0 = 1.0 - s.1;
    assert!(
        (1.0 - l.1 - slip0 * (-5.0f64).exp()).abs() < 1e-3,
        "first-order slip, eq. 40"
    );
    assert!((end_lock.1 - 1.0).abs() < 1e-6);
    assert!((end_lock.2 - 1.0).abs() < 1e-6);
    assert!((end_lock.3 - load).abs() < 1e-4 * load);
    // while the clutch engages the impeller torque rises monotonically
    // towards the load (it carries the turbine's acceleration on top)
    let peak_lock = trace
        .iter()
        .filter(|r| r.0 > 5.0 && r.0 < 10.0)
        .map(|r| r.3)
        .fold(0.0, f64::max);
    assert!(
        peak_lock > 0.99 * load && peak_lock < 1.2 * load,
        "{}",
        peak_lock / LBFT
    );

    // unlocked at 10 s: at a speed ratio of one the fluid transfers nothing,
    // the impeller torque drops, then rises as the slip grows; the torque
    // ratio rises fast
    let dip = trace
        .iter()
        .filter(|r| r.0 > 10.0 && r.0 < 10.5)
        .map(|r| r.3)
        .fold(f64::INFINITY, f64::min);
    let tr_01 = at(10.1).2;
    let e = at(14.99);
    println!(
        "unlocked again: impeller torque dips to {:.0} lb-ft, torque ratio {:.3} at 10.1 s, back to speed ratio {:.4} \
         and {:.0} lb-ft at 15 s",
        dip / LBFT,
        tr_01,
        e.1,
        e.3 / LBFT
    );
    assert!(dip < 0.25 * load, "impeller torque must drop on release");
    assert!(tr_01 > 1.05, "torque ratio increases rapidly on release");
    assert!((e.1 - r_star).abs() < 1e-3);
    assert!((e.3 - load / tr_star).abs() < 1e-3 * load);
}
