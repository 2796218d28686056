//! Matching the generic non-dimensional turbocharger maps to an engine:
//! compressor and turbine wheel diameters (dissertation section 5.2,
//! equations 56-65).
//!
//! Compressor (section 5.2.1):
//! - air flow for the target power and air-fuel ratio, eq. 56:
//!   m_air = W R_AF / (eta_th E_LHV);
//! - intake manifold pressure from the speed-density equation of a four-stroke
//!   engine, eq. 57: P_m = 120 m_air R T_m / (eta_v N V_d) (N in rpm);
//! - required pressure ratio with the air-filter and aftercooler losses,
//!   eq. 58: PR_req = (P_m + P_loss2) / (P_atm - P_loss1);
//! - the design point on the map (Figure 5-8): along the line PR = PR_req of
//!   the surge-normalized map, the tip Mach number c0 whose efficiency is the
//!   highest among the points that keep the surge margin,
//!   P_idx = (PR_req - 1) / (PR_surge(c0) - 1) <= 1 - `surge_margin`
//!   (eq. 53); the flow coefficient there is phi_C,req;
//! - the wheel diameter, eq. 59:
//!   D_C = sqrt(m_air sqrt(R T_amb) / (N_TC phi_C,req (P_atm - P_loss1)));
//! - the compressor torque at the design point, eq. 60.
//!
//! Turbine (section 5.2.2): equations 61-65 in the five unknowns eta_T, P_u,
//! phi_T, c0_T, D_T, with the turbine flow m_T = m_air (1 + 1 / R_AF), the
//! rotor speed of the compressor, the exhaust temperature T_u and the outlet
//! pressure P_d = P_atm + `turbine_outlet_loss`. For a trial D_T, eq. 65 gives
//! c0_T; the flow equation (62 with 64) is solved for the expansion ratio by
//! bisection (the flow through a given wheel rises monotonically with the
//! inlet pressure); eqs. 63 and 61 then give the turbine torque, and D_T is
//! found where it balances the compressor torque (eq. 61 = eq. 60, times a
//! mechanical efficiency). Among several roots the one with the highest
//! turbine efficiency is kept.

use super::components::compressor::CompressorMap;
use super::components::gas::GasProperties;
use super::components::turbine::TurbineMap;
use spool_numerics::steady::bisect;
use std::f64::consts::PI;
use std::fmt;

/// The assumptions of equations 56-65, each with a documented default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizingInputs {
    /// Target brake power W, W (eq. 56). No default (required).
    pub power: f64,
    /// Displacement V_d, m^3 (eq. 57). No default (required).
    pub displacement: f64,
    /// Engine speed N at the design point, rpm (eq. 57). Default 1800 (a
    /// 60 Hz genset, Table 5-1's engines).
    pub speed_rpm: f64,
    /// Target air-fuel ratio R_AF at the design point (eq. 56). Default 23
    /// (lambda 1.6): the leanest whole number at which all four gensets of
    /// Table 5-1 (19.5-22.5 bar rated BMEP) fit the single-stage generic map
    /// with the default surge margin, and clear of the smoke limit of 20 the
    /// diesel plant enforces (Tier 2 gensets run lambda 1.6-1.9 at rated).
    pub air_fuel_ratio: f64,
    /// Brake thermal efficiency eta_th (eq. 56). Default 0.39: the shipped
    /// Table 8-8 map gives 0.41 (fuel to indicated work) at 1800 rpm, full
    /// load; the plant's friction takes about 6 % of rated power (QSK50-G4
    /// data sheet: 40 % brake efficiency at 100 % load).
    pub thermal_efficiency: f64,
    /// Fuel lower heating value E_LHV, J/kg (eq. 56). Default 42.8e6 (diesel).
    pub lhv: f64,
    /// Volumetric efficiency eta_v (eq. 57). Default 0.835: the shipped
    /// Table 8-6 map at 1800 rpm, full load.
    pub volumetric_efficiency: f64,
    /// Intake manifold temperature T_m, K (eq. 57). Default 325 (the diesel
    /// plant's aftercooler outlet, 52 degC).
    pub manifold_temperature: f64,
    /// Atmospheric pressure P_atm, Pa (eqs. 58, 59). Default 100 kPa (ISO 3046).
    pub ambient_pressure: f64,
    /// Ambient temperature T_amb, K (eq. 59). Default 298 (ISO 3046).
    pub ambient_temperature: f64,
    /// Air-filter pressure loss P_loss1, Pa (eq. 58). Default 0, as in the
    /// diesel plant, whose intake draws from the ambient chamber directly
    /// (a clean filter costs 2-3 kPa; pass it when sizing a real engine).
    pub filter_loss: f64,
    /// Aftercooler pressure loss P_loss2, Pa (eq. 58). Default 0, as in the
    /// diesel plant (a charge-air cooler costs 7-14 kPa at rated flow).
    pub aftercooler_loss: f64,
    /// A part of P_loss2 in proportion to the manifold pressure, a fraction
    /// of P_m (eq. 58: P_loss2 = `aftercooler_loss` + this x P_m). Default 0;
    /// the gas engine's match counts its throttle's pressure reserve here.
    pub boost_loss_fraction: f64,
    /// The compressor's design point: `None` (default) the most efficient
    /// point along PR = PR_req that keeps the surge margin; `Some(x)` the
    /// point at surge-normalized index x (Figure 5-8 read at a chosen index).
    pub pressure_index: Option<f64>,
    /// Surge margin in the surge-normalized index: the design point keeps
    /// P_idx <= 1 - margin (Figure 5-8). Default 0.12 (the boost stays at
    /// most 88 % of the surge boost at that speed).
    pub surge_margin: f64,
    /// Turbochargers in parallel N_TC (eqs. 59-61). Default 1.
    pub parallel: f64,
    /// Exhaust temperature upstream of the turbine T_u, K (eqs. 61, 64, 65).
    /// Default 840: the shipped Table 8-7 map at 1800 rpm, full load (843 K;
    /// the plant's exhaust manifold is adiabatic, so the turbine sees it).
    pub exhaust_temperature: f64,
    /// Turbine outlet pressure above ambient (exhaust system back pressure),
    /// Pa. Default 0: the dissertation takes P_d near ambient (section 5.2.2).
    pub turbine_outlet_loss: f64,
    /// Mechanical efficiency of the rotor (bearing losses):
    /// eta_m tau_T = tau_C. Default 1 (the dissertation's tau_T = tau_C and
    /// the plant's rotor, eq. 17).
    pub mechanical_efficiency: f64,
}

impl SizingInputs {
    /// The defaults above for an engine of `power` W and `displacement` m^3.
    pub fn new(power: f64, displacement: f64) -> Self {
        SizingInputs {
            power,
            displacement,
            speed_rpm: 1800.0,
            air_fuel_ratio: 23.0,
            thermal_efficiency: 0.39,
            lhv: 42.8e6,
            volumetric_efficiency: 0.835,
            manifold_temperature: 325.0,
            ambient_pressure: 100e3,
            ambient_temperature: 298.0,
            filter_loss: 0.0,
            aftercooler_loss: 0.0,
            boost_loss_fraction: 0.0,
            pressure_index: None,
            surge_margin: 0.12,
            parallel: 1.0,
            exhaust_temperature: 840.0,
            turbine_outlet_loss: 0.0,
            mechanical_efficiency: 1.0,
        }
    }

    /// Check every input; the error names the input and its allowed range.
    pub fn validate(&self) -> Result<(), SizingError> {
        let checks: [(&'static str, f64, f64, f64); 18] = [
            ("power", self.power, 1.0, 1e9),
            ("displacement", self.displacement, 1e-5, 10.0),
            ("speed_rpm", self.speed_rpm, 10.0, 1e5),
            ("air_fuel_ratio", self.air_fuel_ratio, 1.0, 1000.0),
            ("thermal_efficiency", self.thermal_efficiency, 0.01, 0.9),
            ("lhv", self.lhv, 1e6, 2e8),
            (
                "volumetric_efficiency",
                self.volumetric_efficiency,
                0.05,
                1.5,
            ),
            (
                "manifold_temperature",
                self.manifold_temperature,
                150.0,
                1000.0,
            ),
            ("ambient_pressure", self.ambient_pressure, 1e3, 1e7),
            (
                "ambient_temperature",
                self.ambient_temperature,
                150.0,
                400.0,
            ),
            (
                "filter_loss",
                self.filter_loss,
                0.0,
                0.5 * self.ambient_pressure,
            ),
            ("aftercooler_loss", self.aftercooler_loss, 0.0, 1e6),
            ("boost_loss_fraction", self.boost_loss_fraction, 0.0, 1.0),
            ("surge_margin", self.surge_margin, 0.0, 0.9),
            ("parallel", self.parallel, 1.0, 64.0),
            (
                "exhaust_temperature",
                self.exhaust_temperature,
                300.0,
                2000.0,
            ),
            ("turbine_outlet_loss", self.turbine_outlet_loss, 0.0, 1e6),
            (
                "mechanical_efficiency",
                self.mechanical_efficiency,
                0.1,
                1.0,
            ),
        ];
        let index = self
            .pressure_index
            .map(|x| ("pressure_index", x, 0.01, 1.0 - self.surge_margin));
        for (name, v, lo, hi) in checks.into_iter().chain(index) {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(SizingError::Input {
                    name,
                    value: v,
                    range: (lo, hi),
                });
            }
        }
        Ok(())
    }
}

/// Why no diameters were found.
#[derive(Debug, Clone, PartialEq)]
pub enum SizingError {
    /// An input is NaN, infinite or out of range.
    Input {
        name: &'static str,
        value: f64,
        range: (f64, f64),
    },
    /// The required pressure ratio cannot be reached on the map with the surge
    /// margin.
    PressureRatio { required: f64, available: f64 },
    /// No turbine diameter balances the compressor torque.
    Turbine(String),
}

impl fmt::Display for SizingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SizingError::Input { name, value, range } => write!(
                f,
                "sizing input {name} = {value} is outside the allowed range [{}, {}]",
                range.0, range.1
            ),
            SizingError::PressureRatio {
                required,
                available,
            } => write!(
                f,
                "the engine needs a compressor pressure ratio of {required:.3} (eqs. 56-58), but the map reaches only {available:.3} with the surge margin; lower the air-fuel ratio or the surge margin, or use two stages"
            ),
            SizingError::Turbine(m) => write!(f, "turbine sizing (eqs. 61-65): {m}"),
        }
    }
}

impl std::error::Error for SizingError {}

/// The design point on the compressor map and the diameter it gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CompressorDesign {
    /// Total air mass flow, kg/s (eq. 56).
    pub air_mass_flow: f64,
    /// Intake manifold pressure P_m, Pa (eq. 57).
    pub manifold_pressure: f64,
    /// Required pressure ratio (eq. 58).
    pub pressure_ratio: f64,
    /// Surge-normalized index at the design point (eq. 53).
    pub p_idx: f64,
    /// Tip Mach number at the design point.
    pub c0: f64,
    /// Required flow coefficient phi_C,req (Figure 5-8).
    pub flow_coefficient: f64,
    /// Map efficiency at the design point.
    pub efficiency: f64,
    /// Wheel diameter D_C, m (eq. 59).
    pub diameter: f64,
    /// Rotor speed omega_TC, rad/s (from c0, eq. 52).
    pub rotor_speed: f64,
    /// Torque to drive one compressor, N.m (eq. 60).
    pub torque: f64,
}

/// The turbine operating point that balances the compressor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurbineDesign {
    /// Total exhaust mass flow m_T, kg/s.
    pub mass_flow: f64,
    /// Expansion ratio P_u / P_d.
    pub expansion_ratio: f64,
    /// Turbine inlet pressure P_u, Pa.
    pub inlet_pressure: f64,
    /// Tip Mach number c0_T (eq. 65).
    pub c0: f64,
    /// Flow coefficient phi_T (eqs. 62, 64).
    pub flow_coefficient: f64,
    /// Efficiency eta_T (eq. 63).
    pub efficiency: f64,
    /// Wheel diameter D_T, m.
    pub diameter: f64,
    /// Torque of one turbine, N.m (eq. 61).
    pub torque: f64,
}

/// Both wheels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SizingResult {
    pub compressor: CompressorDesign,
    pub turbine: TurbineDesign,
}

/// Points scanned along the line PR = PR_req to find the design point.
const C0_SCAN: usize = 4000;

/// The design point (eta, P_idx, c0, phi) along PR = `pr` with the highest
/// efficiency among the points at P_idx <= `x_max` (Figure 5-8), or the
/// highest pressure ratio the map reaches with that margin.
fn most_efficient_design(
    map: &CompressorMap,
    pr: f64,
    x_max: f64,
    (c_lo, c_hi): (f64, f64),
) -> Result<(f64, f64, f64, f64), f64> {
    let mut best: Option<(f64, f64, f64, f64)> = None;
    let mut available: f64 = 1.0;
    for k in 0..=C0_SCAN {
        let c0 = c_lo + (c_hi - c_lo) * k as f64 / C0_SCAN as f64;
        let prs = map.surge.eval(c0);
        available = available.max(1.0 + x_max * (prs - 1.0));
        if prs <= 1.0 {
            continue;
        }
        let x = (pr - 1.0) / (prs - 1.0); // eq. 53
        if !(0.0..=x_max).contains(&x) {
            continue;
        }
        let phi = map.flow.eval(x, c0);
        let eta = map.efficiency.eval(x, c0);
        if phi > 0.0 && best.is_none_or(|b| eta > b.0) {
            best = Some((eta, x, c0, phi));
        }
    }
    best.ok_or(available)
}

/// The design point at the chosen index `x` along PR = `pr`: the tip Mach
/// number whose surge ratio puts `pr` at `x` (eq. 53), or the highest
/// pressure ratio the map reaches at that index.
fn design_at_index(
    map: &CompressorMap,
    pr: f64,
    x: f64,
    (c_lo, c_hi): (f64, f64),
) -> Result<(f64, f64, f64, f64), f64> {
    let prs = 1.0 + (pr - 1.0) / x;
    let c0 = bisect(c_lo, c_hi, |c| map.surge.eval(c) - prs)
        .ok_or(1.0 + x * (map.surge.eval(c_hi) - 1.0))?;
    Ok((map.efficiency.eval(x, c0), x, c0, map.flow.eval(x, c0)))
}

/// Compressor diameter (eqs. 56-60).
pub fn size_compressor(
    inp: &SizingInputs,
    map: &CompressorMap,
) -> Result<CompressorDesign, SizingError> {
    inp.validate()?;
    let air = GasProperties::AIR;
    // eq. 56
    let m_air = inp.power * inp.air_fuel_ratio / (inp.thermal_efficiency * inp.lhv);
    // eq. 57
    let p_m = 120.0 * m_air * air.r * inp.manifold_temperature
        / (inp.volumetric_efficiency * inp.speed_rpm * inp.displacement);
    // eq. 58
    let p_u = inp.ambient_pressure - inp.filter_loss;
    let pr_req = (p_m * (1.0 + inp.boost_loss_fraction) + inp.aftercooler_loss) / p_u;
    let ax = map.surge.axis();
    let (c_lo, c_hi) = (ax.first(), ax.last());
    let design = match inp.pressure_index {
        Some(x) => design_at_index(map, pr_req, x, (c_lo, c_hi)),
        None => most_efficient_design(map, pr_req, 1.0 - inp.surge_margin, (c_lo, c_hi)),
    };
    let (eta, x, c0, phi) = design.map_err(|available| SizingError::PressureRatio {
        required: pr_req,
        available,
    })?;
    // eq. 59
    let d = (m_air * (air.r * inp.ambient_temperature).sqrt() / (inp.parallel * phi * p_u)).sqrt();
    // eq. 52 (c0 = omega D / sqrt(gamma R T_u))
    let omega = c0 * air.sound_speed(inp.ambient_temperature) / d;
    // eq. 60
    let torque = m_air * air.cp * inp.ambient_temperature / (inp.parallel * eta * omega)
        * (pr_req.powf(air.kappa()) - 1.0);
    Ok(CompressorDesign {
        air_mass_flow: m_air,
        manifold_pressure: p_m,
        pressure_ratio: pr_req,
        p_idx: x,
        c0,
        flow_coefficient: phi,
        efficiency: eta,
        diameter: d,
        rotor_speed: omega,
        torque,
    })
}

/// The turbine at diameter `d`: solve the flow equation (62, 64, 65) for the
/// expansion ratio and return the point with its torque (eqs. 61, 63).
fn turbine_at(
    d: f64,
    m_unit: f64,
    omega: f64,
    t_u: f64,
    p_d: f64,
    map: &TurbineMap,
) -> Option<TurbineDesign> {
    let exh = GasProperties::EXHAUST;
    let c0 = omega * d / exh.sound_speed(t_u); // eq. 65
    let flow_at = |er: f64| map.flow.eval(er, c0) * d * d * er * p_d / (exh.r * t_u).sqrt(); // eqs. 62, 64
    let (mut lo, mut hi) = (1.0, 2.0);
    while flow_at(hi) < m_unit {
        hi *= 2.0;
        if hi > 1e4 {
            return None;
        }
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if flow_at(mid) < m_unit {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let er = 0.5 * (lo + hi);
    let phi = map.flow.eval(er, c0);
    let eta = map.efficiency.eval(er, c0); // eq. 63
    let torque = eta * m_unit * exh.cp * t_u / omega * (1.0 - er.powf(-exh.kappa())); // eq. 61
    Some(TurbineDesign {
        mass_flow: 0.0,
        expansion_ratio: er,
        inlet_pressure: er * p_d,
        c0,
        flow_coefficient: phi,
        efficiency: eta,
        diameter: d,
        torque,
    })
}

/// Turbine diameter (eqs. 61-65) for the compressor design `c`.
pub fn size_turbine(
    inp: &SizingInputs,
    c: &CompressorDesign,
    map: &TurbineMap,
) -> Result<TurbineDesign, SizingError> {
    inp.validate()?;
    let m_t = c.air_mass_flow * (1.0 + 1.0 / inp.air_fuel_ratio);
    let m_unit = m_t / inp.parallel;
    let p_d = inp.ambient_pressure + inp.turbine_outlet_loss;
    let t_u = inp.exhaust_temperature;
    let need = c.torque / inp.mechanical_efficiency;
    let at = |d: f64| turbine_at(d, m_unit, c.rotor_speed, t_u, p_d, map);
    // scan the diameter (log-spaced) for sign changes of tau_T - tau_C
    let n = 400;
    let (d_lo, d_hi) = (0.1 * c.diameter, 10.0 * c.diameter);
    let d_of = |k: usize| d_lo * (d_hi / d_lo).powf(k as f64 / n as f64);
    let mut best: Option<TurbineDesign> = None;
    let mut prev: Option<(f64, f64)> = None;
    for k in 0..=n {
        let d = d_of(k);
        let Some(t) = at(d) else {
            prev = None;
            continue;
        };
        let r = t.torque - need;
        if let Some((d0, r0)) = prev.filter(|p| p.1.signum() != r.signum()) {
            let (mut a, mut b) = (d0, d);
            let mut ra = r0;
            for _ in 0..80 {
                let m = 0.5 * (a + b);
                let rm = at(m).map_or(f64::NAN, |t| t.torque - need);
                if !rm.is_finite() {
                    break;
                }
                if rm.signum() == ra.signum() {
                    a = m;
                    ra = rm;
                } else {
                    b = m;
                }
            }
            if let Some(t) =
                at(0.5 * (a + b)).filter(|t| best.is_none_or(|bst| t.efficiency > bst.efficiency))
            {
                best = Some(t);
            }
        }
        prev = Some((d, r));
    }
    let mut t = best.ok_or_else(|| {
        SizingError::Turbine(format!(
            "no wheel between {:.3} and {:.3} m delivers the compressor torque {:.2} N.m at {:.0} rpm with {:.3} kg/s at {:.0} K",
            d_lo,
            d_hi,
            need,
            c.rotor_speed * 30.0 / PI,
            m_unit,
            t_u
        ))
    })?;
    t.mass_flow = m_t;
    Ok(t)
}

/// Both diameters (eqs. 56-65).
pub fn size(
    inp: &SizingInputs,
    compressor: &CompressorMap,
    turbine: &TurbineMap,
) -> Result<SizingResult, SizingError> {
    let c = size_compressor(inp, compressor)?;
    let t = size_turbine(inp, &c, turbine)?;
    Ok(SizingResult {
        compressor: c,
        turbine: t,
    })
}
