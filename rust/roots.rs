//! Closed-loop roots and the spectral abscissa max Re s, for rational loops
//! and for the exact-delay quasi-polynomial. Every answer is certified by a
//! count that does not depend on how the roots were found.
//!
//! - Rational loops: all roots (Aberth–Ehrlich, warm-started along arrays);
//!   the abscissa α is confirmed by a Routh test of p(z + α + ε).
//! - Delay loops: Newton on Δ itself from the roots of a Padé model (good
//!   seeds, never the source of truth), confirmed by the argument-principle
//!   count (`count.rs`) right of α + ε. When the count finds roots that
//!   Newton missed, Newton restarts from the frequencies where the count's
//!   walk passed nearest them; failing that, the abscissa is bracketed by
//!   bisection on counts alone.
//!
//! Warm starts only choose where Newton begins: the certificate makes a
//! point's answer the same inside an array as alone (to the tolerance ε).
use crate::charpoly::CharPoly;
use crate::count::{Counter, Walk};
use crate::plant::{pade, Plant};
use crate::poly;
use num_complex::Complex64 as C;

/// Walk steps all the counts of one bisection may take (~0.1 s).
const BISECTION_STEPS: usize = 2_000_000;
/// Padé order of the model whose roots seed Newton on delay loops.
pub(crate) const PADE_ORDER: usize = 4;
/// Certificates are tried at α ± ε with ε this fraction of the root's
/// scale (and the plant's); a delay loop's then at up to 10⁶× that, a
/// rational one's by Routh bisection: a cluster of k roots is only defined
/// to eps^(1/k), and no line closer to it can be certified.
const REL_TOL: f64 = 1e-10;

/// Reusable buffers for one thread's sequence of evaluations.
#[derive(Default)]
pub struct Workspace {
    pub coeffs: Vec<f64>,
    pub roots: Vec<C>,
    pub buf: Vec<f64>,
    pub walk: Walk,
    shifted: Vec<f64>,
    /// Roots of the Padé model at the previous point: warm starts.
    pade: Vec<C>,
    /// Roots at the point before the previous one: with `roots`, a linear
    /// predictor for evenly spaced points (grid rows).
    before: Vec<C>,
}

/// Replaces `now` by 2·now - before (the linear prediction of the next
/// point's roots) and keeps `now` in `before`.
fn extrapolate(now: &mut [C], before: &mut Vec<C>) {
    if before.len() == now.len() {
        for (n, b) in now.iter_mut().zip(before.iter_mut()) {
            let current = *n;
            *n = current * 2.0 - *b;
            *b = current;
        }
    } else {
        before.clear();
        before.extend_from_slice(now);
    }
}

/// What the core needs to find the roots of one plant's loops.
pub struct RootFinder {
    cp: CharPoly,
    /// The Padé model of the loop (delay only).
    model: Option<CharPoly>,
    /// The argument-principle counter (delay only).
    counter: Option<Counter>,
    /// A frequency scale of the plant (the floor of every tolerance).
    scale: f64,
}

impl RootFinder {
    pub fn new(plant: &Plant) -> Self {
        Self::from_charpoly(CharPoly::new(plant), plant.frequency_scale())
    }

    /// The finder for the loop under a P controller (kp only, ki ignored).
    pub fn proportional(plant: &Plant) -> Self {
        Self::from_charpoly(CharPoly::proportional(plant), plant.frequency_scale())
    }

    fn from_charpoly(cp: CharPoly, scale: f64) -> Self {
        let (model, counter) = if cp.delay > 0.0 {
            let (pn, pd) = pade(cp.delay, PADE_ORDER);
            (
                Some(cp.with_delay_model(&pn, &pd)),
                Some(Counter::new(&cp, scale)),
            )
        } else {
            (None, None)
        };
        RootFinder {
            cp,
            model,
            counter,
            scale,
        }
    }

    /// The plant's frequency scale, the floor of every tolerance.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    pub fn charpoly(&self) -> &CharPoly {
        &self.cp
    }

    /// All roots of a rational loop at (kp, ki) into `ws.roots` (`warm`
    /// reuses the previous ones as starting values).
    pub fn rational_roots(&self, kp: f64, ki: f64, ws: &mut Workspace, warm: bool) {
        debug_assert!(self.counter.is_none());
        self.cp.coeffs_into(kp, ki, &mut ws.coeffs);
        if warm {
            extrapolate(&mut ws.roots, &mut ws.before);
        }
        poly::roots(&ws.coeffs, &mut ws.roots, warm);
    }

    /// The loop's roots for time scales, not a certificate: those of its
    /// Padé model with a delay (right for the slow roots that set a
    /// response's horizon), the exact ones without.
    pub fn model_roots<'w>(&self, kp: f64, ki: f64, ws: &'w mut Workspace) -> &'w [C] {
        match &self.model {
            Some(m) => {
                m.coeffs_into(kp, ki, &mut ws.coeffs);
                poly::roots(&ws.coeffs, &mut ws.pade, true);
                &ws.pade
            }
            None => {
                self.rational_roots(kp, ki, ws, true);
                &ws.roots
            }
        }
    }

    /// True when every closed-loop root is shown to lie strictly left of
    /// Re s = x; false when one lies on or right of it, or when that cannot
    /// be excluded in double precision.
    pub fn left_of(&self, kp: f64, ki: f64, x: f64, ws: &mut Workspace) -> bool {
        self.left_of_certified(kp, ki, x, ws).unwrap_or(false)
    }

    /// `left_of`, None where the delay loop's count could not be certified
    /// (a root within rounding of the line) or a rational loop's shifted
    /// polynomial leaves doubles.
    pub fn left_of_certified(&self, kp: f64, ki: f64, x: f64, ws: &mut Workspace) -> Option<bool> {
        match &self.counter {
            Some(c) => {
                if c.real_root_right_of(kp, ki, x, &mut ws.walk) {
                    return Some(false);
                }
                c.count(kp, ki, x, &mut ws.walk).map(|n| n == 0)
            }
            None => {
                self.cp.coeffs_into(kp, ki, &mut ws.coeffs);
                rational_clear(&ws.coeffs, x, &mut ws.shifted, &mut ws.buf)
            }
        }
    }

    /// max Re s over the closed-loop roots, certified: no root lies right of
    /// the value returned (beyond a relative 1e-10 of the roots' scale, more
    /// where roots cluster). NaN when no certificate could be had.
    pub fn abscissa(&self, kp: f64, ki: f64, ws: &mut Workspace, warm: bool) -> f64 {
        match &self.counter {
            Some(c) => self.delay_abscissa(c, kp, ki, ws, warm),
            None => self.rational_abscissa(kp, ki, ws, warm),
        }
    }

    fn tolerance(&self, root: C) -> f64 {
        REL_TOL * (root.norm() + self.scale)
    }

    fn rational_abscissa(&self, kp: f64, ki: f64, ws: &mut Workspace, warm: bool) -> f64 {
        // No root right of the top root's real part plus a tolerance of its
        // own scale, and the top root a root to rounding. To the largest
        // root's scale, and without the second test, a root lost to a warm
        // start or a spurious one passed: an unstable loop called stable in
        // a shuffled array (-0.0049 for +0.0027 beside roots of 1e4), 1e100
        // for -0.24 after a point at kp = -1e100, 1.2e6 for -1e-16 at
        // kp = 1e16 (hostile findings).
        let ok = |ws: &mut Workspace| {
            let Some(top) = ws
                .roots
                .iter()
                .copied()
                .max_by(|a, b| a.re.total_cmp(&b.re))
            else {
                // A constant polynomial: no roots at all.
                return Some(f64::NEG_INFINITY);
            };
            if !ws.roots.iter().all(|z| z.is_finite()) {
                // Roots beyond doubles (coefficients spanning ~1e600).
                return None;
            }
            let tol = REL_TOL * (top.norm() + self.scale);
            let (c, sh, buf) = (&ws.coeffs, &mut ws.shifted, &mut ws.buf);
            (poly::is_root(c, top) && rational_left_of(c, top.re + tol, sh, buf)).then_some(top.re)
        };
        self.rational_roots(kp, ki, ws, warm);
        if let Some(a) = ok(ws) {
            return a;
        }
        // A warm start may have lost a root: start cold.
        self.rational_roots(kp, ki, ws, false);
        if let Some(a) = ok(ws) {
            return a;
        }
        // A cluster (k roots are only defined to eps^(1/k)) or roots the
        // solver did not resolve: by Routh tests alone, from a line with
        // every root right of it to one with none (the roots' bound),
        // halving in asinh(x/scale): the width near 0 and the orders of
        // magnitude far from it (a bound of 2e300 and an abscissa of
        // -1e-200 are a thousand plain halvings apart: 9.2e49 came back,
        // hostile finding). NaN where a shifted polynomial leaves doubles.
        let r = poly::root_radius(&ws.coeffs);
        let tol = REL_TOL * self.scale;
        let (lo, hi) = (-r * (1.0 + 1e-9) - tol, r * (1.0 + 1e-9) + tol);
        if !(lo.is_finite() && hi.is_finite()) {
            return f64::NAN;
        }
        let scale = self.scale.max(f64::MIN_POSITIVE);
        let t = |x: f64| (x / scale).asinh();
        bisect(
            (lo, hi),
            tol,
            |a, b| scale * (0.5 * (t(a) + t(b))).sinh(),
            |x| rational_clear(&ws.coeffs, x, &mut ws.shifted, &mut ws.buf),
        )
        .unwrap_or(f64::NAN)
    }

    fn delay_abscissa(&self, c: &Counter, kp: f64, ki: f64, ws: &mut Workspace, warm: bool) -> f64 {
        let model = self.model.as_ref().expect("delay loops have a Padé model");
        let delay = self.cp.delay;
        model.coeffs_into(kp, ki, &mut ws.coeffs);
        poly::roots(&ws.coeffs, &mut ws.pade, warm);
        ws.pade.sort_by(|a, b| b.re.total_cmp(&a.re));
        let band = 1.2 * PADE_ORDER as f64 / delay;
        let mut found = std::mem::take(&mut ws.roots);
        found.clear();
        // One of each conjugate pair (Newton's conjugate is the other root),
        // rightmost first, until the next seed lies in a clear gap below the
        // roots found: the certificate's line goes there.
        let upper = |z: &&C| z.norm() < band && z.im >= -1e-8 * (z.norm() + self.scale);
        let mut seeds = ws.pade.iter().filter(upper).peekable();
        let mut below = None;
        while let Some(&seed) = seeds.next() {
            if let Some(r) = self.newton(seed, kp, ki) {
                self.insert_root(&mut found, r);
            }
            let (Some(lowest), Some(next)) = (
                found.iter().map(|z| z.re).reduce(f64::min),
                seeds.peek().map(|z| z.re),
            ) else {
                continue;
            };
            let top = found.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
            if lowest - next > 0.05 * (top.abs() + self.scale) {
                below = Some(0.5 * (lowest + next));
                break;
            }
        }
        found.sort_by(|a, b| b.re.total_cmp(&a.re));
        let certified = self.certify_found(c, kp, ki, &found, below, ws);
        let mut best = found.first().copied();
        ws.roots = found;
        if let Some(alpha) = certified {
            return alpha;
        }
        let mut widen = 1.0;
        for _ in 0..8 {
            let Some(top) = best else { break };
            let tol = widen * self.tolerance(top);
            let x = top.re + tol;
            if c.count(kp, ki, x, &mut ws.walk) == Some(0) {
                return top.re;
            }
            // Roots right of x that Newton missed, or a cluster at the top:
            // restart from where the walk passed nearest them.
            let mut moved = false;
            for &(g, w) in &ws.walk.seeds {
                for start in [C::new(x + g, w), C::new(x, w)] {
                    if let Some(r) = self.newton(start, kp, ki) {
                        if r.re > top.re + 0.5 * tol {
                            best = Some(r);
                            moved = true;
                        }
                    }
                }
            }
            if !moved {
                widen *= 100.0;
                if widen > 1e6 {
                    break;
                }
            }
        }
        // Bracket by counts alone: N(hi) = 0, and N(lo) > 0 (or a root on it).
        let Some(hi) = c.abscissa_bound(kp, ki, &mut ws.walk) else {
            return f64::NAN;
        };
        // `shown`: the highest line with a root shown right of it (a root
        // Newton found, or a certified count), which bounds the abscissa
        // from below.
        let (lo, mut shown) = match best {
            Some(b) => (b.re, b.re),
            None => {
                // No root found at all: step down to a line with roots right
                // of it, not so far that e^{τ|x|} makes the walk endless.
                let mut x = -self.scale;
                loop {
                    match c.count(kp, ki, x, &mut ws.walk) {
                        Some(0) => {}
                        Some(_) => break (x, x),
                        None => break (x, f64::NEG_INFINITY),
                    }
                    if -x * delay > 50.0 {
                        return f64::NAN;
                    }
                    x *= 2.0;
                }
            }
        };
        let tol = REL_TOL * (hi.abs() + lo.abs() + self.scale);
        // Every count costs a walk: past a budget of steps, no certificate.
        // A count that cannot be certified (a root within rounding of the
        // line) is taken as roots right of it, but shows none.
        let mut spent = 0;
        let a = bisect(
            (lo, hi),
            tol,
            |a, b| 0.5 * (a + b),
            |x| {
                let n = c.count(kp, ki, x, &mut ws.walk);
                spent += ws.walk.steps;
                if n.is_some_and(|n| n > 0) {
                    shown = shown.max(x);
                }
                (spent <= BISECTION_STEPS).then_some(n == Some(0))
            },
        );
        let Some(a) = a else { return f64::NAN };
        // Where no count could be certified the bracket rose to its upper
        // end unshown (+2.3e-200 for -7.9e-201 at time constants of 1e200):
        // a root must be shown within what a triple root leaves unresolved
        // in double precision. Below a count that failed on a root (a
        // double root at the origin), lines further down show it.
        let resolved = |shown: f64| {
            shown.is_finite()
                && a - shown <= tol.max(CLUSTER * (a.abs() + shown.abs() + self.scale))
        };
        let mut step = tol;
        while !resolved(shown) && step <= CLUSTER * (a.abs() + self.scale) {
            let x = a - step;
            match c.count(kp, ki, x, &mut ws.walk) {
                Some(0) => return f64::NAN,
                Some(_) => shown = shown.max(x),
                None => {}
            }
            step *= 10.0;
        }
        if resolved(shown) {
            a
        } else {
            f64::NAN
        }
    }

    /// Adds a root found by Newton, and its conjugate, unless already there.
    fn insert_root(&self, found: &mut Vec<C>, mut r: C) {
        let size = r.norm() + self.scale;
        if r.im.abs() <= 1e-9 * size {
            r.im = 0.0;
        }
        for z in [r, r.conj()] {
            if !found.iter().any(|f| (f - z).norm() <= 1e-8 * size) {
                found.push(z);
            }
        }
    }

    /// The abscissa when the roots found (sorted, rightmost first) are all
    /// the roots right of a line: the count there must equal the number
    /// found above it. The line is `below` (a clear gap under every root
    /// found) or, failing that, in the first clear gap among them, so that
    /// it stays clear of every root found and the walk is short.
    fn certify_found(
        &self,
        c: &Counter,
        kp: f64,
        ki: f64,
        found: &[C],
        below: Option<f64>,
        ws: &mut Workspace,
    ) -> Option<f64> {
        let top = found.first()?;
        let (x, above) = match below {
            Some(x) => (x, found.len()),
            None => {
                let gap = 1e-3 * (top.norm() + self.scale);
                let above = (1..found.len())
                    .find(|&i| found[i - 1].re - found[i].re > gap)
                    .unwrap_or(found.len());
                // Below every root found, but not so far that the line meets
                // the delay's chain of roots (or an e^{τ|x|} beyond doubles).
                let x = match found.get(above) {
                    Some(next) => 0.5 * (found[above - 1].re + next.re),
                    None => {
                        let lowest = found[above - 1];
                        lowest.re - 0.1 * (lowest.norm() + 1.0 / self.cp.delay)
                    }
                };
                (x, above)
            }
        };
        (c.count(kp, ki, x, &mut ws.walk) == Some(above)).then_some(top.re)
    }

    fn newton(&self, mut s: C, kp: f64, ki: f64) -> Option<C> {
        for _ in 0..60 {
            let (v, d) = self.cp.eval_with_derivative(s, kp, ki);
            let step = v / d;
            if !step.is_finite() {
                return None;
            }
            s -= step;
            if step.norm_sqr() <= 1e-26 * (self.scale * self.scale + s.norm_sqr()) {
                return Some(s);
            }
        }
        // Slow (multiple-root) convergence still ends close enough.
        let (v, d) = self.cp.eval_with_derivative(s, kp, ki);
        ((v / d).norm() <= 1e-8 * (self.scale + s.norm())).then_some(s)
    }
}

/// Every root of the polynomial `p` strictly left of Re s = x (Routh on p(z + x)).
fn rational_left_of(p: &[f64], x: f64, shifted: &mut Vec<f64>, buf: &mut Vec<f64>) -> bool {
    rational_clear(p, x, shifted, buf) == Some(true)
}

/// `rational_left_of`, None where the shifted polynomial leaves doubles
/// (its infinite coefficients passed the Routh test).
fn rational_clear(p: &[f64], x: f64, shifted: &mut Vec<f64>, buf: &mut Vec<f64>) -> Option<bool> {
    shifted.clear();
    shifted.extend_from_slice(p);
    poly::taylor_shift_in_place(shifted, x);
    shifted
        .iter()
        .all(|c| c.is_finite())
        .then(|| poly::is_hurwitz(shifted, buf))
}

/// The relative width a cluster of roots leaves unresolved in double
/// precision: eps^(1/3), a triple root's.
const CLUSTER: f64 = 6.1e-6;

/// The least x in (lo, hi] that `clear` accepts, to `tol`, given that it
/// accepts hi and (by monotonicity) every larger x. Returns the accepted
/// end, so that the answer errs towards instability.
/// None when `clear` gives up (None).
/// `split(lo, hi)` chooses each point tried (the midpoint where it does
/// not fall strictly inside).
fn bisect(
    (mut lo, mut hi): (f64, f64),
    tol: f64,
    split: impl Fn(f64, f64) -> f64,
    mut clear: impl FnMut(f64) -> Option<bool>,
) -> Option<f64> {
    if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
        return Some(hi);
    }
    for _ in 0..200 {
        if hi - lo <= tol {
            break;
        }
        let mid = match split(lo, hi) {
            m if m > lo && m < hi => m,
            _ => 0.5 * (lo + hi),
        };
        if clear(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn finder(num: &[f64], den: &[f64], delay: f64) -> RootFinder {
        RootFinder::new(&Plant::new(num, den, delay).unwrap())
    }

    #[test]
    fn delay_abscissa_is_a_root_with_none_right_of_it() {
        let rf = finder(&[1.308], &[84.347, 19.756, 1.0], 4.896);
        let mut ws = Workspace::default();
        for (kp, ki) in [(2.0, 0.2), (0.6, 0.04), (-0.5, 0.01), (5.0, 1.0)] {
            let alpha = rf.abscissa(kp, ki, &mut ws, false);
            assert!(alpha.is_finite());
            let c = rf.counter.as_ref().unwrap();
            assert_eq!(c.count(kp, ki, alpha + 1e-6, &mut ws.walk), Some(0));
            assert!(c.count(kp, ki, alpha - 1e-6, &mut ws.walk).unwrap() >= 1);
        }
    }

    #[test]
    fn integrator_with_delay_crosses_at_pi_over_two() {
        // G = exp(-s)/s under P control: Δ = s(s + kp e^{-s}), whose pair
        // crosses the axis at kp = pi/2, s = ±j pi/2 (s = 0 stays a root).
        let rf = finder(&[1.0], &[1.0, 0.0], 1.0);
        let mut ws = Workspace::default();
        let kc = std::f64::consts::FRAC_PI_2;
        assert!(rf.abscissa(kc * 0.99, 0.0, &mut ws, false).abs() < 1e-9);
        assert!(rf.abscissa(kc * 1.01, 0.0, &mut ws, false) > 1e-3);
        assert!(!rf.left_of(kc * 0.99, 0.0, 0.0, &mut ws));
    }

    #[test]
    fn p_controller_loop_has_no_root_at_the_origin() {
        // exp(-s)/s under P control: s + kp e^{-s}, stable for 0 < kp < π/2.
        let rf = RootFinder::proportional(&Plant::new(&[1.0], &[1.0, 0.0], 1.0).unwrap());
        let mut ws = Workspace::default();
        assert!(rf.left_of(1.0, 0.0, 0.0, &mut ws));
        assert!(!rf.left_of(1.6, 0.0, 0.0, &mut ws));
        assert!(!rf.left_of(-0.1, 0.0, 0.0, &mut ws));
    }

    #[test]
    fn p_loop_abscissa_is_the_lambert_w_root() {
        // s·den + kp·num·e^{-τs} = 0 for a lag or an integrator with a delay
        // is u·e^u = c, u = W₀(c) the rightmost root; values from
        // scipy.special.lambertw. (Newton once ran on den alone for P loops:
        // 0 on the integrator, -1 on the lag.)
        let cases = [
            // 0.5 e^{-1.5s}/s: s = W₀(-0.5·kp·1.5)/1.5.
            (&[0.5][..], &[1.0, 0.0][..], 1.5, 0.4, -0.32626815145347676),
            (&[0.5], &[1.0, 0.0], 1.5, 0.5027, -0.655746831180573),
            // e^{-s}/(s + 1): s = W₀(-kp·e) - 1.
            (&[1.0], &[1.0, 1.0], 1.0, 0.1, -1.409315107563665),
            (&[1.0], &[1.0, 1.0], 1.0, 0.3, -1.4597235415989203),
            (&[1.0], &[1.0, 1.0], 1.0, 2.0, -0.09248432229146653),
        ];
        for (num, den, delay, kp, alpha) in cases {
            let rf = RootFinder::proportional(&Plant::new(num, den, delay).unwrap());
            let mut ws = Workspace::default();
            let a = rf.abscissa(kp, 0.0, &mut ws, false);
            assert!((a - alpha).abs() < 1e-9, "kp {kp}: {a} for {alpha}");
        }
    }

    #[test]
    fn double_root_at_the_origin_is_not_stable() {
        // G = 1/s, kp = ki = 0: Δ = s² (with or without a delay).
        for delay in [0.0, 1.0] {
            let rf = finder(&[1.0], &[1.0, 0.0], delay);
            let mut ws = Workspace::default();
            assert!(!rf.left_of(0.0, 0.0, 0.0, &mut ws));
            assert!(rf.abscissa(0.0, 0.0, &mut ws, true).abs() < 1e-6);
        }
    }
}
