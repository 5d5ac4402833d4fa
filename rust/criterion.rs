//! The H∞ criterion J = sup_{0<ω≤ω1} |S(jω)| = 1 / min |1 + L(jω)|.
//!
//! For fixed ω, 1 + L = 1 + kp·G + ki·G/(jω) is affine in (kp, ki), with
//! G(jω) evaluated once per frequency. Along a row of a grid (ki fixed),
//! |1 + L|² = a·kp² + b·kp + c with a, b, c per frequency: each (controller,
//! frequency) pair then costs two fused multiply-adds and a min. Lists of
//! pairs use the affine form (four FMAs and a multiply). The grid minimum is
//! refined by Newton (Brent as the safeguard) on the exact |1 + L|².
use crate::plant::Plant;
use crate::poly;
use num_complex::Complex64 as C;

/// G(jω) once per frequency, as the coefficients of the affine map
/// Re(1+L) = 1 + kp·Re G + ki·re_i, Im(1+L) = kp·Im G + ki·im_i (G/(jω)
/// kept to spare the kernel a division); and dG/dω, for the cubic Hermite
/// model of |1 + L|² between grid points.
pub struct FrequencyData {
    pub w: Vec<f64>,
    g: Vec<C>,
    re_i: Vec<f64>,
    im_i: Vec<f64>,
    dg: Vec<C>,
}

impl FrequencyData {
    pub fn new(plant: &Plant, w: &[f64]) -> Self {
        let (g, dg): (Vec<C>, Vec<C>) = w.iter().map(|&w| plant_derivative(plant, w)).unzip();
        FrequencyData {
            w: w.to_vec(),
            // G/(jω) = (Im G - j Re G)/ω
            re_i: g.iter().zip(w).map(|(g, w)| g.im / w).collect(),
            im_i: g.iter().zip(w).map(|(g, w)| -g.re / w).collect(),
            g,
            dg,
        }
    }

    pub fn len(&self) -> usize {
        self.w.len()
    }

    pub fn is_empty(&self) -> bool {
        self.w.is_empty()
    }
}

/// Controllers handled together: their running minima stay in L1 while the
/// frequencies stream past.
pub const TILE: usize = 256;
/// Frequencies per block: the inner loop keeps only a running minimum (a
/// pure vector min); the block that holds it is recorded once per block.
const BLOCK: usize = 32;

#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Controllers whose |1 + L|² the tile kernel evaluates: the coefficients
/// of frequency k are read once (`at`), then applied to every controller of
/// a group held in registers (`param`).
pub trait Controllers {
    type Frequency: Copy;
    type Param: Copy + Default;
    fn len(&self) -> usize;
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn at(&self, fd: &FrequencyData, k: usize) -> Self::Frequency;
    fn param(&self, i: usize) -> Self::Param;
    fn value<const FMA: bool>(f: Self::Frequency, p: Self::Param) -> f64;
    /// Lower bounds of `value`, block by block of `BLOCK` frequencies, over
    /// every controller of `group`; false when the form gives none. Blocks
    /// that cannot lower any minimum of the group are then skipped.
    fn block_bounds(&self, _group: &[Self::Param], _out: &mut [f64]) -> bool {
        false
    }
}

/// Arbitrary (kp, ki) pairs: the affine form.
pub struct Pairs<'a> {
    pub kp: &'a [f64],
    pub ki: &'a [f64],
}

impl Controllers for Pairs<'_> {
    type Frequency = [f64; 4];
    type Param = (f64, f64);
    fn len(&self) -> usize {
        self.kp.len().min(self.ki.len())
    }
    #[inline(always)]
    fn at(&self, fd: &FrequencyData, k: usize) -> [f64; 4] {
        [fd.g[k].re, fd.g[k].im, fd.re_i[k], fd.im_i[k]]
    }
    #[inline(always)]
    fn param(&self, i: usize) -> (f64, f64) {
        (self.kp[i], self.ki[i])
    }
    #[inline(always)]
    fn value<const FMA: bool>([rp, ip, ri, ii]: [f64; 4], (kp, ki): (f64, f64)) -> f64 {
        let re = madd::<FMA>(ki, ri, madd::<FMA>(kp, rp, 1.0));
        let im = madd::<FMA>(ki, ii, kp * ip);
        madd::<FMA>(re, re, im * im)
    }
}

/// Per-frequency coefficients of one grid row (one ki): with
/// u = 1 + ki·G/(jω), |1 + L|² = (a·kp + b)·kp + c, a = |G|²,
/// b = 2 Re(u·conj G), c = |u|²; and per block of frequencies the ranges
/// of a, b and c that bound the block's values (`Block`).
pub struct RowCoeffs {
    abc: Vec<[f64; 3]>,
    blocks: Vec<Block>,
}

/// The least and greatest a, b, c over one block of frequencies.
#[derive(Clone, Copy)]
struct Block {
    a: (f64, f64),
    b: (f64, f64),
    c: (f64, f64),
}

impl Block {
    /// A lower bound of every value of the block at kp in [lo, hi]:
    /// a·x² + b·x + c >= a_min·x² + min(b_min·x, b_max·x) + c_min (a, x² and
    /// c >= 0), whose least value on [lo, hi] is that of one of the two
    /// convex parabolas, at its vertex clamped to the range; less 1e-12 of
    /// the terms' size, far above the rounding of either evaluation.
    #[inline(always)]
    fn bound(&self, lo: f64, hi: f64) -> f64 {
        let (a, c) = (self.a.0, self.c.0);
        let least = |b: f64| {
            let v = if a > 0.0 { -0.5 * b / a } else { f64::NAN };
            [lo, hi, v.clamp(lo, hi)]
                .into_iter()
                .filter(|x| !x.is_nan())
                .map(|x| (a * x + b) * x + c)
                .fold(f64::INFINITY, f64::min)
        };
        let size = lo.abs().max(hi.abs());
        let terms = (self.a.1 * size + self.b.0.abs().max(self.b.1.abs())) * size + self.c.1;
        least(self.b.0).min(least(self.b.1)) - 1e-12 * terms
    }
}

impl RowCoeffs {
    pub fn new(fd: &FrequencyData, ki: f64) -> Self {
        let abc: Vec<[f64; 3]> = (0..fd.len())
            .map(|k| {
                let (ur, ui) = (1.0 + ki * fd.re_i[k], ki * fd.im_i[k]);
                let g = fd.g[k];
                [
                    g.re * g.re + g.im * g.im,
                    2.0 * (ur * g.re + ui * g.im),
                    ur * ur + ui * ui,
                ]
            })
            .collect();
        let range = |v: &mut (f64, f64), x: f64| *v = (v.0.min(x), v.1.max(x));
        let blocks = abc
            .chunks(BLOCK)
            .map(|chunk| {
                let empty = (f64::INFINITY, f64::NEG_INFINITY);
                let mut blk = Block {
                    a: empty,
                    b: empty,
                    c: empty,
                };
                for &[a, b, c] in chunk {
                    range(&mut blk.a, a);
                    range(&mut blk.b, b);
                    range(&mut blk.c, c);
                }
                blk
            })
            .collect();
        RowCoeffs { abc, blocks }
    }
}

/// Controllers of one grid row.
pub struct Row<'a> {
    pub kp: &'a [f64],
    pub coeffs: &'a RowCoeffs,
}

impl Controllers for Row<'_> {
    type Frequency = [f64; 3];
    type Param = f64;
    fn len(&self) -> usize {
        self.kp.len()
    }
    #[inline(always)]
    fn at(&self, _: &FrequencyData, k: usize) -> [f64; 3] {
        self.coeffs.abc[k]
    }
    #[inline(always)]
    fn param(&self, i: usize) -> f64 {
        self.kp[i]
    }
    #[inline(always)]
    fn value<const FMA: bool>([a, b, c]: [f64; 3], x: f64) -> f64 {
        madd::<FMA>(madd::<FMA>(a, x, b), x, c)
    }
    #[inline(always)]
    fn block_bounds(&self, group: &[f64], out: &mut [f64]) -> bool {
        let (lo, hi) = group
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                (l.min(x), h.max(x))
            });
        for (o, blk) in out.iter_mut().zip(&self.coeffs.blocks) {
            *o = blk.bound(lo, hi);
        }
        true
    }
}

/// Controllers of a group, kept in registers while the frequencies stream
/// past: 4 AVX-512 or 8 AVX2 registers of running minima.
const GROUP: usize = 32;

#[inline(always)]
fn tile_body<const FMA: bool, L: Controllers>(
    fd: &FrequencyData,
    l: &L,
    m: &mut [f64],
    at: &mut [u64],
) {
    let n = l.len().min(m.len()).min(at.len()).min(TILE);
    let nf = fd.len();
    let mut bounds = vec![0.0; nf.div_ceil(BLOCK)];
    // Blocks in the order they are tried: (lower bound, first frequency).
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(bounds.len());
    for g in (0..n).step_by(GROUP) {
        let size = GROUP.min(n - g);
        // A short group repeats its last controller (and drops the copies).
        let p: [L::Param; GROUP] = std::array::from_fn(|i| l.param(g + i.min(size - 1)));
        order.clear();
        if l.block_bounds(&p[..size], &mut bounds) {
            order.extend(bounds.iter().enumerate().map(|(b, &v)| (v, b * BLOCK)));
            // Lowest bound first: the block holding the minimum usually
            // comes first, and most others are then skipped.
            order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        } else {
            order.extend((0..bounds.len()).map(|b| (f64::NEG_INFINITY, b * BLOCK)));
        }
        let (mut gm, mut gat) = ([f64::INFINITY; GROUP], [0usize; GROUP]);
        let mut worst = f64::INFINITY;
        for &(bound, start) in &order {
            if bound > worst {
                // No controller of the group can go lower here, or later.
                break;
            }
            let mut bm = [f64::INFINITY; GROUP];
            for k in start..(start + BLOCK).min(nf) {
                let f = l.at(fd, k);
                for i in 0..GROUP {
                    let v = L::value::<FMA>(f, p[i]);
                    bm[i] = if v < bm[i] { v } else { bm[i] };
                }
            }
            for i in 0..GROUP {
                // Ties go to the earlier block, as in a scan in order.
                if bm[i] < gm[i] || (bm[i] == gm[i] && start < gat[i]) {
                    (gm[i], gat[i]) = (bm[i], start);
                }
            }
            worst = gm[..size].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        }
        for i in 0..size {
            // The frequency within the winning block.
            let start = gat[i];
            let (mut best, mut v) = (start, f64::INFINITY);
            for k in start..(start + BLOCK).min(nf) {
                let x = L::value::<FMA>(l.at(fd, k), p[i]);
                if x < v {
                    (best, v) = (k, x);
                }
            }
            m[g + i] = gm[i];
            at[g + i] = best as u64;
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn tile_avx512<L: Controllers>(fd: &FrequencyData, l: &L, m: &mut [f64], at: &mut [u64]) {
    tile_body::<true, L>(fd, l, m, at)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tile_avx2<L: Controllers>(fd: &FrequencyData, l: &L, m: &mut [f64], at: &mut [u64]) {
    tile_body::<true, L>(fd, l, m, at)
}

/// For each controller of the tile (at most `TILE`): min over the grid of
/// |1 + L|² and the index of the frequency where it is reached. Dispatches
/// at run time to AVX-512 or AVX2 builds of the loop (with FMA) when the CPU
/// has them.
pub fn grid_minimum<L: Controllers>(fd: &FrequencyData, l: &L, m: &mut [f64], at: &mut [u64]) {
    assert!(
        l.len() <= TILE,
        "grid_minimum takes at most TILE controllers"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("fma") {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the features the function was compiled for are present.
                return unsafe { tile_avx512(fd, l, m, at) };
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: as above.
                return unsafe { tile_avx2(fd, l, m, at) };
            }
        }
    }
    tile_body::<false, L>(fd, l, m, at)
}

/// G(jω) and dG/dω = j G'(s) at s = jω, with the exact delay.
fn plant_derivative(plant: &Plant, w: f64) -> (C, C) {
    let s = C::new(0.0, w);
    let (n, n1) = poly::eval_with_derivative(plant.num(), s);
    let (d, d1) = poly::eval_with_derivative(plant.den(), s);
    let e = (-plant.delay() * s).exp();
    let r = n / d;
    let g = r * e;
    let dg = ((n1 - r * d1) / d - r * plant.delay()) * e;
    (g, C::new(0.0, 1.0) * dg)
}

/// |1 + L(jω)|² and its ω-derivative at grid point k, from the stored G, G'.
fn grid_value_slope(fd: &FrequencyData, (kp, ki): (f64, f64), k: usize) -> (f64, f64) {
    let w = fd.w[k];
    let c = C::new(kp, -ki / w);
    let dc = C::new(0.0, ki / (w * w));
    let f = C::new(1.0, 0.0) + c * fd.g[k];
    let df = dc * fd.g[k] + c * fd.dg[k];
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
    let (n, n1, n2) = poly::eval_with_derivatives2(plant.num(), s);
    let (d, d1, d2) = poly::eval_with_derivatives2(plant.den(), s);
    let dinv = poly::recip(d);
    let r = n * dinv;
    let r1 = (n1 - r * d1) * dinv;
    let r2 = (n2 - r1 * d1 * 2.0 - r * d2) * dinv;
    let e = C::from_polar(1.0, -tau * w);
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
        if h.is_nan() || h <= 0.0 {
            return None;
        }
        let step = g / h;
        x -= step;
        if x.is_nan() || x <= a || x >= b {
            return None;
        }
        // The quadratic model's minimum f - g²/2h is off by O(step³): taken
        // once the correction itself is below 1e-10 of f (from the
        // parabola's vertex, often at the first evaluation), or the step
        // below rounding.
        let correction = 0.5 * g * step;
        if correction.abs() <= 1e-10 * f || step.abs() <= 1e-13 * x {
            return Some((x, (f - correction).max(0.0)));
        }
    }
    None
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
    // p'(t) = A t² + B t + C on t in [0, 1], with p' < 0 at 0 and > 0 at 1:
    // one root in between, taken by the stable form of the quadratic.
    let h = x1 - x0;
    let a = 6.0 * (f0 - f1) + 3.0 * h * (d0 + d1);
    let b = 6.0 * (f1 - f0) - h * (4.0 * d0 + 2.0 * d1);
    let c = h * d0;
    let disc = (b * b - 4.0 * a * c).max(0.0);
    let q = -0.5 * (b + disc.sqrt().copysign(b));
    let t = [q / a, c / q]
        .into_iter()
        .find(|t| (0.0..=1.0).contains(t))
        .unwrap_or(0.5);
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
        [(lo, f(lo)), (hi, f(hi))]
            .into_iter()
            .fold(inside, |best, c| if c.1 < best.1 { c } else { best })
    });
    if k == 0 || k + 1 == n {
        let edge = f(fd.w[k]);
        if edge < v {
            (w, v) = (fd.w[k], edge);
        }
    }
    if w1.is_infinite() {
        let at_infinity = limit_return_difference2(plant, kp);
        if at_infinity <= v {
            return (1.0 / at_infinity.sqrt(), f64::INFINITY);
        }
    }
    (1.0 / v.sqrt(), w)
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

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn skipped_blocks_change_nothing() {
        // The row kernel, which skips blocks by their bounds, against a scan
        // of every frequency with the same arithmetic: the same minimum, bit
        // for bit, at the same (first) index.
        let plants = [
            Plant::new(&[1.308], &[84.347, 19.756, 1.0], 4.896).unwrap(),
            Plant::new(&[4.0], &[1.0, 1.04, 4.04, 4.0], 0.0).unwrap(),
            Plant::new(&[1.0], &[1.0, -1.0], 0.3).unwrap(),
        ];
        let w: Vec<f64> = (0..777).map(|k| 1e-3 * 1.013f64.powi(k)).collect();
        for p in &plants {
            let fd = FrequencyData::new(p, &w);
            for (ki, span) in [(0.0, 3.0), (0.05, 0.3), (0.5, 10.0), (-0.2, 1.0)] {
                let kp: Vec<f64> = (0..TILE)
                    .map(|i| -0.5 * span + span * i as f64 / TILE as f64)
                    .collect();
                let row = RowCoeffs::new(&fd, ki);
                let l = Row {
                    kp: &kp,
                    coeffs: &row,
                };
                let (mut m, mut at) = (vec![0.0; TILE], vec![0u64; TILE]);
                grid_minimum(&fd, &l, &mut m, &mut at);
                let fma = cfg!(target_arch = "x86_64") && std::is_x86_feature_detected!("fma");
                for i in 0..TILE {
                    let value = |k: usize| {
                        if fma {
                            Row::value::<true>(l.at(&fd, k), kp[i])
                        } else {
                            Row::value::<false>(l.at(&fd, k), kp[i])
                        }
                    };
                    let (mut best, mut v) = (0, f64::INFINITY);
                    for k in 0..w.len() {
                        if value(k) < v {
                            (best, v) = (k, value(k));
                        }
                    }
                    assert_eq!(m[i].to_bits(), v.to_bits(), "{ki} {}", kp[i]);
                    assert_eq!(at[i] as usize, best, "{ki} {}", kp[i]);
                }
            }
        }
    }

    #[test]
    fn kernel_matches_direct_evaluation() {
        let p = Plant::new(&[1.308], &[84.347, 19.756, 1.0], 4.896).unwrap();
        let w: Vec<f64> = (1..=500).map(|k| 1e-3 * 1.015f64.powi(k)).collect();
        let fd = FrequencyData::new(&p, &w);
        let kp: Vec<f64> = (0..TILE).map(|i| 0.01 * i as f64).collect();
        let ki = vec![0.05; TILE];
        let (mut m, mut at) = (vec![0.0; TILE], vec![0u64; TILE]);
        let (mut m2, mut at2) = (vec![0.0; TILE], vec![0u64; TILE]);
        grid_minimum(&fd, &Pairs { kp: &kp, ki: &ki }, &mut m, &mut at);
        let row = RowCoeffs::new(&fd, 0.05);
        grid_minimum(
            &fd,
            &Row {
                kp: &kp,
                coeffs: &row,
            },
            &mut m2,
            &mut at2,
        );
        for i in 0..TILE {
            assert!((m[i] - m2[i]).abs() <= 1e-12 * m[i]);
        }
        for i in [0, 17, 150, TILE - 1] {
            let direct = w
                .iter()
                .map(|&w| return_difference2(&p, kp[i], ki[i], w))
                .fold(f64::INFINITY, f64::min);
            assert!((m[i] - direct).abs() <= 1e-12 * direct, "{i}");
            let at_min = return_difference2(&p, kp[i], ki[i], w[at[i] as usize]);
            assert!((at_min - direct).abs() <= 1e-12 * direct, "{i}");
        }
    }
}
