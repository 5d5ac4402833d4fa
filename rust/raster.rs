//! Membership of many controllers from the cells of the D-decomposition.
//!
//! The number of closed-loop roots outside the D-region changes only where
//! a root crosses the region's edge, that is on a boundary curve of the
//! decomposition. Along a row of equal ki the verdict is therefore constant
//! between the places where a boundary may cross the row: one certified
//! count settles a run of points, and only points within reach of a
//! crossing are counted one by one. Both ends of every run are counted, a
//! check that a curve the sampling missed would fail (the run is then
//! counted point by point).
use crate::error::Result;
use crate::prepared::Prepared;
use crate::region::{crb_extent, crb_point, rrb_line, sample_crb, DRegion, Membership, Window};
use crate::roots::Workspace;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Sampling of the complex-root boundary, as a fraction of the window's
/// spans; a piece of the curve is trusted to stay within its own length
/// (and at least the tolerance) of its chord. The tolerance follows the
/// grid, a quarter of its step within these bounds: a crossing costs about
/// 3·tol·n counts on a row of n points, and sampling costs 1/tol (serial).
const TOL: (f64, f64) = (2.5e-4, 1e-3);
const MAX_POINTS: usize = 400_000;

/// Where the boundary curves of one D-region may cross the rows of a window.
pub struct Boundaries {
    /// (kp_lo, kp_hi, ki_lo, ki_hi) around each sampled piece of the
    /// complex-root boundary, grown by how far the curve may stray from it.
    boxes: Vec<[f64; 4]>,
    /// Straight boundaries a·kp + b·ki + c = 0 (real-root).
    lines: Vec<(f64, f64, f64)>,
    window: Window,
    tol: f64,
}

/// A kp interval of a row in which a boundary may cross it.
pub type Interval = (f64, f64);

impl Boundaries {
    /// The boundaries of `region` near `window`; None when the curves cannot
    /// be bounded there (a biproper loop, whose complex-root boundary never
    /// leaves; a curve through infinity beside the window), so that every
    /// point must be counted.
    ///
    /// A piece of curve between samples is taken to stay within its own
    /// length of its chord; pieces near the window are split to the
    /// tolerance for rows of about `n` points (`TOL`).
    pub fn new(
        plant: &Prepared,
        region: DRegion,
        window: Window,
        n: usize,
    ) -> Result<Option<Self>> {
        let tol = (0.25 / n.max(1) as f64).clamp(TOL.0, TOL.1);
        let p = plant.plant();
        if p.relative_degree() == 0 {
            return Ok(None);
        }
        let edges = region.edges(crate::region::edge_start(p));
        let mut boxes = Vec::new();
        for (edge, t0, t1) in edges {
            let Some(t1) = t1.or_else(|| crb_extent(p, edge, &window)) else {
                return Ok(None);
            };
            if t1 <= t0 {
                continue;
            }
            let pts = sample_crb(p, edge, (t0, t1), &window, tol, MAX_POINTS)?;
            let at = |t: f64| {
                let (kp, ki) = crb_point(p, edge.point(t));
                [t, kp, ki]
            };
            // Pieces are split until each is short or its box, grown by
            // its length, stays off the window: in parallel, as the splits
            // of one piece do not depend on another's.
            let splits = AtomicUsize::new(0);
            let split = |mut out: Vec<[f64; 4]>, q: &[[f64; 3]]| {
                let mut stack = vec![(q[0], q[1], 0u32)];
                while let Some((a, b, depth)) = stack.pop() {
                    match piece_box(&window, a, b, tol) {
                        Piece::Off => {}
                        Piece::Box(bx) => out.push(bx),
                        Piece::Long
                            if depth < 60
                                && splits.fetch_add(1, Ordering::Relaxed) < MAX_POINTS =>
                        {
                            let mid = at(0.5 * (a[0] + b[0]));
                            stack.push((mid, b, depth + 1));
                            stack.push((a, mid, depth + 1));
                        }
                        Piece::Long => return None,
                    }
                }
                Some(out)
            };
            // (In order: a reduction joins neighbouring runs.)
            let found = crate::parallel(pts.len(), |min_len| {
                pts.par_windows(2)
                    .with_min_len(min_len)
                    .try_fold(Vec::new, split)
                    .try_reduce(Vec::new, |mut a, b| {
                        a.extend(b);
                        Some(a)
                    })
            });
            let Some(found) = found else {
                return Ok(None);
            };
            boxes.extend(found);
        }
        let (a, b, c) = rrb_line(p, region.sigma);
        let lines = if a == 0.0 && b == 0.0 {
            Vec::new()
        } else {
            vec![(a, b, c)]
        };
        Ok(Some(Boundaries {
            boxes,
            lines,
            window,
            tol,
        }))
    }

    /// For each of the rows `ki` (sorted ascending): the sorted, merged kp
    /// intervals in which a boundary may cross it, or None when one may
    /// cross anywhere (it runs along the row).
    pub fn rows(&self, ki: &[f64]) -> Vec<Option<Vec<Interval>>> {
        let (w, h) = (
            self.window.kp.1 - self.window.kp.0,
            self.window.ki.1 - self.window.ki.0,
        );
        let mut rows: Vec<Option<Vec<Interval>>> = vec![Some(Vec::new()); ki.len()];
        for b in &self.boxes {
            let lo = ki.partition_point(|&y| y < b[2]);
            let hi = ki.partition_point(|&y| y <= b[3]);
            for row in rows[lo..hi].iter_mut().flatten() {
                row.push((b[0], b[1]));
            }
        }
        for &(a, b, c) in &self.lines {
            for (row, &y) in rows.iter_mut().zip(ki) {
                let Some(list) = row else { continue };
                // The line, tol of the spans either side (far above the
                // rounding of its coefficients); a line close to a row's
                // direction gets an interval as wide as the row, or more.
                let reach = (self.tol * (a.abs() * w + b.abs() * h)).max(1e-300);
                if a == 0.0 {
                    if (b * y + c).abs() <= reach {
                        *row = None;
                    }
                    continue;
                }
                let x = -(b * y + c) / a;
                let d = reach / a.abs();
                if (x - d).is_nan() || (x + d).is_nan() {
                    // Beyond doubles (a line all but along the rows).
                    *row = None;
                    continue;
                }
                list.push((x - d, x + d));
            }
        }
        for list in rows.iter_mut().flatten() {
            merge(list);
        }
        rows
    }
}

enum Piece {
    /// Its box, grown by its length, misses the window.
    Off,
    /// Short, and its box (grown by its length, at least tol) meets the window.
    Box([f64; 4]),
    /// Too long to bound the curve (or not finite): split it.
    Long,
}

/// The piece of the curve between samples a and b ((t, kp, ki) each).
fn piece_box(window: &Window, a: [f64; 3], b: [f64; 3], tol: f64) -> Piece {
    let (w, h) = (window.kp.1 - window.kp.0, window.ki.1 - window.ki.0);
    let len = ((a[1] - b[1]) / w).hypot((a[2] - b[2]) / h);
    if !len.is_finite() {
        return Piece::Long;
    }
    let grow = len.max(tol);
    let bx = [
        a[1].min(b[1]) - grow * w,
        a[1].max(b[1]) + grow * w,
        a[2].min(b[2]) - grow * h,
        a[2].max(b[2]) + grow * h,
    ];
    let meets = bx[1] >= window.kp.0
        && bx[0] <= window.kp.1
        && bx[3] >= window.ki.0
        && bx[2] <= window.ki.1;
    match (meets, len <= tol) {
        (false, _) => Piece::Off,
        (true, true) => Piece::Box(bx),
        (true, false) => Piece::Long,
    }
}

fn merge(list: &mut Vec<Interval>) {
    list.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<Interval> = Vec::with_capacity(list.len());
    for &(lo, hi) in list.iter() {
        match out.last_mut() {
            Some(last) if lo <= last.1 => last.1 = last.1.max(hi),
            _ => out.push((lo, hi)),
        }
    }
    *list = out;
}

/// The verdicts of one row: `kp` sorted ascending, `crossings` from
/// `Boundaries::rows` (None: count every point), `count` the certified
/// verdict at one point.
pub fn fill_row(
    kp: &[f64],
    crossings: Option<&[Interval]>,
    mut count: impl FnMut(f64) -> bool,
    out: &mut [bool],
) {
    let Some(crossings) = crossings else {
        for (o, &x) in out.iter_mut().zip(kp) {
            *o = count(x);
        }
        return;
    };
    let n = kp.len().min(out.len());
    let mut next = crossings.iter().peekable();
    let mut i = 0;
    while i < n {
        while next.peek().is_some_and(|c| c.1 < kp[i]) {
            next.next();
        }
        let limit = next.peek().map_or(f64::INFINITY, |c| c.0);
        // (A NaN limit counts too.)
        if kp[i].partial_cmp(&limit) != Some(std::cmp::Ordering::Less) {
            // Inside an interval a boundary may cross: count.
            out[i] = count(kp[i]);
            i += 1;
            continue;
        }
        let end = i + kp[i..n].partition_point(|&x| x < limit);
        let first = count(kp[i]);
        if end - i == 1 || count(kp[end - 1]) == first {
            out[i..end].fill(first);
        } else {
            // The ends disagree: a boundary the sampling missed.
            out[i] = first;
            for k in i + 1..end {
                out[k] = count(kp[k]);
            }
        }
        i = end;
    }
}

/// The window of the points, with a zero span replaced by the other one
/// (a single row or column); None when every point is the same.
pub fn window_of(kp: &[f64], ki: &[f64]) -> Option<Window> {
    let range = |v: &[f64]| {
        v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            })
    };
    let (mut x, mut y) = (range(kp), range(ki));
    let (w, h) = (x.1 - x.0, y.1 - y.0);
    // Spans near rounding (or subnormal) cannot be sampled to a fraction.
    let fine =
        |span: f64, (lo, hi): (f64, f64)| span > 1e-12 * lo.abs().max(hi.abs()) && span > 1e-290;
    if !(w.is_finite() && h.is_finite()) || !(fine(w, x) || fine(h, y)) {
        return None;
    }
    if !fine(w, x) {
        x = (x.0 - 0.5 * h, x.1 + 0.5 * h);
    }
    if !fine(h, y) {
        y = (y.0 - 0.5 * w, y.1 + 0.5 * w);
    }
    (fine(x.1 - x.0, x) && fine(y.1 - y.0, y)).then_some(Window { kp: x, ki: y })
}

/// `count` (the verdict of `m`'s D-region, or one that changes only across
/// its boundaries) at every pair: from the cells, row by row, for many
/// pairs of a loop whose count is costly; at every point otherwise.
pub fn settle(
    plant: &Prepared,
    m: &Membership,
    kp: &[f64],
    ki: &[f64],
    count: impl Fn(f64, f64, &mut Workspace) -> bool + Sync,
) -> Result<Vec<bool>> {
    if kp.len() == ki.len() && kp.len() >= crate::PARALLEL_THRESHOLD && m.costly() {
        crate::check_finite(kp, ki)?;
        if let Some(b) = window_of(kp, ki)
            .map(|w| Boundaries::new(plant, m.region(), w, kp.len().isqrt()))
            .transpose()?
            .flatten()
        {
            return Ok(pairs(&b, kp, ki, count));
        }
    }
    crate::map_pairs(kp, ki, count)
}

/// `count` at every pair (kp[i], ki[i]), settled row by row from `b`: the
/// pairs are sorted into rows of equal ki, in any order they come.
pub fn pairs(
    b: &Boundaries,
    kp: &[f64],
    ki: &[f64],
    count: impl Fn(f64, f64, &mut Workspace) -> bool + Sync,
) -> Vec<bool> {
    let mut order: Vec<usize> = (0..kp.len()).collect();
    order.sort_unstable_by(|&i, &j| ki[i].total_cmp(&ki[j]).then(kp[i].total_cmp(&kp[j])));
    let mut starts = vec![0];
    for k in 1..order.len() {
        if ki[order[k]] != ki[order[k - 1]] {
            starts.push(k);
        }
    }
    let row_ki: Vec<f64> = starts.iter().map(|&s| ki[order[s]]).collect();
    let crossings = b.rows(&row_ki);
    let sorted_kp: Vec<f64> = order.iter().map(|&i| kp[i]).collect();
    let mut sorted = vec![false; kp.len()];
    let mut pieces = Vec::with_capacity(starts.len());
    let mut rest = sorted.as_mut_slice();
    for (r, &s) in starts.iter().enumerate() {
        let len = starts.get(r + 1).unwrap_or(&kp.len()) - s;
        let (row, tail) = rest.split_at_mut(len);
        pieces.push((r, s, row));
        rest = tail;
    }
    crate::parallel(kp.len(), |min_len| {
        pieces.into_par_iter().with_min_len(min_len).for_each_init(
            Workspace::default,
            |ws, (r, s, row)| {
                let y = row_ki[r];
                let xs = &sorted_kp[s..s + row.len()];
                fill_row(xs, crossings[r].as_deref(), |x| count(x, y, ws), row);
            },
        )
    });
    let mut out = vec![false; kp.len()];
    for (k, &i) in order.iter().enumerate() {
        out[i] = sorted[k];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Plant;

    /// The raster against a count at every point, on grids and shuffled pairs.
    fn agrees(plant: Plant, region: DRegion, window: Window, n: usize) {
        let p = Prepared::new(plant);
        let m = Membership::new(&p, region).unwrap();
        let kp: Vec<f64> = (0..n)
            .map(|i| window.kp.0 + (window.kp.1 - window.kp.0) * i as f64 / (n - 1) as f64)
            .collect();
        let ki: Vec<f64> = (0..n)
            .map(|i| window.ki.0 + (window.ki.1 - window.ki.0) * i as f64 / (n - 1) as f64)
            .collect();
        let b = Boundaries::new(&p, region, window, n).unwrap().unwrap();
        let rows = b.rows(&ki);
        let mut ws = Workspace::default();
        let (mut inside, mut counted) = (0, 0);
        let mut row = vec![false; n];
        for (r, &y) in ki.iter().enumerate() {
            fill_row(
                &kp,
                rows[r].as_deref(),
                |x| m.contains(x, y, &mut ws),
                &mut row,
            );
            for (c, &x) in kp.iter().enumerate() {
                let truth = m.contains(x, y, &mut ws);
                assert_eq!(row[c], truth, "({x}, {y})");
                inside += truth as usize;
            }
            counted += rows[r].as_ref().map_or(n, |l| {
                kp.iter()
                    .filter(|&&x| l.iter().any(|c| c.0 <= x && x <= c.1))
                    .count()
            });
        }
        assert!(inside > n * n / 50, "the window shows the region: {inside}");
        assert!(
            counted < n * n / 5,
            "most points are settled by their run: {counted}"
        );
        // Shuffled pairs give the same verdicts.
        let (mut pk, mut pi) = (Vec::new(), Vec::new());
        for k in 0..n * n {
            let j = (k * 7919) % (n * n);
            pk.push(kp[j % n]);
            pi.push(ki[j / n]);
        }
        let got = pairs(&b, &pk, &pi, |x, y, ws| m.contains(x, y, ws));
        for k in 0..pk.len() {
            assert_eq!(got[k], m.contains(pk[k], pi[k], &mut ws));
        }
    }

    #[test]
    fn cstr_with_its_delay() {
        let p = Plant::new(&[1.308], &[84.347, 19.756, 1.0], 4.896).unwrap();
        let win = Window {
            kp: (-0.2, 2.1),
            ki: (0.001, 0.1),
        };
        agrees(p, DRegion::new(0.0435, None).unwrap(), win, 120);
    }

    #[test]
    fn unstable_plant_with_delay() {
        let p = Plant::new(&[1.0], &[1.0, -1.0], 0.3).unwrap();
        let win = Window {
            kp: (0.0, 4.0),
            ki: (-0.5, 2.0),
        };
        agrees(p, DRegion::new(0.0, None).unwrap(), win, 100);
    }

    #[test]
    fn damping_sector_on_a_rational_loop() {
        let p = Plant::new(&[1.0, -0.5], &[1.0, 2.0, 3.0, 1.0], 0.0).unwrap();
        let win = Window {
            kp: (-1.5, 2.5),
            ki: (-0.2, 1.0),
        };
        agrees(p, DRegion::new(0.05, Some(0.3)).unwrap(), win, 100);
    }
}
