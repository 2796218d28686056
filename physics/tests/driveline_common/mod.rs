#![allow(dead_code)]
//! Helpers of the driveline validation tests.
use spool_numerics::integrator::{Integrator, IntegratorOptions};
use spool_physics::driveline::plant::*;

#[allow(unused_imports)] // each test binary uses some of them
pub use spool_units::{NM_PER_LBFFT as LBFT, RAD_S_PER_RPM as RPM, W_PER_HP as HP};
pub const GPM: f64 = spool_units::M3_PER_GALLON / 60.0;

pub fn plant() -> DrivelinePlant {
    DrivelinePlant::default_2500hp()
}

/// The plant in an integrator at `y0` with its chambers, inputs held in the
/// system.
pub fn integrator(
    plant: &DrivelinePlant,
    inputs: DrivelineInputs,
    chambers: Chambers,
    t0: f64,
    y0: &[f64],
    opts: IntegratorOptions,
) -> Integrator<DrivelineOde> {
    Integrator::new(
        DrivelineOde::new(plant.clone(), inputs, chambers),
        t0,
        y0,
        opts,
    )
    .unwrap()
}

/// [`spool_physics::driveline::plant::advance`] to `t_end`, calling `on_step` with the outputs at every
/// accepted step and event.
pub fn run_to(
    integ: &mut Integrator<DrivelineOde>,
    t_end: f64,
    mut on_step: impl FnMut(f64, &DrivelineOutputs),
) {
    let (plant, inputs) = (integ.system().plant().clone(), integ.system().inputs());
    spool_physics::driveline::plant::advance(integ, t_end, |t, y, c| {
        on_step(t, &plant.outputs(t, y, &inputs, c))
    })
    .unwrap();
}

/// Running time integrals of outputs over accepted steps (trapezoid).
#[derive(Default, Debug, Clone)]
pub struct Trapz {
    pub t0: Option<f64>,
    pub last: Option<(f64, f64)>,
    pub integral: f64,
    pub min: f64,
    pub max: f64,
}

impl Trapz {
    pub fn new() -> Self {
        Trapz {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            ..Default::default()
        }
    }
    pub fn add(&mut self, t: f64, v: f64) {
        if let Some((tl, vl)) = self.last {
            self.integral += 0.5 * (v + vl) * (t - tl);
        } else {
            self.t0 = Some(t);
        }
        self.last = Some((t, v));
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }
    pub fn mean(&self) -> f64 {
        match (self.t0, self.last) {
            (Some(a), Some((b, _))) if b > a => self.integral / (b - a),
            _ => f64::NAN,
        }
    }
}
