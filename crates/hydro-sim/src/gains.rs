//! The Theorem's conditions for a scenario's gains (paper Section IV,
//! SPEC.md 2.7 and 2.7a), each with its margin and with how its number was
//! obtained ([`Basis`]): certain, a certain lower bound of what the
//! Theorem needs, or an estimate along a simulated run.
//!
//! [`check_scenario`] returns a [`GainReport`] (serde-serialisable);
//! `hydro check-gains` prints it, and `hydro run` / `hydro paper` warn (on
//! stderr, not an error) before a run whose gains fail it. The conditions
//! are *sufficient* conditions of the Theorem: a gain set that fails them
//! may still work in simulation (the shipped scenarios do). The derivation
//! of every condition below is in `docs/gain-conditions.md`.
//!
//! | condition | what is checked | basis |
//! |---|---|---|
//! | Λ (58) | ∃ positive Lyapunov weights w with Λ_w(p) ≻ 0 for p = ρJa over the envelope; ⟺ ϖ < k2² kr1 per joint, with ϖ = ς5 | lower bound (ϖ is) |
//! | Lemma 2 | ϖ > ς5 ≥ Γ max_t ‖h(χ(t))‖² (SPEC.md 2.7; ϖ is then taken as ς5 in Λ), and the same with the ρ of N_B1 beside | lower bound |
//! | (51) | β1 > ς1 + ς3/k2, ς1 ≥ sup‖d(ρε)/dt‖, ς3 ≥ sup‖d²(ρε)/dt²‖, ε = the part of τ1 that is not a function of χ | lower bound |
//! | (52) | β2 > δ3 + δ4/k3, δ3 ≥ sup‖ḋ2‖, δ4 ≥ sup‖d̈2‖, d2 = τ2 + (α̇2 used − true dα2/dt) | estimate (τ2 part certain) |
//! | step 1 | min_t λ_min(K^½ M⁻¹ K^½) > max k1k2/(k1+k2), K = ks + kr1 (SPEC.md 2.7a) | certain |
//! | Remark 1 | −δμ0 < e(0) < δ̄μ0 | certain |
//! | ρ ∝ I at e = 0 | equal 1/δ_i + 1/δ̄_i over the joints, for (23)–(25) | certain |
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | z = [z1; z2; r1; z3; r2] | the stacked errors of (42), per joint | mixed |
//! | w = (w_z1, w_z2, w_r1, w_z3, w_r2) | weights of the terms of V (55) | unit-dependent |
//! | Λ_w | the matrix of (57)–(58) with weighted Lyapunov terms | mixed |
//! | p_i = ρ_i J_ai | the state-dependent entry of Λ | 1/rad · m (cylinder), 1/rad (rotary) |
//! | ϖ | the constant of Lemma 2 | as kr1 k2² |
//! | m | envelope margin: λ_i ∈ [−(1−m) δ_i, (1−m) δ̄_i] | 1 |
//! | ρ0(t) | ρ at e = 0, (1/δ + 1/δ̄)/(2μ(t)) | 1/rad |
//! | ς1, ς3 | bounds of ‖N_d‖, ‖Ṅ_d‖ (43), N_d = d(ρε)/dt | ρ·N·m/s, ρ·N·m/s² |
//! | ς5 | the z2 coefficient of ‖Ṅ_B‖ (43) | as ϖ |
//! | δ3, δ4 | bounds of ‖ḋ2‖, ‖d̈2‖ of the second RISE stage (52) | N/s², N/s³ |
//!
//! [`GainReport::suggestion`] says which gains would satisfy the
//! conditions (the lower bounds with a 10 % margin) and, when
//! [`CheckOptions::simulate`] is on, runs the scenario with them to report
//! whether the valve delivers them (its largest command, time saturated,
//! whether the envelope is kept).

use crate::hydraulic_arm::{ArmState, HydraulicArm};
use crate::reference::Sinusoid;
use crate::run::{simulate_with, Hooks, Method};
use crate::scenario::{Scenario, ScenarioError, Setup};
use hydro_core::na::{DMatrix, Matrix5, SMatrix, SymmetricEigen};
use hydro_core::{ArmDynamics, Command, Diagnostics, PlanarArm, PpfConfig, Variant};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// How the conditions are evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckOptions {
    /// Envelope margin m: ρ is taken over λ_i ∈ [−(1−m)δ_i, (1−m)δ̄_i],
    /// 0 < m < 1. Default 0.05 (λ within 5 % of the bounds).
    pub envelope_margin: f64,
    /// Time samples over the run for the suprema of (51), Lemma 2 and the
    /// step-1 margin. Default 4001.
    pub samples: usize,
    /// Simulate the scenario's closed loop: for the α̇2-error part of (52)
    /// and to run the suggested gains. Default `true`; `false` leaves those
    /// parts [`Basis::NotEvaluated`].
    pub simulate: bool,
}

impl Default for CheckOptions {
    fn default() -> Self {
        Self {
            envelope_margin: 0.05,
            samples: 4001,
            simulate: true,
        }
    }
}

/// How a number of the report was obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Basis {
    /// Exact, or a bound that holds for certain: the verdict is final.
    Certain,
    /// A certain lower bound of what the condition requires; terms that the
    /// scenario does not determine (the network's ideal weights) are left
    /// out: a failure is certain, a pass is not.
    LowerBound,
    /// Estimated along a simulated run of the scenario (not a bound).
    Estimate,
    /// Not evaluated ([`CheckOptions::simulate`] off).
    NotEvaluated,
}

impl Basis {
    fn label(self) -> &'static str {
        match self {
            Basis::Certain => "certain",
            Basis::LowerBound => "lower bound",
            Basis::Estimate => "estimate",
            Basis::NotEvaluated => "not evaluated",
        }
    }
}

/// Λ (58) for one joint: feasibility over positive Lyapunov weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LambdaJoint {
    /// Joint (1-based).
    pub joint: usize,
    /// Smallest p = ρ Ja over the envelope (with the margin).
    pub rho_ja_min: f64,
    /// Largest p = ρ Ja over the envelope (with the margin).
    pub rho_ja_max: f64,
    /// ϖ of Lemma 2 used in Λ: ς5, the smallest value Lemma 2 admits.
    pub varpi: f64,
    /// k2² kr1: Λ_w ≻ 0 for some weights iff ϖ < this (whatever p).
    pub varpi_limit: f64,
    /// Weights (z1, z2, r1, z3, r2) that certify Λ_w(p) ≻ 0 over the whole
    /// range of p, or `None` when none exist.
    pub weights: Option<[f64; 5]>,
    /// min over the range of λ_min(W̄^-½ Λ_w W̄^-½) at those weights, W̄ =
    /// diag(w) with r1's weight times λmax(M) (1/s): a rate at which the
    /// quadratic part of V (55) decays, V̇ ≤ −2c V, unit-invariant.
    pub weighted_margin: Option<f64>,
    /// Informational, the first version's unit-dependent test: λ_min of
    /// Λ with unit weights and ϖ = 0 over the range (its sign changes with
    /// the units the scenario is written in).
    pub unit_weight_min_eigenvalue: f64,
    /// Some weights certify Λ ≻ 0 with ϖ = ς5.
    pub holds: bool,
    /// Whether weights exist with ϖ = ς5 with ρ ([`Lemma2Joint::varsigma5_with_rho`]).
    pub holds_with_rho: bool,
    /// [`Basis::LowerBound`]: the criterion ϖ < k2² kr1 is exact, but ϖ
    /// is only bounded below (ς5 may be larger), and Λ worsens as ϖ grows,
    /// so a failure is certain and a pass is not.
    pub basis: Basis,
}

/// Lemma 2's constant for one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lemma2Joint {
    /// Joint (1-based).
    pub joint: usize,
    /// Γ_i.
    pub gamma: f64,
    /// max_t ‖h_i(χ_i(t))‖² over the run.
    pub max_h_norm_sq: f64,
    /// ς5 ≥ Γ_i max_t ‖h_i‖²: ϖ must exceed it (SPEC.md 2.7).
    pub varsigma5: f64,
    /// The same with the ρ that N_B1 = ρ Δ̃_dW of (41) carries, along e = 0:
    /// max_t ρ0(t) Γ_i ‖h_i(χ_i(t))‖² (SPEC.md 2.7 leaves ρ out; a reading
    /// of (41) that keeps it, reported beside).
    pub varsigma5_with_rho: f64,
    /// The rate-saturation route: while (36) holds ‖Ŵ̇‖ at Ẇ_M the term
    /// moves into ς4 instead, ς4 ≥ Ẇ_M sup_t |d(ρ0 ‖h_i‖)/dt|, which (51)
    /// then needs as ς4/k2.
    pub saturation_varsigma4: f64,
    /// Always [`Basis::LowerBound`].
    pub basis: Basis,
}

/// The step-1 margin of SPEC.md 2.7a.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Step1Margin {
    /// Largest eigenvalue of the true M over the trajectory (kg·m²).
    pub j_true: f64,
    /// Largest eigenvalue of the nominal M0 over the trajectory (kg·m²).
    pub j_nominal: f64,
    /// min_i (ks_i + kr1_i) (N·m·s).
    pub ks_plus_kr1: f64,
    /// max_i k1_i k2_i / (k1_i + k2_i) (1/s).
    pub rate_factor: f64,
    /// min_t λ_min(K^½ M⁻¹ K^½) / rate factor with the true M (= (ks + kr1) /
    /// (J_true · rate factor) for equal gains): the condition holds above 1.
    pub margin_true: f64,
    /// The same with J of the nominal model (what a user without the true
    /// plant would compute; optimistic when M0 underestimates M).
    pub margin_nominal: f64,
    /// `margin_true > 1`.
    pub holds: bool,
    /// Always [`Basis::Certain`].
    pub basis: Basis,
}

/// (51) for one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition51 {
    /// Joint (1-based).
    pub joint: usize,
    /// β1 of the scenario.
    pub beta1: f64,
    /// τ1 of this joint is a function of the network input χ_i (constant, or
    /// a sinusoid at a whole multiple of the trajectory's frequency), so the
    /// network can learn it and it is not part of ε.
    pub tau1_learnable: bool,
    /// ς1 ≥ sup_t |d(ρ0 ε)/dt| (0 when τ1 is learnable).
    pub varsigma1: f64,
    /// ς3 ≥ sup_t |d²(ρ0 ε)/dt²|.
    pub varsigma3: f64,
    /// ς1 + ς3/k2: a lower bound of the right side of (51) (ς2, ς4 need the
    /// network's ideal weights).
    pub required_at_least: f64,
    /// The same on the rate-saturation route of Lemma 2 (+ ς4/k2).
    pub required_saturation_route: f64,
    /// β1 / required (holds above 1; `None` when nothing is required).
    pub ratio: Option<f64>,
    /// β1 > required (a pass covers the τ1 part only).
    pub holds: bool,
    /// Always [`Basis::LowerBound`].
    pub basis: Basis,
}

/// (52) for one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition52 {
    /// Joint (1-based).
    pub joint: usize,
    /// β2 of the scenario.
    pub beta2: f64,
    /// sup |τ̇2| (exact for the sinusoid).
    pub delta3_tau2: f64,
    /// sup |τ̈2| (exact).
    pub delta4_tau2: f64,
    /// RMS of the α̇2 error e_α = α̇2 used − true dα2/dt along the run.
    pub alpha2_dot_err_rms: Option<f64>,
    /// max |e_α| along the run.
    pub alpha2_dot_err_max: Option<f64>,
    /// δ3 = sup |d(τ2 + e_α)/dt| along the run after its first second
    /// (τ2 part alone without a run).
    pub delta3: f64,
    /// δ4 = sup |d²(τ2 + e_α)/dt²| along the run after its first second.
    pub delta4: f64,
    /// Informational: (δ3, δ4) from the run's second sample on, start-up
    /// included.
    pub whole_run: Option<(f64, f64)>,
    /// δ3 + δ4/k3.
    pub required: f64,
    /// β2 / required (holds above 1; `None` when nothing is required).
    pub ratio: Option<f64>,
    /// β2 > required.
    pub holds: bool,
    /// [`Basis::Estimate`] with the run, else [`Basis::LowerBound`] (τ2 alone).
    pub basis: Basis,
}

/// Remark 1 for one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Remark1Joint {
    /// Joint (1-based).
    pub joint: usize,
    /// e(0) (rad).
    pub e0: f64,
    /// Envelope at t = 0: (−δ μ0, δ̄ μ0) (rad).
    pub bounds: (f64, f64),
    /// Use of the envelope at t = 0 (holds below 1).
    pub envelope_use: f64,
    /// Inside.
    pub holds: bool,
}

/// Whether ρ is a multiple of I at e = 0 (see `docs/gain-conditions.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Commutation {
    /// max/min of 1/δ_i + 1/δ̄_i over the joints, minus 1 (0: equal).
    pub spread: f64,
    /// `spread` is 0 to rounding: the derivation of (57) applies.
    pub holds: bool,
}

/// The scenario run with the suggested gains: can the valve deliver them?
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValveCheck {
    /// The run finished with a finite state.
    pub finite: bool,
    /// max |u| per joint (V).
    pub max_abs_u: Vec<f64>,
    /// The valve limit per joint (V).
    pub limit_v: Vec<f64>,
    /// Time with the command saturated, per joint (s).
    pub saturated_s: Vec<f64>,
    /// Late RMS e per joint (rad).
    pub late_rms_e: Vec<f64>,
    /// Max envelope use per joint.
    pub max_envelope_use: Vec<f64>,
}

/// Gains that would satisfy the computable conditions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Suggestion {
    /// kr1 per joint (raised where Λ or the step-1 margin needs it).
    pub kr1: Vec<f64>,
    /// β1 per joint (raised to 1.1 × the lower bound of (51)).
    pub beta1: Vec<f64>,
    /// β2 per joint (raised to 1.1 × the estimate of (52)).
    pub beta2: Vec<f64>,
    /// What changed and why.
    pub notes: Vec<String>,
    /// The scenario run with these gains, if simulated.
    pub valve: Option<ValveCheck>,
}

/// Which of the Theorem's conditions a scenario's gains satisfy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainReport {
    /// Scenario name.
    pub scenario: String,
    /// How it was evaluated.
    pub options: CheckOptions,
    /// The acceleration estimator whose α̇2 error (52) includes.
    pub estimator: String,
    /// Every condition below holds (informational entries excluded).
    pub all_hold: bool,
    /// Λ per joint, PPF-RISE-NN (the scenario's controller).
    pub lambda: Vec<LambdaJoint>,
    /// Lemma 2's ς5 per joint.
    pub lemma2: Vec<Lemma2Joint>,
    /// Step-1 margin.
    pub step1: Step1Margin,
    /// (51), per joint.
    pub condition_51: Vec<Condition51>,
    /// (52), per joint.
    pub condition_52: Vec<Condition52>,
    /// Remark 1, per joint.
    pub remark1: Vec<Remark1Joint>,
    /// ρ a multiple of I at e = 0.
    pub rho_multiple_of_identity: Commutation,
    /// Gains that would satisfy the computable conditions.
    pub suggestion: Suggestion,
}

/// Λ_w(p) of (57)–(58) for one joint (order z1, z2, r1, z3, r2) with the
/// Lyapunov weights `w` (w = 1: the paper's (58)).
#[allow(clippy::too_many_arguments)] // the five gains of the block, as in (58)
#[rustfmt::skip]
pub fn lambda_block(
    k1: f64, k2: f64, kr1: f64, k3: f64, kr2: f64, varpi: f64, p: f64, w: [f64; 5],
) -> Matrix5<f64> {
    let [a, b, r, z, q] = w; // w_z1, w_z2, w_r1, w_z3, w_r2
    Matrix5::new(
        a * k1,   -a / 2.0,           0.0,              0.0,              0.0,
        -a / 2.0, b * k2 - r * varpi, -b / 2.0,         0.0,              0.0,
        0.0,      -b / 2.0,           r * kr1,          r * p * k3 / 2.0, -r * p / 2.0,
        0.0,      0.0,                r * p * k3 / 2.0, z * k3,           -z / 2.0,
        0.0,      0.0,                -r * p / 2.0,     -z / 2.0,         q * kr2,
    )
}

/// Smallest eigenvalue of a symmetric matrix; NaN if it does not converge
/// or holds non-finite entries.
fn min_eigenvalue<const D: usize>(m: SMatrix<f64, D, D>) -> f64 {
    if !m.iter().all(|x| x.is_finite()) {
        return f64::NAN;
    }
    SymmetricEigen::try_new(
        DMatrix::from_iterator(D, D, m.iter().copied()),
        1e-14,
        10_000,
    )
    .map_or(f64::NAN, |e| {
        e.eigenvalues.iter().copied().fold(f64::INFINITY, f64::min)
    })
}

fn max_eigenvalue<const D: usize>(m: SMatrix<f64, D, D>) -> f64 {
    -min_eigenvalue(-m)
}

/// The five gains of one joint's Λ block.
#[derive(Debug, Clone, Copy)]
struct BlockGains {
    k1: f64,
    k2: f64,
    kr1: f64,
    k3: f64,
    kr2: f64,
}

impl BlockGains {
    fn block(&self, varpi: f64, p: f64, w: [f64; 5]) -> Matrix5<f64> {
        lambda_block(self.k1, self.k2, self.kr1, self.k3, self.kr2, varpi, p, w)
    }

    /// min over p ∈ {p_lo, p_hi} of λ_min(W̄^-½ Λ_w(p) W̄^-½), W̄ = diag(w)
    /// with r1's weight times `m_max` (its Lyapunov term is ½ w_r1 r1ᵀ M r1):
    /// by concavity of λ_min in p (Λ_w is affine in p), the minimum over the
    /// interval. Any `m_max` > 0 gives the same sign (the search's).
    fn margin(&self, varpi: f64, p: (f64, f64), w: [f64; 5], m_max: f64) -> f64 {
        let mut wbar = w;
        wbar[2] *= m_max;
        let s = wbar.map(|x| 1.0 / x.sqrt());
        let scale = Matrix5::from_diagonal(&s.into());
        [p.0, p.1]
            .iter()
            .map(|&pp| min_eigenvalue(scale * self.block(varpi, pp, w) * scale))
            .fold(f64::INFINITY, f64::min)
    }
}

/// Positive weights with Λ_w ≻ 0 over p ∈ [p.0, p.1], or `None` when none
/// exist (ϖ ≥ k2² kr1: the z1–z2–r1 principal block cannot be positive
/// definite). The construction (see `docs/gain-conditions.md`): w_r1 = 1,
/// w_z2 = 2 k2 kr1, w_z1 = k1 (k2² kr1 − ϖ), then (w_z3, w_r2) = s (1,
/// 1/(k3 kr2)) with s doubled until the Schur complement on r1 leaves
/// Λ_w ≻ 0 at both ends; then a coordinate search on log w raises the
/// weighted margin (with r1's weight times `m_max`, the largest eigenvalue
/// of M).
fn lambda_weights(g: &BlockGains, varpi: f64, p: (f64, f64), m_max: f64) -> Option<[f64; 5]> {
    let slack = g.k2 * g.k2 * g.kr1 - varpi;
    if slack.is_nan() || slack <= 0.0 {
        return None;
    }
    let base = [
        g.k1 * slack,
        2.0 * g.k2 * g.kr1,
        1.0,
        1.0,
        1.0 / (g.k3 * g.kr2),
    ];
    let mut w = None;
    let mut s = 1e-12_f64;
    for _ in 0..160 {
        let cand = [base[0], base[1], base[2], s * base[3], s * base[4]];
        if g.margin(varpi, p, cand, 1.0) > 0.0 {
            w = Some(cand);
            break;
        }
        s *= 2.0;
    }
    let mut w = w?;
    // Coordinate search on log w (w_r1 fixed: the scale is free).
    let mut best = g.margin(varpi, p, w, m_max);
    let mut step = 1.0_f64;
    while step > 1e-3 {
        let mut improved = false;
        for k in [0, 1, 3, 4] {
            for dir in [1.0, -1.0] {
                let mut c = w;
                c[k] *= (dir * step).exp();
                let m = g.margin(varpi, p, c, m_max);
                if m > best {
                    best = m;
                    w = c;
                    improved = true;
                }
            }
        }
        if !improved {
            step /= 2.0;
        }
    }
    Some(w)
}

/// The smallest and largest ρ_i (21) over λ ∈ [−(1−m)δ, (1−m)δ̄] at μ.
fn rho_range(delta_low: f64, delta_up: f64, mu: f64, m: f64) -> (f64, f64) {
    let rho = |lambda: f64| (1.0 / (lambda + delta_low) + 1.0 / (delta_up - lambda)) / (2.0 * mu);
    let min = 2.0 / (mu * (delta_low + delta_up));
    let max = rho(-(1.0 - m) * delta_low).max(rho((1.0 - m) * delta_up));
    (min, max)
}

/// Whether a disturbance sinusoid A sin(ω t + φ) on a joint is a function
/// of that joint's network input χ = [1, q_d, q̇_d, q̈_d] along the
/// trajectory q_d = a sin(ω_d t + φ_d) + b: χ(t) is then a closed curve of
/// period 2π/ω_d traced once per period, so exactly the signals of that
/// period are functions of χ: A = 0, ω = 0, or ω a whole multiple of ω_d.
fn learnable(amplitude: f64, omega: f64, traj_amplitude: f64, traj_omega: f64) -> bool {
    if amplitude == 0.0 || omega == 0.0 {
        return true;
    }
    if traj_amplitude == 0.0 || traj_omega == 0.0 {
        return false;
    }
    let k = (omega / traj_omega).abs();
    k.round() >= 1.0 && (k - k.round()).abs() <= 1e-9 * k
}

/// ρ0 and its derivatives at time t for the factor c = (1/δ + 1/δ̄)/2.
fn rho0_at(mu0: f64, mu_inf: f64, kappa: f64, c: f64, t: f64) -> (f64, f64, f64) {
    let a = (mu0 - mu_inf) * (-kappa * t).exp();
    let (mu, dmu, ddmu) = (a + mu_inf, -kappa * a, kappa * kappa * a); // (16)
    let r = c / mu;
    let dr = -c * dmu / (mu * mu);
    let ddr = c * (2.0 * dmu * dmu / (mu * mu * mu) - ddmu / (mu * mu));
    (r, dr, ddr)
}

/// Records d2 = τ2 + e_α per sample, e_α = α̇2 used − true dα2/dt.
struct SecondStage<'a, const N: usize> {
    plant: &'a HydraulicArm<PlanarArm<f64, N>, N>,
    tau2: Sinusoid<N>,
    d2: Vec<[f64; N]>,
    err: Vec<[f64; N]>,
}

impl<S, const N: usize> Hooks<S, N> for SecondStage<'_, N> {
    fn observe(
        &mut self,
        _k: u64,
        t: f64,
        x: &ArmState<N>,
        cmd: &Command<f64, N, Diagnostics<f64, N>>,
        _s: &S,
    ) {
        let d = &cmd.telemetry;
        let ddq = self.plant.acceleration(t, x);
        let e = d.alpha2_dot_slope.component_mul(&(d.ddq_hat - ddq));
        let tau2 = self.tau2.value(t);
        self.err.push(core::array::from_fn(|i| e[i]));
        self.d2.push(core::array::from_fn(|i| tau2[i] + e[i]));
    }
}

/// What (52) needs from a run, per joint.
struct SecondStageJoint {
    /// sup |ḋ2| over t ≥ 1 s.
    delta3: f64,
    /// sup |d̈2| over t ≥ 1 s.
    delta4: f64,
    /// The same from the second sample on.
    delta3_whole_run: f64,
    delta4_whole_run: f64,
    /// RMS and max of e_α over the run.
    err_rms: f64,
    err_max: f64,
}

type SecondStageStats = Vec<SecondStageJoint>;

/// Runs PPF-RISE-NN on `setup` and returns the (52) statistics of d2.
fn second_stage<const N: usize>(setup: &Setup<N>) -> SecondStageStats {
    let (controller, envelope) = setup.controller_and_envelope(Variant::PpfRiseNn);
    let mut rec = SecondStage {
        plant: &setup.plant,
        tau2: setup.plant.disturbance.tau2,
        d2: Vec::with_capacity(setup.sim.intervals() as usize + 1),
        err: Vec::with_capacity(setup.sim.intervals() as usize + 1),
    };
    let l = setup.closed_loop(&envelope, Method::Rk4);
    let _ = simulate_with(&l, &controller, &mut rec, None);
    let h = setup.sim.ts_s;
    (0..N)
        .map(|i| {
            // The first second (the estimator's and the initial error's
            // start-up, where differences of a discrete start are no
            // derivative) is reported separately.
            let from = ((1.0 / h).round() as usize).min(rec.d2.len());
            let sup = |d: &[[f64; N]]| {
                d.windows(3).fold((0.0f64, 0.0f64), |(d1, d2), w| {
                    let (a, b, c) = (w[0][i], w[1][i], w[2][i]);
                    (
                        d1.max(((c - a) / (2.0 * h)).abs()),
                        d2.max(((c - 2.0 * b + a) / (h * h)).abs()),
                    )
                })
            };
            let (d1, d2) = sup(&rec.d2[from.saturating_sub(1)..]);
            let (w1, w2) = sup(rec.d2.get(1..).unwrap_or(&[]));
            let n = rec.err.len().max(1) as f64;
            let rms = (rec.err.iter().map(|e| e[i] * e[i]).sum::<f64>() / n).sqrt();
            let max = rec.err.iter().map(|e| e[i].abs()).fold(0.0, f64::max);
            SecondStageJoint {
                delta3: d1,
                delta4: d2,
                delta3_whole_run: w1,
                delta4_whole_run: w2,
                err_rms: rms,
                err_max: max,
            }
        })
        .collect()
}

/// Runs `setup` with gains (kr1, β1, β2) replaced: the valve check.
fn valve_check<const N: usize>(
    setup: &Setup<N>,
    kr1: &[f64],
    beta1: &[f64],
    beta2: &[f64],
) -> ValveCheck {
    let mut s = *setup;
    for i in 0..N {
        s.controller.gains.kr1[i] = kr1[i];
        s.controller.gains.beta1[i] = beta1[i];
        s.controller.gains.beta2[i] = beta2[i];
    }
    let lim = s.controller.valve_limit_v;
    let (out, finite) = match crate::study::run_setup(&s, Variant::PpfRiseNn, Method::Rk4, None) {
        Ok(r) => (r.output, true),
        Err(f) => (f.partial, false),
    };
    let m = &out.metrics;
    ValveCheck {
        finite,
        max_abs_u: m.iter().map(|j| j.max_abs_u).collect(),
        limit_v: lim.iter().copied().collect(),
        saturated_s: m.iter().map(|j| j.saturated_s).collect(),
        late_rms_e: m.iter().map(|j| j.rms_e_late).collect(),
        max_envelope_use: m.iter().map(|j| j.max_envelope_use).collect(),
    }
}

/// Checks a validated setup (see the module docs).
pub fn check_setup<const N: usize>(
    name: &str,
    setup: &Setup<N>,
    opts: &CheckOptions,
) -> GainReport {
    let g = &setup.controller.gains;
    let ppf: &PpfConfig<f64, N> = &setup.controller.ppf;
    let hyd = &setup.controller.hydraulics;
    let m = opts.envelope_margin.clamp(1e-12, 1.0 - 1e-12);
    let samples = opts.samples.max(2);
    let traj = &setup.trajectory;
    let (traj_lo, traj_hi) = traj.range();
    let duration = setup.sim.duration_s;
    let times = || (0..samples).map(move |k| duration * k as f64 / (samples - 1) as f64);
    let factor: Vec<f64> = (0..N)
        .map(|i| 0.5 * (1.0 / ppf.delta_low[i] + 1.0 / ppf.delta_up[i]))
        .collect();

    // Range of p = ρ Ja per joint, jointly over μ and the q the envelope allows.
    let mut p_lo = [f64::INFINITY; N];
    let mut p_hi = [f64::NEG_INFINITY; N];
    const MU_GRID: usize = 64;
    const Q_GRID: usize = 128;
    for k in 0..=MU_GRID {
        let mu = ppf.mu_inf * (ppf.mu0 / ppf.mu_inf).powf(k as f64 / MU_GRID as f64);
        for i in 0..N {
            let (lo, up) = (ppf.delta_low[i], ppf.delta_up[i]);
            let (rmin, rmax) = rho_range(lo, up, mu, m);
            let (qa, qb) = (traj_lo[i] - lo * mu, traj_hi[i] + up * mu);
            for j in 0..=Q_GRID {
                let mut q = traj.offset;
                q[i] = qa + (qb - qa) * j as f64 / Q_GRID as f64;
                let ja = hyd.jacobian(&q)[i];
                for p in [rmin * ja, rmax * ja] {
                    p_lo[i] = p_lo[i].min(p);
                    p_hi[i] = p_hi[i].max(p);
                }
            }
        }
    }

    // Lemma 2: ς5 ≥ Γ max ‖h‖², and the saturation route's ς4.
    let rbf = &setup.controller.rbf;
    let net = rbf
        .build()
        .unwrap_or_else(|e| unreachable!("validated setup: {e}"));
    let mut h2 = [0.0f64; N];
    let mut rho_h2 = [0.0f64; N];
    let mut dnorm = [0.0f64; N];
    for t in times() {
        let r = traj.reference(t);
        let a = net.activations(&r.q, &r.dq, &r.ddq, &r.dddq);
        for i in 0..N {
            let (hn2, hdh) = (
                a.h.column(i).norm_squared(),
                a.h.column(i).dot(&a.dh.column(i)),
            );
            h2[i] = h2[i].max(hn2);
            let (r0, dr0, _) = rho0_at(ppf.mu0, ppf.mu_inf, ppf.kappa, factor[i], t);
            rho_h2[i] = rho_h2[i].max(r0 * hn2);
            let hn = hn2.sqrt();
            let d = dr0 * hn + if hn > 0.0 { r0 * hdh / hn } else { 0.0 };
            dnorm[i] = dnorm[i].max(d.abs());
        }
    }
    let lemma2: Vec<Lemma2Joint> = (0..N)
        .map(|i| Lemma2Joint {
            joint: i + 1,
            gamma: rbf.gamma[i],
            max_h_norm_sq: h2[i],
            varsigma5: rbf.gamma[i] * h2[i],
            varsigma5_with_rho: rbf.gamma[i] * rho_h2[i],
            saturation_varsigma4: rbf.w_dot_max[i] * dnorm[i],
            basis: Basis::LowerBound,
        })
        .collect();

    // Step-1 margin and the suprema of (51) over the run.
    let (mut j_true, mut j_nom) = (0.0f64, 0.0f64);
    // min over t of λ_min(K^½ M⁻¹ K^½), true and nominal M.
    let k_sqrt = SMatrix::<f64, N, N>::from_diagonal(&(g.ks + g.kr1).map(f64::sqrt));
    let modal = |m: SMatrix<f64, N, N>| -> f64 {
        m.cholesky()
            .map_or(0.0, |ch| min_eigenvalue(k_sqrt * ch.inverse() * k_sqrt))
    };
    let (mut modal_true, mut modal_nom) = (f64::INFINITY, f64::INFINITY);
    let tau1 = &setup.plant.disturbance.tau1;
    let learn: Vec<bool> = (0..N)
        .map(|i| {
            learnable(
                tau1.amplitude[i],
                tau1.omega_rad_s[i],
                traj.amplitude[i],
                traj.omega_rad_s[i],
            )
        })
        .collect();
    let mut vs1 = [0.0f64; N];
    let mut vs3 = [0.0f64; N];
    for t in times() {
        let qd = traj.value(t);
        let (m_true, m_nom) = (
            setup.plant.arm.mass_matrix(&qd),
            setup.nominal.mass_matrix(&qd),
        );
        j_true = j_true.max(max_eigenvalue(m_true));
        j_nom = j_nom.max(max_eigenvalue(m_nom));
        modal_true = modal_true.min(modal(m_true));
        modal_nom = modal_nom.min(modal(m_nom));
        for i in 0..N {
            if learn[i] {
                continue;
            }
            // ε = the sinusoid of τ1 (its offset is learnable), and ρ0 ε's
            // first two derivatives: N_d = d(ρε)/dt and Ṅ_d (43).
            let (a, w, ph) = (tau1.amplitude[i], tau1.omega_rad_s[i], tau1.phase_rad[i]);
            let (s, c) = (w * t + ph).sin_cos();
            let (e, de, dde) = (a * s, a * w * c, -a * w * w * s);
            let (r0, dr0, ddr0) = rho0_at(ppf.mu0, ppf.mu_inf, ppf.kappa, factor[i], t);
            vs1[i] = vs1[i].max((dr0 * e + r0 * de).abs());
            vs3[i] = vs3[i].max((ddr0 * e + 2.0 * dr0 * de + r0 * dde).abs());
        }
    }
    let k_sum = (0..N)
        .map(|i| g.ks[i] + g.kr1[i])
        .fold(f64::INFINITY, f64::min);
    let rate = (0..N)
        .map(|i| g.k1[i] * g.k2[i] / (g.k1[i] + g.k2[i]))
        .fold(0.0, f64::max);
    let margin_true = modal_true / rate;
    let step1 = Step1Margin {
        j_true,
        j_nominal: j_nom,
        ks_plus_kr1: k_sum,
        rate_factor: rate,
        margin_true,
        margin_nominal: modal_nom / rate,
        holds: margin_true > 1.0,
        basis: Basis::Certain,
    };

    // Λ: feasibility over weights, with ϖ = ς5.
    let lambda: Vec<LambdaJoint> = (0..N)
        .map(|i| {
            let bg = BlockGains {
                k1: g.k1[i],
                k2: g.k2[i],
                kr1: g.kr1[i],
                k3: g.k3[i],
                kr2: g.kr2[i],
            };
            let varpi = lemma2[i].varsigma5;
            let range = (p_lo[i], p_hi[i]);
            let weights = lambda_weights(&bg, varpi, range, j_true);
            let limit = bg.k2 * bg.k2 * bg.kr1;
            let unit = [p_lo[i], p_hi[i]]
                .iter()
                .map(|&p| min_eigenvalue(bg.block(0.0, p, [1.0; 5])))
                .fold(f64::INFINITY, f64::min);
            LambdaJoint {
                joint: i + 1,
                rho_ja_min: p_lo[i],
                rho_ja_max: p_hi[i],
                varpi,
                varpi_limit: limit,
                weights,
                weighted_margin: weights.map(|w| bg.margin(varpi, range, w, j_true)),
                unit_weight_min_eigenvalue: unit,
                holds: weights.is_some(),
                holds_with_rho: lemma2[i].varsigma5_with_rho < limit,
                basis: Basis::LowerBound,
            }
        })
        .collect();

    let ratio = |have: f64, need: f64| (need > 0.0).then(|| have / need);
    let condition_51: Vec<Condition51> = (0..N)
        .map(|i| {
            let required = vs1[i] + vs3[i] / g.k2[i];
            Condition51 {
                joint: i + 1,
                beta1: g.beta1[i],
                tau1_learnable: learn[i],
                varsigma1: vs1[i],
                varsigma3: vs3[i],
                required_at_least: required,
                required_saturation_route: required + lemma2[i].saturation_varsigma4 / g.k2[i],
                ratio: ratio(g.beta1[i], required),
                holds: g.beta1[i] > required,
                basis: Basis::LowerBound,
            }
        })
        .collect();

    let tau2 = &setup.plant.disturbance.tau2;
    let stage = opts.simulate.then(|| second_stage(setup));
    let condition_52: Vec<Condition52> = (0..N)
        .map(|i| {
            let (a, w) = (tau2.amplitude[i].abs(), tau2.omega_rad_s[i].abs());
            let (d3t, d4t) = (a * w, a * w * w);
            let (d3, d4, whole, rms, max, basis) = match stage.as_ref().and_then(|st| st.get(i)) {
                Some(st) => (
                    st.delta3,
                    st.delta4,
                    Some((st.delta3_whole_run, st.delta4_whole_run)),
                    Some(st.err_rms),
                    Some(st.err_max),
                    Basis::Estimate,
                ),
                None => (d3t, d4t, None, None, None, Basis::LowerBound),
            };
            let required = d3 + d4 / g.k3[i];
            Condition52 {
                joint: i + 1,
                beta2: g.beta2[i],
                delta3_tau2: d3t,
                delta4_tau2: d4t,
                alpha2_dot_err_rms: rms,
                alpha2_dot_err_max: max,
                delta3: d3,
                delta4: d4,
                whole_run: whole,
                required,
                ratio: ratio(g.beta2[i], required),
                holds: g.beta2[i] > required,
                basis,
            }
        })
        .collect();

    let e0 = setup.x0.q - traj.value(0.0);
    let remark1: Vec<Remark1Joint> = (0..N)
        .map(|i| {
            let bounds = (-ppf.delta_low[i] * ppf.mu0, ppf.delta_up[i] * ppf.mu0);
            let envelope_use = if e0[i] >= 0.0 {
                e0[i] / bounds.1
            } else {
                e0[i] / bounds.0
            };
            Remark1Joint {
                joint: i + 1,
                e0: e0[i],
                bounds,
                envelope_use,
                holds: envelope_use < 1.0,
            }
        })
        .collect();

    let sums: Vec<f64> = factor.iter().map(|f| 2.0 * f).collect();
    let spread = sums.iter().copied().fold(0.0, f64::max)
        / sums.iter().copied().fold(f64::INFINITY, f64::min)
        - 1.0;
    let rho_multiple_of_identity = Commutation {
        spread,
        holds: spread.abs() <= 1e-12,
    };

    // Gains that satisfy the computable conditions, 10 % (Λ, step 1: 50 %) above.
    let mut notes = Vec::new();
    let mut kr1: Vec<f64> = g.kr1.iter().copied().collect();
    for (i, l) in lambda.iter().enumerate() {
        if !l.holds {
            kr1[i] = 1.5 * l.varpi / (g.k2[i] * g.k2[i]);
            notes.push(format!(
                "joint {}: kr1 {:.4e} → {:.4e} so that ϖ = ς5 < k2² kr1 (Λ)",
                i + 1,
                g.kr1[i],
                kr1[i]
            ));
        }
    }
    if !step1.holds {
        let scale = 1.5 / step1.margin_true;
        for (i, k) in kr1.iter_mut().enumerate() {
            let need = (g.ks[i] + g.kr1[i]) * scale - g.ks[i];
            if need > *k {
                notes.push(format!(
                    "joint {}: kr1 {:.4e} → {:.4e} for a step-1 margin of 1.5",
                    i + 1,
                    *k,
                    need
                ));
                *k = need;
            }
        }
    }
    let raise = |have: f64, need: f64| if have > need { have } else { 1.1 * need };
    let beta1: Vec<f64> = condition_51
        .iter()
        .map(|c| raise(c.beta1, c.required_at_least))
        .collect();
    let beta2: Vec<f64> = condition_52
        .iter()
        .map(|c| raise(c.beta2, c.required))
        .collect();
    for (i, c) in condition_51.iter().enumerate() {
        if !c.holds {
            notes.push(format!(
                "joint {}: β1 {:.4e} → {:.4e} (1.1 × the lower bound of (51))",
                i + 1,
                c.beta1,
                beta1[i]
            ));
        }
    }
    for (i, c) in condition_52.iter().enumerate() {
        if !c.holds {
            notes.push(format!(
                "joint {}: β2 {:.4e} → {:.4e} (1.1 × the {} of (52))",
                i + 1,
                c.beta2,
                beta2[i],
                c.basis.label()
            ));
        }
    }
    let changed = !notes.is_empty();
    let valve = (opts.simulate && changed).then(|| valve_check(setup, &kr1, &beta1, &beta2));
    let suggestion = Suggestion {
        kr1,
        beta1,
        beta2,
        notes,
        valve,
    };

    let all_hold = lambda.iter().all(|l| l.holds)
        && step1.holds
        && condition_51.iter().all(|c| c.holds)
        && condition_52.iter().all(|c| c.holds)
        && remark1.iter().all(|r| r.holds)
        && rho_multiple_of_identity.holds;
    GainReport {
        scenario: name.to_string(),
        options: *opts,
        estimator: match setup.controller.acceleration {
            // The simulator's oracle is the core's measured acceleration.
            hydro_core::AccelerationEstimator::Measured => "oracle".to_string(),
            a => a.name().to_string(),
        },
        all_hold,
        lambda,
        lemma2,
        step1,
        condition_51,
        condition_52,
        remark1,
        rho_multiple_of_identity,
        suggestion,
    }
}

/// Validates `scenario` and checks its gains (any supported joint count).
///
/// # Errors
/// The scenario's validation error.
///
/// ```
/// use hydro_sim::{gains::{check_scenario, CheckOptions}, scenario::Scenario};
/// let opts = CheckOptions { simulate: false, ..CheckOptions::default() };
/// let r = check_scenario(&Scenario::paper(), &opts)?;
/// // The paper's gains: step-1 margin about 3 (SPEC.md 2.7a) ...
/// assert!((r.step1.margin_true - 3.0).abs() < 0.1);
/// // ... Λ feasible with Lyapunov weights (ϖ = ς5 ≈ 126 < k2² kr1 = 1e4) ...
/// assert!(r.lambda[0].holds && (r.lemma2[0].varsigma5 - 126.0).abs() < 5.0);
/// // ... but β2 is far below what τ2 alone needs in (52).
/// assert!(!r.condition_52[0].holds && !r.all_hold);
/// # Ok::<(), hydro_sim::scenario::ScenarioError>(())
/// ```
pub fn check_scenario(
    scenario: &Scenario,
    opts: &CheckOptions,
) -> Result<GainReport, ScenarioError> {
    if !(opts.envelope_margin > 0.0 && opts.envelope_margin < 1.0) {
        return Err(ScenarioError {
            file: None,
            field: "options.envelope_margin".into(),
            reason: "must lie in (0, 1)".into(),
        });
    }
    let opts = CheckOptions {
        samples: opts.samples.clamp(2, 1_000_000),
        ..*opts
    };
    crate::with_joints!(scenario.joints(), N => {
        check_setup(scenario.name(), &scenario.build::<N>()?, &opts)
    })
}

impl GainReport {
    /// One line per failed condition (empty if all hold), for warnings.
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        let joints = |v: Vec<usize>| {
            v.iter()
                .map(|j| j.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let bad: Vec<&LambdaJoint> = self.lambda.iter().filter(|l| !l.holds).collect();
        if !bad.is_empty() {
            out.push(format!(
                "Λ of (58): no Lyapunov weights make it positive definite on joint(s) {} (ϖ ≥ ς5 ≥ k2² kr1; certain)",
                joints(bad.iter().map(|l| l.joint).collect()),
            ));
        }
        if !self.step1.holds {
            out.push(format!(
                "step-1 margin λ_min(K^½ M⁻¹ K^½)/(k1k2/(k1+k2)) = {:.3} ≤ 1 with the true M (SPEC.md 2.7a; certain)",
                self.step1.margin_true
            ));
        }
        let b51: Vec<&Condition51> = self.condition_51.iter().filter(|c| !c.holds).collect();
        if !b51.is_empty() {
            out.push(format!(
                "(51): β1 below the τ1 part of ς1 + ς3/k2 on joint(s) {} (β1/required ≥ {:.2e}; a lower bound, so certain)",
                joints(b51.iter().map(|c| c.joint).collect()),
                b51.iter().filter_map(|c| c.ratio).fold(f64::INFINITY, f64::min)
            ));
        }
        let b52: Vec<&Condition52> = self.condition_52.iter().filter(|c| !c.holds).collect();
        if !b52.is_empty() {
            out.push(format!(
                "(52): β2 below δ3 + δ4/k3 on joint(s) {} (β2/required ≥ {:.2e}; {})",
                joints(b52.iter().map(|c| c.joint).collect()),
                b52.iter()
                    .filter_map(|c| c.ratio)
                    .fold(f64::INFINITY, f64::min),
                match b52.first().map(|c| c.basis) {
                    Some(Basis::Estimate) => "τ2 and the α̇2 error, estimated along a run",
                    _ => "τ2 alone, certain",
                }
            ));
        }
        let r1: Vec<&Remark1Joint> = self.remark1.iter().filter(|r| !r.holds).collect();
        if !r1.is_empty() {
            out.push(format!(
                "Remark 1: e(0) outside the envelope on joint(s) {}",
                joints(r1.iter().map(|r| r.joint).collect())
            ));
        }
        if !self.rho_multiple_of_identity.holds {
            out.push(format!(
                "ρ is not a multiple of I at e = 0 (1/δ + 1/δ̄ differ by {:.1} %): (23)–(25) do not cover it",
                100.0 * self.rho_multiple_of_identity.spread
            ));
        }
        out
    }

    /// The report as a human-readable table.
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let yes = |b: bool| if b { "holds" } else { "FAILS" };
        let _ = writeln!(
            s,
            "Theorem's conditions for `{}` (envelope margin m = {}; acceleration estimator `{}`; sufficient conditions; derivation: docs/gain-conditions.md)",
            self.scenario, self.options.envelope_margin, self.estimator
        );
        let _ = writeln!(
            s,
            "\nΛ of (58) positive definite for some Lyapunov weights (z1, z2, r1, z3, r2) over ρ·Ja, with ϖ = ς5 [lower bound: exactly when ϖ < k2² kr1, and ϖ ≥ ς5]:"
        );
        for l in &self.lambda {
            let w = l.weights.map_or_else(
                || "none exist".to_string(),
                |w| {
                    format!(
                        "w = ({})",
                        w.iter()
                            .map(|x| format!("{x:.3e}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                },
            );
            let _ = writeln!(
                s,
                "  joint {}: ρJa in [{:.4e}, {:.4e}], ϖ = {:.4e} vs k2² kr1 = {:.4e}: {}, weighted margin {} — {}; with the ρ of N_B1: {} (unit weights, ϖ = 0: λ_min = {:.3e}, unit-dependent)",
                l.joint,
                l.rho_ja_min,
                l.rho_ja_max,
                l.varpi,
                l.varpi_limit,
                w,
                l.weighted_margin
                    .map_or_else(|| "–".to_string(), |m| format!("{m:.3e} 1/s")),
                yes(l.holds),
                if l.holds_with_rho { "holds" } else { "FAILS" },
                l.unit_weight_min_eigenvalue
            );
        }
        let _ = writeln!(s, "\nLemma 2: ϖ > ς5 ≥ Γ max‖h‖² [lower bound]:");
        for l in &self.lemma2 {
            let _ = writeln!(
                s,
                "  joint {}: Γ = {:.4e}, max‖h‖² = {:.4}, ς5 ≥ {:.4e} (SPEC.md 2.7; {:.4e} with the ρ of N_B1 = ρ Δ̃_dW); on the rate-saturation route ς4 ≥ {:.4e} instead",
                l.joint, l.gamma, l.max_h_norm_sq, l.varsigma5, l.varsigma5_with_rho, l.saturation_varsigma4
            );
        }
        let st = &self.step1;
        let _ = writeln!(
            s,
            "\nstep-1 margin (SPEC.md 2.7a) [certain]: λ_min(K^½ M⁻¹ K^½) / {1:.4} (min K = {0:.4}): {2:.3} with the true M (λmax M = {3:.4} kg·m²), {4:.3} with M0 (λmax = {5:.4}) — {6}",
            st.ks_plus_kr1, st.rate_factor, st.margin_true, st.j_true, st.margin_nominal, st.j_nominal, yes(st.holds)
        );
        let _ = writeln!(
            s,
            "\n(51) β1 > ς1 + ς3/k2, ς1 ≥ sup|d(ρ0 ε)/dt|, ς3 ≥ sup|d²(ρ0 ε)/dt²|, ε = the part of τ1 not a function of χ [lower bound: ς2, ς4 need the ideal weights]:"
        );
        for c in &self.condition_51 {
            let _ = writeln!(
                s,
                "  joint {}: τ1 {}; β1 = {:.4e}, ς1 = {:.4e}, ς3 = {:.4e}, required ≥ {:.4e} ({:.4e} on the saturation route), ratio {} — {}",
                c.joint,
                if c.tau1_learnable { "is a function of χ (learnable, not in ε)" } else { "is not a function of χ (in ε)" },
                c.beta1, c.varsigma1, c.varsigma3, c.required_at_least, c.required_saturation_route, ratio_text(c.ratio), yes(c.holds)
            );
        }
        let _ = writeln!(
            s,
            "\n(52) β2 > δ3 + δ4/k3, δ3 ≥ sup|ḋ2|, δ4 ≥ sup|d̈2|, d2 = τ2 + α̇2 error of `{}`:",
            self.estimator
        );
        for c in &self.condition_52 {
            let err = match (c.alpha2_dot_err_rms, c.alpha2_dot_err_max) {
                (Some(r), Some(m)) => format!("α̇2 error RMS {r:.3e}, max {m:.3e}; "),
                _ => "α̇2 error not simulated; ".to_string(),
            };
            let _ = writeln!(
                s,
                "  joint {}: τ2 alone δ3 = {:.4e}, δ4 = {:.4e} [certain]; {}δ3 = {:.4e}, δ4 = {:.4e} [{}{}]; β2 = {:.4e}, required {:.4e}, ratio {} — {}",
                c.joint, c.delta3_tau2, c.delta4_tau2, err, c.delta3, c.delta4, c.basis.label(),
                c.whole_run.map_or_else(String::new, |(a, b)| format!(", t ≥ 1 s; from t = 0: {a:.3e}, {b:.3e}")),
                c.beta2, c.required, ratio_text(c.ratio), yes(c.holds)
            );
        }
        let _ = writeln!(s, "\nRemark 1 (−δμ0 < e(0) < δ̄μ0) [certain]:");
        for r in &self.remark1 {
            let _ = writeln!(
                s,
                "  joint {}: e(0) = {:.4e} in ({:.4}, {:.4}), use {:.3} — {}",
                r.joint,
                r.e0,
                r.bounds.0,
                r.bounds.1,
                r.envelope_use,
                yes(r.holds)
            );
        }
        let _ = writeln!(
            s,
            "\nρ a multiple of I at e = 0 (for (23)–(25)) [certain]: spread of 1/δ + 1/δ̄ = {:.3e} — {}",
            self.rho_multiple_of_identity.spread,
            yes(self.rho_multiple_of_identity.holds)
        );
        let sg = &self.suggestion;
        if sg.notes.is_empty() {
            let _ = writeln!(s, "\nsuggested gains: none needed");
        } else {
            let _ = writeln!(s, "\nsuggested gains (the computable conditions with a margin; (51) is a lower bound):");
            for n in &sg.notes {
                let _ = writeln!(s, "  - {n}");
            }
            match &sg.valve {
                Some(v) => {
                    let _ = writeln!(
                        s,
                        "  run with them: finite {}, max|u| {} V of {} V, saturated {} s, late RMS e {} rad, max envelope use {}",
                        v.finite,
                        join(&v.max_abs_u, 3),
                        join(&v.limit_v, 1),
                        join(&v.saturated_s, 3),
                        join(&v.late_rms_e, 3),
                        join(&v.max_envelope_use, 3),
                    );
                }
                None => {
                    let _ = writeln!(s, "  (not simulated)");
                }
            }
        }
        let _ = writeln!(
            s,
            "\nall conditions: {}",
            if self.all_hold {
                "hold"
            } else {
                "do NOT all hold (the Theorem's guarantee does not apply; the run may still work)"
            }
        );
        s
    }
}

fn ratio_text(r: Option<f64>) -> String {
    r.map_or_else(
        || "– (nothing required)".to_string(),
        |r| format!("{r:.3e}"),
    )
}

fn join(v: &[f64], p: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.p$e}"))
        .collect::<Vec<_>>()
        .join(" / ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rnd(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    const QUICK: CheckOptions = CheckOptions {
        envelope_margin: 0.05,
        samples: 1001,
        simulate: false,
    };

    /// −zᵀΛ_w z is the quadratic part of V̇ (57) with every Lyapunov term
    /// weighted: w_z1 z1ż1 + w_z2 z2ż2 + w_z3 z3ż3 + w_r1 r1ᵀMṙ1 (+ ½Ṁ) +
    /// w_r2 r2ṙ2, and ϖ‖z2‖² entering with the weight of r1 (P1's).
    #[test]
    fn lambda_block_matches_the_weighted_quadratic_form_of_57() {
        let (k1, k2, kr1, k3, kr2, varpi, p) = (5.0, 10.0, 100.0, 20.0, 55.0, 0.3, 1.7);
        let mut seed = 7u64;
        for _ in 0..200 {
            let w: [f64; 5] = core::array::from_fn(|_| 0.1 + 10.0 * rnd(&mut seed));
            let l = lambda_block(k1, k2, kr1, k3, kr2, varpi, p, w);
            assert_eq!(l, l.transpose());
            let z: [f64; 5] = core::array::from_fn(|_| rnd(&mut seed) - 0.5);
            let [z1, z2, r1, z3, r2] = z;
            let [wa, wb, wr, wz, wq] = w;
            let form = wa * (z1 * z2 - k1 * z1 * z1)
                + wb * (z2 * r1 - k2 * z2 * z2)
                + wz * (z3 * r2 - k3 * z3 * z3)
                + wr * (-kr1 * r1 * r1 + r1 * p * r2 - r1 * p * k3 * z3 + varpi * z2 * z2)
                - wq * kr2 * r2 * r2;
            let zv = hydro_core::na::Vector5::from(z);
            let have = -(zv.transpose() * l * zv)[0];
            assert!((have - form).abs() < 1e-12, "have {have} want {form}");
        }
        // Unit weights are the paper's (58).
        let l = lambda_block(k1, k2, kr1, k3, kr2, 0.0, p, [1.0; 5]);
        assert_eq!(
            (l[(1, 1)], l[(2, 3)], l[(2, 4)]),
            (k2, p * k3 / 2.0, -p / 2.0)
        );
    }

    #[test]
    fn min_eigenvalue_is_concave_in_rho_ja() {
        let w = [0.3, 2.0, 1.0, 40.0, 3.0];
        let f = |p: f64| min_eigenvalue(lambda_block(5.0, 10.0, 100.0, 20.0, 55.0, 0.0, p, w));
        for k in -50..50 {
            let (a, b) = (k as f64 * 0.3, k as f64 * 0.3 + 0.6);
            let mid = f(0.5 * (a + b));
            assert!(mid >= 0.5 * (f(a) + f(b)) - 1e-9, "not concave at {a}..{b}");
        }
    }

    /// Weights exist iff ϖ < k2² kr1, whatever the range of ρ Ja: found and
    /// verified below the limit; above it the z1–z2–r1 principal block is
    /// indefinite for every weight tried.
    #[test]
    fn lambda_is_feasible_exactly_below_the_varpi_limit() {
        let mut seed = 3u64;
        for _ in 0..40 {
            let g = BlockGains {
                k1: 0.5 + 20.0 * rnd(&mut seed),
                k2: 0.5 + 20.0 * rnd(&mut seed),
                kr1: 10f64.powf(-1.0 + 5.0 * rnd(&mut seed)),
                k3: 0.5 + 50.0 * rnd(&mut seed),
                kr2: 0.5 + 80.0 * rnd(&mut seed),
            };
            let limit = g.k2 * g.k2 * g.kr1;
            let p = (0.1 * rnd(&mut seed), 10f64.powf(3.0 * rnd(&mut seed)));
            let w = lambda_weights(&g, 0.9 * limit, p, 1.0).expect("feasible below the limit");
            assert!(w.iter().all(|&x| x > 0.0));
            for pp in [p.0, p.1, 0.5 * (p.0 + p.1)] {
                assert!(
                    min_eigenvalue(g.block(0.9 * limit, pp, w)) > 0.0,
                    "{g:?} {p:?}"
                );
            }
            assert!(lambda_weights(&g, 1.01 * limit, p, 1.0).is_none());
            for _ in 0..200 {
                let w: [f64; 5] = core::array::from_fn(|_| 10f64.powf(12.0 * rnd(&mut seed) - 6.0));
                let full = g.block(1.01 * limit, p.1, w);
                let upper = full.fixed_view::<3, 3>(0, 0).into_owned();
                assert!(min_eigenvalue(upper) <= 0.0);
            }
        }
    }

    #[test]
    fn rho_range_matches_property_3() {
        let (min, max) = rho_range(0.2, 0.2, 0.05, 0.05);
        assert!((min - 100.0).abs() < 1e-12, "{min}");
        // λ = 0.19: (1/0.39 + 1/0.01)/(2·0.05)
        assert!((max - (1.0 / 0.39 + 100.0) / 0.1).abs() < 1e-9, "{max}");
    }

    /// The scenario with every quantity that carries a force written in
    /// units of 1/c N (c = 1e6: μN): the same physical system.
    fn in_force_units(s: &Scenario, c: f64) -> Scenario {
        let mut s = s.clone();
        let f = s.config_mut::<2>().unwrap();
        let a = &mut f.arm;
        a.mass_kg *= c; // kg = N·s²/m
        a.inertia_kgm2 *= c;
        a.payload_kg *= c;
        a.friction.alpha1 *= c; // N·m
        a.friction.alpha2 *= c;
        a.friction.alpha3 *= c;
        let h = &mut f.hydraulics;
        h.supply.bulk_modulus_pa *= c; // N/m²
        h.supply.supply_pressure_pa *= c;
        h.supply.return_pressure_pa *= c;
        for j in &mut h.joints {
            j.leakage /= c; // m⁵/(N·s)
            j.valve_gain /= c.sqrt(); // m³/(s·V·√Pa)
        }
        let g = &mut f.gains;
        for v in [&mut g.ks, &mut g.kr1, &mut g.beta1, &mut g.beta2] {
            *v *= c;
        }
        let r = &mut f.rbf;
        for v in [&mut r.gamma, &mut r.w_min, &mut r.w_max, &mut r.w_dot_max] {
            *v *= c;
        }
        for d in [&mut f.disturbance.tau1, &mut f.disturbance.tau2] {
            d.amplitude *= c;
            d.offset *= c;
        }
        f.initial.p2_pa *= c;
        let p = &mut f.physics;
        for v in [&mut p.atmospheric_pa, &mut p.vapour_pressure_pa]
            .into_iter()
            .flatten()
        {
            *v *= c; // N/m²
        }
        for v in [&mut p.relief_pa, &mut p.stop_stiffness, &mut p.stop_damping]
            .into_iter()
            .flatten()
        {
            *v *= c; // N/m², N/m, N·s/m
        }
        s
    }

    fn verdicts(r: &GainReport) -> Vec<bool> {
        let mut v: Vec<bool> = r.lambda.iter().map(|l| l.holds).collect();
        v.push(r.step1.holds);
        v.extend(r.condition_51.iter().map(|c| c.holds));
        v.extend(r.condition_52.iter().map(|c| c.holds));
        v.push(r.all_hold);
        v
    }

    /// Written in μN or kN, the scenario is the same closed loop (checked:
    /// the same error to 1e-6) and the checker gives the same verdicts and
    /// ratios; the first version's unit-weight test changes sign.
    #[test]
    fn verdicts_do_not_depend_on_the_units() {
        let base = Scenario::paper();
        let r0 = check_scenario(&base, &QUICK).unwrap();
        let run0 =
            crate::study::run_scenario(&base, Variant::PpfRiseNn, Method::Rk4, None).unwrap();
        let mut short = base.clone();
        short.sim_mut().duration_s = 2.0;
        // A stronger gain set that passes more conditions, to compare
        // verdicts of both signs.
        let mut strong = base.clone();
        strong.set("gains.beta1", [2e4, 1.0]).unwrap();
        strong.set("gains.beta2", [2e4, 2e4]).unwrap();
        let s0 = check_scenario(&strong, &QUICK).unwrap();
        for c in [1e6, 1e-3] {
            let scaled = in_force_units(&base, c);
            let run =
                crate::study::run_scenario(&scaled, Variant::PpfRiseNn, Method::Rk4, None).unwrap();
            for (a, b) in run0.output.metrics.iter().zip(&run.output.metrics) {
                let rel = (a.rms_e_late - b.rms_e_late).abs() / a.rms_e_late;
                assert!(rel < 1e-6, "c = {c}: not the same system ({rel:e})");
            }
            let r = check_scenario(&scaled, &QUICK).unwrap();
            assert_eq!(verdicts(&r), verdicts(&r0), "c = {c}");
            let rs = check_scenario(&in_force_units(&strong, c), &QUICK).unwrap();
            assert_eq!(verdicts(&rs), verdicts(&s0), "c = {c}");
            for (a, b) in r.condition_51.iter().zip(&r0.condition_51) {
                match (a.ratio, b.ratio) {
                    (Some(x), Some(y)) => assert!((x - y).abs() < 1e-9 * y),
                    (x, y) => assert_eq!(x, y),
                }
            }
            for (a, b) in r.lambda.iter().zip(&r0.lambda) {
                let rel = (a.varpi / a.varpi_limit) / (b.varpi / b.varpi_limit) - 1.0;
                assert!(rel.abs() < 1e-9);
                // The weighted margin is a decay rate (1/s): the same.
                let (ma, mb) = (a.weighted_margin.unwrap(), b.weighted_margin.unwrap());
                assert!((ma / mb - 1.0).abs() < 1e-3, "c = {c}: margin {ma} vs {mb}");
            }
        }
        // The unit-weight test of the first version: negative in N, positive in μN.
        let micro = check_scenario(&in_force_units(&base, 1e6), &QUICK).unwrap();
        assert!(r0.lambda.iter().all(|l| l.unit_weight_min_eigenvalue < 0.0));
        assert!(micro
            .lambda
            .iter()
            .all(|l| l.unit_weight_min_eigenvalue > 0.0));
        assert!(s0.condition_52.iter().all(|c| c.holds) && s0.condition_51[0].holds);
    }

    /// ϖ is Lemma 2's ς5 = Γ max‖h‖² (126 / 108 on the paper's network),
    /// not 0: with a network adapting fast enough that ς5 ≥ k2² kr1, Λ
    /// fails, where the first version (ϖ = 0) passed it at every weight.
    #[test]
    fn varpi_is_lemma2s_varsigma5() {
        let r = check_scenario(&Scenario::paper(), &QUICK).unwrap();
        assert!(
            (r.lemma2[0].varsigma5 - 126.0).abs() < 1.0,
            "{:?}",
            r.lemma2[0]
        );
        assert!(
            (r.lemma2[1].varsigma5 - 108.0).abs() < 1.0,
            "{:?}",
            r.lemma2[1]
        );
        assert_eq!(r.lambda[0].varpi, r.lemma2[0].varsigma5);
        let mut fast = Scenario::paper();
        fast.set("rbf.gamma", [3000.0, 25.0]).unwrap(); // ς5 ≈ 1.26e4 > k2² kr1 = 1e4
        let r = check_scenario(&fast, &QUICK).unwrap();
        assert!(!r.lambda[0].holds && r.lambda[1].holds);
        assert!(r.lambda[0].weights.is_none());
        // With ϖ = 0, as before, weights would exist.
        let g = BlockGains {
            k1: 5.0,
            k2: 10.0,
            kr1: 100.0,
            k3: 20.0,
            kr2: 8.0,
        };
        assert!(lambda_weights(
            &g,
            0.0,
            (r.lambda[0].rho_ja_min, r.lambda[0].rho_ja_max),
            10.0
        )
        .is_some());
        // And the suggestion raises kr1 above ϖ/k2².
        assert!(r.suggestion.kr1[0] > r.lambda[0].varpi / 100.0);
    }

    /// (51): ς1 bounds d(ρε)/dt, ς3 its second derivative, and only τ1 that
    /// is not a function of χ counts. With τ1 at 3 rad/s on joint 1 (not a
    /// multiple of 1.2), late ς1 ≈ ρ0 A ω, three times the first version's
    /// ρ0 A; on the paper's joint 2 (80 sin 2t, the trajectory's own
    /// frequency) nothing is required.
    #[test]
    fn condition_51_has_the_right_derivative_order_and_only_unlearnable_tau1() {
        let mut s = Scenario::paper();
        s.set("disturbance.tau1.omega_rad_s", [3.0, 2.0]).unwrap();
        s.sim_mut().duration_s = 20.0;
        let r = check_scenario(&s, &QUICK).unwrap();
        let c = &r.condition_51[0];
        assert!(!c.tau1_learnable);
        let rho_late = 5.0 / 0.05; // (1/0.2 + 1/0.2)/(2 μ∞)
        let want1 = rho_late * 150.0 * 3.0;
        // ρ̇0 adds at the start; late the sinusoid's own derivative dominates.
        assert!(
            c.varsigma1 >= want1 * (1.0 - 1e-3),
            "{} vs {want1}",
            c.varsigma1
        );
        assert!(c.varsigma1 < want1 * 1.6, "{} vs {want1}", c.varsigma1);
        assert!(c.varsigma3 >= rho_late * 150.0 * 9.0 * (1.0 - 1e-3));
        let paper = check_scenario(&Scenario::paper(), &QUICK).unwrap();
        assert!(paper.condition_51[1].tau1_learnable && paper.condition_51[1].varsigma1 == 0.0);
        assert!(!paper.condition_51[0].tau1_learnable);
        // τ1 of joint 1 at ω = 1: ς1 ≥ ρ0 A ω = 1.5e4, as the review found.
        assert!((paper.condition_51[0].varsigma1 - 1.5e4).abs() < 0.05 * 1.5e4);
        assert!(learnable(80.0, 2.0, 0.2, 2.0) && learnable(5.0, 2.4, 0.4, 1.2));
        assert!(!learnable(150.0, 1.0, 0.4, 1.2) && !learnable(1.0, 1.0, 0.0, 1.2));
        assert!(learnable(0.0, 1.0, 0.4, 1.2) && learnable(3.0, 0.0, 0.4, 1.2));
    }

    /// (52) includes the α̇2 error of the estimator: with the nominal model's
    /// it is about 40× / 14× τ2's δ3 on the paper scenario (after the first
    /// second), with the oracle exactly τ2's.
    #[test]
    fn condition_52_includes_the_alpha2_dot_error() {
        let full = CheckOptions {
            simulate: true,
            ..QUICK
        };
        let mut nominal = Scenario::paper();
        nominal.set_estimator("nominal").unwrap();
        let r = check_scenario(&nominal, &full).unwrap();
        for (c, at_least) in r.condition_52.iter().zip([30.0, 10.0]) {
            assert_eq!(c.basis, Basis::Estimate);
            assert!(c.delta3 > at_least * c.delta3_tau2, "{c:?}");
        }
        let mut oracle = Scenario::paper();
        oracle.set_estimator("oracle").unwrap();
        let r = check_scenario(&oracle, &full).unwrap();
        assert_eq!(r.estimator, "oracle");
        for c in &r.condition_52 {
            assert!(
                (c.delta3 - c.delta3_tau2).abs() < 1e-3 * c.delta3_tau2,
                "{c:?}"
            );
            assert_eq!(c.alpha2_dot_err_max, Some(0.0));
        }
        // Without the simulation only τ2 counts, labelled a lower bound.
        let r = check_scenario(&nominal, &QUICK).unwrap();
        assert!(r
            .condition_52
            .iter()
            .all(|c| c.basis == Basis::LowerBound && c.delta3 == c.delta3_tau2));
    }

    #[test]
    fn shipped_scenarios() {
        for s in [Scenario::paper(), Scenario::heavy(), Scenario::excavator()] {
            let r = check_scenario(&s, &QUICK).unwrap();
            println!("{}", r.to_text());
            // Validation guarantees Remark 1 and the shipped envelopes are symmetric.
            assert!(r.remark1.iter().all(|x| x.holds));
            assert!(r.rho_multiple_of_identity.holds);
            // Λ is feasible with weights on every shipped scenario.
            assert!(r
                .lambda
                .iter()
                .all(|l| l.holds && l.weighted_margin.unwrap() > 0.0));
            // The failures are reported, one line each.
            assert_eq!(r.all_hold, r.failures().is_empty());
            let json = serde_json::to_string(&r).unwrap();
            let back: GainReport = serde_json::from_str(&json).unwrap();
            assert_eq!(back.scenario, r.scenario);
        }
        // The numbers SPEC.md 2.7a and the scenario document give.
        let p = check_scenario(&Scenario::paper(), &QUICK).unwrap();
        assert!((p.step1.j_true - 10.1).abs() < 0.2, "{}", p.step1.j_true);
        assert!(
            (p.step1.margin_true - 3.0).abs() < 0.1,
            "{}",
            p.step1.margin_true
        );
        // (52) for the paper: δ3 = 2e4·0.5, δ4 = 2e4·0.25 on joint 1.
        let c = &p.condition_52[0];
        assert!((c.delta3_tau2 - 1e4).abs() < 1e-9 && (c.delta4_tau2 - 5e3).abs() < 1e-9);
        assert!(!c.holds && c.ratio.unwrap() < 1e-4);
    }

    #[test]
    fn options_are_checked() {
        let bad = CheckOptions {
            envelope_margin: 0.0,
            ..CheckOptions::default()
        };
        assert_eq!(
            check_scenario(&Scenario::paper(), &bad).unwrap_err().field,
            "options.envelope_margin"
        );
    }
}
