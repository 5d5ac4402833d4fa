//! Real polynomials, highest power first: evaluation, arithmetic, Taylor shift,
//! the Routh–Hurwitz test and roots (Aberth–Ehrlich, companion fallback).
use nalgebra::DMatrix;
use num_complex::Complex64 as C;

/// Drop leading zero coefficients (the degree the polynomial really has).
pub fn strip(p: &[f64]) -> &[f64] {
    let first = p.iter().position(|&c| c != 0.0).unwrap_or(p.len());
    &p[first..]
}

/// p(s) at a complex point, by Horner.
#[inline]
pub fn eval(p: &[f64], s: C) -> C {
    p.iter().fold(C::new(0.0, 0.0), |acc, &c| acc * s + c)
}

/// p(x) at a real point.
#[inline]
pub fn eval_real(p: &[f64], x: f64) -> f64 {
    p.iter().fold(0.0, |acc, &c| acc * x + c)
}

/// Bounds on |p(s)| over the circle |s| = r (p with its leading zeros
/// stripped): (|p0| r^n - Σ_{i≥1} |p_i| r^{n-i}, Σ |p_i| r^{n-i}). For
/// |s| >= r, |p(s)|/|s|^n is at least the first over r^n.
pub fn modulus_bounds(p: &[f64], r: f64) -> (f64, f64) {
    let p = strip(p);
    let Some((&lead, rest)) = p.split_first() else {
        return (0.0, 0.0);
    };
    let top = lead.abs() * r.powi(rest.len() as i32);
    let tail = rest.iter().fold(0.0, |acc, c| acc * r + c.abs());
    (top - tail, top + tail)
}

/// Whether z is a root of p to rounding: |p(z)| within a few ulps of
/// Σ |p_i| |z|^(n-i), the size of the terms Horner adds (z is then an
/// exact root of a polynomial within that of p).
pub fn is_root(p: &[f64], z: C) -> bool {
    let r = z.norm();
    let (v, size) = p.iter().fold((C::new(0.0, 0.0), 0.0), |(v, m), &c| {
        (v * z + c, m * r + c.abs())
    });
    // (An overflow shows nothing: inf <= inf passed 9.2e49 as a root.)
    size.is_finite() && v.norm() <= 64.0 * f64::EPSILON * size
}

/// p(s) and p'(s) together.
#[inline]
pub fn eval_with_derivative(p: &[f64], s: C) -> (C, C) {
    let (v, d) = eval_with_derivative_many(p, [s]);
    (v[0], d[0])
}

/// `eval_with_derivative` at K points, their chains interleaved.
#[inline(always)]
pub fn eval_with_derivative_many<const K: usize>(p: &[f64], s: [C; K]) -> ([C; K], [C; K]) {
    let mut v = [C::new(0.0, 0.0); K];
    let mut d = [C::new(0.0, 0.0); K];
    for &c in p {
        for k in 0..K {
            d[k] = d[k] * s[k] + v[k];
            v[k] = v[k] * s[k] + c;
        }
    }
    (v, d)
}

/// p(s), p'(s) and p''(s) together.
#[inline]
pub fn eval_with_derivatives2(p: &[f64], s: C) -> (C, C, C) {
    let zero = C::new(0.0, 0.0);
    let (mut v, mut d, mut dd) = (zero, zero, zero);
    for &c in p {
        dd = dd * s + d * 2.0;
        d = d * s + v;
        v = v * s + c;
    }
    (v, d, dd)
}

/// 1/z with one division (num-complex's `inv` takes two).
#[inline(always)]
pub fn recip(z: C) -> C {
    let r = 1.0 / z.norm_sqr();
    C::new(z.re * r, -z.im * r)
}

/// a/b, with both scaled by a power of two near b's larger part where a
/// or b is beyond 1e±150: num-complex's quotient multiplies their parts
/// and squares b's, which leaves doubles past 1e±154 (G(j·1e160) of
/// 1/(s + 1) came out 0, of 1e299/(s + 1) NaN at 1e11; hostile finding).
/// A power of two scales exactly: the bits are those of a/b wherever
/// that one holds.
#[inline]
pub fn ratio(a: C, b: C) -> C {
    let m = b.re.abs().max(b.im.abs());
    let ma = a.re.abs().max(a.im.abs());
    let plain = |x: f64| x == 0.0 || (1e-150..=1e150).contains(&x);
    if (plain(m) && plain(ma)) || !m.is_finite() {
        return a / b;
    }
    let p = binade(m);
    if p == 0.0 {
        return a / b;
    }
    (a / p) / (b / p)
}

/// 2^floor(log2 x) for a normal x > 0, from its exponent bits (0 for a
/// subnormal x): a factor that scales exactly.
#[inline]
pub fn binade(x: f64) -> f64 {
    f64::from_bits(x.to_bits() & 0x7ff0_0000_0000_0000)
}

/// Product of two polynomials.
pub fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// `p` raised to the power `n`.
pub fn pow(p: &[f64], n: usize) -> Vec<f64> {
    (0..n).fold(vec![1.0], |acc, _| mul(&acc, p))
}

/// `p` padded with leading zeros to `len` coefficients.
pub fn pad(p: &[f64], len: usize) -> Vec<f64> {
    let mut out = vec![0.0; len.saturating_sub(p.len())];
    out.extend_from_slice(p);
    out
}

/// q(z) = p(z + a), by repeated synthetic division (exact for a = 0).
pub fn taylor_shift(p: &[f64], a: f64) -> Vec<f64> {
    let mut q = p.to_vec();
    taylor_shift_in_place(&mut q, a);
    q
}

/// `taylor_shift` without allocating.
pub fn taylor_shift_in_place(q: &mut [f64], a: f64) {
    let n = q.len();
    for i in 0..n {
        for j in 1..n - i {
            q[j] += a * q[j - 1];
        }
    }
}

/// Every root of `p` has a smaller modulus (Fujiwara's bound, 0 for a constant).
pub fn root_radius(p: &[f64]) -> f64 {
    let p = strip(p);
    (1..p.len())
        .map(|k| (p[k] / p[0]).abs().powf(1.0 / k as f64))
        .fold(0.0, f64::max)
        * 2.0
}

/// True when every root of `a` lies in the open left half plane.
///
/// Routh array with exact sign logic: a zero or sign change in the first
/// column means a root on or right of the imaginary axis, so no special
/// treatment of zero pivots is needed for this strict test. `buf` is scratch.
pub fn is_hurwitz(a: &[f64], buf: &mut Vec<f64>) -> bool {
    let a = strip(a);
    let n = a.len();
    if n == 0 {
        return false;
    }
    let sgn = a[0].signum();
    // Necessary condition, and it also rejects NaN coefficients.
    if !a.iter().all(|&c| c * sgn > 0.0) {
        return false;
    }
    if n <= 3 {
        return true;
    }
    let w = n.div_ceil(2);
    buf.clear();
    buf.resize(2 * w, 0.0);
    let (p, q) = buf.split_at_mut(w);
    for (i, &c) in a.iter().enumerate() {
        if i % 2 == 0 {
            p[i / 2] = c * sgn;
        } else {
            q[i / 2] = c * sgn;
        }
    }
    let (mut prev, mut cur) = (p, q);
    for _ in 2..n {
        let ratio = prev[0] / cur[0];
        for i in 0..w - 1 {
            prev[i] = prev[i + 1] - ratio * cur[i + 1];
        }
        prev[w - 1] = 0.0;
        if prev[0] <= 0.0 || prev[0].is_nan() {
            return false;
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    true
}

/// Roots of `p` into `z`. With `warm`, the values already in `z` (if there
/// are as many as the degree) seed the iteration: on a grid the roots of the
/// previous point are excellent starts.
pub fn roots(p: &[f64], z: &mut Vec<C>, warm: bool) {
    let p = strip(p);
    if p.len() <= 1 {
        z.clear();
        return;
    }
    // Exact zero roots first: they would only slow the iteration down.
    let zeros = p.iter().rev().take_while(|&&c| c == 0.0).count();
    let q = &p[..p.len() - zeros];
    let d = q.len() - 1;
    if d == 0 {
        // p = c·s^k: only the exact zeros.
        z.clear();
        z.extend(std::iter::repeat_n(C::new(0.0, 0.0), zeros));
        return;
    }
    if !(warm && z.len() == zeros + d) {
        z.clear();
        z.extend(initial_guesses(q));
        z.extend(std::iter::repeat_n(C::new(0.0, 0.0), zeros));
    }
    let (found, rest) = z.split_at_mut(d);
    rest.iter_mut().for_each(|r| *r = C::new(0.0, 0.0));
    if warm {
        if polish(q, found) {
            return;
        }
        // Real starts would keep Aberth on the real axis (it preserves
        // realness), unable to reach a complex pair born since: lift them.
        for (k, r) in found.iter_mut().enumerate() {
            if r.im.abs() <= 1e-8 * r.re.abs() {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
                r.im = sign * 1e-3 * (1.0 + r.re.abs());
            }
        }
    }
    if !aberth(q, found) {
        found.copy_from_slice(&companion_roots(q));
    }
}

fn initial_guesses(q: &[f64]) -> Vec<C> {
    let d = q.len() - 1;
    let a0 = q[0].abs();
    // Geometric mean of the root moduli, kept inside the Fujiwara bound.
    let mean = (q[d].abs() / a0).powf(1.0 / d as f64);
    let bound = (1..=d)
        .map(|k| (q[k].abs() / a0).powf(1.0 / k as f64))
        .fold(0.0, f64::max)
        * 2.0;
    let r = if mean > 0.0 && mean.is_finite() {
        mean.min(bound)
    } else {
        bound.max(1.0)
    };
    (0..d)
        .map(|k| C::from_polar(r, 2.0 * std::f64::consts::PI * k as f64 / d as f64 + 0.4))
        .collect()
}

/// Newton from warm starts, each root on its own (no O(d²) coupling), then
/// certified: the first two power sums of the roots must match the
/// coefficients (Newton's identities), which fails when two iterates have
/// fallen onto one root. False sends the caller to Aberth.
fn polish(q: &[f64], z: &mut [C]) -> bool {
    // Work on a copy: a failed polish must leave the warm starts as they were.
    let mut buf = [C::new(0.0, 0.0); 64];
    if z.len() > buf.len() {
        return false;
    }
    let w = &mut buf[..z.len()];
    w.copy_from_slice(z);
    for group in w.chunks_mut(POLISH_LANES) {
        if !crate::simd::widest(Newton { q, group }) {
            return false;
        }
    }
    // Past Cauchy's bound on the roots' moduli an iterate is no root (a warm
    // start of 1e100 after a point at kp = -1e100 stayed, and the power sums,
    // which it dominates, passed it: hostile finding).
    let bound = 1.0 + q[1..].iter().fold(0.0, |m: f64, c| m.max((c / q[0]).abs()));
    if w.iter()
        .any(|r| r.norm_sqr() > bound * bound * (1.0 + 1e-9))
    {
        return false;
    }
    let (e1, e2) = (-q[1] / q[0], if q.len() > 2 { q[2] / q[0] } else { 0.0 });
    let p1: C = w.iter().sum();
    let p2: C = w.iter().map(|r| r * r).sum();
    let size: f64 = w.iter().map(|r| r.norm_sqr()).sum();
    let tol = 1e-9 * (size + 1e-300);
    let ok = (p1 - e1).norm_sqr() <= tol * size.max(e1 * e1)
        && (p2 - (e1 * e1 - 2.0 * e2)).norm_sqr() <= tol * size;
    if ok {
        z.copy_from_slice(w);
    }
    ok
}

/// Roots `polish` takes together: one AVX-512 register, or two of AVX2, per
/// part (a degree-7 loop's roots in one group, where four at a time took
/// two groups of scalar complex products).
const POLISH_LANES: usize = 8;

/// Newton's steps on a group of at most POLISH_LANES roots, lane by lane
/// with real and imaginary parts apart, so the loops over the lanes
/// vectorise (on the widest vectors the CPU has: `simd::widest`). The
/// products and quotients are num-complex's, part by part, and each root
/// takes the steps it takes alone, so the roots are the same in any group.
/// False if a step is not finite or a root has not settled.
struct Newton<'a> {
    q: &'a [f64],
    group: &'a mut [C],
}

impl crate::simd::Kernel for Newton<'_> {
    type Output = bool;

    #[inline(always)]
    fn run(self) -> bool {
        const K: usize = POLISH_LANES;
        let Newton { q, group } = self;
        let (mut re, mut im) = ([0.0; K], [0.0; K]);
        for (k, r) in group.iter().enumerate() {
            (re[k], im[k]) = (r.re, r.im);
        }
        let mut settled = [false; K];
        settled[group.len()..].fill(true);
        // Six steps: a start a few per cent off (the last stable neighbour
        // of a sweep, across an unstable gap) converges in five, where
        // four sent one warm start in eight to Aberth.
        for _ in 0..6 {
            // p and p' by Horner: d = d·s + v, v = v·s + c.
            let (mut vr, mut vi, mut dr, mut di) = ([0.0; K], [0.0; K], [0.0; K], [0.0; K]);
            for &c in q {
                for k in 0..K {
                    let (sr, si) = (re[k], im[k]);
                    (dr[k], di[k]) = (
                        dr[k] * sr - di[k] * si + vr[k],
                        dr[k] * si + di[k] * sr + vi[k],
                    );
                    (vr[k], vi[k]) = (vr[k] * sr - vi[k] * si + c, vr[k] * si + vi[k] * sr);
                }
            }
            for k in 0..K {
                if settled[k] {
                    continue;
                }
                // v · recip(p'), as `recip` and num-complex's product.
                let r = 1.0 / (dr[k] * dr[k] + di[k] * di[k]);
                let (ir, ii) = (dr[k] * r, -di[k] * r);
                let (sr, si) = (vr[k] * ir - vi[k] * ii, vr[k] * ii + vi[k] * ir);
                if !(sr.is_finite() && si.is_finite()) {
                    return false;
                }
                (re[k], im[k]) = (re[k] - sr, im[k] - si);
                // After a step of 1e-9 a simple root is at rounding level
                // (quadratic convergence); a double one is as good as it
                // can be (eps^(1/2)).
                settled[k] = sr * sr + si * si <= 1e-18 * (re[k] * re[k] + im[k] * im[k]);
            }
            if settled.iter().all(|&s| s) {
                break;
            }
        }
        for (k, r) in group.iter_mut().enumerate() {
            *r = C::new(re[k], im[k]);
        }
        settled.iter().all(|&s| s)
    }
}

/// Aberth–Ehrlich iteration; a root is done when its backward error is at
/// rounding level. Returns false when it did not converge.
fn aberth(q: &[f64], z: &mut [C]) -> bool {
    let d = z.len();
    // Done flags on the stack for the usual degrees: this runs once per grid point.
    let mut small = [false; 64];
    let mut large = Vec::new();
    let done: &mut [bool] = if d <= small.len() {
        &mut small[..d]
    } else {
        large.resize(d, false);
        &mut large
    };
    for _ in 0..500 {
        let mut all = true;
        for k in 0..d {
            if done[k] {
                continue;
            }
            // Squared moduli and sqrt throughout: `norm()` is a libm hypot, and
            // this loop runs for every root of every grid point.
            let (v, dv) = eval_with_derivative(q, z[k]);
            let r = z[k].norm_sqr().sqrt();
            let scale = q.iter().fold(0.0, |acc, c| acc * r + c.abs());
            if v.norm_sqr() <= (8.0 * f64::EPSILON * scale).powi(2) {
                done[k] = true;
                continue;
            }
            all = false;
            let ratio = v * recip(dv);
            let sum: C = (0..d).filter(|&j| j != k).map(|j| recip(z[k] - z[j])).sum();
            let step = ratio * recip(C::new(1.0, 0.0) - ratio * sum);
            // A coincident iterate gives an infinite sum and a zero step, which
            // must not pass for convergence.
            if step.is_finite() && sum.is_finite() {
                z[k] -= step;
                // A step at rounding level leaves nothing to gain: done
                // without another evaluation.
                done[k] = step.norm_sqr() <= (4.0 * f64::EPSILON).powi(2) * z[k].norm_sqr();
            } else {
                // Coincident iterates: nudge apart.
                z[k] += C::new(1e-8, 1e-8) * (1.0 + z[k].norm());
            }
        }
        if all {
            return true;
        }
    }
    false
}

/// Eigenvalues of the companion matrix: slow and robust, used only when
/// Aberth does not converge. NaN roots where the coefficients are not all
/// finite or the Schur iteration does not converge (it never returned on a
/// loop of time constant 1e78, whose coefficients left doubles).
pub fn companion_roots(q: &[f64]) -> Vec<C> {
    let d = q.len() - 1;
    let mut m = DMatrix::<f64>::zeros(d, d);
    for j in 0..d {
        m[(0, j)] = -q[j + 1] / q[0];
    }
    for i in 1..d {
        m[(i, i - 1)] = 1.0;
    }
    let failed = || vec![C::new(f64::NAN, f64::NAN); d];
    if !m.iter().all(|x| x.is_finite()) {
        return failed();
    }
    // nalgebra's own default tolerance, and a cap on its sweeps.
    match m.try_schur(f64::EPSILON, 1000 * d.max(1)) {
        Some(schur) => schur.complex_eigenvalues().iter().copied().collect(),
        None => failed(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn poly_from_roots(r: &[C]) -> Vec<f64> {
        let mut p = vec![C::new(1.0, 0.0)];
        for &x in r {
            let mut n = vec![C::new(0.0, 0.0); p.len() + 1];
            for (i, &c) in p.iter().enumerate() {
                n[i] += c;
                n[i + 1] -= c * x;
            }
            p = n;
        }
        p.iter().map(|c| c.re).collect()
    }

    #[test]
    fn roots_match_construction() {
        let r = [
            C::new(-1.0, 2.0),
            C::new(-1.0, -2.0),
            C::new(-0.074, 0.0),
            C::new(-0.16, 0.0),
            C::new(3.0, 0.0),
        ];
        let p = poly_from_roots(&r);
        let mut z = Vec::new();
        roots(&p, &mut z, false);
        for x in r {
            let best = z
                .iter()
                .map(|y| (y - x).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(best < 1e-10, "{x} missing from {z:?}");
        }
    }

    #[test]
    fn hurwitz_agrees_with_roots() {
        // Stable, one unstable pair, a root at the origin, a root at +1.
        let cases: [(&[C], bool); 4] = [
            (
                &[C::new(-1.0, 3.0), C::new(-1.0, -3.0), C::new(-0.5, 0.0)],
                true,
            ),
            (
                &[C::new(0.1, 3.0), C::new(0.1, -3.0), C::new(-5.0, 0.0)],
                false,
            ),
            (&[C::new(0.0, 0.0), C::new(-1.0, 0.0)], false),
            (
                &[C::new(1.0, 0.0), C::new(-1.0, 0.0), C::new(-2.0, 0.0)],
                false,
            ),
        ];
        let mut buf = Vec::new();
        for (r, stable) in cases {
            assert_eq!(is_hurwitz(&poly_from_roots(r), &mut buf), stable, "{r:?}");
        }
    }

    #[test]
    fn taylor_shift_moves_roots() {
        let p = poly_from_roots(&[C::new(-1.0, 0.0), C::new(-3.0, 0.0)]);
        // q(z) = p(z - 2) has roots at 1 and -1.
        let q = taylor_shift(&p, -2.0);
        assert!(eval_real(&q, 1.0).abs() < 1e-12 && eval_real(&q, -1.0).abs() < 1e-12);
    }

    #[test]
    fn second_derivative() {
        // p = s^3 - 2s + 5: p'' = 6s.
        let s = C::new(0.3, -1.2);
        let (v, d, dd) = eval_with_derivatives2(&[1.0, 0.0, -2.0, 5.0], s);
        assert!((v - (s * s * s - s * 2.0 + 5.0)).norm() < 1e-14);
        assert!((d - (s * s * 3.0 - 2.0)).norm() < 1e-14);
        assert!((dd - s * 6.0).norm() < 1e-14);
    }

    #[test]
    fn warm_starts_survive_a_real_pair_turning_complex() {
        // The previous point had three real roots; this one a complex pair.
        let truth = [
            C::new(-1.88, 33.0),
            C::new(-1.88, -33.0),
            C::new(-2.0055, 0.0),
        ];
        let p = poly_from_roots(&truth);
        let mut z = vec![C::new(11.06, 0.0), C::new(-9.39, 0.0), C::new(-1.94, 0.0)];
        roots(&p, &mut z, true);
        for x in truth {
            assert!(
                z.iter().any(|y| (y - x).norm() < 1e-9),
                "{x} missing from {z:?}"
            );
        }
    }

    #[test]
    fn polished_roots_are_each_root_on_its_own() {
        // Warm starts 1 % off the roots of degree 3, 7 (one group) and 12
        // (two): the polish finds the roots, each exactly as scalar Newton
        // in num-complex arithmetic from its own start (same bits, whatever
        // the group).
        let pair = |re: f64, im: f64| [C::new(re, im), C::new(re, -im)];
        let real = |re: f64| C::new(re, 0.0);
        let mut all = vec![real(-0.3)];
        all.extend(pair(-0.7, 0.7));
        all.extend(pair(-1.1, 1.4));
        all.extend([real(-1.5), real(-2.2)]);
        all.extend(pair(-1.9, 2.8));
        all.extend(pair(-0.05, 3.5));
        all.push(real(-4.0));
        for d in [3, 7, 12] {
            let truth = all[..d].to_vec();
            let p = poly_from_roots(&truth);
            let starts: Vec<C> = truth.iter().map(|r| r * C::new(1.01, 0.004)).collect();
            let mut z = starts.clone();
            roots(&p, &mut z, true);
            for (k, (&start, &got)) in starts.iter().zip(&z).enumerate() {
                let mut r = start;
                for _ in 0..6 {
                    let (v, dv) = eval_with_derivative(&p, r);
                    let step = v * recip(dv);
                    r -= step;
                    if step.norm_sqr() <= 1e-18 * r.norm_sqr() {
                        break;
                    }
                }
                assert_eq!(
                    (got.re.to_bits(), got.im.to_bits()),
                    (r.re.to_bits(), r.im.to_bits()),
                    "{d} {k}"
                );
                assert!((got - truth[k]).norm() <= 1e-9 * truth[k].norm(), "{d} {k}");
            }
        }
    }

    #[test]
    fn modulus_bounds_hold_on_the_circle() {
        let p = [2.0, -3.0, 0.5, 1.0];
        for r in [0.5, 2.0, 10.0] {
            let (lo, hi) = modulus_bounds(&p, r);
            for k in 0..16 {
                let v = eval(&p, C::from_polar(r, k as f64 * 0.4)).norm();
                assert!(lo <= v + 1e-12 && v <= hi + 1e-12);
            }
        }
    }

    #[test]
    fn monomials_have_only_zero_roots() {
        // s^k, k >= 2, warm or cold: used to index past the end.
        for warm in [false, true] {
            let mut z = vec![C::new(1.0, 0.0); 3];
            roots(&[2.0, 0.0, 0.0, 0.0], &mut z, warm);
            assert_eq!(z, vec![C::new(0.0, 0.0); 3]);
        }
    }

    #[test]
    fn zero_roots_are_exact() {
        let mut z = Vec::new();
        roots(&[1.0, 3.0, 2.0, 0.0], &mut z, false);
        assert_eq!(z.iter().filter(|r| r.norm() == 0.0).count(), 1);
    }
}
