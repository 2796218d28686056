//! A state-based plant with its governor's load estimate appended as the last
//! state (`LoadEstimate`, a first-order filter of the load fraction), as the
//! engine FMU's plant: written once for the diesel (whose gains it
//! schedules) and the gas engine, whose droop both act on it. A model
//! supplies only its own part ([`EstimatedModel`]: variables, maps, build,
//! the plant's inputs from the port).

use std::path::Path;

use spool_fmi::declared::Declared;
use spool_fmi::model::ModelInfo;
use spool_fmi::variables::{RealVar, Values};
use spool_numerics::held::Held;
use spool_physics::engine::components::speed_reference::LoadEstimate;
use spool_physics::engine::diesel::{DieselInputs, DieselOutputs, DieselPlant};
use spool_physics::engine::gas::{GasInputs, GasOutputs, GasPlant};

use crate::engine_fmu::{EnginePlant, PortInputs};
use crate::engine_port::SharingVars;

/// What the wrapper needs of a state-based plant (the diesel's and the gas
/// engine's methods of these names).
pub trait StatePlant: Send + Sync + Sized + 'static {
    type Inputs;
    type Outputs: 'static;
    fn dim(&self) -> usize;
    fn state_nominal(&self) -> &[f64];
    fn omega_index(&self) -> usize;
    fn rated_speed(&self) -> f64;
    fn max_torque(&self, omega: f64) -> f64;
    fn inputs(&self, speed_setpoint: f64, load_torque: f64) -> Self::Inputs;
    fn steady_state(&self, inputs: &Self::Inputs) -> Result<Vec<f64>, String>;
    fn rhs_outputs(&self, y: &[f64], inputs: &Self::Inputs, dy: &mut [f64]) -> Self::Outputs;
    fn outputs(&self, y: &[f64], inputs: &Self::Inputs) -> Self::Outputs;
    fn load_fraction(out: &Self::Outputs) -> f64;
    fn brake_torque(out: &Self::Outputs) -> f64;
}

/// A model's own part: its variables and maps, how it builds its plant and
/// what the plant gets from the port at a load-fraction estimate.
pub trait EstimatedModel: StatePlant {
    type Maps: Send + 'static;
    type Params: 'static;
    /// Where the model keeps `speed_bias` and `droop`.
    const SHARING: SharingVars;
    /// Where it keeps `load_filter_time`.
    const LOAD_FILTER_TIME: RealVar;
    fn info() -> &'static ModelInfo;
    fn table() -> &'static [Declared<Self::Params, Self::Outputs>];
    fn load_maps(resources: &Path) -> Result<Self::Maps, String>;
    /// The plant for the fixed parameters now in `values`.
    fn build(maps: &Self::Maps, values: &Values) -> Result<Self, String>;
    /// The plant's inputs from the port's, with the governor regulating to
    /// `speed` (its reference at the load estimate, 0 once stalled) and its
    /// load estimate `load`.
    fn port_inputs(&self, port: &PortInputs, speed: f64, load: f64) -> Self::Inputs;
    /// The model's own inputs beyond the port's (the assists' commands),
    /// read before each step and held over it.
    type OwnInputs: Copy + PartialEq + Send + 'static;
    fn own_inputs(values: &Values) -> Self::OwnInputs;
    /// The plant's inputs with the model's own set.
    fn with_own_inputs(inputs: Self::Inputs, own: &Self::OwnInputs) -> Self::Inputs;
}

/// The plant, the filter whose state follows the plant's, and the model's
/// own inputs held over the step.
pub struct LoadEstimated<P: EstimatedModel> {
    pub plant: P,
    pub estimate: LoadEstimate,
    own: Held<P::OwnInputs>,
}

impl<P: EstimatedModel> LoadEstimated<P> {
    fn inputs(&self, y: &[f64], port: &PortInputs) -> P::Inputs {
        let load = y[self.plant.dim()];
        let speed = port.commanded_speed(self.plant.rated_speed(), load);
        P::with_own_inputs(self.plant.port_inputs(port, speed, load), &self.own.get())
    }
}

impl<P: EstimatedModel> EnginePlant for LoadEstimated<P> {
    type Maps = P::Maps;
    type Params = P::Params;
    type Outputs = P::Outputs;
    const SHARING: SharingVars = P::SHARING;

    fn info() -> &'static ModelInfo {
        P::info()
    }

    fn table() -> &'static [Declared<P::Params, P::Outputs>] {
        P::table()
    }

    fn load_maps(resources: &Path) -> Result<P::Maps, String> {
        P::load_maps(resources)
    }

    fn build(maps: &P::Maps, values: &Values) -> Result<Self, String> {
        Ok(LoadEstimated {
            plant: P::build(maps, values)?,
            estimate: LoadEstimate {
                time_constant: values.real(P::LOAD_FILTER_TIME),
            },
            own: Held::new(P::own_inputs(values)),
        })
    }

    fn tune(&self, values: &Values) -> bool {
        let own = P::own_inputs(values);
        self.own.update(|held| std::mem::replace(held, own) != own)
    }

    fn dim(&self) -> usize {
        self.plant.dim() + 1
    }

    fn omega_index(&self) -> usize {
        self.plant.omega_index()
    }

    /// The plant's states to 1e-6 of their scale; the estimate (a fraction)
    /// to 1e-6.
    fn atol(&self) -> Vec<f64> {
        let mut atol: Vec<f64> = self
            .plant
            .state_nominal()
            .iter()
            .map(|n| n * 1e-6)
            .collect();
        atol.push(1e-6);
        atol
    }

    fn rated_speed(&self) -> f64 {
        self.plant.rated_speed()
    }

    fn max_torque(&self, omega: f64) -> f64 {
        self.plant.max_torque(omega)
    }

    /// The plant's steady state, the estimate at its load fraction.
    fn steady_state(&self, speed: f64, load_torque: f64) -> Result<Vec<f64>, String> {
        let inputs = P::with_own_inputs(self.plant.inputs(speed, load_torque), &self.own.get());
        let mut y = self.plant.steady_state(&inputs)?;
        let load = P::load_fraction(&self.plant.outputs(&y, &inputs));
        y.push(load);
        Ok(y)
    }

    fn rhs(&self, _t: f64, y: &[f64], port: &PortInputs, dy: &mut [f64]) -> P::Outputs {
        let n = self.plant.dim();
        let out = self
            .plant
            .rhs_outputs(&y[..n], &self.inputs(y, port), &mut dy[..n]);
        dy[n] = self.estimate.rate(P::load_fraction(&out), y[n]);
        out
    }

    fn outputs(&self, _t: f64, y: &[f64], port: &PortInputs) -> P::Outputs {
        self.plant
            .outputs(&y[..self.plant.dim()], &self.inputs(y, port))
    }

    fn brake_torque(out: &P::Outputs) -> f64 {
        P::brake_torque(out)
    }
}

/// `StatePlant` for a plant whose methods have these names.
macro_rules! state_plant {
    ($plant:ty, $inputs:ty, $outputs:ty) => {
        impl StatePlant for $plant {
            type Inputs = $inputs;
            type Outputs = $outputs;
            fn dim(&self) -> usize {
                <$plant>::dim(self)
            }
            fn state_nominal(&self) -> &[f64] {
                <$plant>::state_nominal(self)
            }
            fn omega_index(&self) -> usize {
                self.layout().omega_e
            }
            fn rated_speed(&self) -> f64 {
                self.params().rated_speed
            }
            fn max_torque(&self, omega: f64) -> f64 {
                <$plant>::max_torque(self, omega)
            }
            fn inputs(&self, speed_setpoint: f64, load_torque: f64) -> $inputs {
                <$plant>::inputs(self, speed_setpoint, load_torque)
            }
            fn steady_state(&self, inputs: &$inputs) -> Result<Vec<f64>, String> {
                <$plant>::steady_state(self, inputs).map_err(|e| e.to_string())
            }
            fn rhs_outputs(&self, y: &[f64], inputs: &$inputs, dy: &mut [f64]) -> $outputs {
                <$plant>::rhs_outputs(self, y, inputs, dy)
            }
            fn outputs(&self, y: &[f64], inputs: &$inputs) -> $outputs {
                <$plant>::outputs(self, y, inputs)
            }
            fn load_fraction(out: &$outputs) -> f64 {
                out.load_fraction
            }
            fn brake_torque(out: &$outputs) -> f64 {
                out.brake_torque
            }
        }
    };
}

state_plant!(DieselPlant, DieselInputs, DieselOutputs);
state_plant!(GasPlant, GasInputs, GasOutputs);
