//! Time-domain maps: every controller of a (kp, ki) grid simulated with the
//! exact dead time, and what its responses measure.
//!
//! One simulation per controller gives both responses. The load response
//! y_d = G S d is simulated; the reference response follows from it,
//! y_r = C y_d = kp·y_d + ki·∫y_d, and the integral is the controller's own
//! state. With a delay the plant's transition over one step is exact and
//! shared by every controller: the delayed input on a step is the quintic
//! Hermite interpolant of the stored controller output, its slope and its
//! curvature (each one-sided: the kinks lie on samples), so
//! x_{k+1} = Φ x_k + Σ Γ_i q_i with q = (v_j, v'_j, v''_j, v''_{j+1},
//! v'_{j+1}, v_{j+1}), sixth order, a few dozen flops per step. Without a
//! delay the loop is rational and each controller is discretised exactly once.
use crate::charpoly::CharPoly;
use crate::error::{Error, Result};
use crate::plant::Plant;
use crate::poly;
use crate::prepared::Prepared;
use crate::roots::PADE_ORDER;
use crate::sim::{closed_loop, realise, Input};
use crate::simd::Kernel;
use crate::sweep::Stability;
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64 as C;
use rayon::prelude::*;

/// Most steps one controller is simulated for: past it, a controller that
/// has not settled is reported as not settled within its horizon.
pub const MAX_STEPS: usize = 2_000_000;

/// What one controller's responses measure (see `python/hinfpi/timesweep.py`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    pub settling_time: f64,
    pub overshoot: f64,
    pub rise_time: f64,
    pub iae: f64,
    pub load_iae: f64,
    pub load_peak: f64,
    pub load_recovery_time: f64,
    /// The simulated span and its step (0 and NaN for an unstable loop,
    /// which is not simulated).
    pub horizon: f64,
    pub step: f64,
    pub stable: bool,
}

impl Default for Metrics {
    /// An unstable loop: nothing settles, every cost is infinite.
    fn default() -> Self {
        let inf = f64::INFINITY;
        Metrics {
            settling_time: inf,
            overshoot: inf,
            rise_time: f64::NAN,
            iae: inf,
            load_iae: inf,
            load_peak: inf,
            load_recovery_time: inf,
            horizon: 0.0,
            step: f64::NAN,
            stable: false,
        }
    }
}

/// How long each controller is simulated, and with which step.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// Relative band of the settling and recovery times.
    pub band: f64,
    /// A common horizon, or None: each stable controller's own
    /// `delay + ln(50/band)/|abscissa|`, the time its slowest mode takes
    /// to fall to band/50.
    pub horizon: Option<f64>,
    /// Steps over each horizon, at least.
    pub steps: usize,
    /// The longest own horizon simulated (None: no bound but MAX_STEPS).
    pub cap: Option<f64>,
}

/// A quintic on [t0, t0 + h] from end values, slopes and curvatures
/// (Hermite): error ~(ωh)⁶/46080 of a mode of frequency ω.
#[derive(Debug, Clone, Copy, Default)]
struct Seg {
    t0: f64,
    h: f64,
    y0: f64,
    d0: f64,
    e0: f64,
    y1: f64,
    d1: f64,
    e1: f64,
}

/// Width of the bracket a root of a step's quintic is found to (in θ),
/// and the most evaluations that may take.
const ROOT_WIDTH: f64 = 1e-13;
/// Width in θ a crest's place is found to (see `Seg::max`).
const CREST_WIDTH: f64 = 1e-8;
const ROOT_ITERATIONS: usize = 100;

/// The quintic Hermite basis on [0, 1] (value, slope and curvature at 0,
/// then curvature, slope and value at 1, as `Seg::basis` orders them):
/// coefficients of θ⁰ … θ⁵.
const QUINTIC: [[f64; 6]; 6] = [
    [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
    [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
    [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
    [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
    [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
    [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
];

/// ∫_0^1 of the quintic with these coefficients on the Hermite basis (as
/// `Seg::basis` orders them).
#[inline(always)]
fn integral([p0, m0, a0, a1, m1, p1]: [f64; 6]) -> f64 {
    (p0 + p1) * 0.5 + (m0 - m1) * 0.1 + (a0 + a1) * (1.0 / 120.0)
}

/// A step's quintic in θ ∈ [0, 1]: coefficients of θ⁰ … θ⁵.
#[derive(Debug, Clone, Copy)]
struct Quintic([f64; 6]);

impl Quintic {
    fn at(&self, t: f64) -> f64 {
        self.0.iter().rev().fold(0.0, |acc, c| acc * t + c)
    }

    /// d/dθ of `at`.
    fn slope(&self, t: f64) -> f64 {
        (1..6)
            .rev()
            .fold(0.0, |acc, k| acc * t + k as f64 * self.0[k])
    }

    /// Where the quintic changes sign in (0, 1), on four subintervals (as
    /// `Seg::sign_changes`), each by Newton from the chord's root, kept in
    /// its bracket, to CUT_WIDTH: a cut needs little (see `abs_integrals`),
    /// and two or three steps get there.
    fn cuts(&self) -> impl Iterator<Item = f64> {
        let mut out = [f64::NAN; 4];
        let mut prev = (0.0, self.0[0]);
        for (k, slot) in out.iter_mut().enumerate() {
            let t = (k + 1) as f64 / 4.0;
            let v = self.at(t);
            if (prev.1 > 0.0) != (v > 0.0) && prev.1 != 0.0 {
                let c = self.0.map(|v| [v]);
                *slot = newton_many(&c, ([prev.0], [prev.1]), ([t], [v]), [true])[0];
            }
            prev = (t, v);
        }
        out.into_iter().filter(|t| !t.is_nan())
    }
}

/// The roots of K quintics (coefficients lane by lane, `c[i][k]`), each in
/// its bracket (lo, hi) where it has the sign of f_lo at lo and the other at
/// hi, for the lanes `active`: Newton from the chord's root, bisecting where
/// a step leaves the bracket, in lockstep across the lanes, which
/// vectorises; each lane takes the steps it takes alone.
#[inline(always)]
fn newton_many<const K: usize>(
    c: &[[f64; K]; 6],
    (mut lo, f_lo): ([f64; K], [f64; K]),
    (mut hi, f_hi): ([f64; K], [f64; K]),
    active: [bool; K],
) -> [f64; K] {
    let positive = f_lo.map(|f| f > 0.0);
    let mut t: [f64; K] =
        std::array::from_fn(|k| lo[k] + (hi[k] - lo[k]) * f_lo[k] / (f_lo[k] - f_hi[k]));
    let mut cut = t;
    let mut done = active.map(|a| !a);
    for _ in 0..ROOT_ITERATIONS {
        if done.iter().all(|&d| d) {
            break;
        }
        for k in 0..K {
            let (mut f, mut d) = (c[5][k], 0.0);
            for row in c[..5].iter().rev() {
                d = d * t[k] + f;
                f = f * t[k] + row[k];
            }
            let zero = f == 0.0;
            let above = (f > 0.0) == positive[k];
            lo[k] = pick(above, t[k], lo[k]);
            hi[k] = pick(above, hi[k], t[k]);
            let step = t[k] - f / d;
            let newton = step > lo[k] && step < hi[k];
            // Newton converges quadratically: after a step of CUT_STEP the
            // next lies within about CUT_WIDTH.
            let next = pick(newton, step, 0.5 * (lo[k] + hi[k]));
            let width = pick(newton, CUT_STEP, CUT_WIDTH);
            let ends = (next - t[k]).abs() <= width || hi[k] - lo[k] <= CUT_WIDTH;
            let live = !done[k];
            cut[k] = pick(live & zero, t[k], pick(live & ends, next, cut[k]));
            done[k] |= zero | ends;
            t[k] = pick(done[k], t[k], next);
            // Out of iterations: the last iterate.
            cut[k] = pick(done[k], cut[k], t[k]);
        }
    }
    cut
}

impl Seg {
    /// Coefficients on the Hermite basis: values, h·slopes, h²·curvatures.
    fn basis(&self) -> [f64; 6] {
        let (h, h2) = (self.h, self.h * self.h);
        [
            self.y0,
            h * self.d0,
            h2 * self.e0,
            h2 * self.e1,
            h * self.d1,
            self.y1,
        ]
    }

    /// The quintic in θ, by its monomial coefficients (once per search):
    /// Σ_q b_q QUINTIC[q][k], its nonzero terms in that order.
    fn quintic(&self) -> Quintic {
        let [p0, m0, a0, a1, m1, p1] = self.basis();
        let c = |k: usize| {
            let row = |q: usize| QUINTIC[q][k];
            p0 * row(0) + m0 * row(1) + a0 * row(2) + a1 * row(3) + m1 * row(4) + p1 * row(5)
        };
        Quintic([p0, m0, a0 * 0.5, c(3), c(4), c(5)])
    }

    /// The θ in (θ0, θ1) where g changes sign from its sign at θ0, to a
    /// bracket of ROOT_WIDTH: regula falsi with the Illinois rule, which
    /// keeps the bracket and converges superlinearly on these smooth
    /// quintics (a handful of evaluations where bisection takes 30 to 55).
    fn root(theta0: f64, theta1: f64, width: f64, g: impl Fn(f64) -> f64) -> f64 {
        let (mut lo, mut hi) = (theta0, theta1);
        let (mut g_lo, mut g_hi) = (g(lo), g(hi));
        let positive = g_lo > 0.0;
        // Which end moved last: the other end's value is halved when it
        // stays twice running, so both ends close in.
        let mut last = 0i8;
        let mut prev = f64::NAN;
        for _ in 0..ROOT_ITERATIONS {
            if hi - lo <= width {
                break;
            }
            let secant = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
            // A flat or rounded secant leaves the bracket: bisect instead.
            let mid = if secant > lo && secant < hi {
                secant
            } else {
                0.5 * (lo + hi)
            };
            // The estimates converge superlinearly while the far end of the
            // bracket may lag: two within `width` are the root.
            if (mid - prev).abs() <= width {
                return mid;
            }
            prev = mid;
            let v = g(mid);
            if v == 0.0 {
                return mid;
            }
            if (v > 0.0) == positive {
                (lo, g_lo) = (mid, v);
                if last == 1 {
                    g_hi *= 0.5;
                }
                last = 1;
            } else {
                (hi, g_hi) = (mid, v);
                if last == -1 {
                    g_lo *= 0.5;
                }
                last = -1;
            }
        }
        0.5 * (lo + hi)
    }

    /// The time in (θ0·h, h) after t0 where g(y) changes sign (it has one
    /// sign at θ0, the other at the end).
    fn crossing(&self, theta0: f64, g: impl Fn(f64) -> f64) -> f64 {
        let q = self.quintic();
        self.t0 + Seg::root(theta0, 1.0, ROOT_WIDTH, |t| g(q.at(t))) * self.h
    }

    /// Where `f` changes sign inside (0, 1), on four subintervals, each to
    /// `width`: a step resolves the relevant modes, so it holds one extremum
    /// or crossing, seldom two.
    fn sign_changes(width: f64, f: impl Fn(f64) -> f64) -> impl Iterator<Item = f64> {
        let mut out = [f64::NAN; 4];
        let mut prev = (0.0, f(0.0));
        for (k, slot) in out.iter_mut().enumerate() {
            let t = (k + 1) as f64 / 4.0;
            let v = f(t);
            if (prev.1 > 0.0) != (v > 0.0) && prev.1 != 0.0 {
                *slot = Seg::root(prev.0, t, width, &f);
            }
            prev = (t, v);
        }
        out.into_iter().filter(|t| !t.is_nan())
    }

    fn negated(&self) -> Seg {
        Seg {
            y0: -self.y0,
            d0: -self.d0,
            e0: -self.e0,
            y1: -self.y1,
            d1: -self.d1,
            e1: -self.e1,
            ..*self
        }
    }

    /// The quintic of y - f.
    fn shifted(&self, f: f64) -> Seg {
        Seg {
            y0: self.y0 - f,
            y1: self.y1 - f,
            ..*self
        }
    }

    /// Largest value of the quintic on the step, and where (θ, to ROOT_WIDTH:
    /// an exit is searched from it).
    fn argmax(&self) -> (f64, f64) {
        self.argmax_to(ROOT_WIDTH)
    }

    /// The largest value alone: it is stationary in θ, so a θ off by δ
    /// moves it by about |y''|δ²/2, and CREST_WIDTH does.
    fn max(&self) -> f64 {
        self.argmax_to(CREST_WIDTH).1
    }

    fn argmax_to(&self, width: f64) -> (f64, f64) {
        let ends = if self.y0 >= self.y1 {
            (0.0, self.y0)
        } else {
            (1.0, self.y1)
        };
        let q = self.quintic();
        Seg::sign_changes(width, |t| q.slope(t))
            .map(|t| (t, q.at(t)))
            .fold(ends, |best, c| if c.1 > best.1 { c } else { best })
    }

    /// An upper bound of |y| on the step: the value basis sums to 1 and is
    /// nonnegative, and the others peak at 16/81 (slopes) and 0.01728
    /// (curvatures), rounded up here.
    fn bound(&self) -> f64 {
        let [p0, m0, a0, a1, m1, p1] = self.basis();
        p0.abs().max(p1.abs()) + 0.2 * (m0.abs() + m1.abs()) + 0.0175 * (a0.abs() + a1.abs())
    }
}

/// Whether the quintic with these coefficients on the Hermite basis (as
/// `Seg::basis` orders them) is monotone: its Bézier control points rise
/// (or fall) throughout.
#[inline(always)]
fn monotone([p0, m0, a0, a1, m1, p1]: [f64; 6]) -> bool {
    let steps = [
        m0,
        m0 + 0.25 * a0,
        5.0 * (p1 - p0) - 2.0 * (m0 + m1) + 0.25 * (a1 - a0),
        m1 - 0.25 * a1,
        m1,
    ];
    steps.iter().all(|&d| d >= 0.0) || steps.iter().all(|&d| d <= 0.0)
}

/// K steps of a signal less its final value, lane by lane, for
/// `abs_integrals`: the ends' values, slopes and curvatures, as a `Seg`
/// holds them; all of one step h.
#[derive(Debug, Clone, Copy)]
struct Steps<const K: usize> {
    h: f64,
    y0: [f64; K],
    d0: [f64; K],
    e0: [f64; K],
    y1: [f64; K],
    d1: [f64; K],
    e1: [f64; K],
}

impl<const K: usize> Steps<K> {
    fn new(h: f64) -> Self {
        let z = [0.0; K];
        Steps {
            h,
            y0: z,
            d0: z,
            e0: z,
            y1: z,
            d1: z,
            e1: z,
        }
    }
}

/// ∫|y| over the first `count` of K steps that may change sign (their ends
/// do not have one sign), exact for their quintics: the antiderivative
/// between the sign changes. A cut off by δ moves the integral by about
/// |y'|δ², so the cuts need only CUT_WIDTH. The steps that cross once
/// (most) find their cuts together (`newton_many`). Lane by lane, with
/// the operations of `Seg::basis` and `Seg::quintic`
/// in their order: the loops over the lanes vectorise.
#[inline(always)]
fn abs_integrals<const K: usize>(s: &Steps<K>, count: usize) -> [f64; K] {
    let (h, h2) = (s.h, s.h * s.h);
    let lanes = |f: &dyn Fn(usize) -> f64| -> [f64; K] { std::array::from_fn(f) };
    // The Hermite basis's coefficients (`Seg::basis`).
    let (p0, p1) = (s.y0, s.y1);
    let m0 = lanes(&|k| h * s.d0[k]);
    let a0 = lanes(&|k| h2 * s.e0[k]);
    let a1 = lanes(&|k| h2 * s.e1[k]);
    let m1 = lanes(&|k| h * s.d1[k]);
    // The monomial coefficients (`Seg::quintic`).
    let term = |j: usize| {
        lanes(&|k| {
            let row = |q: usize| QUINTIC[q][j];
            p0[k] * row(0)
                + m0[k] * row(1)
                + a0[k] * row(2)
                + a1[k] * row(3)
                + m1[k] * row(4)
                + p1[k] * row(5)
        })
    };
    let c = [p0, m0, lanes(&|k| a0[k] * 0.5), term(3), term(4), term(5)];
    // Monotone with nonzero ends: it crosses once.
    let once: [bool; K] = std::array::from_fn(|k| {
        let monotone = monotone([p0[k], m0[k], a0[k], a1[k], m1[k], p1[k]]);
        k < count && p0[k] * p1[k] <= 0.0 && monotone && p0[k] != 0.0 && p1[k] != 0.0
    });
    let cut = newton_many(&c, ([0.0; K], p0), ([1.0; K], p1), once);
    // ∫_0^θ of the quintic, by Horner on θ·Σ c_k θ^k/(k+1).
    const INVERSE: [f64; 6] = [1.0, 1.0 / 2.0, 1.0 / 3.0, 1.0 / 4.0, 1.0 / 5.0, 1.0 / 6.0];
    let w: [[f64; K]; 6] = std::array::from_fn(|i| lanes(&|k| c[i][k] * INVERSE[i]));
    let primitive = |k: usize, t: f64| t * (0..6).rev().fold(0.0, |acc, i| acc * t + w[i][k]);
    // At θ = 1 the primitive is the sum of its coefficients.
    let whole = lanes(&|k| (0..6).map(|i| w[i][k]).sum::<f64>());
    let mut out = lanes(&|k| {
        let at = primitive(k, cut[k]);
        (at.abs() + (whole[k] - at).abs()) * h
    });
    for k in (0..count).filter(|&k| !once[k]) {
        let q = Quintic(std::array::from_fn(|i| c[i][k]));
        let (mut total, mut from) = (0.0, 0.0);
        for at in q.cuts().map(|t| primitive(k, t)).chain([whole[k]]) {
            total += (at - from).abs();
            from = at;
        }
        out[k] = total * h;
    }
    out
}

/// Width in θ a cut of ∫|y| at a sign change is found to (see `abs_integrals`),
/// and the Newton step after which it is (see `newton_many`).
const CUT_WIDTH: f64 = 1e-8;
const CUT_STEP: f64 = 1e-5;

/// One sample of L signals, one per controller simulated together: the
/// values, and the first and second derivatives just after and just
/// before the sample time (they differ at a kink).
#[derive(Debug, Clone, Copy)]
struct Point<const L: usize> {
    y: [f64; L],
    right: [f64; L],
    left: [f64; L],
    right2: [f64; L],
    left2: [f64; L],
}

/// One sample of L load responses and their ∫y_d.
#[derive(Debug, Clone, Copy)]
struct Sample<const L: usize> {
    load: Point<L>,
    integral: [f64; L],
}

impl<const L: usize> Sample<L> {
    fn zero() -> Self {
        let z = [0.0; L];
        Sample {
            load: Point {
                y: z,
                right: z,
                left: z,
                right2: z,
                left2: z,
            },
            integral: z,
        }
    }
}

/// A chunk of L signals' samples, field by field and, within a field,
/// lane by lane: the trackers' passes over it are loops over arrays of
/// lanes, which vectorise across the controllers. Lane l holds `len[l]`
/// samples (the lanes' horizons differ); past them its fields are not read.
#[derive(Debug, Default)]
struct Signal<const L: usize> {
    y: Vec<[f64; L]>,
    right: Vec<[f64; L]>,
    left: Vec<[f64; L]>,
    right2: Vec<[f64; L]>,
    left2: Vec<[f64; L]>,
}

impl<const L: usize> Signal<L> {
    fn fields(&mut self) -> [&mut Vec<[f64; L]>; 5] {
        [
            &mut self.y,
            &mut self.right,
            &mut self.left,
            &mut self.right2,
            &mut self.left2,
        ]
    }

    #[inline(always)]
    fn push(&mut self, p: &Point<L>) {
        let [y, right, left, right2, left2] = self.fields();
        y.push(p.y);
        right.push(p.right);
        left.push(p.left);
        right2.push(p.right2);
        left2.push(p.left2);
    }

    /// All but the last sample dropped (it begins the next chunk).
    fn keep_last(&mut self) {
        for f in self.fields() {
            f.drain(..f.len().saturating_sub(1));
        }
    }

    fn clear(&mut self) {
        self.fields().into_iter().for_each(Vec::clear);
    }

    /// The fields, each cut to the chunk's length, so indexing below it
    /// needs no check.
    #[inline(always)]
    fn views(&self) -> [&[[f64; L]]; 5] {
        let n = self.y.len();
        [
            &self.y[..n],
            &self.right[..n],
            &self.left[..n],
            &self.right2[..n],
            &self.left2[..n],
        ]
    }

    /// The trackers' pass over the chunk's steps, about `fin`, for a crest
    /// of y or of |y| (MAGNITUDE): every step's bounds and ∫|y - fin| in
    /// one loop across the lanes, without a branch, so it vectorises; what
    /// needs a step's quintic is left for the few steps that may need it
    /// (see `Scan`).
    #[inline(always)]
    fn scan<const MAGNITUDE: bool>(
        &self,
        h: f64,
        fin: [f64; L],
        len: [usize; L],
        out: &mut Scan<L>,
    ) {
        let [y, right, left, right2, left2] = self.views();
        let n = y.len();
        let (h2, slope, curve) = (h * h, 0.2 * h, 0.0175 * h * h);
        let end = len.map(|n| n as f64);
        let none = f64::NEG_INFINITY;
        out.clear();
        // Locals, so they stay in registers.
        let mut best = [none; L];
        let mut sums = [0.0; L];
        for l in 0..L {
            if len[l] > 0 {
                best[l] = crest::<MAGNITUDE>(y[0][l]);
            }
        }
        for start in (1..n).step_by(BLOCK) {
            let stop = n.min(start + BLOCK);
            let (mut top, mut away, mut turn) = ([none; L], [none; L], [none; L]);
            let mut marks = [0u64; L];
            let shift = (start - 1) % 64;
            for j in start..stop {
                let (y0, d0, e0) = (&y[j - 1], &right[j - 1], &right2[j - 1]);
                let (y1, d1, e1) = (&y[j], &left[j], &left2[j]);
                let (at, bit) = (j as f64, (j - start + shift) as u64);
                for l in 0..L {
                    let valid = at < end[l];
                    let (a, b) = (y0[l] - fin[l], y1[l] - fin[l]);
                    let (sd, se) = (d0[l].abs() + d1[l].abs(), e0[l].abs() + e1[l].abs());
                    let (aa, bb) = (a.abs(), b.abs());
                    let bound = reach(aa, bb, sd, se, slope, curve);
                    let c = crest_bound::<MAGNITUDE>(y0[l], y1[l], sd, se, slope, curve);
                    let p1 = crest::<MAGNITUDE>(y1[l]);
                    let turning = valid & (d0[l] * d1[l] < 0.0);
                    top[l] = pick(valid & (c > top[l]), c, top[l]);
                    away[l] = pick(valid & (bb > away[l]), bb, away[l]);
                    turn[l] = pick(turning & (bound > turn[l]), bound, turn[l]);
                    best[l] = pick(valid & (p1 > best[l]), p1, best[l]);
                    let i = integral([a, h * d0[l], h2 * e0[l], h2 * e1[l], h * d1[l], b]);
                    sums[l] += pick((a * b > 0.0) & valid, (h * i).abs(), 0.0);
                    marks[l] |= u64::from((a * b <= 0.0) & valid) << bit;
                }
            }
            out.top.push(top);
            out.away.push(away);
            out.turn.push(turn);
            if shift == 0 {
                out.marks.push(marks);
            } else {
                let last = out.marks.last_mut().expect("a word per 64 steps");
                for l in 0..L {
                    last[l] |= marks[l];
                }
            }
        }
        (out.best, out.sums) = (best, sums);
    }

    /// ∫|y - fin| over the steps of each lane the scan marked (a sign
    /// change between their ends), on their quintics (`abs_integrals`),
    /// eight at a time; each lane's in the order of its steps.
    #[inline(always)]
    fn crossings(&self, h: f64, fin: [f64; L], scan: &Scan<L>) -> [f64; L] {
        const K: usize = 8;
        let [y, right, left, right2, left2] = self.views();
        let mut sums = [0.0; L];
        let (mut steps, mut lanes, mut count) = (Steps::<K>::new(h), [0usize; K], 0);
        for (w, word) in scan.marks.iter().enumerate() {
            for l in 0..L {
                let mut bits = word[l];
                while bits != 0 {
                    let j = 1 + 64 * w + bits.trailing_zeros() as usize;
                    // Lane l's step j, as `seg` and `Seg::shifted` give it.
                    let s = &mut steps;
                    (s.y0[count], s.d0[count], s.e0[count]) =
                        (y[j - 1][l] - fin[l], right[j - 1][l], right2[j - 1][l]);
                    (s.y1[count], s.d1[count], s.e1[count]) =
                        (y[j][l] - fin[l], left[j][l], left2[j][l]);
                    lanes[count] = l;
                    count += 1;
                    if count == K {
                        let v = abs_integrals(&steps, count);
                        for k in 0..count {
                            sums[lanes[k]] += v[k];
                        }
                        count = 0;
                    }
                    bits &= bits - 1;
                }
            }
        }
        let v = abs_integrals(&steps, count);
        for k in 0..count {
            sums[lanes[k]] += v[k];
        }
        sums
    }

    /// Lane l's step j, from sample j - 1 to sample j, of a chunk from
    /// sample k0.
    #[inline]
    fn seg(&self, j: usize, k0: usize, h: f64, l: usize) -> Seg {
        Seg {
            t0: (k0 + j - 1) as f64 * h,
            h,
            y0: self.y[j - 1][l],
            d0: self.right[j - 1][l],
            e0: self.right2[j - 1][l],
            y1: self.y[j][l],
            d1: self.left[j][l],
            e1: self.left2[j][l],
        }
    }
}

/// A chunk of L load responses and their ∫y_d.
#[derive(Debug, Default)]
struct Chunk<const L: usize> {
    load: Signal<L>,
    integral: Vec<[f64; L]>,
}

impl<const L: usize> Chunk<L> {
    // Both pushes run once a step in the simulation's wide copies.
    #[inline(always)]
    fn push(&mut self, s: &Sample<L>) {
        self.load.push(&s.load);
        self.integral.push(s.integral);
    }

    fn len(&self) -> usize {
        self.integral.len()
    }

    fn keep_last(&mut self) {
        self.load.keep_last();
        self.integral.drain(..self.integral.len().saturating_sub(1));
    }

    fn clear(&mut self) {
        self.load.clear();
        self.integral.clear();
    }
}

/// a where `on`, else b, without a branch (a select in a loop over lanes
/// can become one, and the loop no longer vectorises).
#[inline(always)]
fn pick(on: bool, a: f64, b: f64) -> f64 {
    let m = u64::from(on).wrapping_neg();
    f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// What a crest follows: y, or |y| (MAGNITUDE).
#[inline(always)]
fn crest<const MAGNITUDE: bool>(y: f64) -> f64 {
    if MAGNITUDE {
        y.abs()
    } else {
        y
    }
}

/// A bound of the crest of y (or |y|, MAGNITUDE) on a step, as `Seg::bound`
/// (the value basis is nonnegative and sums to 1), from the ends' values and
/// the sums of the magnitudes of their slopes and curvatures, rounded up.
#[inline(always)]
fn crest_bound<const MAGNITUDE: bool>(
    y0: f64,
    y1: f64,
    slopes: f64,
    curves: f64,
    slope: f64,
    curve: f64,
) -> f64 {
    let v = reach(
        crest::<MAGNITUDE>(y0),
        crest::<MAGNITUDE>(y1),
        slopes,
        curves,
        slope,
        curve,
    );
    v + 1e-12 * v.abs()
}

/// The larger of a step's ends plus what its slopes and curvatures can add
/// in between, as `Seg::bound` (slope = 0.2 h, curve = 0.0175 h²).
#[inline(always)]
fn reach(p0: f64, p1: f64, slopes: f64, curves: f64, slope: f64, curve: f64) -> f64 {
    (if p0 > p1 { p0 } else { p1 }) + slope * slopes + curve * curves
}

/// Steps per block of a tracker's scan.
const BLOCK: usize = 16;

/// What one pass over a chunk of L signals finds (`Signal::scan`): per block
/// of BLOCK steps (from step 1) and lane, the largest bound of the crest on
/// a step, the largest |y - fin| at a step's end, and the largest bound of
/// |y - fin| on a step where the slope changes sign; the largest crest
/// sample; ∫|y - fin| over the steps without a sign change between their
/// ends, and the others by bits, a word per 64 steps. The blocks tell the
/// searches where to look: a crest, an exit or a peak out of the band lies
/// only in a block whose bound reaches it.
#[derive(Debug)]
struct Scan<const L: usize> {
    top: Vec<[f64; L]>,
    away: Vec<[f64; L]>,
    turn: Vec<[f64; L]>,
    best: [f64; L],
    sums: [f64; L],
    marks: Vec<[u64; L]>,
}

impl<const L: usize> Default for Scan<L> {
    fn default() -> Self {
        Scan {
            top: Vec::new(),
            away: Vec::new(),
            turn: Vec::new(),
            best: [f64::NEG_INFINITY; L],
            sums: [0.0; L],
            marks: Vec::new(),
        }
    }
}

impl<const L: usize> Scan<L> {
    fn clear(&mut self) {
        self.top.clear();
        self.away.clear();
        self.turn.clear();
        self.marks.clear();
        self.sums = [0.0; L];
    }

    /// The last step in `block` (blocks from step 1) that passes `test`.
    fn last_in(block: usize, n: usize, test: impl Fn(usize) -> bool) -> Option<usize> {
        let start = 1 + block * BLOCK;
        (start..n.min(start + BLOCK)).rev().find(|&j| test(j))
    }
}

/// What a signal's crest is: its highest value (the overshoot), or its
/// largest magnitude (the load's peak).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Crest {
    Top,
    Magnitude,
}

/// The crest of L signals, refined between samples on the quintics.
#[derive(Debug, Clone, Copy)]
struct Extreme<const L: usize> {
    crest: Crest,
    value: [f64; L],
}

impl<const L: usize> Extreme<L> {
    fn new(crest: Crest) -> Self {
        Extreme {
            crest,
            value: [f64::NEG_INFINITY; L],
        }
    }

    /// The chunk's samples (from sample k0), after its scan: the largest
    /// sample first, then every step whose bound exceeds the largest value
    /// so far is searched, in the blocks whose bound does: the crest beside
    /// the largest sample is not always the highest (nearly equal peaks of a
    /// slow decay, each sampled at its own phase). A Seg is made only for
    /// the few steps searched.
    #[inline(always)]
    fn feed<const MAGNITUDE: bool>(
        &mut self,
        k0: usize,
        h: f64,
        sig: &Signal<L>,
        len: [usize; L],
        scan: &Scan<L>,
    ) {
        let [y, right, left, right2, left2] = sig.views();
        let n = y.len();
        let (slope, curve) = (0.2 * h, 0.0175 * h * h);
        let mut best: [f64; L] = std::array::from_fn(|l| self.value[l].max(scan.best[l]));
        for (b, top) in scan.top.iter().enumerate() {
            for l in 0..L {
                if top[l] <= best[l] {
                    continue;
                }
                let start = 1 + b * BLOCK;
                for j in start..n.min(start + BLOCK).min(len[l]) {
                    let (y0, y1) = (y[j - 1][l], y[j][l]);
                    let (d0, d1) = (right[j - 1][l], left[j][l]);
                    let curves = curve * (right2[j - 1][l].abs() + left2[j][l].abs());
                    // What the curve adds to the larger end: at most the
                    // scan's bound, or what it adds to its chord (D = y1 -
                    // y0; y - chord = (h y0' - D) B1 + (h y1' - D) B4 +
                    // h² (y0'' B2 + y1'' B3) on the basis, |B1|, |B4| ≤ 16/81
                    // and |B2|, |B3| ≤ 0.01728), whichever is less; for |y|
                    // each sign on its own.
                    let chord = y1 - y0;
                    let bend = (h * d0 - chord).abs() + (h * d1 - chord).abs();
                    let wiggle = (slope * (d0.abs() + d1.abs())).min(0.2 * bend) + curves;
                    let reach = |a: f64, b: f64| {
                        let v = a.max(b) + wiggle;
                        v + 1e-12 * v.abs()
                    };
                    let s = sig.seg(j, k0, h, l);
                    // A monotone step peaks at an end: a sample, already
                    // in `best` (most steps searched are on a rise).
                    if monotone(s.basis()) {
                        continue;
                    }
                    if reach(y0, y1) > best[l] {
                        best[l] = best[l].max(s.max());
                    }
                    if MAGNITUDE && reach(-y0, -y1) > best[l] {
                        best[l] = best[l].max(s.negated().max());
                    }
                }
            }
        }
        self.value = best;
    }
}

/// L signals' measures, taken a chunk of samples at a time: a scan over
/// samples is cheap, and the quintics are built only where a measure needs
/// them (exits, crests, sign changes of the error).
#[derive(Debug, Clone, Copy)]
struct Tracker<const L: usize> {
    /// Final values and band half-widths (None: `band` times the crest,
    /// the largest |y| refined between samples, the load's recovery).
    fin: [f64; L],
    lim: Option<[f64; L]>,
    band: f64,
    h: f64,
    /// The rise time's levels (10 % and 90 %), if measured.
    levels: Option<[f64; 2]>,
    crest: Extreme<L>,
    /// The step of each lane's last exit from the band, and where in it
    /// the signal was last out (0, or an extremum between in-band samples).
    out_seg: [Option<(Seg, f64)>; L],
    out_at_end: [bool; L],
    abs_err: [f64; L],
    rise: [[f64; 2]; L],
}

impl<const L: usize> Tracker<L> {
    fn new(fin: [f64; L], lim: Option<[f64; L]>, band: f64, h: f64, crest: Crest) -> Self {
        Tracker {
            fin,
            lim,
            band,
            h,
            levels: None,
            crest: Extreme::new(crest),
            out_seg: [None; L],
            out_at_end: [false; L],
            abs_err: [0.0; L],
            rise: [[f64::NAN; 2]; L],
        }
    }

    fn limit(&self) -> [f64; L] {
        self.lim
            .unwrap_or_else(|| self.crest.value.map(|c| self.band * c))
    }

    /// Samples k0, k0 + 1, …: sample 0 of `sig` is the previous chunk's
    /// last (or sample 0), so lane l's chunk holds the steps k0 + 1 ..=
    /// k0 + len[l] - 1. `scan` is scratch.
    #[inline(always)]
    fn feed(&mut self, k0: usize, sig: &Signal<L>, len: [usize; L], scan: &mut Scan<L>) {
        let (fin, h) = (self.fin, self.h);
        match self.crest.crest {
            Crest::Top => {
                sig.scan::<false>(h, fin, len, scan);
                self.crest.feed::<false>(k0, h, sig, len, scan);
            }
            Crest::Magnitude => {
                sig.scan::<true>(h, fin, len, scan);
                self.crest.feed::<true>(k0, h, sig, len, scan);
            }
        }
        // With a running limit, the chunk is judged by its crest at the
        // end, as the exit is found: a new crest lies out of the band, so
        // the last exit comes after it, where the running limit is its.
        let lim = self.limit();
        let [y, right, left, right2, left2] = sig.views();
        if k0 == 0 {
            for l in 0..L {
                self.out_at_end[l] = len[l] > 0 && (y[0][l] - fin[l]).abs() > lim[l];
            }
        }
        // The last exit is the chunk's latest event. After the last sample
        // out (sample 0 as the previous chunk judged it) comes the step
        // back into the band, then steps with both ends in it, where a peak
        // between the samples may leave it: the latest such peak is the
        // exit, else that step back. The scan's blocks give the last sample
        // out and the latest step that may peak out of the band (its slope
        // changes sign and its bound, as `Seg::bound`, passes the limit:
        // most extrema in the band are far inside it), 0 for none; each is
        // found in the last block whose bound reaches the limit.
        let (slope, curve) = (0.2 * h, 0.0175 * h * h);
        let n = y.len();
        let mut last = [0usize; L];
        let mut latest = [0usize; L];
        for l in 0..L {
            let valid = |j: usize| j < len[l];
            let away = |j: usize| valid(j) && (y[j][l] - fin[l]).abs() > lim[l];
            last[l] = (0..scan.away.len())
                .rev()
                .find(|&b| scan.away[b][l] > lim[l])
                .and_then(|b| Scan::<L>::last_in(b, n, away))
                .unwrap_or(0);
            // Looser than the test below, which it only narrows.
            let may_peak = |j: usize| {
                let (a, b) = ((y[j - 1][l] - fin[l]).abs(), (y[j][l] - fin[l]).abs());
                let slopes = right[j - 1][l].abs() + left[j][l].abs();
                let curves = right2[j - 1][l].abs() + left2[j][l].abs();
                let bound = reach(a, b, slopes, curves, slope, curve);
                valid(j) && right[j - 1][l] * left[j][l] < 0.0 && bound * (1.0 + 2e-12) > lim[l]
            };
            latest[l] = (0..scan.turn.len())
                .rev()
                .find(|&b| scan.turn[b][l] * (1.0 + 2e-12) > lim[l])
                .and_then(|b| Scan::<L>::last_in(b, n, may_peak))
                .unwrap_or(0);
        }
        for l in 0..L {
            let n = len[l];
            if n < 2 {
                continue;
            }
            let last_out = if last[l] > 0 {
                Some(last[l])
            } else {
                self.out_at_end[l].then_some(0)
            };
            // The steps after the step back into the band.
            let inside = last_out.map_or(1, |j| j + 2);
            let peak = (inside..=latest[l]).rev().find_map(|k| {
                if right[k - 1][l] * left[k][l] >= 0.0 {
                    return None;
                }
                let s = sig.seg(k, k0, h, l);
                let dev = s.shifted(fin[l]);
                if dev.bound() * (1.0 + 1e-12) <= lim[l] {
                    return None;
                }
                let (theta, v) = if s.d0 > 0.0 {
                    dev.argmax()
                } else {
                    dev.negated().argmax()
                };
                (v > lim[l]).then_some((s, theta))
            });
            match (peak, last_out) {
                (Some(p), _) => self.out_seg[l] = Some(p),
                (None, Some(j)) if j + 1 < n => {
                    self.out_seg[l] = Some((sig.seg(j + 1, k0, h, l), 0.0))
                }
                _ => {}
            }
            self.out_at_end[l] = last_out == Some(n - 1);
            if let Some(lv) = self.levels {
                let rise = &mut self.rise[l];
                for k in 1..n {
                    if !rise[1].is_nan() {
                        break;
                    }
                    let (y0, y1) = (y[k - 1][l], y[k][l]);
                    for (r, level) in rise.iter_mut().zip(lv) {
                        if r.is_nan() && y1 >= level {
                            let s = sig.seg(k, k0, h, l);
                            *r = if y0 >= level {
                                s.t0
                            } else {
                                s.crossing(0.0, |y| y - level)
                            };
                        }
                    }
                }
            }
        }
        let crossing = sig.crossings(h, fin, scan);
        for (l, err) in self.abs_err.iter_mut().enumerate() {
            *err += scan.sums[l] + crossing[l];
        }
    }

    /// Lane l's last exit from the band: 0 if never out, inf if out at the end.
    fn last_exit(&self, l: usize) -> f64 {
        if self.out_at_end[l] {
            return f64::INFINITY;
        }
        let (lim, fin) = (self.limit()[l], self.fin[l]);
        match self.out_seg[l] {
            None => 0.0,
            Some((s, theta)) => s.crossing(theta, |y| (y - fin).abs() - lim),
        }
    }
}

/// The shared one-step maps of the plant with a delayed, quintic input.
struct DelayStep {
    n: usize,
    phi: Vec<f64>,
    /// Γ for the input's quintic Hermite data on the step (value, slope
    /// and curvature at its start, then curvature, slope and value at its
    /// end, as `Seg::basis` orders them), each of length n.
    gam: [Vec<f64>; 6],
    /// ∫ y dt over the step: row on x, and on the input's data.
    int_x: Vec<f64>,
    int_q: [f64; 6],
    c: Vec<f64>,
    ca: Vec<f64>,
    ca2: Vec<f64>,
    cb: f64,
    cab: f64,
    lag: usize,
}

impl DelayStep {
    fn new(plant: &Plant, h: f64, lag: usize) -> Self {
        // Strictly proper with a delay (a biproper one is refused by Plant).
        let (a, b, c, _) = realise(plant);
        let n = a.nrows();
        // [x; ∫y; η0..η5]' with w = η0 and η_m' = η_{m+1}: the input is
        // the polynomial Σ η_m(0) t^m/m!, and exp gives x(h), ∫y on it.
        let size = n + 7;
        let mut m = DMatrix::zeros(size, size);
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] = a[(i, j)];
            }
            m[(i, n + 1)] = b[i];
            m[(n, i)] = c[i];
        }
        for k in 0..5 {
            m[(n + 1 + k, n + 2 + k)] = 1.0;
        }
        let e = (m * h).exp();
        // Datum q, scaled as in `Seg::basis`, gives η_k(0) = k!/h^k times
        // its basis function's θ^k coefficient.
        let scale = [1.0, h, h * h, h * h, h, 1.0];
        let factorial = [1.0, 1.0, 2.0, 6.0, 24.0, 120.0];
        let col = |row: usize, q: usize| -> f64 {
            (0..6)
                .map(|k| {
                    let eta = QUINTIC[q][k] * scale[q] * factorial[k] / h.powi(k as i32);
                    eta * e[(row, n + 1 + k)]
                })
                .sum()
        };
        let gam = std::array::from_fn(|q| (0..n).map(|i| col(i, q)).collect());
        let int_q = std::array::from_fn(|q| col(n, q));
        let times_a = |row: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|j| (0..n).map(|i| row[i] * a[(i, j)]).sum())
                .collect()
        };
        let c_row: Vec<f64> = c.iter().copied().collect();
        let ca = times_a(&c_row);
        let ca2 = times_a(&ca);
        let cab = (0..n).map(|i| ca[i] * b[i]).sum();
        DelayStep {
            n,
            phi: (0..n * n).map(|k| e[(k / n, k % n)]).collect(),
            gam,
            int_x: (0..n).map(|j| e[(n, j)]).collect(),
            int_q,
            cb: c.dot(&b),
            c: c_row,
            ca,
            ca2,
            cab,
            lag,
        }
    }
}

/// One thread's scratch: the plant's step maps by steps per delay.
#[derive(Default)]
struct Scratch {
    maps: Vec<(usize, DelayStep)>,
}

/// Samples per chunk handed to the trackers: a few hundred kB per thread,
/// whatever the number of steps.
const CHUNK: usize = 2048;

/// Controllers simulated together when they share a step: the state, the
/// history and the step's arithmetic are laid out lane by lane, so the
/// compiler vectorises them: one AVX-512 register, or two of AVX2 (eight
/// against four: the CSTR sweep's CPU -7 % on AVX-512).
const LANES: usize = 8;

/// Longest delay, in steps, simulated in lanes (the history of each lane
/// is five samples a step).
const LANE_LAG: usize = 1 << 14;

/// One thread's chunks of lanes of LANES controllers and of one.
#[derive(Default)]
struct Buffers {
    wide: Lanes<LANES>,
    one: Lanes<1>,
}

thread_local! {
    /// Kept across jobs and calls: made anew for each of rayon's splits,
    /// they were grown and faulted in again, about 1.4 MB each (5 % of a
    /// CSTR time_sweep).
    static BUFFERS: std::cell::RefCell<Buffers> = std::cell::RefCell::default();
}

/// A chunk of samples of L lanes, and the measures' scratch.
#[derive(Default)]
struct Lanes<const L: usize> {
    chunk: Chunk<L>,
    work: Work<L>,
}

/// The measures' scratch: the chunk's reference responses, and a scan.
#[derive(Default)]
struct Work<const L: usize> {
    reference: Signal<L>,
    scan: Scan<L>,
}

/// The load responses (d = 1 at the plant input, r = 0) of L controllers
/// with the delay, advanced together and fed sample by sample to `visit`.
/// `N` is the plant's order when fixed at compile time, so the few-flop
/// loops over the state unroll (0: the order is read at run time).
// Inlined, so the wide copies (`lanes`) compile it for their vectors.
#[inline(always)]
fn run_delay<const N: usize, const L: usize>(
    st: &DelayStep,
    kp: [f64; L],
    ki: [f64; L],
    steps: usize,
    mut visit: impl FnMut(usize, &Sample<L>),
) {
    let (n, lag) = (if N > 0 { N } else { st.n }, st.lag);
    let ring = lag + 1;
    let mut x = vec![[0.0; L]; n];
    let mut nx = x.clone();
    // The controller output plus the load at each sample of the last delay:
    // v, v' after and before, v'' after and before.
    let mut v = vec![[[0.0; L]; 5]; ring];
    let mut zeta = [0.0; L]; // ∫y; the controller's integral state is -zeta.
                             // The delayed input and its slope just before t_k (the last step's end).
    let (mut w_left, mut dw_left) = ([0.0; L], [0.0; L]);
    let (c, ca, ca2, int_x) = (&st.c[..n], &st.ca[..n], &st.ca2[..n], &st.int_x[..n]);
    let (phi, gam) = (&st.phi[..n * n], st.gam.each_ref().map(|g| &g[..n]));
    let dot = |r: &[f64], x: &[[f64; L]]| {
        let mut out = [0.0; L];
        for (a, xi) in r.iter().zip(&x[..n]) {
            for l in 0..L {
                out[l] += a * xi[l];
            }
        }
        out
    };
    let wrap = |i: usize| if i >= ring { i - ring } else { i };
    // Ring slots of t_k, t_{k-lag} and t_{k-lag+1} (ring = lag + 1), kept
    // without a division per step.
    let mut now = 0;
    let mut sample = Sample::zero();
    for k in 0..steps + 1 {
        let (old, next) = (wrap(now + 1), wrap(now + 2));
        let (y, cax, ca2x) = (dot(c, &x), dot(ca, &x), dot(ca2, &x));
        // The plant sees v(t - τ): rest before the step, v(0+) from t = τ on.
        let (w0, dw0) = if k >= lag {
            (v[old][0], v[old][1])
        } else {
            ([0.0; L], [0.0; L])
        };
        let mut out = [[0.0; L]; 5];
        for l in 0..L {
            let (kp, ki, y) = (kp[l], ki[l], y[l]);
            // y' = c(Ax + Bw), y'' = cA²x + cAB w + cB w'.
            let right = cax[l] + st.cb * w0[l];
            let left = cax[l] + st.cb * w_left[l];
            let right2 = ca2x[l] + st.cab * w0[l] + st.cb * dw0[l];
            let left2 = ca2x[l] + st.cab * w_left[l] + st.cb * dw_left[l];
            // u = -kp y + ki z, z = -ζ; v = u + d; v' = -kp y' - ki y,
            // v'' = -kp y'' - ki y', each side of t_k (they differ at kinks,
            // which lie on samples: multiples of the delay).
            let here = [
                -kp * y - ki * zeta[l] + 1.0,
                -kp * right - ki * y,
                -kp * left - ki * y,
                -kp * right2 - ki * right,
                -kp * left2 - ki * left,
            ];
            for (o, h) in out.iter_mut().zip(here) {
                o[l] = h;
            }
            let p = &mut sample.load;
            (p.right[l], p.left[l], p.right2[l], p.left2[l]) = (right, left, right2, left2);
        }
        (sample.load.y, sample.integral) = (y, zeta);
        v[now] = out;
        visit(k, &sample);
        if k == steps {
            break;
        }
        let q = if k >= lag {
            let ([v0, s0, _, c0, _], [v1, _, s1, _, c1]) = (v[old], v[next]);
            [v0, s0, c0, c1, s1, v1]
        } else {
            [[0.0; L]; 6]
        };
        (w_left, dw_left) = (q[5], q[4]);
        for i in 0..n {
            let row = &phi[i * n..(i + 1) * n];
            let mut input = [0.0; L];
            for l in 0..L {
                // The input's part does not wait for x: off the critical path.
                input[l] = (gam[0][i] * q[0][l] + gam[1][i] * q[1][l])
                    + (gam[2][i] * q[2][l] + gam[3][i] * q[3][l])
                    + (gam[4][i] * q[4][l] + gam[5][i] * q[5][l]);
            }
            let state = dot(row, &x);
            for l in 0..L {
                nx[i][l] = state[l] + input[l];
            }
        }
        let integral = dot(int_x, &x);
        for l in 0..L {
            let input: f64 = st.int_q.iter().zip(&q).map(|(a, b)| a * b[l]).sum();
            zeta[l] += integral[l] + input;
        }
        std::mem::swap(&mut x, &mut nx);
        now = wrap(now + 1);
    }
}

/// `run_delay`, on the widest vectors the CPU has (`simd::widest`: the
/// lanes in one register). Without FMA the arithmetic is the same
/// operations in the same order, so every CPU gives the same bits.
fn lanes<const N: usize, const L: usize>(
    st: &DelayStep,
    kp: [f64; L],
    ki: [f64; L],
    steps: usize,
    visit: impl FnMut(usize, &Sample<L>),
) {
    struct Run<'a, const N: usize, const L: usize, V> {
        st: &'a DelayStep,
        kp: [f64; L],
        ki: [f64; L],
        steps: usize,
        visit: V,
    }
    impl<const N: usize, const L: usize, V: FnMut(usize, &Sample<L>)> Kernel for Run<'_, N, L, V> {
        type Output = ();
        #[inline(always)]
        fn run(self) {
            run_delay::<N, L>(self.st, self.kp, self.ki, self.steps, self.visit)
        }
    }
    let run = Run::<N, L, _> {
        st,
        kp,
        ki,
        steps,
        visit,
    };
    if L > 1 {
        crate::simd::widest(run)
    } else {
        run.run()
    }
}

/// One controller's load response without a delay, in lane 0: the closed
/// loop discretised exactly.
fn run_rational<const L: usize>(
    plant: &Plant,
    kp: f64,
    ki: f64,
    h: f64,
    steps: usize,
    mut visit: impl FnMut(usize, &Sample<L>),
) {
    // X = [x; z; 1]; y = oy·X, X' = M X.
    let (m, oy, _) = closed_loop(plant, kp, ki, Input::Load);
    let n = m.nrows() - 2;
    let phi = (&m * h).exp();
    let slope = m.transpose() * &oy;
    let curvature = m.transpose() * &slope;
    let mut x = DVector::zeros(n + 2);
    x[n + 1] = 1.0;
    let mut s = Sample::zero();
    for k in 0..=steps {
        let y = oy.dot(&x);
        let (d, dd) = (slope.dot(&x), curvature.dot(&x));
        // z' = r - y with r = 0: ∫y = -z.
        let p = &mut s.load;
        (p.y[0], p.right[0], p.left[0], p.right2[0], p.left2[0]) = (y, d, d, dd, dd);
        s.integral[0] = -x[n];
        visit(k, &s);
        if k < steps {
            x = &phi * &x;
        }
    }
}

/// `lim y(t)` of the stable loop for each input (see `final_value` in Python).
fn final_values(plant: &Plant, kp: f64, ki: f64) -> (f64, f64) {
    let (cn0, cd0) = if ki != 0.0 { (ki, 0.0) } else { (kp, 1.0) };
    let n0 = *plant.num().last().unwrap();
    let d0 = *plant.den().last().unwrap();
    let char0 = cd0 * d0 + cn0 * n0;
    if char0 == 0.0 {
        return (f64::NAN, f64::NAN);
    }
    (cn0 * n0 / char0, cd0 * n0 / char0)
}

/// The simulator of one plant's loops.
struct Simulator<'a> {
    plant: &'a Plant,
    band: f64,
}

/// L controllers simulated together: they share the step h, each over its
/// own number of steps.
#[derive(Debug, Clone, Copy)]
struct Group<const L: usize> {
    kp: [f64; L],
    ki: [f64; L],
    h: f64,
    steps: [usize; L],
}

/// L controllers' trackers, fed chunk by chunk.
struct Measurer<const L: usize> {
    kp: [f64; L],
    ki: [f64; L],
    h: f64,
    steps: [usize; L],
    fr: [f64; L],
    fd: [f64; L],
    scale: [f64; L],
    rt: Tracker<L>,
    lt: Tracker<L>,
}

impl<const L: usize> Measurer<L> {
    fn new(sim: &Simulator, Group { kp, ki, h, steps }: Group<L>) -> Self {
        let band = sim.band;
        let finals: [(f64, f64); L] =
            std::array::from_fn(|l| final_values(sim.plant, kp[l], ki[l]));
        let (fr, fd) = (finals.map(|f| f.0), finals.map(|f| f.1));
        // The reference is measured relative to its final value, as in
        // `step_response`; without a nonzero one there is nothing to settle to.
        let scale = fr.map(|fr| {
            if fr.is_finite() && fr != 0.0 {
                1.0 / fr
            } else {
                0.0
            }
        });
        let mut rt = Tracker::new([1.0; L], Some([band; L]), band, h, Crest::Top);
        rt.levels = Some([0.1, 0.9]);
        // The load's band follows its peak. With a nonzero final value (P
        // control) the peak's exit rule does not hold: a second pass.
        let lt = Tracker::new(fd.map(load_final), None, band, h, Crest::Magnitude);
        Measurer {
            kp,
            ki,
            h,
            steps,
            fr,
            fd,
            scale,
            rt,
            lt,
        }
    }

    /// The chunk of samples from sample k0, lane l's first len[l]; `work`
    /// is scratch. On the widest vectors the CPU has, with the same bits
    /// (see `lanes`).
    fn feed(&mut self, k0: usize, chunk: &Chunk<L>, len: [usize; L], work: &mut Work<L>) {
        struct Feed<'a, const L: usize> {
            m: &'a mut Measurer<L>,
            k0: usize,
            chunk: &'a Chunk<L>,
            len: [usize; L],
            work: &'a mut Work<L>,
        }
        impl<const L: usize> Kernel for Feed<'_, L> {
            type Output = ();
            #[inline(always)]
            fn run(self) {
                self.m.feed_lanes(self.k0, self.chunk, self.len, self.work)
            }
        }
        let feed = Feed {
            m: self,
            k0,
            chunk,
            len,
            work,
        };
        if L > 1 {
            crate::simd::widest(feed)
        } else {
            feed.run()
        }
    }

    // Inlined with the trackers' passes, so the wide copies compile them
    // for their vectors.
    #[inline(always)]
    fn feed_lanes(&mut self, k0: usize, chunk: &Chunk<L>, len: [usize; L], work: &mut Work<L>) {
        let Work {
            reference: refs,
            scan,
        } = work;
        let (kp, ki, scale) = (self.kp, self.ki, self.scale);
        // The reference from y_r = kp y_d + ki ∫y_d (y_r' = kp y_d' + ki y_d,
        // y_r'' = kp y_d'' + ki y_d'), field by field.
        let load = &chunk.load;
        let [y, right, left, right2, left2] = load.views();
        let integral = &chunk.integral[..y.len()];
        let n = y.len();
        // Sized, then one pass over the samples, each written whole:
        // `extend` ran outside the wide copies, and a loop per field was
        // vectorised across samples, with scatters.
        for f in refs.fields() {
            f.resize(n, [0.0; L]);
        }
        let [ry, rr, rl, rr2, rl2] = refs.fields();
        let mix = |a: &[f64; L], b: &[f64; L]| -> [f64; L] {
            std::array::from_fn(|l| scale[l] * (kp[l] * a[l] + ki[l] * b[l]))
        };
        for j in 0..n {
            ry[j] = mix(&y[j], &integral[j]);
            rr[j] = mix(&right[j], &y[j]);
            rl[j] = mix(&left[j], &y[j]);
            rr2[j] = mix(&right2[j], &right[j]);
            rl2[j] = mix(&left2[j], &left[j]);
        }
        self.rt.feed(k0, refs, len, scan);
        self.lt.feed(k0, load, len, scan);
    }

    fn finish(self, sim: &Simulator, sc: &mut Scratch) -> [Metrics; L] {
        let (h, band) = (self.h, sim.band);
        let inf = f64::INFINITY;
        std::array::from_fn(|l| {
            let (fr, fd, steps) = (self.fr[l], self.fd[l], self.steps[l]);
            let fd0 = load_final(fd);
            let (peak, mut load_iae, mut recovery) = (
                self.lt.crest.value[l],
                self.lt.abs_err[l],
                self.lt.last_exit(l),
            );
            if fd0 != 0.0 {
                let mut again = Tracker::new([fd0], Some([band * peak]), band, h, Crest::Magnitude);
                let (mut chunk, mut scan) = (Chunk::default(), Scan::default());
                let one = Group {
                    kp: [self.kp[l]],
                    ki: [self.ki[l]],
                    h,
                    steps: [steps],
                };
                sim.chunks(one, sc, &mut chunk, |k0, chunk, len| {
                    again.feed(k0, &chunk.load, len, &mut scan);
                });
                (load_iae, recovery) = (again.abs_err[0], again.last_exit(0));
            }
            let rt = &self.rt;
            let (settling_time, overshoot, rise_time) = if self.scale[l] != 0.0 {
                (
                    rt.last_exit(l),
                    (rt.crest.value[l] - 1.0).max(0.0) * 100.0,
                    rt.rise[l][1] - rt.rise[l][0],
                )
            } else {
                (inf, f64::NAN, f64::NAN)
            };
            Metrics {
                settling_time,
                overshoot,
                rise_time,
                // The errors settle to 0 only under integral action.
                iae: if fr == 1.0 { rt.abs_err[l] } else { inf },
                load_iae: if fd == 0.0 { load_iae } else { inf },
                load_peak: peak,
                load_recovery_time: if fd.is_finite() { recovery } else { inf },
                horizon: steps as f64 * h,
                step: h,
                stable: true,
            }
        })
    }
}

/// The load's final value, 0 where it has none.
fn load_final(fd: f64) -> f64 {
    if fd.is_finite() {
        fd
    } else {
        0.0
    }
}

impl Simulator<'_> {
    /// The load responses of L controllers over `steps` steps of `h` (with
    /// a delay, h divides it; without one, L is 1).
    fn run<const L: usize>(
        &self,
        kp: [f64; L],
        ki: [f64; L],
        (h, steps): (f64, usize),
        sc: &mut Scratch,
        visit: impl FnMut(usize, &Sample<L>),
    ) {
        if !self.plant.has_delay() {
            debug_assert_eq!(L, 1);
            return run_rational(self.plant, kp[0], ki[0], h, steps, visit);
        }
        let lag = (self.plant.delay() / h).round() as usize;
        let at = match sc.maps.iter().position(|(m, _)| *m == lag) {
            Some(at) => at,
            None => {
                sc.maps.push((lag, DelayStep::new(self.plant, h, lag)));
                sc.maps.len() - 1
            }
        };
        let st = &sc.maps[at].1;
        match st.n {
            1 => lanes::<1, L>(st, kp, ki, steps, visit),
            2 => lanes::<2, L>(st, kp, ki, steps, visit),
            3 => lanes::<3, L>(st, kp, ki, steps, visit),
            4 => lanes::<4, L>(st, kp, ki, steps, visit),
            _ => lanes::<0, L>(st, kp, ki, steps, visit),
        }
    }

    /// The load responses of L controllers in chunks of samples, each
    /// beginning with the previous chunk's last: `feed(k0, chunk, len)`,
    /// sample k0 first, lane l's first len[l] up to its own steps.
    #[inline(always)]
    fn chunks<const L: usize>(
        &self,
        g: Group<L>,
        sc: &mut Scratch,
        chunk: &mut Chunk<L>,
        mut feed: impl FnMut(usize, &Chunk<L>, [usize; L]),
    ) {
        chunk.clear();
        let mut k0 = 0;
        let Group { kp, ki, h, steps } = g;
        let longest = steps.into_iter().max().unwrap_or(0);
        // Inlined into the simulation's wide copies: on its own it was
        // compiled for SSE2 (its pushes are six stores a step).
        self.run(
            kp,
            ki,
            (h, longest),
            sc,
            #[inline(always)]
            |k, s| {
                chunk.push(s);
                if chunk.len() == CHUNK || k == longest {
                    let len = steps.map(|n| (n + 1).saturating_sub(k0).min(chunk.len()));
                    feed(k0, chunk, len);
                    k0 = k;
                    chunk.keep_last();
                }
            },
        );
    }

    /// Both responses' measures of a group of controllers.
    fn measure<const L: usize>(
        &self,
        g: Group<L>,
        sc: &mut Scratch,
        lanes: &mut Lanes<L>,
    ) -> [Metrics; L] {
        let mut m = Measurer::new(self, g);
        let Lanes { chunk, work } = lanes;
        self.chunks(g, sc, chunk, |k0, chunk, len| {
            m.feed(k0, chunk, len, work);
        });
        m.finish(self, sc)
    }
}

/// The fastest closed-loop root that shapes the responses: the largest
/// modulus, times min(1, residue)^(1/6) (see ANGLE) and, with a delay, its
/// life (`life6`), among the roots whose residue in the reference or the
/// load step exceeds RESIDUE (a mode below that cannot move a measure; a
/// stiff plant pole's is tiny) and, with a delay, below 2·PADE_ORDER/delay,
/// where the Padé model's roots are the loop's (beyond, the chain of delay
/// roots carries little).
///
/// Residues, for y_d = G S/s and y_r = C G S/s: PI, Δ = s·den + (kp s + ki)
/// num e^{-τs}: num e^{-τz}/Δ'(z) and (kp z + ki)/z times that; P, Δ = den +
/// kp num e^{-τs}: num e^{-τz}/(z Δ'(z)) and kp times that.
fn dominant_speed(roots: &[C], loop_: &CharPoly, plant: &Plant, (kp, ki): (f64, f64)) -> f64 {
    let top = if plant.has_delay() {
        2.0 * PADE_ORDER as f64 / plant.delay()
    } else {
        f64::INFINITY
    };
    // In sixth powers (speed⁶ = |z|⁶ · life⁶ · residue), one root taken at
    // the end: this runs for every controller, and libm's hypot and powf
    // per root cost more than the roots themselves.
    // Fastest first (modulus times life): a root no faster than the best
    // so far cannot beat it (its residue weight is at most 1), so most
    // residues are never needed. Ordered by a bound of that product, so
    // that the roots bounded below the best are not refined: `refined`
    // moves a root by at most a tenth of its modulus (1.1⁶ = 1.7716, here
    // rounded up), and life6 is at most most_life6().
    let mut fast: Vec<(f64, C)> = roots
        .iter()
        .filter(|z| z.norm_sqr() <= top * top && z.norm_sqr() > 0.0)
        .map(|&z| {
            let m = z.norm_sqr().powi(3);
            let bound = if life6(z, plant) == 1.0 {
                m
            } else {
                1.78 * most_life6() * m
            };
            (bound, z)
        })
        .collect();
    fast.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut best = 0.0;
    for (bound, z) in fast {
        if bound <= best {
            break;
        }
        let z = refined(z, loop_, plant, (kp, ki));
        let m = z.norm_sqr().powi(3) * life6(z, plant);
        if m <= best {
            continue;
        }
        let (_, slope) = loop_.eval_with_derivative(z, kp, ki);
        let open = poly::eval(plant.num(), z) * (-plant.delay() * z).exp();
        let (load, reference) = if ki == 0.0 {
            let load = open / (z * slope);
            (load, load * kp)
        } else {
            let load = open / slope;
            (load, load * (z * kp + ki) / z)
        };
        let r = load.norm_sqr().sqrt() + reference.norm_sqr().sqrt();
        if r > RESIDUE {
            best = f64::max(best, m * r.min(1.0));
        }
    }
    best.powf(1.0 / 6.0)
}

/// A long-lived root of the Padé model, refined by Newton on the loop's
/// own characteristic function: the model's real parts are poor for a
/// lightly damped mode (-8.9e-3 for -1.03e-3, hostile finding), and `life6`
/// weighs by them. Kept as it was where Newton does not settle near it.
fn refined(z: C, loop_: &CharPoly, plant: &Plant, (kp, ki): (f64, f64)) -> C {
    if life6(z, plant) == 1.0 {
        return z;
    }
    let mut s = z;
    for _ in 0..8 {
        let (v, d) = loop_.eval_with_derivative(s, kp, ki);
        let step = v / d;
        if !step.is_finite() || (s - step - z).norm_sqr() > 0.01 * z.norm_sqr() {
            return z;
        }
        s -= step;
        if step.norm_sqr() <= 1e-20 * s.norm_sqr() {
            return s;
        }
    }
    z
}

/// With a delay a root's weight for the step, to the sixth power:
/// DELAY_ANGLE counts on the fast roots dying within a few radians (the
/// chain of delay roots, |z|/|Re z| ≲ 2), while a mode's interpolation
/// error builds up over the |z|/|Re z| radians it lives, so a longer-lived
/// one is weighted by (|z|/(2|Re z|))^(1/6), up to DELAY_ANGLE/ANGLE: never
/// coarser than a loop without a delay takes (a mode at 3.3 rad/s beside a
/// 1.5 s delay, |z|/|Re z| = 3200, at 0.75 rad per step: overshoot 1.8e-5
/// and IAE 1.3e-4 off, hostile finding).
fn life6(z: C, plant: &Plant) -> f64 {
    if !plant.has_delay() {
        return 1.0;
    }
    let radians = z.norm_sqr().sqrt() / (2.0 * z.re.abs());
    radians.max(1.0).min(most_life6())
}

/// The largest weight `life6` gives.
fn most_life6() -> f64 {
    (DELAY_ANGLE / ANGLE).powi(6)
}

/// The highest frequency where the loop gain (|kp| + |ki|/ω)|G(jω)| still
/// reaches LOOP_GAIN, on a log grid of six decades about the plant's scale
/// (the plant's scale if it never falls that low). |G| on the grid is
/// tabulated once per sweep.
struct LoopBand {
    scale: f64,
    /// (ω, |G(jω)|), from the highest ω down.
    gains: Vec<(f64, f64)>,
}

impl LoopBand {
    /// From 1e3 times the fastest of the plant's poles, zeros and 1/delay
    /// down to 1e-3 times the slowest, 20 points a decade: with a lag far
    /// faster than the rest the loop's band lies decades below `scale`
    /// (it was looked for within 1e-3 of it, not found, and taken as
    /// `scale`: a step of 1e-6 beside a 1 s delay).
    fn new(plant: &Plant, scale: f64) -> Self {
        let low = plant.slowest_scale();
        let decades = (scale / low).log10().max(0.0) + 6.0;
        let points = (20.0 * decades).ceil() as usize;
        let gains = (0..=points)
            .map(|k| {
                let w = scale * 10f64.powf(3.0 - decades * k as f64 / points as f64);
                (w, plant.eval(C::new(0.0, w)).norm())
            })
            .collect();
        LoopBand { scale, gains }
    }

    fn of(&self, kp: f64, ki: f64) -> f64 {
        self.gains
            .iter()
            .find(|&&(w, g)| (kp.abs() + ki.abs() / w) * g >= LOOP_GAIN)
            .map_or(self.scale, |&(w, _)| w)
    }
}

/// Loop gains below this are not resolved (their roots' residues are small).
const LOOP_GAIN: f64 = 0.05;
/// Most steps per delay (the history's length).
const MAX_LAG: usize = 1_000_000;

/// Residues below this leave every measure alone (the band is 1e-2 wide).
const RESIDUE: f64 = 1e-5;
/// Radians per step of the fastest relevant root, for a unit residue: a
/// mode's interpolation error goes as residue·(|z|h)⁶, so `dominant_speed`
/// weighs each root by residue^(1/6). Without a delay the discretisation is
/// exact and the segments' error remains: at 0.8 a lightly damped loop's
/// overshoot and rise time were 1.3e-5 and 1.7e-5 off python-control's
/// (hostile finding), at 0.5 within 1e-6; 1.2 moved a rise time by 2e-4.
const ANGLE: f64 = 0.5;
/// The same with a delay, where it also bounds the step against the loop
/// band. The roots that set it are the chain of delay roots, which decay
/// within a few delays: the measured times lie within about 2e-9 of a solve
/// 60 times finer over the CSTR's stability region (1e-10 at 0.8, for twice
/// the steps), and the delay loops of the tests agree to the same tolerances.
const DELAY_ANGLE: f64 = 1.6;

/// The largest error a step may leave in the delayed input after a kink
/// (see `Kinks`), for inputs of order one.
const KINK_TOL: f64 = 1e-6;

/// The response after a kink. Every delay the plant's input leaves rest or
/// turns a corner, and the controller output takes up the plant's fast
/// modes within their own time constants: a lag far faster than the delay
/// shows in v'' at the kink (cAB of the unit step) long after it has died
/// out, and a quintic through it puts a hump of 0.017 h² v'' into the
/// input a delay later (1e-4 s beside a 1 s delay and a 3 s lag: an
/// overshoot of 64 % for none, hostile finding). The roots of the loop do
/// not show such a lag (it is beyond the Padé model's reach), so each step
/// τ/m is tried on the plant's own unit step from rest: the largest
/// departure of the quintic through the step's ends from the exact
/// response, at eighths of the step, times |kp| (v = -kp y + …), must stay
/// within KINK_TOL.
struct Kinks {
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: DVector<f64>,
    delay: f64,
    /// The departure of each step tried, by m.
    tried: std::collections::HashMap<usize, f64>,
}

impl Kinks {
    fn new(plant: &Plant) -> Self {
        let (a, b, c, _) = realise(plant);
        Kinks {
            a,
            b,
            c,
            delay: plant.delay(),
            tried: Default::default(),
        }
    }

    /// The departure over a step h: x from rest under a unit input at
    /// eighths of the step, z = [x; 1] stepped by exp([A B; 0 0] h/8).
    fn departure(&self, h: f64) -> f64 {
        let (a, b, c) = (&self.a, &self.b, &self.c);
        let n = a.nrows();
        let mut m = DMatrix::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(a);
        m.view_mut((0, n), (n, 1)).copy_from(b);
        let e = (m * (h / 8.0)).exp();
        let mut z = DVector::zeros(n + 1);
        z[n] = 1.0;
        let xs: Vec<DVector<f64>> = (0..=8)
            .map(|_| {
                let x = z.rows(0, n).into_owned();
                z = &e * &z;
                x
            })
            .collect();
        let y = |x: &DVector<f64>| c.dot(x);
        let slope = |x: &DVector<f64>| c.dot(&(a * x + b));
        let curvature = |x: &DVector<f64>| c.dot(&(a * (a * x + b)));
        let (x0, x1) = (&xs[0], &xs[8]);
        let q = Seg {
            t0: 0.0,
            h,
            y0: y(x0),
            d0: slope(x0),
            e0: curvature(x0),
            y1: y(x1),
            d1: slope(x1),
            e1: curvature(x1),
        }
        .quintic();
        (1..8)
            .map(|k| (q.at(k as f64 / 8.0) - y(&xs[k])).abs())
            .fold(0.0, f64::max)
    }

    /// The longest step τ/m, m ≥ m0 on the grid of `quantised`, that keeps
    /// the kinks within KINK_TOL for a gain kp; None past MAX_LAG.
    fn lag(&mut self, kp: f64, m0: usize) -> Option<usize> {
        let mut m = m0;
        while m <= MAX_LAG {
            let e = match self.tried.get(&m) {
                Some(&e) => e,
                None => {
                    let e = self.departure(self.delay / m as f64);
                    self.tried.insert(m, e);
                    e
                }
            };
            if kp.abs() * e <= KINK_TOL {
                return Some(m);
            }
            m = quantised(m as f64 * 1.1);
        }
        None
    }
}

fn too_stiff(plant: &Plant, kp: f64) -> Error {
    Error::argument(
        "plant",
        format!(
            "a lag too fast beside the delay {}: with kp = {kp} no step down to \
             delay/{MAX_LAG} keeps its trace in the delayed input below {KINK_TOL:e}; \
             model the fast lag as static",
            plant.delay()
        ),
    )
}

/// The smallest of m, ⌈2^{1/4}⌉-spaced, at least m: few distinct delay
/// steps in a grid, so each thread computes few step maps.
fn quantised(m: f64) -> usize {
    let j = (4.0 * m.max(1.0).log2()).ceil();
    (2f64.powf(j / 4.0) - 1e-9).ceil().max(m.ceil()) as usize
}

/// Measures of every controller (kp[i], ki[i]), in parallel.
///
/// Each stable controller is simulated over its own horizon (or the common
/// one given) with a step that gives `timing.steps` steps over it and
/// resolves its fastest relevant root (ANGLE, DELAY_ANGLE); with a delay
/// the step divides the delay.
pub fn time_sweep(
    prepared: &Prepared,
    kp: &[f64],
    ki: &[f64],
    timing: Timing,
) -> Result<Vec<Metrics>> {
    let plant = prepared.plant();
    let Timing {
        band,
        horizon,
        steps,
        cap,
    } = timing;
    if !(band > 0.0 && band < 1.0) {
        return Err(Error::argument(
            "band",
            format!("must lie in (0, 1), got {band}"),
        ));
    }
    for (name, value) in [("t", horizon), ("max_horizon", cap)] {
        if let Some(t) = value {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::argument(
                    name,
                    format!("the horizon must be finite and > 0, got {t}"),
                ));
            }
        }
    }
    if !(2..=MAX_STEPS).contains(&steps) {
        return Err(Error::argument(
            "steps",
            format!("must lie in [2, {MAX_STEPS}], got {steps}"),
        ));
    }
    // Stability by the certified count. A horizon and a step need only time
    // scales: the model's roots, or the certified ones where the model
    // disagrees with the verdict (a model root right of the axis).
    let stab = Stability::new(prepared)?;
    let stable = stab.mask(prepared, kp, ki)?;
    let loop_band = plant
        .has_delay()
        .then(|| LoopBand::new(plant, prepared.frequency_scale()));
    // (stable, abscissa, speed, the loop band's edge or NaN), in parallel.
    let roots = crate::map_each(kp.len(), |n, ws| {
        let (p, i) = (kp[n], ki[n]);
        if !stable[n] {
            return (false, f64::NAN, 0.0, f64::NAN);
        }
        let edge = loop_band.as_ref().map_or(f64::NAN, |b| b.of(p, i));
        let loop_ = stab.finder(i).charpoly();
        let model = stab.finder(i).model_roots(p, i, ws);
        let a = model.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        if a < 0.0 {
            let speed = dominant_speed(model, loop_, plant, (p, i));
            // The Padé model's rightmost root can be far off (a lightly
            // damped mode beside a delay: -8.9e-3 for -1.03e-3, a horizon
            // nine times short, hostile finding): a horizon of our own
            // takes the certified abscissa.
            // NaN where roots cluster: the model's.
            if horizon.is_none() && plant.has_delay() {
                let certified = stab.abscissa(p, i, ws);
                let a = if certified.is_nan() { a } else { certified };
                return (true, a, speed, edge);
            }
            return (true, a, speed, edge);
        }
        let a = stab.abscissa(p, i, ws);
        (
            true,
            a,
            dominant_speed(&ws.roots, loop_, plant, (p, i)),
            edge,
        )
    });
    let rule = (50.0 / band).ln();
    let own = |a: f64| {
        if a < 0.0 {
            (plant.delay() + rule / -a).min(cap.unwrap_or(f64::INFINITY))
        } else {
            f64::INFINITY
        }
    };
    // Stable by the count with an uncertified abscissa: the longest span.
    let longest = roots
        .iter()
        .filter(|r| r.0)
        .map(|r| own(r.1))
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max);
    let sim = Simulator { plant, band };
    let mut kinks = plant.has_delay().then(|| Kinks::new(plant));
    let mut out = vec![Metrics::default(); kp.len()];
    let mut failed = false;
    for (i, (o, &(stable, a, speed, edge))) in out.iter_mut().zip(&roots).enumerate() {
        if !stable {
            continue;
        }
        let span = horizon.unwrap_or_else(|| match own(a) {
            t if t.is_finite() => t,
            _ => cap.unwrap_or(longest),
        });
        if span == 0.0 {
            failed = true;
            continue;
        }
        let asked = span / steps as f64;
        let mut h = asked;
        let angle = if plant.has_delay() {
            DELAY_ANGLE
        } else {
            ANGLE
        };
        if speed > 0.0 {
            h = h.min(angle / speed);
        }
        if plant.has_delay() {
            // The chain of delay roots reaches up to where the loop gain
            // fades (the loop band's edge); with a long delay it decays as
            // slowly as the dominant roots, beyond the Padé model's reach.
            h = h.min(angle / edge);
        }
        // Whether the steps asked for, not the loop's roots, set the step.
        let by_steps = h == asked;
        let mut kinked = false;
        if let Some(kinks) = &mut kinks {
            let m = quantised(plant.delay() / h).min(MAX_LAG);
            let fine = kinks.lag(kp[i], m).ok_or_else(|| too_stiff(plant, kp[i]))?;
            kinked = fine > m;
            h = plant.delay() / fine as f64;
        }
        // Never coarser than accuracy needs. Past MAX_STEPS a horizon under
        // max_horizon is cut (a loop not settled within it is reported so,
        // as max_horizon says); a horizon asked for, one of our own without
        // a bound (it promises to show the loop settling: a fast lag beside
        // a delay was reported as never settling, hostile finding), or one
        // the kinks' step cannot cover, is not.
        if span > MAX_STEPS as f64 * h && (horizon.is_some() || cap.is_none() || kinked) {
            let (name, what) = match (horizon, cap) {
                (Some(_), _) => ("t", "the horizon t"),
                (None, Some(_)) => ("max_horizon", "the horizon"),
                (None, None) => ("max_horizon", "its own horizon"),
            };
            let why = match (kinked, by_steps, plant.has_delay()) {
                (true, _, _) => "for a lag far faster than the delay",
                (false, false, _) => "for the loop's fast roots",
                (false, true, true) => "the steps asked for, made to divide the delay",
                (false, true, false) => "the steps asked for",
            };
            return Err(Error::argument(
                name,
                format!(
                    "(kp, ki) = ({}, {}) needs steps of {h:.3e} ({why}): {what}, {span:.4e}, is \
                     more than {MAX_STEPS} of them; pass {name} <= {:.4e}{}",
                    kp[i],
                    ki[i],
                    MAX_STEPS as f64 * h,
                    if by_steps { " or fewer steps" } else { "" }
                ),
            ));
        }
        let span = span.min(MAX_STEPS as f64 * h);
        // Marks the work: the step, and the span in `horizon`.
        o.step = h;
        o.horizon = span;
    }
    if failed {
        return Err(Error::argument(
            "t",
            "a stable loop has no certified decay to derive a horizon from; pass one",
        ));
    }
    // The work: (controller, step, steps).
    let steps_of = |span: f64, h: f64| ((span / h - 1e-9).ceil() as usize).clamp(1, MAX_STEPS);
    let work: Vec<(usize, f64, usize)> = out
        .iter()
        .enumerate()
        .filter(|(_, o)| o.step.is_finite())
        .map(|(i, o)| (i, o.step, steps_of(o.horizon, o.step)))
        .collect();
    for (i, m) in simulate(&sim, work, (kp, ki)) {
        out[i] = m;
    }
    // The rule reads the slowest mode's decay, not its residue: a stable
    // loop still out of the band at the end of its own horizon (a large
    // residue beside a small final value: settling at 60.54 s after a
    // horizon of 57.2 s, hostile finding) runs again, four times as long,
    // up to max_horizon or the steps allowed.
    if horizon.is_none() {
        for _ in 0..3 {
            let again: Vec<(usize, f64, usize)> = out
                .iter()
                .enumerate()
                .filter(|(_, o)| o.stable && o.step.is_finite())
                .filter(|(_, o)| {
                    o.settling_time.is_infinite() || o.load_recovery_time.is_infinite()
                })
                .filter_map(|(i, o)| {
                    let limit = cap.unwrap_or(f64::INFINITY).min(MAX_STEPS as f64 * o.step);
                    let span = (4.0 * o.horizon).min(limit);
                    (span > o.horizon * (1.0 + 1e-9)).then(|| (i, o.step, steps_of(span, o.step)))
                })
                .collect();
            if again.is_empty() {
                break;
            }
            for (i, m) in simulate(&sim, again, (kp, ki)) {
                out[i] = m;
            }
        }
    }
    // A run ends at the first sample at or past the horizon asked for: what
    // happens after it is not within it.
    if let Some(t) = horizon {
        for m in &mut out {
            for time in [&mut m.settling_time, &mut m.load_recovery_time] {
                if *time > t {
                    *time = f64::INFINITY;
                }
            }
        }
    }
    Ok(out)
}

/// Measures each (controller, step, steps) of `work`: in lanes of LANES
/// controllers sharing a step where the delay allows, by step and then
/// length so a lane seldom waits for a longer one.
fn simulate(
    sim: &Simulator,
    mut work: Vec<(usize, f64, usize)>,
    (kp, ki): (&[f64], &[f64]),
) -> Vec<(usize, Metrics)> {
    let plant = sim.plant;
    work.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.cmp(&b.2)));
    let mut jobs: Vec<&[(usize, f64, usize)]> = Vec::new();
    let mut rest = &work[..];
    while let Some(&(_, h, _)) = rest.first() {
        let lanes = plant.has_delay() && plant.delay() / h < LANE_LAG as f64;
        let len = if lanes && rest.len() >= LANES && rest[LANES - 1].1 == h {
            LANES
        } else {
            1
        };
        let (job, tail) = rest.split_at(len);
        jobs.push(job);
        rest = tail;
    }
    let done: Vec<Vec<(usize, Metrics)>> = crate::pool::run(work.len() >= 16, |min_len| {
        jobs.par_iter()
            .with_min_len(min_len)
            .map_init(Scratch::default, |sc, job| {
                fn group<const L: usize>(
                    job: &[(usize, f64, usize)],
                    kp: &[f64],
                    ki: &[f64],
                ) -> Group<L> {
                    Group {
                        kp: std::array::from_fn(|l| kp[job[l].0]),
                        ki: std::array::from_fn(|l| ki[job[l].0]),
                        h: job[0].1,
                        steps: std::array::from_fn(|l| job[l].2),
                    }
                }
                let metrics: Vec<Metrics> = BUFFERS.with_borrow_mut(|bufs| {
                    if job.len() == LANES {
                        let g = group::<LANES>(job, kp, ki);
                        sim.measure(g, sc, &mut bufs.wide).to_vec()
                    } else {
                        let g = group::<1>(job, kp, ki);
                        sim.measure(g, sc, &mut bufs.one).to_vec()
                    }
                });
                job.iter().map(|w| w.0).zip(metrics).collect()
            })
            .collect()
    });
    done.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::step_response;

    fn timing(horizon: Option<f64>, steps: usize) -> Timing {
        Timing {
            band: 0.02,
            horizon,
            steps,
            cap: None,
        }
    }

    #[test]
    fn first_order_loop_has_closed_form_measures() {
        // G = 1/(s+1), kp = ki = 1: C G = 1/s, y_r = 1 - e^{-t}, y_d = t e^{-t}.
        let p = Prepared::new(Plant::new(&[1.0], &[1.0, 1.0], 0.0).unwrap());
        let m = time_sweep(&p, &[1.0], &[1.0], timing(Some(12.0), 300)).unwrap();
        let m = m[0];
        assert!(m.stable && (m.horizon - 12.0).abs() < 1e-9);
        // Quintic segments within a step of 0.04.
        assert!((m.settling_time - 50f64.ln()).abs() < 1e-7, "{m:?}");
        assert!((m.rise_time - 9f64.ln()).abs() < 1e-7);
        assert!(m.overshoot.abs() < 1e-12);
        assert!((m.iae - (1.0 - (-12f64).exp())).abs() < 1e-7);
        assert!((m.load_peak - (-1f64).exp()).abs() < 1e-8);
        assert!((m.load_iae - (1.0 - 13.0 * (-12f64).exp())).abs() < 1e-7);
        // t e^{-t} = 0.02/e on the tail.
        let mut t: f64 = 6.0;
        for _ in 0..50 {
            let f = t * (-t).exp() - 0.02 * (-1f64).exp();
            t -= f / ((1.0 - t) * (-t).exp());
        }
        assert!(
            (m.load_recovery_time - t).abs() < 1e-8,
            "{} {t}",
            m.load_recovery_time
        );
    }

    /// Settling time, overshoot and the load's measures from a step
    /// response on a fine grid of `sim` (RK4), by linear interpolation.
    fn reference_measures(p: &Plant, kp: f64, ki: f64, span: f64) -> [f64; 4] {
        let lag = 400.0;
        let h = p.delay() / lag;
        let steps = (span / h).round() as usize;
        let run = |input| step_response(p, kp, ki, input, h, steps, &[]).unwrap().0;
        let (r, d) = (run(Input::Reference), run(Input::Load));
        let last_exit = |t: &[f64], y: &[f64], fin: f64, lim: f64| {
            let k = (0..y.len())
                .rev()
                .find(|&k| (y[k] - fin).abs() > lim)
                .unwrap();
            let (a, b) = ((y[k] - fin).abs(), (y[k + 1] - fin).abs());
            t[k] + (a - lim) * (t[k + 1] - t[k]) / (a - b)
        };
        let peak = d.y.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let over = (r.y.iter().fold(f64::MIN, |m, v| m.max(*v)) - 1.0) * 100.0;
        [
            last_exit(&r.t, &r.y, 1.0, 0.02),
            over,
            peak,
            last_exit(&d.t, &d.y, 0.0, 0.02 * peak),
        ]
    }

    #[test]
    fn delay_loops_agree_with_a_fine_rk4_solve() {
        let cstr = Plant::new(&[1.308], &[13.515 * 6.241, 13.515 + 6.241, 1.0], 4.896).unwrap();
        let lag1 = Plant::new(&[1.0], &[2.0, 1.0], 1.0).unwrap();
        for (p, kp, ki, span) in [(cstr, 0.6, 0.04, 400.0), (lag1, 0.5, 0.3, 60.0)] {
            let p = Prepared::new(p);
            let m = time_sweep(&p, &[kp], &[ki], timing(Some(span), 1500)).unwrap()[0];
            let lag = p.plant().delay() / m.step;
            assert!(m.step <= span / 1500.0 && (lag - lag.round()).abs() < 1e-9);
            let want = reference_measures(p.plant(), kp, ki, span);
            let got = [
                m.settling_time,
                m.overshoot,
                m.load_peak,
                m.load_recovery_time,
            ];
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 2e-4 * w.abs().max(1.0), "{got:?} {want:?}");
            }
        }
    }

    #[test]
    fn unstable_loops_are_not_simulated() {
        let p = Prepared::new(Plant::new(&[1.0], &[10.0, 1.0], 2.0).unwrap());
        let m = time_sweep(&p, &[20.0, 1.0], &[20.0, 0.1], timing(None, 500)).unwrap();
        assert!(!m[0].stable && m[0].settling_time.is_infinite() && m[0].horizon == 0.0);
        assert!(m[1].stable && m[1].settling_time.is_finite());
        // Its own horizon: delay + ln(2500)/|abscissa|.
        assert!(m[1].horizon > m[1].settling_time);
    }

    #[test]
    fn p_control_settles_to_its_offset() {
        // G = 1/(s+1), kp = 1, ki = 0: y_r = 0.5 (1 - e^{-2t}), y_d = 0.5 (1 - e^{-2t}).
        let p = Prepared::new(Plant::new(&[1.0], &[1.0, 1.0], 0.0).unwrap());
        let m = time_sweep(&p, &[1.0], &[0.0], timing(Some(10.0), 400)).unwrap();
        let m = m[0];
        assert!((m.settling_time - 50f64.ln() / 2.0).abs() < 1e-7, "{m:?}");
        assert!(m.iae.is_infinite() && m.load_iae.is_infinite());
        assert!((m.load_peak - 0.5 * (1.0 - (-20f64).exp())).abs() < 1e-9);
        // |y_d - 0.5| = 0.02 · peak.
        let t = -(0.04 * m.load_peak).ln() / 2.0;
        assert!(
            (m.load_recovery_time - t).abs() < 1e-6,
            "{} {t}",
            m.load_recovery_time
        );
    }

    #[test]
    fn a_peak_between_in_band_samples_is_an_exit() {
        // Samples at 1.01 (in the 2 % band around 1) with slopes ±1 over a
        // unit step: the interpolant peaks at 1.32 in between, then falls back.
        let point = |y: f64, left: f64, right: f64| Point {
            y: [y],
            left: [left],
            right: [right],
            right2: [0.0],
            left2: [0.0],
        };
        let pts = [
            point(0.0, 0.0, 0.0),
            point(1.01, 0.0, 1.0),
            point(1.01, -1.0, 0.0),
            point(1.0, 0.0, 0.0),
        ];
        // In two chunks, the second beginning with the first's last sample.
        let signal = |pts: &[Point<1>]| {
            let mut s = Signal::default();
            pts.iter().for_each(|p| s.push(p));
            s
        };
        let mut t = Tracker::new([1.0], Some([0.02]), 0.02, 1.0, Crest::Top);
        let mut scan = Scan::default();
        t.feed(0, &signal(&pts[..3]), [3], &mut scan);
        t.feed(2, &signal(&pts[2..]), [2], &mut scan);
        let seg = |k: usize, y0: f64, d0: f64, y1: f64, d1: f64| Seg {
            t0: (k - 1) as f64,
            h: 1.0,
            y0,
            d0,
            y1,
            d1,
            ..Default::default()
        };
        // The exit is where the interpolant falls back through 1.02.
        let exit = t.last_exit(0);
        let s = seg(2, 1.01, 1.0, 1.01, -1.0);
        assert!(exit > 1.5 && exit < 2.0, "{exit}");
        assert!((s.quintic().at(exit - 1.0) - 1.02).abs() < 1e-12);
    }

    #[test]
    fn the_load_band_follows_the_refined_peak() {
        // The load's band is 2 % of its peak refined between samples. Judged
        // by the sample peak instead, a sample just inside the refined band
        // counted as out, and the recovery came out at a sample: 72.21 for
        // 70.03 at the default steps.
        let p = Prepared::new(Plant::new(&[1.0], &[1.0, 3.5, 3.5, 1.0], 0.0).unwrap());
        let (kp, ki) = (4.975609717575002, 2.4649389042054324);
        let run = |steps| time_sweep(&p, &[kp], &[ki], timing(Some(120.0), steps)).unwrap()[0];
        let (coarse, fine) = (run(200), run(40000));
        let (got, want) = (coarse.load_recovery_time, fine.load_recovery_time);
        assert!((got - want).abs() < 1e-7 * want, "{got} {want}");
    }

    #[test]
    fn bad_timing_is_refused() {
        let p = Prepared::new(Plant::new(&[1.0], &[1.0, 1.0], 0.5).unwrap());
        assert!(time_sweep(&p, &[1.0], &[1.0], timing(Some(f64::NAN), 100)).is_err());
        assert!(time_sweep(&p, &[1.0], &[1.0], timing(None, 1)).is_err());
        let bad = Timing {
            band: 1.5,
            horizon: None,
            steps: 100,
            cap: None,
        };
        assert!(time_sweep(&p, &[1.0], &[1.0], bad).is_err());
        assert!(time_sweep(&p, &[1.0, 2.0], &[1.0], timing(None, 100)).is_err());
    }
}
