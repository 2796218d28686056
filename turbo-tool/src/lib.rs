//! `spool-turbo`: the chapter 5 turbocharger map toolkit as a command-line
//! tool (SPEC section 6). The maps and the sizing are the physics crate's
//! (`spool_physics::engine::components::{compressor, turbine}`,
//! `spool_physics::engine::turbo_sizing`); the normalization and fitting of
//! manufacturer data (`normalize`) live here, with the tool that uses them.
//! This crate reads arguments and files, builds the genset plants of section
//! 5.3 and prints results.
//!
//! Subcommands (see [`USAGE`]):
//! - `normalize --compressor DATA.csv --diameter D [--out MAP.json]` and
//!   `normalize --turbine DATA.csv --diameter D [--out MAP.json]`: section 5.1,
//!   equations 49-55;
//! - `size --power-kw W --displacement-l V [...] [--json]`: section 5.2,
//!   equations 56-65;
//! - `points ...`: steady operating points of a one-stage DieselPlant on the
//!   normalized maps (section 5.3, Figures 5-9 to 5-11).

pub mod normalize;
pub mod synthetic;

use crate::normalize::{self as norm, Device, NormalizeOptions, Referred};
use serde_json::{Value, json};
use spool_physics::engine::components::compressor::CompressorMap;
use spool_physics::engine::components::turbine::TurbineMap;
use spool_physics::engine::diesel::{DieselMaps, DieselOutputs, DieselParams, DieselPlant, MapSet};
use spool_physics::engine::series::{self, DESIGN_AIR_FUEL_RATIO, Rating};
use spool_physics::engine::turbo_sizing::{self as sizing, SizingInputs, SizingResult};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use spool_units::RAD_S_PER_RPM as RPM;

/// The command-line help.
pub const USAGE: &str = "\
spool-turbo: turbocharger maps of dissertation chapter 5

usage:
  spool-turbo normalize --compressor DATA.csv --diameter D [--out MAP.json] [options]
  spool-turbo normalize --turbine DATA.csv --diameter D [--out MAP.json] [options]
      D in metres. Options: --t-ref K --p-ref KPA (referred data columns [rpm], [kg/s]),
      --surge-index X (P_idx of each speed line's last point, default 58/59),
      --efficiency-floor F (default 0.2 compressor, 0.1 turbine), --tolerance T (default 0.01).
      Without --out the map is printed; the fit report goes to stderr.
      `spool-turbo normalize --help` lists the CSV columns and their units.
  spool-turbo size --power-kw W --displacement-l V [--speed-rpm N] [--afr R] [--parallel N] [--json]
                   [--fmu-params FILE] [options]
      Sizes the wheels (eqs. 56-65) with DieselEngine's own assumptions at the rating (its maps' volumetric
      and thermal efficiency and exhaust temperature at full load, its friction, 325 K manifold, 100 kPa
      and 298 K ambient; speed 1800 rpm, AFR 23, one turbocharger by default), then builds the engine
      DieselEngine's turbo_sizing 1 builds and checks it at its rating (power within 3 %, AFR within
      5 %, both wheels inside their maps, the surge margin kept). --fmu-params writes the start values
      that build it. Options that change the calculation only (not the engine):
      --thermal-efficiency --volumetric-efficiency --lhv-mj-kg --manifold-temperature-k
      --ambient-pressure-kpa --ambient-temperature-k --filter-loss-kpa --aftercooler-loss-kpa
      --surge-margin (0.12) --exhaust-temperature-k --turbine-outlet-loss-kpa --mechanical-efficiency (1)
      --compressor-map MAP.json --turbine-map MAP.json (default: the shipped generic maps)
  spool-turbo points --power-kw W --displacement-l V [--compressor-diameter D --turbine-diameter D]
      [--loads 20,40,60,80,100] [--speed-rpm N] [--parallel N] [--compressor-map F] [--turbine-map F]
      [--label NAME] [--json]
  spool-turbo points --table-5-1 [--loads ...] [--json]
      Section 5.3: the four gensets of Table 5-1 sized with the plant's own assumptions and simulated.
      Steady states of the one-stage engine of the series for the rating (engine::series: max torque
      through W at N, friction, volumes and inertias with displacement); without the diameters it
      sizes them first (the size options apply).
";

/// Parsed `--name value` options and bare flags.
#[derive(Debug, Default)]
pub struct Options {
    values: BTreeMap<String, String>,
    flags: Vec<String>,
    used: std::cell::RefCell<Vec<String>>,
}

const FLAGS: [&str; 3] = ["json", "help", "table-5-1"];

impl Options {
    /// Parse `args` (without the subcommand).
    pub fn parse(args: &[String]) -> Result<Self, String> {
        let mut o = Options::default();
        let mut i = 0;
        while i < args.len() {
            let a = &args[i];
            let Some(name) = a.strip_prefix("--") else {
                return Err(format!("unexpected argument `{a}` (options start with --)"));
            };
            let (name, inline) = match name.split_once('=') {
                Some((n, v)) => (n.to_string(), Some(v.to_string())),
                None => (name.to_string(), None),
            };
            if FLAGS.contains(&name.as_str()) {
                o.flags.push(name);
                i += 1;
                continue;
            }
            let v = match inline {
                Some(v) => v,
                None => {
                    i += 1;
                    args.get(i)
                        .cloned()
                        .ok_or_else(|| format!("option --{name} needs a value"))?
                }
            };
            if o.values.insert(name.clone(), v).is_some() {
                return Err(format!("option --{name} given twice"));
            }
            i += 1;
        }
        Ok(o)
    }

    pub fn flag(&self, name: &str) -> bool {
        self.flags.iter().any(|f| f == name)
    }

    pub fn str(&self, name: &str) -> Option<&str> {
        self.used.borrow_mut().push(name.to_string());
        self.values.get(name).map(String::as_str)
    }

    /// A number option; `None` when absent, an error when not a finite number.
    pub fn num(&self, name: &str) -> Result<Option<f64>, String> {
        match self.str(name) {
            None => Ok(None),
            Some(s) => match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(format!("option --{name}: `{s}` is not a finite number")),
            },
        }
    }

    pub fn required(&self, name: &str) -> Result<f64, String> {
        self.num(name)?
            .ok_or_else(|| format!("option --{name} is required"))
    }

    /// Error on options nobody asked for (typos).
    pub fn check_unused(&self) -> Result<(), String> {
        let used = self.used.borrow();
        for k in self.values.keys() {
            if !used.contains(k) {
                return Err(format!("unknown option --{k}"));
            }
        }
        Ok(())
    }
}

/// The shipped generic maps' folder (`fmu-engine/resources`).
pub fn resources_dir() -> PathBuf {
    spool_physics::engine::shipped_maps_dir()
}

fn read(path: &Path) -> Result<String, String> {
    std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))
}

/// The compressor and turbine maps: the files given, or the shipped ones.
pub fn turbo_maps(
    compressor: Option<&str>,
    turbine: Option<&str>,
) -> Result<(CompressorMap, TurbineMap), String> {
    let res = resources_dir();
    let cp = compressor.map_or_else(|| res.join("compressor_map.json"), PathBuf::from);
    let tp = turbine.map_or_else(|| res.join("turbine_map.json"), PathBuf::from);
    let c = CompressorMap::from_json(&cp.display().to_string(), &read(&cp)?)
        .map_err(|e| e.to_string())?;
    let t =
        TurbineMap::from_json(&tp.display().to_string(), &read(&tp)?).map_err(|e| e.to_string())?;
    Ok((c, t))
}

// ------------------------------------------------------------ normalize

/// `normalize`: returns (map JSON text, report text).
pub fn normalize(o: &Options) -> Result<(String, String), String> {
    let (device, path) = match (o.str("compressor"), o.str("turbine")) {
        (Some(p), None) => (Device::Compressor, p.to_string()),
        (None, Some(p)) => (Device::Turbine, p.to_string()),
        (Some(_), Some(_)) => return Err("give one of --compressor and --turbine, not both".into()),
        (None, None) => {
            return Err("normalize needs --compressor DATA.csv or --turbine DATA.csv".into());
        }
    };
    let d = o.required("diameter")?;
    let mut opts = NormalizeOptions::new(device, d);
    if let Some(x) = o.num("surge-index")? {
        opts.surge_point_index = x;
    }
    if let Some(x) = o.num("efficiency-floor")? {
        opts.efficiency_floor = x;
    }
    if let Some(x) = o.num("tolerance")? {
        opts.interpolation_tolerance = x;
    }
    let referred = Referred {
        temperature: o.num("t-ref")?,
        pressure: o.num("p-ref")?.map(|p| p * 1e3),
    };
    o.str("out");
    o.check_unused()?;
    let text = read(Path::new(&path))?;
    let pts = norm::parse_csv(&path, &text, device, referred).map_err(|e| e.to_string())?;
    let lines = norm::speed_lines(&path, &pts, device).map_err(|e| e.to_string())?;
    let (json, report) = match device {
        Device::Compressor => {
            let n = norm::normalize_compressor(&path, &lines, &opts).map_err(|e| e.to_string())?;
            let rep = format!(
                "compressor {path}: {} speed lines, {} points, D = {} m -> c0 up to {:.4}\n  \
                 surge line:  rms {:.2e}, max {:.2e} (pressure ratio; row {})\n  \
                 flow coeff.: rms {:.2e}, max {:.2e} ({:.2} % of the point; row {})\n  \
                 efficiency:  rms {:.2e}, max {:.2e} (row {})\n  \
                 table {} P_idx x {} c0, interpolation within {:.3} % of the fit",
                n.speed_lines,
                n.points,
                d,
                n.table.c0.last().copied().unwrap_or(0.0),
                n.surge_residuals.rms,
                n.surge_residuals.max_abs,
                n.surge_residuals.worst_row,
                n.flow_residuals.rms,
                n.flow_residuals.max_abs,
                100.0 * n.flow_residuals.max_rel,
                n.flow_residuals.worst_row,
                n.efficiency_residuals.rms,
                n.efficiency_residuals.max_abs,
                n.efficiency_residuals.worst_row,
                n.table.rows.len(),
                n.table.c0.len(),
                100.0 * n.table.interpolation_error
            );
            (n.to_json(&path), rep)
        }
        Device::Turbine => {
            let n = norm::normalize_turbine(&path, &lines, &opts).map_err(|e| e.to_string())?;
            let rep = format!(
                "turbine {path}: {} speed lines, {} points, D = {} m -> c0 up to {:.4}, ER up to {:.3}\n  \
                 flow coeff.: rms {:.2e}, max {:.2e} ({:.2} % of the point; row {})\n  \
                 efficiency:  rms {:.2e}, max {:.2e} (row {})\n  \
                 table {} ER x {} c0, interpolation within {:.3} % of the fit",
                n.speed_lines,
                n.points,
                d,
                n.table.c0.last().copied().unwrap_or(0.0),
                n.table.rows.last().copied().unwrap_or(1.0),
                n.flow_residuals.rms,
                n.flow_residuals.max_abs,
                100.0 * n.flow_residuals.max_rel,
                n.flow_residuals.worst_row,
                n.efficiency_residuals.rms,
                n.efficiency_residuals.max_abs,
                n.efficiency_residuals.worst_row,
                n.table.rows.len(),
                n.table.c0.len(),
                100.0 * n.table.interpolation_error
            );
            (n.to_json(&path), rep)
        }
    };
    let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
    // the file must read back as the engines read it
    match device {
        Device::Compressor => CompressorMap::from_json("(normalized map)", &text)
            .map(|_| ())
            .map_err(|e| e.to_string())?,
        Device::Turbine => TurbineMap::from_json("(normalized map)", &text)
            .map(|_| ())
            .map_err(|e| e.to_string())?,
    }
    Ok((text, report))
}

// ------------------------------------------------------------ size

/// The rating the options name: `--power-kw`, `--displacement-l`,
/// `--speed-rpm` (1800), `--parallel` (1), `--afr` (the design 23).
pub fn rating(o: &Options) -> Result<Rating, String> {
    let mut r = Rating::new(
        o.required("power-kw")? * 1e3,
        o.num("speed-rpm")?.unwrap_or(1800.0) * RPM,
        o.required("displacement-l")? * 1e-3,
    );
    r.turbochargers = o.num("parallel")?.unwrap_or(1.0);
    r.air_fuel_ratio = o.num("afr")?.unwrap_or(DESIGN_AIR_FUEL_RATIO);
    Ok(r)
}

/// The shipped DieselEngine plant (parameters and maps), the reference the
/// series is scaled from.
pub fn reference_engine() -> Result<(DieselParams, DieselMaps), String> {
    let maps = DieselMaps::from_dir(&resources_dir()).map_err(|e| e.to_string())?;
    Ok((DieselParams::default(), maps))
}

/// Sizing inputs from the options: the plant `(p, maps)`'s own assumptions
/// at the rating `r` (`series::sizing_inputs`), each overridden by its
/// option.
pub fn sizing_inputs(
    o: &Options,
    r: &Rating,
    (p, maps): &(DieselParams, DieselMaps),
) -> Result<SizingInputs, String> {
    let mut s = series::sizing_inputs(r, p, maps).map_err(|e| e.to_string())?;
    let set = |name: &str, f: &mut f64, scale: f64| -> Result<(), String> {
        if let Some(v) = o.num(name)? {
            *f = v * scale;
        }
        Ok(())
    };
    set("thermal-efficiency", &mut s.thermal_efficiency, 1.0)?;
    set("lhv-mj-kg", &mut s.lhv, 1e6)?;
    set("volumetric-efficiency", &mut s.volumetric_efficiency, 1.0)?;
    set("manifold-temperature-k", &mut s.manifold_temperature, 1.0)?;
    set("ambient-pressure-kpa", &mut s.ambient_pressure, 1e3)?;
    set("ambient-temperature-k", &mut s.ambient_temperature, 1.0)?;
    set("filter-loss-kpa", &mut s.filter_loss, 1e3)?;
    set("aftercooler-loss-kpa", &mut s.aftercooler_loss, 1e3)?;
    set("surge-margin", &mut s.surge_margin, 1.0)?;
    set("exhaust-temperature-k", &mut s.exhaust_temperature, 1.0)?;
    set("turbine-outlet-loss-kpa", &mut s.turbine_outlet_loss, 1e3)?;
    set("mechanical-efficiency", &mut s.mechanical_efficiency, 1.0)?;
    s.validate().map_err(|e| e.to_string())?;
    Ok(s)
}

/// The assumption options: given, the calculation is no longer the
/// DieselEngine's own.
const ASSUMPTIONS: [&str; 12] = [
    "thermal-efficiency",
    "lhv-mj-kg",
    "volumetric-efficiency",
    "manifold-temperature-k",
    "ambient-pressure-kpa",
    "ambient-temperature-k",
    "filter-loss-kpa",
    "aftercooler-loss-kpa",
    "surge-margin",
    "exhaust-temperature-k",
    "turbine-outlet-loss-kpa",
    "mechanical-efficiency",
];

/// The sizing result as JSON (diameters first, then the design points).
pub fn sizing_json(s: &SizingInputs, r: &SizingResult, tm: &TurbineMap) -> Value {
    let c = &r.compressor;
    let t = &r.turbine;
    json!({
        "compressor_diameter_m": c.diameter,
        "turbine_diameter_m": t.diameter,
        "parallel": s.parallel,
        "air_mass_flow_kg_s": c.air_mass_flow,
        "manifold_pressure_kpa": c.manifold_pressure / 1e3,
        "rotor_speed_rpm": c.rotor_speed / RPM,
        "compressor": {"pressure_ratio": c.pressure_ratio, "p_idx": c.p_idx, "c0": c.c0,
                       "flow_coefficient": c.flow_coefficient, "efficiency": c.efficiency,
                       "torque_nm": c.torque},
        "turbine": {"expansion_ratio": t.expansion_ratio, "inlet_pressure_kpa": t.inlet_pressure / 1e3,
                    "c0": t.c0, "flow_coefficient": t.flow_coefficient, "efficiency": t.efficiency,
                    "mass_flow_kg_s": t.mass_flow, "torque_nm": t.torque,
                    "c0_beyond_map": t.c0 > tm.flow.y_axis().last()},
    })
}

/// The DieselEngine of the series for the rating (`series::size_diesel` on
/// the shipped plant, what `turbo_sizing` 1 builds), checked at its rating:
/// JSON (with the FMU start values that build it) and text.
fn series_engine(r: &Rating, (p, maps): &(DieselParams, DieselMaps)) -> (Value, String) {
    let result = series::size_diesel(r, p, maps)
        .map_err(|e| e.to_string())
        .and_then(|e| {
            let c = e.check(&e.plant().map_err(|e| e.to_string())?);
            Ok((e, c))
        });
    let (e, check) = match result {
        Ok(v) => v,
        Err(m) => {
            let text = format!("\n  DieselEngine with turbo_sizing 1: cannot be built: {m}");
            return (json!({"error": m}), text);
        }
    };
    let params = fmu_start_values(r);
    let (checks, text) = match check {
        Ok(c) => (
            json!({"passed": true, "brake_power_kw": c.power / 1e3, "air_fuel_ratio": c.air_fuel_ratio,
                   "compressor_c0": c.compressor_c0, "compressor_p_idx": c.compressor_p_idx,
                   "turbine_c0": c.turbine_c0, "turbine_expansion_ratio": c.turbine_expansion_ratio}),
            format!(
                "checks passed at {:.0} rpm and rated torque: {:.1} kW (within 3 %), AFR {:.2} (within 5 % of {:.1}), \
                 compressor c0 {:.3} P_idx {:.3} (margin {:.2}), turbine c0 {:.3} ER {:.3}, inside both maps",
                r.speed / RPM,
                c.power / 1e3,
                c.air_fuel_ratio,
                r.air_fuel_ratio,
                c.compressor_c0,
                c.compressor_p_idx,
                e.inputs.surge_margin,
                c.turbine_c0,
                c.turbine_expansion_ratio
            ),
        ),
        Err(m) => (
            json!({"passed": false, "error": m.to_string()}),
            format!("checks failed: {m}"),
        ),
    };
    let d = &e.sizing;
    let text = format!(
        "\n  DieselEngine with turbo_sizing 1 (one stage, its own maps' assumptions at the rating: eta_th {:.3}, eta_v {:.3}, T_u {:.0} K): \
         D_C = {:.4} m, D_T = {:.4} m, rotor inertia {:.2e} kg.m2\n  {text}",
        e.inputs.thermal_efficiency,
        e.inputs.volumetric_efficiency,
        e.inputs.exhaust_temperature,
        d.compressor.diameter,
        d.turbine.diameter,
        e.params.single.inertia
    );
    let v = json!({
        "compressor_diameter_m": d.compressor.diameter,
        "turbine_diameter_m": d.turbine.diameter,
        "rotor_inertia_kgm2": e.params.single.inertia,
        "crank_inertia_kgm2": e.params.crank_inertia,
        "bmep_bar": r.bmep() / 1e5,
        "checks": checks,
        "fmu_params": params,
    });
    (v, text)
}

/// The DieselEngine start values that build the engine of rating `r`
/// (`spool run ... --params FILE`, fmpy's `start_values`): the sizing
/// switches and the rating. Not `shaft_inertia`: that is the driven train's
/// (a genset's alternator, a test cell's dynamometer), the scenario's to set.
fn fmu_start_values(r: &Rating) -> Value {
    json!({
        "turbo_sizing": 1,
        "turbo_stages": 1,
        "rated_power": r.power,
        "rated_speed": r.speed,
        "displacement": r.displacement,
        "turbochargers": r.turbochargers.round() as i64,
        "design_air_fuel_ratio": r.air_fuel_ratio,
    })
}

/// `size`: the JSON result and a human-readable text.
pub fn size(o: &Options) -> Result<(Value, String), String> {
    let r = rating(o)?;
    let reference = reference_engine()?;
    let s = sizing_inputs(o, &r, &reference)?;
    let (cm, tm) = turbo_maps(o.str("compressor-map"), o.str("turbine-map"))?;
    let own_assumptions = ASSUMPTIONS.iter().all(|n| o.str(n).is_none())
        && o.str("compressor-map").is_none()
        && o.str("turbine-map").is_none();
    let fmu_params = o.str("fmu-params").map(PathBuf::from);
    o.check_unused()?;
    let r_sized = sizing::size(&s, &cm, &tm).map_err(|e| e.to_string())?;
    let (engine, engine_text) = series_engine(&r, &reference);
    let mut v = sizing_json(&s, &r_sized, &tm);
    v["engine"] = engine;
    let c = &r_sized.compressor;
    let t = &r_sized.turbine;
    let mut text = format!(
        "engine {:.0} kW, {:.1} L at {:.0} rpm (BMEP {:.1} bar), AFR {:.1}, {} turbocharger(s)\n  \
         air {:.3} kg/s (eq. 56), manifold {:.1} kPa (eq. 57), compressor PR {:.3} (eq. 58)\n  \
         compressor design point P_idx {:.3}, c0 {:.3}, phi {:.4}, eta {:.3} -> D_C = {:.4} m (eq. 59), rotor {:.0} rpm\n  \
         turbine ER {:.3}, c0 {:.3}, phi {:.4}, eta {:.3} -> D_T = {:.4} m (eqs. 61-65)",
        s.power / 1e3,
        s.displacement * 1e3,
        s.speed_rpm,
        r.bmep() / 1e5,
        s.air_fuel_ratio,
        s.parallel,
        c.air_mass_flow,
        c.manifold_pressure / 1e3,
        c.pressure_ratio,
        c.p_idx,
        c.c0,
        c.flow_coefficient,
        c.efficiency,
        c.diameter,
        c.rotor_speed / RPM,
        t.expansion_ratio,
        t.c0,
        t.flow_coefficient,
        t.efficiency,
        t.diameter
    );
    if t.c0 > tm.flow.y_axis().last() {
        text.push_str(&format!(
            "\n  note: the turbine's c0 {:.3} lies beyond the map's {:.3}; the map is read at its edge, as the engine models read it",
            t.c0,
            tm.flow.y_axis().last()
        ));
    }
    if !own_assumptions {
        text.push_str("\n  (options above change this calculation only; the DieselEngine sizes with its own assumptions and maps:)");
    }
    text.push_str(&engine_text);
    if let Some(path) = fmu_params {
        let params = &v["engine"]["fmu_params"];
        if params.is_null() || v["engine"]["checks"]["passed"] != json!(true) {
            return Err(format!(
                "--fmu-params: the DieselEngine cannot be sized for this rating, so there are no start values to write{}",
                engine_text
            ));
        }
        if (r.turbochargers - r.turbochargers.round()).abs() > 1e-9 {
            return Err(
                "--fmu-params: the FMU's turbochargers is a whole number; give --parallel as one"
                    .into(),
            );
        }
        let body = serde_json::to_string_pretty(params).map_err(|e| e.to_string())?;
        std::fs::write(&path, body + "\n")
            .map_err(|e| format!("--fmu-params: cannot write {}: {e}", path.display()))?;
        text.push_str(&format!(
            "\n  wrote {} (DieselEngine start values: spool run ... --params FILE, or fmpy's start_values)",
            path.display()
        ));
    }
    Ok((v, text))
}

// ------------------------------------------------------------ gensets (section 5.3)

/// An engine of section 5.3: power, displacement, speed and its wheels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Genset {
    /// Rated power at `speed_rpm`, W (100 % load).
    pub power: f64,
    /// Displacement, m^3.
    pub displacement: f64,
    pub speed_rpm: f64,
    pub compressor_diameter: f64,
    pub turbine_diameter: f64,
    pub parallel: f64,
}

/// Table 5-1's four gensets (power kW, displacement L).
pub const TABLE_5_1: [(f64, f64); 4] = [
    (507.0, 15.0),
    (1470.0, 50.3),
    (1975.0, 60.2),
    (2515.0, 77.6),
];

impl Genset {
    /// Its rating at the design air-fuel ratio.
    pub fn rating(&self) -> Rating {
        Rating {
            turbochargers: self.parallel,
            ..Rating::new(self.power, self.speed_rpm * RPM, self.displacement)
        }
    }
}

/// The diesel plant of one genset: the one-stage engine of the series
/// (`series::engine_with_wheels`: the shipped plant carried to the genset's
/// rating) with the given wheels on the given compressor and turbine maps;
/// `reference`: the shipped plant ([`reference_engine`]).
pub fn genset_plant(
    g: &Genset,
    (p, maps): &(DieselParams, DieselMaps),
    compressor: &CompressorMap,
    turbine: &TurbineMap,
) -> Result<DieselPlant, String> {
    let mut maps = maps.clone();
    maps.compressor = compressor.clone();
    maps.turbine = turbine.clone();
    let wheels = (g.compressor_diameter, g.turbine_diameter);
    let (params, maps) = series::engine_with_wheels(&g.rating(), p, &maps, wheels);
    DieselPlant::new(params, maps).map_err(|e| e.to_string())
}

/// One steady operating point on the normalized maps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// Load fraction (brake torque over maximum torque).
    pub load: f64,
    pub outputs: DieselOutputs,
}

/// Steady states at the load fractions `loads` (section 5.3).
pub fn operating_points(
    plant: &DieselPlant,
    g: &Genset,
    loads: &[f64],
) -> Result<Vec<OperatingPoint>, String> {
    let w = g.speed_rpm * RPM;
    let tau_max = plant.max_torque(w);
    loads
        .iter()
        .map(|&l| {
            let inp = plant.inputs(w, l * tau_max);
            let y = plant
                .steady_state(&inp)
                .map_err(|e| format!("load {:.0} %: {e}", 100.0 * l))?;
            Ok(OperatingPoint {
                load: l,
                outputs: plant.outputs(&y, &inp),
            })
        })
        .collect()
}

/// Sizing inputs for a Table 5-1 engine at 1800 rpm: the plant's own
/// assumptions (`series::sizing_inputs`) at the design air-fuel ratio.
pub fn table_5_1_inputs(
    power_kw: f64,
    displacement_l: f64,
    (p, maps): &(DieselParams, DieselMaps),
) -> Result<SizingInputs, String> {
    let r = Rating::new(power_kw * 1e3, 1800.0 * RPM, displacement_l * 1e-3);
    series::sizing_inputs(&r, p, maps).map_err(|e| e.to_string())
}

/// One engine of the section 5.3 study.
#[derive(Debug, Clone)]
pub struct StudyEngine {
    pub genset: Genset,
    pub sizing: SizingResult,
    pub points: Vec<OperatingPoint>,
}

/// Section 5.3: size the four gensets of Table 5-1 on the maps (eqs. 56-65,
/// [`table_5_1_inputs`]) and simulate their steady states at `loads`.
pub fn section_5_3(
    cm: &CompressorMap,
    tm: &TurbineMap,
    loads: &[f64],
) -> Result<Vec<StudyEngine>, String> {
    let reference = reference_engine()?;
    TABLE_5_1
        .iter()
        .enumerate()
        .map(|(k, &(kw, l))| {
            let s = table_5_1_inputs(kw, l, &reference)?;
            let r = sizing::size(&s, cm, tm).map_err(|e| format!("engine {}: {e}", k + 1))?;
            let g = Genset {
                power: s.power,
                displacement: s.displacement,
                speed_rpm: s.speed_rpm,
                compressor_diameter: r.compressor.diameter,
                turbine_diameter: r.turbine.diameter,
                parallel: s.parallel,
            };
            let plant = genset_plant(&g, &reference, cm, tm)?;
            let points = operating_points(&plant, &g, loads)
                .map_err(|e| format!("engine {}: {e}", k + 1))?;
            Ok(StudyEngine {
                genset: g,
                sizing: r,
                points,
            })
        })
        .collect()
}

/// The points as JSON rows (for plotting: Figures 5-9 to 5-11).
pub fn points_json(label: &str, g: &Genset, pts: &[OperatingPoint]) -> Value {
    let rows: Vec<Value> = pts
        .iter()
        .map(|p| {
            let o = &p.outputs;
            let c = &o.hp_compressor;
            let t = &o.hp_turbine;
            json!({
                "load": p.load,
                "brake_power_kw": o.mechanical_power / 1e3,
                "air_fuel_ratio": o.air_fuel_ratio,
                "intake_manifold_pressure_kpa": o.intake_manifold_pressure / 1e3,
                "exhaust_manifold_pressure_kpa": o.exhaust_manifold_pressure / 1e3,
                "turbo_speed_rpm": o.turbo_speed / RPM,
                "compressor": {"p_idx": c.p_idx, "c0": c.c0, "flow_coefficient": c.flow_coefficient,
                               "pressure_ratio": c.pressure_ratio, "efficiency": c.efficiency,
                               "mass_flow_kg_s": c.mass_flow},
                "turbine": {"expansion_ratio": t.expansion_ratio, "c0": t.c0,
                            "flow_coefficient": t.flow_coefficient, "efficiency": t.efficiency,
                            "mass_flow_kg_s": t.mass_flow},
            })
        })
        .collect();
    json!({
        "kind": "operating_points",
        "label": label,
        "engine": {"power_kw": g.power / 1e3, "displacement_l": g.displacement * 1e3,
                   "speed_rpm": g.speed_rpm, "compressor_diameter_m": g.compressor_diameter,
                   "turbine_diameter_m": g.turbine_diameter, "parallel": g.parallel},
        "points": rows,
    })
}

fn parse_loads(s: &str) -> Result<Vec<f64>, String> {
    s.split(',')
        .map(|x| {
            let v: f64 = x
                .trim()
                .parse()
                .map_err(|_| format!("--loads: `{x}` is not a number"))?;
            if !(v > 0.0 && v <= 100.0) {
                return Err(format!("--loads: {v} is outside (0, 100] percent"));
            }
            Ok(v / 100.0)
        })
        .collect()
}

/// `points --table-5-1`: the section 5.3 study, every engine.
fn points_table_5_1(o: &Options) -> Result<(Value, String), String> {
    let (cm, tm) = turbo_maps(o.str("compressor-map"), o.str("turbine-map"))?;
    let loads = parse_loads(o.str("loads").unwrap_or("20,40,60,80,100"))?;
    o.check_unused()?;
    let study = section_5_3(&cm, &tm, &loads)?;
    let mut text = String::from(
        "section 5.3, Table 5-1 gensets (AFR 23 at rated, the plant's own assumptions)",
    );
    let mut engines = Vec::new();
    for (k, e) in study.iter().enumerate() {
        let label = format!(
            "engine {} ({:.0} kW, {:.1} L)",
            k + 1,
            e.genset.power / 1e3,
            e.genset.displacement * 1e3
        );
        text.push_str(&format!(
            "\n  {label}: D_C = {:.4} m, D_T = {:.4} m",
            e.genset.compressor_diameter, e.genset.turbine_diameter
        ));
        engines.push(points_json(&label, &e.genset, &e.points));
    }
    Ok((
        json!({"kind": "operating_points_set", "engines": engines}),
        text,
    ))
}

/// `points`: JSON and text.
pub fn points(o: &Options) -> Result<(Value, String), String> {
    if o.flag("table-5-1") {
        return points_table_5_1(o);
    }
    let reference = reference_engine()?;
    let s = sizing_inputs(o, &rating(o)?, &reference)?;
    let (cm, tm) = turbo_maps(o.str("compressor-map"), o.str("turbine-map"))?;
    let loads = parse_loads(o.str("loads").unwrap_or("20,40,60,80,100"))?;
    let label = o.str("label").unwrap_or("engine").to_string();
    let (dc, dt) = match (o.num("compressor-diameter")?, o.num("turbine-diameter")?) {
        (Some(c), Some(t)) => (c, t),
        (None, None) => {
            let r = sizing::size(&s, &cm, &tm).map_err(|e| e.to_string())?;
            (r.compressor.diameter, r.turbine.diameter)
        }
        _ => return Err("give both --compressor-diameter and --turbine-diameter, or neither (then they are sized)".into()),
    };
    for (n, v) in [("compressor-diameter", dc), ("turbine-diameter", dt)] {
        if !(v > 0.005 && v < 5.0) {
            return Err(format!("option --{n}: {v} m is outside (0.005, 5) m"));
        }
    }
    o.check_unused()?;
    let g = Genset {
        power: s.power,
        displacement: s.displacement,
        speed_rpm: s.speed_rpm,
        compressor_diameter: dc,
        turbine_diameter: dt,
        parallel: s.parallel,
    };
    let plant = genset_plant(&g, &reference, &cm, &tm)?;
    let pts = operating_points(&plant, &g, &loads)?;
    let mut text = format!(
        "{label}: {:.0} kW, {:.1} L, D_C {:.4} m, D_T {:.4} m\n  load   P_idx   c0_C   phi_C    PR     ER    c0_T   phi_T   AFR",
        g.power / 1e3,
        g.displacement * 1e3,
        dc,
        dt
    );
    for p in &pts {
        let c = &p.outputs.hp_compressor;
        let t = &p.outputs.hp_turbine;
        text.push_str(&format!(
            "\n  {:4.0}% {:6.3} {:6.3} {:7.4} {:6.3} {:6.3} {:6.3} {:7.4} {:5.1}",
            100.0 * p.load,
            c.p_idx,
            c.c0,
            c.flow_coefficient,
            c.pressure_ratio,
            t.expansion_ratio,
            t.c0,
            t.flow_coefficient,
            p.outputs.air_fuel_ratio
        ));
    }
    Ok((points_json(&label, &g, &pts), text))
}

/// Run a command line (without the program name); returns what to print on
/// stdout and on stderr.
pub fn run(args: &[String]) -> Result<(String, String), String> {
    let Some(cmd) = args.first() else {
        return Err(format!("no subcommand\n\n{USAGE}"));
    };
    if cmd == "--help" || cmd == "-h" || cmd == "help" {
        return Ok((USAGE.to_string(), String::new()));
    }
    let o = Options::parse(&args[1..])?;
    if o.flag("help") {
        let columns = if cmd == "normalize" {
            norm::CSV_HELP
        } else {
            ""
        };
        return Ok((format!("{USAGE}\n{columns}"), String::new()));
    }
    match cmd.as_str() {
        "normalize" => {
            let (map, report) = normalize(&o)?;
            match o.str("out") {
                Some(out) => {
                    std::fs::write(out, map + "\n")
                        .map_err(|e| format!("cannot write {out}: {e}"))?;
                    Ok((format!("{report}\nwrote {out}"), String::new()))
                }
                None => Ok((map, report)),
            }
        }
        "size" => {
            let (v, text) = size(&o)?;
            if o.flag("json") {
                Ok((v.to_string(), String::new()))
            } else {
                Ok((text, String::new()))
            }
        }
        "points" => {
            let (v, text) = points(&o)?;
            if o.flag("json") {
                Ok((v.to_string(), String::new()))
            } else {
                Ok((text, String::new()))
            }
        }
        other => Err(format!("unknown subcommand `{other}`\n\n{USAGE}")),
    }
}
