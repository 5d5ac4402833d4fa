//! The peak of |S| off the grid: from a controller's grid minimum of
//! |1 + L(jω)|², Newton on the exact |1 + L|² from the minimum of a cubic
//! Hermite model (Brent as the safeguard), the band's edges and ω → ∞.
use crate::criterion::FrequencyData;
use crate::plant::Plant;
use crate::poly;
use crate::screen::TURN;
use crate::simd::Kernel;
use num_complex::Complex64 as C;

/// |1 + L(jω)|² and its ω-derivative at grid point k, from the stored G, G'.
fn grid_value_slope(fd: &FrequencyData, (kp, ki): (f64, f64), k: usize) -> (f64, f64) {
    value_slope(fd.w[k], fd.g[k], fd.dg[k], kp, ki)
}

/// |1 + L(jω)|² and its ω-derivative from G and dG/dω at ω.
#[inline(always)]
fn value_slope(w: f64, g: C, dg: C, kp: f64, ki: f64) -> (f64, f64) {
    let c = C::new(kp, -ki / w);
    let dc = C::new(0.0, ki / (w * w));
    let f = C::new(1.0, 0.0) + c * g;
    let df = dc * g + c * dg;
    (f.norm_sqr(), 2.0 * (f.conj() * df).re)
}

/// |1 + L(jω)|² with the exact plant.
#[inline]
pub fn return_difference2(plant: &Plant, kp: f64, ki: f64, w: f64) -> f64 {
    let s = C::new(0.0, w);
    (C::new(1.0, 0.0) + (s.inv() * ki + kp) * plant.eval(s)).norm_sqr()
}

/// f(ω) = |1 + L(jω)|² with f' and f'' (derivatives in ω), from the
/// exact plant: L = C·R·e^{-τs}, R = num/den, C = kp + ki/s.
pub fn return_difference2_derivs(plant: &Plant, kp: f64, ki: f64, w: f64) -> (f64, f64, f64) {
    let s = C::new(0.0, w);
    let tau = plant.delay();
    let num = poly::eval_with_derivatives2(plant.num(), s);
    let den = poly::eval_with_derivatives2(plant.den(), s);
    derivs_from(w, tau, num, den, C::from_polar(1.0, -tau * w), kp, ki)
}

/// `return_difference2_derivs` from num and den with two derivatives at
/// s = jω, and e = exp(-jτω).
#[inline(always)]
fn derivs_from(
    w: f64,
    tau: f64,
    (n, n1, n2): (C, C, C),
    (d, d1, d2): (C, C, C),
    e: C,
    kp: f64,
    ki: f64,
) -> (f64, f64, f64) {
    let dinv = poly::recip(d);
    let r = n * dinv;
    let r1 = (n1 - r * d1) * dinv;
    let r2 = (n2 - r1 * d1 * 2.0 - r * d2) * dinv;
    let g = r * e;
    let g1 = (r1 - r * tau) * e;
    let g2 = (r2 - r1 * (2.0 * tau) + r * (tau * tau)) * e;
    let inv = C::new(0.0, -1.0 / w);
    let c = inv * ki + kp;
    let c1 = -inv * inv * ki;
    let c2 = inv * inv * inv * (2.0 * ki);
    let f = C::new(1.0, 0.0) + c * g;
    let l1 = c1 * g + c * g1;
    let l2 = c2 * g + c1 * g1 * 2.0 + c * g2;
    // d/dω = j d/ds: F' = j L', F'' = -L''.
    let f1 = C::new(0.0, 1.0) * l1;
    let f2 = -l2;
    (
        f.norm_sqr(),
        2.0 * (f.conj() * f1).re,
        2.0 * (f1.norm_sqr() + (f.conj() * f2).re),
    )
}

/// Newton on f' from `x` inside [a, b]: (x, f(x)), or None when a step
/// leaves the bracket, f'' is not positive, or it does not settle.
fn newton_min(
    fd2: impl Fn(f64) -> (f64, f64, f64),
    mut x: f64,
    a: f64,
    b: f64,
) -> Option<(f64, f64)> {
    for _ in 0..12 {
        let (f, g, h) = fd2(x);
        match newton_step((f, g, h), x, a, b)? {
            (x, Some(v)) => return Some((x, v)),
            (next, None) => x = next,
        }
    }
    None
}

/// One step of `newton_min` from x, given f, f', f'' there: the next x and,
/// once settled, f's minimum; None when the step fails.
#[inline(always)]
fn newton_step((f, g, h): (f64, f64, f64), x: f64, a: f64, b: f64) -> Option<(f64, Option<f64>)> {
    if h.is_nan() || h <= 0.0 {
        return None;
    }
    let step = g / h;
    let x = x - step;
    if x.is_nan() || x <= a || x >= b {
        return None;
    }
    // The quadratic model's minimum f - g²/2h is off by O(step³): taken
    // once the correction itself is below 1e-10 of f (from the parabola's
    // vertex, often at the first evaluation), or the step below rounding.
    let correction = 0.5 * g * step;
    let settled = correction.abs() <= 1e-10 * f || step.abs() <= 1e-13 * x;
    Some((x, settled.then(|| (f - correction).max(0.0))))
}

/// Brent's minimisation of f on [a, b] (golden section with parabolic
/// steps), to a relative tolerance on the abscissa. Returns (x, f(x)).
pub fn brent_min(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, rtol: f64) -> (f64, f64) {
    const GOLD: f64 = 0.381_966_011_250_105_1;
    let mut x = a + GOLD * (b - a);
    let (mut w, mut v) = (x, x);
    let mut fx = f(x);
    let (mut fw, mut fv) = (fx, fx);
    let (mut d, mut e) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        let tol = rtol * x.abs() + 1e-300;
        let tol2 = 2.0 * tol;
        if (x - m).abs() <= tol2 - 0.5 * (b - a) {
            break;
        }
        let mut golden = true;
        if e.abs() > tol {
            let r = (x - w) * (fx - fv);
            let q0 = (x - v) * (fx - fw);
            let mut p = (x - v) * q0 - (x - w) * r;
            let mut q = 2.0 * (q0 - r);
            if q > 0.0 {
                p = -p;
            }
            q = q.abs();
            if p.abs() < (0.5 * q * e).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = if x < m { tol } else { -tol };
                }
                golden = false;
            }
        }
        if golden {
            e = if x < m { b - x } else { a - x };
            d = GOLD * e;
        }
        let u = if d.abs() >= tol {
            x + d
        } else {
            x + tol.copysign(d)
        };
        let fu = f(u);
        if fu <= fx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    (x, fx)
}

/// Where Newton starts: the minimum of the cubic Hermite model of
/// |1 + L|² on the grid interval beside ω_k where the slope changes sign,
/// from the values and slopes of the stored G and G' (off the true minimum
/// by O(h³) of the grid's spacing h, so that one exact evaluation usually
/// settles the peak); ω_k when the model has no such minimum.
fn hermite_start(fd: &FrequencyData, pi: (f64, f64), k: usize) -> f64 {
    let (fk, dk) = grid_value_slope(fd, pi, k);
    let j = if dk < 0.0 { k + 1 } else { k.wrapping_sub(1) };
    if j >= fd.len() {
        return fd.w[k];
    }
    let (fj, dj) = grid_value_slope(fd, pi, j);
    let ((x0, f0, d0), (x1, f1, d1)) = if j > k {
        ((fd.w[k], fk, dk), (fd.w[j], fj, dj))
    } else {
        ((fd.w[j], fj, dj), (fd.w[k], fk, dk))
    };
    if !(d0 < 0.0 && d1 > 0.0) {
        return fd.w[k];
    }
    hermite_minimum((x0, f0, d0), (x1, f1, d1))
}

/// The minimum of the cubic with values and slopes (f0, d0) at x0 and
/// (f1, d1) at x1 > x0, for d0 < 0 < d1.
#[inline(always)]
fn hermite_minimum((x0, f0, d0): (f64, f64, f64), (x1, f1, d1): (f64, f64, f64)) -> f64 {
    // p'(t) = A t² + B t + C on t in [0, 1], with p' < 0 at 0 and > 0 at 1:
    // one root in between, taken by the stable form of the quadratic.
    let h = x1 - x0;
    let a = 6.0 * (f0 - f1) + 3.0 * h * (d0 + d1);
    let b = 6.0 * (f1 - f0) - h * (4.0 * d0 + 2.0 * d1);
    let c = h * d0;
    let disc = (b * b - 4.0 * a * c).max(0.0);
    let q = -0.5 * (b + disc.sqrt().copysign(b));
    let (t0, t1) = (q / a, c / q);
    let inside = |t: f64| (0.0..=1.0).contains(&t);
    let t = if inside(t0) {
        t0
    } else if inside(t1) {
        t1
    } else {
        0.5
    };
    x0 + t * h
}

/// The peak of |S| for one controller, from its grid minimum `grid_value`
/// at index `k`: Newton on the exact |1 + L|² between the neighbouring grid
/// points (Brent and the bracket's ends when Newton does not settle below
/// the grid value), the end points checked at the grid's ends (the band's
/// edge), then the limit at ω → ∞ when the band is unbounded.
/// Returns (J, ω of the peak).
pub fn refine_peak(
    plant: &Plant,
    fd: &FrequencyData,
    kp: f64,
    ki: f64,
    k: usize,
    grid_value: f64,
    w1: f64,
) -> (f64, f64) {
    let n = fd.len();
    let (lo, hi) = (fd.w[k.saturating_sub(1)], fd.w[(k + 1).min(n - 1)]);
    let f = |w: f64| return_difference2(plant, kp, ki, w);
    let fd2 = |w: f64| return_difference2_derivs(plant, kp, ki, w);
    let newton = newton_min(fd2, hermite_start(fd, (kp, ki), k), lo, hi)
        .filter(|&(_, v)| v <= grid_value * (1.0 + 1e-9));
    let (mut w, mut v) = newton.unwrap_or_else(|| {
        let inside = if hi > lo {
            brent_min(f, lo, hi, 1e-12)
        } else {
            (fd.w[k], f(fd.w[k]))
        };
        // Brent may settle in a local minimum above the grid point's value
        // (a coarse grid beside a delay, hostile finding): never worse
        // than the grid.
        [(lo, f(lo)), (fd.w[k], f(fd.w[k])), (hi, f(hi))]
            .into_iter()
            .fold(inside, |best, c| if c.1 < best.1 { c } else { best })
    });
    if k == 0 || k + 1 == n {
        let edge = f(fd.w[k]);
        if edge < v {
            (w, v) = (fd.w[k], edge);
        }
    }
    finish(plant, (kp, ki), (w, v), w1)
}

/// (J, ω) from the least |1 + L|² found, `v` at ω = `w`, or from its limits
/// where they are no larger: at ω → ∞ when the band is unbounded, and at
/// ω → 0 under P control (ki = 0: |S| tends to 1/|1 + kp·G(0)| there, which
/// a grid that starts above 0 only approaches; hostile finding).
#[inline(always)]
fn finish(plant: &Plant, (kp, ki): (f64, f64), (w, v): (f64, f64), w1: f64) -> (f64, f64) {
    let mut best = (w, v);
    if ki == 0.0 {
        let at_zero = limit_at_zero(plant, kp);
        if at_zero < best.1 {
            best = (0.0, at_zero);
        }
    }
    if w1.is_infinite() {
        let at_infinity = limit_return_difference2(plant, kp);
        if at_infinity <= best.1 {
            best = (f64::INFINITY, at_infinity);
        }
    }
    (1.0 / best.1.sqrt(), best.0)
}

/// lim_{ω→0} |1 + kp·G(jω)|² of a P loop: |1 + kp·G(0)|², or infinity
/// where G has a pole at 0 (|L| grows without bound).
fn limit_at_zero(plant: &Plant, kp: f64) -> f64 {
    let (n0, d0) = (
        plant.num()[plant.num().len() - 1],
        plant.den()[plant.den().len() - 1],
    );
    if d0 == 0.0 {
        f64::INFINITY
    } else {
        (1.0 + kp * n0 / d0).powi(2)
    }
}

/// lim_{ω→∞} |1 + L|²: 1 for a strictly proper plant, |1 + kp·n0/d0|² for
/// a biproper one.
pub fn limit_return_difference2(plant: &Plant, kp: f64) -> f64 {
    if plant.relative_degree() == 0 {
        (1.0 + kp * plant.num()[0] / plant.den()[0]).powi(2)
    } else {
        1.0
    }
}

/// One end of an interval `cover` bounds: ω, G, F = 1 + L, F' and |F''|
/// (derivatives in ω).
#[derive(Clone, Copy)]
struct End {
    w: f64,
    g: C,
    f: C,
    df: C,
    d2f: f64,
}

/// min |F + δ·D| over 0 <= δ <= span: the distance from 0 to a segment.
fn segment_distance(f: C, d: C, span: f64) -> f64 {
    let dd = d.norm_sqr();
    let t = if dd > 0.0 {
        (-(f.conj() * d).re / dd).clamp(0.0, span)
    } else {
        0.0
    };
    (f + d * t).norm_sqr().sqrt()
}

/// The peak (J, ω) found from the grid's minimum, made sure of: the grid's
/// least |1 + L| may lie on a shallower dip than one it sampled high (a
/// sharp dip on a ripple of exp(-jωτ): J = 50.12 for 61.18 at τ = 500,
/// hostile finding). On [ω_a, ω_b] each half is bounded from its end:
/// |F(ω_a + δ)| >= |F_a + δ·F'_a| - δ²·M/2, with M twice the larger |F''|
/// of the two ends (the grid resolves the rational part, and intervals
/// turning exp(-jωτ) by more than TURN are split first). Every interval
/// whose bound lies below the peak's |1 + L| is searched by Brent, except
/// those `refine_peak` searched from the grid minimum at index `k`.
pub fn cover(
    plant: &Plant,
    fd: &FrequencyData,
    (kp, ki): (f64, f64),
    k: usize,
    (j, w): (f64, f64),
) -> (f64, f64) {
    if !(j.is_finite() && j > 0.0) || fd.len() < 2 {
        return (j, w);
    }
    let tau = plant.delay();
    let end = |w: f64, g: C, dg: C, d2g: C| {
        // C = kp + ki/(jω), C' = j·ki/ω², C'' = -2j·ki/ω³.
        let c = C::new(kp, -ki / w);
        let c1 = C::new(0.0, ki / (w * w));
        let c2 = C::new(0.0, -2.0 * ki / (w * w * w));
        End {
            w,
            g,
            f: C::new(1.0, 0.0) + c * g,
            df: c1 * g + c * dg,
            d2f: (c2 * g + c1 * dg * 2.0 + c * d2g).norm_sqr().sqrt(),
        }
    };
    let at = |k: usize| end(fd.w[k], fd.g[k], fd.dg[k], fd.d2g[k]);
    let exact = |w: f64| {
        let (g, dg, d2g, _) = crate::criterion::plant_derivatives(plant, w);
        end(w, g, dg, d2g)
    };
    let f = |x: f64| return_difference2(plant, kp, ki, x);
    let mut best = (w, 1.0 / (j * j));
    // refine_peak searched [ω_{k-1}, ω_{k+1}]: a local search, whole
    // where the span turns little.
    let n = fd.len();
    let (lo, hi) = (fd.w[k.saturating_sub(1)], fd.w[(k + 1).min(n - 1)]);
    let near = if tau * (hi - lo) <= TURN {
        (lo, hi)
    } else {
        (f64::INFINITY, f64::NEG_INFINITY)
    };
    let mut stack = Vec::new();
    let mut next = at(0);
    for k in 0..n - 1 {
        let a = next;
        next = at(k + 1);
        stack.push((a, next));
        while let Some((a, b)) = stack.pop() {
            if near.0 <= a.w && b.w <= near.1 {
                continue;
            }
            let half = 0.5 * (b.w - a.w);
            let m = 2.0 * a.d2f.max(b.d2f);
            let bound = segment_distance(a.f, a.df, half).min(segment_distance(b.f, -b.df, half))
                - 0.5 * m * half * half;
            if bound > 0.0 && bound * bound >= best.1 {
                continue;
            }
            let h = b.w - a.w;
            if tau * h > TURN {
                // Before splitting a long turn: |F| >= 1 - |L|, with |C| at
                // most its value at the lower end and |G| (whose delay
                // only turns it) at most twice the larger end's, as the
                // grid resolves the rational part. Most of the band's
                // tail, where |L| is small, goes here unsplit.
                let c = (kp * kp + (ki / a.w).powi(2)).sqrt();
                let g = a.g.norm().max(b.g.norm());
                let floor = 1.0 - 2.0 * c * g;
                if floor > 0.0 && floor * floor >= best.1 {
                    continue;
                }
                let pieces = (tau * h / TURN).ceil().min(64.0) as usize;
                let mut left = a;
                for i in 1..=pieces {
                    let right = if i == pieces {
                        b
                    } else {
                        exact(a.w + h * i as f64 / pieces as f64)
                    };
                    stack.push((left, right));
                    left = right;
                }
                continue;
            }
            let (x, v) = brent_min(f, a.w, b.w, 1e-12);
            if v < best.1 {
                best = (x, v);
            }
        }
    }
    if best.1 < 1.0 / (j * j) {
        (1.0 / best.1.sqrt(), best.0)
    } else {
        (j, w)
    }
}

/// A map cell's peak (J, ω), `found` from its grid minimum, once its rival
/// at grid index `k` is weighed (a local minimum of the samples that the
/// kernel's screen handed on): its dip is refined as the grid minimum's
/// was (`refine_peak`), and the higher |S| kept.
pub fn rival(
    plant: &Plant,
    fd: &FrequencyData,
    w1: f64,
    (kp, ki): (f64, f64),
    k: usize,
    found: (f64, f64),
) -> (f64, f64) {
    let here = grid_value_slope(fd, (kp, ki), k).0;
    let other = refine_peak(plant, fd, kp, ki, k, here, w1);
    if other.0 > found.0 {
        other
    } else {
        found
    }
}

/// Controllers refined together by `refine_peaks`.
const LANES: usize = 8;
type Lanes = [f64; LANES];
/// |τ·(ω - ω_k)| up to which exp(-jτω) is reached from exp(-jτω_k) by the
/// series of `rotation` (its truncation is then below 1e-22).
const REACH: f64 = 0.5;

/// `refine_peak` for each controller (kp[i], ki[i]) whose grid minimum
/// `grid[i]` lies at index `at[i]`, into `out[i]`. Eight at a time take the
/// usual path side by side, so that its arithmetic runs in SIMD lanes: an
/// interior grid minimum, Newton settling at its first step from the
/// Hermite start, exp(-jτω) from the stored exp(-jτω_k) (no sine or cosine).
/// A controller that needs more takes `refine_peak` itself; either way the
/// answer is the same to rounding.
pub fn refine_peaks(
    plant: &Plant,
    fd: &FrequencyData,
    w1: f64,
    (kp, ki): (&[f64], &[f64]),
    (at, grid): (&[usize], &[f64]),
    out: &mut [(f64, f64)],
) {
    let n = out.len();
    for start in (0..n).step_by(LANES) {
        let size = LANES.min(n - start);
        // A short batch repeats its last controller (and drops the copies).
        let lane = |l: usize| start + l.min(size - 1);
        let batch = Batch {
            kp: std::array::from_fn(|l| kp[lane(l)]),
            ki: std::array::from_fn(|l| ki[lane(l)]),
            at: std::array::from_fn(|l| at[lane(l)]),
            grid: std::array::from_fn(|l| grid[lane(l)]),
        };
        let fast = lanes(plant, fd, &batch, w1);
        for (i, fast) in (start..start + size).zip(fast) {
            out[i] =
                fast.unwrap_or_else(|| refine_peak(plant, fd, kp[i], ki[i], at[i], grid[i], w1));
        }
    }
}

struct Batch {
    kp: Lanes,
    ki: Lanes,
    at: [usize; LANES],
    grid: Lanes,
}

fn lanes(plant: &Plant, fd: &FrequencyData, b: &Batch, w1: f64) -> [Option<(f64, f64)>; LANES] {
    // A struct, not a closure: a closure this large is compiled on its own,
    // for SSE2 (see `simd::Kernel`).
    struct Run<'a> {
        plant: &'a Plant,
        fd: &'a FrequencyData,
        b: &'a Batch,
        w1: f64,
    }
    impl Kernel for Run<'_> {
        type Output = [Option<(f64, f64)>; LANES];
        #[inline(always)]
        fn run(self) -> Self::Output {
            lanes_body(self.plant, self.fd, self.b, self.w1)
        }
    }
    crate::simd::widest(Run { plant, fd, b, w1 })
}

/// The usual path of `refine_peak` in lanes, in passes that each vectorise:
/// Hermite starts, the plant's polynomials there, |1 + L|² with two
/// derivatives, then Newton's first step (None where it does not settle).
#[inline(always)]
fn lanes_body(
    plant: &Plant,
    fd: &FrequencyData,
    b: &Batch,
    w1: f64,
) -> [Option<(f64, f64)>; LANES] {
    let n = fd.len();
    let mut out = [None; LANES];
    if n < 3 {
        return out;
    }
    let tau = plant.delay();
    // Gathered first (grid ends are left to refine_peak: from a valid
    // index), so that the arithmetic below runs on whole lanes.
    // Rows: ω, G, dG/dω (re, im) at k - 1, k, k + 1; exp(-jτω_k).
    let mut at = [[0.0; LANES]; 17];
    for (l, &k) in b.at.iter().enumerate() {
        let k = k.clamp(1, n - 2);
        for (r, i) in (k - 1..=k + 1).enumerate() {
            let (g, dg) = (fd.g[i], fd.dg[i]);
            for (c, v) in [fd.w[i], g.re, g.im, dg.re, dg.im].into_iter().enumerate() {
                at[5 * r + c][l] = v;
            }
        }
        (at[15][l], at[16][l]) = (fd.delay_term[k].re, fd.delay_term[k].im);
    }
    let mut x = [0.0; LANES];
    for l in 0..LANES {
        let point = |r: usize| {
            let v = |c: usize| at[5 * r + c][l];
            let (g, dg) = (C::new(v(1), v(2)), C::new(v(3), v(4)));
            let (f, d) = value_slope(v(0), g, dg, b.kp[l], b.ki[l]);
            (v(0), f, d)
        };
        let (below, here, above) = (point(0), point(1), point(2));
        let (left, right) = if here.2 < 0.0 {
            (here, above)
        } else {
            (below, here)
        };
        x[l] = if left.2 < 0.0 && right.2 > 0.0 {
            hermite_minimum(left, right)
        } else {
            here.0
        };
    }
    let (lo, mid, hi, er, ei) = (&at[0], &at[5], &at[10], &at[15], &at[16]);
    let num = polynomial_lanes(plant.num(), &x);
    let den = polynomial_lanes(plant.den(), &x);
    let mut fgh = [(0.0, 0.0, 0.0); LANES];
    let mut turn = [0.0; LANES];
    for l in 0..LANES {
        let z = |p: &[Lanes; 6], i: usize| C::new(p[2 * i][l], p[2 * i + 1][l]);
        turn[l] = -tau * (x[l] - mid[l]);
        let e = C::new(er[l], ei[l]) * rotation(turn[l]);
        let (nz, dz) = (
            (z(&num, 0), z(&num, 1), z(&num, 2)),
            (z(&den, 0), z(&den, 1), z(&den, 2)),
        );
        fgh[l] = derivs_from(x[l], tau, nz, dz, e, b.kp[l], b.ki[l]);
    }
    for l in 0..LANES {
        let k = b.at[l];
        if k == 0 || k + 1 >= n || turn[l].abs() > REACH {
            continue;
        }
        if let Some((w, Some(v))) = newton_step(fgh[l], x[l], lo[l], hi[l]) {
            if v <= b.grid[l] * (1.0 + 1e-9) {
                out[l] = Some(finish(plant, (b.kp[l], b.ki[l]), (w, v), w1));
            }
        }
    }
    out
}

/// p, p', p'' at s = jx in each lane, as (re, im) pairs: the Horner
/// recurrences of `poly::eval_with_derivatives2`, with the product by a
/// purely imaginary s written out.
#[inline(always)]
fn polynomial_lanes(p: &[f64], x: &Lanes) -> [Lanes; 6] {
    let [mut vr, mut vi, mut dr, mut di, mut er, mut ei] = [[0.0; LANES]; 6];
    for &c in p {
        for l in 0..LANES {
            let s = x[l];
            // (a + jb)·js = -bs + jas
            (er[l], ei[l]) = (-ei[l] * s + dr[l] * 2.0, er[l] * s + di[l] * 2.0);
            (dr[l], di[l]) = (-di[l] * s + vr[l], dr[l] * s + vi[l]);
            (vr[l], vi[l]) = (-vi[l] * s + c, vr[l] * s);
        }
    }
    [vr, vi, dr, di, er, ei]
}

/// exp(jθ) for |θ| <= REACH, by the Taylor series of cos and sin.
#[inline(always)]
fn rotation(theta: f64) -> C {
    let u = theta * theta;
    // 1/k! for k = 0..=19; cos to θ^18, sin to θ^19.
    let mut inv = [1.0; 20];
    for k in 1..20 {
        inv[k] = inv[k - 1] / k as f64;
    }
    let (mut c, mut s) = (0.0, 0.0);
    for k in (0..10).rev() {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        c = c * u + sign * inv[2 * k];
        s = s * u + sign * inv[2 * k + 1];
    }
    C::new(c, s * theta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_agree_with_one_controller_at_a_time() {
        // Delay, unstable, rational, biproper and dead-time-dominant plants;
        // a fine grid (the lanes' path) and a coarse one (τ·Δω beyond REACH
        // on the long delay: refine_peak's). 37 controllers: a short batch.
        let plants = [
            Plant::new(&[1.308], &[84.347, 19.756, 1.0], 4.896).unwrap(),
            Plant::new(&[1.0], &[1.0, -1.0], 0.3).unwrap(),
            Plant::new(&[4.0], &[1.0, 1.04, 4.04, 4.0], 0.0).unwrap(),
            Plant::new(&[0.5, 1.0], &[1.0, 2.0], 0.0).unwrap(),
            Plant::new(&[1.0], &[1.0, 1.0], 20.0).unwrap(),
        ];
        let mut in_lanes = 0;
        for p in &plants {
            for (count, ratio) in [(400, 1.02f64), (12, 2.0)] {
                let w: Vec<f64> = (0..count).map(|k| 1e-3 * ratio.powi(k)).collect();
                let fd = FrequencyData::new(p, &w);
                let kp: Vec<f64> = (0..37).map(|i| 0.05 + 0.02 * i as f64).collect();
                let ki: Vec<f64> = (0..37).map(|i| 0.002 + 0.001 * (i % 7) as f64).collect();
                let (mut at, mut grid) = (vec![], vec![]);
                for (&kp, &ki) in kp.iter().zip(&ki) {
                    let (k, f) = (0..w.len())
                        .map(|k| (k, grid_value_slope(&fd, (kp, ki), k).0))
                        .fold((0, f64::INFINITY), |b, c| if c.1 < b.1 { c } else { b });
                    at.push(k);
                    grid.push(f);
                }
                for w1 in [f64::INFINITY, w[w.len() - 1]] {
                    let mut out = vec![(0.0, 0.0); 37];
                    refine_peaks(p, &fd, w1, (&kp, &ki), (&at, &grid), &mut out);
                    let mut fast = 0;
                    for i in 0..37 {
                        let one = refine_peak(p, &fd, kp[i], ki[i], at[i], grid[i], w1);
                        let (a, b) = (out[i], one);
                        assert!((a.0 - b.0).abs() <= 1e-12 * b.0, "{i}: {a:?} {b:?}");
                        assert!(
                            a.1 == b.1 || (a.1 - b.1).abs() <= 1e-12 * b.1,
                            "{i}: {a:?} {b:?}"
                        );
                        if i % 8 == 0 && i + 8 <= 37 {
                            let batch = Batch {
                                kp: std::array::from_fn(|l| kp[i + l]),
                                ki: std::array::from_fn(|l| ki[i + l]),
                                at: std::array::from_fn(|l| at[i + l]),
                                grid: std::array::from_fn(|l| grid[i + l]),
                            };
                            fast += lanes(p, &fd, &batch, w1).iter().flatten().count();
                        }
                    }
                    if count == 400 {
                        in_lanes += fast;
                    }
                }
            }
        }
        // The lanes' path is the usual one on a fine grid: taken on the three
        // delay plants (not at the resonance, nor at the biproper plant's
        // grid end, where Newton needs more than a step or the end counts).
        assert!(in_lanes >= 160, "{in_lanes} of 320 in lanes");
    }

    #[test]
    fn brent_finds_a_parabola_minimum() {
        let (x, fx) = brent_min(|x| (x - 0.3).powi(2) + 2.0, 0.0, 1.0, 1e-12);
        assert!((x - 0.3).abs() < 1e-9 && (fx - 2.0).abs() < 1e-15);
    }

    #[test]
    fn derivatives_match_differences() {
        let p = Plant::new(&[1.0, 0.5], &[2.0, 3.0, 1.0, 0.2], 1.3).unwrap();
        let (w, h) = (0.7, 1e-5);
        let (f, g, c) = return_difference2_derivs(&p, 1.5, 0.4, w);
        let fp = return_difference2(&p, 1.5, 0.4, w + h);
        let fm = return_difference2(&p, 1.5, 0.4, w - h);
        assert!((f - return_difference2(&p, 1.5, 0.4, w)).abs() < 1e-14);
        assert!((g - (fp - fm) / (2.0 * h)).abs() < 1e-8 * (1.0 + g.abs()));
        assert!((c - (fp - 2.0 * f + fm) / (h * h)).abs() < 1e-4 * (1.0 + c.abs()));
    }
}
