//! The skeleton both state-based plants share (dissertation sections 2.2 and
//! 3.1), written once: the parameters and maps they have by the same names,
//! the components they build from them the same way (the turbocharger train,
//! the exhaust manifold, the cylinders' intake and exhaust ports, the
//! crankshaft and its friction), the cylinders' load loop and starting
//! guesses, their state tables and the length guard on every evaluation.
//! What differs (the diesel's fuel governor; the gas engine's throttle, fuel
//! valve and wastegate) stays in `diesel` and `gas`.

use crate::engine::common::{ParamError, TurboStageParams, TurboTrain, non_negative, positive};
use crate::engine::components::ambient::Ambient;
use crate::engine::components::combustion::{
    CombustorExhaust, CombustorIntake, SpeedLoadMap, load_fraction,
};
use crate::engine::components::compressor::CompressorMap;
use crate::engine::components::crankshaft::Crankshaft;
use crate::engine::components::friction::LinearFriction;
use crate::engine::components::gas::GasProperties;
use crate::engine::components::plenum::AdiabaticPlenum;
use crate::engine::components::turbine::TurbineMap;
use crate::engine::components::turbo_assist::TurboAssistParams;
use crate::engine::diesel::{DieselMaps, DieselParams};
use crate::engine::gas::{GasMaps, GasParams};
use spool_numerics::steady::secant_fixed_point;

/// The parameters both plants have by the same names, copied out of either
/// (`EngineParams::from(&params)`). The plants' own structs stay flat: their
/// field paths and JSON are what the FMUs and tools set.
#[derive(Debug, Clone, Copy)]
pub struct EngineParams {
    turbo_stages: u32,
    displacement: f64,
    lhv: f64,
    ambient: Ambient,
    volume_exhaust: f64,
    volume_compressor_interstage: f64,
    volume_turbine_interstage: f64,
    single: TurboStageParams,
    hp: TurboStageParams,
    lp: TurboStageParams,
    friction: LinearFriction,
    crank_inertia: f64,
    speed_floor: f64,
    compressor_restriction: f64,
    turbo_rundown_time: f64,
    rated_speed: f64,
    stall_speed: f64,
    turbo_assist: TurboAssistParams,
}

/// The maps both plants read, copied out of either's set
/// (`EngineMaps::from(&maps)`).
#[derive(Debug, Clone)]
pub struct EngineMaps {
    compressor: CompressorMap,
    turbine: TurbineMap,
    volumetric_efficiency: SpeedLoadMap,
    thermal_efficiency: SpeedLoadMap,
    exhaust_temperature: SpeedLoadMap,
}

/// `From<&T>` for a view that copies the fields it names out of each plant's
/// `T`: the list is written once per view, whichever plant's struct.
macro_rules! shared_view {
    ($view:ident from [$($t:ident),+] $fields:tt) => {
        $(shared_view!(@one $view, $t, $fields);)+
    };
    (@one $view:ident, $t:ident, { $($f:ident),+ $(,)? }) => {
        impl From<&$t> for $view {
            fn from(p: &$t) -> Self {
                $view { $($f: Clone::clone(&p.$f)),+ }
            }
        }
    };
}

shared_view!(EngineParams from [DieselParams, GasParams] {
    turbo_stages, displacement, lhv, ambient, volume_exhaust,
    volume_compressor_interstage, volume_turbine_interstage, single, hp, lp,
    friction, crank_inertia, speed_floor, compressor_restriction, turbo_rundown_time,
    rated_speed, stall_speed, turbo_assist,
});
shared_view!(EngineMaps from [DieselMaps, GasMaps] {
    compressor, turbine, volumetric_efficiency, thermal_efficiency, exhaust_temperature,
});

impl EngineParams {
    /// Check the shared parameters are in range; a plant checks its own after.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.turbo_stages != 1 && self.turbo_stages != 2 {
            return Err(ParamError::new(
                "turbo_stages",
                format!("is {}, must be 1 or 2", self.turbo_stages),
            ));
        }
        positive("displacement", self.displacement)?;
        positive("lhv", self.lhv)?;
        positive("ambient.pressure", self.ambient.pressure)?;
        positive("ambient.temperature", self.ambient.temperature)?;
        positive("volume_exhaust", self.volume_exhaust)?;
        positive(
            "volume_compressor_interstage",
            self.volume_compressor_interstage,
        )?;
        positive("volume_turbine_interstage", self.volume_turbine_interstage)?;
        self.single.validate("single")?;
        self.hp.validate("hp")?;
        self.lp.validate("lp")?;
        self.friction
            .validate()
            .map_err(|m| ParamError::new("friction", m))?;
        positive("crank_inertia", self.crank_inertia)?;
        positive("speed_floor", self.speed_floor)?;
        positive("stall_speed", self.stall_speed)?;
        positive("turbo_rundown_time", self.turbo_rundown_time)?;
        positive("rated_speed", self.rated_speed)?;
        non_negative("compressor_restriction", self.compressor_restriction)?;
        self.turbo_assist
            .validate()
            .map_err(|m| ParamError::new("turbo_assist", m))
    }
}

/// Evaluations of the load loop inside a right-hand side (secant steps on
/// the fixed point; the maps are piecewise bilinear, so it converges in a
/// few).
const LOAD_PASSES: usize = 4;

/// The components both plants build the same way: the turbocharger train
/// (`single` alone, or `hp` and `lp` with the interstage plenums), the
/// exhaust manifold, the four-stroke cylinders' intake and exhaust ports,
/// the crankshaft and its friction.
#[derive(Debug, Clone)]
pub struct EngineCore {
    pub turbo: TurboTrain,
    pub exhaust_manifold: AdiabaticPlenum,
    pub intake_port: CombustorIntake,
    pub exhaust_port: CombustorExhaust,
    pub crankshaft: Crankshaft,
    pub friction: LinearFriction,
}

/// The cylinders at one state (eqs. 21-26): the load loop solved, and what
/// follows from the load.
#[derive(Debug, Clone, Copy)]
pub struct Cylinders<C> {
    /// Load fraction L the maps are read at (and that results).
    pub load: f64,
    /// Air drawn into the cylinders, kg/s (eq. 23).
    pub air: f64,
    /// Fuel injected, kg/s, and what the fuel controller reported with it.
    pub fuel: f64,
    pub control: C,
    /// Indicated, friction and brake torque, N.m (eqs. 26-27).
    pub indicated_torque: f64,
    pub friction_torque: f64,
    pub brake_torque: f64,
    /// Exhaust mass flow, kg/s, and temperature, K, leaving the cylinders.
    pub exhaust_mass_flow: f64,
    pub exhaust_temperature: f64,
}

impl EngineCore {
    pub fn new(p: &EngineParams, maps: EngineMaps) -> Self {
        let exh = GasProperties::EXHAUST;
        let two = p.turbo_stages == 2;
        let hp = if two { &p.hp } else { &p.single };
        let lp = (
            &p.lp,
            p.volume_compressor_interstage,
            p.volume_turbine_interstage,
        );
        EngineCore {
            turbo: TurboTrain::new(
                p.ambient,
                &maps.compressor,
                &maps.turbine,
                hp,
                two.then_some(lp),
                GasProperties::AIR,
                exh,
                p.compressor_restriction,
                p.turbo_rundown_time,
                &p.turbo_assist,
            ),
            exhaust_manifold: AdiabaticPlenum {
                volume: p.volume_exhaust,
                gas: exh,
            },
            intake_port: CombustorIntake {
                displacement: p.displacement,
                revolutions_per_cycle: 2.0,
                volumetric_efficiency: maps.volumetric_efficiency,
            },
            exhaust_port: CombustorExhaust {
                lhv: p.lhv,
                thermal_efficiency: maps.thermal_efficiency,
                exhaust_temperature: maps.exhaust_temperature,
                speed_floor: p.speed_floor,
            },
            crankshaft: Crankshaft {
                inertia: p.crank_inertia,
            },
            friction: p.friction,
        }
    }

    /// The cylinders at intake density `density` (kg/m^3) and crankshaft
    /// speed `omega` with a maximum torque `max_torque` there: the load L =
    /// tau_B / tau_max indexes the volumetric- and thermal-efficiency maps
    /// that determine tau_B, so the loop is solved by a fixed number of
    /// secant steps (the right-hand side stays smooth and deterministic).
    /// `fuel(air)` is the fuel controller: its fuel flow for the cylinders'
    /// air flow, with what it reports.
    #[inline]
    pub fn cylinders<C>(
        &self,
        density: f64,
        omega: f64,
        max_torque: f64,
        fuel: impl Fn(f64) -> (f64, C),
    ) -> Cylinders<C> {
        let tau_f = self.friction.torque(omega);
        // One pass of the loop: the load the maps are read at -> the load
        // that results.
        let pass = |load: f64| {
            let air = self.intake_port.air_mass_flow(density, omega, load);
            let (m_f, control) = fuel(air);
            let tau_i = self.exhaust_port.indicated_torque(m_f, omega, load);
            let next = load_fraction(tau_i - tau_f, max_torque);
            (next, air, m_f, control, tau_i)
        };
        let load = secant_fixed_point(|l| pass(l).0, 0.5, LOAD_PASSES);
        let (load, air, fuel, control, tau_i) = pass(load);
        Cylinders {
            load,
            air,
            fuel,
            control,
            indicated_torque: tau_i,
            friction_torque: tau_f,
            brake_torque: tau_i - tau_f,
            exhaust_mass_flow: self.exhaust_port.exhaust_mass_flow(air, fuel),
            exhaust_temperature: self.exhaust_port.exhaust_temperature(omega, load),
        }
    }

    /// A starting guess of the fuel flow that holds `load_torque` against
    /// friction at `omega` and load fraction `load`.
    pub fn fuel_guess(&self, load_torque: f64, omega: f64, load: f64) -> f64 {
        let tau_f = self.friction.torque(omega);
        self.exhaust_port.fuel_for(load_torque + tau_f, omega, load)
    }

    /// A starting guess of the exhaust manifold (pressure, temperature) at
    /// `omega` and `load` downstream of a boost pressure `p_boost`: the
    /// cylinders' exhaust temperature, a little below the boost (a turbine
    /// taking the pressure drop), above ambient.
    pub fn exhaust_guess(&self, omega: f64, load: f64, p_boost: f64) -> (f64, f64) {
        let t_exh = self.exhaust_port.exhaust_temperature.eval(omega, load);
        let p3 = (0.9 * p_boost).max(1.1 * self.turbo.ambient.pressure);
        (p3, t_exh)
    }
}

/// A plant's state names and typical magnitudes (for error-control
/// tolerances), in state-vector order: one table per turbocharger train.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateTable {
    pub names: &'static [&'static str],
    pub nominal: &'static [f64],
}

/// A plant's evaluation at `y` (its rates into `dy` when given), or the
/// default outputs with `dy` untouched when `y` or `dy` holds fewer than
/// `dim` states: a caller's short slice is answered, never indexed past.
#[inline]
pub fn evaluate_checked<O: Default>(
    dim: usize,
    y: &[f64],
    dy: Option<&mut [f64]>,
    evaluate: impl FnOnce(Option<&mut [f64]>) -> O,
) -> O {
    if y.len() < dim || dy.as_ref().is_some_and(|dy| dy.len() < dim) {
        return O::default();
    }
    evaluate(dy)
}
