#![allow(dead_code)]
//! Helpers of the driveline validation tests.
use fmu_driveline::plant::*;
use spool_fmi::integrator::{Integrator, IntegratorOptions};

pub const RPM: f64 = std::f64::consts::PI / 30.0;
pub const LBFT: f64 = 1.355_817_948_331_400_4;
pub const HP: f64 = 745.699_871_582_270_2;
pub const GPM: f64 = 3.785_411_784e-3 / 60.0;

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

/// [`fmu_driveline::plant::advance`] to `t_end`, calling `on_step` with the outputs at every
/// accepted step and event.
pub fn run_to(
    integ: &mut Integrator<DrivelineOde>,
    t_end: f64,
    mut on_step: impl FnMut(f64, &DrivelineOutputs),
) {
    let (plant, inputs) = (integ.system().plant().clone(), integ.system().inputs());
    fmu_driveline::plant::advance(integ, t_end, |t, y, c| {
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
