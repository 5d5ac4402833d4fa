//! D-decomposition of the (kp, ki) plane: the D-region in the s-plane,
//! membership of a controller, and the boundary curves.
use crate::charpoly::CharPoly;
use crate::error::{Error, Result};
use crate::plant::Plant;
use crate::poly;
use crate::prepared::Prepared;
use crate::roots::{RootFinder, Workspace};
use num_complex::Complex64 as C;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Where an edge's t = 0 end is taken, per unit of the plant's slowest
/// scale: the complex-root boundary only approaches t = 0. Per unit of its
/// fastest, a lag of 1e-5 s beside a 1 s delay and a 3 s lag started the
/// boundary at t = 1e-2, its end short of the real-root line, and the
/// stability region came out empty (hostile finding).
const EDGE_START: f64 = 1e-7;

/// The t of an edge's t = 0 end for `plant` (the cells and the region's
/// curves take the same).
pub fn edge_start(plant: &Plant) -> f64 {
    EDGE_START * plant.slowest_scale()
}

/// The D-region: Re s < -sigma, and inside the damping sector
/// -Re s > zeta·|s| when `zeta` is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DRegion {
    pub sigma: f64,
    pub zeta: Option<f64>,
}

impl DRegion {
    pub fn new(sigma: f64, zeta: Option<f64>) -> Result<Self> {
        if !sigma.is_finite() || sigma < 0.0 {
            return Err(Error::argument(
                "sigma",
                format!("must be finite and >= 0, got {sigma}"),
            ));
        }
        if let Some(z) = zeta {
            if !(z > 0.0 && z < 1.0) {
                return Err(Error::argument(
                    "zeta",
                    format!("must lie in (0, 1), got {z}"),
                ));
            }
        }
        Ok(DRegion { sigma, zeta })
    }

    /// The region's edges in order, each with its span of t: (edge, from,
    /// to; None: unbounded). `start` stands for the t = 0 end, which a
    /// complex-root boundary only approaches (`edge_start`).
    pub fn edges(&self, start: f64) -> Vec<(Edge, f64, Option<f64>)> {
        let line = Edge::Line { sigma: self.sigma };
        match self.zeta {
            None => vec![(line, start, None)],
            Some(z) if self.sigma > 0.0 => {
                let corner = self.sigma * (1.0 - z * z).sqrt() / z;
                vec![
                    (line, start, Some(corner)),
                    (Edge::Ray { zeta: z }, self.sigma / z, None),
                ]
            }
            Some(z) => vec![(Edge::Ray { zeta: z }, start, None)],
        }
    }

    #[inline]
    pub fn holds(&self, r: C) -> bool {
        r.re < -self.sigma && self.zeta.is_none_or(|z| -r.re > z * r.norm())
    }
}

/// Decides membership of many controllers for one plant and D-region: the
/// same certified verdict for every caller, false when a root lies on the
/// edge or cannot be excluded from the region.
pub struct Membership<'a> {
    region: DRegion,
    finder: &'a RootFinder,
    /// The loop seen from z = s + sigma, for the Routh test.
    shifted: CharPoly,
    /// Counts that could not be certified (each a verdict of "outside").
    uncertified: AtomicUsize,
}

impl<'a> Membership<'a> {
    pub fn new(plant: &'a Prepared, region: DRegion) -> Result<Self> {
        if plant.plant().has_delay() && region.zeta.is_some() {
            return Err(Error::argument(
                "zeta",
                "a damping sector cannot hold with an exact delay: the loop has infinitely \
                 many roots whose |Im s|/|Re s| grows without bound; approximate the delay \
                 (Plant.approximate) or leave zeta unset",
            ));
        }
        Ok(Membership {
            region,
            shifted: plant.finder().charpoly().shifted(region.sigma),
            finder: plant.finder(),
            uncertified: AtomicUsize::new(0),
        })
    }

    pub fn region(&self) -> DRegion {
        self.region
    }

    /// How many counts so far could not be certified in double precision
    /// (a root within rounding of the edge): each was taken as "outside".
    pub fn uncertified(&self) -> usize {
        self.uncertified.load(Ordering::Relaxed)
    }

    pub fn finder(&self) -> &'a RootFinder {
        self.finder
    }

    /// A verdict costs a root count (a delay) or the roots (a sector),
    /// rather than a Routh test.
    pub fn costly(&self) -> bool {
        self.finder.charpoly().delay > 0.0 || self.region.zeta.is_some()
    }

    /// True when every closed-loop root lies in the D-region.
    pub fn contains(&self, kp: f64, ki: f64, ws: &mut Workspace) -> bool {
        if self.finder.charpoly().delay > 0.0 {
            let verdict = self
                .finder
                .left_of_certified(kp, ki, -self.region.sigma, ws);
            if verdict.is_none() {
                self.uncertified.fetch_add(1, Ordering::Relaxed);
            }
            return verdict.unwrap_or(false);
        }
        if self.region.zeta.is_none() {
            self.shifted.coeffs_into(kp, ki, &mut ws.coeffs);
            return poly::is_hurwitz(&ws.coeffs, &mut ws.buf);
        }
        self.finder.rational_roots(kp, ki, ws, true);
        ws.roots.iter().all(|&r| self.region.holds(r))
    }

    /// `contains` given the certified abscissa at the point (NaN: unknown),
    /// which settles most points without another count.
    pub fn contains_given(&self, kp: f64, ki: f64, abscissa: f64, ws: &mut Workspace) -> bool {
        if self.region.zeta.is_none() && abscissa.is_finite() {
            let x = -self.region.sigma;
            // Clear of the edge the abscissa decides; near it, count. The
            // abscissa certifies "no root right of it" only to its widest
            // tolerance, 1e6 REL_TOL of the roots' and the plant's scale
            // where roots cluster.
            let margin = 1e-4 * (x.abs() + abscissa.abs() + self.finder.scale());
            if abscissa > x + margin {
                return false;
            }
            if abscissa < x - margin {
                return true;
            }
        }
        self.contains(kp, ki, ws)
    }
}

/// An edge of the D-region, parametrised by t > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Edge {
    /// s = -sigma + j t
    Line { sigma: f64 },
    /// s = t (-zeta + j sqrt(1 - zeta²))
    Ray { zeta: f64 },
}

impl Edge {
    #[inline]
    pub fn point(&self, t: f64) -> C {
        match *self {
            Edge::Line { sigma } => C::new(-sigma, t),
            Edge::Ray { zeta } => C::new(-zeta, (1.0 - zeta * zeta).sqrt()) * t,
        }
    }
}

/// The controller that puts a closed-loop root at the complex point s:
/// kp s + ki = -s/G(s), solved as a real 2×2 system.
#[inline]
pub fn crb_point(plant: &Plant, s: C) -> (f64, f64) {
    // (A quotient that stays in doubles at gains of 1e±200: hostile finding.)
    let x = poly::ratio(
        -s * poly::eval(plant.den(), s) * (plant.delay() * s).exp(),
        poly::eval(plant.num(), s),
    );
    let kp = x.im / s.im;
    (kp, x.re - kp * s.re)
}

/// The real-root boundary for a root at s = -sigma as (a, b, c) with
/// a·kp + b·ki + c = 0 (all zero when no controller moves that root).
pub fn rrb_line(plant: &Plant, sigma: f64) -> (f64, f64, f64) {
    let n = poly::eval_real(plant.num(), -sigma) * (plant.delay() * sigma).exp();
    let d = poly::eval_real(plant.den(), -sigma);
    (-sigma * n, n, -sigma * d)
}

/// The window of the (kp, ki) plane in which curves are wanted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub kp: (f64, f64),
    pub ki: (f64, f64),
}

impl Window {
    fn spans(&self) -> (f64, f64) {
        (self.kp.1 - self.kp.0, self.ki.1 - self.ki.0)
    }
    /// Inside the window grown by `margin` spans on every side.
    fn near(&self, p: (f64, f64), margin: f64) -> bool {
        self.meets(p, p, margin)
    }
    /// The bounding box of p and q meets the window grown by `margin` spans.
    fn meets(&self, p: (f64, f64), q: (f64, f64), margin: f64) -> bool {
        let (w, h) = self.spans();
        p.0.max(q.0) >= self.kp.0 - margin * w
            && p.0.min(q.0) <= self.kp.1 + margin * w
            && p.1.max(q.1) >= self.ki.0 - margin * h
            && p.1.min(q.1) <= self.ki.1 + margin * h
    }
}

/// The parameter beyond which the complex-root boundary on `edge` never
/// re-enters the window: there |X(s)| > |kp|max·|s| + |ki|max with
/// X = -s/G(s). Lower bounds on |s·den| and upper bounds on |num| for
/// |s| >= t make the test valid for every larger t. None for r = 0 (the
/// curve then tends to the infinite-root boundary, and never leaves).
pub fn crb_extent(plant: &Plant, edge: Edge, window: &Window) -> Option<f64> {
    if plant.relative_degree() == 0 {
        return None;
    }
    let kmax = window.kp.0.abs().max(window.kp.1.abs()) * 3.0;
    let imax = window.ki.0.abs().max(window.ki.1.abs()) * 3.0;
    let cp = CharPoly::new(plant);
    // On the line |exp(delay s)| = exp(-delay sigma); on the ray it decays,
    // but a sector is refused with a delay, so there delay = 0.
    let damping = match edge {
        Edge::Line { sigma } => (-plant.delay() * sigma).exp(),
        Edge::Ray { .. } => 1.0,
    };
    let mut t = plant.frequency_scale();
    for _ in 0..200 {
        let lower = poly::modulus_bounds(&cp.a, t).0;
        let num = poly::modulus_bounds(plant.num(), t).1;
        if lower > 0.0 && damping * lower > (kmax * t + imax) * num {
            return Some(t);
        }
        t *= 1.5;
    }
    Some(t)
}

/// Parameters on `edge` around each pole and zero of the plant: X = -s/G
/// swings through 0 or infinity within a distance δ of t where a pole or
/// zero lies δ off the edge, a swing that samples further apart would step
/// over (their chord can be short). Geometric in δ: δ/4, δ/2, …, up to the
/// root's own t.
fn near_roots(plant: &Plant, edge: Edge) -> impl Iterator<Item = f64> {
    let mut roots = Vec::new();
    let mut r = Vec::new();
    for p in [plant.num(), plant.den()] {
        poly::roots(p, &mut r, false);
        roots.extend(r.iter().copied());
    }
    // (t along the edge, distance off it) of each root.
    let along = move |z: C| match edge {
        Edge::Line { sigma } => (z.im.abs(), (z.re + sigma).abs()),
        Edge::Ray { zeta } => {
            let d = C::new(-zeta, (1.0 - zeta * zeta).sqrt());
            let w = C::new(z.re, z.im.abs()) * d.conj();
            (w.re, w.im.abs())
        }
    };
    roots.into_iter().flat_map(move |z| {
        let (t, off) = along(z);
        let off = off.max(1e-15 * t);
        let steps = (0..)
            .map(move |k| 0.25 * off * 2f64.powi(k))
            .take_while(move |&d| d < t);
        let seeds: Vec<f64> = if t > 0.0 && t.is_finite() {
            std::iter::once(t)
                .chain(steps.flat_map(move |d| [t - d, t + d]))
                .collect()
        } else {
            Vec::new()
        };
        seeds
    })
}

/// Intervals of the starting grid per task of `sample_crb`.
const SAMPLE_RUN: usize = 2;

/// Samples the complex-root boundary on `edge` for t in [t0, t1], refining
/// until consecutive points near the window are closer than `tol` (as a
/// fraction of the window's spans). Returns (t, kp, ki) in order of t.
pub fn sample_crb(
    plant: &Plant,
    edge: Edge,
    (t0, t1): (f64, f64),
    window: &Window,
    tol: f64,
    max_points: usize,
) -> Result<Vec<[f64; 3]>> {
    if !(t0 > 0.0 && t1 > t0 && t1.is_finite()) {
        return Err(Error::argument(
            "omega",
            format!("need 0 < start < stop, got ({t0}, {t1})"),
        ));
    }
    if tol.is_nan() || tol <= 0.0 {
        return Err(Error::argument("tol", format!("must be > 0, got {tol}")));
    }
    let (w, h) = window.spans();
    if !(w > 0.0 && h > 0.0 && w.is_finite() && h.is_finite()) {
        return Err(Error::argument(
            "window",
            "needs kp and ki ranges with lo < hi",
        ));
    }
    let at = |t: f64| {
        let (kp, ki) = crb_point(plant, edge.point(t));
        [t, kp, ki]
    };
    // Log-spaced from t0, plus a linear grid that resolves the delay's
    // rotation exp(-j delay t): both keep early refinement shallow.
    let mut ts: Vec<f64> = (0..=400)
        .map(|k| t0 * (t1 / t0).powf(k as f64 / 400.0))
        .collect();
    if plant.has_delay() {
        let n = ((t1 - t0) * plant.delay() / (std::f64::consts::PI / 16.0)).ceil() as usize;
        ts.extend((1..n.min(200_000)).map(|k| t0 + (t1 - t0) * k as f64 / n as f64));
    }
    ts.extend(near_roots(plant, edge).filter(|&t| t > t0 && t < t1));
    ts.sort_by(f64::total_cmp);
    ts.dedup();
    let far = |p: &[f64; 3], q: &[f64; 3]| {
        // A chord between two far points may still cross the window.
        let near = window.near((p[1], p[2]), 2.0)
            || window.near((q[1], q[2]), 2.0)
            || window.meets((p[1], p[2]), (q[1], q[2]), 2.0);
        let d = ((p[1] - q[1]) / w).hypot((p[2] - q[2]) / h);
        near && (d > tol || d.is_nan())
    };
    // The intervals of the starting grid are refined independently: in
    // parallel, a few to a task. The result is the serial refinement's
    // whenever that never meets `max_points` (it holds no more points than
    // the parallel one), which otherwise runs instead.
    let refine = |ends: &[[f64; 3]], base: usize, bail: bool| {
        let (mut out, mut stack, mut prev) = (Vec::new(), Vec::new(), ends[0]);
        for &end in &ends[1..] {
            stack.push((end, 0u32));
            while let Some((next, depth)) = stack.pop() {
                if depth < 40 && far(&prev, &next) {
                    if base + out.len() + stack.len() < max_points {
                        let mid = at(0.5 * (prev[0] + next[0]));
                        stack.push((next, depth + 1));
                        stack.push((mid, depth + 1));
                        continue;
                    }
                    if bail {
                        return None;
                    }
                }
                out.push(next);
                prev = next;
            }
        }
        Some(out)
    };
    let (points, parts) = crate::parallel(ts.len() * 16, |min_len| {
        let points: Vec<[f64; 3]> = ts
            .par_iter()
            .with_min_len(min_len)
            .map(|&t| at(t))
            .collect();
        // Points made by the tasks done so far: bounds the memory of a
        // refinement that meets max_points.
        let made = AtomicUsize::new(1);
        let parts: Option<Vec<Vec<[f64; 3]>>> = (0..points.len() - 1)
            .into_par_iter()
            .step_by(SAMPLE_RUN)
            .with_min_len(min_len)
            .map(|k| {
                let ends = &points[k..(k + SAMPLE_RUN + 1).min(points.len())];
                let part = refine(ends, made.load(Ordering::Relaxed), true)?;
                made.fetch_add(part.len(), Ordering::Relaxed);
                Some(part)
            })
            .collect();
        (points, parts)
    });
    let total = parts
        .as_ref()
        .map(|p| 1 + p.iter().map(Vec::len).sum::<usize>());
    let out = match parts {
        Some(parts) if total.is_some_and(|t| t < max_points) => {
            let mut out = Vec::with_capacity(total.unwrap_or(1));
            out.push(points[0]);
            parts.into_iter().for_each(|p| out.extend(p));
            out
        }
        _ => {
            let mut out = vec![points[0]];
            out.extend(refine(&points, 1, false).unwrap_or_default());
            out
        }
    };
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crb_points_put_a_root_on_the_edge() {
        let p = Plant::new(&[1.308], &[84.347, 19.756, 1.0], 4.896).unwrap();
        let cp = CharPoly::new(&p);
        let edge = Edge::Line { sigma: 0.05 };
        for t in [0.01, 0.1, 0.3, 1.0] {
            let s = edge.point(t);
            let (kp, ki) = crb_point(&p, s);
            let (v, _) = cp.eval_with_derivative(s, kp, ki);
            assert!(v.norm() < 1e-10 * (1.0 + kp.abs() + ki.abs()), "{t}: {v}");
        }
    }

    #[test]
    fn routh_membership_agrees_with_roots() {
        let p = Plant::new(&[1.0, -0.5], &[1.0, 2.0, 3.0, 1.0], 0.0).unwrap();
        let region = DRegion::new(0.1, None).unwrap();
        let p = Prepared::new(p);
        let m = Membership::new(&p, region).unwrap();
        let f = p.finder();
        let mut ws = Workspace::default();
        for i in 0..40 {
            for j in 0..40 {
                let (kp, ki) = (-2.0 + 0.1 * i as f64, -0.5 + 0.05 * j as f64);
                let a = f.abscissa(kp, ki, &mut ws, false);
                if (a + 0.1).abs() > 1e-6 {
                    assert_eq!(m.contains(kp, ki, &mut ws), a < -0.1, "({kp}, {ki})");
                }
            }
        }
    }

    #[test]
    fn parallel_sampling_is_the_serial_one() {
        // The refinement runs interval by interval in parallel; where the
        // point budget binds, the serial one runs: both ways a curve in
        // order, and the same points whenever the budget does not bind.
        let p = Plant::new(&[1.308], &[84.347, 19.756, 1.0], 4.896).unwrap();
        let win = Window {
            kp: (-0.16, 2.01),
            ki: (0.002, 0.097),
        };
        let edge = Edge::Line { sigma: 0.03 };
        let (t0, t1) = (1e-3, crb_extent(&p, edge, &win).unwrap());
        let all = sample_crb(&p, edge, (t0, t1), &win, 2.5e-4, 1_000_000).unwrap();
        assert!(all.len() > 5000, "{}", all.len());
        // Just enough for the parallel pass, then the serial one with a
        // budget that the points it makes never meet.
        for budget in [all.len() + 1, all.len()] {
            let same = sample_crb(&p, edge, (t0, t1), &win, 2.5e-4, budget).unwrap();
            assert_eq!(all, same);
        }
        let cut = sample_crb(&p, edge, (t0, t1), &win, 2.5e-4, 2000).unwrap();
        assert!(cut.len() < all.len() && cut.len() <= 2000 + 1000);
        assert!(cut.windows(2).all(|q| q[0][0] < q[1][0]));
        assert_eq!((cut[0], cut[cut.len() - 1]), (all[0], all[all.len() - 1]));
        // Every point is one the unbounded refinement has too.
        let ts: std::collections::HashSet<u64> = all.iter().map(|q| q[0].to_bits()).collect();
        assert!(cut.iter().all(|q| ts.contains(&q[0].to_bits())));
    }

    #[test]
    fn sampling_is_dense_in_the_window() {
        let p = Plant::new(&[1.0], &[10.0, 1.0], 2.0).unwrap();
        let win = Window {
            kp: (-1.0, 10.0),
            ki: (0.0, 2.0),
        };
        let edge = Edge::Line { sigma: 0.0 };
        let t1 = crb_extent(&p, edge, &win).unwrap();
        let pts = sample_crb(&p, edge, (1e-4, t1), &win, 1e-3, 100_000).unwrap();
        for q in pts.windows(2) {
            if win.near((q[0][1], q[0][2]), 0.0) && win.near((q[1][1], q[1][2]), 0.0) {
                let d = ((q[0][1] - q[1][1]) / 11.0).hypot((q[0][2] - q[1][2]) / 2.0);
                assert!(d <= 1e-3);
            }
        }
    }
}
