//! The only file that knows Python: numpy arrays in and out, the
//! interpreter released around every heavy call, core errors mapped to
//! `hinfpi.errors`, and panics caught before they reach Python.
use crate::error::Error;
use crate::region::{self, DRegion, Edge, Window};
use crate::sim;
use crate::timesweep;
use crate::{DelayModel, Plant, Prepared};
use numpy::{Complex64, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// A plant's (num, den) handed back to Python.
type PolyPair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

fn py_error(py: Python<'_>, e: Error) -> PyErr {
    let (class, text) = match &e {
        Error::Plant(_) => ("PlantError", e.to_string()),
        Error::Argument { .. } => ("ArgumentError", e.to_string()),
    };
    match py.import("hinfpi.errors").and_then(|m| m.getattr(class)) {
        Ok(cls) => PyErr::from_value(
            cls.call1((text,))
                .unwrap_or_else(|err| err.into_value(py).into_bound(py).into_any()),
        ),
        Err(err) => err,
    }
}

/// Runs `f` without the interpreter, turning a panic into
/// `hinfpi.errors.InternalError` rather than a crash.
fn run<T: Send>(py: Python<'_>, f: impl FnOnce() -> crate::Result<T> + Send) -> PyResult<T> {
    match py.detach(|| catch_unwind(AssertUnwindSafe(f))) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(py_error(py, e)),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown".into());
            let err = py
                .import("hinfpi.errors")
                .and_then(|m| m.getattr("InternalError"))
                .and_then(|c| c.call1((format!("internal error in the Rust core: {what}"),)));
            Err(match err {
                Ok(v) => PyErr::from_value(v),
                Err(e) => e,
            })
        }
    }
}

fn slice<'a>(a: &'a PyReadonlyArray1<'_, f64>, name: &'static str) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|_| {
        pyo3::exceptions::PyValueError::new_err(format!(
            "{name}: must be a contiguous 1-D float64 array"
        ))
    })
}

fn plant(
    py: Python<'_>,
    num: &PyReadonlyArray1<'_, f64>,
    den: &PyReadonlyArray1<'_, f64>,
    delay: f64,
) -> PyResult<Plant> {
    Plant::new(slice(num, "num")?, slice(den, "den")?, delay).map_err(|e| py_error(py, e))
}

#[pyfunction]
fn validate_plant<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
) -> PyResult<PolyPair<'py>> {
    let p = plant(py, &num, &den, delay)?;
    Ok((
        PyArray1::from_slice(py, p.num()),
        PyArray1::from_slice(py, p.den()),
    ))
}

#[pyfunction]
fn freqresp<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    w: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
    let p = plant(py, &num, &den, delay)?;
    let w = slice(&w, "w")?;
    let g = run(py, || Ok(crate::freqresp(&p, w)))?;
    Ok(PyArray1::from_vec(py, g))
}

#[pyfunction]
fn approximate<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    method: &str,
    order: usize,
) -> PyResult<PolyPair<'py>> {
    let p = plant(py, &num, &den, delay)?;
    let a = run(py, || p.approximate(DelayModel::from_name(method, order)?))?;
    Ok((
        PyArray1::from_slice(py, a.num()),
        PyArray1::from_slice(py, a.den()),
    ))
}

#[pyfunction]
#[pyo3(signature = (num, den, delay, sigma, zeta, kp, ki))]
#[allow(clippy::too_many_arguments)]
fn contains<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    sigma: f64,
    zeta: Option<f64>,
    kp: PyReadonlyArray1<'py, f64>,
    ki: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let p = plant(py, &num, &den, delay)?;
    let (kp, ki) = (slice(&kp, "kp")?, slice(&ki, "ki")?);
    let v = run(py, || {
        crate::contains(&Prepared::new(p), DRegion::new(sigma, zeta)?, kp, ki)
    })?;
    Ok(PyArray1::from_vec(py, v))
}

#[pyfunction]
fn abscissa<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    kp: PyReadonlyArray1<'py, f64>,
    ki: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let p = plant(py, &num, &den, delay)?;
    let (kp, ki) = (slice(&kp, "kp")?, slice(&ki, "ki")?);
    let v = run(py, || crate::abscissa(&Prepared::new(p), kp, ki))?;
    Ok(PyArray1::from_vec(py, v))
}

fn edge(kind: &str, value: f64) -> crate::Result<Edge> {
    match kind {
        "line" => Ok(Edge::Line { sigma: value }),
        "ray" => Ok(Edge::Ray { zeta: value }),
        _ => Err(Error::argument(
            "edge",
            format!("must be 'line' or 'ray', got {kind:?}"),
        )),
    }
}

/// The complex-root boundary on one edge, as rows (t, kp, ki). `stop=None`
/// samples up to where the curve leaves the window for good.
#[pyfunction]
#[pyo3(signature = (num, den, delay, kind, value, start, stop, window, tol, max_points))]
#[allow(clippy::too_many_arguments)]
fn crb<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    kind: &str,
    value: f64,
    start: f64,
    stop: Option<f64>,
    window: (f64, f64, f64, f64),
    tol: f64,
    max_points: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = plant(py, &num, &den, delay)?;
    let win = Window {
        kp: (window.0, window.1),
        ki: (window.2, window.3),
    };
    let rows = run(py, || {
        let e = edge(kind, value)?;
        let stop = match stop {
            Some(t) => t,
            None => region::crb_extent(&p, e, &win).unwrap_or(1e4 * p.frequency_scale()),
        };
        region::sample_crb(&p, e, (start, stop), &win, tol, max_points)
    })?;
    let rows: Vec<Vec<f64>> = rows.iter().map(|r| r.to_vec()).collect();
    PyArray2::from_vec2(py, &rows)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
}

#[pyfunction]
fn rrb(
    py: Python<'_>,
    num: PyReadonlyArray1<'_, f64>,
    den: PyReadonlyArray1<'_, f64>,
    delay: f64,
    sigma: f64,
) -> PyResult<(f64, f64, f64)> {
    let p = plant(py, &num, &den, delay)?;
    Ok(region::rrb_line(&p, sigma))
}

#[pyfunction]
fn frequency_scale(
    py: Python<'_>,
    num: PyReadonlyArray1<'_, f64>,
    den: PyReadonlyArray1<'_, f64>,
    delay: f64,
) -> PyResult<f64> {
    let p = plant(py, &num, &den, delay)?;
    run(py, || Ok(p.frequency_scale()))
}

#[pyfunction]
#[pyo3(signature = (num, den, delay, kp, ki, w, w1))]
#[allow(clippy::too_many_arguments)]
fn sensitivity_peak<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    kp: PyReadonlyArray1<'py, f64>,
    ki: PyReadonlyArray1<'py, f64>,
    w: PyReadonlyArray1<'py, f64>,
    w1: f64,
) -> PyResult<PolyPair<'py>> {
    let p = plant(py, &num, &den, delay)?;
    let (kp, ki, w) = (slice(&kp, "kp")?, slice(&ki, "ki")?, slice(&w, "w")?);
    let (j, wp) = run(py, || {
        crate::sweep::sensitivity_peak(&Prepared::new(p), kp, ki, w, w1)
    })?;
    Ok((PyArray1::from_vec(py, j), PyArray1::from_vec(py, wp)))
}

/// The grid kp × ki: (J, peak frequency, abscissa, admissible), each flat
/// and row-major over (ki, kp).
#[pyfunction]
#[pyo3(signature = (num, den, delay, kp, ki, w, w1, sigma, zeta))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    kp: PyReadonlyArray1<'py, f64>,
    ki: PyReadonlyArray1<'py, f64>,
    w: PyReadonlyArray1<'py, f64>,
    w1: f64,
    sigma: f64,
    zeta: Option<f64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let p = plant(py, &num, &den, delay)?;
    let (kp, ki, w) = (slice(&kp, "kp")?, slice(&ki, "ki")?, slice(&w, "w")?);
    let s = run(py, || {
        crate::sweep::sweep(&Prepared::new(p), kp, ki, w, w1, DRegion::new(sigma, zeta)?)
    })?;
    PyTuple::new(
        py,
        [
            PyArray1::from_vec(py, s.j).into_any(),
            PyArray1::from_vec(py, s.w_peak).into_any(),
            PyArray1::from_vec(py, s.abscissa).into_any(),
            PyArray1::from_vec(py, s.admissible).into_any(),
        ],
    )
}

/// Step response: (t, y, u) on t_k = k·h, k = 0..=steps, then (y, u) at the times `at`.
#[pyfunction]
#[pyo3(signature = (num, den, delay, kp, ki, load, h, steps, at))]
#[allow(clippy::too_many_arguments)]
fn step_response<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    kp: f64,
    ki: f64,
    load: bool,
    h: f64,
    steps: usize,
    at: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let p = plant(py, &num, &den, delay)?;
    let input = if load {
        sim::Input::Load
    } else {
        sim::Input::Reference
    };
    let at = slice(&at, "t")?;
    let (r, s) = run(py, || sim::step_response(&p, kp, ki, input, h, steps, at))?;
    PyTuple::new(
        py,
        [
            PyArray1::from_vec(py, r.t),
            PyArray1::from_vec(py, r.y),
            PyArray1::from_vec(py, r.u),
            PyArray1::from_vec(py, s.y),
            PyArray1::from_vec(py, s.u),
        ],
    )
}

/// Measures of the responses of every (kp[i], ki[i]): settling_time,
/// overshoot, rise_time, iae, load_iae, load_peak, load_recovery_time,
/// horizon, step (float arrays) and stable (bool).
#[pyfunction]
#[pyo3(signature = (num, den, delay, kp, ki, band, horizon, steps, cap))]
#[allow(clippy::too_many_arguments)]
fn time_sweep<'py>(
    py: Python<'py>,
    num: PyReadonlyArray1<'py, f64>,
    den: PyReadonlyArray1<'py, f64>,
    delay: f64,
    kp: PyReadonlyArray1<'py, f64>,
    ki: PyReadonlyArray1<'py, f64>,
    band: f64,
    horizon: Option<f64>,
    steps: usize,
    cap: Option<f64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let p = plant(py, &num, &den, delay)?;
    let (kp, ki) = (slice(&kp, "kp")?, slice(&ki, "ki")?);
    let timing = timesweep::Timing {
        band,
        horizon,
        steps,
        cap,
    };
    let m = run(py, || {
        timesweep::time_sweep(&Prepared::new(p), kp, ki, timing)
    })?;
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

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(validate_plant, m)?)?;
    m.add_function(wrap_pyfunction!(freqresp, m)?)?;
    m.add_function(wrap_pyfunction!(approximate, m)?)?;
    m.add_function(wrap_pyfunction!(contains, m)?)?;
    m.add_function(wrap_pyfunction!(abscissa, m)?)?;
    m.add_function(wrap_pyfunction!(crb, m)?)?;
    m.add_function(wrap_pyfunction!(rrb, m)?)?;
    m.add_function(wrap_pyfunction!(frequency_scale, m)?)?;
    m.add_function(wrap_pyfunction!(sensitivity_peak, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(step_response, m)?)?;
    m.add_function(wrap_pyfunction!(time_sweep, m)?)?;
    m.add("PARALLEL_THRESHOLD", crate::PARALLEL_THRESHOLD)?;
    // The one place the version is written is Cargo.toml.
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
