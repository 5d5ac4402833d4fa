//! The H∞ criterion J = sup_{0<ω≤ω1} |S(jω)| = 1 / min |1 + L(jω)|.
//!
//! For fixed ω, 1 + L = 1 + kp·G + ki·G/(jω) is affine in (kp, ki), with
//! G(jω) evaluated once per frequency. Along a row of a grid (ki fixed),
//! |1 + L|² = a·kp² + b·kp + c with a, b, c per frequency: each (controller,
//! frequency) pair then costs two fused multiply-adds and a min. Lists of
//! pairs use the affine form (four FMAs and a multiply). The grid minimum is
//! refined off the grid in `peak`.
use crate::plant::Plant;
use crate::poly;
use crate::screen::Screen;
use num_complex::Complex64 as C;

/// G(jω) once per frequency, as the coefficients of the affine map
/// Re(1+L) = 1 + kp·Re G + ki·re_i, Im(1+L) = kp·Im G + ki·im_i (G/(jω)
/// kept to spare the kernel a division); dG/dω, for the cubic Hermite
/// model of |1 + L|² between grid points; exp(-jτω), from which the
/// refinement reaches nearby frequencies without a sine or cosine; and
/// d²G/dω².
pub struct FrequencyData {
    pub w: Vec<f64>,
    pub(crate) g: Vec<C>,
    re_i: Vec<f64>,
    im_i: Vec<f64>,
    pub(crate) dg: Vec<C>,
    pub(crate) delay_term: Vec<C>,
    /// d²G/dω², for `peak::cover`'s bound between grid points.
    pub(crate) d2g: Vec<C>,
    /// Beside a delay, the bounds that find a map cell's rival dips.
    pub(crate) screen: Option<Screen>,
    /// A power of two near the largest |G| where that leaves 1e±100
    /// (else 1): the row form's |G|² is taken of G/scale, and its kp as
    /// kp·scale, so that it stays in doubles (at gains of 1e155 |G|²
    /// overflowed and J came out 1.07 for 56, hostile finding). Exact: the
    /// same bits wherever no scaling is needed.
    gain_scale: f64,
}

impl FrequencyData {
    pub fn new(plant: &Plant, w: &[f64]) -> Self {
        let (mut g, mut dg, mut d2g, mut delay_term) = (vec![], vec![], vec![], vec![]);
        for &w in w {
            let (gw, dgw, d2gw, e) = plant_derivatives(plant, w);
            g.push(gw);
            dg.push(dgw);
            d2g.push(d2gw);
            delay_term.push(e);
        }
        let most = g
            .iter()
            .map(|g| g.re.abs().max(g.im.abs()))
            .fold(0.0, f64::max);
        let scaled = most.is_finite() && most > 0.0 && !(1e-100..=1e100).contains(&most);
        let gain_scale = match poly::binade(most) {
            p if scaled && p > 0.0 => p,
            _ => 1.0,
        };
        FrequencyData {
            screen: Screen::new(plant.delay(), w, &g, &dg, &d2g),
            gain_scale,
            w: w.to_vec(),
            // G/(jω) = (Im G - j Re G)/ω
            re_i: g.iter().zip(w).map(|(g, w)| g.im / w).collect(),
            im_i: g.iter().zip(w).map(|(g, w)| -g.re / w).collect(),
            g,
            dg,
            delay_term,
            d2g,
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
pub(crate) const BLOCK: usize = 32;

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
    /// |kp| and |ki| of a controller.
    fn gains(&self, p: Self::Param) -> (f64, f64);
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
    fn gains(&self, (kp, ki): (f64, f64)) -> (f64, f64) {
        (kp.abs(), ki.abs())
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
    ki: f64,
    /// For G/scale and kp·scale (`FrequencyData::gain_scale`).
    scale: f64,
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
        let scale = fd.gain_scale;
        let abc: Vec<[f64; 3]> = (0..fd.len())
            .map(|k| {
                let (ur, ui) = (1.0 + ki * fd.re_i[k], ki * fd.im_i[k]);
                let g = fd.g[k] / scale;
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
        RowCoeffs {
            ki,
            scale,
            abc,
            blocks,
        }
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
        self.kp[i] * self.coeffs.scale
    }
    #[inline(always)]
    fn gains(&self, x: f64) -> (f64, f64) {
        (x.abs() / self.coeffs.scale, self.coeffs.ki.abs())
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
    mut rivals: Option<&mut Vec<(usize, usize)>>,
) {
    let n = l.len().min(m.len()).min(at.len()).min(TILE);
    let nf = fd.len();
    let mut bounds = vec![0.0; nf.div_ceil(BLOCK)];
    // Blocks in the order they are tried: (lower bound, first frequency).
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(bounds.len());
    let mut visited: Vec<(usize, [f64; GROUP])> = Vec::new();
    for g in (0..n).step_by(GROUP) {
        let size = GROUP.min(n - g);
        // A short group repeats its last controller (and drops the copies).
        let p: [L::Param; GROUP] = std::array::from_fn(|i| l.param(g + i.min(size - 1)));
        order.clear();
        let bounded = l.block_bounds(&p[..size], &mut bounds);
        if bounded {
            order.extend(bounds.iter().enumerate().map(|(b, &v)| (v, b * BLOCK)));
        } else {
            order.extend((0..bounds.len()).map(|b| (f64::NEG_INFINITY, b * BLOCK)));
        }
        let (mut gm, mut gat) = ([f64::INFINITY; GROUP], [0usize; GROUP]);
        let mut worst = f64::INFINITY;
        let screen = fd.screen.as_ref().filter(|_| rivals.is_some());
        // The block minima of the blocks visited (for the screen).
        visited.clear();
        for next in 0..order.len() {
            if bounded {
                // Lowest bound first (selected as needed: the block holding
                // the minimum usually comes first, and most others are then
                // skipped, so that sorting them all cost more).
                let first =
                    |x: &(f64, usize), y: &(f64, usize)| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1));
                let low = order[next..]
                    .iter()
                    .enumerate()
                    .min_by(|x, y| first(x.1, y.1))
                    .map_or(0, |(low, _)| low);
                order.swap(next, next + low);
            }
            let (bound, start) = order[next];
            if bound > worst {
                // No controller of the group can go lower here, or later.
                break;
            }
            let bm = block_minima::<FMA, L>(fd, l, &p, start..(start + BLOCK).min(nf));
            for i in 0..GROUP {
                // Ties go to the earlier block, as in a scan in order.
                if bm[i] < gm[i] || (bm[i] == gm[i] && start < gat[i]) {
                    (gm[i], gat[i]) = (bm[i], start);
                }
            }
            worst = gm[..size].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if screen.is_some() {
                visited.push((start, bm));
            }
        }
        let gains: [(f64, f64); GROUP] = std::array::from_fn(|i| l.gains(p[i]));
        let threshold = |b: usize, i: usize| match screen {
            Some(s) => s.blocks[b].threshold(gm[i], gains[i].0, gains[i].1),
            None => f64::NEG_INFINITY,
        };
        let lanes = |keep: &dyn Fn(usize) -> bool| {
            (0..size).fold(0u32, |m, i| m | (u32::from(keep(i)) << i))
        };
        let group = Group {
            fd,
            l,
            p: &p,
            place: (g, size),
            screen,
        };
        let t = |start: usize| std::array::from_fn(|i| threshold(start / BLOCK, i));
        // Each winning block once, for all of its winners.
        let (mut done, mut won) = (0u32, [usize::MAX; GROUP]);
        while done != lanes(&|_| true) {
            let first = (!done).trailing_zeros() as usize;
            let (start, winners) = (gat[first], lanes(&|i| gat[i] == gat[first]));
            done |= winners;
            won[first] = start;
            group.scan::<FMA>((start, winners), &t(start), rivals.as_deref_mut(), at);
        }
        m[g..g + size].copy_from_slice(&gm[..size]);
        let (Some(out), Some(screen)) = (rivals.as_deref_mut(), screen) else {
            continue;
        };
        // The other blocks that may hold rivals: by their block minima where
        // they were visited, else by their bounds.
        let most = |f: fn(&(f64, f64)) -> f64| gains.iter().map(f).fold(0.0, f64::max);
        let (kp_most, ki_most) = (most(|g| g.0), most(|g| g.1));
        let least_most = gm[..size].iter().copied().fold(0.0, f64::max);
        visited.sort_unstable_by_key(|v| v.0);
        let mut seen = visited.iter().peekable();
        for (b, reach) in screen.blocks.iter().enumerate() {
            let start = b * BLOCK;
            let others = match seen.next_if(|v| v.0 == start) {
                // Scanned above for every controller.
                Some(_) if won.contains(&start) => 0,
                Some((_, bm)) => lanes(&|i| bm[i] < threshold(b, i)),
                None if bounded && bounds[b] >= reach.threshold(least_most, kp_most, ki_most) => 0,
                None => lanes(&|_| true),
            };
            if others != 0 {
                group.scan::<FMA>((start, 0), &t(start), Some(&mut *out), at);
            }
        }
    }
}

/// Sets of minima that `block_minima` interleaves.
const SETS: usize = 2;

/// Each controller's least value over the frequencies `ks`. The compiler
/// keeps the minima in memory (a store and a reload per frequency), so the
/// frequencies go by turns into SETS sets, each with SETS steps to settle;
/// the least of all is the same in any order.
#[inline(always)]
fn block_minima<const FMA: bool, L: Controllers>(
    fd: &FrequencyData,
    l: &L,
    p: &[L::Param; GROUP],
    ks: std::ops::Range<usize>,
) -> [f64; GROUP] {
    #[inline(always)]
    fn lower<const FMA: bool, L: Controllers>(
        a: &mut [f64; GROUP],
        f: L::Frequency,
        p: &[L::Param; GROUP],
    ) {
        for i in 0..GROUP {
            let v = L::value::<FMA>(f, p[i]);
            a[i] = if v < a[i] { v } else { a[i] };
        }
    }
    let mut acc = [[f64::INFINITY; GROUP]; SETS];
    let mut k = ks.start;
    while k + SETS <= ks.end {
        for (s, a) in acc.iter_mut().enumerate() {
            lower::<FMA, L>(a, l.at(fd, k + s), p);
        }
        k += SETS;
    }
    for (k, a) in (k..ks.end).zip(&mut acc) {
        lower::<FMA, L>(a, l.at(fd, k), p);
    }
    let (first, rest) = acc.split_first_mut().expect("SETS > 0");
    for b in rest {
        for i in 0..GROUP {
            first[i] = if b[i] < first[i] { b[i] } else { first[i] };
        }
    }
    *first
}

/// A group of controllers, as `tile_body` scans it: its parameters, and
/// where its first controller lies in the tile, with its size.
struct Group<'a, L: Controllers> {
    fd: &'a FrequencyData,
    l: &'a L,
    p: &'a [L::Param; GROUP],
    place: (usize, usize),
    screen: Option<&'a Screen>,
}

impl<L: Controllers> Group<'_, L> {
    /// The group's samples at frequency k.
    #[inline(always)]
    fn samples<const FMA: bool>(&self, k: usize) -> [f64; GROUP] {
        let f = self.l.at(self.fd, k);
        let mut v = [0.0; GROUP];
        for (v, &p) in v.iter_mut().zip(self.p) {
            *v = L::value::<FMA>(f, p);
        }
        v
    }

    /// Scans the block at `start`: the frequency of the least sample of each
    /// of its `winners` (the first, as in a scan in order), into `at`; beside
    /// a delay, the rivals there, the local minima of the samples below `t`
    /// (a neighbour across a long interval does not count), into `rivals`.
    #[inline(always)]
    fn scan<const FMA: bool>(
        &self,
        (start, winners): (usize, u32),
        t: &[f64; GROUP],
        rivals: Option<&mut Vec<(usize, usize)>>,
        at: &mut [u64],
    ) {
        let (fd, screen, (g, size)) = (self.fd, self.screen, self.place);
        let nf = fd.len();
        let none = [f64::INFINITY; GROUP];
        let (mut least, mut best) = (none, [start; GROUP]);
        let mut left = if start > 0 {
            self.samples::<FMA>(start - 1)
        } else {
            none
        };
        let mut here = self.samples::<FMA>(start);
        let mut rivals = rivals.filter(|_| screen.is_some());
        let mark = rivals.as_ref().map_or(0, |r| r.len());
        for k in start..(start + BLOCK).min(nf) {
            let right = if k + 1 < nf {
                self.samples::<FMA>(k + 1)
            } else {
                none
            };
            for i in 0..GROUP {
                (least[i], best[i]) = if here[i] < least[i] {
                    (here[i], k)
                } else {
                    (least[i], best[i])
                };
            }
            if let Some(out) = rivals.as_deref_mut() {
                let long = |j: usize| screen.is_some_and(|s| s.long[j]);
                let after_left = k > 0 && !long(k - 1);
                let before_right = k + 1 < nf && !long(k);
                // Branch-free across the lanes; mostly none.
                let mut hit = [false; GROUP];
                let mut any = false;
                for i in 0..GROUP {
                    hit[i] = (here[i] < t[i])
                        & !(after_left & (left[i] < here[i]))
                        & !(before_right & (right[i] < here[i]));
                    any |= hit[i];
                }
                if any {
                    out.extend((0..size).filter(|&i| hit[i]).map(|i| (g + i, k)));
                }
            }
            (left, here) = (here, right);
        }
        let winner = |i: usize| winners & (1 << i) != 0;
        for i in (0..size).filter(|&i| winner(i)) {
            at[g + i] = best[i] as u64;
        }
        // A winner's own minimum is no rival (refine_peak searches beside it).
        if let Some(out) = rivals {
            let mut kept = mark;
            for r in mark..out.len() {
                let (i, k) = (out[r].0 - g, out[r].1);
                if !(winner(i) && k.abs_diff(best[i]) <= 1) {
                    out[kept] = out[r];
                    kept += 1;
                }
            }
            out.truncate(kept);
        }
    }
}

/// For each controller of the tile (at most `TILE`): min over the grid of
/// |1 + L|² and the index of the frequency where it is reached. With
/// `rivals`, and beside a delay, also the (controller, frequency) samples
/// that lie below their block's `screen::Reach::threshold` from the
/// controller's minimum: the grid minima among them may hold a deeper dip.
/// Dispatches at run time to AVX-512 or AVX2 builds of the loop (with FMA)
/// when the CPU has them (`simd::widest_fma`).
pub fn grid_minimum<L: Controllers>(
    fd: &FrequencyData,
    l: &L,
    m: &mut [f64],
    at: &mut [u64],
    rivals: Option<&mut Vec<(usize, usize)>>,
) {
    assert!(
        l.len() <= TILE,
        "grid_minimum takes at most TILE controllers"
    );
    crate::simd::widest_fma(
        #[inline(always)]
        |fma| {
            if fma {
                tile_body::<true, L>(fd, l, m, at, rivals)
            } else {
                tile_body::<false, L>(fd, l, m, at, rivals)
            }
        },
    )
}

/// G(jω), dG/dω and d²G/dω² (d/dω = j d/ds), with the exact delay, and
/// exp(-jτω).
pub(crate) fn plant_derivatives(plant: &Plant, w: f64) -> (C, C, C, C) {
    let s = C::new(0.0, w);
    let tau = plant.delay();
    let (n, n1, n2) = poly::eval_with_derivatives2(plant.num(), s);
    let (d, d1, d2) = poly::eval_with_derivatives2(plant.den(), s);
    let e = (-tau * s).exp();
    // (Quotients that stay in doubles at gains of 1e300 and frequencies of
    // 1e9: `poly::ratio`; J was 1.22 for 1.56 there, hostile finding.)
    let r = poly::ratio(n, d);
    let r1 = poly::ratio(n1 - r * d1, d);
    let r2 = poly::ratio(n2 - r1 * d1 * 2.0 - r * d2, d);
    let g1 = (r1 - r * tau) * e;
    let g2 = (r2 - r1 * (2.0 * tau) + r * (tau * tau)) * e;
    (r * e, C::new(0.0, 1.0) * g1, -g2, e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::peak::return_difference2;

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
                grid_minimum(&fd, &l, &mut m, &mut at, None);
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
        grid_minimum(&fd, &Pairs { kp: &kp, ki: &ki }, &mut m, &mut at, None);
        let row = RowCoeffs::new(&fd, 0.05);
        grid_minimum(
            &fd,
            &Row {
                kp: &kp,
                coeffs: &row,
            },
            &mut m2,
            &mut at2,
            None,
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
