//! The recorded signals of a run: columnar, row-major `K × n` arrays of
//! `f64`, one per signal, reserved before the run so that recording never
//! reallocates inside the loop.

use std::fmt::Write as _;

use hydro_core::ErrorTransform;

/// Names of the recorded per-joint signals, in CSV column order.
pub const SIGNALS: [&str; 17] = [
    "q",
    "dq",
    "qd",
    "dqd",
    "ddqd",
    "e",
    "env_lo",
    "env_hi",
    "u",
    "p1",
    "p2",
    "delta_hat",
    "delta",
    "rho",
    "z1",
    "z2",
    "z3",
];

/// The unit of a recorded signal (one of [`SIGNALS`], or `"t"`) for a joint
/// with a cylinder (`rotary = false`) or a rotary actuator, under the
/// controller's error transform. `z3`, a force error, is in N or N·m; with
/// the PPF (20) z1 is dimensionless, z2 in 1/s and ρ in 1/rad, while the
/// baselines' identity transform has z1 = e (rad), z2 in rad/s and ρ = 1.
/// `None` for an unknown name.
///
/// ```
/// use hydro_sim::hydro_core::ErrorTransform::{Identity, Ppf};
/// use hydro_sim::record::{unit, SIGNALS};
/// assert!(SIGNALS.iter().all(|s| unit(s, false, Ppf).is_some()));
/// assert_eq!(unit("z3", true, Ppf), Some("N·m"));
/// assert_eq!(unit("z1", false, Identity), Some("rad"));
/// ```
pub fn unit(signal: &str, rotary: bool, transform: ErrorTransform) -> Option<&'static str> {
    let ppf = transform == ErrorTransform::Ppf;
    Some(match signal {
        "t" => "s",
        "q" | "qd" | "e" | "env_lo" | "env_hi" => "rad",
        "dq" | "dqd" => "rad/s",
        "ddqd" => "rad/s²",
        "u" => "V",
        "p1" | "p2" => "Pa",
        "delta_hat" | "delta" => "N·m",
        "rho" if ppf => "1/rad",
        "z1" if ppf => "1",
        "z2" if ppf => "1/s",
        "rho" => "1",
        "z1" => "rad",
        "z2" => "rad/s",
        "z3" if rotary => "N·m",
        "z3" => "N",
        _ => return None,
    })
}

/// One run's recorded signals (every `record_every`-th control sample).
///
/// | signal | meaning | unit |
/// |---|---|---|
/// | `t` | time | s |
/// | `q`, `qd` | joint angle, desired angle (71) | rad |
/// | `dq`, `dqd` | joint rate, desired rate | rad/s |
/// | `ddqd` | desired acceleration | rad/s² |
/// | `e` | tracking error q − q_d (15) | rad |
/// | `env_lo`, `env_hi` | envelope bounds −δ μ(t), δ̄ μ(t) (17) | rad |
/// | `u` | valve command | V |
/// | `p1`, `p2` | chamber pressures | Pa |
/// | `delta_hat` | network output Δ̂d (29) (0 without a network) | N·m |
/// | `delta` | true lumped uncertainty Δd (28) | N·m |
/// | `rho` | ρ (21) (1 for the baselines) | 1/rad (baselines: 1) |
/// | `z1`, `z2`, `z3` | transformed and filtered errors (20), (24) | 1, 1/s, N (baselines: rad, rad/s; rotary z3: N·m) |
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// Number of joints n.
    pub n: usize,
    /// Sample times (s), length K.
    pub t: Vec<f64>,
    /// Joint angles, K × n row-major.
    pub q: Vec<f64>,
    /// Joint rates q̇ (the plant state's x2).
    pub dq: Vec<f64>,
    /// Desired angles.
    pub qd: Vec<f64>,
    /// Desired rates q̇d.
    pub dqd: Vec<f64>,
    /// Desired accelerations q̈d.
    pub ddqd: Vec<f64>,
    /// Tracking errors.
    pub e: Vec<f64>,
    /// Lower envelope bound −δ μ(t).
    pub env_lo: Vec<f64>,
    /// Upper envelope bound δ̄ μ(t).
    pub env_hi: Vec<f64>,
    /// Valve commands.
    pub u: Vec<f64>,
    /// Chamber 1 pressures.
    pub p1: Vec<f64>,
    /// Chamber 2 pressures.
    pub p2: Vec<f64>,
    /// Network output Δ̂d.
    pub delta_hat: Vec<f64>,
    /// True lumped uncertainty Δd (28).
    pub delta: Vec<f64>,
    /// ρ.
    pub rho: Vec<f64>,
    /// z1.
    pub z1: Vec<f64>,
    /// z2.
    pub z2: Vec<f64>,
    /// z3.
    pub z3: Vec<f64>,
}

impl Recording {
    /// An empty recording for `n` joints with room for `rows` samples.
    pub fn with_capacity(n: usize, rows: usize) -> Self {
        let v = || Vec::with_capacity(rows * n);
        Self {
            n,
            t: Vec::with_capacity(rows),
            q: v(),
            dq: v(),
            qd: v(),
            dqd: v(),
            ddqd: v(),
            e: v(),
            env_lo: v(),
            env_hi: v(),
            u: v(),
            p1: v(),
            p2: v(),
            delta_hat: v(),
            delta: v(),
            rho: v(),
            z1: v(),
            z2: v(),
            z3: v(),
        }
    }

    /// Number of recorded samples K.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// `true` if nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The K × n array of a signal by name (see [`SIGNALS`]).
    pub fn signal(&self, name: &str) -> Option<&[f64]> {
        Some(match name {
            "q" => &self.q,
            "dq" => &self.dq,
            "qd" => &self.qd,
            "dqd" => &self.dqd,
            "ddqd" => &self.ddqd,
            "e" => &self.e,
            "env_lo" => &self.env_lo,
            "env_hi" => &self.env_hi,
            "u" => &self.u,
            "p1" => &self.p1,
            "p2" => &self.p2,
            "delta_hat" => &self.delta_hat,
            "delta" => &self.delta,
            "rho" => &self.rho,
            "z1" => &self.z1,
            "z2" => &self.z2,
            "z3" => &self.z3,
            _ => return None,
        })
    }

    /// Column `joint` (0-based) of a signal, as a vector over time.
    pub fn column(&self, name: &str, joint: usize) -> Option<Vec<f64>> {
        let s = self.signal(name)?;
        (joint < self.n).then(|| s.iter().skip(joint).step_by(self.n).copied().collect())
    }

    /// The CSV text: header `t,q_1,...,q_n,qd_1,...` then one row per sample.
    /// Floats are written in their shortest round-trip form (Ryū, e.g.
    /// `0.25`, `1e-5`, `NaN`, `inf`), so they read back bit-exact.
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.len() * (1 + SIGNALS.len() * self.n) * 20);
        out.push('t');
        for name in SIGNALS {
            for j in 1..=self.n {
                let _ = write!(out, ",{name}_{j}");
            }
        }
        out.push('\n');
        let columns: Vec<&[f64]> = SIGNALS.iter().filter_map(|s| self.signal(s)).collect();
        // Ryū instead of `Display`: the same digits' round trip at a third of
        // the cost (formatting was an eighth of a `hydro run`).
        let mut buf = ryu::Buffer::new();
        for (k, t) in self.t.iter().enumerate() {
            out.push_str(buf.format(*t));
            for col in &columns {
                for v in &col[k * self.n..(k + 1) * self.n] {
                    out.push(',');
                    out.push_str(buf.format(*v));
                }
            }
            out.push('\n');
        }
        out
    }

    /// Parses the text written by [`to_csv`](Self::to_csv).
    ///
    /// # Errors
    /// A message naming the line and column that failed to parse.
    pub fn from_csv(text: &str) -> Result<Self, String> {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().ok_or("empty CSV")?.split(',').collect();
        let n = (header.len() - 1) / SIGNALS.len();
        if header.first() != Some(&"t") || n * SIGNALS.len() + 1 != header.len() {
            return Err(format!(
                "unexpected header with {} columns: expected t and {} signals × n joints \
                 ({}; a CSV of another version of hydro has other signals)",
                header.len(),
                SIGNALS.len(),
                SIGNALS.join(", ")
            ));
        }
        let expected = SIGNALS
            .iter()
            .flat_map(|name| (1..=n).map(move |j| format!("{name}_{j}")));
        for (c, (got, want)) in header.iter().skip(1).zip(expected).enumerate() {
            if *got != want {
                return Err(format!(
                    "header column {}: `{got}`, expected `{want}`",
                    c + 2
                ));
            }
        }
        let mut rec = Recording::with_capacity(n, 0);
        for (row, line) in lines.enumerate() {
            let vals: Vec<f64> = line
                .split(',')
                .enumerate()
                .map(|(c, v)| {
                    v.parse()
                        .map_err(|e| format!("line {}, column {}: {e}", row + 2, c + 1))
                })
                .collect::<Result<_, _>>()?;
            if vals.len() != header.len() {
                return Err(format!(
                    "line {}: {} fields, expected {}",
                    row + 2,
                    vals.len(),
                    header.len()
                ));
            }
            rec.t.push(vals[0]);
            for (s, name) in SIGNALS.iter().enumerate() {
                let chunk = &vals[1 + s * n..1 + (s + 1) * n];
                rec.signal_mut(name).extend_from_slice(chunk);
            }
        }
        Ok(rec)
    }

    /// Mutable access by name; panics on an unknown name (internal use with [`SIGNALS`]).
    pub(crate) fn signal_mut(&mut self, name: &str) -> &mut Vec<f64> {
        match name {
            "q" => &mut self.q,
            "dq" => &mut self.dq,
            "qd" => &mut self.qd,
            "dqd" => &mut self.dqd,
            "ddqd" => &mut self.ddqd,
            "e" => &mut self.e,
            "env_lo" => &mut self.env_lo,
            "env_hi" => &mut self.env_hi,
            "u" => &mut self.u,
            "p1" => &mut self.p1,
            "p2" => &mut self.p2,
            "delta_hat" => &mut self.delta_hat,
            "delta" => &mut self.delta,
            "rho" => &mut self.rho,
            "z1" => &mut self.z1,
            "z2" => &mut self.z2,
            "z3" => &mut self.z3,
            other => unreachable!("unknown signal {other}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_is_bit_exact() {
        let mut r = Recording::with_capacity(2, 3);
        for k in 0..3 {
            let x = (k as f64 + 0.1).exp() * 1e-7 + std::f64::consts::PI;
            r.t.push(k as f64 * 1e-3);
            for name in SIGNALS {
                r.signal_mut(name).extend_from_slice(&[x, -x / 3.0]);
            }
        }
        let back = Recording::from_csv(&r.to_csv()).unwrap();
        assert_eq!(back, r);
        assert_eq!(r.column("e", 1).unwrap().len(), 3);
    }

    #[test]
    fn csv_with_renamed_or_reordered_columns_is_refused_by_name() {
        let mut r = Recording::with_capacity(2, 1);
        r.t.push(0.0);
        for name in SIGNALS {
            r.signal_mut(name).extend_from_slice(&[1.0, 2.0]);
        }
        let csv = r.to_csv();
        let swapped = csv.replacen("dq_1,dq_2", "dq_2,dq_1", 1);
        let err = Recording::from_csv(&swapped).unwrap_err();
        assert!(err.contains("column 4: `dq_2`, expected `dq_1`"), "{err}");
        let old = csv.replacen(",dqd_1,dqd_2", "", 1);
        let err = Recording::from_csv(&old).unwrap_err();
        assert!(err.contains("unexpected header with 33 columns"), "{err}");
    }
}
