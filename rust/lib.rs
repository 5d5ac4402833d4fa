//! hinfpi's numerical core: plants with dead time, closed-loop roots and the
//! D-decomposition of the PI parameter plane. Pure Rust; the Python glue is
//! in `py.rs`, behind the `python` feature.
pub mod charpoly;
pub mod count;
pub mod criterion;
pub mod error;
pub mod peak;
pub mod plant;
pub mod poly;
pub mod pool;
pub mod prepared;
pub mod raster;
pub mod region;
pub mod roots;
pub mod screen;
pub mod sim;
pub mod simd;
pub mod sweep;
pub mod timesweep;

#[cfg(feature = "python")]
mod py;

pub use error::{Error, Result};
pub use plant::{DelayModel, Plant};
pub use prepared::Prepared;
pub use region::{DRegion, Edge, Membership, Window};

use num_complex::Complex64 as C;
use rayon::prelude::*;
use roots::Workspace;

/// Below this many points the work runs on the calling thread.
pub const PARALLEL_THRESHOLD: usize = 4096;
/// Points per task of `map_each`: small enough that two threads share a
/// 10 000-point map evenly (the CSTR time_sweep's roots took about 6 ms
/// on two threads at 1024, 5 ms at 256).
const CHUNK: usize = 256;

/// `f(min_len)`, a parallel loop over `items` split into rayon tasks of at
/// least `min_len` pieces: in the core's fork-safe pool above the threshold
/// (see `pool::run`), else whole on the calling thread.
pub(crate) fn parallel<R: Send>(items: usize, f: impl FnOnce(usize) -> R + Send) -> R {
    pool::run(items >= PARALLEL_THRESHOLD, f)
}

pub(crate) fn check_finite(kp: &[f64], ki: &[f64]) -> Result<()> {
    match kp.iter().chain(ki).find(|v| !v.is_finite()) {
        Some(bad) => Err(Error::argument(
            "kp, ki",
            format!("must be finite, got {bad}"),
        )),
        None => Ok(()),
    }
}

/// Applies `f(kp, ki, workspace)` to every pair, in parallel above the
/// threshold; each chunk keeps one workspace (and warm starts) to itself.
pub(crate) fn map_pairs<T, F>(kp: &[f64], ki: &[f64], f: F) -> Result<Vec<T>>
where
    T: Send + Default + Clone,
    F: Fn(f64, f64, &mut Workspace) -> T + Sync,
{
    if kp.len() != ki.len() {
        return Err(Error::argument(
            "kp, ki",
            format!(
                "need the same number of values, got {} and {}",
                kp.len(),
                ki.len()
            ),
        ));
    }
    check_finite(kp, ki)?;
    Ok(map_each(kp.len(), |n, ws| f(kp[n], ki[n], ws)))
}

/// `f(n, workspace)` for n in 0..len, in chunks of CHUNK in parallel above
/// the threshold; each chunk keeps one workspace (and warm starts) to itself.
pub(crate) fn map_each<T, F>(len: usize, f: F) -> Vec<T>
where
    T: Send + Default + Clone,
    F: Fn(usize, &mut Workspace) -> T + Sync,
{
    let mut out = vec![T::default(); len];
    parallel(len, |min_len| {
        out.par_chunks_mut(CHUNK)
            .enumerate()
            .with_min_len(min_len)
            .for_each(|(c, o)| {
                let mut ws = Workspace::default();
                for (k, o) in o.iter_mut().enumerate() {
                    *o = f(c * CHUNK + k, &mut ws);
                }
            })
    });
    out
}

/// Membership of each (kp, ki) in the D-region, and how many root counts
/// could not be certified in double precision (their points are outside).
/// Many pairs of a loop whose count is costly (a delay, a sector) are
/// settled by the cells of the D-decomposition, row by row (`raster`).
pub fn contains(
    plant: &Prepared,
    region: DRegion,
    kp: &[f64],
    ki: &[f64],
) -> Result<(Vec<bool>, usize)> {
    let m = Membership::new(plant, region)?;
    let inside = raster::settle(plant, &m, kp, ki, |p, i, ws| m.contains(p, i, ws))?;
    Ok((inside, m.uncertified()))
}

/// Spectral abscissa max Re s of the closed loop at each (kp, ki): of the
/// PI loop, or with `proportional` of the P loop den + kp·num·e^{-τs}
/// (ki ignored; no root at 0).
pub fn abscissa(plant: &Prepared, kp: &[f64], ki: &[f64], proportional: bool) -> Result<Vec<f64>> {
    let f = if proportional {
        plant.proportional()
    } else {
        plant.finder()
    };
    map_pairs(kp, ki, |p, i, ws| f.abscissa(p, i, ws, true))
}

/// G(jω) with the exact delay.
pub fn freqresp(plant: &Plant, w: &[f64]) -> Vec<C> {
    w.iter().map(|&w| plant.eval(C::new(0.0, w))).collect()
}
