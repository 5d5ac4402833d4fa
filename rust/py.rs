//! The only file that knows Python: numpy arrays in and out, the
//! interpreter released around every heavy call, core errors mapped to
//! `hinfpi.errors`, and panics caught before they reach Python.
//!
//! `CorePlant` is built once per `hinfpi.Plant` and every call takes it, so
//! the plant is validated, and its root finders and frequency data are
//! set up, once rather than at each call.
use crate::error::Error;
use crate::region::{self, DRegion, Edge, Window};
use crate::sim;
use crate::timesweep;
use crate::{DelayModel, Plant, Prepared};
use numpy::{Complex64, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::panic::{catch_unwind, AssertUnwindSafe};

pyo3::import_exception!(hinfpi.errors, ArgumentError);
pyo3::import_exception!(hinfpi.errors, PlantError);
pyo3::import_exception!(hinfpi.errors, InternalError);

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Plant(_) => PlantError::new_err(e.to_string()),
            Error::Argument { .. } => ArgumentError::new_err(e.to_string()),
        }
    }
}

/// A float64 array argument.
type Array<'py> = PyReadonlyArray1<'py, f64>;
/// A polynomial pair, or J and its frequency, handed back to Python.
type ArrayPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);
/// The D-region as (sigma, zeta).
type Region = (f64, Option<f64>);
/// A frequency grid w and the band's upper edge w1 >= w.
type Band<'py> = (Array<'py>, f64);

/// Runs `f` without the interpreter, turning a panic into
/// `hinfpi.errors.InternalError` rather than a crash.
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> crate::Result<T> + Send) -> PyResult<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(result) => Ok(result?),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            Err(InternalError::new_err(format!(
                "internal error in the Rust core: {what}"
            )))
        }
    }
}

fn slice<'a>(a: &'a Array<'_>, name: &'static str) -> crate::Result<&'a [f64]> {
    a.as_slice()
        .map_err(|_| Error::argument(name, "must be a contiguous 1-D float64 array"))
}

/// The controllers (kp[i], ki[i]) as slices.
fn gains<'a>(kp: &'a Array<'_>, ki: &'a Array<'_>) -> crate::Result<(&'a [f64], &'a [f64])> {
    Ok((slice(kp, "kp")?, slice(ki, "ki")?))
}

fn parse_edge((kind, value): (&str, f64)) -> crate::Result<Edge> {
    match kind {
        "line" => Ok(Edge::Line { sigma: value }),
        "ray" => Ok(Edge::Ray { zeta: value }),
        _ => Err(Error::argument(
            "edge",
            format!("must be 'line' or 'ray', got {kind:?}"),
        )),
    }
}

/// An edge of a D-region for Python: (kind, value, from, to; None: unbounded).
type EdgeSpan = (&'static str, f64, f64, Option<f64>);

/// A validated plant with its precomputed root-finding and frequency data.
#[pyclass(frozen, module = "hinfpi._native")]
pub struct CorePlant(Prepared);

#[pymethods]
impl CorePlant {
    #[new]
    fn new(num: Array<'_>, den: Array<'_>, delay: f64) -> PyResult<Self> {
        let plant = Plant::new(slice(&num, "num")?, slice(&den, "den")?, delay)?;
        Ok(CorePlant(Prepared::new(plant)))
    }

    /// The numerator, leading zeros dropped.
    #[getter]
    fn num<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.0.plant().num())
    }

    /// The denominator, leading zeros dropped.
    #[getter]
    fn den<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.0.plant().den())
    }

    /// G(jω) with the exact delay.
    fn freqresp<'py>(
        &self,
        py: Python<'py>,
        w: Array<'py>,
    ) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
        let w = slice(&w, "w")?;
        let g = run(py, || Ok(crate::freqresp(self.0.plant(), w)))?;
        Ok(PyArray1::from_vec(py, g))
    }

    /// (num, den) of the delay-free plant with the delay replaced by `method`.
    fn approximate<'py>(
        &self,
        py: Python<'py>,
        method: &str,
        order: usize,
    ) -> PyResult<ArrayPair<'py>> {
        let model = DelayModel::from_name(method, order)?;
        let a = run(py, || self.0.plant().approximate(model))?;
        Ok((
            PyArray1::from_slice(py, a.num()),
            PyArray1::from_slice(py, a.den()),
        ))
    }

    /// Membership of each (kp[i], ki[i]) in the D-region (sigma, zeta), and
    /// how many root counts could not be certified (their points are out).
    fn contains<'py>(
        &self,
        py: Python<'py>,
        region: Region,
        kp: Array<'py>,
        ki: Array<'py>,
    ) -> PyResult<(Bound<'py, PyArray1<bool>>, usize)> {
        let (kp, ki) = gains(&kp, &ki)?;
        let region = DRegion::new(region.0, region.1)?;
        let (v, uncertified) = run(py, || crate::contains(&self.0, region, kp, ki))?;
        Ok((PyArray1::from_vec(py, v), uncertified))
    }

    /// The certified spectral abscissa at each (kp[i], ki[i]): of the PI
    /// loop, or with `proportional` of the P loop (ki ignored).
    fn abscissa<'py>(
        &self,
        py: Python<'py>,
        kp: Array<'py>,
        ki: Array<'py>,
        proportional: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (kp, ki) = gains(&kp, &ki)?;
        let v = run(py, || crate::abscissa(&self.0, kp, ki, proportional))?;
        Ok(PyArray1::from_vec(py, v))
    }

    /// The complex-root boundary on the edge (kind, value) for t in
    /// (start, stop), as rows (t, kp, ki). `stop=None` samples up to where
    /// the curve leaves the window for good.
    fn crb<'py>(
        &self,
        py: Python<'py>,
        edge: (&str, f64),
        span: (f64, Option<f64>),
        window: (f64, f64, f64, f64),
        tol: f64,
        max_points: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (e, (start, stop)) = (parse_edge(edge)?, span);
        let win = Window {
            kp: (window.0, window.1),
            ki: (window.2, window.3),
        };
        let p = self.0.plant();
        let rows = run(py, || {
            let stop = stop.unwrap_or_else(|| {
                region::crb_extent(p, e, &win).unwrap_or(1e4 * self.0.frequency_scale())
            });
            region::sample_crb(p, e, (start, stop), &win, tol, max_points)
        })?;
        let n = rows.len();
        PyArray1::from_iter(py, rows.into_iter().flatten()).reshape([n, 3])
    }

    /// The D-region's edges in order, as (kind, value, from, to; None:
    /// unbounded), the t = 0 end taken as the region's cells take it.
    fn edges(&self, region: Region) -> PyResult<Vec<EdgeSpan>> {
        let start = region::edge_start(self.0.plant());
        let edges = DRegion::new(region.0, region.1)?.edges(start);
        Ok(edges
            .into_iter()
            .map(|(e, from, to)| match e {
                Edge::Line { sigma } => ("line", sigma, from, to),
                Edge::Ray { zeta } => ("ray", zeta, from, to),
            })
            .collect())
    }

    /// The real-root boundary a·kp + b·ki + c = 0 for a root at -sigma, as (a, b, c).
    fn rrb(&self, sigma: f64) -> (f64, f64, f64) {
        region::rrb_line(self.0.plant(), sigma)
    }

    /// The largest modulus among the plant's poles, zeros and 1/delay.
    fn frequency_scale(&self, py: Python<'_>) -> PyResult<f64> {
        run(py, || Ok(self.0.frequency_scale()))
    }

    /// J = sup |S(jω)| over the band (0, w1] and its frequency, per (kp[i], ki[i]),
    /// located on the grid `w` and refined; beside a delay every interval
    /// bounded (`cover`), or as a map's cells are.
    #[pyo3(signature = (band, kp, ki, cover = true))]
    fn sensitivity_peak<'py>(
        &self,
        py: Python<'py>,
        band: Band<'py>,
        kp: Array<'py>,
        ki: Array<'py>,
        cover: bool,
    ) -> PyResult<ArrayPair<'py>> {
        let (kp, ki) = gains(&kp, &ki)?;
        let (w, w1) = (slice(&band.0, "w")?, band.1);
        let (j, wp) = run(py, || {
            crate::sweep::sensitivity_peak(&self.0, (kp, ki), w, w1, cover)
        })?;
        Ok((PyArray1::from_vec(py, j), PyArray1::from_vec(py, wp)))
    }

    /// The grid kp × ki: (J, peak frequency, abscissa, admissible in the
    /// D-region), each flat and row-major over (ki, kp); the abscissa is
    /// empty unless asked for.
    fn sweep<'py>(
        &self,
        py: Python<'py>,
        band: Band<'py>,
        region: Region,
        kp: Array<'py>,
        ki: Array<'py>,
        abscissa: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let (kp, ki) = gains(&kp, &ki)?;
        let (w, w1) = (slice(&band.0, "w")?, band.1);
        let region = DRegion::new(region.0, region.1)?;
        // numpy's arrays, written in place: it asks for huge pages where
        // the kernel gives them, so a large map is not faulted in 4 KiB at
        // a time at every sweep.
        let n = kp.len() * ki.len();
        let (j, w_peak) = (PyArray1::zeros(py, n, false), PyArray1::zeros(py, n, false));
        let a = PyArray1::zeros(py, if abscissa { n } else { 0 }, false);
        let admissible = PyArray1::zeros(py, n, false);
        {
            let (mut jw, mut ww) = (j.readwrite(), w_peak.readwrite());
            let (mut aw, mut mw) = (a.readwrite(), admissible.readwrite());
            let writable = |e: numpy::AsSliceError| Error::argument("maps", e.to_string());
            let maps = crate::sweep::Maps {
                j: jw.as_slice_mut().map_err(writable)?,
                w_peak: ww.as_slice_mut().map_err(writable)?,
                abscissa: aw.as_slice_mut().map_err(writable)?,
                admissible: mw.as_slice_mut().map_err(writable)?,
            };
            run(py, || {
                crate::sweep::sweep_into(&self.0, (kp, ki), (w, w1), region, maps)
            })?;
        }
        PyTuple::new(
            py,
            [
                j.into_any(),
                w_peak.into_any(),
                a.into_any(),
                admissible.into_any(),
            ],
        )
    }

    /// Step response of the PI (kp, ki): (t, y, u) on t_k = k·h,
    /// k = 0..=steps, then (y, u) at the times `at`.
    fn step_response<'py>(
        &self,
        py: Python<'py>,
        pi: (f64, f64),
        load: bool,
        h: f64,
        steps: usize,
        at: Array<'py>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let input = if load {
            sim::Input::Load
        } else {
            sim::Input::Reference
        };
        let at = slice(&at, "t")?;
        let p = self.0.plant();
        let (r, s) = run(py, || {
            sim::step_response(p, pi.0, pi.1, input, h, steps, at)
        })?;
        PyTuple::new(
            py,
            [r.t, r.y, r.u, s.y, s.u].map(|v| PyArray1::from_vec(py, v)),
        )
    }

    /// Measures of the responses of every (kp[i], ki[i]) under `timing` =
    /// (band, horizon, steps, cap): settling_time, overshoot, rise_time, iae,
    /// load_iae, load_peak, load_recovery_time, horizon, step (float
    /// arrays) and stable (bool).
    fn time_sweep<'py>(
        &self,
        py: Python<'py>,
        kp: Array<'py>,
        ki: Array<'py>,
        timing: (f64, Option<f64>, usize, Option<f64>),
    ) -> PyResult<Bound<'py, PyTuple>> {
        let (kp, ki) = gains(&kp, &ki)?;
        let (band, horizon, steps, cap) = timing;
        let timing = timesweep::Timing {
            band,
            horizon,
            steps,
            cap,
        };
        let m = run(py, || timesweep::time_sweep(&self.0, kp, ki, timing))?;
        let column =
            |f: fn(&timesweep::Metrics) -> f64| PyArray1::from_iter(py, m.iter().map(f)).into_any();
        let mut out = vec![
            column(|m| m.settling_time),
            column(|m| m.overshoot),
            column(|m| m.rise_time),
            column(|m| m.iae),
            column(|m| m.load_iae),
            column(|m| m.load_peak),
            column(|m| m.load_recovery_time),
            column(|m| m.horizon),
            column(|m| m.step),
        ];
        out.push(PyArray1::from_iter(py, m.iter().map(|m| m.stable)).into_any());
        PyTuple::new(py, out)
    }
}

#[pymodule]
mod _native {
    #[pymodule_export]
    use super::CorePlant;

    /// Below this many points the work runs on the calling thread.
    #[pymodule_export]
    const PARALLEL_THRESHOLD: usize = crate::PARALLEL_THRESHOLD;

    /// The one place the version is written is Cargo.toml.
    #[pymodule_export]
    #[allow(non_upper_case_globals)]
    const __version__: &str = env!("CARGO_PKG_VERSION");
}
