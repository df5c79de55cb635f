//! The RBF network compensator (29)–(31) and its adaptation law with
//! projection and norm saturation (34)–(36) (paper Section III-B,
//! SPEC.md 2.3–2.4).
//!
//! | symbol | meaning | unit |
//! |---|---|---|
//! | χ_i = [1, q_id, q̇_id, q̈_id] | network input of joint i (31) | 1, rad, rad/s, rad/s² |
//! | c_ij, b_ij | centre and width of node j of joint i | as χ |
//! | h_ij = exp(−‖χ_i − c_ij‖²/(2 b_ij²)) | activation (30) | 1 |
//! | Ŵ_i | weights, Δ̂d_i = Ŵ_iᵀ h_i (29) | N·m |
//! | Γ_i | adaptation gain (34) | N·m per unit z2 per s |
//! | W_min, W_max, Ẇ_M | projection bounds (35) and rate bound (36) | N·m, N·m/s |
//!
//! Each joint has its own node count H_i ≤ `H` (the compile-time capacity):
//! the paper uses 27 and 19. Nodes beyond H_i are inactive (h = 0) and their
//! weights stay 0. The constant input "1" of χ has centre coordinate 1, so it
//! drops out of the distance and centres are stored as 3-vectors.

// Indices here are joints 0..N, active nodes 0..count with count <= H
// (checked by `RbfLayout::validate` at build), and positions in the
// separable table, `Level`s or masked with `AXIS_MAX - 1`: in range by
// construction.
#![allow(clippy::indexing_slicing)]

use crate::error::{check, ConfigError};
use crate::real::{c, clamp, exp, sqrt, Real};
use nalgebra::{SMatrix, SVector, Vector3};

/// Node layout of one joint's network.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RbfLayout<T: Real, const H: usize> {
    /// Number of active nodes H_i (≤ H).
    pub count: usize,
    /// Column j: centre (q, q̇, q̈) of node j.
    pub centres: SMatrix<T, 3, H>,
    /// Width b_ij of node j (> 0 for active nodes).
    pub widths: SVector<T, H>,
}

impl<T: Real, const H: usize> RbfLayout<T, H> {
    /// The default layout of SPEC.md 2.3: a 3×3×3 grid over the box
    /// `centre ± half_span` in (q_d, q̇_d, q̈_d), optionally without its 8
    /// corners (27 or 19 nodes), every width the mean of the half-spans.
    ///
    /// # Errors
    /// [`ConfigError::Capacity`] if the nodes do not fit in `H`;
    /// `NonPositive` for a half-span ≤ 0.
    ///
    /// ```
    /// use hydro_core::{na::Vector3, RbfLayout};
    /// // Joint 2 of the paper: box [0, 0.4] × [−0.4, 0.4] × [−0.8, 0.8] minus corners.
    /// let l = RbfLayout::<f64, 27>::grid(Vector3::new(0.2, 0.0, 0.0), Vector3::new(0.2, 0.4, 0.8), true)?;
    /// assert_eq!(l.count, 19);
    /// assert!((l.widths[0] - 0.4666666666666667).abs() < 1e-15);
    /// # Ok::<(), hydro_core::ConfigError>(())
    /// ```
    pub fn grid(
        centre: Vector3<T>,
        half_span: Vector3<T>,
        drop_corners: bool,
    ) -> Result<Self, ConfigError> {
        // (q_d, q̇_d, q̈_d) components, not joints: no joint to name.
        centre
            .iter()
            .try_for_each(|&x| check::finite(x, "rbf.centres"))?;
        half_span
            .iter()
            .try_for_each(|&x| check::positive(x, "rbf.half_span"))?;
        if Self::grid_count(drop_corners) > H {
            return Err(ConfigError::Capacity("rbf.count"));
        }
        Ok(Self::fill_grid(centre, half_span, drop_corners))
    }

    /// 19 nodes without the corners, 27 with.
    const fn grid_count(drop_corners: bool) -> usize {
        if drop_corners {
            19
        } else {
            27
        }
    }

    /// The grid of [`grid`](Self::grid), unchecked; the caller has made
    /// sure that `grid_count(drop_corners) <= H`.
    fn fill_grid(centre: Vector3<T>, half_span: Vector3<T>, drop_corners: bool) -> Self {
        let count = Self::grid_count(drop_corners);
        let width = half_span.sum() / c(3.0);
        let mut centres = SMatrix::<T, 3, H>::zeros();
        let mut n = 0;
        for a in -1i8..=1 {
            for b in -1i8..=1 {
                for d in -1i8..=1 {
                    if drop_corners && a != 0 && b != 0 && d != 0 {
                        continue;
                    }
                    let off = Vector3::new(c::<T>(f64::from(a)), c(f64::from(b)), c(f64::from(d)));
                    // n < count <= H, checked above.
                    centres.set_column(n, &(centre + off.component_mul(&half_span)));
                    n += 1;
                }
            }
        }
        let widths = SVector::from_fn(|j, _| if j < count { width } else { T::zero() });
        Self {
            count,
            centres,
            widths,
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        if self.count > H {
            return Err(ConfigError::Capacity("rbf.count"));
        }
        for j in 0..self.count {
            self.centres
                .column(j)
                .iter()
                .try_for_each(|&x| check::finite(x, "rbf.centres"))?;
            check::positive(self.widths[j], "rbf.widths")?;
        }
        Ok(())
    }
}

impl<T: Real> RbfLayout<T, 27> {
    /// [`grid`](Self::grid) at the capacity of 27 nodes, where it cannot
    /// run out of room: infallible, for constant layouts such as
    /// [`paper::rbf`](crate::paper::rbf). The values are not checked here;
    /// [`RbfConfig::build`] refuses a non-finite centre or a width ≤ 0.
    ///
    /// ```
    /// use hydro_core::{na::Vector3, RbfLayout};
    /// let (c, h) = (Vector3::new(0.2, 0.0, 0.0), Vector3::new(0.2, 0.4, 0.8));
    /// assert_eq!(RbfLayout::<f64, 27>::cube(c, h, true), RbfLayout::grid(c, h, true)?);
    /// # Ok::<(), hydro_core::ConfigError>(())
    /// ```
    pub fn cube(centre: Vector3<T>, half_span: Vector3<T>, drop_corners: bool) -> Self {
        Self::fill_grid(centre, half_span, drop_corners)
    }
}

/// Configuration of the per-joint networks and their update law.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RbfConfig<T: Real, const N: usize, const H: usize> {
    /// Node layout per joint.
    #[cfg_attr(feature = "serde", serde(with = "serde_big_array::BigArray"))]
    pub layout: [RbfLayout<T, H>; N],
    /// Γ_i (34): Γ_i = gamma_i · I.
    pub gamma: SVector<T, N>,
    /// Lower weight bound W_min per joint (35).
    pub w_min: SVector<T, N>,
    /// Upper weight bound W_max per joint (35).
    pub w_max: SVector<T, N>,
    /// Rate bound Ẇ_M per joint (36).
    pub w_dot_max: SVector<T, N>,
}

impl<T: Real, const N: usize, const H: usize> RbfConfig<T, N, H> {
    /// Checks node counts, centres, widths, Γ > 0, W_min < 0 < W_max (the
    /// initial weights 0 must lie inside, Property 5) and Ẇ_M > 0.
    ///
    /// # Errors
    /// The first failing rule: `Capacity("rbf.count")`, `NonPositive("rbf.widths")`,
    /// `InvertedRange("rbf.w_min")`, ….
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.layout.iter().try_for_each(RbfLayout::validate)?;
        check::all_positive(&self.gamma, "rbf.gamma")?;
        check::all_finite(&self.w_min, "rbf.w_min")?;
        check::all_finite(&self.w_max, "rbf.w_max")?;
        check::all_positive(&self.w_dot_max, "rbf.w_dot_max")?;
        if self
            .w_min
            .iter()
            .zip(self.w_max.iter())
            .any(|(lo, hi)| lo >= hi)
        {
            return Err(ConfigError::InvertedRange("rbf.w_min"));
        }
        if self
            .w_min
            .iter()
            .zip(self.w_max.iter())
            .any(|(lo, hi)| *lo > T::zero() || *hi < T::zero())
        {
            return Err(ConfigError::OutOfRange("rbf.w_min"));
        }
        Ok(())
    }

    /// Validates and precomputes 1/(2 b²).
    ///
    /// # Errors
    /// As [`validate`](Self::validate).
    pub fn build(&self) -> Result<RbfNetwork<T, N, H>, ConfigError> {
        self.validate()?;
        let two: T = c(2.0);
        let inv_two_b2 = SMatrix::<T, H, N>::from_fn(|j, i| {
            let l = layout(&self.layout, i);
            if j < l.count {
                T::one() / (two * l.widths[j] * l.widths[j])
            } else {
                T::zero()
            }
        });
        let separable = core::array::from_fn(|i| {
            let l = layout(&self.layout, i);
            Separable::detect(l, inv_two_b2[(0, i)])
        });
        Ok(RbfNetwork {
            cfg: *self,
            inv_two_b2,
            separable,
        })
    }
}

/// Activations of every joint's nodes (column i = joint i) and their time
/// derivatives along the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Activations<T: Real, const N: usize, const H: usize> {
    /// h_i(χ_i) (30), zero for inactive nodes.
    pub h: SMatrix<T, H, N>,
    /// ḣ_i along χ̇_i = [0, q̇_d, q̈_d, q⃛_d].
    pub dh: SMatrix<T, H, N>,
}

/// Everything the controller needs from the network at one step (the fused
/// evaluation of [`RbfNetwork::evaluate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkEval<T: Real, const N: usize, const H: usize> {
    /// Δ̂d = Ŵᵀ h (29).
    pub delta_hat: SVector<T, N>,
    /// d(Δ̂d)/dt = Ŵ̇ᵀ h + Ŵᵀ ḣ along the reference.
    pub delta_hat_dot: SVector<T, N>,
    /// Ŵ̇ of (34)–(36).
    pub w_rate: SMatrix<T, H, N>,
}

/// Running sums of one joint's network over its nodes: Δ̂d = Σ Ŵ_j h_j (29),
/// its rate, ‖Proj(Γ h z2)‖² and Σ Ŵ̇_j h_j.
struct Accumulator<T> {
    gz: T,
    lo: T,
    hi: T,
    /// Half of `inner_bound(lo, hi)`.
    m_half: T,
    /// A weight was not below `m_half` in magnitude.
    near: bool,
    /// sat (36) was ruled out by its fast test (‖Proj‖² finite and small).
    unsaturated: bool,
    y: T,
    dy: T,
    norm2: T,
    rate_dot_h: T,
}

impl<T: Real> Accumulator<T> {
    #[inline(always)]
    fn new(gz: T, lo: T, hi: T) -> Self {
        let z = T::zero();
        Self {
            gz,
            lo,
            hi,
            m_half: inner_bound(lo, hi) * c(0.5),
            near: false,
            unsaturated: false,
            y: z,
            dy: z,
            norm2: z,
            rate_dot_h: z,
        }
    }

    /// Adds node j (weight `w`, activation `h`, its rate `dh`); returns the
    /// projected, not yet saturated, weight rate Proj(Γ h z2) of (34)–(35).
    #[inline(always)]
    fn add(&mut self, w: T, h: T, dh: T) -> T {
        self.y += w * h; // (29)
        self.dy += w * dh;
        let mut z = self.gz * h;
        // Strictly inside (W_min, W_max), the usual case, Proj is the identity;
        // the test is split so that this case costs one `abs` and one
        // comparison (|w| < m/2 implies W_min < w < W_max, see `inner_bound`;
        // half of it, so that the weight advance can tell that its clamp
        // will not act, see `Accumulator::slack`).
        let far = w.abs() < self.m_half;
        if !far {
            self.near = true;
            let inside = w > self.lo && w < self.hi;
            if !inside && ((w >= self.hi && z > T::zero()) || (w <= self.lo && z < T::zero())) {
                z = T::zero(); // Proj (35)
            }
        }
        self.rate_dot_h += z * h;
        self.norm2 += z * z;
        z
    }

    /// One joint's pass over its `count` active nodes, `node(j) = (h_j, ḣ_j)`:
    /// adds each node, stores its projected rate in column `i` of `w_rate`
    /// and, when the rate exceeds `w_dot_max`, scales the column (36).
    #[inline(always)]
    fn nodes<const N: usize, const H: usize>(
        &mut self,
        w_hat: &SMatrix<T, H, N>,
        w_rate: &mut SMatrix<T, H, N>,
        i: usize,
        count: usize,
        w_dot_max: T,
        node: impl Fn(usize) -> (T, T),
    ) {
        for j in 0..count {
            let (h, dh) = node(j);
            w_rate[(j, i)] = self.add(w_hat[(j, i)], h, dh);
        }
        if let Some(s0) = self.saturation(w_dot_max) {
            for j in 0..count {
                self.rescale(&mut w_rate[(j, i)], s0, node(j).0);
            }
        }
    }

    /// The factor of sat (36) when the rate exceeds `w_dot_max` (then the
    /// sum Σ Ŵ̇_j h_j starts again, see [`rescale`](Self::rescale)).
    #[inline(always)]
    fn saturation(&mut self, w_dot_max: T) -> Option<T> {
        // Far below the bound, ‖Proj‖² < 0.99 Ẇ_M² (up to the two roundings
        // of the product), √ of it is below 0.996 Ẇ_M for a square root
        // within 1 ulp, so the test below would fail: skip the root. An
        // overflowing Ẇ_M² is +∞, and every finite ‖·‖² has its root below
        // such an Ẇ_M; ∞ and NaN go the long way.
        if self.norm2 < w_dot_max * w_dot_max * c(0.99) {
            self.unsaturated = true;
            return None;
        }
        let norm = sqrt(self.norm2);
        if norm > w_dot_max {
            self.rate_dot_h = T::zero();
            Some(w_dot_max / norm) // sat (36)
        } else {
            None // the usual case: sat is the identity, no second pass
        }
    }

    /// After [`nodes`](Self::nodes): `Some(|Γ z2|)` when every weight had
    /// |Ŵ_j| < m/2 (m = min(−W_min, W_max)) and sat (36) was ruled out by
    /// its fast test, which also means that every rate is finite. Then each
    /// stored rate is Proj(Γ h_j z2) with h_j ≤ 1 up to a few roundings,
    /// so |Ŵ̇_j| ≤ |Γ z2| (1 + O(ε)); see [`RbfNetwork::advance_weights_within`].
    #[inline(always)]
    fn slack(&self) -> Option<T> {
        if self.near || !self.unsaturated {
            None
        } else {
            Some(self.gz.abs())
        }
    }

    /// Scales a stored rate by `s0` and adds it to Σ Ŵ̇_j h_j.
    #[inline(always)]
    fn rescale(&mut self, rate: &mut T, s0: T, h: T) {
        *rate *= s0;
        self.rate_dot_h += *rate * h;
    }
}

/// Most distinct centre coordinates per axis for the separable evaluation:
/// grids of up to 4 levels per axis (64 nodes; the paper's has 3); a layout
/// with more takes the per-node path (one exponential per node). Every
/// entry of the per-step table is written each step (unused ones with 0),
/// so its size is paid on every update.
const AXIS_MAX: usize = 4;

/// Above this |2 k s d| the factored form of an axis of three levels (see
/// [`Trio`]) would multiply by e^±40 or more: the joint then takes one
/// exponential per level.
const TRIO_MAX_ARG: f64 = 40.0;

/// Below this k Σ d_a², the joint's product of middle factors e^{−k Σ d_a²}
/// is a normal f32 (e^{−80} ≈ 1.8·10⁻³⁵), so that [`Separable::rows`] may
/// carry it in one row. The same limit serves f64 (safe there, and
/// conservative: beyond it every activation of the joint is below 1.8·10⁻³⁵
/// and the direct form costs a few exponentials more).
const JOINT_MAX_ARG: f64 = 80.0;

/// An axis of three equally spaced levels m − s, m, m + s (up to rounding;
/// `values[a]` in that order), for [`Real::FAST_FORMS`]: with
/// d = χ − m, the three factors of (30) are g_m = e^{−k d²} and
/// g_{m±s} = g_m e^{−k s²} e^{±2ksd}; with the g_m of the three axes as
/// one exponential ([`Separable::rows`]), a joint of three such axes takes
/// 4 exponentials instead of 9.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Trio<T> {
    /// The spacing s.
    s: T,
    /// 2 k s.
    two_ks: T,
    /// e^{−k s²}.
    shrink: T,
}

/// A joint whose nodes lie on a grid with one width: the Gaussian then
/// factors over the three axes, h_j = g_q(a_j) g_q̇(b_j) g_q̈(c_j), so the
/// joint needs 3 × (values per axis) exponentials instead of one per node
/// (9 instead of 27 for the paper's layout; 4 with [`Trio`]). Detected at
/// build.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Separable<T: Real, const H: usize> {
    /// 1/(2 b²), shared by every node.
    k: T,
    /// Distinct coordinates of each axis.
    values: [[T; AXIS_MAX]; 3],
    /// How many of `values` are used per axis.
    counts: [usize; 3],
    /// Per axis, its three levels when they are equally spaced and
    /// [`Real::FAST_FORMS`] holds.
    trio: [Option<Trio<T>>; 3],
    /// Per node, the positions of its coordinates in the per-step tables
    /// (see `evaluate_into`): of (q, q̇) in the table of pairs, of q̈ in the
    /// row of the third axis.
    index: [(Pair, Level); H],
}

/// A position in a row of the per-step table (< [`AXIS_MAX`]): an enum, so
/// that the optimiser knows its range and a lookup needs no bounds check
/// and no mask.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(u8)]
enum Level {
    L0,
    L1,
    L2,
    L3,
}

impl Level {
    /// Position `p` (taken modulo [`AXIS_MAX`]).
    fn at(p: usize) -> Self {
        match p & (AXIS_MAX - 1) {
            0 => Level::L0,
            1 => Level::L1,
            2 => Level::L2,
            _ => Level::L3,
        }
    }

    #[inline(always)]
    fn pos(self) -> usize {
        self as usize
    }
}

/// A position in the per-step table of (q, q̇) pairs (< AXIS_MAX²), an enum
/// for the same reason as [`Level`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(u8)]
enum Pair {
    P0,
    P1,
    P2,
    P3,
    P4,
    P5,
    P6,
    P7,
    P8,
    P9,
    P10,
    P11,
    P12,
    P13,
    P14,
    P15,
}

impl Pair {
    /// The pair of levels (a, b): position a·AXIS_MAX + b.
    fn of(a: Level, b: Level) -> Self {
        match a.pos() * AXIS_MAX + b.pos() {
            0 => Pair::P0,
            1 => Pair::P1,
            2 => Pair::P2,
            3 => Pair::P3,
            4 => Pair::P4,
            5 => Pair::P5,
            6 => Pair::P6,
            7 => Pair::P7,
            8 => Pair::P8,
            9 => Pair::P9,
            10 => Pair::P10,
            11 => Pair::P11,
            12 => Pair::P12,
            13 => Pair::P13,
            14 => Pair::P14,
            _ => Pair::P15,
        }
    }

    #[inline(always)]
    fn pos(self) -> usize {
        self as usize
    }
}

/// The per-step table of pairs: entry a·AXIS_MAX + b is the product of the
/// factors of (30) of level a of the first axis and level b of the second,
/// with the sum of their log-derivative terms (the same products and sums,
/// in the same order, as node by node).
#[inline(always)]
fn pair_table<T: Real>(
    a: &[(T, T); AXIS_MAX],
    b: &[(T, T); AXIS_MAX],
) -> [(T, T); AXIS_MAX * AXIS_MAX] {
    let p = |x: &(T, T), y: &(T, T)| (x.0 * y.0, x.1 + y.1);
    [
        p(&a[0], &b[0]),
        p(&a[0], &b[1]),
        p(&a[0], &b[2]),
        p(&a[0], &b[3]),
        p(&a[1], &b[0]),
        p(&a[1], &b[1]),
        p(&a[1], &b[2]),
        p(&a[1], &b[3]),
        p(&a[2], &b[0]),
        p(&a[2], &b[1]),
        p(&a[2], &b[2]),
        p(&a[2], &b[3]),
        p(&a[3], &b[0]),
        p(&a[3], &b[1]),
        p(&a[3], &b[2]),
        p(&a[3], &b[3]),
    ]
}

impl<T: Real, const H: usize> Separable<T, H> {
    fn detect(l: &RbfLayout<T, H>, k: T) -> Option<Self> {
        let count = l.count.min(H);
        let w0 = *l.widths.get(0)?;
        if l.widths.iter().take(count).any(|w| *w != w0) {
            return None;
        }
        let mut sep = Separable {
            k,
            values: [[T::zero(); AXIS_MAX]; 3],
            counts: [0; 3],
            trio: [None; 3],
            index: [(Pair::P0, Level::L0); H],
        };
        // Per node and axis a, the position v of its coordinate `values[a][v]`.
        let mut index = [[Level::L0; 3]; H];
        for (j, node) in index.iter_mut().enumerate().take(count) {
            for (a, level) in node.iter_mut().enumerate() {
                let x = l.centres[(a, j)];
                let n = sep.counts[a];
                let pos = match sep.values[a][..n].iter().position(|v| *v == x) {
                    Some(p) => p,
                    None if n < AXIS_MAX => {
                        sep.values[a][n] = x;
                        sep.counts[a] = n + 1;
                        n
                    }
                    None => return None,
                };
                *level = Level::at(pos);
            }
        }
        sep.sort_levels(&mut index, count);
        for (node, &[a, b, c]) in sep.index.iter_mut().zip(index.iter()) {
            *node = (Pair::of(a, b), c);
        }
        if T::FAST_FORMS {
            for a in 0..3 {
                sep.trio[a] = sep.trio(a);
            }
        }
        Some(sep)
    }

    /// Puts every axis' levels in ascending order (renumbering the nodes'
    /// positions): the per-step table does not depend on the order, and a
    /// [`Trio`] then has its levels at 0, 1, 2.
    fn sort_levels(&mut self, index: &mut [[Level; 3]; H], count: usize) {
        for a in 0..3 {
            let n = self.counts[a];
            let mut order = [0u8, 1, 2, 3];
            let values = self.values[a];
            order[..n].sort_unstable_by(|&x, &y| {
                values[usize::from(x) & (AXIS_MAX - 1)]
                    .partial_cmp(&values[usize::from(y) & (AXIS_MAX - 1)])
                    .unwrap_or(core::cmp::Ordering::Equal)
            });
            // rank[old position] = new position.
            let mut rank = [Level::L0; AXIS_MAX];
            for (new, &old) in order.iter().enumerate().take(n) {
                self.values[a][new] = values[usize::from(old) & (AXIS_MAX - 1)];
                rank[usize::from(old) & (AXIS_MAX - 1)] = Level::at(new);
            }
            for node in index.iter_mut().take(count) {
                node[a] = rank[node[a].pos()];
            }
        }
    }

    /// Axis `a` as a [`Trio`]: three levels (ascending) whose two spacings
    /// agree to within the rounding of the coordinates (4 ε (|lo| + |hi|),
    /// the order of the rounding of χ − c itself).
    fn trio(&self, a: usize) -> Option<Trio<T>> {
        if self.counts[a] != 3 {
            return None;
        }
        let [vl, vm, vh, _] = self.values[a];
        let tol = c::<T>(4.0) * T::default_epsilon() * (vl.abs() + vh.abs());
        if ((vm - vl) - (vh - vm)).abs() > tol {
            return None;
        }
        let s = (vh - vl) * c(0.5);
        Some(Trio {
            s,
            two_ks: c::<T>(2.0) * self.k * s,
            shrink: exp(-self.k * s * s),
        })
    }

    /// The three rows of the per-step table at χ, χ̇ (`axis` for each axis).
    /// With every axis factored ([`Trio`], [`Real::FAST_FORMS`]) the
    /// three middle factors of (30), g_a = e^{−k d_a²}, are one exponential,
    /// G = e^{−k Σ d_a²}, carried by the third row: rows 0 and 1 hold the
    /// ratios to their middle factor (e^{−k s²} e^{∓2ksd}, 1, e^{−k s²}
    /// e^{±2ksd}), row 2 the same times G, so that each product of three
    /// entries is still h_j (30): 4 exponentials per joint instead of 6.
    /// Only while k Σ d_a² < [`JOINT_MAX_ARG`] (G a normal f32, not flushed)
    /// and every |2ksd| < [`TRIO_MAX_ARG`]; otherwise (and always in the
    /// `f64-libm` build) one exponential per level ([`axis`](Self::axis)).
    #[inline(always)]
    fn rows(&self, chi: &Vector3<T>, dchi: &Vector3<T>) -> [[(T, T); AXIS_MAX]; 3] {
        if let [Some(t0), Some(t1), Some(t2)] = &self.trio {
            let v = &self.values;
            let d = [chi[0] - v[0][1], chi[1] - v[1][1], chi[2] - v[2][1]];
            let y = [t0.two_ks * d[0], t1.two_ks * d[1], t2.two_ks * d[2]];
            let arg = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) * self.k;
            let lim: T = c(TRIO_MAX_ARG);
            if y[0].abs() < lim && y[1].abs() < lim && y[2].abs() < lim && arg < c(JOINT_MAX_ARG) {
                let two: T = c(2.0);
                let z = T::zero();
                let row = |t: &Trio<T>, d: T, y: T, dx: T, scale: T| {
                    let u = exp(y);
                    let gs = scale * t.shrink;
                    // −2k (χ − c) χ̇ = A (d + m − c), A = −2k χ̇.
                    let big_a = -two * self.k * dx;
                    let (r, rs) = (big_a * d, big_a * t.s);
                    [(gs / u, r + rs), (scale, r), (gs * u, r - rs), (z, z)]
                };
                let g = exp(-arg); // (30), the product of the middle levels
                return [
                    row(t0, d[0], y[0], dchi[0], T::one()),
                    row(t1, d[1], y[1], dchi[1], T::one()),
                    row(t2, d[2], y[2], dchi[2], g),
                ];
            }
        }
        let (k, n, v) = (self.k, &self.counts, &self.values);
        [
            Self::axis(k, n[0], &v[0], chi[0], dchi[0]),
            Self::axis(k, n[1], &v[1], chi[1], dchi[1]),
            Self::axis(k, n[2], &v[2], chi[2], dchi[2]),
        ]
    }

    /// Row `a` of the per-step table at χ_a, χ̇_a: entry v is the 1-D factor
    /// of (30), exp(−k (χ_a − c_v)²), and the log-derivative term
    /// −2k (χ_a − c_v) χ̇_a of level c_v = `values[a][v]`; 0 beyond the
    /// axis' levels (never read). One exponential per level; not inlined,
    /// so that the three calls of [`rows`](Self::rows) share one copy (on
    /// the firmware the factored rows are the usual case, this the rare one).
    /// (The axis' `k`, level count and levels are passed, not its index:
    /// no bounds check in the control path.)
    #[inline(never)]
    fn axis(k: T, n: usize, values: &[T; AXIS_MAX], x: T, dx: T) -> [(T, T); AXIS_MAX] {
        let two: T = c(2.0);
        core::array::from_fn(|v| {
            if v < n {
                let d = x - values[v];
                (exp(-d * d * k), -two * k * d * dx) // (30)
            } else {
                (T::zero(), T::zero())
            }
        })
    }
}

/// A validated network (built from [`RbfConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RbfNetwork<T: Real, const N: usize, const H: usize> {
    cfg: RbfConfig<T, N, H>,
    inv_two_b2: SMatrix<T, H, N>,
    separable: [Option<Separable<T, H>>; N],
}

impl<T: Real, const N: usize, const H: usize> RbfNetwork<T, N, H> {
    /// The configuration it was built from.
    pub fn config(&self) -> &RbfConfig<T, N, H> {
        &self.cfg
    }

    /// Activations h (30) at χ_i = [1, q_d, q̇_d, q̈_d] and their rates along
    /// the reference (which needs q⃛_d).
    pub fn activations(
        &self,
        qd: &SVector<T, N>,
        dqd: &SVector<T, N>,
        ddqd: &SVector<T, N>,
        dddqd: &SVector<T, N>,
    ) -> Activations<T, N, H> {
        let mut h = SMatrix::<T, H, N>::zeros();
        let mut dh = SMatrix::<T, H, N>::zeros();
        let two: T = c(2.0);
        for (i, l) in self.cfg.layout.iter().enumerate() {
            let chi = Vector3::new(qd[i], dqd[i], ddqd[i]); // (31)
            let dchi = Vector3::new(dqd[i], ddqd[i], dddqd[i]);
            for j in 0..l.count.min(H) {
                let d = chi - l.centres.column(j);
                let k = self.inv_two_b2[(j, i)];
                let hij = exp(-d.norm_squared() * k); // (30)
                h[(j, i)] = hij;
                dh[(j, i)] = -hij * two * k * d.dot(&dchi);
            }
        }
        Activations { h, dh }
    }

    /// Output, its rate and the weight rate in one pass over the active
    /// nodes: the same values as [`activations`](Self::activations),
    /// [`output`](Self::output) and [`weight_rate`](Self::weight_rate)
    /// up to rounding (the activations of a grid layout are computed as
    /// products of per-axis factors), without their H × N activation
    /// matrices. The convenience form of [`evaluate_into`](Self::evaluate_into),
    /// which is what the controller calls every step: this one returns a
    /// fresh H × N weight-rate matrix, zero in the rows of inactive nodes.
    pub fn evaluate(
        &self,
        w_hat: &SMatrix<T, H, N>,
        qd: &SVector<T, N>,
        dqd: &SVector<T, N>,
        ddqd: &SVector<T, N>,
        dddqd: &SVector<T, N>,
        z2: &SVector<T, N>,
    ) -> NetworkEval<T, N, H> {
        let mut w_rate = SMatrix::zeros();
        let (delta_hat, delta_hat_dot) =
            self.evaluate_into(w_hat, qd, dqd, ddqd, dddqd, z2, &mut w_rate);
        NetworkEval {
            delta_hat,
            delta_hat_dot,
            w_rate,
        }
    }

    /// [`evaluate`](Self::evaluate) writing Ŵ̇ into `w_rate` (rows of the
    /// active nodes only; the others are left as they are) and returning
    /// (Δ̂d, d(Δ̂d)/dt): the form the controller calls every step, which
    /// keeps the H × N rate matrix in one place (a local of `update`)
    /// instead of moving it through return values.
    #[allow(clippy::too_many_arguments)] // the network's inputs, as in `evaluate`
    pub fn evaluate_into(
        &self,
        w_hat: &SMatrix<T, H, N>,
        qd: &SVector<T, N>,
        dqd: &SVector<T, N>,
        ddqd: &SVector<T, N>,
        dddqd: &SVector<T, N>,
        z2: &SVector<T, N>,
        w_rate: &mut SMatrix<T, H, N>,
    ) -> (SVector<T, N>, SVector<T, N>) {
        let (delta_hat, delta_hat_dot, _) =
            self.evaluate_for_step(w_hat, qd, dqd, ddqd, dddqd, z2, w_rate);
        (delta_hat, delta_hat_dot)
    }

    /// [`evaluate_into`](Self::evaluate_into) with, per joint, what
    /// [`advance_weights_within`](Self::advance_weights_within) needs to
    /// know that its clamp will not act (`Accumulator::slack`).
    #[allow(clippy::too_many_arguments)] // the network's inputs, as in `evaluate`
    pub(crate) fn evaluate_for_step(
        &self,
        w_hat: &SMatrix<T, H, N>,
        qd: &SVector<T, N>,
        dqd: &SVector<T, N>,
        ddqd: &SVector<T, N>,
        dddqd: &SVector<T, N>,
        z2: &SVector<T, N>,
        w_rate: &mut SMatrix<T, H, N>,
    ) -> (SVector<T, N>, SVector<T, N>, [Option<T>; N]) {
        let mut delta_hat = SVector::zeros();
        let mut delta_hat_dot = SVector::zeros();
        let mut slack = [None; N];
        let two: T = c(2.0);
        for (i, l) in self.cfg.layout.iter().enumerate() {
            let count = l.count.min(H);
            let chi = Vector3::new(qd[i], dqd[i], ddqd[i]); // (31)
            let dchi = Vector3::new(dqd[i], ddqd[i], dddqd[i]);
            let mut acc = Accumulator::new(
                self.cfg.gamma[i] * z2[i], // Γ z2 (34)
                self.cfg.w_min[i],
                self.cfg.w_max[i],
            );
            // `h_of(j)`: the activation of node j, (30), with its rate along χ̇
            // (separable: as the log-derivative factor).
            match self.separable[i].as_ref() {
                Some(sep) => {
                    // Row a, entry v: the 1-D factor of (30) and the
                    // log-derivative term of axis a's level v (`Separable::axis`).
                    // (Three arrays, not one built by `from_fn`: that one was
                    // assembled apart and then copied.)
                    let table = sep.rows(&chi, &dchi);
                    // (q, q̇) once per pair of levels, not once per node.
                    let pairs = pair_table(&table[0], &table[1]);
                    let h_of = |j: usize| {
                        // In bounds: a `Pair` is below AXIS_MAX², a `Level` below AXIS_MAX.
                        let (ab, c) = sep.index[j];
                        let (ab, c) = (&pairs[ab.pos()], &table[2][c.pos()]);
                        (ab.0 * c.0, ab.1 + c.1) // (30), factored
                    };
                    acc.nodes(w_hat, w_rate, i, count, self.cfg.w_dot_max[i], |j| {
                        let (hij, log_rate) = h_of(j);
                        (hij, hij * log_rate)
                    });
                }
                None => {
                    let h_of = |j: usize| {
                        // Centre j and its 1/(2b²) by `get` (j < count ≤ H,
                        // i < N: always there), so that this closure, when
                        // not inlined, has no bounds check to panic on.
                        let (Some(cj), Some(&k)) = (
                            l.centres.as_slice().get(3 * j..3 * j + 3),
                            self.inv_two_b2.as_slice().get(i * H + j),
                        ) else {
                            return (T::zero(), T::zero());
                        };
                        let d = chi - Vector3::from_column_slice(cj);
                        let hij = exp(-d.norm_squared() * k); // (30)
                        (hij, -hij * two * k * d.dot(&dchi))
                    };
                    acc.nodes(w_hat, w_rate, i, count, self.cfg.w_dot_max[i], h_of);
                }
            }
            delta_hat[i] = acc.y;
            delta_hat_dot[i] = acc.rate_dot_h + acc.dy;
            slack[i] = acc.slack();
        }
        (delta_hat, delta_hat_dot, slack)
    }

    /// Network output Δ̂d_i = Ŵ_iᵀ h_i (29).
    pub fn output(&self, w_hat: &SMatrix<T, H, N>, h: &SMatrix<T, H, N>) -> SVector<T, N> {
        SVector::from_fn(|i, _| w_hat.column(i).dot(&h.column(i))) // (29)
    }

    /// The weight rate Ŵ̇_i = sat(Proj(Γ_i h_i z2_i)) of (34)–(36).
    ///
    /// ```
    /// use hydro_core::{na::{SMatrix, Vector1, Vector3}, RbfConfig, RbfLayout};
    /// let net = RbfConfig::<f64, 1, 27> {
    ///     layout: [RbfLayout::grid(Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.4, 0.48, 0.576), false)?],
    ///     gamma: Vector1::new(30.0), w_min: Vector1::new(-300.0), w_max: Vector1::new(300.0),
    ///     w_dot_max: Vector1::new(2e6),
    /// }.build()?;
    /// let a = net.activations(&Vector1::new(1.0), &Vector1::zeros(), &Vector1::zeros(), &Vector1::zeros());
    /// let rate = net.weight_rate(&SMatrix::zeros(), &a.h, &Vector1::new(0.5));
    /// assert_eq!(rate[(13, 0)], 30.0 * 1.0 * 0.5); // the centre node has h = 1
    /// # Ok::<(), hydro_core::ConfigError>(())
    /// ```
    pub fn weight_rate(
        &self,
        w_hat: &SMatrix<T, H, N>,
        h: &SMatrix<T, H, N>,
        z2: &SVector<T, N>,
    ) -> SMatrix<T, H, N> {
        let mut rate = SMatrix::<T, H, N>::zeros();
        for i in 0..N {
            let (lo, hi) = (self.cfg.w_min[i], self.cfg.w_max[i]);
            let mut zeta = h.column(i) * (self.cfg.gamma[i] * z2[i]); // Γ τ (34)
            for (z, w) in zeta.iter_mut().zip(w_hat.column(i).iter()) {
                if (*w >= hi && *z > T::zero()) || (*w <= lo && *z < T::zero()) {
                    *z = T::zero(); // Proj (35)
                }
            }
            let norm = zeta.norm();
            let wm = self.cfg.w_dot_max[i];
            if norm > wm {
                zeta *= wm / norm; // sat (36)
            }
            rate.set_column(i, &zeta);
        }
        rate
    }

    /// Advances joint `i`'s active weights by forward Euler over `dt` and
    /// clamps them into [W_min, W_max] (Property 5). Inactive nodes keep
    /// their zero weights. Does nothing for `i ≥ N`.
    pub fn advance_weights(
        &self,
        w_hat: &mut SMatrix<T, H, N>,
        w_rate: &SMatrix<T, H, N>,
        i: usize,
        dt: T,
    ) {
        let (Some(l), Some(&lo), Some(&hi)) = (
            self.cfg.layout.get(i),
            self.cfg.w_min.get(i),
            self.cfg.w_max.get(i),
        ) else {
            return;
        };
        let count = l.count.min(H);
        let (Some(w), Some(r)) = (
            w_hat.as_mut_slice().chunks_exact_mut(H).nth(i),
            w_rate.as_slice().chunks_exact(H).nth(i),
        ) else {
            return;
        };
        // (34) by forward Euler, then the clamp. Every reachable weight is
        // strictly inside |w| < m := min(−W_min, W_max) ≤ the bounds, where
        // the clamp is the identity: the first pass stores w + Ŵ̇ dt and
        // only tests |w| < m (exact, no rounding); only when a weight is not
        // inside (or NaN) does the second pass clamp what was stored, which
        // gives clamp(w + Ŵ̇ dt, W_min, W_max) bit for bit.
        let m = inner_bound(lo, hi);
        let mut inside = true;
        for (w, r) in w.iter_mut().zip(r).take(count) {
            let x = *w + *r * dt; // (34)
            inside &= x.abs() < m;
            *w = x;
        }
        if !inside {
            for w in w.iter_mut().take(count) {
                *w = clamp(*w, lo, hi); // Property 5
            }
        }
    }

    /// [`advance_weights`](Self::advance_weights) after
    /// [`evaluate_for_step`](Self::evaluate_for_step) with the same weights
    /// and rates, given its `slack` for joint `i`: the same result bit for
    /// bit, without the clamp when it cannot act. With every |Ŵ_j| < m/2
    /// and |Ŵ̇_j| ≤ |Γ z2| (1 + O(ε)), |Γ z2| dt ≤ m/8 gives
    /// |Ŵ_j + Ŵ̇_j dt| < 0.63 m < m ≤ min(−W_min, W_max) even after
    /// rounding: the clamp is the identity. Otherwise every weight is
    /// clamped, which is `advance_weights`' result too (there the clamp
    /// acts on all or, when every weight is inside, on none, and inside it
    /// is the identity); one pass of (34) serves both cases.
    pub(crate) fn advance_weights_within(
        &self,
        w_hat: &mut SMatrix<T, H, N>,
        w_rate: &SMatrix<T, H, N>,
        i: usize,
        dt: T,
        slack: Option<T>,
    ) {
        let (Some(l), Some(&lo), Some(&hi)) = (
            self.cfg.layout.get(i),
            self.cfg.w_min.get(i),
            self.cfg.w_max.get(i),
        ) else {
            return;
        };
        let count = l.count.min(H);
        let (Some(w), Some(r)) = (
            w_hat.as_mut_slice().chunks_exact_mut(H).nth(i),
            w_rate.as_slice().chunks_exact(H).nth(i),
        ) else {
            return;
        };
        for (w, r) in w.iter_mut().zip(r).take(count) {
            *w += *r * dt; // (34)
        }
        let clear = slack.is_some_and(|g| g * dt <= inner_bound(lo, hi) * c(0.125));
        if !clear {
            for w in w.iter_mut().take(count) {
                *w = clamp(*w, lo, hi); // Property 5
            }
        }
    }

    /// Clamps every weight into [W_min, W_max] (after a discrete update, so
    /// that Property 5 holds exactly, SPEC.md 2.4).
    pub fn clamp_weights(&self, w_hat: &mut SMatrix<T, H, N>) {
        for (i, mut col) in w_hat.column_iter_mut().enumerate() {
            let (lo, hi) = (self.cfg.w_min[i], self.cfg.w_max[i]);
            col.apply(|w| *w = clamp(*w, lo, hi));
        }
    }
}

/// min(−lo, hi) for lo ≤ 0 ≤ hi (what [`RbfConfig::validate`] admits):
/// |w| < min(−lo, hi) implies lo < w < hi, with one `abs` and one
/// comparison, both exact.
#[inline(always)]
fn inner_bound<T: Real>(lo: T, hi: T) -> T {
    let neg = -lo;
    if neg < hi {
        neg
    } else {
        hi
    }
}

#[inline]
fn layout<T: Real, const N: usize, const H: usize>(
    l: &[RbfLayout<T, H>; N],
    i: usize,
) -> &RbfLayout<T, H> {
    &l[i]
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::Vector2;
    use proptest::prelude::*;

    pub(crate) fn paper_rbf() -> RbfConfig<f64, 2, 27> {
        RbfConfig {
            layout: [
                RbfLayout::grid(
                    Vector3::new(1.0, 0.0, 0.0),
                    Vector3::new(0.4, 0.48, 0.576),
                    false,
                )
                .unwrap(),
                RbfLayout::grid(
                    Vector3::new(0.2, 0.0, 0.0),
                    Vector3::new(0.2, 0.4, 0.8),
                    true,
                )
                .unwrap(),
            ],
            gamma: Vector2::new(30.0, 25.0),
            w_min: Vector2::new(-300.0, -200.0),
            w_max: Vector2::new(300.0, 200.0),
            w_dot_max: Vector2::repeat(2e6),
        }
    }

    #[test]
    fn layout_matches_spec_counts_and_widths() {
        let cfg = paper_rbf();
        assert_eq!(cfg.layout[0].count, 27);
        assert_eq!(cfg.layout[1].count, 19);
        assert!((cfg.layout[0].widths[26] - 0.48533333333333334).abs() < 1e-15);
        assert!((cfg.layout[1].widths[18] - 0.4666666666666667).abs() < 1e-15);
        // No corner in joint 2's layout: every centre has at least one coordinate at the box centre.
        let centre = Vector3::new(0.2, 0.0, 0.0);
        for j in 0..19 {
            let d = cfg.layout[1].centres.column(j) - centre;
            assert!(
                d.iter().any(|x| x.abs() < 1e-15),
                "node {j} is a corner: {d}"
            );
        }
    }

    #[test]
    fn activation_is_closed_form_gaussian() {
        let net = paper_rbf().build().unwrap();
        let (q, dq, ddq) = (
            Vector2::new(1.1, 0.3),
            Vector2::new(0.2, -0.1),
            Vector2::new(-0.3, 0.5),
        );
        let a = net.activations(&q, &dq, &ddq, &Vector2::zeros());
        for i in 0..2 {
            let l = &net.config().layout[i];
            for j in 0..27 {
                let want = if j < l.count {
                    let c = l.centres.column(j);
                    let d2 =
                        (q[i] - c[0]).powi(2) + (dq[i] - c[1]).powi(2) + (ddq[i] - c[2]).powi(2);
                    (-d2 / (2.0 * l.widths[j].powi(2))).exp()
                } else {
                    0.0
                };
                assert!(
                    (a.h[(j, i)] - want).abs() < 1e-15,
                    "h[{j},{i}] have {} want {want}",
                    a.h[(j, i)]
                );
            }
        }
    }

    #[test]
    fn activation_rate_matches_finite_difference() {
        let net = paper_rbf().build().unwrap();
        let (q, dq, ddq, j) = (
            Vector2::new(1.1, 0.3),
            Vector2::new(0.2, -0.1),
            Vector2::new(-0.3, 0.5),
            Vector2::new(0.7, -2.0),
        );
        let at = |t: f64| {
            net.activations(
                &(q + dq * t + ddq * (t * t / 2.0)),
                &(dq + ddq * t + j * (t * t / 2.0)),
                &(ddq + j * t),
                &j,
            )
        };
        let h = 1e-6;
        let fd = (at(h).h - at(-h).h) / (2.0 * h);
        let have = at(0.0).dh;
        assert!(
            (have - fd).abs().max() < 1e-8,
            "max diff {:e}",
            (have - fd).abs().max()
        );
    }

    /// The fused evaluation equals the separate functions, for the paper's
    /// network (Ẇ_M = 2e6: the rate bound inactive) and one with Ẇ_M = 100
    /// (the rate bound active).
    #[test]
    fn evaluate_matches_separate_functions() {
        let paper_net = paper_rbf().build().unwrap();
        let mut slow = paper_rbf();
        slow.w_dot_max = Vector2::repeat(100.0);
        let slow_net = slow.build().unwrap();
        let (q, dq, ddq, j) = (
            Vector2::new(1.1, 0.3),
            Vector2::new(0.2, -0.1),
            Vector2::new(-0.3, 0.5),
            Vector2::new(0.7, -2.0),
        );
        let mut w =
            SMatrix::<f64, 27, 2>::from_fn(|r, c| ((r * 7 + c * 3) % 11) as f64 * 30.0 - 150.0);
        w[(4, 0)] = 300.0; // at a bound, so the projection acts
        for (z2, net2) in [
            (Vector2::new(0.7, -1.3), &paper_net),
            (Vector2::new(50.0, -80.0), &slow_net),
        ] {
            let a = net2.activations(&q, &dq, &ddq, &j);
            let rate = net2.weight_rate(&w, &a.h, &z2);
            let want_dot = Vector2::from_fn(|i, _| {
                rate.column(i).dot(&a.h.column(i)) + w.column(i).dot(&a.dh.column(i))
            });
            let e = net2.evaluate(&w, &q, &dq, &ddq, &j, &z2);
            let tol = |x: f64| 1e-12 * x.abs().max(1.0);
            assert!(
                (e.delta_hat - net2.output(&w, &a.h)).abs().max() < tol(e.delta_hat.abs().max())
            );
            assert!((e.delta_hat_dot - want_dot).abs().max() < tol(want_dot.abs().max()));
            assert!((e.w_rate - rate).abs().max() < tol(rate.abs().max()));
        }
    }

    #[test]
    fn projection_at_both_bounds() {
        let net = paper_rbf().build().unwrap();
        let a = net.activations(
            &Vector2::new(1.0, 0.2),
            &Vector2::zeros(),
            &Vector2::zeros(),
            &Vector2::zeros(),
        );
        let mut w = SMatrix::<f64, 27, 2>::zeros();
        w[(13, 0)] = 300.0; // at W_max
        w[(12, 0)] = -300.0; // at W_min
                             // z2 > 0 pushes every weight up: the one at W_max is stopped, the one at W_min moves.
        let up = net.weight_rate(&w, &a.h, &Vector2::new(1.0, 0.0));
        assert_eq!(up[(13, 0)], 0.0);
        assert!(up[(12, 0)] > 0.0);
        // z2 < 0: the reverse.
        let down = net.weight_rate(&w, &a.h, &Vector2::new(-1.0, 0.0));
        assert!(down[(13, 0)] < 0.0);
        assert_eq!(down[(12, 0)], 0.0);
    }

    #[test]
    fn saturation_scales_to_rate_bound() {
        let mut cfg = paper_rbf();
        cfg.w_dot_max = Vector2::new(1.0, 2e6);
        let net = cfg.build().unwrap();
        let a = net.activations(
            &Vector2::new(1.0, 0.2),
            &Vector2::zeros(),
            &Vector2::zeros(),
            &Vector2::zeros(),
        );
        let z2 = Vector2::new(5.0, 5.0);
        let rate = net.weight_rate(&SMatrix::zeros(), &a.h, &z2);
        let unsat = a.h.column(0) * (30.0 * 5.0);
        assert!(
            (rate.column(0).norm() - 1.0).abs() < 1e-12,
            "‖Ŵ̇‖ = {}",
            rate.column(0).norm()
        );
        // direction kept: s0 ζ
        assert!((rate.column(0) - unsat / unsat.norm()).abs().max() < 1e-12);
        // below the bound: untouched (s0 = 1)
        assert!((rate.column(1) - a.h.column(1) * (25.0 * 5.0)).abs().max() < 1e-12);
    }

    /// The advance without the clamp, when the evaluation's slack allows it,
    /// is the advance with it bit for bit: weights far inside and at the
    /// bounds, small and huge Γ z2, short and absurd dt, f32 and f64; both
    /// branches of `advance_weights_within` are taken.
    fn advance_within_matches_advance<T: Real>(net: &RbfNetwork<T, 2, 27>) {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut unit = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0 // [−1, 1)
        };
        let (mut fast, mut slow) = (0, 0);
        for case in 0..4000 {
            // Weight spread: far inside (m/4), near m/2, at and beyond the bounds.
            let spread = [0.25, 0.55, 1.0, 1.2][case % 4];
            let w = SMatrix::<T, 27, 2>::from_fn(|_, col| c(unit() * spread * [300.0, 200.0][col]));
            let v = |s: f64, u: &mut dyn FnMut() -> f64| Vector2::new(c(s * u()), c(s * u()));
            let (q, dq, ddq, j) = (
                Vector2::new(c::<T>(1.0), c(0.2)) + v(0.5, &mut unit),
                v(0.5, &mut unit),
                v(0.6, &mut unit),
                v(0.6, &mut unit),
            );
            let z2 = v([1e-3, 1.0, 1e3, 1e6][(case / 4) % 4], &mut unit);
            let dt: T = c([1e-4, 1e-3, 0.1, 10.0][(case / 16) % 4]);
            let mut rate = SMatrix::zeros();
            let (_, _, slack) = net.evaluate_for_step(&w, &q, &dq, &ddq, &j, &z2, &mut rate);
            for (i, &slack) in slack.iter().enumerate() {
                let (mut a, mut b) = (w, w);
                net.advance_weights(&mut a, &rate, i, dt);
                net.advance_weights_within(&mut b, &rate, i, dt, slack);
                // Equal with the same sign: the same bits (no NaN here).
                let same = a.iter().zip(b.iter()).all(|(x, y)| {
                    x == y && x.is_finite() && x.is_sign_negative() == y.is_sign_negative()
                });
                assert!(same, "case {case}, joint {i}");
                let m = inner_bound(net.cfg.w_min[i], net.cfg.w_max[i]);
                if slack.is_some_and(|g| g * dt <= m * c(0.125)) {
                    fast += 1;
                } else {
                    slow += 1;
                }
            }
        }
        assert!(fast > 1000 && slow > 1000, "fast {fast}, slow {slow}");
    }

    #[test]
    fn advance_within_matches_advance_f32_f64() {
        advance_within_matches_advance(&crate::paper::rbf::<f32>().build().unwrap());
        advance_within_matches_advance(&crate::paper::rbf::<f64>().build().unwrap());
    }

    /// A grid of up to AXIS_MAX levels per axis takes the separable path, one
    /// of more the per-node path; both give the closed form of (29)–(30).
    #[test]
    fn separable_up_to_four_levels_per_axis_per_node_beyond() {
        for (levels, separable) in [(4_usize, true), (5, false)] {
            let mut centres = SMatrix::<f64, 3, 8>::zeros();
            for j in 0..levels {
                centres[(0, j)] = -1.0 + 0.5 * j as f64; // along q only
            }
            let layout = RbfLayout {
                centres,
                widths: nalgebra::SVector::<f64, 8>::repeat(0.6),
                count: levels,
            };
            let net = RbfConfig::<f64, 1, 8> {
                layout: [layout],
                gamma: nalgebra::Vector1::new(30.0),
                w_min: nalgebra::Vector1::new(-300.0),
                w_max: nalgebra::Vector1::new(300.0),
                w_dot_max: nalgebra::Vector1::new(2e6),
            }
            .build()
            .unwrap();
            assert_eq!(net.separable[0].is_some(), separable, "{levels} levels");
            let w = SMatrix::<f64, 8, 1>::from_fn(|r, _| 10.0 * r as f64 - 20.0);
            let (q, dq, ddq, j) = (
                nalgebra::Vector1::new(0.3),
                nalgebra::Vector1::new(-0.2),
                nalgebra::Vector1::new(0.1),
                nalgebra::Vector1::new(0.4),
            );
            let e = net.evaluate(&w, &q, &dq, &ddq, &j, &nalgebra::Vector1::new(0.5));
            let a = net.activations(&q, &dq, &ddq, &j);
            assert!((e.delta_hat - net.output(&w, &a.h)).abs().max() < 1e-12);
            assert!(
                (e.w_rate - net.weight_rate(&w, &a.h, &nalgebra::Vector1::new(0.5)))
                    .abs()
                    .max()
                    < 1e-12
            );
        }
    }

    /// f32 takes 4 exponentials per joint of three-level axes ([`Trio`],
    /// `Separable::rows`), and so does f64 unless the build is the library
    /// one (`f64-libm`: one per level); the f64 network agrees with the
    /// closed form (one exponential per node) to 1e-12, the f32 one with
    /// the f64 one to a few ulp of f32, near the grid and far from it (where
    /// the factored form hands over to the direct one).
    #[test]
    fn factored_axes_agree_with_direct_form() {
        let n32 = crate::paper::rbf::<f32>().build().unwrap();
        let n64 = crate::paper::rbf::<f64>().build().unwrap();
        for i in 0..2 {
            let (s32, s64) = (n32.separable[i].unwrap(), n64.separable[i].unwrap());
            assert!(s32.trio.iter().all(Option::is_some), "joint {i}");
            assert!(
                s64.trio
                    .iter()
                    .all(|t| t.is_some() != crate::real::F64_LIBM),
                "joint {i}"
            );
        }
        let w64 = SMatrix::<f64, 27, 2>::from_fn(|r, c| 7.0 * r as f64 - 90.0 + 40.0 * c as f64);
        let w32 = w64.map(|x| x as f32);
        let mut worst: f64 = 0.0;
        // From the centre of the grid out to far beyond it (h ~ 0).
        for step in 0..400 {
            let t = step as f64 * 0.05;
            let q = Vector2::new(
                1.0 + 0.5 * (1.3 * t).sin() * t,
                0.2 + 0.3 * (0.7 * t).cos() * t,
            );
            let dq = Vector2::new(0.6 * (0.9 * t).cos() * t, -0.4 * (1.1 * t).sin());
            let ddq = Vector2::new(-0.7 * (0.5 * t).sin() * t, 0.9 * (0.3 * t).cos() * t);
            let j = Vector2::new(0.3 * t.cos(), -0.2 * t.sin());
            let z2 = Vector2::new(0.01 * t.sin(), -0.02);
            let e64 = n64.evaluate(&w64, &q, &dq, &ddq, &j, &z2);
            let a = n64.activations(&q, &dq, &ddq, &j);
            // f64: the separable form (sorted levels) against the closed form.
            assert!((e64.delta_hat - n64.output(&w64, &a.h)).abs().max() < 1e-12);
            let rate = n64.weight_rate(&w64, &a.h, &z2);
            assert!((e64.w_rate - rate).abs().max() < 1e-12 * n64.cfg.gamma.max());
            let f = |v: Vector2<f64>| v.map(|x| x as f32);
            let e32 = n32.evaluate(&w32, &f(q), &f(dq), &f(ddq), &f(j), &f(z2));
            for r in 0..27 {
                for c in 0..2 {
                    let (have, want) = (f64::from(e32.w_rate[(r, c)]), e64.w_rate[(r, c)]);
                    let scale = (n64.cfg.gamma[c] * z2[c]).abs().max(1e-30);
                    worst = worst.max((have - want).abs() / scale);
                }
            }
            for c in 0..2 {
                let scale = w64.column(c).abs().sum();
                let (have, want) = (f64::from(e32.delta_hat[c]), e64.delta_hat[c]);
                assert!(
                    (have - want).abs() <= 1e-6 * scale,
                    "t {t}: {have} vs {want}"
                );
            }
        }
        // The rates are Γ z2 h: h to within 1e-6 absolute (a few ulp of 1
        // plus the rounding of the f32 inputs).
        assert!(worst < 1e-6, "worst |Δh| = {worst}");
    }

    #[test]
    fn validate_rules() {
        let mut c = paper_rbf();
        c.layout[1].widths[3] = 0.0;
        assert_eq!(c.validate(), Err(ConfigError::NonPositive("rbf.widths")));
        let mut c = paper_rbf();
        c.w_min[0] = 300.0;
        assert_eq!(c.validate(), Err(ConfigError::InvertedRange("rbf.w_min")));
        let mut c = paper_rbf();
        c.layout[0].count = 28;
        assert_eq!(c.validate(), Err(ConfigError::Capacity("rbf.count")));
        assert_eq!(
            RbfLayout::<f64, 18>::grid(Vector3::zeros(), Vector3::repeat(1.0), true),
            Err(ConfigError::Capacity("rbf.count"))
        );
    }

    proptest! {
        /// Activations lie in (0, 1] for active nodes, whatever the input.
        #[test]
        fn activations_in_unit_interval(q in -3.0f64..3.0, dq in -3.0f64..3.0, ddq in -3.0f64..3.0) {
            let net = paper_rbf().build().unwrap();
            let a = net.activations(&Vector2::repeat(q), &Vector2::repeat(dq), &Vector2::repeat(ddq), &Vector2::zeros());
            for i in 0..2 {
                for j in 0..net.config().layout[i].count {
                    prop_assert!(a.h[(j, i)] >= 0.0 && a.h[(j, i)] <= 1.0);
                }
            }
        }
    }
}
