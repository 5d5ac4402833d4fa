//! Closed-loop step responses of the PI loop with the exact dead time.
//!
//! Loop: e = r - y, u = kp·e + ki·∫e, y = G (u + d) with G = R(s)·e^{-τs}
//! (the load d enters at the plant input, ahead of the delay). ki = 0 is the
//! P loop: the integral is carried but never reaches u.
//!
//! Each call returns the response on its grid t_k = k·h and at requested
//! times between grid points, to the same accuracy:
//! * Without delay the loop is rational: its state equation is discretised
//!   exactly for constant inputs (matrix exponential of the augmented
//!   matrix), so samples are exact up to rounding; a requested time is
//!   reached by the exact map over its offset from the grid point before it.
//! * With a delay the plant's input is the controller's past output: RK4 on
//!   a grid whose step divides the delay. Every multiple of the delay, where
//!   the history's derivatives jump, is then a grid point, and the delayed
//!   signal is needed only inside the intervals between them, where cubic
//!   Hermite interpolation of the stored u and u' keeps fourth order; u' is
//!   taken from the side of the interval (it jumps at t = τ when the plant
//!   has relative degree 1). A requested time is reached by one RK4 step of
//!   its offset from the grid point before it. No rational model of the
//!   delay is involved.
use crate::error::{Error, Result};
use crate::plant::Plant;
use nalgebra::{DMatrix, DVector};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Input {
    /// Unit step of the reference r.
    Reference,
    /// Unit step of the load d at the plant input.
    Load,
}

#[derive(Debug, Clone, Default)]
pub struct Response {
    pub t: Vec<f64>,
    pub y: Vec<f64>,
    pub u: Vec<f64>,
}

impl Response {
    fn push(&mut self, t: f64, y: f64, u: f64) {
        self.t.push(t);
        self.y.push(y);
        self.u.push(u);
    }
}

/// Controllable canonical realisation of num/den: (A, B, C, D).
pub(crate) fn realise(plant: &Plant) -> (DMatrix<f64>, DVector<f64>, DVector<f64>, f64) {
    let den: Vec<f64> = plant.den().iter().map(|c| c / plant.den()[0]).collect();
    let n = den.len() - 1;
    let mut num = vec![0.0; n + 1 - plant.num().len()];
    num.extend(plant.num().iter().map(|c| c / plant.den()[0]));
    let d = num[0];
    let mut a = DMatrix::zeros(n, n);
    for j in 0..n {
        a[(0, j)] = -den[j + 1];
    }
    for i in 1..n {
        a[(i, i - 1)] = 1.0;
    }
    let mut b = DVector::zeros(n);
    if n > 0 {
        b[0] = 1.0;
    }
    let c = DVector::from_iterator(n, (0..n).map(|j| num[j + 1] - d * den[j + 1]));
    (a, b, c, d)
}

/// Step response on the grid t_k = k·h, k = 0..=steps (with a delay, h must
/// divide it), and at the increasing times `at` within that grid's span.
/// Returns (on the grid, at `at`).
pub fn step_response(
    plant: &Plant,
    kp: f64,
    ki: f64,
    input: Input,
    h: f64,
    steps: usize,
    at: &[f64],
) -> Result<(Response, Response)> {
    if !(h.is_finite() && h > 0.0) {
        return Err(Error::argument(
            "t",
            format!("step must be finite and > 0, got {h}"),
        ));
    }
    if steps == 0 || steps > 50_000_000 {
        return Err(Error::argument(
            "t",
            format!("needs 1 to 5e7 steps, got {steps}"),
        ));
    }
    if !(kp.is_finite() && ki.is_finite()) {
        return Err(Error::argument("kp, ki", "must be finite"));
    }
    // The caller rounds the number of steps with a slack of 1e-9 of a step.
    let end = steps as f64 * h + 1e-9 * h;
    if at.iter().any(|t| !(*t >= 0.0 && *t <= end)) || at.windows(2).any(|w| w[1] < w[0]) {
        return Err(Error::argument(
            "t",
            format!("times must increase within [0, {}]", steps as f64 * h),
        ));
    }
    if plant.has_delay() {
        let lag = plant.delay() / h;
        if (lag - lag.round()).abs() > 1e-9 * lag.max(1.0) || lag.round() < 1.0 {
            return Err(Error::argument(
                "t",
                format!("the step {h} must divide the delay {}", plant.delay()),
            ));
        }
        let lp = DelayLoop::new(plant, kp, ki, input, h, lag.round() as usize);
        Ok(lp.run(steps, at))
    } else {
        Ok(rational(plant, kp, ki, input, h, steps, at))
    }
}

/// (r, d) for an input.
fn levels(input: Input) -> (f64, f64) {
    match input {
        Input::Reference => (1.0, 0.0),
        Input::Load => (0.0, 1.0),
    }
}

/// The delay-free loop as X' = M X, X = [x; z; 1] (the last state is the
/// constant 1 that carries the input), with y and u as rows on X.
pub(crate) fn closed_loop(
    plant: &Plant,
    kp: f64,
    ki: f64,
    input: Input,
) -> (DMatrix<f64>, DVector<f64>, DVector<f64>) {
    let (a, b, c, d) = realise(plant);
    let n = a.nrows();
    let (r, dist) = levels(input);
    // y = c·x + d·(u + dist), u = kp (r - y) + ki z  =>  solve for y.
    let g = 1.0 / (1.0 + d * kp);
    let mut oy = DVector::zeros(n + 2);
    for j in 0..n {
        oy[j] = g * c[j];
    }
    oy[n] = g * d * ki;
    oy[n + 1] = g * d * (kp * r + dist);
    let mut ou = &oy * -kp;
    ou[n] += ki;
    ou[n + 1] += kp * r;
    let mut m = DMatrix::zeros(n + 2, n + 2);
    // Rows of the state equation, using y = g (c x + d ki z + d (kp r + dist)).
    for i in 0..n {
        for j in 0..n {
            m[(i, j)] = a[(i, j)] - b[i] * kp * g * c[j];
        }
        m[(i, n)] = b[i] * ki * (1.0 - kp * g * d);
        m[(i, n + 1)] = b[i] * (kp * r * (1.0 - kp * g * d) + dist * (1.0 - kp * g * d));
    }
    for j in 0..n {
        m[(n, j)] = -g * c[j];
    }
    m[(n, n)] = -g * d * ki;
    m[(n, n + 1)] = r - g * d * (kp * r + dist);
    (m, oy, ou)
}

fn rational(
    plant: &Plant,
    kp: f64,
    ki: f64,
    input: Input,
    h: f64,
    steps: usize,
    at: &[f64],
) -> (Response, Response) {
    let (m, oy, ou) = closed_loop(plant, kp, ki, input);
    let record = |out: &mut Response, t: f64, x: &DVector<f64>| out.push(t, oy.dot(x), ou.dot(x));
    // One matrix exponential gives the exact step-invariant map.
    let phi = (&m * h).exp();
    let n = m.nrows() - 2;
    let mut x = DVector::zeros(n + 2);
    x[n + 1] = 1.0;
    let (mut grid, mut samples) = (Response::default(), Response::default());
    let mut next = at.iter().copied().peekable();
    for k in 0..=steps {
        let tk = k as f64 * h;
        record(&mut grid, tk, &x);
        // Requested times up to the next grid point, exactly from this one.
        while let Some(t) = next.next_if(|&t| k == steps || t < (k + 1) as f64 * h) {
            record(&mut samples, t, &((&m * (t - tk)).exp() * &x));
        }
        if k < steps {
            x = &phi * &x;
        }
    }
    (grid, samples)
}

/// Cubic Hermite interpolant at θ ∈ [0, 1] of an interval with end values
/// v0, v1 and end slopes s0, s1 (per unit θ).
fn hermite(v0: f64, s0: f64, v1: f64, s1: f64, theta: f64) -> f64 {
    let e = 1.0 - theta;
    v0 * (1.0 + 2.0 * theta) * e * e + s0 * theta * e * e + v1 * theta * theta * (3.0 - 2.0 * theta)
        - s1 * theta * theta * e
}

/// The plant's undelayed input v = u + d at the grid points: value and right
/// derivative, and the left derivative at t = τ, the only point where v'
/// jumps (with w, through y' = c·(A x + B w)).
struct History {
    v: Vec<f64>,
    dv: Vec<f64>,
    dv_kink: f64,
}

/// The delay loop: x' = A x + B w, w(t) = v(t - τ), y = c·x, z' = r - y.
struct DelayLoop {
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: DVector<f64>,
    kp: f64,
    ki: f64,
    r: f64,
    dist: f64,
    h: f64,
    lag: usize,
}

impl DelayLoop {
    fn new(plant: &Plant, kp: f64, ki: f64, input: Input, h: f64, lag: usize) -> Self {
        // Strictly proper here (a biproper plant with a delay is refused): y = c·x.
        let (a, b, c, _) = realise(plant);
        let (r, dist) = levels(input);
        DelayLoop {
            a,
            b,
            c,
            kp,
            ki,
            r,
            dist,
            h,
            lag,
        }
    }

    /// w(t_k + θh) for θ ∈ [0, 1]: the right limit at θ = 0, the left at θ = 1.
    fn delayed(&self, hist: &History, k: usize, theta: f64) -> f64 {
        // Before the step all was at rest, up to and including the left limit at 0.
        let Some(j) = k.checked_sub(self.lag) else {
            return 0.0;
        };
        if theta == 0.0 {
            return hist.v[j];
        }
        let d1 = if j + 1 == self.lag {
            hist.dv_kink
        } else {
            hist.dv[j + 1]
        };
        hermite(
            hist.v[j],
            self.h * hist.dv[j],
            hist.v[j + 1],
            self.h * d1,
            theta,
        )
    }

    /// One RK4 step of length `dt` <= h from the grid point k.
    fn advance(
        &self,
        hist: &History,
        k: usize,
        x: &DVector<f64>,
        z: f64,
        dt: f64,
    ) -> (DVector<f64>, f64) {
        let theta = dt / self.h;
        let f = |x: &DVector<f64>, w: f64| (&self.a * x + &self.b * w, self.r - self.c.dot(x));
        let (w0, wm, w1) = (
            self.delayed(hist, k, 0.0),
            self.delayed(hist, k, theta / 2.0),
            self.delayed(hist, k, theta),
        );
        // z enters only the controller's output, which the plant sees delayed.
        let (k1, l1) = f(x, w0);
        let (k2, l2) = f(&(x + &k1 * (dt / 2.0)), wm);
        let (k3, l3) = f(&(x + &k2 * (dt / 2.0)), wm);
        let (k4, l4) = f(&(x + &k3 * dt), w1);
        (
            x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0),
            z + (l1 + 2.0 * l2 + 2.0 * l3 + l4) * dt / 6.0,
        )
    }

    fn run(&self, steps: usize, at: &[f64]) -> (Response, Response) {
        let (kp, ki, r, h) = (self.kp, self.ki, self.r, self.h);
        let mut hist = History {
            v: Vec::with_capacity(steps + 1),
            dv: Vec::with_capacity(steps + 1),
            dv_kink: 0.0,
        };
        let mut x = DVector::zeros(self.a.nrows());
        let mut z = 0.0;
        let (mut grid, mut samples) = (Response::default(), Response::default());
        let mut next = at.iter().copied().peekable();
        for k in 0..=steps {
            let tk = k as f64 * h;
            let y = self.c.dot(&x);
            let u = kp * (r - y) + ki * z;
            // u' = -kp y' + ki (r - y), y' = c·(A x + B w).
            let slope = |w: f64| -kp * self.c.dot(&(&self.a * &x + &self.b * w)) + ki * (r - y);
            hist.v.push(u + self.dist);
            hist.dv.push(slope(self.delayed(&hist, k, 0.0)));
            if k == self.lag {
                // Just before τ the plant still sees the rest before the step.
                hist.dv_kink = slope(0.0);
            }
            grid.push(tk, y, u);
            // Requested times up to the next grid point, by a partial step from this one.
            while let Some(t) = next.next_if(|&t| k == steps || t < (k + 1) as f64 * h) {
                let (xs, zs) = self.advance(&hist, k, &x, z, t - tk);
                let ys = self.c.dot(&xs);
                samples.push(t, ys, kp * (r - ys) + ki * zs);
            }
            if k < steps {
                (x, z) = self.advance(&hist, k, &x, z, h);
            }
        }
        (grid, samples)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_loop_has_the_closed_form_response() {
        // G = 1/(s+1), P control kp = 1 (ki = 0): y = 0.5 (1 - e^{-2t}), also between grid points.
        let p = Plant::new(&[1.0], &[1.0, 1.0], 0.0).unwrap();
        let at = [0.0, 0.0037, 0.5, 1.23456, 2.999];
        let (r, s) = step_response(&p, 1.0, 0.0, Input::Reference, 0.01, 300, &at).unwrap();
        assert_eq!(s.t, at);
        for (t, y) in r.t.iter().zip(&r.y).chain(s.t.iter().zip(&s.y)) {
            assert!((y - 0.5 * (1.0 - (-2.0 * t).exp())).abs() < 1e-12);
        }
    }

    #[test]
    fn delay_only_postpones_an_open_loop_like_response() {
        // ki = kp = 0: the load step reaches y after the delay as the plant's own step.
        let p = Plant::new(&[1.0], &[1.0, 1.0], 0.5).unwrap();
        let at = [0.2, 0.5, 0.5001, 0.777, 2.9999];
        let (r, s) = step_response(&p, 0.0, 0.0, Input::Load, 0.01, 300, &at).unwrap();
        for (t, y) in r.t.iter().zip(&r.y).chain(s.t.iter().zip(&s.y)) {
            let want = if *t < 0.5 {
                0.0
            } else {
                1.0 - (-(t - 0.5)).exp()
            };
            assert!((y - want).abs() < 1e-9, "{t} {y} {want}");
        }
    }

    /// G = e^{-τs}/(s+1) under P control kp, reference step, by the method of
    /// steps on [0, 3τ). y' jumps at τ (relative degree 1), so the history's
    /// derivative jumps at τ and the delayed input's at 2τ.
    fn fopdt_p_loop(kp: f64, tau: f64, t: f64) -> f64 {
        let y2 = kp * (1.0 - (-tau).exp());
        if t < tau {
            0.0
        } else if t < 2.0 * tau {
            kp * (1.0 - (-(t - tau)).exp())
        } else {
            let s = t - 2.0 * tau;
            kp - kp * kp + (y2 - kp + kp * kp + kp * kp * s) * (-s).exp()
        }
    }

    /// Largest error against the method of steps on [0, 3τ), on the grid and
    /// at the times `at`.
    fn fopdt_error(kp: f64, tau: f64, h: f64, at: &[f64]) -> (f64, f64) {
        let p = Plant::new(&[1.0], &[1.0, 1.0], tau).unwrap();
        let steps = (3.0 * tau / h).round() as usize - 1;
        let (r, s) = step_response(&p, kp, 0.0, Input::Reference, h, steps, at).unwrap();
        let err = |out: &Response| {
            out.t
                .iter()
                .zip(&out.y)
                .map(|(t, y)| (y - fopdt_p_loop(kp, tau, *t)).abs())
                .fold(0.0, f64::max)
        };
        (err(&r), err(&s))
    }

    #[test]
    fn fourth_order_across_the_kinks_of_the_history() {
        let (kp, tau) = (0.8, 1.0);
        let at: Vec<f64> = (0..97).map(|i| 0.0299 * i as f64).collect();
        let coarse = fopdt_error(kp, tau, tau / 10.0, &at);
        let fine = fopdt_error(kp, tau, tau / 20.0, &at);
        // Second order (ratio 4) if the left derivative at τ were lost.
        for (c, f) in [(coarse.0, fine.0), (coarse.1, fine.1)] {
            assert!(c / f > 13.0 && c / f < 20.0, "{c:e} {f:e}");
        }
        assert!(coarse.0 < 1e-6 && coarse.1 < 1e-6, "{coarse:?}");
    }

    #[test]
    fn pi_loops_converge_at_fourth_order() {
        // The CSTR (relative degree 2) and a first-order lag (degree 1), against a solve 16 times finer.
        let cases = [
            (
                Plant::new(&[1.308], &[13.515 * 6.241, 13.515 + 6.241, 1.0], 4.896).unwrap(),
                0.6,
                0.04,
            ),
            (Plant::new(&[1.0], &[2.0, 1.0], 1.0).unwrap(), 0.5, 0.3),
        ];
        for (p, kp, ki) in cases {
            let span = 12.0 * p.delay();
            let solve = |h: f64| {
                let steps = (span / h).round() as usize;
                step_response(&p, kp, ki, Input::Reference, h, steps, &[])
                    .unwrap()
                    .0
                    .y
            };
            let base = p.delay() / 8.0;
            let reference = solve(base / 16.0);
            let errors: Vec<f64> = (0..3)
                .map(|i| {
                    let y = solve(base / f64::from(1 << i));
                    let stride = 16 >> i;
                    y.iter()
                        .enumerate()
                        .map(|(k, v)| (v - reference[k * stride]).abs())
                        .fold(0.0, f64::max)
                })
                .collect();
            for w in errors.windows(2) {
                let ratio = w[0] / w[1];
                assert!(ratio > 13.0 && ratio < 20.0, "{errors:?}");
            }
        }
    }

    #[test]
    fn requested_times_are_checked() {
        let p = Plant::new(&[1.0], &[1.0, 1.0], 0.5).unwrap();
        assert!(step_response(&p, 1.0, 0.1, Input::Reference, 0.3, 10, &[]).is_err());
        for at in [&[0.5, 0.4][..], &[-0.1], &[1.01], &[f64::NAN]] {
            assert!(step_response(&p, 1.0, 0.1, Input::Reference, 0.01, 100, at).is_err());
        }
    }
}
