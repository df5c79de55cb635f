//! The Theorem's conditions for a scenario's gains (paper Section IV,
//! SPEC.md 2.7 and 2.7a): positive definiteness of Λ (58) over the range
//! of ρ Ja the envelope allows, the step-1 stability margin, the sign-gain
//! conditions (51)–(52) against the scenario's disturbances, and Remark 1.
//!
//! [`check_scenario`] returns a [`GainReport`] (serde-serialisable) saying
//! which condition holds and with what margin; `hydro check-gains` prints
//! it, and `hydro run` / `hydro paper` warn (on stderr, not an error) before
//! a run whose gains fail it. The conditions are *sufficient* conditions of
//! the Theorem: a gain set that fails them may still work in simulation
//! (the shipped scenarios do), and the report says so.
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | z = [z1; z2; r1; z3; r2] | the stacked errors of (42), 5n | mixed |
//! | Λ | the matrix of (57)–(58) | mixed |
//! | p_i = ρ_i J_ai | the only state-dependent entry of Λ | 1/rad · m (cylinder), 1/rad (rotary) |
//! | ϖ | the constant of Lemma 2 ((47), (51): ϖ > ς5), lost in the text extraction | 1/s |
//! | m | envelope margin: λ_i ∈ [−(1−m) δ_i, (1−m) δ̄_i] | 1 |
//! | ς1, ς3 | bounds of ‖N_d‖, ‖Ṅ_d‖ in (43) (here: the τ1 part) | ρ·N·m, ρ·N·m/s |
//! | δ3, δ4 | bounds of ‖τ̇2‖, ‖τ̈2‖ in (52) | N/s, N/s² |
//!
//! # Λ, derived from (57)
//! (57) as extracted reads
//!
//! ```text
//! V̇ = −z1ᵀk1z1 − z2ᵀk2z2 − z3ᵀk3z3 − r1ᵀkr1r1 − r2ᵀkr2r2
//!     + z1ᵀz2 + z2ᵀr1 + z3ᵀr2 + r1ᵀρJa r2 − r1ᵀρJa k3 z3
//!     + r1ᵀÑ − r1ᵀks r1 + ϖ‖z2‖²
//!   = −zᵀΛz − r1ᵀks r1 + r1ᵀÑ.
//! ```
//!
//! Matching each cross term c·aᵀb with −2 Λ_ab gives, block by block
//! (every block is an n×n diagonal matrix, I = I_n, P = ρ Ja),
//!
//! ```text
//!          z1      z2       r1       z3       r2
//!   z1 [  k1    −I/2      0        0        0    ]
//!   z2 [ −I/2   k2−ϖI   −I/2       0        0    ]
//!   r1 [   0    −I/2     kr1    P k3/2    −P/2   ]
//!   z3 [   0      0    P k3/2     k3      −I/2   ]
//!   r2 [   0      0     −P/2     −I/2      kr2   ]
//! ```
//!
//! which is the pattern of the printed (58). Because every block is
//! diagonal, a permutation turns Λ into n independent 5×5 matrices Λ_i(p_i),
//! one per joint, with scalar entries: Λ ≻ 0 ⟺ Λ_i ≻ 0 for every i, and the
//! checker works joint by joint. ks is not in Λ: (59) spends it on Ñ.
//!
//! Λ_i(p) = Λ_i(0) + p B is affine in p, and the smallest eigenvalue of an
//! affine symmetric family is concave in p (a minimum of linear functions
//! xᵀΛ(p)x over unit x). So the minimum of λ_min over an interval of p is at
//! one of its ends, and the set of p where Λ_i ≻ 0 is an interval; the
//! report gives both (the interval by a ternary search for the maximum of
//! λ_min and bisection of its two zero crossings).
//!
//! # The range of ρ Ja
//! ρ_i = (1/(2μ)) (1/(λ+δ) + 1/(δ̄−λ)) (21) is smallest, 2/(μ(δ+δ̄)), at
//! λ = (δ̄−δ)/2 and unbounded at the envelope's edges (Property 3 as SPEC.md
//! 2.1 corrects it), so the range is taken over λ ∈ [−(1−m)δ, (1−m)δ̄] with
//! the stated margin m (default 0.05). For each μ on a log grid over
//! [μ∞, μ0], Ja is sampled over the joint positions that envelope allows,
//! [min x1d − δμ, max x1d + δ̄μ]; p_min/p_max are the extremes of ρ·Ja over
//! all of them (ρ ∝ 1/μ grows as the envelope, and with it the Ja range,
//! shrinks; pairing the extremes independently would overstate the range).
//!
//! # ρ M⁻¹ versus M⁻¹ ρ
//! (23)–(25) move ρ through M⁻¹, which is exact only when ρ is a multiple
//! of I. Λ itself contains no M, so it is unaffected; the commutator
//! (M ρ M⁻¹ − ρ) multiplies the joint torque in (25) and must go somewhere.
//! Write ρ = ρ0(t) I + Δρ with ρ0 the value at e = 0. If every joint has the
//! same 1/δ_i + 1/δ̄_i (all shipped scenarios: δ = δ̄ = 0.2), ρ at e = 0 *is*
//! ρ0(t) I, Δρ = O(‖z1‖) by the mean value theorem, and the commutator terms
//! vanish with z: they belong to Ñ and are covered by Lemma 1's η(‖z‖)‖z‖
//! bound; Λ is as above. If the joints' envelope factors differ, the
//! commutator does not vanish at z = 0, the derivation as printed does not
//! cover the controller, and the report says so (condition
//! `rho_multiple_of_identity`, with the spread of 1/δ_i + 1/δ̄_i).
//!
//! # Step-1 margin (SPEC.md 2.7a)
//! With ideal torque tracking, mode inertia J and K = ks + kr1, the step-1
//! loop J s³ + K s² + K(k1 + k2) s + K k1 k2 is stable iff K > J k1k2/(k1+k2)
//! (Routh; ρ cancels between z2 and the ρ⁻¹ of (33)). For n joints with a
//! diagonal K = diag(ks_i + kr1_i) the modes are the generalised eigenvectors
//! of (K, M): the loop is stable when K − r M ≻ 0, r = max_i k1_i k2_i/(k1_i +
//! k2_i), i.e. when λ_min(K^½ M⁻¹ K^½) > r. The margin reported is
//! min_t λ_min(K^½ M(x1d(t))⁻¹ K^½) / r with the **true** M over the desired
//! trajectory (the plant that has to be stabilised; the controller only
//! knows M0, whose margin is also reported). With K = k I it is
//! k / (r λ_max(M)), the paper's rule. The condition holds above 1. The
//! largest eigenvalue J of M is reported for reference.
//!
//! # (51)–(52) against the scenario's disturbances
//! (52): β2 > δ3 + δ4 k3⁻¹ with δ3 ≥ ‖τ̇2‖, δ4 ≥ ‖τ̈2‖ (the N_d of the
//! second RISE stage is τ̇2, (46), (48)). For τ2_i = A sin(ωt + φ) + o these
//! are exactly |A|ω and |A|ω² per joint.
//!
//! (51): β1 > ς1 + ς2 + ς3 k2⁻¹ + ς4 k2⁻¹ (and ϖ > ς5). ς2, ς4 and ς5
//! bound the weight-error terms N_B of (41), which depend on the network's
//! ideal weights and are not computable from the scenario; they are ≥ 0, so
//! the checker evaluates the lower bound β1_req = ς1 + ς3/k2 from the part
//! of N_d = ρ ε̇ + ρ̇ ε that is certain: τ1 depends on t, not on the network
//! input χ, so it stays in the reconstruction error ε. Along e = 0,
//! ρ = ρ0(t) (the smallest ρ), giving ς1 = sup ρ0|τ1_i|,
//! ς3 = sup |ρ0 τ̇1_i + ρ̇0 τ1_i| over the run. If β1 ≤ β1_req the
//! condition fails for certain; if β1 > β1_req it is reported as holding
//! *for the τ1 part* (the N_B terms unchecked). ϖ > ς5 is not evaluated.
//!
//! # Remark 1
//! −δ μ(0) < e(0) < δ̄ μ(0), reported as the use of the envelope at t = 0
//! (validation already rejects a scenario that fails it).

use crate::hydraulic_arm::Disturbance;
use crate::reference::Sinusoid;
use crate::scenario::{Scenario, ScenarioError, Setup};
use hydro_core::na::{DMatrix, Matrix5, SMatrix, SymmetricEigen};
use hydro_core::{ArmDynamics, Gains, PpfConfig};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// How the conditions are evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckOptions {
    /// Envelope margin m: ρ is taken over λ_i ∈ [−(1−m)δ_i, (1−m)δ̄_i],
    /// 0 < m < 1. Default 0.05 (λ within 5 % of the bounds).
    pub envelope_margin: f64,
    /// ϖ, the constant of Lemma 2 in the k2 − ϖ entry of Λ. Default 0: the
    /// most lenient value, so a Λ that fails with it fails for every ϖ.
    pub lemma2_constant: f64,
    /// Time samples over the run for the suprema of (51) and the step-1
    /// margin. Default 4001.
    pub samples: usize,
}

impl Default for CheckOptions {
    fn default() -> Self {
        Self {
            envelope_margin: 0.05,
            lemma2_constant: 0.0,
            samples: 4001,
        }
    }
}

/// Positive definiteness of one joint's block Λ_i(p) of (58).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LambdaJoint {
    /// Joint (1-based).
    pub joint: usize,
    /// Smallest p = ρ Ja over the envelope (with the margin).
    pub rho_ja_min: f64,
    /// Largest p = ρ Ja over the envelope (with the margin).
    pub rho_ja_max: f64,
    /// Smallest eigenvalue of Λ_i over [rho_ja_min, rho_ja_max] (at an end,
    /// by concavity).
    pub min_eigenvalue: f64,
    /// The p at which it occurs.
    pub min_eigenvalue_at: f64,
    /// The interval of p where Λ_i ≻ 0 (`None`: nowhere).
    pub pd_interval: Option<(f64, f64)>,
    /// Λ_i ≻ 0 over the whole range.
    pub holds: bool,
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
}

/// (51) for one joint, against the τ1 part of N_d.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition51 {
    /// Joint (1-based).
    pub joint: usize,
    /// β1 of the scenario.
    pub beta1: f64,
    /// ς1 ≥ sup ρ0 |τ1|.
    pub varsigma1: f64,
    /// ς3 ≥ sup |d(ρ0 τ1)/dt|.
    pub varsigma3: f64,
    /// ς1 + ς3/k2: a lower bound of the right side of (51).
    pub required_at_least: f64,
    /// β1 / required (holds above 1).
    pub ratio: f64,
    /// β1 > required (for the τ1 part; N_B terms not checked).
    pub holds: bool,
}

/// (52) for one joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Condition52 {
    /// Joint (1-based).
    pub joint: usize,
    /// β2 of the scenario.
    pub beta2: f64,
    /// δ3 = sup |τ̇2|.
    pub delta3: f64,
    /// δ4 = sup |τ̈2|.
    pub delta4: f64,
    /// δ3 + δ4/k3.
    pub required: f64,
    /// β2 / required (holds above 1).
    pub ratio: f64,
    /// β2 > required.
    pub holds: bool,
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

/// Whether ρ is a multiple of I at e = 0 (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Commutation {
    /// max/min of 1/δ_i + 1/δ̄_i over the joints, minus 1 (0: equal).
    pub spread: f64,
    /// `spread` is 0 to rounding: the derivation of (57) applies.
    pub holds: bool,
}

/// Which of the Theorem's conditions a scenario's gains satisfy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainReport {
    /// Scenario name.
    pub scenario: String,
    /// How it was evaluated.
    pub options: CheckOptions,
    /// Every condition below holds (informational entries excluded).
    pub all_hold: bool,
    /// Λ ≻ 0 per joint, PPF-RISE-NN (the scenario's controller).
    pub lambda: Vec<LambdaJoint>,
    /// Informational: the same for the identity transform (ρ = 1, p = Ja),
    /// i.e. the structure of the baselines.
    pub lambda_identity: Vec<LambdaJoint>,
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
}

/// Λ_i(p) of (58) for one joint (order z1, z2, r1, z3, r2).
#[allow(clippy::too_many_arguments)] // the five gains of the block, as in (58)
#[rustfmt::skip]
pub fn lambda_block(k1: f64, k2: f64, kr1: f64, k3: f64, kr2: f64, varpi: f64, p: f64) -> Matrix5<f64> {
    Matrix5::new(
        k1,   -0.5,       0.0,          0.0,      0.0,
        -0.5, k2 - varpi, -0.5,         0.0,      0.0,
        0.0,  -0.5,       kr1,          p * k3 / 2.0, -p / 2.0,
        0.0,  0.0,        p * k3 / 2.0, k3,       -0.5,
        0.0,  0.0,        -p / 2.0,     -0.5,     kr2,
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

/// Per-joint Λ check over p ∈ [p_lo, p_hi].
fn lambda_joint<const N: usize>(
    g: &Gains<f64, N>,
    varpi: f64,
    i: usize,
    p_lo: f64,
    p_hi: f64,
) -> LambdaJoint {
    let f = |p: f64| {
        min_eigenvalue(lambda_block(
            g.k1[i], g.k2[i], g.kr1[i], g.k3[i], g.kr2[i], varpi, p,
        ))
    };
    let (a, b) = (f(p_lo), f(p_hi));
    let (min_eig, at) = if a <= b || b.is_nan() {
        (a, p_lo)
    } else {
        (b, p_hi)
    };
    // The maximum of the concave λ_min(p), then its zero crossings.
    let bound = 1e6 * (1.0 + g.kr1[i] + g.k3[i] + g.kr2[i] + g.k1[i] + g.k2[i]);
    let (mut lo, mut hi) = (-bound, bound);
    for _ in 0..400 {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        if f(m1) < f(m2) {
            lo = m1;
        } else {
            hi = m2;
        }
    }
    let p_star = 0.5 * (lo + hi);
    let pd_interval = (f(p_star) > 0.0).then(|| {
        let crossing = |mut inside: f64, mut outside: f64| {
            for _ in 0..200 {
                let mid = 0.5 * (inside + outside);
                if f(mid) > 0.0 {
                    inside = mid;
                } else {
                    outside = mid;
                }
            }
            inside
        };
        (crossing(p_star, -bound), crossing(p_star, bound))
    });
    LambdaJoint {
        joint: i + 1,
        rho_ja_min: p_lo,
        rho_ja_max: p_hi,
        min_eigenvalue: min_eig,
        min_eigenvalue_at: at,
        pd_interval,
        holds: min_eig > 0.0,
    }
}

/// The smallest and largest ρ_i (21) over λ ∈ [−(1−m)δ, (1−m)δ̄] at μ.
fn rho_range(delta_low: f64, delta_up: f64, mu: f64, m: f64) -> (f64, f64) {
    let rho = |lambda: f64| (1.0 / (lambda + delta_low) + 1.0 / (delta_up - lambda)) / (2.0 * mu);
    let min = 2.0 / (mu * (delta_low + delta_up));
    let max = rho(-(1.0 - m) * delta_low).max(rho((1.0 - m) * delta_up));
    (min, max)
}

/// Sup of a signal and of its derivative for a sinusoid, per joint:
/// (|A|ω, |A|ω²) = (sup |ẋ|, sup |ẍ|).
fn sine_rate_bounds<const N: usize>(s: &Sinusoid<N>, i: usize) -> (f64, f64) {
    let (a, w) = (s.amplitude[i].abs(), s.omega[i].abs());
    (a * w, a * w * w)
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
    let varpi = opts.lemma2_constant;
    let samples = opts.samples.max(2);
    let (traj_lo, traj_hi) = setup.trajectory.range();

    // Range of p = ρ Ja per joint, jointly over μ and the q the envelope allows.
    let mut p_lo = [f64::INFINITY; N];
    let mut p_hi = [f64::NEG_INFINITY; N];
    let mut ja_range = [(f64::INFINITY, f64::NEG_INFINITY); N];
    const MU_GRID: usize = 64;
    const Q_GRID: usize = 128;
    for k in 0..=MU_GRID {
        let mu = ppf.mu_inf * (ppf.mu0 / ppf.mu_inf).powf(k as f64 / MU_GRID as f64);
        for i in 0..N {
            let (lo, up) = (ppf.delta_low[i], ppf.delta_up[i]);
            let (rmin, rmax) = rho_range(lo, up, mu, m);
            let (qa, qb) = (traj_lo[i] - lo * mu, traj_hi[i] + up * mu);
            for j in 0..=Q_GRID {
                let mut q = setup.trajectory.offset;
                q[i] = qa + (qb - qa) * j as f64 / Q_GRID as f64;
                let ja = hyd.jacobian(&q)[i];
                ja_range[i] = (ja_range[i].0.min(ja), ja_range[i].1.max(ja));
                for p in [rmin * ja, rmax * ja] {
                    p_lo[i] = p_lo[i].min(p);
                    p_hi[i] = p_hi[i].max(p);
                }
            }
        }
    }
    let lambda: Vec<LambdaJoint> = (0..N)
        .map(|i| lambda_joint(g, varpi, i, p_lo[i], p_hi[i]))
        .collect();
    let lambda_identity: Vec<LambdaJoint> = (0..N)
        .map(|i| lambda_joint(g, varpi, i, ja_range[i].0, ja_range[i].1))
        .collect();

    // Step-1 margin and the suprema of (51) over the run.
    let duration = setup.sim.duration_s;
    let (mut j_true, mut j_nom) = (0.0f64, 0.0f64);
    // min over t of λ_min(K^½ M⁻¹ K^½), true and nominal M.
    let k_sqrt = SMatrix::<f64, N, N>::from_diagonal(&(g.ks + g.kr1).map(f64::sqrt));
    let modal = |m: SMatrix<f64, N, N>| -> f64 {
        m.cholesky()
            .map_or(0.0, |ch| min_eigenvalue(k_sqrt * ch.inverse() * k_sqrt))
    };
    let (mut modal_true, mut modal_nom) = (f64::INFINITY, f64::INFINITY);
    let mut vs1 = [0.0f64; N];
    let mut vs3 = [0.0f64; N];
    let tau1 = &setup.plant.disturbance.tau1;
    for k in 0..samples {
        let t = duration * k as f64 / (samples - 1) as f64;
        let qd = setup.trajectory.value(t);
        let (m_true, m_nom) = (
            setup.plant.arm.mass_matrix(&qd),
            setup.nominal.mass_matrix(&qd),
        );
        j_true = j_true.max(max_eigenvalue(m_true));
        j_nom = j_nom.max(max_eigenvalue(m_nom));
        modal_true = modal_true.min(modal(m_true));
        modal_nom = modal_nom.min(modal(m_nom));
        let a = (ppf.mu0 - ppf.mu_inf) * (-ppf.kappa * t).exp();
        let (mu, dmu) = (a + ppf.mu_inf, -ppf.kappa * a);
        let tau = tau1.value(t);
        let dtau = tau1.reference(t).dq;
        for i in 0..N {
            let rho0 = (1.0 / ppf.delta_low[i] + 1.0 / ppf.delta_up[i]) / (2.0 * mu);
            let drho0 = -rho0 * dmu / mu;
            vs1[i] = vs1[i].max(rho0 * tau[i].abs());
            vs3[i] = vs3[i].max((rho0 * dtau[i] + drho0 * tau[i]).abs());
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
    };

    let condition_51: Vec<Condition51> = (0..N)
        .map(|i| {
            let required = vs1[i] + vs3[i] / g.k2[i];
            Condition51 {
                joint: i + 1,
                beta1: g.beta1[i],
                varsigma1: vs1[i],
                varsigma3: vs3[i],
                required_at_least: required,
                ratio: g.beta1[i] / required,
                holds: g.beta1[i] > required,
            }
        })
        .collect();
    let Disturbance { tau2, .. } = &setup.plant.disturbance;
    let condition_52: Vec<Condition52> = (0..N)
        .map(|i| {
            let (d3, d4) = sine_rate_bounds(tau2, i);
            let required = d3 + d4 / g.k3[i];
            Condition52 {
                joint: i + 1,
                beta2: g.beta2[i],
                delta3: d3,
                delta4: d4,
                required,
                ratio: g.beta2[i] / required,
                holds: g.beta2[i] > required,
            }
        })
        .collect();

    let e0 = setup.x0.q - setup.trajectory.value(0.0);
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

    let sums: Vec<f64> = (0..N)
        .map(|i| 1.0 / ppf.delta_low[i] + 1.0 / ppf.delta_up[i])
        .collect();
    let spread = sums.iter().copied().fold(0.0, f64::max)
        / sums.iter().copied().fold(f64::INFINITY, f64::min)
        - 1.0;
    let rho_multiple_of_identity = Commutation {
        spread,
        holds: spread.abs() <= 1e-12,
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
        all_hold,
        lambda,
        lambda_identity,
        step1,
        condition_51,
        condition_52,
        remark1,
        rho_multiple_of_identity,
    }
}

/// Validates `scenario` and checks its gains (any supported joint count).
///
/// # Errors
/// The scenario's validation error.
///
/// ```
/// use hydro_sim::{gains::{check_scenario, CheckOptions}, scenario::Scenario};
/// let r = check_scenario(&Scenario::paper(), &CheckOptions::default())?;
/// // The paper's gains: step-1 margin about 3 (SPEC.md 2.7a) ...
/// assert!((r.step1.margin_true - 3.0).abs() < 0.1);
/// // ... but the PPF's ρ Ja is far too large for Λ (58) to be positive definite.
/// assert!(!r.lambda[1].holds && !r.all_hold);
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
    if !opts.lemma2_constant.is_finite() {
        return Err(ScenarioError {
            file: None,
            field: "options.lemma2_constant".into(),
            reason: "must be finite".into(),
        });
    }
    let opts = CheckOptions {
        samples: opts.samples.clamp(2, 1_000_000),
        ..*opts
    };
    macro_rules! dispatch {
        ($($n:literal),*) => {
            match scenario.joints() {
                $($n => Ok(check_setup(&scenario.name, &scenario.build::<$n>()?, &opts)),)*
                _ => Err(scenario.validate().err().unwrap_or_else(|| ScenarioError {
                    file: None,
                    field: "arm.link_length_m".into(),
                    reason: "unsupported joint count".into(),
                })),
            }
        };
    }
    dispatch!(1, 2, 3, 6)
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
            let worst = bad
                .iter()
                .map(|l| l.min_eigenvalue)
                .fold(f64::INFINITY, f64::min);
            out.push(format!(
                "Λ of (58) not positive definite over the envelope's ρ·Ja on joint(s) {} (min eigenvalue {:.3e})",
                joints(bad.iter().map(|l| l.joint).collect()),
                worst
            ));
        }
        if !self.step1.holds {
            out.push(format!(
                "step-1 margin λ_min(K^½ M⁻¹ K^½)/(k1k2/(k1+k2)) = {:.3} ≤ 1 with the true M (SPEC.md 2.7a)",
                self.step1.margin_true
            ));
        }
        let b51: Vec<&Condition51> = self.condition_51.iter().filter(|c| !c.holds).collect();
        if !b51.is_empty() {
            out.push(format!(
                "(51): β1 below the τ1 bound on joint(s) {} (β1/required ≤ {:.2e})",
                joints(b51.iter().map(|c| c.joint).collect()),
                b51.iter().map(|c| c.ratio).fold(f64::INFINITY, f64::min)
            ));
        }
        let b52: Vec<&Condition52> = self.condition_52.iter().filter(|c| !c.holds).collect();
        if !b52.is_empty() {
            out.push(format!(
                "(52): β2 below δ3 + δ4/k3 on joint(s) {} (β2/required = {:.2e})",
                joints(b52.iter().map(|c| c.joint).collect()),
                b52.iter().map(|c| c.ratio).fold(f64::INFINITY, f64::min)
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
            "Theorem's conditions for `{}` (envelope margin m = {}, Lemma 2 constant ϖ = {}; sufficient conditions)",
            self.scenario, self.options.envelope_margin, self.options.lemma2_constant
        );
        let _ = writeln!(s, "\nΛ of (58) positive definite over ρ·Ja (PPF-RISE-NN):");
        let _ = writeln!(
            s,
            "  {:>5} {:>11} {:>11} {:>12} {:>11} {:>25} {:>6}",
            "joint", "ρJa min", "ρJa max", "min eig", "at ρJa", "PD for ρJa in", ""
        );
        for (tag, rows) in [
            ("", &self.lambda),
            (
                " (identity transform, informational)",
                &self.lambda_identity,
            ),
        ] {
            if !tag.is_empty() {
                let _ = writeln!(s, "  with ρ = 1{tag}:");
            }
            for l in rows {
                let pd = l.pd_interval.map_or_else(
                    || "(empty)".to_string(),
                    |(a, b)| format!("({a:.4}, {b:.4})"),
                );
                let _ = writeln!(
                    s,
                    "  {:>5} {:>11.4e} {:>11.4e} {:>12.4e} {:>11.4e} {:>25} {:>6}",
                    l.joint,
                    l.rho_ja_min,
                    l.rho_ja_max,
                    l.min_eigenvalue,
                    l.min_eigenvalue_at,
                    pd,
                    yes(l.holds)
                );
            }
        }
        let st = &self.step1;
        let _ = writeln!(
            s,
            "\nstep-1 margin (SPEC.md 2.7a): λ_min(K^½ M⁻¹ K^½) / {1:.4} (min K = {0:.4}): {2:.3} with the true M (λmax M = {3:.4} kg·m²), {4:.3} with M0 (λmax = {5:.4}) — {6}",
            st.ks_plus_kr1, st.rate_factor, st.margin_true, st.j_true, st.margin_nominal, st.j_nominal, yes(st.holds)
        );
        let _ = writeln!(
            s,
            "\n(51) β1 > ς1 + ς3/k2 (τ1 part of N_d; N_B terms and ϖ > ς5 not evaluated):"
        );
        for c in &self.condition_51 {
            let _ = writeln!(
                s,
                "  joint {}: β1 = {:.4e}, ς1 = {:.4e}, ς3 = {:.4e}, required ≥ {:.4e}, ratio {:.3e} — {}",
                c.joint, c.beta1, c.varsigma1, c.varsigma3, c.required_at_least, c.ratio, yes(c.holds)
            );
        }
        let _ = writeln!(s, "\n(52) β2 > δ3 + δ4/k3 (δ3 = sup|τ̇2|, δ4 = sup|τ̈2|):");
        for c in &self.condition_52 {
            let _ = writeln!(
                s,
                "  joint {}: β2 = {:.4e}, δ3 = {:.4e}, δ4 = {:.4e}, required {:.4e}, ratio {:.3e} — {}",
                c.joint, c.beta2, c.delta3, c.delta4, c.required, c.ratio, yes(c.holds)
            );
        }
        let _ = writeln!(s, "\nRemark 1 (−δμ0 < e(0) < δ̄μ0):");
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
            "\nρ a multiple of I at e = 0 (for (23)–(25)): spread of 1/δ + 1/δ̄ = {:.3e} — {}",
            self.rho_multiple_of_identity.spread,
            yes(self.rho_multiple_of_identity.holds)
        );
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambda_block_matches_the_quadratic_form_of_57() {
        // −zᵀΛz must equal the quadratic part of (57) for random z (one joint).
        let (k1, k2, kr1, k3, kr2, varpi, p) = (5.0, 10.0, 100.0, 20.0, 55.0, 0.3, 1.7);
        let l = lambda_block(k1, k2, kr1, k3, kr2, varpi, p);
        assert_eq!(l, l.transpose());
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..100 {
            let (z1, z2, r1, z3, r2) = (rnd(), rnd(), rnd(), rnd(), rnd());
            let z = hydro_core::na::Vector5::new(z1, z2, r1, z3, r2);
            let form = -k1 * z1 * z1 - k2 * z2 * z2 - k3 * z3 * z3 - kr1 * r1 * r1 - kr2 * r2 * r2
                + z1 * z2
                + z2 * r1
                + z3 * r2
                + r1 * p * r2
                - r1 * p * k3 * z3
                + varpi * z2 * z2;
            let have = -(z.transpose() * l * z)[0];
            assert!((have - form).abs() < 1e-12, "have {have} want {form}");
        }
    }

    #[test]
    fn min_eigenvalue_is_concave_in_rho_ja() {
        let f = |p: f64| min_eigenvalue(lambda_block(5.0, 10.0, 100.0, 20.0, 55.0, 0.0, p));
        for k in -50..50 {
            let (a, b) = (k as f64 * 0.3, k as f64 * 0.3 + 0.6);
            let mid = f(0.5 * (a + b));
            assert!(mid >= 0.5 * (f(a) + f(b)) - 1e-9, "not concave at {a}..{b}");
        }
    }

    #[test]
    fn pd_interval_brackets_the_sign_change() {
        let g = Gains::<f64, 2>::paper();
        let l = lambda_joint(&g, 0.0, 1, 6.0, 1000.0);
        let (a, b) = l.pd_interval.expect("Λ(p) ≻ 0 near p = 0");
        assert!(a < 0.0 && b > 0.0, "({a}, {b})");
        let f = |p: f64| min_eigenvalue(lambda_block(5.0, 10.0, 100.0, 20.0, 55.0, 0.0, p));
        assert!(f(b * 0.999) > 0.0 && f(b * 1.001) < 0.0);
        assert!(f(a * 0.999) > 0.0 && f(a * 1.001) < 0.0);
        // Joint 2 of the paper: PD needs roughly p < sqrt(kr1 k3 / (k3²/4)) ≈ 4.5
        // (the r1–z3 minor), far below the PPF's ρ ≥ 6.25.
        assert!(b > 3.0 && b < 5.0, "{b}");
        assert!(!l.holds && l.min_eigenvalue < 0.0);
    }

    #[test]
    fn rho_range_matches_property_3() {
        let (min, max) = rho_range(0.2, 0.2, 0.05, 0.05);
        assert!((min - 100.0).abs() < 1e-12, "{min}");
        // λ = 0.19: (1/0.39 + 1/0.01)/(2·0.05)
        assert!((max - (1.0 / 0.39 + 100.0) / 0.1).abs() < 1e-9, "{max}");
    }

    #[test]
    fn shipped_scenarios() {
        for s in [Scenario::paper(), Scenario::heavy(), Scenario::excavator()] {
            let r = check_scenario(&s, &CheckOptions::default()).unwrap();
            println!("{}", r.to_text());
            // Validation guarantees Remark 1 and the shipped envelopes are symmetric.
            assert!(r.remark1.iter().all(|x| x.holds));
            assert!(r.rho_multiple_of_identity.holds);
            // The failures are reported, one line each.
            assert_eq!(r.all_hold, r.failures().is_empty());
            let json = serde_json::to_string(&r).unwrap();
            let back: GainReport = serde_json::from_str(&json).unwrap();
            assert_eq!(back.scenario, r.scenario);
        }
        // The numbers SPEC.md 2.7a and the scenario document give.
        let p = check_scenario(&Scenario::paper(), &CheckOptions::default()).unwrap();
        assert!((p.step1.j_true - 10.1).abs() < 0.2, "{}", p.step1.j_true);
        assert!(
            (p.step1.margin_true - 3.0).abs() < 0.1,
            "{}",
            p.step1.margin_true
        );
        // (52) for the paper: δ3 = 2e4·0.5, δ4 = 2e4·0.25 on joint 1.
        let c = &p.condition_52[0];
        assert!((c.delta3 - 1e4).abs() < 1e-9 && (c.delta4 - 5e3).abs() < 1e-9);
        assert!(!c.holds && c.ratio < 1e-4);
    }

    #[test]
    fn gains_large_enough_pass_lambda() {
        // Raising kr1, k3, kr2 enough makes Λ ≻ 0 over the envelope of joint 2.
        let mut s = Scenario::paper();
        s.gains.kr1 = vec![1e6, 1e6];
        s.gains.kr2 = vec![1e6, 1e6];
        s.gains.k3 = vec![20.0, 20.0];
        s.ppf.mu_inf = 0.5; // a wide envelope keeps ρ small
        let r = check_scenario(&s, &CheckOptions::default()).unwrap();
        for l in &r.lambda {
            assert!(l.holds, "{l:?}");
        }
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
