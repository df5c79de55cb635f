//! Actuators and servo-valve hydraulics: kinematics (6)–(7), chamber volumes
//! and pressure dynamics (8), valve flow (9)–(10), joint torque (11) and the
//! coefficients φ1, φ2, φ3 of the force dynamics (13).
//!
//! The controller evaluates φ1–φ3 with nominal parameters; hydro-sim
//! integrates the same pressure dynamics as the plant.
//!
//! | symbol | field | meaning | unit |
//! |---|---|---|---|
//! | d_i1, d_i2, d_i0 | `Cylinder::{d1_m, d2_m, d0_m}` | mounting distances, length offset | m |
//! | θ_i0 | `Cylinder::theta0_rad` | angle offset of the cylinder triangle | rad |
//! | x_ai, J_ai | | actuator displacement, ∂x_ai/∂q_i | m (rad), m (1) |
//! | A_i1, A_i2 | `area_1`, `area_2` | piston areas (rotary: displacement D_i) | m² (m³/rad) |
//! | V_0i1, V_0i2 | `dead_volume_1_m3`, `dead_volume_2_m3` | chamber volumes at x_a = 0 | m³ |
//! | C_ti | `leakage` | internal leakage coefficient | m⁵/(N·s) |
//! | k_it = k_iu k_iq | `valve_gain` | valve flow gain | m³/(s·V·√Pa) |
//! | βe, P_s, P_r | `Supply` | bulk modulus, supply and return pressure | Pa |

// The hydraulics index their `joints` array and per-joint vectors by joint
// 0..N: in range by construction.
#![allow(clippy::indexing_slicing)]

use crate::error::{check, ConfigError};
use crate::real::{c, max, sin_cos, sqrt, Real};
use nalgebra::SVector;

/// Geometry of a single-rod cylinder acting on a revolute joint (6)–(7).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Cylinder<T: Real> {
    /// d_i1: distance from the joint axis to one mounting point (m).
    pub d1_m: T,
    /// d_i2: distance from the joint axis to the other mounting point (m).
    pub d2_m: T,
    /// d_i0: cylinder length at x_a = 0 (m).
    pub d0_m: T,
    /// θ_i0: fixed angle between the mounting triangle and q_i (rad); 0 reproduces the paper.
    pub theta0_rad: T,
}

impl<T: Real> Cylinder<T> {
    /// Length of the mounting triangle's third side, ℓ(q) = sqrt(d1² + d2² − 2 d1 d2 cos(q + θ0)).
    #[inline]
    fn length(&self, q: T) -> T {
        let two: T = c(2.0);
        let cos = sin_cos(q + self.theta0_rad).1;
        sqrt(self.d1_m * self.d1_m + self.d2_m * self.d2_m - two * self.d1_m * self.d2_m * cos)
    }

    /// Piston displacement x_a = ℓ(q) − d0 (6).
    pub fn displacement(&self, q: T) -> T {
        self.length(q) - self.d0_m // (6)
    }

    /// J_a = ∂x_a/∂q = d1 d2 sin(q + θ0) / ℓ(q) (7).
    ///
    /// ```
    /// use hydro_core::Cylinder;
    /// let cyl = Cylinder { d1_m: 0.15, d2_m: 0.5, d0_m: 0.35, theta0_rad: 0.0 };
    /// let q = 1.0_f64;
    /// let fd = (cyl.displacement(q + 1e-6) - cyl.displacement(q - 1e-6)) / 2e-6;
    /// assert!((cyl.jacobian(q) - fd).abs() < 1e-9);
    /// ```
    pub fn jacobian(&self, q: T) -> T {
        self.d1_m * self.d2_m * sin_cos(q + self.theta0_rad).0 / self.length(q) // (7)
    }

    /// ∂J_a/∂q = d1 d2 cos(q + θ0)/ℓ − J_a²/ℓ (for J̇a = (∂J_a/∂q) q̇ in α̇2).
    pub fn jacobian_slope(&self, q: T) -> T {
        self.kinematics(q).2
    }

    /// (x_a, J_a, ∂J_a/∂q) from one sine, one cosine and one square root.
    pub fn kinematics(&self, q: T) -> (T, T, T) {
        let two: T = c(2.0);
        let (sin, cos) = sin_cos(q + self.theta0_rad);
        let d12 = self.d1_m * self.d2_m;
        let l = sqrt(self.d1_m * self.d1_m + self.d2_m * self.d2_m - two * d12 * cos);
        let j = d12 * sin / l; // (7)
        (l - self.d0_m, j, (d12 * cos - j * j) / l) // (6), (7)
    }
}

/// How a joint is driven.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Actuator<T: Real> {
    /// Single-rod cylinder with the given mounting geometry.
    Cylinder(Cylinder<T>),
    /// Rotary actuator (hydraulic motor): x_a = q, J_a = 1.
    Rotary,
}

impl<T: Real> Actuator<T> {
    /// Actuator displacement x_a(q) (m or rad).
    pub fn displacement(&self, q: T) -> T {
        match self {
            Actuator::Cylinder(cyl) => cyl.displacement(q),
            Actuator::Rotary => q,
        }
    }
    /// J_a(q) (m or 1).
    pub fn jacobian(&self, q: T) -> T {
        match self {
            Actuator::Cylinder(cyl) => cyl.jacobian(q),
            Actuator::Rotary => T::one(),
        }
    }
    /// ∂J_a/∂q.
    pub fn jacobian_slope(&self, q: T) -> T {
        match self {
            Actuator::Cylinder(cyl) => cyl.jacobian_slope(q),
            Actuator::Rotary => T::zero(),
        }
    }

    /// (x_a, J_a, ∂J_a/∂q) at once.
    pub fn kinematics(&self, q: T) -> (T, T, T) {
        match self {
            Actuator::Cylinder(cyl) => cyl.kinematics(q),
            Actuator::Rotary => (q, T::one(), T::zero()),
        }
    }
}

/// Actuator kinematics and chamber volumes of every joint at one q,
/// computed once per control step and shared by Ja, J̇a and φ1–φ3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics<T: Real, const N: usize> {
    /// Ja(q) (7).
    pub ja: SVector<T, N>,
    /// ∂J_ai/∂q_i.
    pub ja_slope: SVector<T, N>,
    /// Chamber volumes V1 (8).
    pub v1: SVector<T, N>,
    /// Chamber volumes V2 (8).
    pub v2: SVector<T, N>,
}

/// One hydraulically driven joint: actuator, chambers, leakage and valve.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct HydraulicJoint<T: Real> {
    /// Kinematics of the actuator.
    pub actuator: Actuator<T>,
    /// A_i1: area of chamber 1 (m²), or displacement D_i for a rotary actuator (m³/rad).
    pub area_1: T,
    /// A_i2: area of chamber 2 (m²), or D_i (m³/rad).
    pub area_2: T,
    /// V_0i1: volume of chamber 1 at x_a = 0 (m³).
    pub dead_volume_1_m3: T,
    /// V_0i2: volume of chamber 2 at x_a = 0 (m³).
    pub dead_volume_2_m3: T,
    /// C_ti: internal leakage coefficient (m⁵/(N·s)).
    pub leakage: T,
    /// k_it = k_iu k_iq: valve flow gain (m³/(s·V·√Pa)).
    pub valve_gain: T,
}

impl<T: Real> HydraulicJoint<T> {
    /// Checks one joint's numbers: positive areas, dead volumes and valve
    /// gain, non-negative leakage, a cylinder's d1, d2 > 0 and finite d0,
    /// θ0.
    ///
    /// # Errors
    /// The first failing rule as a scalar error (`NonPositive("hydraulics.joints[].area_1")`);
    /// the joint does not know its index: [`Hydraulics::validate`] and other
    /// callers add it with [`ConfigError::in_joint`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive(self.area_1, "hydraulics.joints[].area_1")?;
        check::positive(self.area_2, "hydraulics.joints[].area_2")?;
        check::positive(
            self.dead_volume_1_m3,
            "hydraulics.joints[].dead_volume_1_m3",
        )?;
        check::positive(
            self.dead_volume_2_m3,
            "hydraulics.joints[].dead_volume_2_m3",
        )?;
        check::non_negative(self.leakage, "hydraulics.joints[].leakage")?;
        check::positive(self.valve_gain, "hydraulics.joints[].valve_gain")?;
        if let Actuator::Cylinder(cyl) = self.actuator {
            check::positive(cyl.d1_m, "hydraulics.joints[].actuator.cylinder.d1_m")?;
            check::positive(cyl.d2_m, "hydraulics.joints[].actuator.cylinder.d2_m")?;
            check::finite(cyl.d0_m, "hydraulics.joints[].actuator.cylinder.d0_m")?;
            check::finite(
                cyl.theta0_rad,
                "hydraulics.joints[].actuator.cylinder.theta0_rad",
            )?;
        }
        Ok(())
    }
}

/// Fluid and supply: βe, P_s, P_r.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Supply<T: Real> {
    /// Effective bulk modulus βe (Pa).
    pub bulk_modulus_pa: T,
    /// Supply pressure P_s (Pa).
    pub supply_pressure_pa: T,
    /// Return (tank) pressure P_r (Pa).
    pub return_pressure_pa: T,
}

/// The hydraulic side of an N-joint arm.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Hydraulics<T: Real, const N: usize> {
    /// Fluid and pressures.
    pub supply: Supply<T>,
    /// One entry per joint.
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    pub joints: [HydraulicJoint<T>; N],
}

/// φ1, φ2, φ3 of (13) for one sample (per joint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceCoefficients<T: Real, const N: usize> {
    /// φ1 for u ≥ 0 (chamber 1 fed from P_s).
    pub phi1_pos: SVector<T, N>,
    /// φ1 for u < 0 (chamber 1 drained to P_r).
    pub phi1_neg: SVector<T, N>,
    /// φ2 (motion-induced compressibility term).
    pub phi2: SVector<T, N>,
    /// φ3 (leakage term).
    pub phi3: SVector<T, N>,
}

/// Signed square root sign(x)·sqrt(|x|): reverse flow through an orifice
/// when the pressure drop reverses (SPEC.md 1.5).
#[inline]
pub fn signed_sqrt<T: Real>(x: T) -> T {
    if x >= T::zero() {
        sqrt(x)
    } else {
        -sqrt(-x)
    }
}

impl<T: Real, const N: usize> Hydraulics<T, N> {
    /// Checks every number: positive areas, volumes, valve gains, βe and
    /// supply; non-negative leakage and return pressure; P_r < P_s; valid
    /// cylinder geometry (d1, d2 > 0).
    ///
    /// Chamber volumes over the joint range are checked by the scenario (it
    /// knows the range), with [`chamber_volumes`](Self::chamber_volumes).
    ///
    /// # Errors
    /// The first failing rule, naming the field; a joint's
    /// ([`HydraulicJoint::validate`]) as [`ConfigError::InJoint`], naming
    /// the joint too.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let s = &self.supply;
        check::positive(s.bulk_modulus_pa, "hydraulics.supply.bulk_modulus_pa")?;
        check::positive(s.supply_pressure_pa, "hydraulics.supply.supply_pressure_pa")?;
        check::non_negative(s.return_pressure_pa, "hydraulics.supply.return_pressure_pa")?;
        if s.return_pressure_pa >= s.supply_pressure_pa {
            return Err(ConfigError::InvertedRange(
                "hydraulics.supply.return_pressure_pa",
            ));
        }
        for (i, j) in self.joints.iter().enumerate() {
            j.validate().map_err(|e| e.in_joint(i))?;
        }
        Ok(())
    }

    /// Ja, ∂Ja/∂q and the chamber volumes at `q`, each actuator evaluated once.
    pub fn kinematics(&self, q: &SVector<T, N>) -> Kinematics<T, N> {
        let mut k = Kinematics {
            ja: SVector::zeros(),
            ja_slope: SVector::zeros(),
            v1: SVector::zeros(),
            v2: SVector::zeros(),
        };
        for (i, j) in self.joints.iter().enumerate() {
            let (xa, ja, slope) = j.actuator.kinematics(q[i]);
            k.ja[i] = ja;
            k.ja_slope[i] = slope;
            k.v1[i] = j.dead_volume_1_m3 + j.area_1 * xa; // (8)
            k.v2[i] = j.dead_volume_2_m3 - j.area_2 * xa; // (8), SPEC.md 1.4 sign
        }
        k
    }

    /// Checks the geometry over a joint range [q_min, q_max]: every chamber
    /// volume of (8) positive and every J_a (7) bounded away from zero with
    /// one sign (α2 of (33) divides by ρ Ja).
    ///
    /// J_a is sampled at 257 points per joint, endpoints included (a sign
    /// change between samples is caught as a change of sign). Where J_a keeps
    /// its sign x_a is monotone, so the volumes are extreme at the endpoints
    /// and their check there is exact.
    ///
    /// # Errors
    /// `NonFinite("hydraulics.q_range")`, `InvertedRange("hydraulics.q_range")`
    /// unless q_min < q_max, [`ConfigError::JacobianVanishes`] or
    /// [`ConfigError::ChamberVolumeNotPositive`] naming the joint.
    ///
    /// ```
    /// use hydro_core::{na::Vector2, paper};
    /// let h = paper::hydraulics::<f64>();
    /// assert!(h.validate_range(&Vector2::new(0.4, -0.6), &Vector2::new(1.7, 1.0)).is_ok());
    /// // q1 = 0 folds the cylinder triangle flat: J_a1 = 0 there.
    /// assert_eq!(
    ///     h.validate_range(&Vector2::new(-0.2, -0.6), &Vector2::new(1.7, 1.0)),
    ///     Err(hydro_core::ConfigError::JacobianVanishes { joint: 0 })
    /// );
    /// ```
    pub fn validate_range(
        &self,
        q_min: &SVector<T, N>,
        q_max: &SVector<T, N>,
    ) -> Result<(), ConfigError> {
        check::all_finite(q_min, "hydraulics.q_range")?;
        check::all_finite(q_max, "hydraulics.q_range")?;
        if q_min.iter().zip(q_max.iter()).any(|(lo, hi)| lo >= hi) {
            return Err(ConfigError::InvertedRange("hydraulics.q_range"));
        }
        const SAMPLES: u32 = 256;
        for (i, ((j, &lo), &hi)) in self
            .joints
            .iter()
            .zip(q_min.iter())
            .zip(q_max.iter())
            .enumerate()
        {
            let j_lo = j.actuator.jacobian(lo);
            for k in 0..=SAMPLES {
                let q = lo + (hi - lo) * c::<T>(f64::from(k) / f64::from(SAMPLES));
                let ja = j.actuator.jacobian(q);
                let same_sign = if j_lo > T::zero() {
                    ja > T::zero()
                } else {
                    ja < T::zero()
                };
                if !(ja.is_finite() && same_sign) {
                    return Err(ConfigError::JacobianVanishes { joint: i });
                }
            }
            for q in [lo, hi] {
                let xa = j.actuator.displacement(q);
                let v1 = j.dead_volume_1_m3 + j.area_1 * xa; // (8)
                let v2 = j.dead_volume_2_m3 - j.area_2 * xa; // (8)
                if !(v1 > T::zero() && v2 > T::zero()) {
                    return Err(ConfigError::ChamberVolumeNotPositive { joint: i });
                }
            }
        }
        Ok(())
    }

    /// Actuator Jacobian diagonal Ja(q) (7).
    pub fn jacobian(&self, q: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| joint(&self.joints, i).actuator.jacobian(q[i]))
    }

    /// ∂J_ai/∂q_i per joint.
    pub fn jacobian_slope(&self, q: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| joint(&self.joints, i).actuator.jacobian_slope(q[i]))
    }

    /// Chamber volumes (V1, V2) of (8): V1 = V01 + A1 x_a, V2 = V02 − A2 x_a.
    pub fn chamber_volumes(&self, q: &SVector<T, N>) -> (SVector<T, N>, SVector<T, N>) {
        let v1 = SVector::from_fn(|i, _| {
            let j = joint(&self.joints, i);
            j.dead_volume_1_m3 + j.area_1 * j.actuator.displacement(q[i]) // (8)
        });
        let v2 = SVector::from_fn(|i, _| {
            let j = joint(&self.joints, i);
            j.dead_volume_2_m3 - j.area_2 * j.actuator.displacement(q[i]) // (8), SPEC.md 1.4 sign
        });
        (v1, v2)
    }

    /// Actuator load force x3 = A1 P1 − A2 P2 (11) (N, or N·m for rotary).
    pub fn load_force(&self, p1: &SVector<T, N>, p2: &SVector<T, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| {
            let j = joint(&self.joints, i);
            j.area_1 * p1[i] - j.area_2 * p2[i] // (11)
        })
    }

    /// φ1 (both signs of u), φ2, φ3 of (13) at the given state. The square
    /// root arguments of R_i1, R_i2 are floored at `floor_pa` (the controller
    /// uses 1 Pa, SPEC.md 2.6) so that φ1 > 0 even with pressures at or
    /// outside [P_r, P_s]; a NaN `floor_pa` gives NaN coefficients.
    pub fn force_coefficients(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        p1: &SVector<T, N>,
        p2: &SVector<T, N>,
        floor_pa: T,
    ) -> ForceCoefficients<T, N> {
        let kin = self.kinematics(q);
        let (phi2, phi3) = self.phi2_phi3(&kin, dq, p1, p2);
        ForceCoefficients {
            phi1_pos: SVector::from_fn(|i, _| self.phi1(&kin, i, p1[i], p2[i], true, floor_pa)),
            phi1_neg: SVector::from_fn(|i, _| self.phi1(&kin, i, p1[i], p2[i], false, floor_pa)),
            phi2,
            phi3,
        }
    }

    /// φ2 and φ3 of (13) from precomputed kinematics.
    pub fn phi2_phi3(
        &self,
        kin: &Kinematics<T, N>,
        dq: &SVector<T, N>,
        p1: &SVector<T, N>,
        p2: &SVector<T, N>,
    ) -> (SVector<T, N>, SVector<T, N>) {
        let be = self.supply.bulk_modulus_pa;
        let mut phi2 = SVector::zeros();
        let mut phi3 = SVector::zeros();
        for (i, j) in self.joints.iter().enumerate() {
            let (w1, w2) = (j.area_1 / kin.v1[i], j.area_2 / kin.v2[i]);
            phi2[i] = be * kin.ja[i] * (j.area_1 * w1 + j.area_2 * w2) * dq[i]; // (13)
            phi3[i] = be * j.leakage * (w1 + w2) * (p1[i] - p2[i]); // (13)
        }
        (phi2, phi3)
    }

    /// φ1 of joint `i` (13) for u ≥ 0 (`positive`) or u < 0, the square-root
    /// arguments floored at `floor_pa`.
    pub(crate) fn phi1(
        &self,
        kin: &Kinematics<T, N>,
        i: usize,
        p1: T,
        p2: T,
        positive: bool,
        floor_pa: T,
    ) -> T {
        let j = &self.joints[i];
        let (ps, pr) = (
            self.supply.supply_pressure_pa,
            self.supply.return_pressure_pa,
        );
        let root = |x: T| sqrt(max(x, floor_pa));
        let (w1, w2) = (j.area_1 / kin.v1[i], j.area_2 / kin.v2[i]);
        let (r1, r2) = if positive {
            (root(ps - p1), root(p2 - pr)) // R_i1, R_i2 for u >= 0 (13)
        } else {
            (root(p1 - pr), root(ps - p2)) // R_i1, R_i2 for u < 0 (13)
        };
        self.supply.bulk_modulus_pa * j.valve_gain * (w1 * r1 + w2 * r2) // (13)
    }

    /// Valve flows (Q1, Q2) of (9)–(10) with the signed square root of
    /// SPEC.md 1.5 (no NaN when a pressure leaves [P_r, P_s]).
    pub fn valve_flows(
        &self,
        u: &SVector<T, N>,
        p1: &SVector<T, N>,
        p2: &SVector<T, N>,
    ) -> (SVector<T, N>, SVector<T, N>) {
        let (ps, pr) = (
            self.supply.supply_pressure_pa,
            self.supply.return_pressure_pa,
        );
        let mut q1 = SVector::zeros();
        let mut q2 = SVector::zeros();
        for (i, j) in self.joints.iter().enumerate() {
            let ku = j.valve_gain * u[i];
            if u[i] >= T::zero() {
                q1[i] = ku * signed_sqrt(ps - p1[i]); // (10)
                q2[i] = ku * signed_sqrt(p2[i] - pr); // (10)
            } else {
                q1[i] = ku * signed_sqrt(p1[i] - pr); // (10)
                q2[i] = ku * signed_sqrt(ps - p2[i]); // (10)
            }
        }
        (q1, q2)
    }

    /// Chamber pressure rates (Ṗ1, Ṗ2) of (8) for valve command `u`, with the
    /// force disturbance τ2 injected differentially (SPEC.md 1.7:
    /// d_i1 = d_i2 = τ2_i/(A_i1 + A_i2)), so that ẋ3 receives exactly +τ2.
    pub fn pressure_rates(
        &self,
        q: &SVector<T, N>,
        dq: &SVector<T, N>,
        p1: &SVector<T, N>,
        p2: &SVector<T, N>,
        u: &SVector<T, N>,
        tau2: &SVector<T, N>,
    ) -> (SVector<T, N>, SVector<T, N>) {
        self.pressure_rates_with(&self.kinematics(q), dq, p1, p2, u, tau2)
    }

    /// [`pressure_rates`](Self::pressure_rates) with the kinematics at q
    /// precomputed ([`kinematics`](Self::kinematics)), so that a caller that
    /// also needs Ja evaluates the actuators once.
    pub fn pressure_rates_with(
        &self,
        kin: &Kinematics<T, N>,
        dq: &SVector<T, N>,
        p1: &SVector<T, N>,
        p2: &SVector<T, N>,
        u: &SVector<T, N>,
        tau2: &SVector<T, N>,
    ) -> (SVector<T, N>, SVector<T, N>) {
        let (v1, v2) = (kin.v1, kin.v2);
        let (q1, q2) = self.valve_flows(u, p1, p2);
        let be = self.supply.bulk_modulus_pa;
        let mut dp1 = SVector::zeros();
        let mut dp2 = SVector::zeros();
        for (i, j) in self.joints.iter().enumerate() {
            let dxa = kin.ja[i] * dq[i];
            let leak = j.leakage * (p1[i] - p2[i]);
            let d = tau2[i] / (j.area_1 + j.area_2);
            dp1[i] = be / v1[i] * (q1[i] - j.area_1 * dxa - leak) + d; // (8)
            dp2[i] = be / v2[i] * (-q2[i] + j.area_2 * dxa + leak) - d; // (8)
        }
        (dp1, dp2)
    }
}

#[inline]
fn joint<T: Real, const N: usize>(joints: &[HydraulicJoint<T>; N], i: usize) -> &HydraulicJoint<T> {
    // `i` comes from `SVector::from_fn` over 0..N.
    &joints[i]
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::Vector2;

    pub(crate) fn paper_hydraulics_l() -> Hydraulics<f64, 2> {
        Hydraulics {
            supply: Supply {
                bulk_modulus_pa: 7e8,
                supply_pressure_pa: 10e6,
                return_pressure_pa: 0.0,
            },
            joints: [
                HydraulicJoint {
                    actuator: Actuator::Cylinder(Cylinder {
                        d1_m: 0.15,
                        d2_m: 0.50,
                        d0_m: 0.35,
                        theta0_rad: 0.0,
                    }),
                    area_1: 6.157521601035995e-4,
                    area_2: 4.1469023027385283e-4,
                    dead_volume_1_m3: 3.0e-5,
                    dead_volume_2_m3: 1.2123185066024762e-4,
                    leakage: 1e-13,
                    valve_gain: 5.0e-9,
                },
                HydraulicJoint {
                    actuator: Actuator::Rotary,
                    area_1: 3.5e-5,
                    area_2: 3.5e-5,
                    dead_volume_1_m3: 7.0e-5,
                    dead_volume_2_m3: 7.0e-5,
                    leakage: 2e-13,
                    valve_gain: 4.0e-9,
                },
            ],
        }
    }

    #[test]
    fn cylinder_geometry_matches_scenario_document() {
        // x_a1 = 0 at q1 = 0; on q1 in [0.4, 1.7]: x_a1 in [0.0165, 0.190], J_a1 in [0.080, 0.149].
        let h = paper_hydraulics_l();
        let Actuator::Cylinder(cyl) = h.joints[0].actuator else {
            unreachable!()
        };
        assert!(cyl.displacement(0.0).abs() < 1e-15);
        assert!(
            (cyl.displacement(0.4) - 0.0165).abs() < 5e-4,
            "{}",
            cyl.displacement(0.4)
        );
        assert!(
            (cyl.displacement(1.7) - 0.190).abs() < 5e-4,
            "{}",
            cyl.displacement(1.7)
        );
        assert!(
            (cyl.jacobian(0.4) - 0.080).abs() < 5e-4,
            "{}",
            cyl.jacobian(0.4)
        );
        let jmax = (0..=130)
            .map(|k| cyl.jacobian(0.4 + 0.01 * k as f64))
            .fold(0.0, f64::max);
        // The document quotes three digits, truncated: the maximum is 0.1499989 at cos q = d1/d2.
        assert!((jmax - 0.149).abs() < 1e-3, "{jmax}");
    }

    #[test]
    fn jacobian_slope_matches_finite_difference() {
        let cyl = Cylinder {
            d1_m: 0.25,
            d2_m: 0.8,
            d0_m: 0.55,
            theta0_rad: 0.1,
        };
        for k in 0..50 {
            let q = 0.2 + 0.05 * k as f64;
            let fd = (cyl.jacobian(q + 1e-6) - cyl.jacobian(q - 1e-6)) / 2e-6;
            assert!(
                (cyl.jacobian_slope(q) - fd).abs() < 1e-8,
                "q {q}: {} vs {fd}",
                cyl.jacobian_slope(q)
            );
            let fd = (cyl.displacement(q + 1e-6) - cyl.displacement(q - 1e-6)) / 2e-6;
            assert!((cyl.jacobian(q) - fd).abs() < 1e-9);
        }
    }

    /// φ1 u − φ2 − φ3 + τ2 (13) equals A1 Ṗ1 − A2 Ṗ2 from (8)–(10) inside the supply range.
    #[test]
    fn phi_terms_reproduce_force_dynamics() {
        let h = paper_hydraulics_l();
        let q = Vector2::new(1.0, 0.2);
        let dq = Vector2::new(0.3, -0.5);
        let (p1, p2) = (Vector2::new(4e6, 6.5e6), Vector2::new(3e6, 2e6));
        let tau2 = Vector2::new(2e4, 6e3);
        for u in [
            Vector2::new(2.5, -1.0),
            Vector2::new(-3.0, 4.0),
            Vector2::new(0.0, 0.0),
        ] {
            let (dp1, dp2) = h.pressure_rates(&q, &dq, &p1, &p2, &u, &tau2);
            let want = h.load_force(&dp1, &dp2);
            let f = h.force_coefficients(&q, &dq, &p1, &p2, 1.0);
            let phi1 = Vector2::from_fn(|i, _| {
                if u[i] >= 0.0 {
                    f.phi1_pos[i]
                } else {
                    f.phi1_neg[i]
                }
            });
            let have = phi1.component_mul(&u) - f.phi2 - f.phi3 + tau2;
            let err = (have - want).abs().max() / want.abs().max();
            assert!(err < 1e-12, "u {u}: have {have} want {want}");
        }
    }

    #[test]
    fn flows_stay_finite_outside_supply_range() {
        let h = paper_hydraulics_l();
        let (p1, p2) = (Vector2::new(11e6, -1e5), Vector2::new(-2e5, 10.5e6));
        for u in [Vector2::new(5.0, 5.0), Vector2::new(-5.0, -5.0)] {
            let (q1, q2) = h.valve_flows(&u, &p1, &p2);
            assert!(q1.iter().chain(q2.iter()).all(|x| x.is_finite()));
        }
        // Reverse flow: P1 above supply with u > 0 pushes oil back into the supply line.
        let (q1, _) = h.valve_flows(&Vector2::new(1.0, 1.0), &p1, &p2);
        assert!(q1[0] < 0.0);
    }

    #[test]
    fn validate_rejects_inverted_supply() {
        let mut h = paper_hydraulics_l();
        h.supply.return_pressure_pa = 10e6;
        assert_eq!(
            h.validate(),
            Err(ConfigError::InvertedRange(
                "hydraulics.supply.return_pressure_pa"
            ))
        );
        let mut h = paper_hydraulics_l();
        h.joints[1].valve_gain = 0.0;
        assert_eq!(
            h.validate(),
            Err(ConfigError::NonPositive("hydraulics.joints[].valve_gain").in_joint(1))
        );
        assert_eq!(
            h.validate()
                .map_err(|e| std::string::ToString::to_string(&e)),
            Err(std::string::String::from(
                "hydraulics.joints[1].valve_gain: must be positive"
            ))
        );
        // One joint alone has no index: the container adds it.
        assert_eq!(
            h.joints[1].validate(),
            Err(ConfigError::NonPositive("hydraulics.joints[].valve_gain"))
        );
    }
}
