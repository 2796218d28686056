//! The manifold plant: the pump units' total flow into the discharge volume,
//! the well draining it (both additions; see the components). Three states:
//! the manifold pressure and, for the bookkeeping, the volumes pumped in and
//! taken by the well. The volume stored by compression is C (p - p_start),
//! from the pressure, not integrated: pumped = well + stored is then a
//! linear invariant of the equations, which every Runge-Kutta and BDF step
//! keeps to round-off, so a test of it checks the equations, not the
//! integrator's tolerance.

use spool_numerics::held::Held;
use spool_numerics::integrator::{IntegratorOptions, OdeSystem};

use super::components::discharge_volume::DischargeVolume;
use super::components::well::Well;
use super::equipment::ManifoldEquipment;

/// Manifold gauge pressure p, Pa.
pub const PRESSURE: usize = 0;
/// Volume pumped in since the start, m^3.
pub const PUMPED: usize = 1;
/// Volume the well took since the start, m^3.
pub const WELL_VOLUME: usize = 2;
pub const DIM: usize = 3;

/// What the right-hand side reads, set between advances: the inputs and the
/// tunable well.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManifoldInputs {
    /// Sum of the pump units' flows, m^3/s.
    pub pump_flow: f64,
    /// p_well, Pa gauge.
    pub well_pressure: f64,
    /// k, Pa / (m^3/s)^2.
    pub friction_coefficient: f64,
}

/// What the FMU shows at a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManifoldOutputs {
    pub discharge_pressure: f64,
    pub well_flow_rate: f64,
    pub total_pump_flow: f64,
    pub friction_pressure: f64,
    pub pumped_volume: f64,
    pub well_volume: f64,
    pub stored_volume: f64,
}

/// The manifold's fixed part: the volume and the well law's blend, from the
/// equipment data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManifoldPlant {
    pub volume: DischargeVolume,
    pub laminar_blend_pressure: f64,
}

impl ManifoldPlant {
    pub fn new(e: &ManifoldEquipment) -> Self {
        ManifoldPlant {
            volume: DischargeVolume {
                volume: e.volume,
                bulk_modulus: e.bulk_modulus,
            },
            laminar_blend_pressure: e.laminar_blend_pressure,
        }
    }

    /// The well the inputs describe.
    pub fn well(&self, u: &ManifoldInputs) -> Well {
        Well {
            pressure: u.well_pressure,
            friction_coefficient: u.friction_coefficient,
            blend_pressure: self.laminar_blend_pressure,
        }
    }

    /// dy/dt: dp/dt = (K / V) (Q_pumps - Q_well(p)), then both flows.
    pub fn rhs(&self, y: &[f64], u: &ManifoldInputs, dy: &mut [f64]) {
        let q_well = self.well(u).flow(y[PRESSURE]);
        dy[PRESSURE] = self.volume.pressure_rate(u.pump_flow, q_well);
        dy[PUMPED] = u.pump_flow;
        dy[WELL_VOLUME] = q_well;
    }

    /// The steady start: the pressure at which the well takes what the pumps
    /// give (closed form), no volume counted yet.
    pub fn steady_state(&self, u: &ManifoldInputs) -> [f64; DIM] {
        let mut y = [0.0; DIM];
        y[PRESSURE] = self.well(u).pressure_at(u.pump_flow);
        y
    }

    /// The outputs at state `y`; `start_pressure` is the pressure the
    /// stored volume is counted from.
    pub fn outputs(&self, y: &[f64], u: &ManifoldInputs, start_pressure: f64) -> ManifoldOutputs {
        let well = self.well(u);
        let p = y[PRESSURE];
        let q_well = well.flow(p);
        ManifoldOutputs {
            discharge_pressure: p,
            well_flow_rate: q_well,
            total_pump_flow: u.pump_flow,
            friction_pressure: well.friction_pressure(q_well),
            pumped_volume: y[PUMPED],
            well_volume: y[WELL_VOLUME],
            stored_volume: self.volume.stored_volume(p, start_pressure),
        }
    }

    /// Time constant of the pressure about the steady state at `u`, s:
    /// C / (dQ_well/dp), i.e. (V / K) 2 k Q above the blend.
    pub fn time_constant(&self, u: &ManifoldInputs) -> f64 {
        let well = self.well(u);
        self.volume.capacitance() / well.flow_slope(well.pressure_at(u.pump_flow))
    }

    /// BDF (any well: a small friction coefficient makes the pressure fast
    /// and the equations stiff) at rtol 1e-6 as the other FMUs; 1 Pa and
    /// 1e-9 m^3 absolute.
    pub fn integrator_options(&self) -> IntegratorOptions {
        let mut atol = [0.0; DIM];
        atol[PRESSURE] = 1.0;
        atol[PUMPED] = 1e-9;
        atol[WELL_VOLUME] = 1e-9;
        IntegratorOptions::new(1e-6, atol.to_vec())
    }
}

/// The plant as the integrator sees it, with the inputs it holds.
pub struct ManifoldOde {
    plant: ManifoldPlant,
    held: Held<ManifoldInputs>,
    /// The pressure at the start, which the stored volume is counted from.
    start_pressure: f64,
}

impl ManifoldOde {
    pub fn new(plant: ManifoldPlant, inputs: ManifoldInputs, start_pressure: f64) -> Self {
        ManifoldOde {
            plant,
            held: Held::new(inputs),
            start_pressure,
        }
    }

    pub fn plant(&self) -> &ManifoldPlant {
        &self.plant
    }

    pub fn inputs(&self) -> ManifoldInputs {
        self.held.get()
    }

    pub fn set_inputs(&self, u: ManifoldInputs) {
        self.held.set(u);
    }

    pub fn start_pressure(&self) -> f64 {
        self.start_pressure
    }

    /// The outputs at `y` with the inputs `u` (those now set, which the
    /// next advance will hold).
    pub fn outputs(&self, y: &[f64], u: &ManifoldInputs) -> ManifoldOutputs {
        self.plant.outputs(y, u, self.start_pressure)
    }
}

impl OdeSystem for ManifoldOde {
    fn dim(&self) -> usize {
        DIM
    }

    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        self.plant.rhs(y, &self.held.get(), dy);
    }
}
