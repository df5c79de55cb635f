//! The recorded signals of a run: columnar, row-major `K × width` arrays
//! of `f64`, one per signal, reserved before the run so that recording
//! never reallocates inside the loop.
//!
//! # The signal table
//! [`TABLE`] is the one declaration of what a run records: each signal's
//! name, unit, width (one value per joint or one per sample), meaning, and
//! how the loop computes it from a sample's [`Frame`]. Everything else reads
//! it: [`Recording`]'s storage and [`Recording::signal`], the loop's
//! recording step ([`Recording::push`]), the CSV writer and reader
//! ([`Recording::to_csv`], [`Recording::from_csv`]) and its units
//! ([`unit()`]: a signal's unit may depend on the plant, the law's error
//! transform and the actuator, see [`Unit`]), the resource limits ([`values_per_row`]), and the Python
//! bindings (`hydro.SIGNALS`, `SimulationResult`'s attributes, its pickled
//! state, `units` and `to_pandas`). **Adding a signal is one edit: a line in
//! the `signals!` invocation below** (the Python stub `_hydro.pyi` must then
//! list it too, which hydro-py's tests check). A value the [`Frame`] does
//! not carry yet is one more field there, or one more method of the law's
//! telemetry ([`crate::run::LawSignals`]).

use hydro_core::na::SVector;
use hydro_core::{ErrorTransform, Reference};

use crate::plant::PlantKind;
use crate::run::LawSignals;

/// How many values a signal has per sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Width {
    /// One value per joint: a `K × n` array, CSV columns `name_1 … name_n`.
    Joint,
    /// One value: a length-`K` array, CSV column `name`.
    Scalar,
}

impl Width {
    /// The number of values per sample for `n` joints.
    pub fn of(self, n: usize) -> usize {
        match self {
            Width::Joint => n,
            Width::Scalar => 1,
        }
    }
}

/// The unit of a signal, which may depend on the plant, on the
/// controller's error transform or on the actuator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// The same unit everywhere.
    Fixed(&'static str),
    /// Under the PPF (20), and under the identity transform (z1 = e, ρ = 1).
    Transform {
        /// With the PPF.
        ppf: &'static str,
        /// With the identity transform (the baselines).
        identity: &'static str,
    },
    /// The plant's input ([`PlantKind::input_unit`]): V for the
    /// hydraulic arm's valves, N·m for the torque arm.
    Input,
    /// A force on a cylinder, a torque on a rotary actuator.
    Force {
        /// Cylinder.
        linear: &'static str,
        /// Rotary actuator.
        rotary: &'static str,
    },
}

impl Unit {
    /// The unit on `plant` for a joint with a cylinder (`rotary = false`)
    /// or a rotary actuator, under `transform`.
    pub fn get(self, plant: PlantKind, rotary: bool, transform: ErrorTransform) -> &'static str {
        match self {
            Unit::Fixed(u) => u,
            Unit::Input => plant.input_unit(),
            Unit::Transform { ppf, identity } => {
                if transform == ErrorTransform::Ppf {
                    ppf
                } else {
                    identity
                }
            }
            Unit::Force { linear, rotary: r } => {
                if rotary {
                    r
                } else {
                    linear
                }
            }
        }
    }
}

/// One recorded signal: a row of [`TABLE`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Signal {
    /// Its name: the CSV column prefix, `Recording::signal`'s key and the
    /// Python attribute.
    pub name: &'static str,
    /// Its unit.
    pub unit: Unit,
    /// Per joint or scalar.
    pub width: Width,
    /// What it is, with the paper's equation where there is one.
    pub doc: &'static str,
}

/// What the loop knows at a recorded sample: the values the signals of
/// [`TABLE`] are computed from.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a, D, const N: usize> {
    /// Time t_k (s).
    pub t: f64,
    /// Joint angles q (rad).
    pub q: SVector<f64, N>,
    /// Joint rates q̇ (rad/s).
    pub dq: SVector<f64, N>,
    /// Chamber pressures P1, P2 (Pa).
    pub p: (SVector<f64, N>, SVector<f64, N>),
    /// The reference r(t_k) and its derivatives.
    pub r: &'a Reference<f64, N>,
    /// Tracking error e = q − q_d (15) (rad).
    pub e: SVector<f64, N>,
    /// The envelope bounds (lo, hi) (17) (rad).
    pub env: (SVector<f64, N>, SVector<f64, N>),
    /// The controller's command u_k.
    pub u: SVector<f64, N>,
    /// The true lumped uncertainty Δd (28) (N·m).
    pub delta: SVector<f64, N>,
    /// The law's telemetry.
    pub telemetry: &'a D,
}

/// A value of one sample of a signal: a vector per joint, or a scalar.
trait Values {
    fn append_to(&self, v: &mut Vec<f64>);
}

impl Values for f64 {
    fn append_to(&self, v: &mut Vec<f64>) {
        v.push(*self);
    }
}

impl<const N: usize> Values for SVector<f64, N> {
    fn append_to(&self, v: &mut Vec<f64>) {
        v.extend_from_slice(self.as_slice());
    }
}

/// Declares the signal table: `name: Width, unit, "doc", |frame| value;`
/// per signal, in CSV column order.
macro_rules! signals {
    ($($name:ident: $width:ident, $unit:expr, $doc:literal, |$f:ident| $value:expr;)*) => {
        /// Every recorded signal, in CSV column order (see the module docs).
        pub const TABLE: &[Signal] = &[$(Signal {
            name: stringify!($name),
            unit: $unit,
            width: Width::$width,
            doc: $doc,
        }),*];

        impl Recording {
            /// Appends one sample (the loop's recording step): every
            /// signal of [`TABLE`] computed from `frame`.
            pub fn push<D: LawSignals<N>, const N: usize>(&mut self, frame: &Frame<'_, D, N>) {
                let mut columns = self.columns.iter_mut();
                $(
                    let $f = frame;
                    if let Some(c) = columns.next() {
                        Values::append_to(&$value, c);
                    }
                )*
            }
        }
    };
}

use Unit::{Fixed, Force, Input, Transform};

signals! {
    t: Scalar, Fixed("s"), "time", |f| f.t;
    q: Joint, Fixed("rad"), "joint angle", |f| f.q;
    dq: Joint, Fixed("rad/s"), "joint rate (the plant state's x2)", |f| f.dq;
    qd: Joint, Fixed("rad"), "desired angle (71)", |f| f.r.q;
    dqd: Joint, Fixed("rad/s"), "desired rate", |f| f.r.dq;
    ddqd: Joint, Fixed("rad/s²"), "desired acceleration", |f| f.r.ddq;
    e: Joint, Fixed("rad"), "tracking error q − q_d (15)", |f| f.e;
    env_lo: Joint, Fixed("rad"), "lower envelope bound −δ μ(t) (17)", |f| f.env.0;
    env_hi: Joint, Fixed("rad"), "upper envelope bound δ̄ μ(t) (17)", |f| f.env.1;
    u: Joint, Input, "the command: valve voltage on the hydraulic arm, joint torque on the torque arm", |f| f.u;
    p1: Joint, Fixed("Pa"), "chamber-1 pressure", |f| f.p.0;
    p2: Joint, Fixed("Pa"), "chamber-2 pressure", |f| f.p.1;
    delta_hat: Joint, Fixed("N·m"), "network output Δ̂d (29) (0 without a network)", |f| f.telemetry.delta_hat();
    delta: Joint, Fixed("N·m"), "true lumped uncertainty Δd (28)", |f| f.delta;
    rho: Joint, Transform { ppf: "1/rad", identity: "1" }, "ρ (21) (1 for the baselines)", |f| f.telemetry.rho();
    z1: Joint, Transform { ppf: "1", identity: "rad" }, "transformed error z1 (20) (e for the baselines)", |f| f.telemetry.z1();
    z2: Joint, Transform { ppf: "1/s", identity: "rad/s" }, "filtered error z2 (24)", |f| f.telemetry.z2();
    z3: Joint, Force { linear: "N", rotary: "N·m" }, "force error z3 (24)", |f| f.telemetry.z3();
}

/// The names of the recorded signals ([`TABLE`]'s), in CSV column order.
pub const SIGNALS: [&str; TABLE.len()] = {
    let mut names = [""; TABLE.len()];
    let mut i = 0;
    while i < TABLE.len() {
        names[i] = TABLE[i].name;
        i += 1;
    }
    names
};

/// The row of [`TABLE`] named `name`.
pub fn signal(name: &str) -> Option<&'static Signal> {
    TABLE.iter().find(|s| s.name == name)
}

/// The unit of a recorded signal (one of [`SIGNALS`]) on `plant` for a
/// joint with a cylinder (`rotary = false`) or a rotary actuator, under
/// the controller's error transform; `None` for an unknown name. A law's
/// plant and transform are its [`crate::laws::Entry`]'s.
///
/// ```
/// use hydro_sim::hydro_core::ErrorTransform::{Identity, Ppf};
/// use hydro_sim::plant::PlantKind::{HydraulicArm, TorqueArm};
/// use hydro_sim::record::{unit, SIGNALS};
/// assert!(SIGNALS.iter().all(|s| unit(s, HydraulicArm, false, Ppf).is_some()));
/// assert_eq!(unit("z3", HydraulicArm, true, Ppf), Some("N·m"));
/// assert_eq!(unit("z1", HydraulicArm, false, Identity), Some("rad"));
/// assert_eq!(unit("u", HydraulicArm, false, Ppf), Some("V"));
/// assert_eq!(unit("u", TorqueArm, false, Identity), Some("N·m"));
/// ```
pub fn unit(
    name: &str,
    plant: PlantKind,
    rotary: bool,
    transform: ErrorTransform,
) -> Option<&'static str> {
    signal(name).map(|s| s.unit.get(plant, rotary, transform))
}

/// The number of `f64` values one recorded sample holds for `n` joints.
pub fn values_per_row(n: usize) -> usize {
    TABLE.iter().map(|s| s.width.of(n)).sum()
}

/// The CSV header of `table` for `n` joints: `name` for a scalar signal,
/// `name_1 … name_n` for a per-joint one.
fn csv_header(table: &[Signal], n: usize) -> Vec<String> {
    table
        .iter()
        .flat_map(|s| match s.width {
            Width::Scalar => vec![s.name.to_string()],
            Width::Joint => (1..=n).map(|j| format!("{}_{j}", s.name)).collect(),
        })
        .collect()
}

/// One run's recorded signals (every `record_every`-th control sample): a
/// column per row of [`TABLE`], whose names, units and meanings are there.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// Number of joints n.
    pub n: usize,
    /// One row-major `K × width` buffer per signal, in [`TABLE`] order.
    columns: Vec<Vec<f64>>,
}

impl std::ops::Index<&str> for Recording {
    type Output = [f64];

    /// The signal `name` (see [`Recording::signal`]).
    ///
    /// # Panics
    /// If `name` is not in [`TABLE`].
    fn index(&self, name: &str) -> &[f64] {
        match self.signal(name) {
            Some(s) => s,
            None => panic!("no recorded signal `{name}`"),
        }
    }
}

impl Recording {
    /// An empty recording for `n` joints with room for `rows` samples.
    pub fn with_capacity(n: usize, rows: usize) -> Self {
        Self {
            n,
            columns: TABLE
                .iter()
                .map(|s| Vec::with_capacity(rows * s.width.of(n)))
                .collect(),
        }
    }

    /// The sample times (s), length K.
    pub fn t(&self) -> &[f64] {
        &self["t"]
    }

    /// Number of recorded samples K.
    pub fn len(&self) -> usize {
        self.t().len()
    }

    /// `true` if nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t().is_empty()
    }

    /// The K × width array of a signal by name (see [`TABLE`]).
    pub fn signal(&self, name: &str) -> Option<&[f64]> {
        let i = TABLE.iter().position(|s| s.name == name)?;
        self.columns.get(i).map(Vec::as_slice)
    }

    /// Column `joint` (0-based) of a per-joint signal, as a vector over time.
    pub fn column(&self, name: &str, joint: usize) -> Option<Vec<f64>> {
        let s = self.signal(name)?;
        (joint < self.n).then(|| s.iter().skip(joint).step_by(self.n).copied().collect())
    }

    /// Takes the buffers out, in [`TABLE`] order (for the Python bindings).
    pub fn into_columns(self) -> Vec<Vec<f64>> {
        self.columns
    }

    /// The CSV text: header `t,q_1,...,q_n,qd_1,...` (see [`TABLE`]) then
    /// one row per sample. Floats are written in their shortest round-trip
    /// form (Ryū, e.g. `0.25`, `1e-5`, `NaN`, `inf`), so they read back
    /// bit-exact.
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.len() * values_per_row(self.n) * 20);
        out.push_str(&csv_header(TABLE, self.n).join(","));
        out.push('\n');
        let columns: Vec<(&[f64], usize)> = TABLE
            .iter()
            .zip(&self.columns)
            .map(|(s, c)| (c.as_slice(), s.width.of(self.n)))
            .collect();
        // Ryū instead of `Display`: the same digits' round trip at a third of
        // the cost (formatting was an eighth of a `hydro run`).
        let mut buf = ryu::Buffer::new();
        for k in 0..self.len() {
            let mut first = true;
            for &(col, w) in &columns {
                for v in &col[k * w..(k + 1) * w] {
                    if !first {
                        out.push(',');
                    }
                    first = false;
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
        let scalars = TABLE.iter().filter(|s| s.width == Width::Scalar).count();
        let joints = TABLE.len() - scalars;
        let n = header.len().saturating_sub(scalars) / joints.max(1);
        if values_per_row(n) != header.len() || header.first() != Some(&"t") {
            return Err(format!(
                "unexpected header with {} columns: expected t and {} signals × n joints \
                 ({}; a CSV of another version of hydro has other signals)",
                header.len(),
                joints,
                SIGNALS.join(", "),
            ));
        }
        for (c, (got, want)) in header.iter().zip(csv_header(TABLE, n)).enumerate() {
            if *got != want {
                return Err(format!(
                    "header column {}: `{got}`, expected `{want}`",
                    c + 1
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
            let mut at = 0;
            for (s, col) in TABLE.iter().zip(&mut rec.columns) {
                let w = s.width.of(n);
                col.extend_from_slice(&vals[at..at + w]);
                at += w;
            }
        }
        Ok(rec)
    }

    /// Mutable access by name; panics on an unknown name (internal use with
    /// [`SIGNALS`]), for tests that build a recording by hand.
    #[cfg(test)]
    pub(crate) fn signal_mut(&mut self, name: &str) -> &mut Vec<f64> {
        match TABLE.iter().position(|s| s.name == name) {
            Some(i) => &mut self.columns[i],
            None => unreachable!("unknown signal {name}"),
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
            r.signal_mut("t").push(k as f64 * 1e-3);
            for name in &SIGNALS[1..] {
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
        r.signal_mut("t").push(0.0);
        for name in &SIGNALS[1..] {
            r.signal_mut(name).extend_from_slice(&[1.0, 2.0]);
        }
        let csv = r.to_csv();
        let swapped = csv.replacen("dq_1,dq_2", "dq_2,dq_1", 1);
        let err = Recording::from_csv(&swapped).unwrap_err();
        assert!(err.contains("column 4: `dq_2`, expected `dq_1`"), "{err}");
        let old = csv.replacen(",dqd_1,dqd_2", "", 1);
        let err = Recording::from_csv(&old).unwrap_err();
        let columns = values_per_row(2) - 2;
        assert!(
            err.contains(&format!("unexpected header with {columns} columns")),
            "{err}"
        );
    }

    #[test]
    fn the_table_starts_with_time_and_every_name_is_unique() {
        assert_eq!((TABLE[0].name, TABLE[0].width), ("t", Width::Scalar));
        assert!(TABLE[1..].iter().all(|s| s.width == Width::Joint));
        for (i, s) in TABLE.iter().enumerate() {
            assert!(
                TABLE[..i].iter().all(|o| o.name != s.name),
                "{} twice",
                s.name
            );
            assert!(!s.doc.is_empty(), "{} undocumented", s.name);
        }
        assert_eq!(values_per_row(3), 1 + 3 * (TABLE.len() - 1));
    }

    #[test]
    fn the_command_unit_is_the_plants_input_unit() {
        use crate::laws::get;
        let of = |law: &str| {
            let e = get(law).unwrap();
            unit("u", e.plant, false, e.transform)
        };
        assert_eq!(of("ppf-rise-nn"), Some("V"));
        assert_eq!(of("rise"), Some("V"));
        assert_eq!(of("computed-torque"), Some("N·m"));
        // Every other signal's unit does not depend on the plant.
        for s in TABLE.iter().filter(|s| s.name != "u") {
            for rotary in [false, true] {
                let on = |p| s.unit.get(p, rotary, ErrorTransform::Identity);
                assert_eq!(
                    on(PlantKind::HydraulicArm),
                    on(PlantKind::TorqueArm),
                    "{}",
                    s.name
                );
            }
        }
    }

    #[test]
    fn csv_header_names_scalar_and_per_joint_signals() {
        let table = [
            Signal {
                name: "a",
                unit: Unit::Fixed("s"),
                width: Width::Joint,
                doc: "a",
            },
            Signal {
                name: "b",
                unit: Unit::Fixed("s"),
                width: Width::Scalar,
                doc: "b",
            },
        ];
        assert_eq!(csv_header(&table, 2), ["a_1", "a_2", "b"]);
        assert_eq!(csv_header(&table, 0), ["b"]);
    }

    #[test]
    fn push_records_every_signal_of_a_frame() {
        use hydro_core::Diagnostics;
        let v = |x: f64| SVector::<f64, 2>::from([x, -x]);
        let r = Reference {
            q: v(1.0),
            dq: v(2.0),
            ddq: v(3.0),
            dddq: v(4.0),
        };
        let mut d = Diagnostics::<f64, 2>::default();
        (d.delta_hat, d.rho, d.z1, d.z2, d.z3) = (v(13.0), v(15.0), v(16.0), v(17.0), v(18.0));
        let frame = Frame {
            t: 0.5,
            q: v(5.0),
            dq: v(6.0),
            p: (v(11.0), v(12.0)),
            r: &r,
            e: v(7.0),
            env: (v(8.0), v(9.0)),
            u: v(10.0),
            delta: v(14.0),
            telemetry: &d,
        };
        let mut rec = Recording::with_capacity(2, 1);
        rec.push(&frame);
        assert_eq!(rec.t(), [0.5]);
        let want = [
            ("q", 5.0),
            ("dq", 6.0),
            ("qd", 1.0),
            ("dqd", 2.0),
            ("ddqd", 3.0),
            ("e", 7.0),
            ("env_lo", 8.0),
            ("env_hi", 9.0),
            ("u", 10.0),
            ("p1", 11.0),
            ("p2", 12.0),
            ("delta_hat", 13.0),
            ("delta", 14.0),
            ("rho", 15.0),
            ("z1", 16.0),
            ("z2", 17.0),
            ("z3", 18.0),
        ];
        for (name, x) in want {
            assert_eq!(rec[name], [x, -x], "{name}");
        }
    }
}
