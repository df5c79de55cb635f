//! The plant's physical limits: a pressure-dependent bulk modulus with
//! entrained air (the cavitation floor), a pressure-relief valve on each
//! chamber, and end stops at the actuators' stroke limits. None of them is
//! in the paper, whose plant (8) has a constant βe, unbounded pressures and
//! an unbounded stroke; [`PlantModel::Ideal`] keeps that plant.
//!
//! Pressures are gauge (the paper's P_r = 0 is the tank at atmospheric
//! pressure); the fluid model works on the absolute pressure p + p_atm.
//!
//! # Bulk modulus with entrained air
//! The fluid is liquid (bulk modulus βl, the scenario's `bulk_modulus_pa`)
//! with a volume fraction α of free air per volume of liquid at
//! atmospheric pressure. The bubbles hold air at the partial pressure
//! p_g = p + p_atm − p_v and vapour at p_v, and the air is compressed
//! polytropically (index n), so its volume per volume of liquid is
//! x(p) = α (p_g0 / p_g)^(1/n), p_g0 = p_atm − p_v. The mixture's modulus
//! β = −V dp/dV is
//!
//! ```text
//! β(p) = βl (1 + x) / (1 + x βl / (n p_g))        p_g ≥ ε p_g0 (held below)   (P1)
//! ```
//!
//! the model of Simscape's hydraulic chambers and MapleSim's hydraulic
//! library, after Merritt (*Hydraulic Control Systems*, 1967, §2.3) and
//! Gholizadeh, Burton & Schoenau (*Fluid bulk modulus: a literature
//! survey*, Int. J. Fluid Power 12(3), 2011), with the vapour partial
//! pressure of the bubbles taken out of the air's (p_v = 0 gives the
//! Simscape formula). As p → p_v − p_atm, β → n p_g → 0: a draining
//! chamber approaches the vapour pressure and, in continuous time, cannot
//! pass it (the gauge floor is [`Fluid::floor_pa`]). Below
//! p_g = [`FLOOR_EPSILON`] p_g0 (about 100 Pa above the floor) β is held at
//! its value there, so that a chamber an integrator step takes past the
//! floor moves with the flows and refills, instead of freezing. At the
//! supply pressure β is within 1 % of βl at α = 0.1 %; at 1 MPa gauge it is
//! 0.92 βl at α = 0.1 % and 0.71 βl at α = 0.5 % (βl = 0.7 GPa, n = 1.4).
//!
//! The chamber pressure then follows (8) with β(p) in place of βe:
//!
//! ```text
//! Ṗ1 = β(P1)/V1 ( Q1 − A1 Ja q̇ − Ct (P1 − P2) − Qr(P1)) + β(P1)/βl · τ2/(A1 + A2)   (P2)
//! Ṗ2 = β(P2)/V2 (−Q2 + A2 Ja q̇ + Ct (P1 − P2) − Qr(P2)) − β(P2)/βl · τ2/(A1 + A2)
//! ```
//!
//! (the disturbance τ2 of (14) enters as the flow that gives it at βl, so
//! it too vanishes at the floor).
//!
//! # Relief valves
//! Each chamber has a direct-acting relief valve to tank with the linear
//! pressure–flow characteristic of a spring-loaded poppet above its
//! setting p_cr (Merritt §5; Hopsan's `HydraulicPressureReliefValve` at
//! steady state):
//!
//! ```text
//! Qr(p) = Gr (p − p_cr)   for p > p_cr,   0 otherwise                              (P3)
//! ```
//!
//! The gain Gr defaults to the servo valve's rated flow k_t u_max √(P_s − P_r)
//! at a pressure override of 10 % of the setting.
//!
//! # End stops
//! A stop is a stiff, damped contact (Kelvin–Voigt, the penalty model of
//! Simscape's Translational/Rotational Hard Stop; Gilardi & Sharf, *Mech.
//! Mach. Theory* 37, 2002) on the actuator coordinate x_a (piston
//! displacement (6), m; the joint angle for a rotary actuator, rad) at the
//! stroke limits [x_lo, x_hi]. With penetration δ = x_lo − x_a > 0 below
//! the lower stop or δ = x_a − x_hi > 0 above the upper one, the contact
//! pushes back along x_a with
//!
//! ```text
//! F = max(0, k δ + c δ̇)   (never pulls: the pistons separate freely)            (P4)
//! ```
//!
//! (N, or N·m for a rotary actuator), which adds Ja F (sign towards the
//! stroke) to the joint torque of (1). The stiffness bounds the
//! penetration: a static push F_max leaves δ = F_max / k, and an impact at
//! speed v on an undamped stop δ = v √(m_a / k) (m_a the arm's inertia seen
//! at the actuator).
//!
//! The scenario rejects a contact whose faster root of m s² + c s + k (m
//! the inertia at the actuator with the other joints free, 1/(J_a² (M⁻¹)_ii)
//! at q(0)) times the plant's RK4 step exceeds 1.5, a relief loop β_l G_r/V
//! as fast, and stops beyond a cylinder's toggle points (J_a = 0), where a
//! stop is never reached or cannot hold the joint. With damping, the
//! contact's onset is a jump of c·v in the force.
//!
//! # Detection
//! [`Physics::limits`] classifies a state whichever model integrates it, so
//! a run of the ideal plant that goes unphysical is flagged too. The runner
//! applies it at every control sample (not at the integrator's sub-steps:
//! a limit touched only between two samples is not counted): a chamber
//! at the cavitation floor (absolute pressure within [`Fluid::cavitation_band_pa`]
//! of p_v, or below it), a chamber above its relief setting, an actuator
//! past a stop, a joint outside the scenario's joint range.

use hydro_core::na::SVector;
use hydro_core::Hydraulics;

/// A chamber whose air partial pressure p_g = p + p_atm − p_v is below
/// this fraction of its atmospheric value p_g0 = p_atm − p_v counts as at
/// the cavitation floor (about 10 kPa above the vapour pressure): there the
/// free air occupies 10^(1/n) (5 to 10) times its atmospheric volume.
pub const CAVITATION_BAND: f64 = 0.1;

/// Below p_g = this fraction of p_g0 = p_atm − p_v the bulk modulus (P1)
/// is held constant (see the module docs).
pub const FLOOR_EPSILON: f64 = 1e-3;

/// Which plant the simulator integrates: the scenario's `[physics] model`,
/// `"physical"` (the default) or `"ideal"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantModel {
    /// (P1)–(P4): the entrained-air bulk modulus, relief valves and end
    /// stops (the default; listed first, as the error of an unknown model
    /// names the variants in this order).
    #[default]
    Physical,
    /// (8) with a constant βe and no limits: the paper's plant, exactly
    /// (the limits are still detected).
    Ideal,
}

impl PlantModel {
    /// `"physical"` or `"ideal"` (the scenario's `[physics] model`).
    pub fn name(self) -> &'static str {
        match self {
            PlantModel::Physical => "physical",
            PlantModel::Ideal => "ideal",
        }
    }
}

/// The fluid: liquid bulk modulus from the hydraulics, free air, vapour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fluid {
    /// p_atm: absolute pressure of gauge zero (Pa).
    pub atmospheric_pa: f64,
    /// p_v: absolute vapour pressure (Pa), below p_atm.
    pub vapour_pa: f64,
    /// α: free-air volume per volume of liquid at atmospheric pressure (> 0).
    pub entrained_air: f64,
    /// n: polytropic index of the air (1 isothermal, 1.4 adiabatic).
    pub polytropic_index: f64,
}

impl Fluid {
    /// The gauge pressure of the cavitation floor, p_v − p_atm (Pa).
    pub fn floor_pa(&self) -> f64 {
        self.vapour_pa - self.atmospheric_pa
    }

    /// The band above the floor that counts as cavitating,
    /// [`CAVITATION_BAND`] (p_atm − p_v) (Pa).
    pub fn cavitation_band_pa(&self) -> f64 {
        CAVITATION_BAND * (self.atmospheric_pa - self.vapour_pa)
    }

    /// The mixture bulk modulus β(p) of (P1) at gauge pressure `p` for the
    /// liquid modulus `beta_l` (Pa), held at its value at p_g =
    /// [`FLOOR_EPSILON`] p_g0 below that (NaN for a NaN pressure).
    ///
    /// ```
    /// use hydro_sim::physics::Fluid;
    /// let f = Fluid { atmospheric_pa: 101_325.0, vapour_pa: 1e3, entrained_air: 0.005, polytropic_index: 1.4 };
    /// // At high pressure the air is squeezed out: β → βl.
    /// assert!((f.bulk_modulus(7e8, 1e9) / 7e8 - 1.0).abs() < 2e-3);
    /// // Near the floor the mixture has almost no stiffness (≈ n p_g), and
    /// // below it β keeps that value: a chamber past the floor still refills.
    /// let at = f.bulk_modulus(7e8, f.floor_pa());
    /// assert!(at > 0.0 && at < 1e3);
    /// assert_eq!(f.bulk_modulus(7e8, f.floor_pa() - 1e4), at);
    /// ```
    pub fn bulk_modulus(&self, beta_l: f64, p: f64) -> f64 {
        let pg = self.air_pressure(p);
        if pg.is_nan() {
            return f64::NAN; // the runner reports the non-finite state
        }
        self.mixture_modulus(beta_l, pg, self.air_fraction(pg))
    }

    /// The air's partial pressure p_g = p + p_atm − p_v at gauge pressure
    /// `p`, held at [`FLOOR_EPSILON`] p_g0 below that (NaN for a NaN
    /// pressure): the p_g at which (P1) is evaluated.
    #[inline]
    pub fn air_pressure(&self, p: f64) -> f64 {
        let pg0 = self.atmospheric_pa - self.vapour_pa;
        let pg = p - self.floor_pa(); // p_g = p + p_atm − p_v
        if pg.is_nan() {
            return f64::NAN;
        }
        pg.max(FLOOR_EPSILON * pg0)
    }

    /// The free air per volume of liquid x = α (p_g0 / p_g)^(1/n) at the
    /// air partial pressure `pg` (one `powf`).
    #[inline]
    pub fn air_fraction(&self, pg: f64) -> f64 {
        let pg0 = self.atmospheric_pa - self.vapour_pa;
        self.entrained_air * (pg0 / pg).powf(1.0 / self.polytropic_index)
    }

    /// (P1) from the air partial pressure `pg` and the free air `x` at it:
    /// β = βl (1 + x) / (1 + x βl / (n p_g)).
    #[inline]
    pub fn mixture_modulus(&self, beta_l: f64, pg: f64, x: f64) -> f64 {
        beta_l * (1.0 + x) / (1.0 + x * beta_l / (self.polytropic_index * pg)) // (P1)
    }

    /// [`mixture_modulus`](Self::mixture_modulus) with one division instead
    /// of two: β = βl (1 + x) n p_g / (n p_g + x βl), the same value but for
    /// rounding (within 4 ε relative, tested).
    #[inline]
    pub fn mixture_modulus_one_division(&self, beta_l: f64, pg: f64, x: f64) -> f64 {
        let npg = self.polytropic_index * pg;
        beta_l * (1.0 + x) * npg / (npg + x * beta_l) // (P1)
    }
}

/// |p_g / p_ga − 1| up to which [`AirSeries::fraction_near`] applies.
pub const AIR_SERIES_RADIUS: f64 = 1.0 / 128.0;

/// The free air x(p_g) of (P1) near an anchor (p_ga, x_a) where it is
/// known, without a power: x(p_g) = x_a (p_ga / p_g)^(1/n) = x_a (1 + ε)^(−1/n)
/// with ε = p_g / p_ga − 1, by the binomial series Σ_k C(−1/n, k) ε^k to
/// degree 7 for |ε| ≤ [`AIR_SERIES_RADIUS`] = 2⁻⁷.
///
/// Every |C(−1/n, k)| ≤ 1 for n ≥ 1, so the truncation is at most
/// |ε|⁸ / (1 − |ε|) ≤ 2⁻⁵⁶ · 1.008 relative; with the rounding of ε and of
/// the Horner sum the result is within 4 ε_mach (ε_mach = 2⁻⁵²) of
/// x_a (p_ga / p_g)^(1/n) evaluated exactly (tested against `powf`). The RK4
/// step of [`crate::hydraulic_arm::HydraulicArm`] anchors its stages 2–4 at
/// stage 1, and the sub-steps of one sample all at the first sub-step's
/// stage 1 ([`crate::plant::Plant::rk4_steps`]); a pressure that moved by
/// more than the radius takes `powf`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirSeries {
    /// C(−1/n, k) for k = 1..=7.
    coefficients: [f64; 7],
}

impl AirSeries {
    /// The series for the polytropic index `n` (≥ 1).
    pub fn new(polytropic_index: f64) -> Self {
        // 1/(k + 1), rounded: a coefficient's relative error of a few ε_mach
        // moves the sum by less than |ε| ε_mach relative.
        const INV: [f64; 7] = [1.0, 0.5, 1.0 / 3.0, 0.25, 0.2, 1.0 / 6.0, 1.0 / 7.0];
        let a = -1.0 / polytropic_index;
        let mut coefficients = [0.0; 7];
        let mut c = 1.0;
        for (k, slot) in coefficients.iter_mut().enumerate() {
            // C(a, k + 1) = C(a, k) (a − k) / (k + 1)
            c *= (a - k as f64) * INV[k];
            *slot = c;
        }
        Self { coefficients }
    }

    /// x at `pg` from x_a = `x_anchor` at p_ga with 1/p_ga = `inv_pg_anchor`,
    /// or `None` if |p_g/p_ga − 1| > [`AIR_SERIES_RADIUS`] (or NaN).
    #[inline]
    pub fn fraction_near(
        &self,
        x_anchor: f64,
        pg_anchor: f64,
        inv_pg_anchor: f64,
        pg: f64,
    ) -> Option<f64> {
        let e = (pg - pg_anchor) * inv_pg_anchor;
        if e.is_nan() || e.abs() > AIR_SERIES_RADIUS {
            return None;
        }
        let c = &self.coefficients;
        let s = c[6];
        let s = s * e + c[5];
        let s = s * e + c[4];
        let s = s * e + c[3];
        let s = s * e + c[2];
        let s = s * e + c[1];
        let s = s * e + c[0];
        Some(x_anchor + x_anchor * (s * e))
    }
}

/// A chamber's pressure-relief valve (P3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Relief {
    /// p_cr: cracking pressure, gauge (Pa).
    pub setting_pa: f64,
    /// Gr: flow per pascal above the setting (m³/(s·Pa)).
    pub gain: f64,
}

impl Relief {
    /// The relief flow Qr(p) of (P3) to tank at gauge pressure `p` (m³/s).
    ///
    /// ```
    /// use hydro_sim::physics::Relief;
    /// let r = Relief { setting_pa: 12e6, gain: 1e-10 };
    /// assert_eq!(r.flow(11e6), 0.0);
    /// assert!((r.flow(13e6) - 1e-4).abs() < 1e-18);
    /// ```
    pub fn flow(&self, p: f64) -> f64 {
        if p > self.setting_pa {
            self.gain * (p - self.setting_pa) // (P3)
        } else {
            0.0
        }
    }
}

/// The end stops of one actuator (P4), in its coordinate x_a (m, or rad
/// for a rotary actuator).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndStop {
    /// x_lo: the lower stop.
    pub lower: f64,
    /// x_hi: the upper stop.
    pub upper: f64,
    /// k: contact stiffness (N/m, or N·m/rad).
    pub stiffness: f64,
    /// c: contact damping (N·s/m, or N·m·s/rad).
    pub damping: f64,
}

impl EndStop {
    /// The penetration δ past the nearer stop at `x` (0 between the stops).
    pub fn penetration(&self, x: f64) -> f64 {
        (self.lower - x).max(x - self.upper).max(0.0)
    }

    /// The contact force (P4) along +x_a at position `x` and rate `dx`:
    /// positive at the lower stop, negative at the upper one, 0 between.
    ///
    /// ```
    /// use hydro_sim::physics::EndStop;
    /// let s = EndStop { lower: 0.0, upper: 0.2, stiffness: 1e8, damping: 1e5 };
    /// assert_eq!(s.force(0.1, 1.0), 0.0);
    /// // 1 mm past the upper stop, still moving in at 0.01 m/s: k δ + c δ̇.
    /// assert!((s.force(0.201, 0.01) + (1e8 * 1e-3 + 1e5 * 0.01)).abs() < 1e-6);
    /// // Moving out fast enough, the damper would pull: no force.
    /// assert_eq!(s.force(0.201, -2.0), 0.0);
    /// ```
    pub fn force(&self, x: f64, dx: f64) -> f64 {
        if x < self.lower {
            (self.stiffness * (self.lower - x) - self.damping * dx).max(0.0) // (P4), δ̇ = −ẋ
        } else if x > self.upper {
            -(self.stiffness * (x - self.upper) + self.damping * dx).max(0.0) // (P4), δ̇ = ẋ
        } else {
            0.0
        }
    }
}

/// The limits of one joint's actuator and chambers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// The relief valve of both chambers.
    pub relief: Relief,
    /// The end stops.
    pub stop: EndStop,
    /// The joint range of the scenario (`[arm]` `q_min_rad`, `q_max_rad`), for
    /// detection only.
    pub q_range: (f64, f64),
}

/// The plant's physics (the module docs): which model, the fluid, and
/// each joint's limits (used for detection under either model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics<const N: usize> {
    /// The model integrated.
    pub model: PlantModel,
    /// The fluid.
    pub fluid: Fluid,
    /// One entry per joint.
    pub joints: [JointLimits; N],
}

/// Which limits a state is at, per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitState<const N: usize> {
    /// Either chamber at the cavitation floor (within [`Fluid::cavitation_band_pa`]).
    pub cavitating: [bool; N],
    /// Either chamber above its relief setting.
    pub relieving: [bool; N],
    /// The actuator past a stop.
    pub on_stop: [bool; N],
    /// The joint outside its range.
    pub outside_range: [bool; N],
    /// The penetration past the nearer stop (m, or rad rotary; 0 inside).
    pub penetration: [f64; N],
}

impl<const N: usize> LimitState<N> {
    /// No limit reached.
    pub fn none() -> Self {
        Self {
            cavitating: [false; N],
            relieving: [false; N],
            on_stop: [false; N],
            outside_range: [false; N],
            penetration: [0.0; N],
        }
    }
}

impl<const N: usize> Physics<N> {
    /// The limits the state (q, P1, P2) is at; `hydraulics` gives the
    /// actuator displacements.
    pub fn limits(
        &self,
        hydraulics: &Hydraulics<f64, N>,
        q: &SVector<f64, N>,
        p1: &SVector<f64, N>,
        p2: &SVector<f64, N>,
    ) -> LimitState<N> {
        let band = self.fluid.floor_pa() + self.fluid.cavitation_band_pa();
        let mut s = LimitState {
            cavitating: [false; N],
            relieving: [false; N],
            on_stop: [false; N],
            outside_range: [false; N],
            penetration: [0.0; N],
        };
        for (i, (l, j)) in self.joints.iter().zip(&hydraulics.joints).enumerate() {
            s.cavitating[i] = p1[i].min(p2[i]) < band;
            s.relieving[i] = p1[i].max(p2[i]) > l.relief.setting_pa;
            let delta = l.stop.penetration(j.actuator.displacement(q[i]));
            s.penetration[i] = delta;
            s.on_stop[i] = delta > 0.0;
            s.outside_range[i] = !(q[i] >= l.q_range.0 && q[i] <= l.q_range.1);
        }
        s
    }
}

/// The default relief gain Gr: the servo valve's rated flow
/// k_t u_max √(P_s − P_r) at an override of `override_fraction` of `setting_pa`.
pub fn default_relief_gain(
    valve_gain: f64,
    limit_v: f64,
    supply_drop_pa: f64,
    setting_pa: f64,
    override_fraction: f64,
) -> f64 {
    valve_gain * limit_v * supply_drop_pa.sqrt() / (override_fraction * setting_pa)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fluid(vapour_pa: f64) -> Fluid {
        Fluid {
            atmospheric_pa: 101_325.0,
            vapour_pa,
            entrained_air: 0.005,
            polytropic_index: 1.4,
        }
    }

    /// (P1) with p_v = 0 is Simscape's published mixture modulus, written
    /// in its own form: E = El (1 + α (pa/(pa+p))^(1/n)) /
    /// (1 + α pa^(1/n) El / (n (pa+p)^((n+1)/n))).
    #[test]
    fn bulk_modulus_is_the_simscape_mixture_formula() {
        let f = fluid(0.0);
        let (pa, n, a, el) = (101_325.0_f64, 1.4_f64, 0.005_f64, 7e8_f64);
        for p in [-9e4, -5e4, 0.0, 1e5, 5e5, 1e6, 3e6, 1e7, 3e7] {
            let abs = pa + p;
            let simscape = el * (1.0 + a * (pa / abs).powf(1.0 / n))
                / (1.0 + a * pa.powf(1.0 / n) / (n * abs.powf((n + 1.0) / n)) * el);
            let ours = f.bulk_modulus(el, p);
            assert!(
                (ours / simscape - 1.0).abs() < 1e-12,
                "p = {p}: {ours} vs {simscape}"
            );
        }
    }

    /// β = −V dp/dV of the mixture: the liquid (modulus βl, volume taken as
    /// constant in the ratio, as (P1) does) plus the polytropic air at the
    /// partial pressure p_g; checked by a central difference of the volume.
    #[test]
    fn bulk_modulus_is_minus_v_dp_dv_of_the_mixture() {
        let f = fluid(2e3);
        let el = 7e8;
        let pg0 = f.atmospheric_pa - f.vapour_pa;
        // Volume per unit liquid volume: liquid compressed linearly, air polytropic.
        let volume = |p: f64| {
            let pg = p - f.floor_pa();
            1.0 - p / el + f.entrained_air * (pg0 / pg).powf(1.0 / f.polytropic_index)
        };
        for p in [-9e4, -5e4, 0.0, 2e5, 1e6, 5e6, 1e7] {
            let h = 1e-4 * (p - f.floor_pa());
            let dv = (volume(p + h) - volume(p - h)) / (2.0 * h);
            // −V dp/dV with V = 1 + x (the liquid's own compression is
            // second order in p/βl and not part of (P1)).
            let pg = p - f.floor_pa();
            let x = f.entrained_air * (pg0 / pg).powf(1.0 / f.polytropic_index);
            let beta = -(1.0 + x) / dv;
            let ours = f.bulk_modulus(el, p);
            assert!(
                (ours / beta - 1.0).abs() < 1e-6,
                "p = {p}: {ours} vs {beta}"
            );
        }
        // Near the floor β = n p_g (1 + x)/x (1 + O(n p_g/(x βl))) → n p_g:
        // at p_g = 200 Pa, x = 0.005 (p_g0/200)^(1/1.4) ≈ 0.42; the O(·) term is 1.5e-5 at 1 kPa.
        for pg in [200.0, 1e3] {
            let x = f.entrained_air * (pg0 / pg).powf(1.0 / f.polytropic_index);
            let near = f.bulk_modulus(el, f.floor_pa() + pg);
            let asymptote = 1.4 * pg * (1.0 + x) / x;
            assert!(
                (near / asymptote - 1.0).abs() < 1e-4,
                "p_g = {pg}: {near} vs {asymptote}"
            );
        }
        // Below ε p_g0 above the floor β is held at its value there.
        let held = f.bulk_modulus(el, f.floor_pa() + FLOOR_EPSILON * pg0);
        for below in [0.0, -1.0, -1e4] {
            assert_eq!(f.bulk_modulus(el, f.floor_pa() + below), held);
        }
        let pg = FLOOR_EPSILON * pg0;
        let x = f.entrained_air * (1.0 / FLOOR_EPSILON).powf(1.0 / 1.4);
        assert!(
            (held / (1.4 * pg * (1.0 + x) / x) - 1.0).abs() < 1e-5,
            "{held}"
        );
        assert!(f.bulk_modulus(el, f64::NAN).is_nan());
        // Monotone in p: stiffer as the air is compressed.
        let mut last = 0.0;
        for k in 0..400 {
            let p = f.floor_pa() + 1.0 + f64::from(k) * 1e5;
            let b = f.bulk_modulus(el, p);
            assert!(b > last && b < el, "p = {p}: {b}");
            last = b;
        }
    }

    /// The series about an anchor against `powf` at the point, over
    /// polytropic indices 1 to 1.4, anchors from the held floor to 30 MPa
    /// and |ε| up to the radius: within 4 ε_mach (the anchor's own `powf`
    /// and the one at the point each round too); `None` beyond the radius
    /// and for NaN.
    #[test]
    fn air_series_matches_the_power_near_its_anchor() {
        let mut worst = 0.0_f64;
        for n in [1.0, 1.2, 1.4] {
            let f = Fluid {
                polytropic_index: n,
                ..fluid(1e3)
            };
            let series = AirSeries::new(n);
            let pg0 = f.atmospheric_pa - f.vapour_pa;
            for pg_a in [FLOOR_EPSILON * pg0, 1e3, 3.3e4, pg0, 1e6, 4.7e6, 1e7, 3e7] {
                let x_a = f.air_fraction(pg_a);
                // Up to the radius, less a rounding of ε's own.
                for k in -64..=64 {
                    let e = AIR_SERIES_RADIUS * f64::from(k) / 64.0 * (1.0 - 1e-12);
                    let pg = pg_a * (1.0 + e);
                    let got = series.fraction_near(x_a, pg_a, 1.0 / pg_a, pg).unwrap();
                    let want = f.air_fraction(pg);
                    worst = worst.max((got / want - 1.0).abs() / f64::EPSILON);
                }
                let far = pg_a * (1.0 + 1.01 * AIR_SERIES_RADIUS);
                assert_eq!(series.fraction_near(x_a, pg_a, 1.0 / pg_a, far), None);
                assert_eq!(series.fraction_near(x_a, pg_a, 1.0 / pg_a, f64::NAN), None);
            }
        }
        println!("air series: worst {worst} ε against powf");
        assert!(worst <= 4.0, "{worst} ε");
    }

    /// (P1) with one division against the formula as written: within 4 ε
    /// relative from the floor to 40 MPa.
    #[test]
    fn one_division_modulus_matches_the_formula() {
        let f = fluid(1e3);
        let mut worst = 0.0_f64;
        for k in 0..4000 {
            let p = f.floor_pa() + f64::from(k) * 1e4 - 10.0;
            let pg = f.air_pressure(p);
            let x = f.air_fraction(pg);
            let (a, b) = (
                f.mixture_modulus(7e8, pg, x),
                f.mixture_modulus_one_division(7e8, pg, x),
            );
            assert_eq!(a, f.bulk_modulus(7e8, p));
            worst = worst.max((b / a - 1.0).abs() / f64::EPSILON);
        }
        println!("one division: worst {worst} ε");
        assert!(worst <= 4.0, "{worst} ε");
    }

    #[test]
    fn relief_flow_is_linear_above_the_setting() {
        let r = Relief {
            setting_pa: 12e6,
            gain: default_relief_gain(5e-9, 10.0, 10e6, 12e6, 0.1),
        };
        // The rated flow k u √ΔP passes at 10 % override.
        let rated = 5e-9 * 10.0 * 10e6_f64.sqrt();
        assert!((r.flow(13.2e6) / rated - 1.0).abs() < 1e-12);
        for p in [-1e5, 0.0, 6e6, 12e6] {
            assert_eq!(r.flow(p), 0.0, "p = {p}");
        }
        for dp in [1.0, 1e3, 1e5, 1e6, 5e6] {
            assert!((r.flow(12e6 + dp) - r.gain * dp).abs() <= 1e-15 * r.gain * dp);
        }
    }

    #[test]
    fn contact_force_is_k_delta_plus_c_delta_dot_and_never_pulls() {
        let s = EndStop {
            lower: -0.5,
            upper: 1.2,
            stiffness: 1e6,
            damping: 1e3,
        };
        for delta in [1e-6, 1e-4, 1e-2] {
            // At rest: k δ, pushing back into the stroke.
            assert!((s.force(-0.5 - delta, 0.0) - 1e6 * delta).abs() < 1e-9);
            assert!((s.force(1.2 + delta, 0.0) + 1e6 * delta).abs() < 1e-9);
            assert!((s.penetration(1.2 + delta) - delta).abs() < 1e-15);
            // Moving in at 0.1: + c δ̇.
            assert!((s.force(-0.5 - delta, -0.1) - (1e6 * delta + 100.0)).abs() < 1e-9);
            assert!((s.force(1.2 + delta, 0.1) + (1e6 * delta + 100.0)).abs() < 1e-9);
        }
        // Between the stops, and separating fast: nothing.
        assert_eq!(s.force(0.3, 50.0), 0.0);
        assert_eq!(s.force(1.2 + 1e-4, -10.0), 0.0);
        assert_eq!(s.penetration(0.0), 0.0);
    }

    /// A mass `m` starting 1 mm before the stop `s` at speed `v0`,
    /// integrated by RK4 over `steps` steps of `h`: the final (x, v, W),
    /// W = ∫ F v dt the contact's work, and the deepest penetration.
    fn hit(s: &EndStop, m: f64, v0: f64, h: f64, steps: usize) -> ([f64; 3], f64) {
        let f = |y: [f64; 3]| {
            let force = s.force(y[0], y[1]);
            [y[1], force / m, force * y[1]]
        };
        let add =
            |a: [f64; 3], b: [f64; 3], t: f64| [a[0] + t * b[0], a[1] + t * b[1], a[2] + t * b[2]];
        let mut y = [-1e-3, v0, 0.0];
        let mut deepest = 0.0f64;
        for _ in 0..steps {
            let k1 = f(y);
            let k2 = f(add(y, k1, h / 2.0));
            let k3 = f(add(y, k2, h / 2.0));
            let k4 = f(add(y, k3, h));
            for i in 0..3 {
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            deepest = deepest.max(s.penetration(y[0]));
        }
        (y, deepest)
    }

    /// A mass hits a stop at speed v0 (RK4, 1 µs steps): the work the
    /// contact does equals the change of kinetic energy and, undamped, the
    /// rebound keeps the energy, both to 1e-7 of it (the force's kinks at
    /// contact and at separation cost RK4 its order for one step each;
    /// measured 1.3e-8 and 2.8e-8); the deepest penetration is v0 √(m/k);
    /// damped, the contact only takes energy.
    #[test]
    fn a_stop_hit_conserves_or_dissipates_energy() {
        let (m, k, v0) = (2.0, 1e6, 0.5);
        for c in [0.0, 200.0, 2000.0] {
            let s = EndStop {
                lower: -1.0,
                upper: 0.0,
                stiffness: k,
                damping: c,
            };
            let (y, deepest) = hit(&s, m, v0, 1e-6, 20_000);
            assert!(y[0] < 0.0 && y[1] < 0.0, "c = {c}: did not rebound: {y:?}");
            let (ke0, ke1) = (0.5 * m * v0 * v0, 0.5 * m * y[1] * y[1]);
            assert!(
                (ke1 - ke0 - y[2]).abs() < 1e-7 * ke0,
                "c = {c}: ΔKE {} vs work {}",
                ke1 - ke0,
                y[2]
            );
            if c == 0.0 {
                assert!((ke1 / ke0 - 1.0).abs() < 1e-7, "elastic: {ke1} vs {ke0}");
                let theory = v0 * (m / k).sqrt();
                assert!(
                    (deepest / theory - 1.0).abs() < 1e-3,
                    "{deepest} vs {theory}"
                );
            } else {
                assert!(y[2] < 0.0 && ke1 < ke0, "c = {c}: gained energy");
                assert!(deepest < v0 * (m / k).sqrt());
            }
        }
    }

    /// The same hit at the simulator's 0.1 ms step with the paper's joint 2
    /// (1.2 kg·m² on the shipped 1e7 N·m/rad stop at 2.5 rad/s, the rotary
    /// actuator's full speed: the contact lasts 11 steps). Measured: undamped,
    /// RK4 returns 1.0018 of the kinetic energy (gated at 1 %); the contact's
    /// work equals the change of kinetic energy to 4e-5 undamped and 4.0e-3
    /// damped (the damped force's clip at separation is a kink inside a
    /// step; gated at 2e-2).
    #[test]
    fn a_stop_hit_at_the_simulator_step() {
        let (m, k, v0, h) = (1.2, 1e7, 2.5, 1e-4);
        for c in [0.0, 3e3] {
            let s = EndStop {
                lower: -1.0,
                upper: 0.0,
                stiffness: k,
                damping: c,
            };
            let (y, _) = hit(&s, m, v0, h, 100);
            let (ke0, ke1) = (0.5 * m * v0 * v0, 0.5 * m * y[1] * y[1]);
            let balance = (ke1 - ke0 - y[2]).abs() / ke0;
            println!(
                "c = {c}: KE out/in {:.6}, |ΔKE − work|/KE {balance:.2e}",
                ke1 / ke0
            );
            assert!(y[1] < 0.0 && balance < 2e-2, "c = {c}: {balance:e}");
            if c == 0.0 {
                assert!((ke1 / ke0 - 1.0).abs() < 1e-2, "elastic: {}", ke1 / ke0);
            } else {
                assert!(ke1 < ke0);
            }
        }
    }
}
