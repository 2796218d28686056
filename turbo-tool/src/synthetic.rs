//! The example data set of `turbo-tool/examples/` (`compressor_example.csv`,
//! `turbine_example.csv`): synthetic manufacturer-style data, not a
//! measurement. Each row is the normalize step's own fitted forms
//! ([`CompressorForm`], [`TurbineForm`]) evaluated with the parameters of the
//! shipped generic maps (their `fit_parameters`, written by
//! `tools/maps/build_turbo_maps.py`), made dimensional at a wheel diameter
//! (eqs. 49-55 inverted) and rounded as a data sheet prints it. So the data
//! normalize cleanly, and the map they give can be checked against the forms
//! they came from. `cargo run -p spool-turbo --example make_example_data`
//! writes the files.
//!
//! The compressor file is referred data (speed in rpm, mass flow in kg/s,
//! efficiency in %, referred to [`T_REF`] and [`P_REF`]), the turbine file
//! corrected data (rpm/sqrt(K), kg sqrt(K)/(s kPa), a fraction): the two
//! ways data sheets come.

use crate::normalize::{CompressorForm, Device, NormalizeOptions, TurbineForm};
use crate::normalize::{corrected_mass_flow, tip_mach};
use serde_json::Value;
use std::fmt::Write;

/// Compressor wheel diameter of the example, m (Figure 5-1's wheel).
pub const COMPRESSOR_DIAMETER: f64 = 0.189;
/// Turbine wheel diameter of the example, m (Figure 5-2's wheel).
pub const TURBINE_DIAMETER: f64 = 0.177;
/// Reference temperature of the referred compressor data, K.
pub const T_REF: f64 = 298.0;
/// Reference pressure of the referred compressor data, kPa.
pub const P_REF: f64 = 100.0;
/// Referred speeds of the compressor's speed lines, rpm (c0 0.92 to 2.75).
pub const COMPRESSOR_SPEEDS: [f64; 5] = [16e3, 24e3, 32e3, 40e3, 48e3];
/// Surge-normalized index of the compressor points, the last the surge point
/// (the normalize default, 58/59).
const COMPRESSOR_P_IDX: [f64; 8] = [0.1, 0.25, 0.4, 0.55, 0.7, 0.82, 0.92, 58.0 / 59.0];
/// Corrected speeds of the turbine's speed lines, rpm/sqrt(K) (c0 0.58 to 1.75).
pub const TURBINE_SPEEDS: [f64; 5] = [600.0, 900.0, 1200.0, 1500.0, 1800.0];
/// Expansion ratios of the turbine points (those at the efficiency floor are
/// left out: a data sheet does not show them).
const TURBINE_ER: [f64; 8] = [1.2, 1.4, 1.7, 2.0, 2.5, 3.0, 3.5, 4.0];

fn numbers(v: &Value, what: &str) -> Result<Vec<f64>, String> {
    v.as_array()
        .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<_>>>())
        .ok_or_else(|| format!("fit_parameters: `{what}` is not a list of numbers"))
}

fn array<const N: usize>(v: &Value, what: &str) -> Result<[f64; N], String> {
    let x = numbers(v, what)?;
    x.try_into()
        .map_err(|x: Vec<f64>| format!("fit_parameters: `{what}` has {} numbers, not {N}", x.len()))
}

fn shipped(name: &str) -> Result<Value, String> {
    let p = crate::resources_dir().join(name);
    let text =
        std::fs::read_to_string(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
}

/// The forms of the shipped generic compressor map.
pub fn compressor_form() -> Result<CompressorForm, String> {
    let m = shipped("compressor_map.json")?;
    let q = &m["fit_parameters"];
    let e = &q["efficiency"];
    let mut efficiency = [0.0; 12];
    efficiency[..5].copy_from_slice(&array::<5>(&e["speed_line"], "speed_line")?);
    efficiency[5..9].copy_from_slice(&array::<4>(&e["low_speed_shape"], "low_speed_shape")?);
    efficiency[9..].copy_from_slice(&array::<3>(&e["high_speed_shape"], "high_speed_shape")?);
    // the generic map's efficiency reaches its floor at c0 = 0 over one table step
    let c0 = numbers(&m["c0"]["values"], "c0")?;
    Ok(CompressorForm {
        kappa: Device::Compressor.gas().kappa(),
        surge: array(&q["surge"], "surge")?,
        flow: array(&q["flow"], "flow")?,
        efficiency,
        efficiency_floor: NormalizeOptions::new(Device::Compressor, COMPRESSOR_DIAMETER)
            .efficiency_floor,
        blend_c0: e["transition_c0"]
            .as_f64()
            .ok_or("fit_parameters: `transition_c0` is not a number")?,
        zero_speed_c0: c0.get(1).copied().ok_or("the map's c0 axis is too short")?,
    })
}

/// The forms of the shipped generic turbine map.
pub fn turbine_form() -> Result<TurbineForm, String> {
    let m = shipped("turbine_map.json")?;
    let q = &m["fit_parameters"];
    Ok(TurbineForm {
        gamma: Device::Turbine.gas().gamma(),
        flow: array(&q["flow"], "flow")?,
        // the choke term's reference is Table 8-4's last column, which the
        // tabulated map goes beyond
        c0_ref: m["printed_c0_max"]
            .as_f64()
            .ok_or("turbine_map.json: `printed_c0_max` is not a number")?,
        efficiency: array(&q["efficiency"], "efficiency")?,
        efficiency_floor: NormalizeOptions::new(Device::Turbine, TURBINE_DIAMETER).efficiency_floor,
    })
}

/// `compressor_example.csv`: [`COMPRESSOR_SPEEDS`] x the P_idx points, at
/// [`COMPRESSOR_DIAMETER`], referred to [`T_REF`], [`P_REF`].
pub fn compressor_csv(form: &CompressorForm) -> String {
    let gas = Device::Compressor.gas();
    let d = COMPRESSOR_DIAMETER;
    let mut s = String::from(
        "# SYNTHETIC example data, not a measurement: the generic compressor map's fitted forms\n\
         # (spool_turbo::synthetic, `cargo run -p spool-turbo --example make_example_data`).\n\
         # Referred to 298 K, 100 kPa; wheel diameter 0.189 m. Normalize with:\n\
         #   spool turbo normalize --compressor compressor_example.csv --diameter 0.189 --t-ref 298 --p-ref 100\n\
         corrected_speed [rpm],pressure_ratio,corrected_mass_flow [kg/s],efficiency [%]\n",
    );
    for n_ref in COMPRESSOR_SPEEDS {
        let n_corr = n_ref / T_REF.sqrt();
        let c0 = tip_mach(n_corr, d, &gas);
        let pr_surge = form.surge(c0);
        for x in COMPRESSOR_P_IDX {
            let m_corr = corrected_mass_flow(form.flow(x, c0), d, &gas);
            writeln!(
                s,
                "{n_ref:.0},{:.4},{:.4},{:.1}",
                1.0 + x * (pr_surge - 1.0),
                m_corr * (P_REF * 1e3) / T_REF.sqrt(),
                100.0 * form.efficiency(x, c0)
            )
            .expect("writing to a String");
        }
    }
    s
}

/// `turbine_example.csv`: [`TURBINE_SPEEDS`] x the expansion ratios above the
/// efficiency floor, at [`TURBINE_DIAMETER`], in corrected units.
pub fn turbine_csv(form: &TurbineForm) -> String {
    let gas = Device::Turbine.gas();
    let d = TURBINE_DIAMETER;
    let mut s = String::from(
        "# SYNTHETIC example data, not a measurement: the generic turbine map's fitted forms\n\
         # (spool_turbo::synthetic, `cargo run -p spool-turbo --example make_example_data`).\n\
         # Corrected quantities (eqs. 49-50); wheel diameter 0.177 m. Normalize with:\n\
         #   spool turbo normalize --turbine turbine_example.csv --diameter 0.177\n\
         corrected_speed [rpm/sqrt(K)],expansion_ratio,corrected_mass_flow [kg*sqrt(K)/(s*kPa)],efficiency\n",
    );
    for n_corr in TURBINE_SPEEDS {
        let c0 = tip_mach(n_corr, d, &gas);
        for er in TURBINE_ER {
            let eta = form.efficiency(er, c0);
            if eta <= form.efficiency_floor + 1e-3 {
                continue;
            }
            let m_corr = corrected_mass_flow(form.flow(er, c0), d, &gas);
            writeln!(s, "{n_corr:.0},{er:.4},{:.5},{eta:.3}", m_corr * 1e3)
                .expect("writing to a String");
        }
    }
    s
}
