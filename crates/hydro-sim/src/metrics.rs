//! Per-joint metrics of a run, accumulated on every control sample (not on
//! the decimated record).
//!
//! The late window is [T/2, T]. The envelope is the scenario's PPF envelope
//! −δ μ(t) < e < δ̄ μ(t) (17), applied to every controller (the baselines do
//! not use it, but the comparison measures them against it). Its use at a
//! sample is e/(δ̄ μ) for e ≥ 0 and −e/(δ μ) for e < 0; a sample with use ≥ 1
//! is a violation.
//!
//! The physical limits ([`crate::physics::Physics::limits`]) are counted on
//! every sample too: the time (samples × T_s) a joint spends with a chamber
//! at the cavitation floor, a chamber above its relief setting, its
//! actuator on an end stop, or outside its joint range, and the deepest
//! penetration past a stop. A run with any of them non-zero left the
//! physical envelope ([`JointMetrics::at_limits`]).

use serde::Serialize;

/// Metrics of one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointMetrics {
    /// max |e| over [0, T] (rad).
    pub max_abs_e: f64,
    /// max |e| over [T/2, T] (rad).
    pub max_abs_e_late: f64,
    /// RMS e over [T/2, T] (rad).
    pub rms_e_late: f64,
    /// Number of samples outside the envelope.
    pub envelope_violations: u64,
    /// Time of the first sample outside the envelope (s), if any.
    pub first_violation_s: Option<f64>,
    /// max_t of the envelope's use (1 = at the bound).
    pub max_envelope_use: f64,
    /// When the largest use occurred (s).
    pub max_envelope_use_t_s: f64,
    /// max |u| (V).
    pub max_abs_u: f64,
    /// Time spent with the valve command saturated (s).
    pub saturated_s: f64,
    /// RMS(Δ̂d − Δd) over [T/2, T] (N·m); `None` without a network.
    pub nn_rms_err: Option<f64>,
    /// RMS(Δd) over [T/2, T] (N·m).
    pub delta_rms: f64,
    /// RMS e over the third quarter [T/2, 3T/4] (rad).
    pub rms_e_q3: f64,
    /// RMS e over the last quarter [3T/4, T] (rad): with `rms_e_q3`, whether
    /// the error still shrinks (claim 3, asymptotic tracking).
    pub rms_e_q4: f64,
    /// Largest change of u between consecutive samples (V): smoothness.
    pub max_du: f64,
    /// Largest ρ (1/rad) (1 for the baselines).
    pub max_rho: f64,
    /// Largest |z1|.
    pub max_abs_z1: f64,
    /// RMS over [T/2, T] of the true dα2/dt: α̇2 at the same state with
    /// the plant's q̈ (N/s, N·m/s rotary).
    pub alpha2_dot_rms: f64,
    /// RMS over [T/2, T] of the error of the α̇2 the controller used in (45)
    /// (its acceleration estimate's), against the true dα2/dt.
    pub alpha2_dot_err_rms: f64,
    /// max over [T/2, T] of |that error|.
    pub alpha2_dot_err_max: f64,
    /// RMS z3 over [T/2, T] (N, N·m rotary): the force error of (24).
    pub z3_rms: f64,
    /// Smallest joint angle of the true plant (rad).
    pub q_min_rad: f64,
    /// Largest joint angle of the true plant (rad).
    pub q_max_rad: f64,
    /// Smallest chamber pressure of either chamber (Pa).
    pub p_min_pa: f64,
    /// Largest chamber pressure of either chamber (Pa).
    pub p_max_pa: f64,
    /// Time with either chamber at the cavitation floor (s).
    pub cavitation_s: f64,
    /// Time with either chamber above its relief setting (s).
    pub relief_s: f64,
    /// Time with the actuator past an end stop (s).
    pub end_stop_s: f64,
    /// Time with the joint outside its range (s).
    pub outside_range_s: f64,
    /// Deepest penetration past an end stop (m, or rad for a rotary actuator).
    pub max_penetration: f64,
}

impl JointMetrics {
    /// Whether the joint reached a physical limit: any time at the
    /// cavitation floor, at relief, on a stop or outside its range.
    pub fn at_limits(&self) -> bool {
        self.cavitation_s > 0.0
            || self.relief_s > 0.0
            || self.end_stop_s > 0.0
            || self.outside_range_s > 0.0
    }
}

/// A run's time at the physical limits, the worst over its joints.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct LimitTimes {
    /// Time at the cavitation floor (s).
    pub cavitation_s: f64,
    /// Time at relief (s).
    pub relief_s: f64,
    /// Time on an end stop (s).
    pub end_stop_s: f64,
    /// Time outside the joint range (s).
    pub outside_range_s: f64,
    /// Deepest penetration past a stop (m or rad, the joint's unit).
    pub max_penetration: f64,
}

impl LimitTimes {
    /// One joint's.
    pub fn of(m: &JointMetrics) -> Self {
        Self {
            cavitation_s: m.cavitation_s,
            relief_s: m.relief_s,
            end_stop_s: m.end_stop_s,
            outside_range_s: m.outside_range_s,
            max_penetration: m.max_penetration,
        }
    }

    /// The larger of each of `self` and `other`.
    pub fn max(self, other: Self) -> Self {
        Self {
            cavitation_s: self.cavitation_s.max(other.cavitation_s),
            relief_s: self.relief_s.max(other.relief_s),
            end_stop_s: self.end_stop_s.max(other.end_stop_s),
            outside_range_s: self.outside_range_s.max(other.outside_range_s),
            max_penetration: self.max_penetration.max(other.max_penetration),
        }
    }

    /// The largest of each over `joints`.
    pub fn worst(joints: &[JointMetrics]) -> Self {
        joints
            .iter()
            .fold(Self::default(), |a, m| a.max(Self::of(m)))
    }

    /// Whether any limit was reached.
    pub fn any(&self) -> bool {
        self.cavitation_s > 0.0
            || self.relief_s > 0.0
            || self.end_stop_s > 0.0
            || self.outside_range_s > 0.0
    }

    /// A short text: `-` when no limit was reached, else e.g.
    /// `cav 0.120 s, stop 0.950 s`.
    pub fn short(&self) -> String {
        let parts: Vec<String> = [
            ("cav", self.cavitation_s),
            ("relief", self.relief_s),
            ("stop", self.end_stop_s),
            ("off range", self.outside_range_s),
        ]
        .iter()
        .filter(|(_, t)| *t > 0.0)
        .map(|(n, t)| format!("{n} {t:.3} s"))
        .collect();
        if parts.is_empty() {
            "-".to_string()
        } else {
            parts.join(", ")
        }
    }
}

/// Which physical limits one joint is at in one sample
/// ([`crate::physics::LimitState`] for one joint).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LimitSample {
    /// A chamber at the cavitation floor.
    pub cavitating: bool,
    /// A chamber above its relief setting.
    pub relieving: bool,
    /// The actuator past a stop.
    pub on_stop: bool,
    /// The joint outside its range.
    pub outside_range: bool,
    /// Penetration past the nearer stop (0 inside).
    pub penetration: f64,
}

/// Running accumulators for one joint.
#[derive(Debug, Clone, Copy)]
struct Acc {
    max_abs_e: f64,
    max_abs_e_late: f64,
    sum_e2_late: f64,
    violations: u64,
    first_violation: Option<f64>,
    max_use: f64,
    max_use_t: f64,
    max_abs_u: f64,
    saturated: u64,
    sum_nn2_late: f64,
    sum_d2_late: f64,
    sum_e2_q3: f64,
    sum_e2_q4: f64,
    last_u: Option<f64>,
    max_du: f64,
    max_rho: f64,
    max_abs_z1: f64,
    p_min: f64,
    p_max: f64,
    sum_a2_late: f64,
    sum_a2err2_late: f64,
    max_a2err_late: f64,
    sum_z3_2_late: f64,
    q_min: f64,
    q_max: f64,
    cavitating: u64,
    relieving: u64,
    on_stop: u64,
    outside_range: u64,
    max_penetration: f64,
}

impl Default for Acc {
    fn default() -> Self {
        Self {
            max_abs_e: 0.0,
            max_abs_e_late: 0.0,
            sum_e2_late: 0.0,
            violations: 0,
            first_violation: None,
            max_use: 0.0,
            max_use_t: 0.0,
            max_abs_u: 0.0,
            saturated: 0,
            sum_nn2_late: 0.0,
            sum_d2_late: 0.0,
            sum_e2_q3: 0.0,
            sum_e2_q4: 0.0,
            last_u: None,
            max_du: 0.0,
            max_rho: 0.0,
            max_abs_z1: 0.0,
            p_min: f64::INFINITY,
            p_max: f64::NEG_INFINITY,
            sum_a2_late: 0.0,
            sum_a2err2_late: 0.0,
            max_a2err_late: 0.0,
            sum_z3_2_late: 0.0,
            q_min: f64::INFINITY,
            q_max: f64::NEG_INFINITY,
            cavitating: 0,
            relieving: 0,
            on_stop: 0,
            outside_range: 0,
            max_penetration: 0.0,
        }
    }
}

/// One sample of one joint, as the accumulator needs it.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Tracking error (rad).
    pub e: f64,
    /// Envelope bounds (−δ μ, δ̄ μ) (rad).
    pub env: (f64, f64),
    /// Valve command (V).
    pub u: f64,
    /// Whether the command was saturated.
    pub saturated: bool,
    /// Network output Δ̂d and true Δd (N·m).
    pub delta_hat: f64,
    /// True Δd (N·m).
    pub delta: f64,
    /// Chamber pressures (Pa).
    pub p: (f64, f64),
    /// ρ.
    pub rho: f64,
    /// z1.
    pub z1: f64,
    /// The true dα2/dt (α̇2 with the plant's q̈).
    pub alpha2_dot: f64,
    /// The α̇2 the controller used minus the true dα2/dt.
    pub alpha2_dot_err: f64,
    /// z3.
    pub z3: f64,
    /// The true joint angle (rad).
    pub q: f64,
    /// The physical limits the plant is at.
    pub limits: LimitSample,
}

/// Accumulates [`JointMetrics`] for n joints over a run.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    acc: Vec<Acc>,
    late_from_s: f64,
    q4_from_s: f64,
    ts_s: f64,
    late_samples: u64,
    q4_samples: u64,
}

impl MetricsAccumulator {
    /// For `n` joints over a run of `duration_s` with sample period `ts_s`;
    /// the late window starts at `duration_s / 2`.
    pub fn new(n: usize, duration_s: f64, ts_s: f64) -> Self {
        Self {
            acc: vec![Acc::default(); n],
            late_from_s: duration_s / 2.0,
            q4_from_s: duration_s * 0.75,
            ts_s,
            late_samples: 0,
            q4_samples: 0,
        }
    }

    /// Adds one sample of every joint (`samples.len()` = n).
    pub fn push(&mut self, samples: &[Sample]) {
        // A tolerance of a billionth of a sample keeps k·Ts = T/2 inside the window.
        let slack = 1e-9 * self.ts_s;
        let late = samples
            .first()
            .is_some_and(|s| s.t >= self.late_from_s - slack);
        let q4 = samples
            .first()
            .is_some_and(|s| s.t >= self.q4_from_s - slack);
        self.late_samples += u64::from(late);
        self.q4_samples += u64::from(q4);
        for (a, s) in self.acc.iter_mut().zip(samples) {
            let abs_e = s.e.abs();
            a.max_abs_e = a.max_abs_e.max(abs_e);
            let usage = if s.e >= 0.0 {
                s.e / s.env.1
            } else {
                s.e / s.env.0
            };
            if usage > a.max_use {
                a.max_use = usage;
                a.max_use_t = s.t;
            }
            if usage >= 1.0 {
                a.violations += 1;
                a.first_violation.get_or_insert(s.t);
            }
            a.max_abs_u = a.max_abs_u.max(s.u.abs());
            a.saturated += u64::from(s.saturated);
            if let Some(last) = a.last_u {
                a.max_du = a.max_du.max((s.u - last).abs());
            }
            a.last_u = Some(s.u);
            a.max_rho = a.max_rho.max(s.rho);
            a.max_abs_z1 = a.max_abs_z1.max(s.z1.abs());
            a.p_min = a.p_min.min(s.p.0).min(s.p.1);
            a.q_min = a.q_min.min(s.q);
            a.q_max = a.q_max.max(s.q);
            a.p_max = a.p_max.max(s.p.0).max(s.p.1);
            a.cavitating += u64::from(s.limits.cavitating);
            a.relieving += u64::from(s.limits.relieving);
            a.on_stop += u64::from(s.limits.on_stop);
            a.outside_range += u64::from(s.limits.outside_range);
            a.max_penetration = a.max_penetration.max(s.limits.penetration);
            if late {
                a.max_abs_e_late = a.max_abs_e_late.max(abs_e);
                a.sum_e2_late += s.e * s.e;
                a.sum_nn2_late += (s.delta_hat - s.delta).powi(2);
                a.sum_d2_late += s.delta * s.delta;
                a.sum_a2_late += s.alpha2_dot * s.alpha2_dot;
                a.sum_a2err2_late += s.alpha2_dot_err * s.alpha2_dot_err;
                a.max_a2err_late = a.max_a2err_late.max(s.alpha2_dot_err.abs());
                a.sum_z3_2_late += s.z3 * s.z3;
                if q4 {
                    a.sum_e2_q4 += s.e * s.e;
                } else {
                    a.sum_e2_q3 += s.e * s.e;
                }
            }
        }
    }

    /// The metrics so far; `has_network` decides whether `nn_rms_err` is reported.
    pub fn finish(&self, has_network: bool) -> Vec<JointMetrics> {
        let n = self.late_samples.max(1) as f64;
        let n4 = self.q4_samples.max(1) as f64;
        let n3 = (self.late_samples - self.q4_samples).max(1) as f64;
        self.acc
            .iter()
            .map(|a| JointMetrics {
                max_abs_e: a.max_abs_e,
                max_abs_e_late: a.max_abs_e_late,
                rms_e_late: (a.sum_e2_late / n).sqrt(),
                envelope_violations: a.violations,
                first_violation_s: a.first_violation,
                max_envelope_use: a.max_use,
                max_envelope_use_t_s: a.max_use_t,
                max_abs_u: a.max_abs_u,
                saturated_s: a.saturated as f64 * self.ts_s,
                nn_rms_err: has_network.then(|| (a.sum_nn2_late / n).sqrt()),
                delta_rms: (a.sum_d2_late / n).sqrt(),
                rms_e_q3: (a.sum_e2_q3 / n3).sqrt(),
                rms_e_q4: (a.sum_e2_q4 / n4).sqrt(),
                max_du: a.max_du,
                max_rho: a.max_rho,
                max_abs_z1: a.max_abs_z1,
                alpha2_dot_rms: (a.sum_a2_late / n).sqrt(),
                alpha2_dot_err_rms: (a.sum_a2err2_late / n).sqrt(),
                alpha2_dot_err_max: a.max_a2err_late,
                z3_rms: (a.sum_z3_2_late / n).sqrt(),
                q_min_rad: a.q_min,
                q_max_rad: a.q_max,
                p_min_pa: a.p_min,
                p_max_pa: a.p_max,
                cavitation_s: a.cavitating as f64 * self.ts_s,
                relief_s: a.relieving as f64 * self.ts_s,
                end_stop_s: a.on_stop as f64 * self.ts_s,
                outside_range_s: a.outside_range as f64 * self.ts_s,
                max_penetration: a.max_penetration,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accumulates_use_violations_and_late_rms() {
        let mut m = MetricsAccumulator::new(1, 2.0, 0.5);
        let s = |t: f64, e: f64| Sample {
            t,
            e,
            env: (-0.1, 0.2),
            u: -e * 10.0,
            saturated: e > 0.25,
            delta_hat: 1.0,
            delta: 2.0,
            p: (1e6, 2e6),
            rho: 1.0 + e.abs(),
            z1: e,
            alpha2_dot: 4.0,
            alpha2_dot_err: -e,
            z3: 2.0 * e,
            q: 1.0 + e,
            limits: LimitSample {
                cavitating: e < 0.0,
                relieving: false,
                on_stop: e > 0.25,
                outside_range: e > 0.2,
                penetration: (e - 0.25).max(0.0),
            },
        };
        for (t, e) in [(0.0, 0.1), (0.5, -0.15), (1.0, 0.3), (1.5, 0.0)] {
            m.push(&[s(t, e)]);
        }
        let j = m.finish(true)[0];
        assert_eq!(j.envelope_violations, 2); // −0.15 < −0.1 and 0.3 > 0.2
        assert_eq!(j.first_violation_s, Some(0.5));
        assert!((j.max_envelope_use - 1.5).abs() < 1e-12);
        assert_eq!(j.max_envelope_use_t_s, 0.5);
        assert!((j.rms_e_late - (0.09f64 / 2.0).sqrt()).abs() < 1e-12);
        assert!((j.max_abs_e_late - 0.3).abs() < 1e-12);
        assert_eq!(j.saturated_s, 0.5);
        assert_eq!(j.nn_rms_err, Some(1.0));
        assert_eq!(m.finish(false)[0].nn_rms_err, None);
        // [T/2, 3T/4) holds t = 1.0 (e = 0.3), [3T/4, T] holds t = 1.5 (e = 0).
        assert!((j.rms_e_q3 - 0.3).abs() < 1e-12 && j.rms_e_q4 == 0.0);
        assert!((j.max_du - 4.5).abs() < 1e-12); // from −0.15·−10 = 1.5 to −3
        assert!((j.max_rho - 1.3).abs() < 1e-12 && (j.max_abs_z1 - 0.3).abs() < 1e-12);
        // The late samples are e = 0.3 and 0: α̇2 error −0.3 and 0, z3 0.6 and 0.
        assert!((j.alpha2_dot_rms - 4.0).abs() < 1e-12);
        assert!((j.alpha2_dot_err_rms - (0.09f64 / 2.0).sqrt()).abs() < 1e-12);
        assert!((j.alpha2_dot_err_max - 0.3).abs() < 1e-12);
        assert!((j.z3_rms - (0.36f64 / 2.0).sqrt()).abs() < 1e-12);
        assert_eq!((j.q_min_rad, j.q_max_rad), (1.0 - 0.15, 1.0 + 0.3));
        // One sample each at the floor (e = −0.15), on a stop and outside
        // the range (e = 0.3): 0.5 s each; none at relief.
        assert_eq!(
            (j.cavitation_s, j.relief_s, j.end_stop_s, j.outside_range_s),
            (0.5, 0.0, 0.5, 0.5)
        );
        assert!((j.max_penetration - 0.05).abs() < 1e-12 && j.at_limits());
    }
}
