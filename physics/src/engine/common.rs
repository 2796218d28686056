//! Wiring the engine plants share (dissertation chapters 2, 3 and 5), written
//! once: the parameter and steady-state error types with the checks of a
//! steady state's inputs, the turbocharger train
//! (one stage, or two in series with interstage plenums: Appendix II
//! permutations 1-4). The steady-state solvers they use are
//! `spool_numerics::steady`; the chapter-5 matching of the maps to an engine
//! is `turbo_sizing`.
//!
//! Nothing here knows which engine uses it: the diesel feeds the
//! high-pressure compressor into its intake manifold, the gas engine into its
//! intercooler volume upstream of the throttle.

use crate::engine::components::ambient::Ambient;
use crate::engine::components::compressor::{Compressor, CompressorFlow, CompressorMap};
use crate::engine::components::friction::LinearFriction;
use crate::engine::components::gas::{GasProperties, P_FLOOR, T_FLOOR};
use crate::engine::components::plenum::AdiabaticPlenum;
use crate::engine::components::rotor::Rotor;
use crate::engine::components::turbine::{Turbine, TurbineFlow, TurbineMap};
use crate::engine::components::turbo_assist::{AssistPower, TurboAssist, TurboAssistParams};
use serde::{Deserialize, Serialize};
use std::fmt;

pub use spool_units::{NM_PER_LBFFT as LBFT, RAD_S_PER_RPM as RPM};

/// Bounds applied to states inside right-hand sides (never reached in
/// operation) so no product overflows for any finite state: engine speed,
/// rad/s; rotor speed, rad/s; pressure, Pa; temperature, K; controller
/// integrator (output units).
pub const W_CEIL: f64 = 1e4;
pub const WTC_CEIL: f64 = 1e6;
pub const P_CEIL: f64 = 1e9;
pub const T_CEIL: f64 = 1e5;
pub const X_CEIL: f64 = 1e3;

/// A parameter that is out of range.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    pub name: String,
    pub message: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "parameter {}: {}", self.name, self.message)
    }
}

impl std::error::Error for ParamError {}

impl ParamError {
    pub fn new(name: &str, message: impl Into<String>) -> Self {
        ParamError {
            name: name.into(),
            message: message.into(),
        }
    }
}

/// `Ok` if `v` is finite and > 0, else an error naming the parameter.
pub fn positive(name: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(
            name,
            format!("is {v}, must be a finite number > 0"),
        ))
    }
}

/// `Ok` if `v` is finite and >= 0, else an error naming the parameter.
pub fn non_negative(name: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError::new(name, "must be finite and >= 0"))
    }
}

/// Why no steady state was found.
#[derive(Debug, Clone, PartialEq)]
pub enum SteadyStateError {
    /// An input is NaN, infinite or out of range.
    InvalidInput { name: &'static str, value: f64 },
    /// The load exceeds what the engine can deliver at the commanded speed.
    InfeasibleLoad {
        load_torque: f64,
        max_torque: f64,
        speed: f64,
        reason: String,
    },
    /// The solver did not converge.
    NotConverged {
        load_torque: f64,
        max_torque: f64,
        speed: f64,
        residual: f64,
    },
}

impl fmt::Display for SteadyStateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SteadyStateError::InvalidInput { name, value } => {
                write!(
                    f,
                    "no steady state: input {name} = {value} is not a usable value"
                )
            }
            SteadyStateError::InfeasibleLoad {
                load_torque,
                max_torque,
                speed,
                reason,
            } => write!(
                f,
                "no steady state: load torque {:.0} N.m ({:.0} lb-ft) at {:.0} rpm {}; the maximum torque at that speed is {:.0} N.m ({:.0} lb-ft)",
                load_torque,
                load_torque / LBFT,
                speed / RPM,
                reason,
                max_torque,
                max_torque / LBFT
            ),
            SteadyStateError::NotConverged {
                load_torque,
                max_torque,
                speed,
                residual,
            } => write!(
                f,
                "no steady state found for load torque {:.0} N.m at {:.0} rpm (maximum torque there {:.0} N.m): solver stopped at scaled residual {:.2e}",
                load_torque,
                speed / RPM,
                max_torque,
                residual
            ),
        }
    }
}

impl std::error::Error for SteadyStateError {}

/// The operating point a steady state is sought at, its inputs checked; the
/// errors of the solve name it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyPoint {
    pub speed: f64,
    pub load_torque: f64,
    /// The maximum torque at `speed`, N.m.
    pub max_torque: f64,
}

impl SteadyPoint {
    /// Check, in this order, that the speed setpoint is finite and positive,
    /// the load torque finite, the controller's inputs usable (`controller`),
    /// and the load between the maximum torque and what friction holds with
    /// the fuel shut off (`shut`: how, e.g. "the fuel cut").
    pub fn check(
        speed: f64,
        load_torque: f64,
        controller: impl FnOnce() -> Result<(), SteadyStateError>,
        max_torque: impl FnOnce(f64) -> f64,
        friction: &LinearFriction,
        shut: &str,
    ) -> Result<Self, SteadyStateError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(SteadyStateError::InvalidInput {
                name: "speed_setpoint",
                value: speed,
            });
        }
        if !load_torque.is_finite() {
            return Err(SteadyStateError::InvalidInput {
                name: "load_torque",
                value: load_torque,
            });
        }
        controller()?;
        let point = SteadyPoint {
            speed,
            load_torque,
            max_torque: max_torque(speed),
        };
        if load_torque > point.max_torque {
            return Err(point.infeasible("exceeds the maximum torque"));
        }
        if load_torque < -friction.torque(speed) {
            return Err(point.infeasible(format!(
                "would drive the engine faster than its friction holds it with {shut}"
            )));
        }
        Ok(point)
    }

    /// The load cannot be carried at this point, for `reason`.
    pub fn infeasible(&self, reason: impl Into<String>) -> SteadyStateError {
        SteadyStateError::InfeasibleLoad {
            load_torque: self.load_torque,
            max_torque: self.max_torque,
            speed: self.speed,
            reason: reason.into(),
        }
    }

    /// The solver stopped at the scaled `residual`.
    pub fn not_converged(&self, residual: f64) -> SteadyStateError {
        SteadyStateError::NotConverged {
            load_torque: self.load_torque,
            max_torque: self.max_torque,
            speed: self.speed,
            residual,
        }
    }
}

/// One turbocharger stage: wheel diameters, units in parallel, rotor inertia.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurboStageParams {
    /// Compressor wheel diameter D_C, m.
    pub compressor_diameter: f64,
    /// Turbine wheel diameter D_T, m.
    pub turbine_diameter: f64,
    /// Identical turbochargers in parallel N_TC.
    pub parallel: f64,
    /// Rotor inertia of one turbocharger, kg m^2.
    pub inertia: f64,
}

impl TurboStageParams {
    /// Check every field is positive; errors name `prefix.field`.
    pub fn validate(&self, prefix: &str) -> Result<(), ParamError> {
        positive(
            &format!("{prefix}.compressor_diameter"),
            self.compressor_diameter,
        )?;
        positive(&format!("{prefix}.turbine_diameter"), self.turbine_diameter)?;
        positive(&format!("{prefix}.parallel"), self.parallel)?;
        positive(&format!("{prefix}.inertia"), self.inertia)
    }
}

// ------------------------------------------------------------ turbo train

/// The low-pressure stage of a two-stage train.
#[derive(Debug, Clone, PartialEq)]
pub struct LpStage {
    pub compressor: Compressor,
    pub turbine: Turbine,
    pub rotor: Rotor,
    /// Compressor interstage plenum (LP compressor -> HP compressor), eqs.
    /// 18-19, Table 2-4.
    pub compressor_interstage: AdiabaticPlenum,
    /// Turbine interstage plenum (HP turbine -> LP turbine).
    pub turbine_interstage: AdiabaticPlenum,
}

/// Turbocharging from ambient to a boost volume and from the exhaust manifold
/// to ambient: one stage (permutations 1 and 3) or two in series
/// (permutations 2 and 4; Figure 2-5, Figure 10-5).
#[derive(Debug, Clone, PartialEq)]
pub struct TurboTrain {
    pub ambient: Ambient,
    /// The high-pressure (or only) stage.
    pub hp_compressor: Compressor,
    pub hp_turbine: Turbine,
    pub hp_rotor: Rotor,
    pub lp: Option<LpStage>,
    /// The electric machine on the high-pressure rotor(s).
    pub assist: TurboAssist,
}

/// Where the train's states live in a plant's state vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurboIndices {
    pub omega_hp: usize,
    pub omega_lp: Option<usize>,
    /// Compressor interstage pressure and temperature.
    pub p_ci: Option<usize>,
    pub t_ci: Option<usize>,
    /// Turbine interstage pressure and temperature.
    pub p_ti: Option<usize>,
    pub t_ti: Option<usize>,
    /// Electrical energy the assist has used, J (a store: its rate is the
    /// drawn power; a steady state does not determine it).
    pub assist_energy: usize,
}

impl TurboIndices {
    /// One stage: its rotor at `omega_hp`, the assist's energy at
    /// `assist_energy`.
    pub const fn one_stage(omega_hp: usize, assist_energy: usize) -> Self {
        TurboIndices {
            omega_hp,
            omega_lp: None,
            p_ci: None,
            t_ci: None,
            p_ti: None,
            t_ti: None,
            assist_energy,
        }
    }

    /// Two stages: the rotors at `omega_hp` and the next index, the compressor
    /// interstage (p, T) after them, the turbine interstage (p, T) at
    /// `turbine_interstage` (after the exhaust manifold, whose gas it takes),
    /// the assist's energy at `assist_energy`.
    pub const fn two_stages(
        omega_hp: usize,
        turbine_interstage: usize,
        assist_energy: usize,
    ) -> Self {
        TurboIndices {
            omega_hp,
            omega_lp: Some(omega_hp + 1),
            p_ci: Some(omega_hp + 2),
            t_ci: Some(omega_hp + 3),
            p_ti: Some(turbine_interstage),
            t_ti: Some(turbine_interstage + 1),
            assist_energy,
        }
    }
}

/// The train's states, read with the bounds applied (ambient and zero for an
/// absent stage).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TurboState {
    pub omega_hp: f64,
    pub omega_lp: f64,
    pub p_ci: f64,
    pub t_ci: f64,
    pub p_ti: f64,
    pub t_ti: f64,
}

/// What every machine of the train does at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TurboFlows {
    pub state: TurboState,
    pub lp_compressor: CompressorFlow,
    pub hp_compressor: CompressorFlow,
    pub hp_turbine: TurbineFlow,
    pub lp_turbine: TurbineFlow,
    pub assist: AssistPower,
}

impl TurboTrain {
    /// Build the train: `hp` is the only stage when `lp` is `None`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        ambient: Ambient,
        compressor_map: &CompressorMap,
        turbine_map: &TurbineMap,
        hp: &TurboStageParams,
        lp: Option<(&TurboStageParams, f64, f64)>,
        air: GasProperties,
        exhaust: GasProperties,
        compressor_restriction: f64,
        rundown_time: f64,
        assist: &TurboAssistParams,
    ) -> Self {
        let compressor = |s: &TurboStageParams| Compressor {
            map: compressor_map.clone(),
            diameter: s.compressor_diameter,
            parallel: s.parallel,
            gas: air,
            restriction_coefficient: compressor_restriction,
        };
        let turbine = |s: &TurboStageParams| Turbine {
            map: turbine_map.clone(),
            diameter: s.turbine_diameter,
            parallel: s.parallel,
            gas: exhaust,
        };
        TurboTrain {
            ambient,
            hp_compressor: compressor(hp),
            hp_turbine: turbine(hp),
            hp_rotor: Rotor {
                inertia: hp.inertia,
                rundown_time,
            },
            lp: lp.map(|(s, v_ci, v_ti)| LpStage {
                compressor: compressor(s),
                turbine: turbine(s),
                rotor: Rotor {
                    inertia: s.inertia,
                    rundown_time,
                },
                compressor_interstage: AdiabaticPlenum {
                    volume: v_ci,
                    gas: air,
                },
                turbine_interstage: AdiabaticPlenum {
                    volume: v_ti,
                    gas: exhaust,
                },
            }),
            assist: assist.on_wheel(hp.compressor_diameter),
        }
    }

    /// Read the train's states from `y` through the bounds.
    #[inline]
    pub fn state(&self, y: &[f64], ix: &TurboIndices) -> TurboState {
        let amb = self.ambient;
        let get = |i: Option<usize>, lo: f64, hi: f64, absent: f64| match i {
            Some(i) => y[i].clamp(lo, hi),
            None => absent,
        };
        TurboState {
            omega_hp: y[ix.omega_hp].clamp(-WTC_CEIL, WTC_CEIL),
            omega_lp: get(ix.omega_lp, -WTC_CEIL, WTC_CEIL, 0.0),
            p_ci: get(ix.p_ci, P_FLOOR, P_CEIL, amb.pressure),
            t_ci: get(ix.t_ci, T_FLOOR, T_CEIL, amb.temperature),
            p_ti: get(ix.p_ti, P_FLOOR, P_CEIL, amb.pressure),
            t_ti: get(ix.t_ti, T_FLOOR, T_CEIL, amb.temperature),
        }
    }

    /// Compressors delivering into a boost volume at `p_boost`, turbines
    /// fed from the exhaust manifold at (`p_exh`, `t_exh`) (eqs. 9-16) and
    /// the assist commanded at `assist_power` (W, electrical).
    #[inline]
    pub fn evaluate(
        &self,
        s: &TurboState,
        p_boost: f64,
        p_exh: f64,
        t_exh: f64,
        assist_power: f64,
    ) -> TurboFlows {
        let amb = self.ambient;
        let (lpc, lpt, hp_out) = match &self.lp {
            Some(lp) => (
                lp.compressor
                    .evaluate(amb.pressure, amb.temperature, s.p_ci, s.omega_lp),
                lp.turbine
                    .evaluate(s.p_ti, s.t_ti, amb.pressure, s.omega_lp),
                s.p_ti,
            ),
            None => (
                CompressorFlow::default(),
                TurbineFlow::default(),
                amb.pressure,
            ),
        };
        let hpc = self
            .hp_compressor
            .evaluate(s.p_ci, s.t_ci, p_boost, s.omega_hp);
        let hpt = self.hp_turbine.evaluate(p_exh, t_exh, hp_out, s.omega_hp);
        TurboFlows {
            state: *s,
            lp_compressor: lpc,
            hp_compressor: hpc,
            hp_turbine: hpt,
            lp_turbine: lpt,
            assist: self.assist.evaluate(assist_power, s.omega_hp),
        }
    }

    /// At a steady state or a linearization the assist's energy is held at
    /// zero (rate -E, a stable pseudo-mode at -1 1/s): its rate is the
    /// drawn power, which nothing else depends on, so it would be a zero row
    /// of the Jacobian.
    #[inline]
    pub fn hold_stores(&self, ix: &TurboIndices, y: &[f64], dy: &mut [f64]) {
        dy[ix.assist_energy] = -y[ix.assist_energy];
    }

    /// Write the rotor accelerations (eq. 17), the interstage plenum rates
    /// (eqs. 18-19) and the assist's drawn power into `dy`.
    #[inline]
    pub fn write_rates(&self, f: &TurboFlows, ix: &TurboIndices, dy: &mut [f64]) {
        dy[ix.assist_energy] = f.assist.electrical_power;
        // the assist's torque is shared by the parallel rotors it drives
        let assist = f.assist.torque / self.hp_compressor.parallel;
        dy[ix.omega_hp] = self.hp_rotor.acceleration(
            f.hp_turbine.torque + assist,
            f.hp_compressor.torque,
            f.state.omega_hp,
        );
        let Some(lp) = &self.lp else { return };
        let s = &f.state;
        if let Some(i) = ix.omega_lp {
            dy[i] = lp
                .rotor
                .acceleration(f.lp_turbine.torque, f.lp_compressor.torque, s.omega_lp);
        }
        if let (Some(ip), Some(it)) = (ix.p_ci, ix.t_ci) {
            let (dp, dt) = lp.compressor_interstage.derivatives(
                s.p_ci,
                s.t_ci,
                f.lp_compressor.mass_flow,
                f.lp_compressor.outlet_temperature,
                f.hp_compressor.mass_flow,
            );
            dy[ip] = dp;
            dy[it] = dt;
        }
        if let (Some(ip), Some(it)) = (ix.p_ti, ix.t_ti) {
            let (dp, dt) = lp.turbine_interstage.derivatives(
                s.p_ti,
                s.t_ti,
                f.hp_turbine.mass_flow,
                f.hp_turbine.outlet_temperature,
                f.lp_turbine.mass_flow,
            );
            dy[ip] = dp;
            dy[it] = dt;
        }
    }

    /// A starting guess for the train's states at a boost pressure `p_boost`
    /// and exhaust manifold (`p_exh`, `t_exh`): equal stage pressure ratios,
    /// rotor speeds where the surge ratio is 25 % above the stage's ratio,
    /// 70 % efficient machines.
    pub fn guess(&self, p_boost: f64, p_exh: f64, t_exh: f64, ix: &TurboIndices, y: &mut [f64]) {
        let amb = self.ambient;
        let k = self.hp_compressor.gas.kappa();
        let ke = self.hp_turbine.gas.kappa();
        let surge_for = |pr: f64| 1.0 + (pr - 1.0) / 0.8;
        match (&self.lp, ix.omega_lp, ix.p_ci, ix.t_ci, ix.p_ti, ix.t_ti) {
            (Some(lp), Some(iwl), Some(ip1), Some(it1), Some(ip4), Some(it4)) => {
                let p1 = (amb.pressure * p_boost).sqrt();
                let t1 = amb.temperature * (1.0 + ((p1 / amb.pressure).powf(k) - 1.0) / 0.7);
                let p4 = (p_exh * amb.pressure).sqrt();
                y[ip1] = p1;
                y[it1] = t1;
                y[ip4] = p4;
                y[it4] = t_exh * (1.0 - 0.7 * (1.0 - (p4 / p_exh).powf(ke)));
                y[iwl] = lp
                    .compressor
                    .speed_for_surge_ratio(surge_for(p1 / amb.pressure), amb.temperature);
                y[ix.omega_hp] = self
                    .hp_compressor
                    .speed_for_surge_ratio(surge_for(p_boost / p1), t1);
            }
            _ => {
                y[ix.omega_hp] = self
                    .hp_compressor
                    .speed_for_surge_ratio(surge_for(p_boost / amb.pressure), amb.temperature);
            }
        }
    }
}
