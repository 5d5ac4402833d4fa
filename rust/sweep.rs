//! J and the achieved decay over many controllers: lists of (kp, ki) pairs
//! and rectangular grids, in tiles, in parallel above a threshold.
use crate::criterion::{
    grid_minimum, refine_peak, Controllers, FrequencyData, Pairs, Row, RowCoeffs, TILE,
};
use crate::error::{Error, Result};
use crate::prepared::Prepared;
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

/// Checks a frequency grid: non-empty, finite, positive, increasing, inside the band.
pub fn check_frequencies(w: &[f64], w1: f64) -> Result<()> {
    if w.is_empty() {
        return Err(Error::argument("w", "needs at least one frequency"));
    }
    if !w.iter().all(|&x| x.is_finite() && x > 0.0) {
        return Err(Error::argument("w", "frequencies must be finite and > 0"));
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

/// What computing J needs besides the controllers.
struct Peaks<'a> {
    plant: &'a Prepared,
    fd: Arc<FrequencyData>,
    w1: f64,
}

impl<'a> Peaks<'a> {
    fn new(plant: &'a Prepared, w: &[f64], w1: f64) -> Result<Self> {
        check_frequencies(w, w1)?;
        Ok(Peaks {
            plant,
            fd: plant.frequency_data(w),
            w1,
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
        for start in (0..kp.len()).step_by(TILE) {
            let end = (start + TILE).min(kp.len());
            grid_minimum(&self.fd, &tile(start, end), &mut m, &mut at);
            for i in start..end {
                (j[i], w_peak[i]) = if stable[i] {
                    let k = at[i - start] as usize;
                    refine_peak(
                        self.plant.plant(),
                        &self.fd,
                        kp[i],
                        ki(i),
                        k,
                        m[i - start],
                        self.w1,
                    )
                } else {
                    (f64::INFINITY, f64::NAN)
                };
            }
        }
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

    /// `abscissa`: the PI loop's certified abscissa if known (else NaN).
    pub(crate) fn holds(&self, kp: f64, ki: f64, abscissa: f64, ws: &mut Workspace) -> bool {
        if ki == 0.0 {
            self.p.left_of(kp, 0.0, 0.0, ws)
        } else {
            self.pi.contains_given(kp, ki, abscissa, ws)
        }
    }
}

/// Each controller's certified abscissa, D-region membership and stability
/// (the verdicts `contains` gives).
fn roots_into(
    admit: &Membership,
    stab: &Stability,
    (kp, ki): (&[f64], f64),
    ws: &mut Workspace,
    abscissa: &mut [f64],
    admissible: &mut [bool],
    stable: &mut [bool],
) {
    for i in 0..kp.len() {
        let a = admit.finder().abscissa(kp[i], ki, ws, true);
        abscissa[i] = a;
        admissible[i] = admit.contains_given(kp[i], ki, a, ws);
        // sigma >= 0: admissible loops are stable.
        stable[i] = admissible[i] || stab.holds(kp[i], ki, a, ws);
    }
}

/// Sweeps the grid kp_axis × ki_axis (rows: ki). Memory is O(grid + frequencies).
pub fn sweep(
    plant: &Prepared,
    kp_axis: &[f64],
    ki_axis: &[f64],
    w: &[f64],
    w1: f64,
    region: DRegion,
) -> Result<Sweep> {
    let peaks = Peaks::new(plant, w, w1)?;
    if let Some(bad) = kp_axis.iter().chain(ki_axis).find(|v| !v.is_finite()) {
        return Err(Error::argument(
            "kp, ki",
            format!("must be finite, got {bad}"),
        ));
    }
    let admit = Membership::new(plant, region)?;
    let stab = Stability::new(plant)?;
    let (nx, ny) = (kp_axis.len(), ki_axis.len());
    let mut out = Sweep {
        j: vec![0.0; nx * ny],
        w_peak: vec![0.0; nx * ny],
        abscissa: vec![0.0; nx * ny],
        admissible: vec![false; nx * ny],
    };
    if nx == 0 || ny == 0 {
        return Ok(out);
    }
    out.j
        .par_chunks_mut(nx)
        .zip(out.w_peak.par_chunks_mut(nx))
        .zip(out.abscissa.par_chunks_mut(nx))
        .zip(out.admissible.par_chunks_mut(nx))
        .enumerate()
        .with_min_len(crate::min_len(nx * ny))
        .for_each(|(r, (((j, wp), a), ad))| {
            let mut ws = Workspace::default();
            let ki = ki_axis[r];
            let mut stable = vec![false; nx];
            roots_into(&admit, &stab, (kp_axis, ki), &mut ws, a, ad, &mut stable);
            let coeffs = RowCoeffs::new(&peaks.fd, ki);
            let tile = |s: usize, e: usize| Row {
                kp: &kp_axis[s..e],
                coeffs: &coeffs,
            };
            peaks.compute(kp_axis, |_| ki, tile, &stable, j, wp);
        });
    Ok(out)
}

/// J = sup |S(jω)| over the band and the frequency of the peak, per (kp, ki) pair.
pub fn sensitivity_peak(
    plant: &Prepared,
    kp: &[f64],
    ki: &[f64],
    w: &[f64],
    w1: f64,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let peaks = Peaks::new(plant, w, w1)?;
    let stab = Stability::new(plant)?;
    let stable = crate::map_pairs(kp, ki, |p, i, ws| stab.holds(p, i, f64::NAN, ws))?;
    let (mut j, mut w_peak) = (vec![0.0; kp.len()], vec![0.0; kp.len()]);
    let n = TILE * 4;
    j.par_chunks_mut(n)
        .zip(w_peak.par_chunks_mut(n))
        .zip(kp.par_chunks(n).zip(ki.par_chunks(n)))
        .zip(stable.par_chunks(n))
        .with_min_len(crate::min_len(kp.len()))
        .for_each(|(((j, wp), (p, i)), s)| {
            let tile = |a: usize, b: usize| Pairs {
                kp: &p[a..b],
                ki: &i[a..b],
            };
            peaks.compute(p, |n| i[n], tile, s, j, wp)
        });
    Ok((j, w_peak))
}
