//! An engine of the series (dissertation chapter 5: one set of non-dimensional
//! maps for "a series of engine models"): a reference plant carried to a
//! rating, its rated power and speed, displacement and turbochargers in
//! parallel, with the turbocharger sized by equations 56-65
//! (`turbo_sizing`), and checked against itself at the rating. The diesel's
//! rules are below; the gas engine's are [`size_gas`]'s.
//!
//! What follows from the rating, each rule with its source:
//! - the wheels: eqs. 56-65 with the plant's own assumptions at the rating
//!   (volumetric efficiency, exhaust temperature and indicated efficiency
//!   from its maps at full load, its friction, manifold and ambient
//!   temperatures), one stage (the chapter sizes one; section 5.3's gensets
//!   are one-stage);
//! - rotor inertia: the reference rotor's x (D_C / D_C,ref)^5 (the wheel-
//!   radius scaling of the modeling notes);
//! - manifold and plenum volumes, friction power: x V_d / V_d,ref (volumes as
//!   multiples of the displacement, equal friction mean effective pressure;
//!   modeling notes);
//! - crankshaft inertia: x (V_d / V_d,ref)^(5/3) (mass with volume, radius
//!   squared with volume^(2/3) for a geometrically similar engine);
//! - the maximum-torque curve: the reference curve's shape through the
//!   rating, tau_max(w) x (P / w_r) / tau_max,ref(w_r) (the same torque rise
//!   at the rated mean effective pressure);
//! - the maximum-fueling curve: the fuel for that torque plus the friction at
//!   full load, 5 % above it so that full load is not held on the limit (as
//!   `tools/maps/build_engine_maps.py` derives the shipped curve);
//! - governor gains: x the same torque factor (fuel per unit speed error in
//!   proportion to the torque, so the calibration per unit of rated torque
//!   carries over);
//! - the smoke limit: `DieselParams::ONE_STAGE_AFR_MIN`.

use crate::engine::common::RPM;
use crate::engine::components::compressor::{CompressorFlow, CompressorMap};
use crate::engine::components::turbine::{TurbineFlow, TurbineMap};
use crate::engine::diesel::{DieselMaps, DieselParams, DieselPlant};
use crate::engine::gas::{
    GasMaps, GasParams, GasPlant, MATCH_BRAKE_EFFICIENCY, MATCH_PRESSURE_INDEX, REFERENCE_POWER,
};
use crate::engine::turbo_sizing::{self, SizingError, SizingInputs, SizingResult};
use std::fmt;

/// The design air-fuel ratio at the rating (eq. 56): 23, the default of
/// [`SizingInputs`] (lambda 1.6, clear of the one-stage smoke limit of 20).
pub const DESIGN_AIR_FUEL_RATIO: f64 = 23.0;

/// Headroom of the maximum-fueling curve over the fuel of the maximum torque.
const FUELING_HEADROOM: f64 = 1.05;

/// What an engine of the series is sized for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rating {
    /// Rated brake power, W.
    pub power: f64,
    /// Rated speed, rad/s.
    pub speed: f64,
    /// Displacement, m^3.
    pub displacement: f64,
    /// Turbochargers in parallel N_TC (eq. 59).
    pub turbochargers: f64,
    /// Air-fuel ratio at the rating (eq. 56).
    pub air_fuel_ratio: f64,
}

impl Rating {
    /// A rating at the design air-fuel ratio, with one turbocharger.
    pub fn new(power: f64, speed: f64, displacement: f64) -> Self {
        Rating {
            power,
            speed,
            displacement,
            turbochargers: 1.0,
            air_fuel_ratio: DESIGN_AIR_FUEL_RATIO,
        }
    }

    /// Rated torque, N.m.
    pub fn torque(&self) -> f64 {
        self.power / self.speed
    }

    /// Brake mean effective pressure at the rating (four-stroke), Pa.
    pub fn bmep(&self) -> f64 {
        4.0 * std::f64::consts::PI * self.torque() / self.displacement
    }
}

/// Why an engine could not be sized or does not hold together.
#[derive(Debug, Clone, PartialEq)]
pub enum SeriesError {
    /// The rating or a sizing input is out of range, or the maps cannot
    /// supply the pressure ratio (eqs. 56-65).
    Sizing(SizingError),
    /// The sized plant could not be built or solved at the rating.
    Plant(String),
    /// The sized plant runs at the rating but misses a check.
    Check(String),
}

impl fmt::Display for SeriesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SeriesError::Sizing(e) => write!(f, "{e}"),
            SeriesError::Plant(m) => write!(f, "the sized engine: {m}"),
            SeriesError::Check(m) => write!(f, "the sized engine does not hold together: {m}"),
        }
    }
}

impl std::error::Error for SeriesError {}

impl From<SizingError> for SeriesError {
    fn from(e: SizingError) -> Self {
        SeriesError::Sizing(e)
    }
}

/// The sized engine: its plant's parameters and maps, and the design point.
#[derive(Debug, Clone)]
pub struct SizedDiesel {
    pub rating: Rating,
    pub params: DieselParams,
    pub maps: DieselMaps,
    pub inputs: SizingInputs,
    pub sizing: SizingResult,
}

/// Where the sized engine runs at its rating, and the checks on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatedCheck {
    /// Brake power at rated speed and rated torque, W.
    pub power: f64,
    pub air_fuel_ratio: f64,
    pub compressor_c0: f64,
    pub compressor_p_idx: f64,
    pub turbine_c0: f64,
    pub turbine_expansion_ratio: f64,
}

/// The checks' tolerances: rated power within 3 %, the design air-fuel ratio
/// within 5 % (issue 16).
pub const POWER_TOLERANCE: f64 = 0.03;
pub const AIR_FUEL_RATIO_TOLERANCE: f64 = 0.05;

/// The chapter sizes one turbocharger stage: an engine of the series has one.
pub fn one_stage(turbo_stages: u32) -> Result<(), String> {
    if turbo_stages == 1 {
        Ok(())
    } else {
        Err("the chapter 5 method sizes one turbocharger stage: set turbo_stages 1".into())
    }
}

/// The sizing inputs that make eqs. 56-65 the plant's own assumptions at the
/// rating: indicated efficiency from the map at full load less the friction,
/// volumetric efficiency and exhaust temperature from the maps at full load,
/// the plant's manifold and ambient conditions, no filter or aftercooler
/// loss (the plant has none).
pub fn sizing_inputs(
    rating: &Rating,
    params: &DieselParams,
    maps: &DieselMaps,
) -> Result<SizingInputs, SizingError> {
    let w = rating.speed;
    let mut s = SizingInputs::new(rating.power, rating.displacement);
    s.speed_rpm = w / RPM;
    s.air_fuel_ratio = rating.air_fuel_ratio;
    s.parallel = rating.turbochargers;
    let friction = scaled_params(rating, params).friction.torque(w) * w;
    s.thermal_efficiency =
        maps.thermal_efficiency.eval(w, 1.0) * rating.power / (rating.power + friction);
    s.volumetric_efficiency = maps.volumetric_efficiency.eval(w, 1.0);
    s.exhaust_temperature = maps.exhaust_temperature.eval(w, 1.0);
    s.manifold_temperature = params.intake_manifold_temperature;
    s.ambient_pressure = params.ambient.pressure;
    s.ambient_temperature = params.ambient.temperature;
    s.validate()?;
    Ok(s)
}

/// The displacement rules (volumes, friction, crankshaft inertia), the
/// rating and the one-stage smoke limit; the wheels are the caller's.
fn scaled_params(rating: &Rating, reference: &DieselParams) -> DieselParams {
    let r = rating.displacement / reference.displacement;
    let mut p = reference.clone();
    p.turbo_stages = 1;
    p.displacement = rating.displacement;
    p.rated_speed = rating.speed;
    p.afr_min = DieselParams::ONE_STAGE_AFR_MIN;
    p.volume_compressor_interstage *= r;
    p.volume_intake *= r;
    p.volume_exhaust *= r;
    p.volume_turbine_interstage *= r;
    p.friction.power_idle *= r;
    p.friction.power_rated *= r;
    p.crank_inertia *= r.powf(5.0 / 3.0);
    p.single.parallel = rating.turbochargers;
    p
}

/// The maximum-torque curve through the rating, the fueling for it and the
/// gains per unit of torque (module doc).
fn scaled_maps(rating: &Rating, params: &DieselParams, reference: &DieselMaps) -> DieselMaps {
    let k = rating.torque() / reference.max_torque.eval(rating.speed);
    let max_torque = reference.max_torque.mapped(|_, tau| k * tau);
    let max_fueling = reference.max_fueling.mapped(|w, _| {
        let tau = max_torque.eval(w) + params.friction.torque(w);
        FUELING_HEADROOM * tau * w / (reference.thermal_efficiency.eval(w, 1.0) * params.lhv)
    });
    DieselMaps {
        max_torque,
        max_fueling,
        gain_schedule: reference.gain_schedule.scaled(k),
        ..reference.clone()
    }
}

/// The one-stage engine of the series for `rating` with the given wheel
/// diameters (compressor, turbine), m: the reference's parameters and maps
/// carried to the rating by the rules of the module doc.
pub fn engine_with_wheels(
    rating: &Rating,
    reference: &DieselParams,
    maps: &DieselMaps,
    (compressor_diameter, turbine_diameter): (f64, f64),
) -> (DieselParams, DieselMaps) {
    let mut params = scaled_params(rating, reference);
    params.single.compressor_diameter = compressor_diameter;
    params.single.turbine_diameter = turbine_diameter;
    params.single.inertia = reference.single.inertia
        * (compressor_diameter / reference.single.compressor_diameter).powi(5);
    let maps = scaled_maps(rating, &params, maps);
    (params, maps)
}

/// Size a one-stage engine of the series for `rating` from the reference
/// plant `reference` (its parameters and maps).
pub fn size_diesel(
    rating: &Rating,
    reference: &DieselParams,
    maps: &DieselMaps,
) -> Result<SizedDiesel, SeriesError> {
    let inputs = sizing_inputs(rating, reference, maps)?;
    let sizing = turbo_sizing::size(&inputs, &maps.compressor, &maps.turbine)?;
    let wheels = (sizing.compressor.diameter, sizing.turbine.diameter);
    let (params, maps) = engine_with_wheels(rating, reference, maps, wheels);
    Ok(SizedDiesel {
        rating: *rating,
        params,
        maps,
        inputs,
        sizing,
    })
}

impl SizedDiesel {
    /// The plant.
    pub fn plant(&self) -> Result<DieselPlant, SeriesError> {
        DieselPlant::new(self.params.clone(), self.maps.clone())
            .map_err(|e| SeriesError::Plant(e.to_string()))
    }

    /// Run the plant steady at rated speed and rated torque and check it: the
    /// rated power within [`POWER_TOLERANCE`], the design air-fuel ratio
    /// within [`AIR_FUEL_RATIO_TOLERANCE`], compressor and turbine inside
    /// their maps (below the last tip Mach number and expansion ratio
    /// tabulated), the compressor at least the design surge margin from
    /// surge.
    pub fn check(&self, plant: &DieselPlant) -> Result<RatedCheck, SeriesError> {
        let m = &self.maps;
        plant.rated_point(&self.rating)?.judge(
            &self.rating,
            self.inputs.surge_margin,
            &m.compressor,
            &m.turbine,
        )
    }
}

/// A plant's steady point at rated speed and rated torque, as the checks read it.
trait RatedPoint {
    fn rated_point(&self, r: &Rating) -> Result<RatedCheck, SeriesError>;
}

/// `RatedPoint` for a plant whose methods and outputs have these names (the
/// diesel's and the gas engine's).
macro_rules! rated_point {
    ($plant:ty) => {
        impl RatedPoint for $plant {
            fn rated_point(&self, r: &Rating) -> Result<RatedCheck, SeriesError> {
                let inputs = self.inputs(r.speed, r.torque());
                let y = self
                    .steady_state(&inputs)
                    .map_err(|e| SeriesError::Plant(format!("at the rating: {e}")))?;
                let o = self.outputs(&y, &inputs);
                let (c, t) = (&o.hp_compressor, &o.hp_turbine);
                Ok(RatedCheck::at(o.mechanical_power, o.air_fuel_ratio, c, t))
            }
        }
    };
}

rated_point!(DieselPlant);
rated_point!(GasPlant);

impl RatedCheck {
    fn at(power: f64, air_fuel_ratio: f64, c: &CompressorFlow, t: &TurbineFlow) -> Self {
        RatedCheck {
            power,
            air_fuel_ratio,
            compressor_c0: c.c0,
            compressor_p_idx: c.p_idx,
            turbine_c0: t.c0,
            turbine_expansion_ratio: t.expansion_ratio,
        }
    }

    /// The checks of [`SizedDiesel::check`] on this point; an error lists
    /// every one missed.
    fn judge(
        self,
        r: &Rating,
        surge_margin: f64,
        cm: &CompressorMap,
        tm: &TurbineMap,
    ) -> Result<RatedCheck, SeriesError> {
        let c = self;
        let misses = [
            (
                (c.power / r.power - 1.0).abs() > POWER_TOLERANCE,
                format!(
                    "it delivers {:.1} kW at the rating, not {:.1} kW (3 %)",
                    c.power / 1e3,
                    r.power / 1e3
                ),
            ),
            (
                (c.air_fuel_ratio / r.air_fuel_ratio - 1.0).abs() > AIR_FUEL_RATIO_TOLERANCE,
                format!(
                    "its air-fuel ratio at the rating is {:.2}, not the design {:.2} (5 %)",
                    c.air_fuel_ratio, r.air_fuel_ratio
                ),
            ),
            (
                c.compressor_c0 >= cm.flow.y_axis().last(),
                format!(
                    "the compressor runs at c0 {:.3}, at or beyond its map's {:.3}",
                    c.compressor_c0,
                    cm.flow.y_axis().last()
                ),
            ),
            (
                c.compressor_p_idx > 1.0 - surge_margin + 1e-3,
                format!(
                    "the compressor runs at P_idx {:.3}, closer to surge than the design margin {:.2}",
                    c.compressor_p_idx, surge_margin
                ),
            ),
            (
                c.turbine_c0 >= tm.flow.y_axis().last(),
                format!(
                    "the turbine runs at c0 {:.3}, at or beyond its map's {:.3}",
                    c.turbine_c0,
                    tm.flow.y_axis().last()
                ),
            ),
            (
                c.turbine_expansion_ratio >= tm.flow.x_axis().last(),
                format!(
                    "the turbine runs at expansion ratio {:.3}, at or beyond its map's {:.3}",
                    c.turbine_expansion_ratio,
                    tm.flow.x_axis().last()
                ),
            ),
        ];
        let failed: Vec<String> = misses
            .into_iter()
            .filter(|(miss, _)| *miss)
            .map(|(_, m)| m)
            .collect();
        if failed.is_empty() {
            Ok(c)
        } else {
            Err(SeriesError::Check(failed.join("; ")))
        }
    }
}

// ------------------------------------------------------------ the gas engine

/// The sized gas engine: its plant's parameters and the match it rests on.
#[derive(Debug, Clone)]
pub struct SizedGas {
    pub rating: Rating,
    pub params: GasParams,
    pub sizing: SizingResult,
}

/// A one-stage lean-burn gas engine of the series for `rating` (its
/// `air_fuel_ratio` is the fuel valve's), carried from the QSK60G-class
/// default: [`GasParams::scaled`] by the torque ratio k to the default's
/// maximum-torque curve at the rated speed and the displacement ratio r, then
/// the wheels from the chapter-5 match at the rating
/// (`GasPlant::match_turbocharger`: its compressor index, boost loss and the
/// data sheet's brake efficiency) times the ratio of the default's wheels to
/// its own match (the turbine's calibration carried over), the rotor inertia
/// x (D_C / D_C,ref)^5. At the default's speed and mean effective pressure
/// (r = k) this is `GasParams::scaled(k, k, ...)`: `engine_size` 1.
pub fn size_gas(rating: &Rating, maps: &GasMaps) -> Result<SizedGas, SeriesError> {
    let reference = GasParams::default();
    let plant = |p: GasParams| {
        GasPlant::new(p, maps.clone()).map_err(|e| SeriesError::Plant(e.to_string()))
    };
    let w = rating.speed;
    let k = maps.torque_ratio(rating.power, w);
    let r = rating.displacement / reference.displacement;
    let mut params = GasParams {
        air_fuel_ratio: rating.air_fuel_ratio,
        ..GasParams::scaled(k, r, w)
    };
    params.single.parallel = rating.turbochargers;
    let sizing =
        plant(params.clone())?.match_turbocharger(rating.power, w, MATCH_BRAKE_EFFICIENCY)?;
    let own = plant(reference.clone())?.match_turbocharger(
        REFERENCE_POWER,
        reference.rated_speed,
        MATCH_BRAKE_EFFICIENCY,
    )?;
    let d_c =
        sizing.compressor.diameter * reference.single.compressor_diameter / own.compressor.diameter;
    params.single.compressor_diameter = d_c;
    params.single.turbine_diameter =
        sizing.turbine.diameter * reference.single.turbine_diameter / own.turbine.diameter;
    params.single.inertia =
        reference.single.inertia * (d_c / reference.single.compressor_diameter).powi(5);
    Ok(SizedGas {
        rating: *rating,
        params,
        sizing,
    })
}

impl SizedGas {
    pub fn plant(&self, maps: &GasMaps) -> Result<GasPlant, SeriesError> {
        GasPlant::new(self.params.clone(), maps.clone())
            .map_err(|e| SeriesError::Plant(e.to_string()))
    }

    /// [`SizedDiesel::check`]'s checks on the gas plant, the compressor held
    /// to its match index (`MATCH_PRESSURE_INDEX`) as its surge margin.
    pub fn check(&self, plant: &GasPlant, maps: &GasMaps) -> Result<RatedCheck, SeriesError> {
        let (cm, tm) = (&maps.compressor, &maps.turbine);
        let margin = 1.0 - MATCH_PRESSURE_INDEX;
        plant
            .rated_point(&self.rating)?
            .judge(&self.rating, margin, cm, tm)
    }
}
