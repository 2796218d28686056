//! Transmission against the dissertation's own component test (section 4.1.2,
//! Figure 4-7): input held at 1800 rpm, 10000 N.m on the output, shifted from
//! 1st to 8th and back down, one gear a second.
#[path = "driveline_common/mod.rs"]
mod common;
use common::*;
use spool_numerics::integrator::{Integrator, IntegratorOptions, OdeSystem};
use spool_physics::driveline::components::transmission::Transmission;
use spool_physics::driveline::plant::DrivelineParams;

struct Rig {
    tr: Transmission,
    ratios: [f64; 8],
    omega_in: f64,
    load: f64,
    inertia: f64,
}

/// Gear at time t: 1 in [0, 1), 2 in [1, 2), ... 8 in [7, 8), then down: 7 in [8, 9) ... 1 from 14.
fn gear(t: f64) -> usize {
    let k = t.floor().max(0.0) as usize;
    if k < 8 {
        k + 1
    } else {
        (15 - k.min(14)).max(1)
    }
}

impl OdeSystem for Rig {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let g = self.ratios[gear(t) - 1];
        let f = self.tr.evaluate(self.omega_in, y[1], g, y[0]);
        dy[0] = f.twist_rate;
        dy[1] = (f.output_torque - self.load) / self.inertia;
    }
}

#[test]
fn figure_4_7_shift_1_to_8_and_back() {
    let prm = DrivelineParams::default();
    let tr = Transmission {
        stiffness: prm.transmission_stiffness,
        damping: prm.transmission_damping,
    };
    let (w_in, load) = (1800.0 * RPM, 10_000.0);
    let ratios = prm.gear_ratio;
    let rig = Rig {
        tr,
        ratios,
        omega_in: w_in,
        load,
        inertia: prm.output_shaft_inertia,
    };
    let y0 = [tr.steady_twist(load / ratios[0]), w_in / ratios[0]];
    let opts = IntegratorOptions::new(1e-8, vec![1e-8, 1e-7]);
    let mut integ = Integrator::new(rig, 0.0, &y0, opts).unwrap();
    let mut worst_overshoot = 0.0f64;
    for k in 1..=15 {
        let t_end = k as f64;
        let g = ratios[gear(t_end - 0.5) - 1];
        let prev = if k > 1 {
            ratios[gear(t_end - 1.5) - 1]
        } else {
            g
        };
        let (w_target, w_prev) = (w_in / g, w_in / prev);
        let mut overshoot = 0.0f64;
        integ
            .advance_to(t_end, |_, y| {
                // overshoot past the new speed, as a fraction of the speed step
                if (w_target - w_prev).abs() > 1e-9 {
                    let past = (y[1] - w_target) * (w_target - w_prev).signum();
                    overshoot = overshoot.max(past / (w_target - w_prev).abs());
                }
            })
            .unwrap();
        let y = integ.state().to_vec();
        let f = tr.evaluate(w_in, y[1], g, y[0]);
        println!(
            "gear {} (G {:.2}): output {:.1} rpm (expected {:.1}), input torque {:.1} N.m (expected {:.1}), overshoot {:.1} %",
            gear(t_end - 0.5),
            g,
            y[1] / RPM,
            w_target / RPM,
            f.input_torque,
            load / g,
            100.0 * overshoot
        );
        // settled within each second: speed and torque by the gear ratio
        assert!((y[1] - w_target).abs() < 1e-4 * w_target);
        assert!((f.input_torque - load / g).abs() < 1e-3 * load / g);
        worst_overshoot = worst_overshoot.max(overshoot);
        integ.reset(t_end, &y).unwrap();
    }
    // "rolls into steady state without ringing" (Table 4-2's k and c)
    assert!(worst_overshoot < 0.05, "overshoot {worst_overshoot}");
}
