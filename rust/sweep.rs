//! J and the achieved decay over many controllers: lists of (kp, ki) pairs
//! and rectangular grids, in tiles, in parallel above a threshold.
use crate::criterion::{grid_minimum, Controllers, FrequencyData, Pairs, Row, RowCoeffs, TILE};
use crate::error::{Error, Result};
use crate::peak::{cover, refine_peaks, rival};
use crate::prepared::Prepared;
use crate::raster::{self, fill_row, Boundaries, Interval};
use crate::region::{DRegion, Membership};
use crate::roots::{RootFinder, Workspace};
use rayon::prelude::*;
use std::sync::Arc;

/// Everything a sweep returns, row-major over (ki, kp).
#[derive(Debug, Clone, Default)]
pub struct Sweep {
    pub j: Vec<f64>,
    pub w_peak: Vec<f64>,
    pub abscissa: Vec<f64>,
    pub admissible: Vec<bool>,
}

/// Frequencies a grid may hold.
const FREQUENCY_RANGE: (f64, f64) = (1e-100, 1e100);

/// Checks a frequency grid: non-empty, finite, in FREQUENCY_RANGE, increasing, inside the band.
pub fn check_frequencies(w: &[f64], w1: f64) -> Result<()> {
    if w.is_empty() {
        return Err(Error::argument("w", "needs at least one frequency"));
    }
    if !w.iter().all(|&x| x.is_finite() && x > 0.0) {
        return Err(Error::argument("w", "frequencies must be finite and > 0"));
    }
    // |1 + L|² holds (ki/ω)²: beyond these it leaves doubles (NaN once, on
    // [1e-300, 1e-299]: hostile finding).
    if let Some(bad) = w
        .iter()
        .find(|&&x| !(FREQUENCY_RANGE.0..=FREQUENCY_RANGE.1).contains(&x))
    {
        return Err(Error::argument(
            "w",
            format!(
                "frequencies must lie in [{:e}, {:e}], got {bad:e}",
                FREQUENCY_RANGE.0, FREQUENCY_RANGE.1
            ),
        ));
    }
    if !w.windows(2).all(|p| p[0] < p[1]) {
        return Err(Error::argument(
            "w",
            "frequencies must be strictly increasing",
        ));
    }
    if w1.is_nan() || w1 <= 0.0 {
        return Err(Error::argument("w1", format!("must be > 0, got {w1}")));
    }
    if w[w.len() - 1] > w1 {
        return Err(Error::argument(
            "w",
            format!("frequencies must not exceed w1 = {w1}"),
        ));
    }
    Ok(())
}

/// How a peak found from the grid's minimum is made sure of beside a delay,
/// where a sharp dip on one turn of e^{-jωτ} can be sampled above a
/// shallower one.
#[derive(Clone, Copy, PartialEq)]
enum Guard {
    /// Every interval between the grid's points bounded, and searched where
    /// a deeper dip could hide (`peak::cover`): pairs, reported one by one.
    Cover,
    /// Every grid minimum that could hold a deeper dip refined (`screen`;
    /// the cover where the grid does not follow the delay's turns): a map's
    /// cells, where the cover would cost tens of times the kernel.
    Rivals,
    /// No delay: the grid resolves the rational part.
    None,
}

/// What computing J needs besides the controllers.
struct Peaks<'a> {
    plant: &'a Prepared,
    fd: Arc<FrequencyData>,
    w1: f64,
    guard: Guard,
}

impl<'a> Peaks<'a> {
    fn new(plant: &'a Prepared, w: &[f64], w1: f64, guard: Guard) -> Result<Self> {
        check_frequencies(w, w1)?;
        Ok(Peaks {
            plant,
            fd: plant.frequency_data(w),
            w1,
            guard: if plant.plant().has_delay() {
                guard
            } else {
                Guard::None
            },
        })
    }
}

impl Peaks<'_> {
    /// J and its frequency for controllers whose loop is `stable`; inf and
    /// NaN for the others (no finite peak: the loop is unstable). `tile`
    /// gives the kernel's view of controllers `start..end`.
    fn compute<L: Controllers>(
        &self,
        kp: &[f64],
        ki: impl Fn(usize) -> f64,
        tile: impl Fn(usize, usize) -> L,
        stable: &[bool],
        j: &mut [f64],
        w_peak: &mut [f64],
    ) {
        let (mut m, mut at) = ([0.0; TILE], [0u64; TILE]);
        // The stable controllers of a tile, refined together.
        let mut picked = Picked::default();
        let (plant, fd) = (self.plant.plant(), &*self.fd);
        let mut rivals = Vec::new();
        for start in (0..kp.len()).step_by(TILE) {
            let end = (start + TILE).min(kp.len());
            rivals.clear();
            let screen = (self.guard == Guard::Rivals).then_some(&mut rivals);
            grid_minimum(fd, &tile(start, end), &mut m, &mut at, screen);
            picked.clear();
            picked.slot.resize(end - start, usize::MAX);
            for i in start..end {
                (j[i], w_peak[i]) = (f64::INFINITY, f64::NAN);
                if stable[i] {
                    picked.slot[i - start] = picked.index.len();
                    picked.index.push(i);
                    picked.kp.push(kp[i]);
                    picked.ki.push(ki(i));
                    picked.at.push(at[i - start] as usize);
                    picked.grid.push(m[i - start]);
                }
            }
            picked.out.resize(picked.index.len(), (0.0, 0.0));
            refine_peaks(
                plant,
                fd,
                self.w1,
                (&picked.kp, &picked.ki),
                (&picked.at, &picked.grid),
                &mut picked.out,
            );
            for &(i, k) in &rivals {
                let n = picked.slot[i];
                // Beside the grid minimum, refine_peak searched already.
                if n == usize::MAX || k.abs_diff(picked.at[n]) <= 1 {
                    continue;
                }
                let pair = (picked.kp[n], picked.ki[n]);
                picked.out[n] = rival(plant, fd, self.w1, pair, k, picked.out[n]);
            }
            for (n, &i) in picked.index.iter().enumerate() {
                let pair = (picked.kp[n], picked.ki[n]);
                let found = picked.out[n];
                let covered = match (self.guard, &fd.screen) {
                    (Guard::Cover, _) => true,
                    (Guard::Rivals, Some(screen)) => {
                        !screen.floor_holds(pair, (found.0 * found.0).recip())
                    }
                    _ => false,
                };
                (j[i], w_peak[i]) = if covered {
                    cover(plant, fd, pair, picked.at[n], found)
                } else {
                    found
                };
            }
        }
    }
}

/// `Peaks::compute`'s buffers for the stable controllers of a tile.
#[derive(Default)]
struct Picked {
    /// Each controller's place among the picked (usize::MAX: not picked).
    slot: Vec<usize>,
    index: Vec<usize>,
    kp: Vec<f64>,
    ki: Vec<f64>,
    at: Vec<usize>,
    grid: Vec<f64>,
    out: Vec<(f64, f64)>,
}

impl Picked {
    fn clear(&mut self) {
        self.slot.clear();
        self.index.clear();
        self.kp.clear();
        self.ki.clear();
        self.at.clear();
        self.grid.clear();
        self.out.clear();
    }
}

/// Closed-loop stability, the condition for a finite J. ki = 0 is a P
/// controller: its loop den + kp·num·e^{-τs} has no root at s = 0 (the
/// D-decomposition keeps that root, and ki = 0 out of every region).
pub(crate) struct Stability<'a> {
    pi: Membership<'a>,
    p: &'a RootFinder,
}

impl<'a> Stability<'a> {
    pub(crate) fn new(plant: &'a Prepared) -> Result<Self> {
        Ok(Stability {
            pi: Membership::new(plant, DRegion::new(0.0, None)?)?,
            p: plant.proportional(),
        })
    }

    /// The certified abscissa of the loop `holds` judges: the P loop's for
    /// ki = 0, the PI loop's otherwise (NaN when uncertified).
    pub(crate) fn abscissa(&self, kp: f64, ki: f64, ws: &mut Workspace) -> f64 {
        if ki == 0.0 {
            self.p.abscissa(kp, 0.0, ws, false)
        } else {
            self.pi.finder().abscissa(kp, ki, ws, true)
        }
    }

    /// The finder of the loop `holds` judges.
    pub(crate) fn finder(&self, ki: f64) -> &'a RootFinder {
        if ki == 0.0 {
            self.p
        } else {
            self.pi.finder()
        }
    }

    /// `holds` at every pair (kp[i], ki[i]); many pairs of a delay loop are
    /// settled by the cells of the stability region (`raster`).
    pub(crate) fn mask(&self, plant: &Prepared, kp: &[f64], ki: &[f64]) -> Result<Vec<bool>> {
        raster::settle(plant, &self.pi, kp, ki, |p, i, ws| {
            self.holds(p, i, f64::NAN, ws)
        })
    }

    /// `abscissa`: the PI loop's certified abscissa if known (else NaN).
    pub(crate) fn holds(&self, kp: f64, ki: f64, abscissa: f64, ws: &mut Workspace) -> bool {
        if ki == 0.0 {
            self.p.left_of(kp, 0.0, 0.0, ws)
        } else {
            self.pi.contains_given(kp, ki, abscissa, ws)
        }
    }
}

/// The crossings of each grid row by the boundaries of `m`'s D-region
/// (`raster`), when the grid is large (even a Routh test at every point
/// costs more than one per run); None: count every point.
fn grid_rows(plant: &Prepared, m: &Membership, kp: &[f64], ki: &[f64]) -> Result<GridRows> {
    let sorted = |v: &[f64]| v.windows(2).all(|p| p[0] < p[1]);
    if kp.len() * ki.len() < crate::PARALLEL_THRESHOLD || !sorted(kp) || !sorted(ki) {
        return Ok(None);
    }
    let Some(window) = raster::window_of(kp, ki) else {
        return Ok(None);
    };
    Ok(Boundaries::new(plant, m.region(), window, kp.len())?.map(|b| b.rows(ki)))
}

type GridRows = Option<Vec<Option<Vec<Interval>>>>;

/// Row `r`'s crossings (None: count every point).
fn row_of(rows: &GridRows, r: usize) -> Option<&[Interval]> {
    rows.as_ref().and_then(|rows| rows[r].as_deref())
}

/// The maps a sweep writes, row-major over (ki, kp), each as long as the
/// grid (`abscissa` empty when not wanted).
pub struct Maps<'a> {
    pub j: &'a mut [f64],
    pub w_peak: &'a mut [f64],
    pub abscissa: &'a mut [f64],
    pub admissible: &'a mut [bool],
}

/// Sweeps the grid kp_axis × ki_axis (rows: ki); the abscissa map only when
/// asked (it costs a root search at every point, the masks do not).
/// Memory is O(grid + frequencies).
pub fn sweep(
    plant: &Prepared,
    axes: (&[f64], &[f64]),
    band: (&[f64], f64),
    region: DRegion,
    with_abscissa: bool,
) -> Result<Sweep> {
    let n = axes.0.len() * axes.1.len();
    let mut out = Sweep {
        j: vec![0.0; n],
        w_peak: vec![0.0; n],
        abscissa: vec![f64::NAN; if with_abscissa { n } else { 0 }],
        admissible: vec![false; n],
    };
    let maps = Maps {
        j: &mut out.j,
        w_peak: &mut out.w_peak,
        abscissa: &mut out.abscissa,
        admissible: &mut out.admissible,
    };
    sweep_into(plant, axes, band, region, maps)?;
    Ok(out)
}

/// `sweep` into maps the caller holds (numpy's own arrays, say, whose pages
/// a fresh allocation of this size would fault in one by one).
pub fn sweep_into(
    plant: &Prepared,
    (kp_axis, ki_axis): (&[f64], &[f64]),
    (w, w1): (&[f64], f64),
    region: DRegion,
    out: Maps,
) -> Result<()> {
    let peaks = Peaks::new(plant, w, w1, Guard::Rivals)?;
    crate::check_finite(kp_axis, ki_axis)?;
    let admit = Membership::new(plant, region)?;
    let stab = Stability::new(plant)?;
    let (nx, ny) = (kp_axis.len(), ki_axis.len());
    let with_abscissa = !out.abscissa.is_empty();
    let lengths = [out.j.len(), out.w_peak.len(), out.admissible.len()];
    if lengths.iter().any(|&l| l != nx * ny) || (with_abscissa && out.abscissa.len() != nx * ny) {
        return Err(Error::argument(
            "maps",
            format!("need {} values each (the grid), got {lengths:?}", nx * ny),
        ));
    }
    if nx == 0 || ny == 0 {
        return Ok(());
    }
    // Stability is its own mask unless the D-region is the half-plane.
    let separate = region != DRegion::new(0.0, None)?;
    // The two sets of crossings, side by side.
    let (admit_rows, stab_rows) = crate::parallel(nx * ny, |_| {
        rayon::join(
            || grid_rows(plant, &admit, kp_axis, ki_axis),
            || match separate {
                true => grid_rows(plant, &stab.pi, kp_axis, ki_axis),
                false => Ok(None),
            },
        )
    });
    let (admit_rows, stab_rows) = (admit_rows?, stab_rows?);
    crate::parallel(nx * ny, |min_len| {
        out.j
            .par_chunks_mut(nx)
            .zip(out.w_peak.par_chunks_mut(nx))
            .zip(out.admissible.par_chunks_mut(nx))
            .enumerate()
            .with_min_len(min_len)
            .for_each(|(r, ((j, wp), ad))| {
                let mut ws = Workspace::default();
                let ki = ki_axis[r];
                fill_row(
                    kp_axis,
                    row_of(&admit_rows, r),
                    |x| admit.contains(x, ki, &mut ws),
                    ad,
                );
                let mut stable = ad.to_vec();
                // ki = 0 is a P controller, judged on its own loop.
                if separate || ki == 0.0 {
                    let cross = if ki == 0.0 {
                        None
                    } else {
                        row_of(&stab_rows, r)
                    };
                    let mut holds = vec![false; nx];
                    let count = |x: f64| stab.holds(x, ki, f64::NAN, &mut ws);
                    fill_row(kp_axis, cross, count, &mut holds);
                    for (s, h) in stable.iter_mut().zip(holds) {
                        *s |= h;
                    }
                }
                let coeffs = RowCoeffs::new(&peaks.fd, ki);
                let tile = |s: usize, e: usize| Row {
                    kp: &kp_axis[s..e],
                    coeffs: &coeffs,
                };
                peaks.compute(kp_axis, |_| ki, tile, &stable, j, wp);
            })
    });
    if with_abscissa {
        let f = admit.finder();
        crate::parallel(nx * ny, |min_len| {
            out.abscissa
                .par_chunks_mut(nx)
                .enumerate()
                .with_min_len(min_len)
                .for_each(|(r, a)| {
                    let mut ws = Workspace::default();
                    for (a, &x) in a.iter_mut().zip(kp_axis) {
                        *a = f.abscissa(x, ki_axis[r], &mut ws, true);
                    }
                })
        });
    }
    Ok(())
}

/// J = sup |S(jω)| over the band and the frequency of the peak, per (kp, ki)
/// pair: beside a delay, with every interval of the grid bounded (`cover`:
/// pairs reported one by one), or as a map's cells are (the screen: points
/// on a map's contours, at a twentieth of the cost).
pub fn sensitivity_peak(
    plant: &Prepared,
    (kp, ki): (&[f64], &[f64]),
    w: &[f64],
    w1: f64,
    cover: bool,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let guard = if cover { Guard::Cover } else { Guard::Rivals };
    let peaks = Peaks::new(plant, w, w1, guard)?;
    let stab = Stability::new(plant)?;
    let stable = stab.mask(plant, kp, ki)?;
    let (mut j, mut w_peak) = (vec![0.0; kp.len()], vec![0.0; kp.len()]);
    let n = TILE * 4;
    crate::parallel(kp.len(), |min_len| {
        j.par_chunks_mut(n)
            .zip(w_peak.par_chunks_mut(n))
            .zip(kp.par_chunks(n).zip(ki.par_chunks(n)))
            .zip(stable.par_chunks(n))
            .with_min_len(min_len)
            .for_each(|(((j, wp), (p, i)), s)| {
                let tile = |a: usize, b: usize| Pairs {
                    kp: &p[a..b],
                    ki: &i[a..b],
                };
                peaks.compute(p, |n| i[n], tile, s, j, wp)
            })
    });
    Ok((j, w_peak))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Plant;

    #[test]
    fn map_cells_agree_with_covered_pairs_beside_a_delay() {
        // A dip sampled above a shallower one: the map's cells refine their
        // rivals (up to 85 % low before), the pairs cover every interval.
        let plant = |num: &[f64], den: &[f64], tau| Plant::new(num, den, tau).unwrap();
        let cases = [
            (plant(&[1.0], &[1.0, 0.1, 1.0], 8.0), 0.6, 0.12),
            (plant(&[-2.0, 1.0], &[1.0, 3.0, 2.0], 20.0), 1.2, 0.05),
        ];
        for (plant, kp_span, ki_top) in cases {
            let p = Prepared::new(plant);
            let tau = p.plant().delay();
            // As the default grid: log-spaced, and linear at π/(8τ) to 5 rad/s.
            let mut w: Vec<f64> = (0..1000).map(|k| 1e-4 * 1.0162f64.powi(k)).collect();
            let step = std::f64::consts::PI / (8.0 * tau);
            w.extend((1..).map(|k| k as f64 * step).take_while(|&x| x < 5.0));
            w.sort_by(f64::total_cmp);
            w.dedup();
            let kp: Vec<f64> = (0..48).map(|i| kp_span * (i as f64 / 47.0 - 0.5)).collect();
            let ki: Vec<f64> = (1..=48).map(|i| ki_top * i as f64 / 48.0).collect();
            let region = DRegion::new(0.0, None).unwrap();
            let map = sweep(&p, (&kp, &ki), (&w, f64::INFINITY), region, false).unwrap();
            let (mut pk, mut pi, mut want) = (vec![], vec![], vec![]);
            for (n, &j) in map.j.iter().enumerate() {
                if j.is_finite() && j < 1e6 {
                    pk.push(kp[n % kp.len()]);
                    pi.push(ki[n / kp.len()]);
                    want.push(j);
                }
            }
            assert!(want.len() > 300, "{} stable cells", want.len());
            // The same pairs screened as a map's cells are, too.
            for cover in [true, false] {
                let (j, _) = sensitivity_peak(&p, (&pk, &pi), &w, f64::INFINITY, cover).unwrap();
                for (n, (&a, &b)) in want.iter().zip(&j).enumerate() {
                    assert!((a - b).abs() <= 1e-9 * b, "{} {}: {a} {b}", pk[n], pi[n]);
                }
            }
        }
    }
}
