//! The "Equations" section of `documentation/index.html`: what each model
//! integrates, written once per component and listed per model, so that the
//! engines that share a component (compressor, turbine, rotor, plenums,
//! combustion, friction, crankshaft, PID) share its text. The formulas follow
//! the code in `spool-physics` and the FMU crates; a number is the
//! dissertation's, and "addition" marks what the code does beyond it.

/// Where an equation comes from.
pub enum Source {
    /// Dissertation equation numbers.
    Eq(&'static [u16]),
    /// An unnumbered statement of the dissertation (section or figure).
    Text(&'static str),
    /// Not in the dissertation: what the code adds, and why.
    Addition(&'static str),
}

/// One equation: HTML with `<sub>`/`<sup>`, and its source.
pub struct Equation(pub &'static str, pub Source);

/// One component's equations and the symbols they use (HTML name, meaning
/// with unit).
pub struct Component {
    pub title: &'static str,
    pub equations: &'static [Equation],
    pub symbols: &'static [(&'static str, &'static str)],
}

use Source::{Addition, Eq, Text};

const CRANKSHAFT: Component = Component {
    title: "Crankshaft",
    equations: &[
        Equation("dω/dt = (τ<sub>B</sub> − τ<sub>load</sub>) / J", Eq(&[28])),
        Equation(
            "dω/dt = 0 while ω ≤ 0 and τ<sub>B</sub> &lt; τ<sub>load</sub>",
            Addition("a stopped engine is not driven backwards by its load"),
        ),
        Equation(
            "shaft_mode 1: ω = shaft_speed, dω/dt = 0",
            Addition("the grid port: the machine model owns the rotor"),
        ),
    ],
    symbols: &[
        ("ω", "crankshaft speed (engine_speed), rad/s"),
        ("τ<sub>B</sub>", "brake torque, N.m"),
        ("τ<sub>load</sub>", "load_torque, N.m"),
        ("J", "shaft_inertia, kg.m<sup>2</sup>"),
    ],
};

const STALL_GOVERNED: Component = Component {
    title: "Stall latch",
    equations: &[Equation(
        "stalled latches once ω &lt; ω<sub>stall</sub>; then ω<sub>set</sub> = 0 and the engine is shut down (no fuel; the gas engine's throttle shut)",
        Addition("the engine controller's shutdown"),
    )],
    symbols: &[
        ("ω<sub>stall</sub>", "stall_speed, rad/s"),
        ("ω<sub>set</sub>", "speed_setpoint the governor sees, rad/s"),
    ],
};

const FRICTION: Component = Component {
    title: "Friction and brake torque",
    equations: &[
        Equation("τ<sub>B</sub> = τ<sub>S</sub> − τ<sub>F</sub>", Eq(&[27])),
        Equation(
            "τ<sub>F</sub> = max(0, τ<sub>idle</sub> + (τ<sub>rated</sub> − τ<sub>idle</sub>) (|ω| − ω<sub>idle</sub>) / (ω<sub>rated</sub> − ω<sub>idle</sub>)) tanh(ω / 1 rad/s), τ<sub>idle</sub> = P<sub>idle</sub> / ω<sub>idle</sub>, τ<sub>rated</sub> = P<sub>rated</sub> / ω<sub>rated</sub>",
            Text(
                "section 2.2.6 and Appendix I section 8.5: friction linear in speed; the tanh through rest is an addition so that friction opposes the motion",
            ),
        ),
    ],
    symbols: &[
        ("τ<sub>S</sub>", "indicated torque, N.m"),
        ("τ<sub>F</sub>", "friction torque, N.m"),
        (
            "P<sub>idle</sub>, P<sub>rated</sub>",
            "friction power at low idle and at rated speed, W",
        ),
        (
            "ω<sub>idle</sub>, ω<sub>rated</sub>",
            "low idle and rated speed, rad/s",
        ),
    ],
};

const COMBUSTION: Component = Component {
    title: "Combustion and torque",
    equations: &[
        Equation(
            "τ<sub>max</sub> = f(ω) (Table 8-9; GasEngine engine_size 1 scales it with the power)",
            Eq(&[21]),
        ),
        Equation(
            "L = τ<sub>B</sub> / τ<sub>max</sub>, solved with the maps it indexes by four secant steps on the fixed point",
            Eq(&[22]),
        ),
        Equation(
            "ṁ<sub>a</sub> = η<sub>v</sub>(ω, L) ρ<sub>2</sub> V<sub>d</sub> ω / (2π n), n = 2 (zero for ω ≤ 0)",
            Eq(&[23, 73]),
        ),
        Equation(
            "ρ<sub>2</sub> = p<sub>2</sub> / (R T<sub>2</sub>)",
            Eq(&[24]),
        ),
        Equation(
            "ṁ<sub>exh</sub> = ṁ<sub>a</sub> + ṁ<sub>f</sub>",
            Eq(&[25, 74]),
        ),
        Equation(
            "T<sub>exh</sub> = f(ω, L) (Table 8-7), carried into the exhaust manifold as Q̇<sub>exh</sub> = ṁ<sub>exh</sub> c<sub>p,exh</sub> T<sub>exh</sub>",
            Eq(&[75]),
        ),
        Equation(
            "τ<sub>S</sub> = η<sub>Th</sub>(ω, L) ṁ<sub>f</sub> LHV / max(|ω|, ω<sub>floor</sub>)",
            Eq(&[26]),
        ),
    ],
    symbols: &[
        (
            "τ<sub>max</sub>",
            "maximum torque at the current speed, N.m",
        ),
        ("L", "load fraction, 1"),
        (
            "ṁ<sub>a</sub>, ṁ<sub>f</sub>, ṁ<sub>exh</sub>",
            "air, fuel and exhaust mass flow, kg/s",
        ),
        (
            "η<sub>v</sub>, η<sub>Th</sub>",
            "volumetric and indicated thermal efficiency maps (Tables 8-6, 8-8), 1",
        ),
        (
            "ρ<sub>2</sub>, p<sub>2</sub>, T<sub>2</sub>",
            "intake manifold density (kg/m<sup>3</sup>), pressure (Pa), temperature (K)",
        ),
        ("V<sub>d</sub>", "total displacement, m<sup>3</sup>"),
        ("LHV", "lower heating value of the fuel, J/kg"),
        (
            "ω<sub>floor</sub>",
            "speed floor that keeps the torque finite at rest, rad/s",
        ),
    ],
};

const COMPRESSOR: Component = Component {
    title: "Compressor (each stage)",
    equations: &[
        Equation(
            "P<sub>idx</sub> = (Π − 1) / (Π<sub>surge</sub>(c<sub>0</sub>) − 1), clamped to [0, 1] (1 beyond surge), Π = p<sub>d</sub> / p<sub>u</sub>",
            Eq(&[9, 67]),
        ),
        Equation(
            "c<sub>0</sub> = |ω<sub>TC</sub>| D<sub>C</sub> / √(γ R T<sub>u</sub>)",
            Eq(&[10]),
        ),
        Equation(
            "φ<sub>C</sub> = f(P<sub>idx</sub>, c<sub>0</sub>), η<sub>C</sub> = f(P<sub>idx</sub>, c<sub>0</sub>) (Tables 8-1 to 8-3, <code>compressor_map.json</code>)",
            Text("section 2.2.1"),
        ),
        Equation(
            "ṁ<sub>C</sub> = N<sub>TC</sub> φ<sub>C</sub> D<sub>C</sub><sup>2</sup> p<sub>u</sub> / √(R T<sub>u</sub>)",
            Eq(&[11, 66]),
        ),
        Equation(
            "T<sub>C,out</sub> = T<sub>u</sub> (1 + (Π<sup>(γ−1)/γ</sup> − 1) / η<sub>C</sub>)",
            Eq(&[12, 69]),
        ),
        Equation(
            "τ<sub>C</sub> = ṁ<sub>C</sub> c<sub>p</sub> T<sub>u</sub> (Π<sup>(γ−1)/γ</sup> − 1) / (N<sub>TC</sub> η<sub>C</sub> max(|ω<sub>TC</sub>|, 10 rad/s))",
            Eq(&[13, 68]),
        ),
        Equation(
            "for Π ≤ 1: φ<sub>C</sub> = φ<sub>C</sub>(0, c<sub>0</sub>) + k<sub>r</sub> (1 − Π), T<sub>C,out</sub> = T<sub>u</sub>, τ<sub>C</sub> = 0",
            Addition(
                "the wheel passes flow like a restriction when the engine pulls its outlet below its inlet",
            ),
        ),
        Equation(
            "for Π > Π<sub>surge</sub>(c<sub>0</sub>): φ<sub>C</sub> = −k<sub>r</sub> (Π − Π<sub>surge</sub>), τ<sub>C</sub> = 0",
            Addition(
                "deep surge: the volume behind a slowing rotor (a stalled engine's) flows back through the wheel; Π<sub>surge</sub> is 1 at rest, so it empties to the inlet pressure",
            ),
        ),
    ],
    symbols: &[
        (
            "p<sub>u</sub>, T<sub>u</sub>, p<sub>d</sub>",
            "inlet pressure (Pa) and temperature (K), outlet pressure (Pa)",
        ),
        ("Π<sub>surge</sub>", "surge-line pressure ratio, 1"),
        ("c<sub>0</sub>", "tip Mach number, 1"),
        (
            "φ<sub>C</sub>, η<sub>C</sub>",
            "mass-flow coefficient and isentropic efficiency, 1",
        ),
        (
            "D<sub>C</sub>",
            "wheel diameter, m (a parameter; the dissertation sizes it by eq. 59, which the model does not integrate)",
        ),
        ("N<sub>TC</sub>", "turbochargers in parallel per stage, 1"),
        (
            "γ, R, c<sub>p</sub>",
            "air: 1.396, 287 J/(kg.K), 1011 J/(kg.K)",
        ),
        ("k<sub>r</sub>", "restriction coefficient, 1"),
    ],
};

const TURBINE: Component = Component {
    title: "Turbine (each stage)",
    equations: &[
        Equation(
            "c<sub>0,T</sub> = |ω<sub>TC</sub>| D<sub>T</sub> / √(γ R T<sub>u</sub>); φ<sub>T</sub>, η<sub>T</sub> = f(p<sub>u</sub> / p<sub>d</sub>, c<sub>0,T</sub>) (Tables 8-4, 8-5, <code>turbine_map.json</code>)",
            Text("section 2.2.2"),
        ),
        Equation(
            "ṁ<sub>T</sub> = N<sub>TC</sub> φ<sub>T</sub> D<sub>T</sub><sup>2</sup> p<sub>u</sub> / √(R T<sub>u</sub>), zero for p<sub>u</sub> ≤ p<sub>d</sub>",
            Eq(&[14, 70]),
        ),
        Equation(
            "τ<sub>T</sub> = η<sub>T</sub> ṁ<sub>T</sub> c<sub>p</sub> T<sub>u</sub> (1 − (p<sub>d</sub> / p<sub>u</sub>)<sup>(γ−1)/γ</sup>) / (N<sub>TC</sub> max(|ω<sub>TC</sub>|, 10 rad/s))",
            Eq(&[15, 71]),
        ),
        Equation(
            "T<sub>T,out</sub> = T<sub>u</sub> (1 − η<sub>T</sub> (1 − (p<sub>d</sub> / p<sub>u</sub>)<sup>(γ−1)/γ</sup>))",
            Eq(&[16, 72]),
        ),
    ],
    symbols: &[
        ("D<sub>T</sub>", "turbine wheel diameter, m"),
        (
            "φ<sub>T</sub>, η<sub>T</sub>",
            "mass-flow coefficient and isentropic efficiency, 1",
        ),
        (
            "γ, R, c<sub>p</sub>",
            "exhaust: 1.273, 286 J/(kg.K), 1332 J/(kg.K)",
        ),
    ],
};

const ROTOR: Component = Component {
    title: "Turbocharger rotor (each stage)",
    equations: &[
        Equation(
            "dω<sub>TC</sub>/dt = (τ<sub>T</sub> − τ<sub>C</sub> − max(0, τ<sub>b</sub> − τ<sub>T</sub>)) / I<sub>TC</sub>",
            Eq(&[17]),
        ),
        Equation(
            "high-pressure rotor: τ<sub>T</sub> + τ<sub>A</sub> / N<sub>TC</sub> in place of τ<sub>T</sub>, τ<sub>A</sub> = η<sub>A</sub> min(P<sub>cmd</sub>, P<sub>A,max</sub>) f / max(ω<sub>TC</sub>, 0.1 ω<sub>max</sub>) ≥ 0, f = clamp((ω<sub>max</sub> − ω<sub>TC</sub>) / (0.02 ω<sub>max</sub>), 0, 1), ω<sub>max</sub> = v<sub>tip</sub> / (D<sub>C</sub>/2); dE<sub>A</sub>/dt = τ<sub>A</sub> ω<sub>TC</sub> / η<sub>A</sub>",
            Addition(
                "the turbocharger assist of section 4.4 (Figure 4-19): an electric machine through a one-way clutch, never above the rotor's speed limit",
            ),
        ),
        Equation(
            "τ<sub>b</sub> = I<sub>TC</sub> ω<sub>TC</sub> / T<sub>rd</sub>",
            Addition(
                "bearing friction: the turbine map's efficiency counts it while the turbine drives the rotor (eq. 17 unchanged there); what the turbine's torque does not cover brakes the rotor, which then runs down once the gas stops",
            ),
        ),
    ],
    symbols: &[
        ("ω<sub>TC</sub>", "rotor speed, rad/s"),
        ("I<sub>TC</sub>", "inertia of one rotor, kg.m<sup>2</sup>"),
        (
            "T<sub>rd</sub>",
            "coast-down time constant with no gas flow, s (<code>turbo_rundown_time</code>)",
        ),
        (
            "P<sub>cmd</sub>, P<sub>A,max</sub>, η<sub>A</sub>, v<sub>tip</sub>",
            "assist command, rating, efficiency and tip-speed limit (<code>turbo_assist_power</code>, <code>turbo_assist_rating</code>, <code>turbo_assist_efficiency</code>, <code>turbo_assist_tip_speed_limit</code>)",
        ),
        (
            "E<sub>A</sub>",
            "electrical energy used, J (<code>turbo_assist_energy</code>)",
        ),
    ],
};

const ADIABATIC_PLENUM: Component = Component {
    title: "Adiabatic plenum (each, see the volumes below)",
    equations: &[
        Equation(
            "dp<sub>i</sub>/dt = R / (V<sub>i</sub> c<sub>v</sub>) (ṁ<sub>in</sub> c<sub>p</sub> T<sub>in</sub> − ṁ<sub>out</sub> c<sub>p</sub> T<sub>i</sub>)",
            Eq(&[19]),
        ),
        Equation(
            "dT<sub>i</sub>/dt = T<sub>i</sub> / p<sub>i</sub> (dp<sub>i</sub>/dt − R T<sub>i</sub> (ṁ<sub>in</sub> − ṁ<sub>out</sub>) / V<sub>i</sub>)",
            Eq(&[18]),
        ),
    ],
    symbols: &[
        (
            "p<sub>i</sub>, T<sub>i</sub>",
            "plenum pressure (Pa) and temperature (K): states",
        ),
        ("V<sub>i</sub>", "volume, m<sup>3</sup>"),
        (
            "ṁ<sub>in</sub>, T<sub>in</sub>, ṁ<sub>out</sub>",
            "inflow (kg/s) at its temperature (K), outflow (kg/s) at T<sub>i</sub>; a reversed flow at T<sub>i</sub>",
        ),
        ("c<sub>v</sub>", "c<sub>p</sub> − R, J/(kg.K)"),
    ],
};

const ISOTHERMAL_PLENUM: Component = Component {
    title: "Isothermal volume (intercooler)",
    equations: &[Equation(
        "dp/dt = (ṁ<sub>in</sub> − ṁ<sub>out</sub>) R T / V, T held (no pressure drop)",
        Eq(&[20]),
    )],
    symbols: &[
        ("p", "pressure, Pa: a state"),
        (
            "T",
            "intake_manifold_temperature (DieselEngine) or the intercooler temperature (GasEngine), K",
        ),
        ("V", "volume, m<sup>3</sup>"),
    ],
};

const PID: Component = Component {
    title: "PID with clamping anti-windup (governors and boost controller)",
    equations: &[
        Equation(
            "u = K<sub>P</sub> e + x<sub>i</sub> − K<sub>D</sub> N<sub>f</sub> (ω − x<sub>d</sub>), output clamp(u, u<sub>lo</sub>, u<sub>hi</sub>)",
            Text(
                "Appendix II Figure 9-5; the derivative on the measured speed is an addition (no setpoint kick)",
            ),
        ),
        Equation(
            "dx<sub>d</sub>/dt = N<sub>f</sub> (ω − x<sub>d</sub>)",
            Addition("first-order derivative filter"),
        ),
        Equation(
            "dx<sub>i</sub>/dt = K<sub>I</sub> e (1 − s(z)), s(z) = z<sup>2</sup> (3 − 2z), z = clamp((u − (u<sub>hi</sub> − b)) / b, 0, 1) for K<sub>I</sub> e &gt; 0 and z = clamp(((u<sub>lo</sub> + b) − u) / b, 0, 1) for K<sub>I</sub> e &lt; 0, b = 10<sup>−3</sup> (u<sub>hi</sub> − u<sub>lo</sub>)",
            Addition(
                "clamping anti-windup, faded over the last 0.1 % of the range so the right-hand side stays smooth",
            ),
        ),
    ],
    symbols: &[
        ("e", "error (setpoint minus measurement)"),
        (
            "x<sub>i</sub>, x<sub>d</sub>",
            "integrator (output units) and derivative-filter state (rad/s): states",
        ),
        (
            "K<sub>P</sub>, K<sub>I</sub>, K<sub>D</sub>",
            "gains, output per unit error (per s, times s)",
        ),
        ("N<sub>f</sub>", "derivative filter coefficient, 1/s"),
        ("u<sub>lo</sub>, u<sub>hi</sub>", "output limits"),
    ],
};

const DIESEL_GOVERNOR: Component = Component {
    title: "Governor, smoke limit and maximum fueling",
    equations: &[
        Equation(
            "ṁ<sub>f</sub> = the PID above with e = ω<sub>set</sub> − ω (rad/s), u<sub>lo</sub> = ṁ<sub>f,min</sub>, u<sub>hi</sub> = max(min(ṁ<sub>a</sub> / R<sub>min</sub>, ṁ<sub>f,τmax</sub>(ω)), ṁ<sub>f,min</sub>)",
            Text("section 2.2.7, Figure 2-6"),
        ),
        Equation(
            "[K<sub>P</sub>, K<sub>I</sub>, K<sub>D</sub>] = f(L̂) (<code>gain_schedule.json</code>)",
            Text("section 2.2.7: gains scheduled on load"),
        ),
        Equation(
            "dL̂/dt = (L − L̂) / T<sub>L</sub>",
            Addition(
                "the controller's filtered load estimate that the schedule reads (load_filter_time)",
            ),
        ),
    ],
    symbols: &[
        (
            "R<sub>min</sub>",
            "afr_min, the smoke limit's minimum air-fuel ratio, 1",
        ),
        ("ṁ<sub>f,τmax</sub>(ω)", "maximum fueling curve, kg/s"),
        ("ṁ<sub>f,min</sub>", "lower fuel limit, kg/s"),
        ("L̂", "load estimate, 1: a state"),
        ("T<sub>L</sub>", "load_filter_time, s"),
    ],
};

const DIESEL_VOLUMES: Component = Component {
    title: "Volumes (DieselEngine)",
    equations: &[
        Equation(
            "compressor interstage (two stages): adiabatic, ṁ<sub>in</sub> = ṁ<sub>C,LP</sub> at T<sub>C,out,LP</sub>, ṁ<sub>out</sub> = ṁ<sub>C,HP</sub>",
            Text("Table 2-4"),
        ),
        Equation(
            "intercooler and intake manifold: isothermal at T<sub>2</sub>, ṁ<sub>in</sub> = ṁ<sub>C,HP</sub>, ṁ<sub>out</sub> = ṁ<sub>a</sub>",
            Eq(&[20]),
        ),
        Equation(
            "exhaust manifold: adiabatic, ṁ<sub>in</sub> = ṁ<sub>exh</sub> at T<sub>exh</sub>, ṁ<sub>out</sub> = ṁ<sub>T,HP</sub>",
            Text("Table 2-4"),
        ),
        Equation(
            "turbine interstage (two stages): adiabatic, ṁ<sub>in</sub> = ṁ<sub>T,HP</sub> at T<sub>T,out,HP</sub>, ṁ<sub>out</sub> = ṁ<sub>T,LP</sub>; the LP compressor draws from and the LP turbine exhausts to the ambient (one stage: the only compressor and turbine do)",
            Text("Table 2-4"),
        ),
    ],
    symbols: &[("HP, LP", "high- and low-pressure stage")],
};

const THROTTLE: Component = Component {
    title: "Throttle (variable-area orifice)",
    equations: &[
        Equation(
            "A = A<sub>max</sub> f(x<sub>T</sub>) (<code>gas_throttle_area.json</code>)",
            Text("section 3.1.1"),
        ),
        Equation(
            "B<sub>cr</sub> = (2 / (γ + 1))<sup>γ/(γ−1)</sup>",
            Eq(&[29]),
        ),
        Equation(
            "B = p<sub>d</sub> / p<sub>u</sub> &lt; B<sub>cr</sub> (choked): ṁ = C<sub>D</sub> A p<sub>u</sub> √(γ / (R T<sub>u</sub>) B<sub>cr</sub><sup>(γ+1)/γ</sup>)",
            Eq(&[30]),
        ),
        Equation(
            "B<sub>cr</sub> ≤ B ≤ B<sub>lam</sub> (subsonic): ṁ = C<sub>D</sub> A p<sub>u</sub> √(2γ / (R T<sub>u</sub> (γ − 1)) (B<sup>2/γ</sup> − B<sup>(γ+1)/γ</sup>))",
            Eq(&[31]),
        ),
        Equation(
            "B &gt; B<sub>lam</sub> (laminar): ṁ = C<sub>D</sub> A p<sub>u</sub> √(2γ / (R T<sub>u</sub> (γ − 1)) (B<sub>lam</sub><sup>2/γ</sup> − B<sub>lam</sub><sup>(γ+1)/γ</sup>)) (1 − B) / (1 − B<sub>lam</sub>)",
            Eq(&[32]),
        ),
        Equation(
            "Q̇ = ṁ c<sub>p</sub> T<sub>u</sub>; with p<sub>b</sub> &gt; p<sub>a</sub> the sides swap and ṁ is negative",
            Eq(&[33]),
        ),
    ],
    symbols: &[
        ("x<sub>T</sub>", "throttle position, 0 shut .. 1 wide open"),
        (
            "A<sub>max</sub>, f",
            "bore area (m<sup>2</sup>) and open-area fraction (1)",
        ),
        ("C<sub>D</sub>", "discharge coefficient, 1"),
        (
            "p<sub>u</sub>, T<sub>u</sub>, p<sub>d</sub>",
            "upstream pressure (Pa) and temperature (K), downstream pressure (Pa)",
        ),
        (
            "B<sub>lam</sub>",
            "laminar limit of p<sub>d</sub> / p<sub>u</sub>, 1 (eq. 32 as the code writes it: with the factor (1 − B) and the condition on p<sub>d</sub> / p<sub>u</sub>, so it meets eq. 31 at B<sub>lam</sub>)",
        ),
    ],
};

const THROTTLE_GOVERNOR: Component = Component {
    title: "Speed governor (throttle)",
    equations: &[
        Equation(
            "x<sub>T</sub> = the PID above with e = ω<sub>set</sub> − ω (rad/s), u<sub>lo</sub> = 0, u<sub>hi</sub> = 1, fixed gains",
            Text("section 3.1.1, Figure 3-2; the derivative path is an addition"),
        ),
        Equation(
            "x<sub>T</sub> = 0 once stalled",
            Addition(
                "the controller's shutdown: the derivative on a falling speed would open the throttle again",
            ),
        ),
    ],
    symbols: &[
        (
            "K<sub>P</sub>, K<sub>I</sub>, K<sub>D</sub>",
            "governor_kp, governor_ki, governor_kd, 1 per rad/s",
        ),
        ("N<sub>f</sub>", "governor_derivative_filter, 1/s"),
    ],
};

const FUEL_VALVE: Component = Component {
    title: "Fuel valve",
    equations: &[
        Equation(
            "ṁ<sub>f</sub> = clamp(ṁ<sub>a</sub> / AFR<sub>cmd</sub>, 0, ṁ<sub>f,max</sub>)",
            Text("section 3.1.2"),
        ),
        Equation(
            "ṁ<sub>f</sub> = 0 once stalled",
            Addition("the gas shut off by the controller"),
        ),
    ],
    symbols: &[
        ("AFR<sub>cmd</sub>", "commanded air-fuel ratio, 1"),
        ("ṁ<sub>f,max</sub>", "maximum fueling, kg/s"),
    ],
};

const WASTEGATE: Component = Component {
    title: "Wastegate and boost controller",
    equations: &[
        Equation(
            "ṁ<sub>wg</sub> = the throttle's orifice (eqs. 29-32) with exhaust gas from the exhaust manifold (p<sub>3</sub>, T<sub>3</sub>) to the ambient, A = A<sub>wg</sub> x<sub>wg</sub>",
            Addition("the dissertation does not say how the boost is limited"),
        ),
        Equation(
            "x<sub>wg</sub> = the PID above with e = r<sub>set</sub> − p<sub>2</sub> / p<sub>1</sub> − k<sub>o</sub> max(0, u<sub>thr</sub> − 1), K<sub>D</sub> = 0, u<sub>lo</sub> = 0, u<sub>hi</sub> = 1",
            Addition(
                "PI on the throttle pressure ratio; k<sub>o</sub> (<code>boost_override_gain</code>, 0 by default) makes it split range with the throttle governor, whose demand u<sub>thr</sub> beyond wide open then closes the valve",
            ),
        ),
    ],
    symbols: &[
        ("x<sub>wg</sub>", "valve position, 0 shut .. 1 open"),
        ("A<sub>wg</sub>", "valve bore area, m<sup>2</sup>"),
        ("r<sub>set</sub>", "boost_pressure_ratio_setpoint, 1"),
        (
            "p<sub>1</sub>, p<sub>2</sub>",
            "intercooler and intake manifold pressure, Pa",
        ),
    ],
};

const GAS_VOLUMES: Component = Component {
    title: "Volumes (GasEngine)",
    equations: &[
        Equation(
            "intercooler: isothermal at T<sub>1</sub>, ṁ<sub>in</sub> = ṁ<sub>C,HP</sub>, ṁ<sub>out</sub> = ṁ<sub>thr</sub>",
            Eq(&[20]),
        ),
        Equation(
            "intake manifold: adiabatic, ṁ<sub>in</sub> = ṁ<sub>thr</sub> at T<sub>1</sub>, ṁ<sub>out</sub> = ṁ<sub>a</sub> (a backward throttle flow adds to ṁ<sub>out</sub>)",
            Text("section 3.1, Appendix II section 9.2"),
        ),
        Equation(
            "air assist into the intake manifold: ṁ<sub>aa</sub> = the throttle's orifice (eqs. 29-32) from the tank (p<sub>t</sub> = m<sub>t</sub> R T<sub>t</sub> / V<sub>t</sub>, T<sub>t</sub>) to (p<sub>2</sub>, T<sub>2</sub>), A = A<sub>aa</sub> x<sub>aa</sub>, ṁ<sub>aa</sub> ≥ 0; dm<sub>t</sub>/dt = −ṁ<sub>aa</sub>; it joins ṁ<sub>in</sub>, mixed at T<sub>t</sub>",
            Addition(
                "the compressed-air boost of section 4.4 (Figures 4-20, 4-21): an isothermal tank behind a non-return valve; the fuel valve meters on ṁ<sub>a</sub>, so the air is fuelled",
            ),
        ),
        Equation(
            "exhaust manifold: adiabatic, ṁ<sub>in</sub> = ṁ<sub>exh</sub> at T<sub>exh</sub>, ṁ<sub>out</sub> = ṁ<sub>T,HP</sub> + ṁ<sub>wg</sub> (a backward ṁ<sub>wg</sub> enters at the ambient temperature)",
            Addition("the wastegate outflow"),
        ),
        Equation(
            "compressor and turbine interstages (two stages) as in the diesel: ṁ<sub>C,LP</sub> → ṁ<sub>C,HP</sub>, ṁ<sub>T,HP</sub> → ṁ<sub>T,LP</sub>",
            Text("Table 2-4"),
        ),
    ],
    symbols: &[
        ("ṁ<sub>thr</sub>", "throttle mass flow, kg/s"),
        (
            "x<sub>aa</sub>, V<sub>t</sub>, T<sub>t</sub>",
            "air valve command, tank volume and temperature (<code>air_assist_command</code>, <code>air_tank_volume</code>, <code>air_tank_temperature</code>); A<sub>aa</sub> from <code>gas_air_assist_valve.json</code>",
        ),
    ],
};

const TRANSFER_FUNCTION_GOVERNOR: Component = Component {
    title: "Governor, actuator, dead time and torque limit",
    equations: &[
        Equation(
            "e = (ω<sub>set</sub> − ω) / ω<sub>set</sub> − droop x̄<sub>5</sub>, x̄<sub>5</sub> = clamp(x<sub>5</sub>, torque_limit_min, torque_limit_max)",
            Text("Figure 2-1"),
        ),
        Equation(
            "control box (1 + T<sub>3</sub>s) / (1 + T<sub>1</sub>s + T<sub>1</sub>T<sub>2</sub>s<sup>2</sup>): dx<sub>1</sub>/dt = x<sub>2</sub>, T<sub>1</sub>T<sub>2</sub> dx<sub>2</sub>/dt = e − x<sub>1</sub> − T<sub>1</sub>x<sub>2</sub>, u<sub>1</sub> = x<sub>1</sub> + T<sub>3</sub>x<sub>2</sub>",
            Text("Figure 2-1"),
        ),
        Equation(
            "actuator K (1 + T<sub>4</sub>s) / (s (1 + T<sub>5</sub>s)(1 + T<sub>6</sub>s)): dx<sub>3</sub>/dt = x<sub>4</sub>, T<sub>5</sub>T<sub>6</sub> dx<sub>4</sub>/dt = u<sub>1</sub> − x<sub>3</sub> − (T<sub>5</sub> + T<sub>6</sub>)x<sub>4</sub>, dx<sub>5</sub>/dt = K (x<sub>3</sub> + T<sub>4</sub>x<sub>4</sub>), zero at a limit it drives further into",
            Text("Figure 2-1, with clamping anti-windup"),
        ),
        Equation(
            "τ<sub>B</sub>(t) = τ<sub>max</sub> x̄<sub>5</sub>(t − T<sub>D</sub>)",
            Text("Figure 2-1"),
        ),
        Equation(
            "τ<sub>B</sub> = 0 once stalled latches (ω &lt; ω<sub>stall</sub>)",
            Addition("the fuel cut of a stalled engine"),
        ),
    ],
    symbols: &[
        (
            "x<sub>1</sub> .. x<sub>5</sub>",
            "governor states; x̄<sub>5</sub> is the per-unit torque demand (governor_output)",
        ),
        ("T<sub>1</sub> .. T<sub>6</sub>", "time constants, s"),
        ("K", "actuator gain, 1/s"),
        ("droop", "speed droop, 1"),
        ("τ<sub>max</sub>", "max_torque, N.m"),
        ("T<sub>D</sub>", "dead time, s"),
    ],
};

const CONVERTER: Component = Component {
    title: "Torque converter",
    equations: &[
        Equation(
            "R<sub>ω</sub> = ω<sub>T</sub> ω<sub>I</sub> / max(ω<sub>I</sub><sup>2</sup>, ω<sub>floor</sub><sup>2</sup>)",
            Addition("the speed ratio regularised at a standing impeller"),
        ),
        Equation(
            "k<sub>1</sub> dR<sub>t</sub>/dt = R<sub>t</sub>* − R<sub>t</sub> (R<sub>t</sub> used clamped to [0.05, 10])",
            Eq(&[34]),
        ),
        Equation(
            "unlocked: R<sub>t</sub>* = f(R<sub>ω</sub>) (Table 4-1)",
            Eq(&[35]),
        ),
        Equation(
            "K = f(R<sub>ω</sub>), tabulated as C = 1 / K<sub>SI</sub><sup>2</sup> with C(1) = 0; overrun (R<sub>ω</sub> &gt; 1) mirrors C(R) = −C(2 − R)",
            Eq(&[36]),
        ),
        Equation(
            "τ<sub>I</sub> = C(R<sub>ω</sub>) ω<sub>I</sub> |ω<sub>I</sub>|",
            Eq(&[37]),
        ),
        Equation(
            "I<sub>T</sub> dω<sub>T</sub>/dt = R<sub>t</sub> τ<sub>I</sub> − τ<sub>in</sub>",
            Eq(&[38]),
        ),
        Equation("locked: R<sub>t</sub>* = 1", Eq(&[39])),
        Equation(
            "k<sub>2</sub> dω<sub>T</sub>/dt = ω<sub>I</sub> − ω<sub>T</sub>",
            Eq(&[40]),
        ),
        Equation(
            "locked: τ<sub>T</sub> = I<sub>T</sub> dω<sub>T</sub>/dt + τ<sub>in</sub>, τ<sub>I</sub> = τ<sub>T</sub> / R<sub>t</sub>",
            Addition(
                "the lock-up clutch's torque, and the impeller torque from the torque ratio's definition",
            ),
        ),
        Equation(
            "the clutch opens at a gear command, the new ratio engages engage_delay later, the clutch closes relock_delay after the command",
            Text("section 4.3 timings"),
        ),
    ],
    symbols: &[
        (
            "ω<sub>I</sub>, ω<sub>T</sub>",
            "impeller (engine_speed) and turbine speed, rad/s; ω<sub>T</sub> a state",
        ),
        (
            "R<sub>t</sub>, R<sub>t</sub>*",
            "lagged torque ratio (a state) and its target, 1",
        ),
        (
            "K",
            "capacity factor, rpm/√(lbf.ft) (K<sub>SI</sub> = K / 11.12)",
        ),
        (
            "τ<sub>I</sub>, τ<sub>T</sub>, τ<sub>in</sub>",
            "impeller, turbine and transmission input torque, N.m",
        ),
        ("I<sub>T</sub>", "turbine inertia, kg.m<sup>2</sup>"),
        (
            "k<sub>1</sub>, k<sub>2</sub>",
            "torque-ratio lag and clutch slip time constants, s",
        ),
        ("ω<sub>floor</sub>", "impeller speed floor, rad/s"),
    ],
};

const TRANSMISSION: Component = Component {
    title: "Transmission",
    equations: &[
        Equation("dφ/dt = ω<sub>T</sub> − G ω<sub>o</sub>", Eq(&[41])),
        Equation("τ<sub>in</sub> = c dφ/dt + k φ", Eq(&[42])),
        Equation("τ<sub>out</sub> = G τ<sub>in</sub>", Eq(&[43])),
    ],
    symbols: &[
        (
            "φ",
            "twist, rad: a state (counted opposite to the dissertation's sign, so that both torques are positive when driving)",
        ),
        (
            "G",
            "gear ratio (input / output speed) of the engaged gear, 1",
        ),
        ("ω<sub>o</sub>", "output shaft speed, rad/s"),
        (
            "k, c",
            "transmission_stiffness (N.m/rad) and transmission_damping (N.m.s/rad)",
        ),
    ],
};

const SHAFTS: Component = Component {
    title: "Output shaft, gear box and pump crankshaft",
    equations: &[
        Equation(
            "(J<sub>o</sub> + J<sub>p</sub> / N<sup>2</sup>) dω<sub>o</sub>/dt = τ<sub>out</sub> − τ<sub>pump</sub> / N, ω<sub>p</sub> = ω<sub>o</sub> / N",
            Text("section 4.1: a rigid reduction gear box"),
        ),
        Equation(
            "dc/dt = −ω<sub>p</sub> s + k<sub>r</sub> (1 − c<sup>2</sup> − s<sup>2</sup>) c, ds/dt = ω<sub>p</sub> c + k<sub>r</sub> (1 − c<sup>2</sup> − s<sup>2</sup>) s, (cos θ, sin θ) = (c, s) / √(c<sup>2</sup> + s<sup>2</sup>)",
            Addition("the crank angle carried as a bounded rotation"),
        ),
    ],
    symbols: &[
        (
            "J<sub>o</sub>, J<sub>p</sub>",
            "output shaft and pump inertia, kg.m<sup>2</sup>",
        ),
        ("N", "reduction ratio, 1"),
        (
            "ω<sub>p</sub>, θ",
            "pump crank speed (rad/s) and angle (rad)",
        ),
        ("c, s", "crank states, 1"),
        ("k<sub>r</sub>", "radial gain, 1/s"),
        ("τ<sub>pump</sub>", "pump_torque, N.m"),
    ],
};

const PUMP: Component = Component {
    title: "Plunger pump (each cylinder i = 0 .. 4 at θ<sub>i</sub> = θ + 2πi/5)",
    equations: &[
        Equation(
            "L<sub>3</sub> = L<sub>1</sub> cos θ<sub>i</sub> + √(L<sub>2</sub><sup>2</sup> − (L<sub>1</sub> sin θ<sub>i</sub>)<sup>2</sup>)",
            Eq(&[44]),
        ),
        Equation(
            "V = A (L<sub>1</sub> + L<sub>2</sub> − L<sub>3</sub>) + V<sub>c</sub>",
            Eq(&[45]),
        ),
        Equation(
            "dV/dt = A ω<sub>p</sub> (L<sub>1</sub> sin θ<sub>i</sub> + L<sub>1</sub><sup>2</sup> sin θ<sub>i</sub> cos θ<sub>i</sub> / √(L<sub>2</sub><sup>2</sup> − L<sub>1</sub><sup>2</sup> sin<sup>2</sup> θ<sub>i</sub>))",
            Eq(&[46]),
        ),
        Equation(
            "τ<sub>pump</sub> = −Σ<sub>i</sub> p<sub>i</sub> dV/dθ<sub>i</sub>, the virtual-work form of τ = p A L<sub>1</sub> cos θ<sub>2</sub> / cos(asin(L<sub>1</sub> sin θ<sub>i</sub> / L<sub>2</sub>)), θ<sub>2</sub> = π/2 − θ<sub>i</sub> − asin(L<sub>1</sub> sin θ<sub>i</sub> / L<sub>2</sub>)",
            Eq(&[47, 48]),
        ),
    ],
    symbols: &[
        (
            "L<sub>1</sub>, L<sub>2</sub>, L<sub>3</sub>",
            "crank arm (half the stroke), connecting rod, wrist pin to crank centre, m",
        ),
        ("A", "plunger area π b<sup>2</sup>/4, m<sup>2</sup>"),
        (
            "V, V<sub>c</sub>",
            "chamber and clearance volume, m<sup>3</sup>",
        ),
        ("p<sub>i</sub>", "chamber pressure, Pa gauge"),
    ],
};

const CHAMBERS: Component = Component {
    title: "Pump chambers",
    equations: &[
        Equation(
            "dp/dt = E / V (Q<sub>in</sub> − Q<sub>out</sub> − dV/dt)",
            Text("section 4.1.4, the variable hydraulic chamber"),
        ),
        Equation(
            "sealed: p = p<sub>0</sub> − E ln(V / V<sub>0</sub>)",
            Addition("the chamber equation solved in closed form from where it sealed"),
        ),
        Equation(
            "discharging: p = p<sub>h</sub> + Δp<sub>out</sub>(−dV/dt); filling: p = p<sub>s</sub> − Δp<sub>in</sub>(dV/dt)",
            Addition(
                "the quasi-static limit with a valve open (the valve transients last microseconds)",
            ),
        ),
    ],
    symbols: &[
        ("E", "bulk_modulus, Pa"),
        (
            "p<sub>0</sub>, V<sub>0</sub>",
            "pressure and volume where the chamber sealed",
        ),
        (
            "p<sub>s</sub>, p<sub>h</sub>",
            "suction and discharge header pressure, Pa gauge",
        ),
        (
            "Q<sub>in</sub>, Q<sub>out</sub>",
            "inlet and outlet valve flows, m<sup>3</sup>/s",
        ),
    ],
};

const VALVES: Component = Component {
    title: "Check valves",
    equations: &[
        Equation(
            "Q = C<sub>d</sub> A(Δp) √(2 Δp / ρ), A = A<sub>leak</sub> + (A<sub>max</sub> − A<sub>leak</sub>) clamp((Δp − p<sub>crack</sub>) / p<sub>band</sub>, 0, 1); Δp(Q) is its inverse",
            Text("section 4.1.4, the hydraulic check valve"),
        ),
        Equation(
            "a sealed chamber's outlet opens at p &gt; p<sub>h</sub> + p<sub>crack,out</sub>, its inlet at p &lt; p<sub>s</sub> − p<sub>crack,in</sub>; an open valve shuts where dV/dt changes sign",
            Addition("valve events where the integrator stops; shut valves are tight"),
        ),
    ],
    symbols: &[
        ("Δp", "pressure drop across the valve, Pa"),
        (
            "C<sub>d</sub>, ρ",
            "discharge coefficient (1) and fluid density (kg/m<sup>3</sup>), <code>pump_valves.json</code>",
        ),
        (
            "A<sub>max</sub>, A<sub>leak</sub>",
            "open and leakage area, m<sup>2</sup>",
        ),
        (
            "p<sub>crack</sub>, p<sub>band</sub>",
            "cracking pressure and opening band, Pa",
        ),
    ],
};

const DISCHARGE_HEADER: Component = Component {
    title: "Discharge header and relief valve",
    equations: &[
        Equation(
            "Q<sub>pump</sub> = Σ<sub>i</sub> Q<sub>out,i</sub> = Q<sub>well</sub> + Q<sub>r</sub>, Q<sub>well</sub> ≥ 0, Q<sub>well</sub> = 0 unless p<sub>h</sub> = p<sub>d</sub>",
            Addition(
                "the dissertation's pump discharges straight into p<sub>d</sub>: here into a header of no volume, joined to the well by an ideal check valve and to the suction by a relief (bleed-off) valve that unloads the pump, e.g. during a gear shift",
            ),
        ),
        Equation(
            "Q<sub>r</sub> = C<sub>d,r</sub> u A<sub>r</sub> √(2 (p<sub>h</sub> − p<sub>s</sub>) / ρ), A<sub>r</sub> = π b<sub>r</sub><sup>2</sup> / 4",
            Addition("the check valves' orifice law, with the area the command opens"),
        ),
        Equation(
            "Q<sub>r</sub>(p<sub>d</sub>) ≤ Q<sub>pump</sub>: p<sub>h</sub> = p<sub>d</sub>, Q<sub>well</sub> = Q<sub>pump</sub> − Q<sub>r</sub>(p<sub>d</sub>); otherwise Q<sub>well</sub> = 0, p<sub>h</sub> = p<sub>s</sub> + ρ/2 (Q<sub>pump</sub> / (C<sub>d,r</sub> u A<sub>r</sub>))<sup>2</sup>",
            Addition(
                "the balance in closed form: an open chamber passes its displaced flow whatever p<sub>h</sub>, so Q<sub>pump</sub> is known before p<sub>h</sub>; u = 0 gives p<sub>h</sub> = p<sub>d</sub> exactly",
            ),
        ),
    ],
    symbols: &[
        (
            "p<sub>h</sub>, p<sub>d</sub>",
            "discharge_header_pressure and discharge_pressure (the well), Pa gauge",
        ),
        ("u", "relief_command, 0 (shut) .. 1 (fully open)"),
        (
            "Q<sub>pump</sub>, Q<sub>well</sub>, Q<sub>r</sub>",
            "pump_flow_rate, well_flow_rate, relief_flow_rate, m<sup>3</sup>/s",
        ),
        (
            "b<sub>r</sub>, C<sub>d,r</sub>",
            "relief valve bore (m) and discharge coefficient (1), <code>relief_valve.json</code>; ρ from <code>pump_valves.json</code>",
        ),
    ],
};

const DISCHARGE_VOLUME: Component = Component {
    title: "Discharge manifold",
    equations: &[
        Equation(
            "dp/dt = (K / V) (Σ<sub>i≤N</sub> Q<sub>i</sub> − Q<sub>well</sub>(p))",
            Addition(
                "the dissertation has no manifold: the units' common discharge, one compressible volume",
            ),
        ),
        Equation(
            "dV<sub>in</sub>/dt = Σ<sub>i≤N</sub> Q<sub>i</sub>, dV<sub>out</sub>/dt = Q<sub>well</sub>(p), V<sub>stored</sub> = V (p − p<sub>start</sub>) / K",
            Addition(
                "the bookkeeping: V<sub>in</sub> = V<sub>out</sub> + V<sub>stored</sub> is a linear invariant the integrator keeps",
            ),
        ),
        Equation(
            "start: p such that Q<sub>well</sub>(p) = Σ<sub>i≤N</sub> Q<sub>i</sub>, V<sub>in</sub> = V<sub>out</sub> = 0",
            Addition("the steady start, in closed form"),
        ),
    ],
    symbols: &[
        ("p", "discharge_pressure, Pa gauge"),
        (
            "Q<sub>i</sub>, N",
            "pump_flow[i], m<sup>3</sup>/s, of the pump_units ports in use",
        ),
        (
            "V, K",
            "volume (m<sup>3</sup>) and bulk modulus (Pa), <code>manifold.json</code>",
        ),
        (
            "V<sub>in</sub>, V<sub>out</sub>, V<sub>stored</sub>",
            "pumped_volume, well_volume, stored_volume, m<sup>3</sup>",
        ),
    ],
};

const WELL: Component = Component {
    title: "Well",
    equations: &[
        Equation(
            "|p − p<sub>well</sub>| ≥ Δp<sub>b</sub>: Q<sub>well</sub> = sign(p − p<sub>well</sub>) √(|p − p<sub>well</sub>| / k), i.e. p = p<sub>well</sub> + k Q |Q|",
            Addition(
                "closure pressure plus the friction of casing and perforations; backflow below p<sub>well</sub>",
            ),
        ),
        Equation(
            "|p − p<sub>well</sub>| &lt; Δp<sub>b</sub>: Q<sub>well</sub> = Q<sub>b</sub> x (5 − x<sup>2</sup>) / 4, x = (p − p<sub>well</sub>) / Δp<sub>b</sub>, Q<sub>b</sub> = √(Δp<sub>b</sub> / k)",
            Addition(
                "laminar at zero flow, meeting the square root with its slope (C1): dQ/dp stays finite",
            ),
        ),
        Equation(
            "friction_pressure = k Q<sub>well</sub> |Q<sub>well</sub>|; time constant (V / K) / (dQ<sub>well</sub>/dp) = (V / K) 2 k Q",
            Addition("what the outputs and the documentation derive from it"),
        ),
    ],
    symbols: &[
        ("p<sub>well</sub>", "well_pressure, Pa gauge"),
        (
            "k",
            "friction_coefficient, Pa/(m<sup>3</sup>/s)<sup>2</sup>",
        ),
        (
            "Δp<sub>b</sub>",
            "laminar blend pressure, Pa, <code>manifold.json</code>",
        ),
        ("Q<sub>well</sub>", "well_flow_rate, m<sup>3</sup>/s"),
    ],
};

const TRIVIAL: Component = Component {
    title: "Output",
    equations: &[Equation("y = u", Addition("a copy, for the benchmarks"))],
    symbols: &[("u, y", "input and output, 1")],
};

/// The turbocharged engines' shared air path and cylinders.
const TURBO_SIZING: Component = Component {
    title: "Turbocharger sizing at the start (turbo_sizing 1)",
    equations: &[
        Equation(
            "ṁ<sub>air</sub> = Ẇ R<sub>A-F</sub> / (η<sub>Th</sub> E<sub>LHV</sub>) at rated_power, rated_speed and the design air-fuel ratio",
            Eq(&[56]),
        ),
        Equation(
            "P<sub>m</sub> = 120 ṁ<sub>air</sub> R T<sub>m</sub> / (η<sub>V</sub> N V<sub>d</sub>); PR = (P<sub>m</sub> + P<sub>loss2</sub>) / (P<sub>atm</sub> − P<sub>loss1</sub>)",
            Eq(&[57, 58]),
        ),
        Equation(
            "design point on the map along PR: the most efficient c<sub>0</sub> with P<sub>idx</sub> ≤ 1 − margin (DieselEngine) or P<sub>idx</sub> = 0.75 (GasEngine); D<sub>C</sub> = √(ṁ<sub>air</sub> √(R T<sub>amb</sub>) / (N<sub>TC</sub> φ<sub>C,req</sub> (P<sub>atm</sub> − P<sub>loss1</sub>)))",
            Eq(&[53, 59]),
        ),
        Equation(
            "τ<sub>C</sub> from eq. 60; D<sub>T</sub> where τ<sub>T</sub>(D<sub>T</sub>) = τ<sub>C</sub>, with φ<sub>T</sub>, η<sub>T</sub> from the map at p<sub>u</sub> / p<sub>d</sub> and c<sub>0,T</sub> = ω<sub>TC</sub> D<sub>T</sub> / √(γ R T<sub>u</sub>)",
            Eq(&[60, 61, 62, 63, 64, 65]),
        ),
        Equation(
            "the rest scales with the rating (rotor inertia with D<sub>C</sub><sup>5</sup>, volumes and friction with V<sub>d</sub>, the torque and fueling curves through the rating; the rules in <code>spool_physics::engine::series</code>); then the engine is run steady at its rating and must deliver it within 3 %, at the design air-fuel ratio within 5 %, with both wheels inside their maps",
            Addition(
                "an engine of any size from two numbers (section 5.2 sizes the wheels only); the check makes a sizing that does not hold together an error at the start",
            ),
        ),
    ],
    symbols: &[
        (
            "Ẇ, N, V<sub>d</sub>",
            "rated power (W), rated speed (rpm), displacement (m<sup>3</sup>)",
        ),
        (
            "R<sub>A-F</sub>, η<sub>Th</sub>, η<sub>V</sub>",
            "air-fuel ratio, thermal and volumetric efficiency at the rating (the engine's own maps)",
        ),
        (
            "φ<sub>C,req</sub>",
            "the compressor map's flow coefficient at the design point",
        ),
    ],
};

const TURBO_ENGINE: [&Component; 7] = [
    &COMPRESSOR,
    &TURBINE,
    &ROTOR,
    &ADIABATIC_PLENUM,
    &ISOTHERMAL_PLENUM,
    &COMBUSTION,
    &FRICTION,
];

/// The components of the model `identifier`, in the page's order; `None`
/// for a model nobody has written equations for (a bug the tests catch).
pub fn components(identifier: &str) -> Option<Vec<&'static Component>> {
    // controls first, then the shared air path and cylinders, then how this
    // engine's volumes connect them
    let engine = |controls: &[&'static Component], volumes: &'static Component| {
        let mut v = vec![&CRANKSHAFT, &STALL_GOVERNED];
        v.extend_from_slice(controls);
        v.extend_from_slice(&TURBO_ENGINE);
        v.push(volumes);
        v.push(&TURBO_SIZING);
        v
    };
    Some(match identifier {
        "DieselEngine" => engine(&[&PID, &DIESEL_GOVERNOR], &DIESEL_VOLUMES),
        "GasEngine" => engine(
            &[&PID, &THROTTLE_GOVERNOR, &THROTTLE, &FUEL_VALVE, &WASTEGATE],
            &GAS_VOLUMES,
        ),
        "SimplifiedDiesel" => vec![&CRANKSHAFT, &TRANSFER_FUNCTION_GOVERNOR],
        "FracDriveline" => vec![
            &CONVERTER,
            &TRANSMISSION,
            &SHAFTS,
            &PUMP,
            &CHAMBERS,
            &VALVES,
            &DISCHARGE_HEADER,
        ],
        "FracManifold" => vec![&DISCHARGE_VOLUME, &WELL],
        "Trivial" => vec![&TRIVIAL],
        _ => return None,
    })
}

fn source(s: &Source) -> String {
    match s {
        Eq([n]) => format!("eq. {n}"),
        Eq(ns) => format!(
            "eqs. {}",
            ns.iter().map(u16::to_string).collect::<Vec<_>>().join(", ")
        ),
        Text(t) => (*t).to_string(),
        Addition(why) => format!("addition: {why}"),
    }
}

/// The "Equations" section of the model `identifier`.
pub fn equations_html(identifier: &str) -> Result<String, String> {
    let parts = components(identifier)
        .ok_or_else(|| format!("model {identifier}: no equations are written for it"))?;
    let mut s = String::from(
        "<h2 id=\"equations\">Equations</h2>\n<p>What the FMU integrates, by component. \
         \"eq. N\" is the dissertation's equation number; \"addition\" marks what the model does beyond the dissertation. \
         SI units throughout.</p>\n",
    );
    for c in parts {
        s.push_str(&format!("<h3>{}</h3>\n<table class=\"eq\">\n", c.title));
        for Equation(f, src) in c.equations {
            s.push_str(&format!("<tr><td>{f}</td><td>{}</td></tr>\n", source(src)));
        }
        s.push_str("</table>\n<ul class=\"sym\">\n");
        for (sym, what) in c.symbols {
            s.push_str(&format!("<li>{sym}: {what}</li>\n"));
        }
        s.push_str("</ul>\n");
    }
    Ok(s)
}
