//! From manufacturer-style turbocharger data to the generic non-dimensional,
//! surge-normalized maps the engine models read (dissertation chapter 5,
//! sections 5.1.1-5.1.4, equations 49-55; Appendix I, equations 66-67 and 70).
//!
//! Input: speed lines of corrected speed N_corr = N / sqrt(T_u) (eq. 50),
//! pressure ratio (compressor p_out / p_in) or expansion ratio (turbine
//! p_in / p_out), corrected mass flow m_corr = m sqrt(T_u) / P_u (eq. 49) and
//! isentropic efficiency, plus the wheel diameter D (a CSV: [`parse_csv`]).
//!
//! Steps (section 5.1):
//! 1. non-dimensional form: phi = m_corr sqrt(R) / D^2 (eqs. 51, 54) and
//!    c0 = (2 pi / 60) N_corr D / sqrt(gamma R) (eqs. 52, 55);
//! 2. compressor only: the surge line. The last (highest pressure ratio)
//!    point of each measured speed line is its surge point; it is placed at
//!    P_idx = `surge_point_index` (default 58/59, the last row of Table 8-2
//!    that still carries flow: the map's own surge line PR_surge, where the
//!    flow has rolled off to zero, lies one table step beyond the last
//!    stable point), and PR_surge(c0) is fitted with the isentropic Euler-head
//!    form PR_surge = (1 + c0^2 (s0 + s1 c0 + s2 c0^2))^(gamma/(gamma-1))
//!    by linear least squares (nalgebra SVD); it tends to 1 as c0 -> 0;
//! 3. a physical form fitted by least squares (Levenberg-Marquardt on a
//!    finite-difference Jacobian, nalgebra LU for the steps), the same
//!    families the shipped generic maps were built with
//!    (`tools/maps/build_turbo_maps.py`, modeling notes):
//!    - compressor flow on the surge-normalized index x = P_idx (eq. 53):
//!      phi = phi0(c0) (1 - a(c0) x - b(c0) x^n) (1 - x^K)^(1/K), the last
//!      factor the ellipse (zero-slope-line) roll-off to zero at surge
//!      (section 5.1.3); phi0 = k c0 / (1 + (k c0 / phi_ch)^p)^(1/p) is the
//!      flow at PR = 1, linear in tip speed at low speed (similar velocity
//!      triangles) and choking at phi_ch; a and b pass from a low-speed to a
//!      high-speed value with g = 1 / (1 + (c0 / c_g)^m);
//!    - compressor efficiency: eta = max(f, f + (eta_line(c0) - f) S(x, c0)
//!      min(1, c0 / c_z)), f the floor (0.2, Table 8-3), eta_line a skewed
//!      bowl in speed around the best-efficiency speed, S a shape in x that
//!      rises from 0 at PR = 1 (no work) to 1 near surge, blended between a
//!      low-speed and a high-speed shape;
//!    - turbine flow as a nozzle with the centrifugal head of the spinning
//!      rotor throttling it at low expansion ratio:
//!      phi = phi_max (1 - ER^-K)^m (1 - B (c0/c0_ref)^2)
//!      times (1 - A(c0) exp(-(ER - 1) / lambda(c0))),
//!      A = A_max (c0/c_a)^q / (1 + (c0/c_a)^q); the throttling fades over
//!      lambda(c0) = 1.25 (ER_c - 1), ER_c = (1 + (gamma-1)/2 (c0/2)^2)^(gamma/(gamma-1))
//!      the isentropic pressure ratio of the tip speed (the form and factor of
//!      tools/maps/build_turbo_maps.py, which built the generic map); B is the
//!      small drop of the choked flow with speed, c0_ref the data's top c0;
//!    - turbine efficiency against blade speed ratio,
//!      eta = max(f, eta_max - c |BSR - BSR_opt|^w),
//!      BSR = c0 sqrt((gamma - 1) / 8) / sqrt(1 - ER^(-(gamma-1)/gamma)),
//!      f the floor (0.1, Table 8-5);
//! 4. extrapolation: the fitted forms are evaluated on the whole rectangle,
//!    c0 from 0 to the highest measured speed line, P_idx from 0 (PR = 1) to 1
//!    (compressor), ER from 1 to the highest measured ratio (turbine);
//! 5. tabulation: the grid starts at the dissertation's 60 x 60 and is
//!    refined (intervals halved along the axis that needs it) until bilinear
//!    interpolation stays within `interpolation_tolerance` (1 %) of the fit at
//!    every cell's edge midpoints and centre, measured against
//!    max(|fit|, 10 % of the map's largest value); the compressor's last
//!    P_idx interval, where the flow rolls off to zero at surge, is linear by
//!    design (section 5.1.3) and not checked, nor are the turbine's cells
//!    below ER = 1.05, where the blade speed ratio diverges as ER -> 1 and
//!    the efficiency ridge along its best value narrows as sqrt(ER - 1) (no
//!    grid resolves that limit; Table 8-5's second row shows it) while the
//!    turbine does almost no work; and efficiency cells touching the floor
//!    (the fit clamped, a kink the table's floor represents) are not
//!    checked;
//! 6. the fit residuals at every data point are reported (root mean square,
//!    largest, and the row of the largest).

use nalgebra::{DMatrix, DVector};
use serde_json::{Value, json};
use spool_physics::engine::components::compressor::CompressorMap;
use spool_physics::engine::components::gas::GasProperties;
use spool_physics::engine::components::turbine::TurbineMap;
use std::fmt;

/// rpm to rad/s.
use spool_units::RAD_S_PER_RPM as RPM;

// ------------------------------------------------------------------ data

/// A problem with the data; names the file and, where it is one row's fault,
/// the row (1-based among the data rows) and its line in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct DataError {
    pub file: String,
    /// Data row (1 = the first row after the header); None for the file as a
    /// whole, Some(0) for the header.
    pub row: Option<usize>,
    /// Line in the file (1-based).
    pub line: Option<usize>,
    pub message: String,
}

impl DataError {
    fn file(file: &str, message: impl Into<String>) -> Self {
        DataError {
            file: file.to_string(),
            row: None,
            line: None,
            message: message.into(),
        }
    }
    fn row(file: &str, row: usize, line: usize, message: impl Into<String>) -> Self {
        DataError {
            file: file.to_string(),
            row: Some(row),
            line: Some(line),
            message: message.into(),
        }
    }
}

impl fmt::Display for DataError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.row, self.line) {
            (Some(0), Some(l)) => write!(f, "{}: header (line {l}): {}", self.file, self.message),
            (Some(r), Some(l)) => write!(f, "{}: row {r} (line {l}): {}", self.file, self.message),
            _ => write!(f, "{}: {}", self.file, self.message),
        }
    }
}

impl std::error::Error for DataError {}

/// Which machine the data describe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Device {
    Compressor,
    Turbine,
}

impl Device {
    fn ratio_names(self) -> &'static [&'static str] {
        match self {
            Device::Compressor => &["pressure_ratio", "pr"],
            Device::Turbine => &["expansion_ratio", "er", "pressure_ratio", "pr"],
        }
    }
    /// The gas of eqs. 51-55: air for the compressor, exhaust for the turbine
    /// (modeling notes, Wahlstrom & Eriksson).
    pub fn gas(self) -> GasProperties {
        match self {
            Device::Compressor => GasProperties::AIR,
            Device::Turbine => GasProperties::EXHAUST,
        }
    }
}

/// Reference conditions of "referred" data (speed in rpm and mass flow in
/// kg/s, referred to T_ref and p_ref: N_ref = N sqrt(T_ref / T_u),
/// m_ref = m sqrt(T_u / T_ref) p_ref / P_u); converted to eqs. 49-50 as
/// N_corr = N_ref / sqrt(T_ref), m_corr = m_ref sqrt(T_ref) / p_ref.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Referred {
    /// Reference temperature, K (needed by `[rpm]` and `[kg/s]` columns).
    pub temperature: Option<f64>,
    /// Reference pressure, Pa (needed by a `[kg/s]` column).
    pub pressure: Option<f64>,
}

/// One measured point, in the dissertation's corrected quantities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DataPoint {
    /// Data row (1-based, after the header).
    pub row: usize,
    /// Line in the file (1-based).
    pub line: usize,
    /// Corrected speed N_corr, rpm / sqrt(K) (eq. 50).
    pub speed: f64,
    /// Pressure ratio p_out / p_in (compressor) or expansion ratio
    /// p_in / p_out (turbine).
    pub ratio: f64,
    /// Corrected mass flow m_corr, kg sqrt(K) / (s Pa) (eq. 49).
    pub mass_flow: f64,
    /// Isentropic efficiency, 1.
    pub efficiency: f64,
}

/// The column names and units [`parse_csv`] accepts, with their meaning
/// (case-insensitive; a unit in square brackets after the name). One text
/// file, so that `spool-turbo normalize --help` and `spool turbo normalize
/// --help` (Python) say the same.
pub const CSV_HELP: &str = include_str!("csv_columns.txt");

struct Column {
    index: usize,
    factor: f64,
}

fn split_header(cell: &str) -> (String, String) {
    let c = cell.trim().trim_matches('"');
    match c.find('[') {
        Some(i) => {
            let name = c[..i].trim().to_ascii_lowercase();
            let unit: String = c[i + 1..]
                .trim_end()
                .trim_end_matches(']')
                .chars()
                .filter(|ch| !ch.is_whitespace())
                .collect();
            (name, unit)
        }
        None => (c.to_ascii_lowercase(), String::new()),
    }
}

fn find_column(
    file: &str,
    line: usize,
    header: &[(String, String)],
    what: &str,
    names: &[&str],
    units: &[(&str, Option<f64>)],
) -> Result<(usize, Option<f64>), DataError> {
    let Some(i) = header.iter().position(|(n, _)| names.contains(&n.as_str())) else {
        let have: Vec<&str> = header.iter().map(|(n, _)| n.as_str()).collect();
        return Err(DataError::row(
            file,
            0,
            line,
            format!(
                "missing column for the {what} (accepted names: {}); the header has: {} (the columns and their units: --help)",
                names.join(", "),
                have.join(", ")
            ),
        ));
    };
    let unit = header[i].1.to_ascii_lowercase();
    match units.iter().find(|(u, _)| u.to_ascii_lowercase() == unit) {
        Some((_, f)) => Ok((i, *f)),
        None => {
            let ok: Vec<&str> = units.iter().map(|(u, _)| *u).collect();
            Err(DataError::row(
                file,
                0,
                line,
                format!(
                    "column `{}`: unit [{}] is not one of [{}]",
                    header[i].0,
                    header[i].1,
                    ok.join("], [")
                ),
            ))
        }
    }
}

/// Read manufacturer-style data: a header row naming the columns (see
/// [`CSV_HELP`]), then one row per measured point. Every problem is an error
/// naming the row: a missing column, a field that is not a number, NaN or
/// infinite, a ratio not above 1, a flow not above 0, an efficiency outside
/// (0, 1].
pub fn parse_csv(
    file: &str,
    text: &str,
    device: Device,
    referred: Referred,
) -> Result<Vec<DataPoint>, DataError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((hline, htext)) = lines.next() else {
        return Err(DataError::file(file, "is empty (no header row)"));
    };
    let header: Vec<(String, String)> = htext.split(',').map(split_header).collect();
    let t_ref = referred.temperature.filter(|t| t.is_finite() && *t > 0.0);
    let p_ref = referred.pressure.filter(|p| p.is_finite() && *p > 0.0);
    let (is, fs) = find_column(
        file,
        hline,
        &header,
        "corrected speed",
        &["corrected_speed", "n_corr", "speed_corr", "speed"],
        &[
            ("", Some(1.0)),
            ("rpm/sqrt(K)", Some(1.0)),
            ("rad/s/sqrt(K)", Some(1.0 / RPM)),
            ("rpm", t_ref.map(|t| 1.0 / t.sqrt())),
        ],
    )?;
    let (ir, _) = find_column(
        file,
        hline,
        &header,
        "pressure ratio",
        device.ratio_names(),
        &[("", Some(1.0)), ("1", Some(1.0)), ("-", Some(1.0))],
    )?;
    let (im, fm) = find_column(
        file,
        hline,
        &header,
        "corrected mass flow",
        &[
            "corrected_mass_flow",
            "m_corr",
            "mass_flow_corr",
            "mass_flow",
        ],
        &[
            ("", Some(1.0)),
            ("kg*sqrt(K)/(s*Pa)", Some(1.0)),
            ("kg*sqrt(K)/(s*kPa)", Some(1e-3)),
            ("kg/s", t_ref.zip(p_ref).map(|(t, p)| t.sqrt() / p)),
        ],
    )?;
    let (ie, fe) = find_column(
        file,
        hline,
        &header,
        "efficiency",
        &["efficiency", "eta"],
        &[
            ("", Some(1.0)),
            ("1", Some(1.0)),
            ("-", Some(1.0)),
            ("%", Some(0.01)),
        ],
    )?;
    let need = |f: Option<f64>, col: usize, why: &str| {
        f.ok_or_else(|| {
            DataError::row(
                file,
                0,
                hline,
                format!(
                    "column `{} [{}]` is referred data: give the reference {why}",
                    header[col].0, header[col].1
                ),
            )
        })
    };
    let cols = [
        Column {
            index: is,
            factor: need(fs, is, "temperature (--t-ref)")?,
        },
        Column {
            index: ir,
            factor: 1.0,
        },
        Column {
            index: im,
            factor: need(fm, im, "temperature and pressure (--t-ref, --p-ref)")?,
        },
        Column {
            index: ie,
            factor: fe.unwrap_or(1.0),
        },
    ];
    let what = [
        "corrected speed",
        match device {
            Device::Compressor => "pressure ratio",
            Device::Turbine => "expansion ratio",
        },
        "corrected mass flow",
        "efficiency",
    ];
    // what each column must hold, for the error that finds it otherwise
    let expected = [
        "above 0",
        match device {
            Device::Compressor => "above 1 (p_out / p_in)",
            Device::Turbine => "above 1 (p_in / p_out)",
        },
        "above 0",
        "a fraction in (0, 1] (write the header as `efficiency [%]` for percent)",
    ];
    // "the corrected mass flow (column 3, `m_corr`)": the error names the
    // column as the file's header spells it
    let label = |k: usize| {
        format!(
            "the {} (column {}, `{}`)",
            what[k],
            cols[k].index + 1,
            header[cols[k].index].0
        )
    };
    let mut out = Vec::new();
    for (row, (line, l)) in lines.enumerate() {
        let row = row + 1;
        let fields: Vec<&str> = l.split(',').map(|s| s.trim().trim_matches('"')).collect();
        let mut v = [0.0; 4];
        for (k, c) in cols.iter().enumerate() {
            let Some(s) = fields.get(c.index) else {
                return Err(DataError::row(
                    file,
                    row,
                    line,
                    format!("has {} fields, so {} is missing", fields.len(), label(k)),
                ));
            };
            let x: f64 = s.parse().map_err(|_| {
                DataError::row(
                    file,
                    row,
                    line,
                    format!(
                        "{} is `{s}`, not a number: expected {}",
                        label(k),
                        expected[k]
                    ),
                )
            })?;
            if !x.is_finite() {
                return Err(DataError::row(
                    file,
                    row,
                    line,
                    format!(
                        "{} is {s}: expected a finite number, {}",
                        label(k),
                        expected[k]
                    ),
                ));
            }
            v[k] = x * c.factor;
        }
        let [speed, ratio, mass_flow, efficiency] = v;
        let in_range = [
            speed > 0.0,
            ratio > 1.0,
            mass_flow > 0.0,
            efficiency > 0.0 && efficiency <= 1.0,
        ];
        if let Some(k) = in_range.iter().position(|ok| !ok) {
            return Err(DataError::row(
                file,
                row,
                line,
                format!(
                    "{} is {}: expected {}",
                    label(k),
                    fields[cols[k].index],
                    expected[k]
                ),
            ));
        }
        out.push(DataPoint {
            row,
            line,
            speed,
            ratio,
            mass_flow,
            efficiency,
        });
    }
    if out.is_empty() {
        return Err(DataError::file(file, "has a header but no data rows"));
    }
    Ok(out)
}

/// The points of one corrected speed, sorted by ratio.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedLine {
    /// Corrected speed, rpm / sqrt(K).
    pub speed: f64,
    pub points: Vec<DataPoint>,
}

/// Fewest points on one speed line: below 3 a line has no shape to fit (and
/// a compressor line's last point is its surge point).
pub const MIN_LINE_POINTS: usize = 3;

/// Group points into speed lines (equal corrected speed, within 1e-6
/// relative), sorted by speed, each sorted by ratio, and check each has
/// [`MIN_LINE_POINTS`] and is monotonic: no repeated ratio; a compressor speed line's flow falls as its
/// pressure ratio rises (points left of the zero-slope line, where both fall
/// together, are not supported: remove them); a turbine speed line's flow
/// does not fall as its expansion ratio rises. The error names the row.
pub fn speed_lines(
    file: &str,
    points: &[DataPoint],
    device: Device,
) -> Result<Vec<SpeedLine>, DataError> {
    let mut lines: Vec<SpeedLine> = Vec::new();
    for p in points {
        match lines
            .iter_mut()
            .find(|l| (l.speed - p.speed).abs() <= 1e-6 * l.speed)
        {
            Some(l) => l.points.push(*p),
            None => lines.push(SpeedLine {
                speed: p.speed,
                points: vec![*p],
            }),
        }
    }
    lines.sort_by(|a, b| a.speed.total_cmp(&b.speed));
    for l in &mut lines {
        l.points.sort_by(|a, b| a.ratio.total_cmp(&b.ratio));
        if l.points.len() < MIN_LINE_POINTS {
            // most often a typo in the speed column, which splits a line off
            let rows: Vec<String> = l
                .points
                .iter()
                .map(|p| format!("row {} (line {})", p.row, p.line))
                .collect();
            let p = l.points[0];
            return Err(DataError::row(
                file,
                p.row,
                p.line,
                format!(
                    "speed line {} rpm/sqrt(K) has {} point(s) ({}); each speed line needs at least {MIN_LINE_POINTS}: rows belong to one line when their corrected speed agrees within 1e-6, so check the speed of these rows",
                    l.speed,
                    l.points.len(),
                    rows.join(", ")
                ),
            ));
        }
        for w in l.points.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b.ratio == a.ratio {
                return Err(DataError::row(
                    file,
                    b.row,
                    b.line,
                    format!(
                        "speed line {} repeats the ratio {} of row {}",
                        l.speed, b.ratio, a.row
                    ),
                ));
            }
            let bad = match device {
                Device::Compressor => b.mass_flow >= a.mass_flow,
                Device::Turbine => b.mass_flow < a.mass_flow,
            };
            if bad {
                let rule = match device {
                    Device::Compressor => {
                        "a compressor speed line's flow must fall as the pressure ratio rises"
                    }
                    Device::Turbine => {
                        "a turbine speed line's flow must not fall as the expansion ratio rises"
                    }
                };
                return Err(DataError::row(
                    file,
                    b.row,
                    b.line,
                    format!(
                        "speed line {} is not monotonic: corrected mass flow {:.6e} at ratio {} against {:.6e} at ratio {} (row {}); {rule}",
                        l.speed, b.mass_flow, b.ratio, a.mass_flow, a.ratio, a.row
                    ),
                ));
            }
        }
    }
    Ok(lines)
}

/// "1200 rpm/sqrt(K): rows 1-8, ...": the speed lines and their first and
/// last rows, for an error about how many there are.
fn speeds_of(lines: &[SpeedLine]) -> String {
    let rows = |l: &SpeedLine| {
        let (lo, hi) = l.points.iter().fold((usize::MAX, 0), |(lo, hi), p| {
            (lo.min(p.row), hi.max(p.row))
        });
        format!("{} rpm/sqrt(K): rows {lo}-{hi}", l.speed)
    };
    lines.iter().map(rows).collect::<Vec<_>>().join("; ")
}

/// Tip Mach number from corrected speed (rpm / sqrt(K)), eqs. 52, 55.
pub fn tip_mach(speed_corr: f64, diameter: f64, gas: &GasProperties) -> f64 {
    RPM * speed_corr * diameter / (gas.gamma() * gas.r).sqrt()
}

/// Corrected speed (rpm / sqrt(K)) at tip Mach number c0: eqs. 52, 55
/// inverted (speed scales with 1 / D).
pub fn corrected_speed(c0: f64, diameter: f64, gas: &GasProperties) -> f64 {
    c0 * (gas.gamma() * gas.r).sqrt() / (RPM * diameter)
}

/// Flow coefficient from corrected mass flow, eqs. 51, 54.
pub fn flow_coefficient(mass_flow_corr: f64, diameter: f64, gas: &GasProperties) -> f64 {
    mass_flow_corr * gas.r.sqrt() / (diameter * diameter)
}

/// Corrected mass flow from flow coefficient: eqs. 51, 54 inverted (mass flow
/// scales with D^2).
pub fn corrected_mass_flow(phi: f64, diameter: f64, gas: &GasProperties) -> f64 {
    phi * diameter * diameter / gas.r.sqrt()
}

/// Largest tip Mach number accepted: c0 = 4 is U / a = 2, a tip speed twice
/// the speed of sound, beyond any wheel. Data above it are in another unit
/// (speed in rpm read as rpm/sqrt(K)) or for another diameter.
const C0_LIMIT: f64 = 4.0;

/// The flow coefficient (eqs. 51, 54) of choked flow through a duct as wide
/// as the wheel, pi D^2 / 4 at sonic speed: no machine of diameter D passes
/// more (0.54 for air), so a larger one is a unit or diameter mistake.
fn choked_disc_flow(gas: &GasProperties) -> f64 {
    let g = gas.gamma();
    std::f64::consts::FRAC_PI_4 * g.sqrt() * (2.0 / (g + 1.0)).powf((g + 1.0) / (2.0 * (g - 1.0)))
}

/// Check that the data, made non-dimensional at the diameter given, lie where
/// a turbocharger can: c0 below [`C0_LIMIT`], the flow coefficient below
/// [`choked_disc_flow`]. The error names the first row outside and what to
/// check (the column's unit, the diameter).
fn check_scale(file: &str, lines: &[SpeedLine], device: Device, d: f64) -> Result<(), DataError> {
    let gas = device.gas();
    let phi_limit = choked_disc_flow(&gas);
    for l in lines {
        let c0 = tip_mach(l.speed, d, &gas);
        let Some(&p) = l.points.first() else {
            continue;
        };
        if c0 >= C0_LIMIT {
            return Err(DataError::row(
                file,
                p.row,
                p.line,
                format!(
                    "corrected speed {} rpm/sqrt(K) is a tip Mach number c0 = {c0:.3} at D = {d} m (eqs. 52, 55), expected below {C0_LIMIT} (a tip speed twice the speed of sound): check the unit of the speed column (referred speed in rpm is `corrected_speed [rpm]` with --t-ref) and --diameter (m)",
                    l.speed
                ),
            ));
        }
        for p in &l.points {
            let phi = flow_coefficient(p.mass_flow, d, &gas);
            if phi >= phi_limit {
                return Err(DataError::row(
                    file,
                    p.row,
                    p.line,
                    format!(
                        "corrected mass flow {:.6e} kg*sqrt(K)/(s*Pa) is a flow coefficient {phi:.3} at D = {d} m (eqs. 51, 54), expected below {phi_limit:.3} (choked flow through the whole wheel disc): check the unit of the mass flow column (per kPa is `[kg*sqrt(K)/(s*kPa)]`, referred kg/s is `[kg/s]` with --t-ref and --p-ref) and --diameter (m)",
                        p.mass_flow
                    ),
                ));
            }
        }
    }
    Ok(())
}

// ------------------------------------------------------------ least squares

/// Result of a Levenberg-Marquardt fit.
#[derive(Debug, Clone, PartialEq)]
pub struct LsqFit {
    pub params: Vec<f64>,
    /// Sum of squared (weighted) residuals.
    pub cost: f64,
    pub iterations: usize,
}

/// Bounded Levenberg-Marquardt: minimise |r(p)|^2 over lo <= p <= hi, with
/// a forward-difference Jacobian and steps solved by nalgebra's LU.
pub fn levenberg_marquardt(
    residuals: &dyn Fn(&[f64], &mut [f64]),
    m: usize,
    p0: &[f64],
    lo: &[f64],
    hi: &[f64],
    max_iter: usize,
) -> LsqFit {
    let n = p0.len();
    let clamp = |p: &mut [f64]| {
        for i in 0..n {
            p[i] = p[i].clamp(lo[i], hi[i]);
        }
    };
    let cost_of = |r: &[f64]| -> f64 {
        let c: f64 = r.iter().map(|v| v * v).sum();
        if c.is_finite() { c } else { f64::INFINITY }
    };
    let mut p = p0.to_vec();
    clamp(&mut p);
    let mut r = vec![0.0; m];
    residuals(&p, &mut r);
    let mut cost = cost_of(&r);
    let mut lambda = 1e-3;
    let mut jac = DMatrix::<f64>::zeros(m, n);
    let mut rp = vec![0.0; m];
    let mut p_try = p.clone();
    let mut r_try = vec![0.0; m];
    let mut iterations = 0;
    let mut stall = 0;
    while iterations < max_iter {
        iterations += 1;
        for j in 0..n {
            let mut h = 1e-7 * p[j].abs().max(1e-4 * (hi[j] - lo[j]).min(1.0)).max(1e-9);
            if p[j] + h > hi[j] {
                h = -h;
            }
            let mut q = p.clone();
            q[j] += h;
            residuals(&q, &mut rp);
            for i in 0..m {
                jac[(i, j)] = (rp[i] - r[i]) / h;
            }
        }
        let jt = jac.transpose();
        let jtj = &jt * &jac;
        let g = &jt * DVector::from_column_slice(&r);
        let mut improved = false;
        for _ in 0..30 {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * (jtj[(i, i)] + 1e-12);
            }
            let Some(d) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            for i in 0..n {
                p_try[i] = p[i] + d[i];
            }
            clamp(&mut p_try);
            residuals(&p_try, &mut r_try);
            let c = cost_of(&r_try);
            if c < cost {
                let gain = (cost - c) / cost.max(1e-300);
                p.copy_from_slice(&p_try);
                r.copy_from_slice(&r_try);
                cost = c;
                lambda = (lambda / 3.0).max(1e-12);
                improved = true;
                stall = if gain < 1e-10 { stall + 1 } else { 0 };
                break;
            }
            lambda *= 4.0;
            if lambda > 1e12 {
                break;
            }
        }
        if !improved || stall >= 3 || cost < 1e-24 {
            break;
        }
    }
    LsqFit {
        params: p,
        cost,
        iterations,
    }
}

/// Linear least squares min |A x - b| (nalgebra SVD).
fn linear_lsq(a: DMatrix<f64>, b: DVector<f64>) -> Option<DVector<f64>> {
    a.svd(true, true).solve(&b, 1e-14).ok()
}

// ------------------------------------------------------------ fit forms

/// Parameters of the compressor forms (module doc, step 3).
#[derive(Debug, Clone, PartialEq)]
pub struct CompressorForm {
    /// Isentropic exponent (gamma - 1) / gamma of the gas.
    pub kappa: f64,
    /// Surge line s0, s1, s2.
    pub surge: [f64; 3],
    /// Flow: k, phi_ch, p, a_lo, a_hi, b_lo, b_hi, c_g, m, n, K.
    pub flow: [f64; 11],
    /// Efficiency: eta_max, c_opt, k_lo, p_lo, k_hi (speed line); a, q, d, r
    /// (low-speed shape); d1, d2, r2 (high-speed shape).
    pub efficiency: [f64; 12],
    /// Efficiency floor (no work at PR = 1, Table 8-3: 0.2).
    pub efficiency_floor: f64,
    /// Tip Mach number where the low-speed shape gives way to the high-speed
    /// one (0.4 on the generic map, 1/7 of its speed range).
    pub blend_c0: f64,
    /// Tip Mach number over which the efficiency falls to the floor at zero
    /// speed (one table step, c0_max / 59).
    pub zero_speed_c0: f64,
}

/// The P_idx row each speed line's efficiency level is pinned to.
const X_REF: f64 = 0.9661;
/// Blend exponent between the low- and high-speed efficiency shapes.
const BLEND_EXP: f64 = 3.0;

impl CompressorForm {
    /// PR_surge(c0) (Table 8-1's line).
    pub fn surge(&self, c0: f64) -> f64 {
        let [s0, s1, s2] = self.surge;
        (1.0 + c0 * c0 * (s0 + s1 * c0 + s2 * c0 * c0))
            .max(1.0)
            .powf(1.0 / self.kappa)
    }

    /// phi(P_idx, c0) (Table 8-2's surface).
    pub fn flow(&self, x: f64, c0: f64) -> f64 {
        comp_flow(&self.flow, x, c0)
    }

    /// eta(P_idx, c0) (Table 8-3's surface).
    pub fn efficiency(&self, x: f64, c0: f64) -> f64 {
        comp_eta(
            &self.efficiency,
            x,
            c0,
            self.efficiency_floor,
            self.blend_c0,
            self.zero_speed_c0,
        )
    }
}

fn comp_flow(q: &[f64], x: f64, c0: f64) -> f64 {
    let [k, phi_ch, p, a_lo, a_hi, b_lo, b_hi, c_g, m, n, kk] = [
        q[0], q[1], q[2], q[3], q[4], q[5], q[6], q[7], q[8], q[9], q[10],
    ];
    let c0 = c0.max(0.0);
    let g = 1.0 / (1.0 + (c0 / c_g).powf(m));
    let a = a_hi + (a_lo - a_hi) * g;
    let b = b_hi + (b_lo - b_hi) * g;
    let x = x.clamp(0.0, 1.0);
    let roll = (1.0 - x.powf(kk)).clamp(0.0, 1.0).powf(1.0 / kk);
    let phi0 = k * c0 / (1.0 + (k * c0 / phi_ch).powf(p)).powf(1.0 / p);
    phi0 * (1.0 - a * x - b * x.powf(n)) * roll
}

fn comp_eta(e: &[f64], x: f64, c0: f64, floor: f64, blend: f64, zero: f64) -> f64 {
    let c0 = c0.max(0.0);
    let x = x.clamp(0.0, 1.0);
    let (e_max, c_opt, kl, pl, kh) = (e[0], e[1], e[2], e[3], e[4]);
    let dc = c0 - c_opt;
    let line = if dc < 0.0 {
        e_max - kl * (-dc).powf(pl)
    } else {
        e_max - kh * dc * dc
    };
    let f_lo = |t: f64| t * (e[5] + t.powf(e[6])) * (1.0 - e[7] * t.powf(e[8]));
    let f_hi = |t: f64| t * (1.0 - e[9] * t - e[10] * t.powf(e[11]));
    let s_lo = f_lo(x) / f_lo(X_REF);
    let s_hi = f_hi(x) / f_hi(X_REF);
    let g = 1.0 / (1.0 + (c0 / blend).powf(BLEND_EXP));
    let shape = g * s_lo + (1.0 - g) * s_hi;
    let ramp = (c0 / zero).min(1.0);
    (floor + (line - floor) * shape * ramp).max(floor)
}

/// Parameters of the turbine forms (module doc, step 3).
#[derive(Debug, Clone, PartialEq)]
pub struct TurbineForm {
    /// Ratio of specific heats of the exhaust.
    pub gamma: f64,
    /// Flow: phi_max, K, m, A_max, c_a, q, B.
    pub flow: [f64; 7],
    /// Tip Mach number B is referred to (the data's highest).
    pub c0_ref: f64,
    /// Efficiency: eta_max, BSR_opt, c, w.
    pub efficiency: [f64; 4],
    /// Efficiency floor (Table 8-5: 0.1).
    pub efficiency_floor: f64,
}

impl TurbineForm {
    /// phi(ER, c0) (Table 8-4's surface).
    pub fn flow(&self, er: f64, c0: f64) -> f64 {
        turb_flow(&self.flow, er, c0, self.gamma, self.c0_ref)
    }
    /// eta(ER, c0) (Table 8-5's surface).
    pub fn efficiency(&self, er: f64, c0: f64) -> f64 {
        turb_eta(&self.efficiency, er, c0, self.gamma, self.efficiency_floor)
    }
}

/// Decay length of the turbine's centrifugal-head throttling in expansion
/// ratio: `HEAD_FACTOR` times the isentropic pressure ratio of the tip
/// speed, less one (U / a = c0 / 2).
fn centrifugal_head(c0: f64, gamma: f64) -> f64 {
    const HEAD_FACTOR: f64 = 1.25;
    let er_c = (1.0 + 0.5 * (gamma - 1.0) * (0.5 * c0).powi(2)).powf(gamma / (gamma - 1.0));
    HEAD_FACTOR * (er_c - 1.0).max(1e-6)
}

fn turb_flow(q: &[f64], er: f64, c0: f64, gamma: f64, c0_ref: f64) -> f64 {
    let [phi_max, kk, m, a_max, c_a, qa, b] = [q[0], q[1], q[2], q[3], q[4], q[5], q[6]];
    let er = er.max(1.0);
    let c0 = c0.max(0.0);
    let nozzle = (1.0 - er.powf(-kk)).max(0.0).powf(m);
    let choke = 1.0 - b * (c0 / c0_ref).powi(2);
    let u = (c0 / c_a).powf(qa);
    let a = a_max * u / (1.0 + u);
    phi_max * nozzle * choke * (1.0 - a * (-(er - 1.0) / centrifugal_head(c0, gamma)).exp())
}

/// Blade speed ratio U / C_s from c0 and the expansion ratio.
pub fn blade_speed_ratio(er: f64, c0: f64, gamma: f64) -> f64 {
    let k = (gamma - 1.0) / gamma;
    let drop = (1.0 - er.max(1.0).powf(-k)).max(1e-12);
    c0 * ((gamma - 1.0) / 8.0).sqrt() / drop.sqrt()
}

fn turb_eta(e: &[f64], er: f64, c0: f64, gamma: f64, floor: f64) -> f64 {
    let bsr = blade_speed_ratio(er, c0, gamma);
    (e[0] - e[2] * (bsr - e[1]).abs().powf(e[3])).max(floor)
}

// ------------------------------------------------------------ reports

/// Fit residuals of one quantity at the data points.
#[derive(Debug, Clone, PartialEq)]
pub struct Residuals {
    /// Number of points.
    pub points: usize,
    /// Root mean square of fit - data.
    pub rms: f64,
    /// Largest |fit - data|.
    pub max_abs: f64,
    /// Largest |fit - data| / |data|.
    pub max_rel: f64,
    /// Data row of the largest |fit - data|.
    pub worst_row: usize,
}

impl Residuals {
    fn of(pairs: &[(usize, f64, f64)]) -> Self {
        let n = pairs.len().max(1);
        let mut r = Residuals {
            points: pairs.len(),
            rms: 0.0,
            max_abs: 0.0,
            max_rel: 0.0,
            worst_row: 0,
        };
        let mut ss = 0.0;
        for &(row, fit, data) in pairs {
            let e = (fit - data).abs();
            ss += e * e;
            if e > r.max_abs {
                r.max_abs = e;
                r.worst_row = row;
            }
            if data.abs() > 0.0 {
                r.max_rel = r.max_rel.max(e / data.abs());
            }
        }
        r.rms = (ss / n as f64).sqrt();
        r
    }

    pub fn to_json(&self) -> Value {
        json!({
            "points": self.points,
            "rms": self.rms,
            "max_abs": self.max_abs,
            "max_rel": self.max_rel,
            "worst_row": self.worst_row,
        })
    }
}

/// Options of the normalization (module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct NormalizeOptions {
    /// Wheel diameter D, m (eqs. 51-55).
    pub diameter: f64,
    /// P_idx given to each measured speed line's last point (its surge point).
    /// Default 58/59 (compressor only).
    pub surge_point_index: f64,
    /// Efficiency floor of the map. Default 0.2 (compressor, Table 8-3) or
    /// 0.1 (turbine, Table 8-5).
    pub efficiency_floor: f64,
    /// Largest bilinear interpolation error allowed, as a fraction of the fit
    /// (module doc, step 5). Default 0.01.
    pub interpolation_tolerance: f64,
    /// Largest number of points along one axis of the table. Default 481.
    pub max_points: usize,
    /// Iterations of each least-squares fit. Default 400.
    pub max_iterations: usize,
}

impl NormalizeOptions {
    pub fn new(device: Device, diameter: f64) -> Self {
        NormalizeOptions {
            diameter,
            surge_point_index: 58.0 / 59.0,
            efficiency_floor: match device {
                Device::Compressor => 0.2,
                Device::Turbine => 0.1,
            },
            interpolation_tolerance: 0.01,
            max_points: 481,
            max_iterations: 400,
        }
    }

    fn validate(&self, file: &str) -> Result<(), DataError> {
        if !(self.diameter.is_finite() && self.diameter > 1e-3 && self.diameter < 10.0) {
            return Err(DataError::file(
                file,
                format!(
                    "wheel diameter {} m is outside (0.001, 10) m (give it in metres)",
                    self.diameter
                ),
            ));
        }
        if !(self.surge_point_index > 0.5 && self.surge_point_index < 1.0) {
            return Err(DataError::file(
                file,
                format!(
                    "surge point index {} is outside (0.5, 1)",
                    self.surge_point_index
                ),
            ));
        }
        if !(self.efficiency_floor >= 0.0 && self.efficiency_floor < 0.5) {
            return Err(DataError::file(
                file,
                format!(
                    "efficiency floor {} is outside [0, 0.5)",
                    self.efficiency_floor
                ),
            ));
        }
        if !(self.interpolation_tolerance > 0.0 && self.interpolation_tolerance < 1.0) {
            return Err(DataError::file(
                file,
                "interpolation tolerance must lie in (0, 1)",
            ));
        }
        Ok(())
    }
}

/// A tabulated map with the grid it was evaluated on.
#[derive(Debug, Clone, PartialEq)]
pub struct Tabulated {
    /// Row axis: P_idx (compressor) or expansion ratio (turbine).
    pub rows: Vec<f64>,
    /// Column axis: c0.
    pub c0: Vec<f64>,
    /// Surge pressure ratio on `c0` (compressor only).
    pub surge: Vec<f64>,
    pub flow: Vec<Vec<f64>>,
    pub efficiency: Vec<Vec<f64>>,
    /// Largest interpolation error found, as a fraction of the fit (step 5).
    pub interpolation_error: f64,
}

/// The result of normalizing compressor data.
#[derive(Debug, Clone)]
pub struct NormalizedCompressor {
    pub form: CompressorForm,
    pub table: Tabulated,
    /// The map, as the engine models read it.
    pub map: CompressorMap,
    pub surge_residuals: Residuals,
    pub flow_residuals: Residuals,
    pub efficiency_residuals: Residuals,
    pub options: NormalizeOptions,
    pub speed_lines: usize,
    pub points: usize,
}

/// The result of normalizing turbine data.
#[derive(Debug, Clone)]
pub struct NormalizedTurbine {
    pub form: TurbineForm,
    pub table: Tabulated,
    pub map: TurbineMap,
    pub flow_residuals: Residuals,
    pub efficiency_residuals: Residuals,
    pub options: NormalizeOptions,
    pub speed_lines: usize,
    pub points: usize,
}

// ------------------------------------------------------------ tabulation

fn uniform(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// Largest interpolation error of `f` tabulated on (rows, cols), as a
/// fraction of max(|f|, 0.1 max|f|), along rows (midpoints between row
/// nodes) and along columns; the first or last row interval is skipped when
/// `skip` says so (`Skip::First`, `Skip::Last`).
fn interp_error(
    f: &dyn Fn(f64, f64) -> f64,
    rows: &[f64],
    cols: &[f64],
    z: &[Vec<f64>],
    skip: Skip,
    floor: Option<f64>,
) -> (f64, f64) {
    // a cell or edge touching the efficiency floor holds the floor's kink (a
    // clamp of the fit, which the table's floor represents): not checked
    let at_floor = |v: &[f64]| floor.is_some_and(|f| v.iter().any(|x| *x <= f + 1e-9));
    let scale = z
        .iter()
        .flatten()
        .fold(0.0f64, |a, v| a.max(v.abs()))
        .max(1e-12);
    let rel = |fit: f64, tab: f64| (tab - fit).abs() / fit.abs().max(0.1 * scale);
    let (mut er, mut ec) = (0.0f64, 0.0f64);
    let (first, nr) = match skip {
        Skip::Below(r) => (
            rows.iter().position(|&x| x >= r).unwrap_or(0),
            rows.len() - 1,
        ),
        Skip::Last => (0, rows.len() - 2),
    };
    for i in first..nr {
        let xm = 0.5 * (rows[i] + rows[i + 1]);
        for j in 0..cols.len() {
            if at_floor(&[z[i][j], z[i + 1][j]]) {
                continue;
            }
            er = er.max(rel(f(xm, cols[j]), 0.5 * (z[i][j] + z[i + 1][j])));
        }
        for j in 0..cols.len() - 1 {
            if at_floor(&[z[i][j], z[i][j + 1], z[i + 1][j], z[i + 1][j + 1]]) {
                continue;
            }
            let cm = 0.5 * (cols[j] + cols[j + 1]);
            let centre = 0.25 * (z[i][j] + z[i][j + 1] + z[i + 1][j] + z[i + 1][j + 1]);
            let e = rel(f(xm, cm), centre);
            er = er.max(e);
            ec = ec.max(e);
        }
    }
    for i in 0..rows.len() {
        if i < first || (skip == Skip::Last && i == rows.len() - 1) {
            continue;
        }
        for j in 0..cols.len() - 1 {
            if at_floor(&[z[i][j], z[i][j + 1]]) {
                continue;
            }
            let cm = 0.5 * (cols[j] + cols[j + 1]);
            ec = ec.max(rel(f(rows[i], cm), 0.5 * (z[i][j] + z[i][j + 1])));
        }
    }
    (er, ec)
}

/// Which row interval of a table the interpolation check leaves out.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Skip {
    /// The turbine's cells below this expansion ratio: as ER -> 1 the blade
    /// speed ratio diverges and the efficiency ridge along the best blade
    /// speed ratio narrows as sqrt(ER - 1) (no grid resolves that limit;
    /// Table 8-5's second row shows it), while the turbine does almost no
    /// work there (1 - ER^-kappa < 1.1 % below ER = 1.05).
    Below(f64),
    /// The compressor's last P_idx interval, the roll-off to zero at surge.
    Last,
}

fn table_of(f: &dyn Fn(f64, f64) -> f64, rows: &[f64], cols: &[f64]) -> Vec<Vec<f64>> {
    rows.iter()
        .map(|&x| cols.iter().map(|&c| f(x, c)).collect())
        .collect()
}

/// Tabulate two surfaces on a grid refined until both interpolate within
/// `tol`. `rows_of(n)` builds the row axis with n points.
fn tabulate(
    flow: &dyn Fn(f64, f64) -> f64,
    eta: &dyn Fn(f64, f64) -> f64,
    rows_of: &dyn Fn(usize) -> Vec<f64>,
    c_max: f64,
    opts: &NormalizeOptions,
    skip: Skip,
) -> Tabulated {
    let (tol, max_points, floor) = (
        opts.interpolation_tolerance,
        opts.max_points,
        opts.efficiency_floor,
    );
    let (mut nr, mut nc) = (60usize, 60usize);
    loop {
        let rows = rows_of(nr);
        let cols = uniform(0.0, c_max, nc);
        let zf = table_of(flow, &rows, &cols);
        let ze = table_of(eta, &rows, &cols);
        let (fr, fc) = interp_error(flow, &rows, &cols, &zf, skip, None);
        let (er, ec) = interp_error(eta, &rows, &cols, &ze, skip, Some(floor));
        let (e_rows, e_cols) = (fr.max(er), fc.max(ec));
        let worst = e_rows.max(e_cols);
        let can_r = 2 * nr - 1 <= max_points;
        let can_c = 2 * nc - 1 <= max_points;
        let stuck = (e_rows > tol && !can_r) || (e_cols > tol && !can_c);
        if worst <= tol || stuck {
            return Tabulated {
                rows,
                c0: cols,
                surge: Vec::new(),
                flow: zf,
                efficiency: ze,
                interpolation_error: worst,
            };
        }
        if e_rows > tol {
            nr = 2 * nr - 1;
        }
        if e_cols > tol {
            nc = 2 * nc - 1;
        }
    }
}

fn r6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

fn r6v(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| r6(*x)).collect()
}

fn r6m(v: &[Vec<f64>]) -> Vec<Vec<f64>> {
    v.iter().map(|r| r6v(r)).collect()
}

// ------------------------------------------------------------ compressor

/// Normalize compressor data (module doc). `file` names the data in errors.
pub fn normalize_compressor(
    file: &str,
    lines: &[SpeedLine],
    opts: &NormalizeOptions,
) -> Result<NormalizedCompressor, DataError> {
    opts.validate(file)?;
    check_scale(file, lines, Device::Compressor, opts.diameter)?;
    let gas = Device::Compressor.gas();
    let kappa = gas.kappa();
    let d = opts.diameter;
    let npts: usize = lines.iter().map(|l| l.points.len()).sum();
    if lines.len() < 3 {
        return Err(DataError::file(
            file,
            format!(
                "has {} speed line(s) ({}); the surge-line fit needs at least 3",
                lines.len(),
                speeds_of(lines)
            ),
        ));
    }
    if npts < 15 {
        return Err(DataError::file(
            file,
            format!("has {npts} points; the compressor fit needs at least 15"),
        ));
    }
    // 1. non-dimensional (eqs. 51, 52)
    let c0_of = |l: &SpeedLine| tip_mach(l.speed, d, &gas);
    let c_max = lines.iter().map(c0_of).fold(0.0, f64::max);
    // 2. surge line: each line's last point at P_idx = x_s
    let xs = opts.surge_point_index;
    let mut a = DMatrix::<f64>::zeros(lines.len(), 3);
    let mut b = DVector::<f64>::zeros(lines.len());
    let mut surge_pts = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let c0 = c0_of(l);
        let last = l.points.last().map(|p| p.ratio).unwrap_or(1.0);
        let prs = 1.0 + (last - 1.0) / xs;
        // weight: each row divided by its own scale so all speeds count alike
        let y = (prs.powf(kappa) - 1.0) / (c0 * c0);
        let w = 1.0 / y.abs().max(1e-12);
        a[(i, 0)] = w;
        a[(i, 1)] = w * c0;
        a[(i, 2)] = w * c0 * c0;
        b[i] = w * y;
        surge_pts.push((l.points.last().map_or(0, |p| p.row), c0, prs));
    }
    let s =
        linear_lsq(a, b).ok_or_else(|| DataError::file(file, "surge-line least squares failed"))?;
    let mut form = CompressorForm {
        kappa,
        surge: [s[0], s[1], s[2]],
        flow: [0.0; 11],
        efficiency: [0.0; 12],
        efficiency_floor: opts.efficiency_floor,
        blend_c0: c_max * (0.4 / 2.7902),
        zero_speed_c0: c_max / 59.0,
    };
    for k in 1..=200 {
        let c0 = c_max * k as f64 / 200.0;
        let base = 1.0 + c0 * c0 * (s[0] + s[1] * c0 + s[2] * c0 * c0);
        if base <= 1.0 {
            return Err(DataError::file(
                file,
                format!(
                    "the surge line fitted to the last point of each speed line ({}) falls to PR <= 1 at c0 = {c0:.3}: the highest pressure ratio of each line must rise with its speed",
                    surge_pts
                        .iter()
                        .map(|(row, _, _)| format!("row {row}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
    }
    let surge_residuals = Residuals::of(
        &surge_pts
            .iter()
            .map(|&(row, c0, prs)| (row, form.surge(c0), prs))
            .collect::<Vec<_>>(),
    );
    // normalized data
    struct P {
        row: usize,
        x: f64,
        c0: f64,
        phi: f64,
        eta: f64,
    }
    let mut pts = Vec::with_capacity(npts);
    for l in lines {
        let c0 = c0_of(l);
        let prs = form.surge(c0);
        for p in &l.points {
            pts.push(P {
                row: p.row,
                x: (p.ratio - 1.0) / (prs - 1.0),
                c0,
                phi: flow_coefficient(p.mass_flow, d, &gas),
                eta: p.efficiency,
            });
        }
    }
    // 3a. flow
    let phi_max = pts.iter().map(|p| p.phi).fold(0.0, f64::max);
    let k0 = pts
        .iter()
        .map(|p| p.phi / p.c0.max(1e-9))
        .fold(0.0, f64::max);
    let flow_res = |q: &[f64], r: &mut [f64]| {
        for (i, p) in pts.iter().enumerate() {
            r[i] = (comp_flow(q, p.x, p.c0) - p.phi) / (0.01 * phi_max + 0.02 * p.phi);
        }
    };
    let lo = [
        0.2 * k0,
        0.5 * phi_max,
        2.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.02 * c_max,
        0.5,
        2.0,
        10.0,
    ];
    let hi = [
        5.0 * k0,
        2.0 * phi_max,
        40.0,
        1.0,
        1.0,
        1.0,
        1.0,
        1.1 * c_max,
        8.0,
        30.0,
        400.0,
    ];
    let starts = [
        [
            k0,
            1.02 * phi_max,
            8.0,
            0.4,
            0.1,
            0.3,
            0.1,
            0.8 * c_max,
            4.0,
            6.0,
            50.0,
        ],
        [
            1.5 * k0,
            1.1 * phi_max,
            4.0,
            0.3,
            0.05,
            0.2,
            0.05,
            0.5 * c_max,
            2.0,
            10.0,
            100.0,
        ],
    ];
    let mut best: Option<LsqFit> = None;
    for s0 in &starts {
        let f = levenberg_marquardt(&flow_res, pts.len(), s0, &lo, &hi, opts.max_iterations);
        if best.as_ref().is_none_or(|b| f.cost < b.cost) {
            best = Some(f);
        }
    }
    let fq = best.map(|f| f.params).unwrap_or_default();
    form.flow.copy_from_slice(&fq);
    let flow_residuals = Residuals::of(
        &pts.iter()
            .map(|p| (p.row, form.flow(p.x, p.c0), p.phi))
            .collect::<Vec<_>>(),
    );
    // 3b. efficiency
    let floor = opts.efficiency_floor;
    let (blend, zero) = (form.blend_c0, form.zero_speed_c0);
    let best_pt = pts
        .iter()
        .max_by(|a, b| a.eta.total_cmp(&b.eta))
        .map(|p| (p.eta, p.c0))
        .unwrap_or((0.75, 0.5 * c_max));
    let eta_res = |e: &[f64], r: &mut [f64]| {
        for (i, p) in pts.iter().enumerate() {
            let v = comp_eta(e, p.x, p.c0, floor, blend, zero);
            r[i] = if p.eta <= floor {
                (v - floor).max(0.0) / 0.005
            } else {
                (v - p.eta) / 0.005
            };
        }
    };
    let sc = c_max / 2.7902;
    let e_lo = [
        floor + 0.05,
        0.05 * c_max,
        0.0,
        1.0,
        0.0,
        0.0,
        1.0,
        0.0,
        2.0,
        -1.0,
        0.0,
        2.0,
    ];
    let e_hi = [
        0.98,
        1.2 * c_max,
        5.0 / sc,
        3.0,
        20.0 / (sc * sc),
        5.0,
        400.0,
        0.9,
        400.0,
        1.0,
        0.9,
        400.0,
    ];
    let e_max0 = (best_pt.0 + 0.01).clamp(e_lo[0], e_hi[0]);
    let e_starts = [
        [
            e_max0,
            best_pt.1,
            0.2 / sc,
            1.25,
            0.05 / (sc * sc),
            0.01,
            1.0,
            0.7,
            2.0,
            0.1,
            0.06,
            80.0,
        ],
        [
            e_max0,
            0.6 * c_max,
            0.1 / sc,
            2.0,
            0.1 / (sc * sc),
            0.1,
            5.0,
            0.3,
            10.0,
            0.0,
            0.1,
            30.0,
        ],
    ];
    let mut best: Option<LsqFit> = None;
    for s0 in &e_starts {
        let f = levenberg_marquardt(&eta_res, pts.len(), s0, &e_lo, &e_hi, opts.max_iterations);
        if best.as_ref().is_none_or(|b| f.cost < b.cost) {
            best = Some(f);
        }
    }
    let eq = best.map(|f| f.params).unwrap_or_default();
    form.efficiency.copy_from_slice(&eq);
    let efficiency_residuals = Residuals::of(
        &pts.iter()
            .map(|p| (p.row, form.efficiency(p.x, p.c0), p.eta))
            .collect::<Vec<_>>(),
    );
    // 4-5. extrapolate and tabulate
    let flow_f = |x: f64, c0: f64| if x >= 1.0 { 0.0 } else { form.flow(x, c0) };
    let eta_f = |x: f64, c0: f64| form.efficiency(x, c0);
    let rows_of = |n: usize| uniform(0.0, 1.0, n);
    let mut table = tabulate(&flow_f, &eta_f, &rows_of, c_max, opts, Skip::Last);
    table.surge = table.c0.iter().map(|&c| form.surge(c)).collect();
    let map = compressor_map_of(&table).map_err(|e| {
        DataError::file(
            file,
            format!("the normalized map is not usable: {e} (check the data's ranges)"),
        )
    })?;
    Ok(NormalizedCompressor {
        form,
        table,
        map,
        surge_residuals,
        flow_residuals,
        efficiency_residuals,
        options: opts.clone(),
        speed_lines: lines.len(),
        points: npts,
    })
}

fn check_efficiency(z: &[Vec<f64>]) -> Result<(), String> {
    match z.iter().flatten().find(|v| !(**v > 0.0 && **v <= 1.0)) {
        Some(v) => Err(format!("efficiency {v} outside (0, 1]")),
        None => Ok(()),
    }
}

fn compressor_map_of(t: &Tabulated) -> Result<CompressorMap, String> {
    use spool_numerics::table::{Table1D, Table2D};
    check_efficiency(&t.efficiency)?;
    Ok(CompressorMap {
        surge: Table1D::new(t.c0.clone(), t.surge.clone())?,
        flow: Table2D::new(t.rows.clone(), t.c0.clone(), t.flow.clone())?,
        efficiency: Table2D::new(t.rows.clone(), t.c0.clone(), t.efficiency.clone())?,
    })
}

fn turbine_map_of(t: &Tabulated) -> Result<TurbineMap, String> {
    use spool_numerics::table::Table2D;
    check_efficiency(&t.efficiency)?;
    Ok(TurbineMap {
        flow: Table2D::new(t.rows.clone(), t.c0.clone(), t.flow.clone())?,
        efficiency: Table2D::new(t.rows.clone(), t.c0.clone(), t.efficiency.clone())?,
    })
}

impl NormalizedCompressor {
    /// The map file (the layout of `compressor_map.json`, which
    /// `CompressorMap::from_json` reads), with the fit and its residuals.
    pub fn to_json(&self, source: &str) -> Value {
        let t = &self.table;
        json!({
            "kind": "compressor_map",
            "description": "Non-dimensional, surge-normalized compressor map (dissertation chapter 5; Appendix I eqs. 66-67, layout of Tables 8-1 to 8-3). Scale by wheel diameter D: mdot = N_TC * phi * D^2 * p_in / sqrt(R T_in), c0 = omega D / sqrt(gamma R T_in).",
            "source": format!("spool-turbo normalize --compressor {source} --diameter {} (spool_turbo::normalize): zero-slope-line / ellipse flow form, efficiency shape with a {} floor, fitted by least squares and tabulated.", self.options.diameter, self.options.efficiency_floor),
            "gas": {"gamma": Device::Compressor.gas().gamma(), "R_J_per_kgK": Device::Compressor.gas().r},
            "fit": {
                "data": source,
                "diameter_m": self.options.diameter,
                "speed_lines": self.speed_lines,
                "points": self.points,
                "surge_point_index": self.options.surge_point_index,
                "parameters": {
                    "surge": self.form.surge.to_vec(),
                    "flow": self.form.flow.to_vec(),
                    "efficiency": self.form.efficiency.to_vec(),
                    "efficiency_floor": self.form.efficiency_floor,
                    "blend_c0": self.form.blend_c0,
                    "zero_speed_c0": self.form.zero_speed_c0,
                },
                "residuals": {
                    "surge_pressure_ratio": self.surge_residuals.to_json(),
                    "flow_coefficient": self.flow_residuals.to_json(),
                    "efficiency": self.efficiency_residuals.to_json(),
                },
                "interpolation_error": t.interpolation_error,
                "interpolation_tolerance": self.options.interpolation_tolerance,
                "grid": [t.rows.len(), t.c0.len()],
            },
            "surge_line": {"c0": {"unit": "1", "values": r6v(&t.c0)}, "pr_surge": {"unit": "1", "values": r6v(&t.surge)}},
            "p_idx": {"unit": "1", "values": r6v(&t.rows)},
            "c0": {"unit": "1", "values": r6v(&t.c0)},
            "flow_coefficient": {"unit": "1", "layout": "rows: p_idx, columns: c0", "values": r6m(&t.flow)},
            "efficiency": {"unit": "1", "layout": "rows: p_idx, columns: c0", "values": r6m(&t.efficiency)},
        })
    }
}

// ------------------------------------------------------------ turbine

/// Normalize turbine data (module doc). `file` names the data in errors.
pub fn normalize_turbine(
    file: &str,
    lines: &[SpeedLine],
    opts: &NormalizeOptions,
) -> Result<NormalizedTurbine, DataError> {
    opts.validate(file)?;
    check_scale(file, lines, Device::Turbine, opts.diameter)?;
    let gas = Device::Turbine.gas();
    let gamma = gas.gamma();
    let d = opts.diameter;
    let npts: usize = lines.iter().map(|l| l.points.len()).sum();
    if lines.len() < 2 {
        return Err(DataError::file(
            file,
            format!(
                "has {} speed line(s) ({}); the turbine fit needs at least 2",
                lines.len(),
                speeds_of(lines)
            ),
        ));
    }
    if npts < 12 {
        return Err(DataError::file(
            file,
            format!("has {npts} points; the turbine fit needs at least 12"),
        ));
    }
    struct P {
        row: usize,
        er: f64,
        c0: f64,
        phi: f64,
        eta: f64,
    }
    let mut pts = Vec::with_capacity(npts);
    for l in lines {
        let c0 = tip_mach(l.speed, d, &gas); // eq. 55
        for p in &l.points {
            pts.push(P {
                row: p.row,
                er: p.ratio,
                c0,
                phi: flow_coefficient(p.mass_flow, d, &gas), // eq. 54
                eta: p.efficiency,
            });
        }
    }
    let c_max = pts.iter().map(|p| p.c0).fold(0.0, f64::max);
    let er_max = pts.iter().map(|p| p.er).fold(1.0, f64::max);
    let phi_max = pts.iter().map(|p| p.phi).fold(0.0, f64::max);
    // flow
    let flow_res = |q: &[f64], r: &mut [f64]| {
        for (i, p) in pts.iter().enumerate() {
            r[i] =
                (turb_flow(q, p.er, p.c0, gamma, c_max) - p.phi) / (0.003 * phi_max + 0.01 * p.phi);
        }
    };
    let lo = [0.5 * phi_max, 0.5, 0.2, 0.0, 0.02 * c_max, 1.0, 0.0];
    let hi = [2.0 * phi_max, 6.0, 1.5, 1.0, 2.0 * c_max, 20.0, 0.5];
    // the third start: throttling deep at any speed, its reach set by the
    // centrifugal head alone (the shape of the generic map)
    let starts = [
        [1.05 * phi_max, 2.0, 0.5, 0.8, 0.4 * c_max, 4.0, 0.05],
        [1.2 * phi_max, 1.5, 0.7, 0.5, 0.8 * c_max, 2.0, 0.0],
        [1.0 * phi_max, 2.0, 0.5, 0.93, 0.03 * c_max, 20.0, 0.06],
    ];
    let mut best: Option<LsqFit> = None;
    for s0 in &starts {
        let f = levenberg_marquardt(&flow_res, pts.len(), s0, &lo, &hi, opts.max_iterations);
        if best.as_ref().is_none_or(|b| f.cost < b.cost) {
            best = Some(f);
        }
    }
    let mut form = TurbineForm {
        gamma,
        flow: [0.0; 7],
        c0_ref: c_max,
        efficiency: [0.0; 4],
        efficiency_floor: opts.efficiency_floor,
    };
    form.flow
        .copy_from_slice(&best.map(|f| f.params).unwrap_or_default());
    let flow_residuals = Residuals::of(
        &pts.iter()
            .map(|p| (p.row, form.flow(p.er, p.c0), p.phi))
            .collect::<Vec<_>>(),
    );
    // efficiency against blade speed ratio
    let floor = opts.efficiency_floor;
    let eta_res = |e: &[f64], r: &mut [f64]| {
        for (i, p) in pts.iter().enumerate() {
            let v = turb_eta(e, p.er, p.c0, gamma, floor);
            r[i] = if p.eta <= floor {
                (v - floor).max(0.0) / 0.005
            } else {
                (v - p.eta) / 0.005
            };
        }
    };
    let best_pt = pts
        .iter()
        .max_by(|a, b| a.eta.total_cmp(&b.eta))
        .map(|p| (p.eta, blade_speed_ratio(p.er, p.c0, gamma)))
        .unwrap_or((0.75, 0.65));
    let e_lo = [floor + 0.05, 0.1, 0.01, 1.0];
    let e_hi = [0.98, 2.0, 10.0, 4.0];
    let starts = [
        [
            (best_pt.0 + 0.005).min(0.98),
            best_pt.1.clamp(0.1, 2.0),
            1.2,
            2.0,
        ],
        [(best_pt.0 + 0.02).min(0.98), 0.65, 2.0, 1.5],
    ];
    let mut best: Option<LsqFit> = None;
    for s0 in &starts {
        let f = levenberg_marquardt(&eta_res, pts.len(), s0, &e_lo, &e_hi, opts.max_iterations);
        if best.as_ref().is_none_or(|b| f.cost < b.cost) {
            best = Some(f);
        }
    }
    form.efficiency
        .copy_from_slice(&best.map(|f| f.params).unwrap_or_default());
    let efficiency_residuals = Residuals::of(
        &pts.iter()
            .map(|p| (p.row, form.efficiency(p.er, p.c0), p.eta))
            .collect::<Vec<_>>(),
    );
    let flow_f = |er: f64, c0: f64| form.flow(er, c0);
    let eta_f = |er: f64, c0: f64| form.efficiency(er, c0);
    // the expansion-ratio axis of Table 8-4: finer near 1
    let rows_of = |n: usize| -> Vec<f64> {
        (0..n)
            .map(|i| 1.0 + (er_max - 1.0) * (i as f64 / (n - 1) as f64).powf(1.5))
            .collect()
    };
    let table = tabulate(&flow_f, &eta_f, &rows_of, c_max, opts, Skip::Below(1.05));
    let map = turbine_map_of(&table).map_err(|e| {
        DataError::file(
            file,
            format!("the normalized map is not usable: {e} (check the data's ranges)"),
        )
    })?;
    Ok(NormalizedTurbine {
        form,
        table,
        map,
        flow_residuals,
        efficiency_residuals,
        options: opts.clone(),
        speed_lines: lines.len(),
        points: npts,
    })
}

impl NormalizedTurbine {
    /// The map file (the layout of `turbine_map.json`), with the fit and its
    /// residuals.
    pub fn to_json(&self, source: &str) -> Value {
        let t = &self.table;
        json!({
            "kind": "turbine_map",
            "description": "Non-dimensional turbine map (dissertation chapter 5; Appendix I eq. 70, layout of Tables 8-4, 8-5). Scale by wheel diameter D: mdot = N_TC * phi * D^2 * p_in / sqrt(R T_in), c0 = omega D / sqrt(gamma R T_in).",
            "source": format!("spool-turbo normalize --turbine {source} --diameter {} (spool_turbo::normalize): nozzle flow with centrifugal-head throttling, efficiency a power law in blade speed ratio with a {} floor, fitted by least squares and tabulated.", self.options.diameter, self.options.efficiency_floor),
            "gas": {"gamma": Device::Turbine.gas().gamma(), "R_J_per_kgK": Device::Turbine.gas().r},
            "fit": {
                "data": source,
                "diameter_m": self.options.diameter,
                "speed_lines": self.speed_lines,
                "points": self.points,
                "parameters": {
                    "flow": self.form.flow.to_vec(),
                    "efficiency": self.form.efficiency.to_vec(),
                    "efficiency_floor": self.form.efficiency_floor,
                },
                "residuals": {
                    "flow_coefficient": self.flow_residuals.to_json(),
                    "efficiency": self.efficiency_residuals.to_json(),
                },
                "interpolation_error": t.interpolation_error,
                "interpolation_tolerance": self.options.interpolation_tolerance,
                "grid": [t.rows.len(), t.c0.len()],
            },
            "expansion_ratio": {"unit": "1", "values": r6v(&t.rows)},
            "c0": {"unit": "1", "values": r6v(&t.c0)},
            "flow_coefficient": {"unit": "1", "layout": "rows: expansion_ratio, columns: c0", "values": r6m(&t.flow)},
            "efficiency": {"unit": "1", "layout": "rows: expansion_ratio, columns: c0", "values": r6m(&t.efficiency)},
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_laws_are_exact_inverses() {
        let g = GasProperties::AIR;
        for d in [0.05, 0.189, 0.4] {
            let n = corrected_speed(1.7, d, &g);
            assert!((tip_mach(n, d, &g) - 1.7).abs() < 1e-12);
            let m = corrected_mass_flow(0.2, d, &g);
            assert!((flow_coefficient(m, d, &g) - 0.2).abs() < 1e-12);
        }
        // mass flow with D^2, speed with 1/D
        let r = corrected_mass_flow(0.2, 0.2, &g) / corrected_mass_flow(0.2, 0.1, &g);
        assert!((r - 4.0).abs() < 1e-12);
        let r = corrected_speed(1.0, 0.2, &g) / corrected_speed(1.0, 0.1, &g);
        assert!((r - 0.5).abs() < 1e-12);
    }

    #[test]
    fn lm_fits_an_exponential() {
        let xs: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let res = |p: &[f64], r: &mut [f64]| {
            for (i, x) in xs.iter().enumerate() {
                r[i] = p[0] * (-p[1] * x).exp() - 2.0 * (-1.3 * x).exp();
            }
        };
        let f = levenberg_marquardt(&res, xs.len(), &[1.0, 0.5], &[0.0, 0.0], &[10.0, 10.0], 200);
        assert!((f.params[0] - 2.0).abs() < 1e-6 && (f.params[1] - 1.3).abs() < 1e-6);
    }
}
