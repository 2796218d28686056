//! The units Spool's variables and data files use, with their SI base-unit exponents and the
//! display units engineers read (FMI 2.0 section 2.2.2, `UnitDefinitions`).

/// A display unit: `display = factor * value + offset` (FMI 2.0 convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisplayUnit {
    pub name: &'static str,
    pub factor: f64,
    pub offset: f64,
}

/// A unit, as exponents of the SI base units plus `rad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    pub name: &'static str,
    pub kg: i32,
    pub m: i32,
    pub s: i32,
    pub k: i32,
    pub rad: i32,
    pub display: &'static [DisplayUnit],
}

const fn unit(name: &'static str, kg: i32, m: i32, s: i32, k: i32, rad: i32) -> Unit {
    Unit {
        name,
        kg,
        m,
        s,
        k,
        rad,
        display: &[],
    }
}

// The conversion factors, defined here once for all of Spool's Rust.
/// rad/s in one rpm (pi / 30).
pub const RAD_S_PER_RPM: f64 = std::f64::consts::PI / 30.0;
/// 60 / (2 pi): rpm in one rad/s (to the last digit; 1 / RAD_S_PER_RPM
/// rounds one unit higher in the last place).
pub const RPM_PER_RAD_S: f64 = 9.549_296_585_513_72;
/// N.m in one lbf.ft (0.3048 m x 4.448 221 615 260 5 N).
pub const NM_PER_LBFFT: f64 = 1.355_817_948_331_400_4;
/// lbf.ft in one N.m.
pub const LBFFT_PER_NM: f64 = 1.0 / NM_PER_LBFFT;
/// Pa in one psi.
pub const PA_PER_PSI: f64 = 6_894.757_293_168_361;
/// psi in one Pa.
pub const PSI_PER_PA: f64 = 1.0 / PA_PER_PSI;
/// m in one inch.
pub const M_PER_INCH: f64 = 0.0254;
/// W in one mechanical horsepower (550 ft.lbf/s).
pub const W_PER_HP: f64 = 745.699_871_582_270_2;
/// m3 in one US gallon.
pub const M3_PER_GALLON: f64 = 3.785_411_784e-3;
/// m3 in one oil barrel (42 US gallons), the unit frac rates are read in.
pub const M3_PER_BARREL: f64 = 42.0 * M3_PER_GALLON;
/// m3/s in one bbl/min.
pub const M3_S_PER_BBL_MIN: f64 = M3_PER_BARREL / 60.0;

impl Unit {
    /// `value` given in `unit_name` (this unit or one of its display units)
    /// in this unit; the error lists the units accepted.
    pub fn to_si(&self, value: f64, unit_name: &str) -> Result<f64, String> {
        if unit_name == self.name {
            return Ok(value);
        }
        match self.display.iter().find(|d| d.name == unit_name) {
            Some(d) => Ok((value - d.offset) / d.factor),
            None => {
                let accepted: Vec<&str> = std::iter::once(self.name)
                    .chain(self.display.iter().map(|d| d.name))
                    .collect();
                Err(format!("unit `{unit_name}` is not one of {accepted:?}"))
            }
        }
    }
}

pub const DIMENSIONLESS: Unit = unit("1", 0, 0, 0, 0, 0);
pub const SECOND: Unit = unit("s", 0, 0, 1, 0, 0);
pub const RAD_PER_S: Unit = Unit {
    display: &[DisplayUnit {
        name: "rpm",
        factor: RPM_PER_RAD_S,
        offset: 0.0,
    }],
    ..unit("rad/s", 0, 0, -1, 0, 1)
};
pub const NEWTON_METRE: Unit = Unit {
    display: &[DisplayUnit {
        name: "lbf.ft",
        factor: LBFFT_PER_NM,
        offset: 0.0,
    }],
    ..unit("N.m", 1, 2, -2, 0, 0)
};
pub const WATT: Unit = Unit {
    display: &[
        DisplayUnit {
            name: "kW",
            factor: 1e-3,
            offset: 0.0,
        },
        DisplayUnit {
            name: "hp",
            factor: 1.0 / W_PER_HP,
            offset: 0.0,
        },
    ],
    ..unit("W", 1, 2, -3, 0, 0)
};
pub const JOULE: Unit = Unit {
    display: &[
        DisplayUnit {
            name: "kJ",
            factor: 1e-3,
            offset: 0.0,
        },
        DisplayUnit {
            name: "kWh",
            factor: 1.0 / 3.6e6,
            offset: 0.0,
        },
    ],
    ..unit("J", 1, 2, -2, 0, 0)
};
pub const KILOGRAM: Unit = unit("kg", 1, 0, 0, 0, 0);
pub const KILOGRAM_METRE2: Unit = unit("kg.m2", 1, 2, 0, 0, 0);
pub const KILOGRAM_PER_S: Unit = unit("kg/s", 1, 0, -1, 0, 0);
pub const PASCAL: Unit = Unit {
    display: &[
        DisplayUnit {
            name: "bar",
            factor: 1e-5,
            offset: 0.0,
        },
        DisplayUnit {
            name: "psi",
            factor: PSI_PER_PA,
            offset: 0.0,
        },
    ],
    ..unit("Pa", 1, -1, -2, 0, 0)
};
pub const KELVIN: Unit = Unit {
    display: &[DisplayUnit {
        name: "degC",
        factor: 1.0,
        offset: -273.15,
    }],
    ..unit("K", 0, 0, 0, 1, 0)
};
pub const METRE: Unit = unit("m", 0, 1, 0, 0, 0);
pub const METRE_PER_S: Unit = unit("m/s", 0, 1, -1, 0, 0);
pub const METRE2: Unit = Unit {
    display: &[DisplayUnit {
        name: "in2",
        factor: 1.0 / (M_PER_INCH * M_PER_INCH),
        offset: 0.0,
    }],
    ..unit("m2", 0, 2, 0, 0, 0)
};
pub const METRE3: Unit = Unit {
    display: &[DisplayUnit {
        name: "bbl",
        factor: 1.0 / M3_PER_BARREL,
        offset: 0.0,
    }],
    ..unit("m3", 0, 3, 0, 0, 0)
};
pub const KILOGRAM_PER_METRE3: Unit = unit("kg/m3", 1, -3, 0, 0, 0);
pub const METRE3_PER_S: Unit = Unit {
    display: &[
        DisplayUnit {
            name: "gal/min",
            factor: 60.0 / M3_PER_GALLON,
            offset: 0.0,
        },
        DisplayUnit {
            name: "bbl/min",
            factor: 1.0 / M3_S_PER_BBL_MIN,
            offset: 0.0,
        },
    ],
    ..unit("m3/s", 0, 3, -1, 0, 0)
};
/// A friction coefficient k of a pressure drop k Q^2, Pa per (m3/s)^2;
/// shown in psi per (bbl/min)^2 (0.5 is 5000 psi at 100 bbl/min).
pub const PASCAL_SECOND2_PER_METRE6: Unit = Unit {
    display: &[DisplayUnit {
        name: "psi/(bbl/min)2",
        factor: PSI_PER_PA * M3_S_PER_BBL_MIN * M3_S_PER_BBL_MIN,
        offset: 0.0,
    }],
    ..unit("Pa.s2/m6", 1, -7, 0, 0, 0)
};
pub const PER_SECOND: Unit = unit("1/s", 0, 0, -1, 0, 0);
/// A speed governor's gains: output per rad/s of speed error (proportional),
/// per rad of its integral (integral), per rad/s^2 of acceleration (derivative).
pub const SECOND_PER_RAD: Unit = unit("s/rad", 0, 0, 1, 0, -1);
pub const PER_RAD: Unit = unit("1/rad", 0, 0, 0, 0, -1);
pub const SECOND2_PER_RAD: Unit = unit("s2/rad", 0, 0, 2, 0, -1);
pub const NEWTON_METRE_SECOND_PER_RAD: Unit = unit("N.m.s/rad", 1, 2, -1, 0, -1);
pub const NEWTON_METRE_PER_RAD: Unit = unit("N.m/rad", 1, 2, -2, 0, -1);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_si_reads_the_unit_and_its_display_units() {
        assert_eq!(PASCAL.to_si(2.0, "Pa"), Ok(2.0));
        assert!((PASCAL.to_si(1.0, "psi").unwrap() - 6894.757293168361).abs() < 1e-9);
        assert!((KELVIN.to_si(25.0, "degC").unwrap() - 298.15).abs() < 1e-12);
        // 42 US gallons, 0.158987294928 m3
        assert!((METRE3.to_si(1.0, "bbl").unwrap() - 0.158_987_294_928).abs() < 1e-15);
        let err = PASCAL.to_si(1.0, "atm").unwrap_err();
        assert!(err.contains("atm") && err.contains("psi"), "{err}");
    }
}
