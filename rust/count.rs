//! Certified count of the roots of the delay loop right of a vertical line,
//! by the argument principle.
//!
//! Δ(s) = P(s) + Q(s)·exp(-τ s) with P = s·den (degree d) and
//! Q = (kp s + ki)·num (degree < d: retarded type). Only finitely many roots
//! lie right of the line s = x + jω, and their number is
//! N = d/2 - Φ/π, Φ the change of arg Δ(x + jω) over 0 < ω < ∞.
//!
//! Φ is accumulated over steps chosen so that no turn of the phase can be
//! missed, whatever the ratio of delay to time constants. At each point the
//! exact Taylor coefficients of P and Q are taken (a complex Taylor shift);
//! they and the series of exp(-τu) bound every change over the step, and
//! each step keeps whichever invariant allows the longest step:
//! - |Δ(ω') - Δ(ω)| <= θ|Δ(ω)| over the step (Δ' and Δ'' exact, a majorant
//!   for the rest, where exp(-jτη) on the line has a Taylor remainder free
//!   of the e^{τh} it has on a disk), so the phase turns by less than π/2
//!   and its principal increment is exact; steps stay proportional to the
//!   distance to the nearest root, even where roots cluster, but shrink
//!   like 1/τ;
//! - on the line |exp(-τ s)| is the constant m, so where P is the larger
//!   term, |P - P(ω)| + m|Q| <= δ|P(ω)| (δ < 1) keeps Δ in a disk clear of
//!   0, and the step is limited by P and |Q| alone, not by τ;
//! - where the delay term is the larger, Δ = QE(1 + P/QE) with
//!   |P| + m|Q - Q(ω)| <= δ m|Q(ω)|: the delay's turn -τh is added exactly,
//!   and again the step does not depend on τ (a long delay makes the walk
//!   long only where |P| and m|Q| are within 1 - δ of each other, which is
//!   where roots lie near the line);
//! - once P dominates for good (circle bounds) and every factor of P has
//!   settled, the rest of the turn is read off in closed form.
//!
//! A root within rounding distance of the line, a step that cannot be made
//! or a walk that does not end gives no count (`None`), never a guess.
use crate::charpoly::CharPoly;
use crate::poly;
use num_complex::Complex64 as C;

/// Largest fraction of |Δ| that may change in a step.
const THETA: f64 = 0.95;
/// δ: largest fraction of the larger term's modulus that the change of
/// that term and the modulus of the other together may reach in a step.
const DISK: f64 = 0.999;
/// A term dominates when it is this many times the other: mixed steps are
/// not tried then, and seeds are taken only where neither dominates.
const DOMINANT: f64 = 8.0;
/// Steps before a walk gives up (a delay of 1e4 time constants needs a few
/// thousand).
const MAX_STEPS: usize = 1_000_000;
/// Frequencies kept where a walk passed nearest a root: seeds for Newton.
pub const SEEDS: usize = 6;

/// The per-plant part of the counter.
#[derive(Debug, Clone)]
pub struct Counter {
    /// P = s·den, stripped.
    p: Vec<f64>,
    p_abs: Vec<f64>,
    bs: Vec<f64>,
    b: Vec<f64>,
    delay: f64,
    /// Moduli of the roots of P (the plant's poles and 0), slightly
    /// inflated, and the largest of them.
    root_moduli: Vec<f64>,
    root_bound: f64,
    /// A frequency scale of the plant: the floor of step lengths.
    scale: f64,
}

/// Per-call buffers and the walk's by-products.
#[derive(Default, Debug, Clone)]
pub struct Walk {
    q: Vec<f64>,
    q_abs: Vec<f64>,
    /// Taylor coefficients of P and Q at the current point, lowest first.
    pt: Vec<C>,
    qt: Vec<C>,
    /// The same at the far end of the step being tried.
    pt_next: Vec<C>,
    qt_next: Vec<C>,
    /// Moduli of the four.
    pa: Vec<f64>,
    qa: Vec<f64>,
    pa_next: Vec<f64>,
    qa_next: Vec<f64>,
    /// (distance estimate, ω) at the local minima of |Δ|/|Δ'| along the
    /// line: the frequencies of the roots closest to it, nearest first.
    pub seeds: Vec<(f64, f64)>,
    /// Steps taken by the last walk.
    pub steps: usize,
}

/// Taylor coefficients of `p` (highest first) at s into `out`, lowest first:
/// p(s + u) = Σ out[j] u^j.
fn taylor(p: &[f64], s: C, out: &mut Vec<C>, moduli: &mut Vec<f64>) {
    out.clear();
    out.extend(p.iter().map(|&c| C::new(c, 0.0)));
    let n = out.len();
    for i in 0..n {
        for j in 1..n - i {
            let prev = out[j - 1];
            out[j] += s * prev;
        }
    }
    out.reverse();
    moduli.clear();
    moduli.extend(out.iter().map(|&z| abs(z)));
}

/// |z| without libm's hypot (overflow-safe scaling is not needed here:
/// values are far from the limits of doubles, or the walk gives up).
#[inline(always)]
fn abs(z: C) -> f64 {
    z.norm_sqr().sqrt()
}

/// Σ_{j >= from} a_j h^j, with a_j = |c_j| precomputed.
#[inline]
fn majorant(a: &[f64], h: f64, from: usize) -> f64 {
    a.iter().skip(from).rev().fold(0.0, |acc, z| acc * h + z) * h.powi(from as i32)
}

/// A bound on the part of order >= 3 in u of Q(s + u)·exp(-τu) for u on
/// the line, u = jη with |η| <= h: Σ_i Q_i u^i times the tail of
/// exp(-jτη) from order 3 - i, and that tail is at most (τh)^k/k! (the
/// remainder of e^{jθ} for real θ), with no factor e^{τh} as on a disk.
fn delay_majorant(qa: &[f64], h: f64, tau: f64) -> f64 {
    let z = tau * h;
    // (τh)^k/k! for the orders k = 3, 2, 1, 0 that Q_0, Q_1, Q_2, Q_3... need.
    let tails = [z * z * z / 6.0, 0.5 * z * z, z];
    let mut hi = 1.0;
    let mut sum = 0.0;
    for (i, q) in qa.iter().enumerate() {
        sum += q * hi * tails.get(i).copied().unwrap_or(1.0);
        hi *= h;
    }
    sum
}

/// What a walk keeps invariant over a step.
#[derive(Clone, Copy, PartialEq)]
enum Mode {
    /// P is the larger term: |P - P0| + m|Q| <= δ|P0|, so Δ stays in a disk
    /// about P0 clear of 0 and turns by less than π.
    P,
    /// The delay term is the larger: |P| + m|Q - Q0| <= δ m|Q0|, so Q turns
    /// by less than π/2 and 1 + P/QE stays in the right half plane.
    Q,
    /// Neither: |Δ - Δ0| <= θ|Δ0|.
    Mixed,
}

/// The Taylor data of Δ at one point of the line.
struct Point<'a> {
    pt: &'a [C],
    qt: &'a [C],
    /// Their moduli.
    pa: &'a [f64],
    qa: &'a [f64],
    /// exp(-τ s), and |Δ|, |P|, |Q·exp(-τ s)| there.
    e: C,
    nf: f64,
    np: f64,
    nq: f64,
    /// A bound on the rounding of |P| and |QE| here.
    moduli: f64,
}

impl Point<'_> {
    fn coeff(c: &[C], k: usize) -> C {
        c.get(k).copied().unwrap_or(C::new(0.0, 0.0))
    }

    /// Δ' and Δ''/2 with respect to u at this point (s -> s + u).
    fn slopes(&self, tau: f64) -> (C, C) {
        let q = |k| Self::coeff(self.qt, k);
        let f1 = Self::coeff(self.pt, 1) + (q(1) - q(0) * tau) * self.e;
        let f2 = Self::coeff(self.pt, 2) + (q(2) - q(1) * tau + q(0) * (0.5 * tau * tau)) * self.e;
        (f1, f2)
    }

    /// Whether every point s + jη, |η| <= h, of the line keeps the invariant
    /// of `mode`. On the line |exp(-τ s)| is the constant m, so the
    /// invariants of P and Q modes bound the delay term by its modulus
    /// alone, whatever τ.
    fn fits(&self, mode: Mode, h: f64, tau: f64, m: f64) -> bool {
        match mode {
            Mode::P => majorant(self.pa, h, 1) + m * majorant(self.qa, h, 0) <= DISK * self.np,
            Mode::Q => majorant(self.pa, h, 0) + m * majorant(self.qa, h, 1) <= DISK * self.nq,
            Mode::Mixed => {
                let (f1, f2) = self.slopes(tau);
                h * (abs(f1) + h * abs(f2))
                    + majorant(self.pa, h, 3)
                    + m * delay_majorant(self.qa, h, tau)
                    <= THETA * self.nf
            }
        }
    }

    /// The modes worth trying here: the larger term's first (its steps do
    /// not depend on τ), then mixed unless one term is many times the other
    /// (mixed steps, limited by τ, are then no longer).
    fn modes(&self) -> impl Iterator<Item = Mode> {
        // The margin 1 - δ must dwarf the rounding of the terms.
        let clear = 1024.0 * self.moduli <= (1.0 - DISK) * self.np.max(self.nq);
        let first = if !clear {
            None
        } else if self.nq < DISK * self.np {
            Some(Mode::P)
        } else if self.np < DISK * self.nq {
            Some(Mode::Q)
        } else {
            None
        };
        let mixed = first.is_none() || self.balanced();
        first.into_iter().chain(mixed.then_some(Mode::Mixed))
    }

    /// Neither term is `DOMINANT` times the other.
    fn balanced(&self) -> bool {
        self.nq * DOMINANT > self.np && self.np * DOMINANT > self.nq
    }

    /// The mode and the longest of h, h/2, h/4, ... above `floor` that keeps
    /// its invariant; None when no mode fits above `floor`.
    fn longest(&self, h: f64, floor: f64, tau: f64, m: f64) -> Option<(Mode, f64)> {
        let mut best: Option<(Mode, f64)> = None;
        for mode in self.modes() {
            // No shorter than a step another mode already allows.
            let low = best.map_or(floor, |b| b.1);
            let mut k = h;
            while k > low && !k.is_nan() {
                if self.fits(mode, k, tau, m) {
                    best = Some((mode, k));
                    break;
                }
                k *= 0.5;
            }
            if best.is_some_and(|b| b.1 == h) {
                break;
            }
        }
        best
    }
}

impl Counter {
    pub fn new(cp: &CharPoly, scale: f64) -> Self {
        let p = poly::strip(&cp.a).to_vec();
        let mut roots = Vec::new();
        poly::roots(&p, &mut roots, false);
        // Computed roots are good to far better than this margin; Fujiwara's
        // bound caps them should the root finder ever fail.
        let cap = poly::root_radius(&p);
        let moduli: Vec<f64> = roots
            .iter()
            .map(|z| (z.norm() * (1.0 + 1e-6) + 1e-300).min(cap))
            .collect();
        Counter {
            root_moduli: moduli.clone(),
            root_bound: moduli.iter().copied().fold(0.0, f64::max),
            p_abs: p.iter().map(|c| c.abs()).collect(),
            p,
            bs: cp.bs.clone(),
            b: cp.b.clone(),
            delay: cp.delay,
            scale,
        }
    }

    /// For |s| >= r > every root modulus, |P(s)| >= lower(r)·(|s|/r)^d with
    /// lower(r) = |p0| Π (r - |r_i|); 0 when r does not clear the roots.
    fn p_lower(&self, r: f64) -> f64 {
        self.root_moduli
            .iter()
            .fold(self.p[0].abs(), |acc, &m| acc * (r - m).max(0.0))
    }

    /// The closed-loop degree d = deg P.
    pub fn degree(&self) -> usize {
        self.p.len() - 1
    }

    /// Q = kp·s·num + ki·num into `walk`.
    fn prepare(&self, kp: f64, ki: f64, walk: &mut Walk) {
        walk.q.clear();
        walk.q.extend(
            self.bs
                .iter()
                .zip(&self.b)
                .map(|(&bs, &b)| kp * bs + ki * b),
        );
        let first = walk
            .q
            .iter()
            .position(|&c| c != 0.0)
            .unwrap_or(walk.q.len());
        walk.q.drain(..first);
        walk.q_abs.clear();
        walk.q_abs.extend(walk.q.iter().map(|c| c.abs()));
    }

    /// True when Δ is shown to have a real root right of x: Δ is real on the
    /// real axis and has the sign of P's leading coefficient far right, so
    /// the opposite sign at x (clear of rounding) needs a root in between.
    /// A cheap verdict for half of the plane (one side of the real-root
    /// boundary) before any walk.
    pub fn real_root_right_of(&self, kp: f64, ki: f64, x: f64, walk: &mut Walk) -> bool {
        self.prepare(kp, ki, walk);
        let m = (-self.delay * x).exp();
        if !m.is_finite() {
            return false;
        }
        let v = poly::eval_real(&self.p, x) + m * poly::eval_real(&walk.q, x);
        let size =
            poly::eval_real(&self.p_abs, x.abs()) + m * poly::eval_real(&walk.q_abs, x.abs());
        let eps = f64::EPSILON * 8.0 * (self.degree() + 2) as f64;
        v * self.p[0].signum() < -64.0 * eps * size
    }

    /// Every root of Δ with Re s >= 0 has |s| below the returned radius, so
    /// the spectral abscissa is below it too. None when Q is too large for
    /// doubles.
    pub fn abscissa_bound(&self, kp: f64, ki: f64, walk: &mut Walk) -> Option<f64> {
        self.prepare(kp, ki, walk);
        let mut r = self.root_bound.max(self.scale);
        for _ in 0..2100 {
            let lower = self.p_lower(r);
            let (_, upper) = poly::modulus_bounds(&walk.q, r);
            if !upper.is_finite() || !lower.is_finite() {
                return None;
            }
            if lower > upper {
                return Some(r);
            }
            r *= 1.5;
        }
        None
    }

    /// The number of roots of Δ with Re s > x; None when it cannot be
    /// certified in double precision (a root on the line, to rounding).
    /// `walk.seeds` receives the frequencies where the walk passed nearest
    /// a root.
    pub fn count(&self, kp: f64, ki: f64, x: f64, walk: &mut Walk) -> Option<usize> {
        self.prepare(kp, ki, walk);
        walk.seeds.clear();
        walk.steps = 0;
        let tau = self.delay;
        // |exp(-τ s)| on the line; past ~e^600 the delay term outgrows doubles.
        let log_m = -tau * x;
        if log_m.is_nan() || log_m >= 600.0 || !x.is_finite() {
            return None;
        }
        let m = log_m.exp();
        let d = self.degree();
        let eps = f64::EPSILON * 8.0 * (d + 2) as f64;
        // Past this frequency every factor (s - r_i) of P has settled to
        // within an angle whose d-fold sum is below π of its limit.
        let settle = if d <= 2 {
            1.0
        } else {
            (std::f64::consts::PI / d as f64).sin()
        };
        let tail_from = 1.01 * (x.abs() + self.root_bound) / settle;
        let lead = C::new(self.p[0], 0.0) * C::new(0.0, 1.0).powi(d as i32);
        let Walk {
            q,
            q_abs,
            pt,
            qt,
            pt_next,
            qt_next,
            pa,
            qa,
            pa_next,
            qa_next,
            seeds,
            steps,
        } = walk;
        let zero = C::new(0.0, 0.0);
        let value = |c: &[C]| c.first().copied().unwrap_or(zero);

        let mut w = 0.0;
        taylor(&self.p, C::new(x, 0.0), pt, pa);
        taylor(q, C::new(x, 0.0), qt, qa);
        let mut e = C::new(m, 0.0);
        // Φ so far; steps outside Q mode are summed lazily: the phase at the
        // start of the run, and the run's crossings of the negative real axis.
        let mut phi = 0.0;
        let mut run: Option<(C, i32)> = None;
        let flush = |phi: &mut f64, run: &mut Option<(C, i32)>, now: C| {
            if let Some((start, wraps)) = run.take() {
                *phi += now.arg() - start.arg() + std::f64::consts::TAU * wraps as f64;
            }
        };
        let mut h = self
            .scale
            .min(if tau > 0.0 { 1.0 / tau } else { f64::INFINITY });
        // (distance estimate, ω) at the last two mixed steps.
        let mut near = [(f64::INFINITY, 0.0); 2];
        for step in 0..MAX_STEPS {
            *steps = step;
            let (p0, q0) = (pt[0], value(qt));
            let qe = q0 * e;
            let fk = p0 + qe;
            let r = x.hypot(w);
            let (np, nq, nf) = (abs(p0), abs(qe), abs(fk));
            // Bounds on the rounding of |P| and |QE| (moduli), and of Δ
            // (which also has the rounding of the delay's angle τω), for
            // |s| <= r.
            let moduli_at = |r: f64| {
                let (pr, qr) = (
                    poly::eval_real(&self.p_abs, r),
                    m * poly::eval_real(q_abs, r),
                );
                (eps * (pr + qr), eps * (pr + qr * (1.0 + tau * w)))
            };
            let (moduli, rounding) = moduli_at(r);
            if nf.is_nan() || nf <= 64.0 * rounding {
                return None;
            }
            if w >= tail_from && 2.0 * nq <= np {
                let lower = self.p_lower(w);
                let (_, upper) = poly::modulus_bounds(q, w);
                if lower > 0.0 && m * upper <= 0.5 * lower {
                    flush(&mut phi, &mut run, fk);
                    phi -= (p0 / lead).arg() + (qe / p0 + 1.0).arg();
                    let n = d as f64 / 2.0 - phi / std::f64::consts::PI;
                    let k = n.round();
                    return (k >= 0.0 && (n - k).abs() < 0.05).then_some(k as usize);
                }
            }
            let here = Point {
                pt,
                qt,
                pa,
                qa,
                e,
                nf,
                np,
                nq,
                moduli,
            };
            if here.balanced() {
                // |Δ|/|Δ'| estimates the distance to the nearest root: its
                // local minima are the frequencies of the roots nearest the line.
                let g = nf / abs(here.slopes(tau).0);
                if near[1].0 < near[0].0 && near[1].0 <= g {
                    push_seed(seeds, near[1]);
                }
                near = [near[1], (g, w)];
            }
            // The longest of h, h/2, h/4, ... for which some invariant holds
            // seen from this end (cheap: no evaluation); failing the full h,
            // the full h seen from the far end is tried too (|Δ| may grow
            // much over a step).
            let proposal = h;
            let floor = 1e-15 * (r + self.scale);
            let (mut mode, fit) = here.longest(proposal, floor, tau, m)?;
            h = fit;
            let far_end =
                |h: f64, pt: &mut Vec<C>, pa: &mut Vec<f64>, qt: &mut Vec<C>, qa: &mut Vec<f64>| {
                    let s1 = C::new(x, w + h);
                    taylor(&self.p, s1, pt, pa);
                    taylor(q, s1, qt, qa);
                    C::from_polar(m, -tau * (w + h))
                };
            // Only a mixed step is retried from the far end: P and Q steps
            // are limited by how the terms change, seen alike from both ends.
            let retry = h < proposal && mode == Mode::Mixed;
            let mut e_next = far_end(
                if retry { proposal } else { h },
                pt_next,
                pa_next,
                qt_next,
                qa_next,
            );
            if retry {
                let (p1, q1) = (pt_next[0], value(qt_next));
                let there = Point {
                    pt: pt_next,
                    qt: qt_next,
                    pa: pa_next,
                    qa: qa_next,
                    e: e_next,
                    nf: abs(p1 + q1 * e_next),
                    np: abs(p1),
                    nq: abs(q1 * e_next),
                    moduli: moduli_at(r + proposal).0,
                };
                if let Some(far) = there.modes().find(|&k| there.fits(k, proposal, tau, m)) {
                    (mode, h) = (far, proposal);
                } else {
                    e_next = far_end(h, pt_next, pa_next, qt_next, qa_next);
                }
            }
            let (p1, q1) = (pt_next[0], value(qt_next));
            if mode == Mode::Q {
                flush(&mut phi, &mut run, fk);
                phi += (q1 / q0).arg() - tau * h + (p1 / (q1 * e_next) + 1.0).arg()
                    - (p0 / qe + 1.0).arg();
            } else {
                // The phase turns by less than π/2 over the step, so the
                // chord shows whether it crossed the branch cut of arg.
                let f1 = p1 + q1 * e_next;
                let (up0, up1) = (!fk.im.is_sign_negative(), !f1.im.is_sign_negative());
                let wraps = &mut run.get_or_insert((fk, 0)).1;
                // (the sign bit of a zero imaginary part decides, as in atan2)
                if up0 != up1 && fk.re - fk.im * (f1.re - fk.re) / (f1.im - fk.im) < 0.0 {
                    *wraps += if up0 { 1 } else { -1 };
                }
            }
            w += h;
            e = e_next;
            std::mem::swap(pt, pt_next);
            std::mem::swap(qt, qt_next);
            std::mem::swap(pa, pa_next);
            std::mem::swap(qa, qa_next);
            h *= 2.0;
        }
        None
    }
}

/// Keeps the `SEEDS` points nearest a root, nearest first.
fn push_seed(seeds: &mut Vec<(f64, f64)>, seed: (f64, f64)) {
    if seeds.len() == SEEDS && seeds[SEEDS - 1].0 <= seed.0 {
        return;
    }
    let at = seeds.partition_point(|s| s.0 <= seed.0);
    seeds.insert(at, seed);
    seeds.truncate(SEEDS);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Plant;

    fn counter(num: &[f64], den: &[f64], delay: f64) -> Counter {
        let p = Plant::new(num, den, delay).unwrap();
        Counter::new(&CharPoly::new(&p), p.frequency_scale())
    }

    #[test]
    fn pure_polynomial_counts() {
        // kp = ki = 0: Δ = s (s - 1)(s + 2); right of -1 lie 0 and 1.
        let c = counter(&[1.0], &[1.0, 1.0, -2.0], 1.0);
        let mut w = Walk::default();
        assert_eq!(c.count(0.0, 0.0, -1.0, &mut w), Some(2));
        assert_eq!(c.count(0.0, 0.0, 0.5, &mut w), Some(1));
        assert_eq!(c.count(0.0, 0.0, -3.0, &mut w), Some(3));
        // A root on the line cannot be certified.
        assert_eq!(c.count(0.0, 0.0, 0.0, &mut w), None);
    }

    #[test]
    fn long_delays_take_short_walks() {
        // e^{-1e5 s}/(10 s + 1): the delay term turns ~1e4 times before P
        // dominates, but steps follow it only where |P| and |Q| are close.
        // (Counts checked against a numpy phase walk resolving e^{-jωτ}.)
        let c = counter(&[1.0], &[10.0, 1.0], 1e5);
        let mut w = Walk::default();
        for (kp, ki, n, most) in [
            (0.5, 1e-5, 0, 200),
            (0.99, 1e-6, 0, 5_000),
            (0.5, 1e-4, 4, 200),
            (1.1, 1e-5, 1458, 5_000),
        ] {
            assert_eq!(c.count(kp, ki, 0.0, &mut w), Some(n), "({kp}, {ki})");
            assert!(w.steps < most, "({kp}, {ki}): {} steps", w.steps);
        }
    }

    #[test]
    fn real_roots_are_seen_from_the_sign_at_the_line() {
        // s(s + 1) + (kp s + ki) e^{-s} is ki at 0: negative, a real root
        // lies right of 0; positive proves nothing.
        let c = counter(&[1.0], &[1.0, 1.0], 1.0);
        let mut w = Walk::default();
        assert!(c.real_root_right_of(0.5, -0.1, 0.0, &mut w));
        assert!(c.count(0.5, -0.1, 0.0, &mut w).unwrap() >= 1);
        assert!(!c.real_root_right_of(0.5, 0.1, 0.0, &mut w));
        assert!(!c.real_root_right_of(0.5, 0.0, 0.0, &mut w));
    }

    #[test]
    fn integrator_under_p_control() {
        // s(s + kp e^{-s}): the pair crosses at kp = π/2; s = 0 stays.
        let c = counter(&[1.0], &[1.0, 0.0], 1.0);
        let mut w = Walk::default();
        let kc = std::f64::consts::FRAC_PI_2;
        assert_eq!(c.count(0.99 * kc, 0.0, -1e-3, &mut w), Some(1));
        assert_eq!(c.count(1.01 * kc, 0.0, -1e-3, &mut w), Some(3));
    }
}
