//! Time-domain maps: every controller of a (kp, ki) grid simulated with the
//! exact dead time, and what its responses measure.
//!
//! One simulation per controller gives both responses. The load response
//! y_d = G S d is simulated; the reference response follows from it,
//! y_r = C y_d = kp·y_d + ki·∫y_d, and the integral is the controller's own
//! state. With a delay the plant's transition over one step is exact and
//! shared by every controller: the delayed input on a step is the cubic
//! Hermite interpolant of the stored controller output and its slope, so
//! x_{k+1} = Φ x_k + Σ Γ_i q_i with q = (v_j, v'_j, v_{j+1}, v'_{j+1}),
//! fourth order as in `sim`, a few dozen flops per step. Without a delay the
//! loop is rational and each controller is discretised exactly once.
use crate::error::{Error, Result};
use crate::plant::Plant;
use crate::sim::{closed_loop, realise, Input};
use crate::sweep::Stability;
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64 as C;
use rayon::prelude::*;

/// Most steps one controller is simulated for: past it, a controller that
/// has not settled is reported as not settled within its horizon.
pub const MAX_STEPS: usize = 2_000_000;

/// What one controller's responses measure (see `python/hinfpi/timesweep.py`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    pub settling_time: f64,
    pub overshoot: f64,
    pub rise_time: f64,
    pub iae: f64,
    pub load_iae: f64,
    pub load_peak: f64,
    pub load_recovery_time: f64,
    /// The simulated span and its step (0 and NaN for an unstable loop,
    /// which is not simulated).
    pub horizon: f64,
    pub step: f64,
    pub stable: bool,
}

impl Default for Metrics {
    /// An unstable loop: nothing settles, every cost is infinite.
    fn default() -> Self {
        let inf = f64::INFINITY;
        Metrics {
            settling_time: inf,
            overshoot: inf,
            rise_time: f64::NAN,
            iae: inf,
            load_iae: inf,
            load_peak: inf,
            load_recovery_time: inf,
            horizon: 0.0,
            step: f64::NAN,
            stable: false,
        }
    }
}

/// How long each controller is simulated, and with which step.
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    /// Relative band of the settling and recovery times.
    pub band: f64,
    /// A common horizon, or None: each stable controller's own
    /// `delay + ln(50/band)/|abscissa|`, the time its slowest mode takes
    /// to fall to band/50.
    pub horizon: Option<f64>,
    /// Steps over each horizon, at least.
    pub steps: usize,
    /// The longest own horizon simulated (None: no bound but MAX_STEPS).
    pub cap: Option<f64>,
}

/// A cubic on [t0, t0 + h] from end values and end slopes.
#[derive(Debug, Clone, Copy, Default)]
struct Seg {
    t0: f64,
    h: f64,
    y0: f64,
    d0: f64,
    y1: f64,
    d1: f64,
}

impl Seg {
    fn at(&self, theta: f64) -> f64 {
        let e = 1.0 - theta;
        let (s0, s1) = (self.h * self.d0, self.h * self.d1);
        self.y0 * (1.0 + 2.0 * theta) * e * e
            + s0 * theta * e * e
            + self.y1 * theta * theta * (3.0 - 2.0 * theta)
            - s1 * theta * theta * e
    }

    /// The time in (θ0·h, h) after t0 where g(y) changes sign (it has one
    /// sign at θ0, the other at the end): bisection on the cubic, to rounding.
    fn crossing(&self, theta0: f64, g: impl Fn(f64) -> f64) -> f64 {
        let (mut lo, mut hi) = (theta0, 1.0);
        let positive = g(self.at(theta0)) > 0.0;
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if (g(self.at(mid)) > 0.0) == positive {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        self.t0 + 0.5 * (lo + hi) * self.h
    }

    fn negated(&self) -> Seg {
        Seg {
            y0: -self.y0,
            d0: -self.d0,
            y1: -self.y1,
            d1: -self.d1,
            ..*self
        }
    }

    /// The cubic of y - f.
    fn shifted(&self, f: f64) -> Seg {
        Seg {
            y0: self.y0 - f,
            y1: self.y1 - f,
            ..*self
        }
    }

    /// Largest value of the cubic on the step, and where (θ).
    fn argmax(&self) -> (f64, f64) {
        let (s0, s1) = (self.h * self.d0, self.h * self.d1);
        // p'(θ) = a θ² + b θ + c.
        let a = 6.0 * (self.y0 - self.y1) + 3.0 * (s0 + s1);
        let b = -6.0 * (self.y0 - self.y1) - 4.0 * s0 - 2.0 * s1;
        let c = s0;
        let mut best = if self.y0 >= self.y1 {
            (0.0, self.y0)
        } else {
            (1.0, self.y1)
        };
        let mut try_at = |th: f64| {
            if th > 0.0 && th < 1.0 && self.at(th) > best.1 {
                best = (th, self.at(th));
            }
        };
        if a.abs() < 1e-300 {
            if b != 0.0 {
                try_at(-c / b);
            }
        } else {
            let disc = b * b - 4.0 * a * c;
            if disc >= 0.0 {
                let r = disc.sqrt();
                try_at((-b + r) / (2.0 * a));
                try_at((-b - r) / (2.0 * a));
            }
        }
        best
    }

    fn max(&self) -> f64 {
        self.argmax().1
    }

    /// ∫|y| over the step: exact for the cubic without a sign change
    /// (trapezoid plus the end-slope correction), split at the linear
    /// zero otherwise.
    fn abs_integral(&self) -> f64 {
        if self.y0 * self.y1 >= 0.0 {
            let i =
                self.h * (self.y0 + self.y1) / 2.0 + self.h * self.h * (self.d0 - self.d1) / 12.0;
            i.abs()
        } else {
            let (a, b) = (self.y0.abs(), self.y1.abs());
            self.h * (a * a + b * b) / (2.0 * (a + b))
        }
    }
}

/// One sample of the load response: y_d, its slopes just after and just
/// before the sample time, and ∫y_d.
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    y: f64,
    right: f64,
    left: f64,
    integral: f64,
}

/// The largest sample of a signal and the steps on either side of it.
#[derive(Debug, Clone, Copy)]
struct Extreme {
    value: f64,
    at: usize,
    sides: [Option<Seg>; 2],
}

impl Extreme {
    fn new() -> Self {
        Extreme {
            value: f64::NEG_INFINITY,
            at: 0,
            sides: [None; 2],
        }
    }

    /// The step `s` from sample k - 1 to sample k.
    fn step(&mut self, k: usize, s: &Seg) {
        if k == 1 && s.y0 > self.value {
            *self = Extreme {
                value: s.y0,
                at: 0,
                sides: [None; 2],
            };
        }
        if k == self.at + 1 {
            self.sides[1] = Some(*s);
        }
        if s.y1 > self.value {
            *self = Extreme {
                value: s.y1,
                at: k,
                sides: [Some(*s), None],
            };
        }
    }

    /// The largest value, refined between samples on the cubics.
    fn refined(&self) -> f64 {
        self.sides
            .iter()
            .flatten()
            .map(Seg::max)
            .fold(self.value, f64::max)
    }
}

/// A signal's measures, taken step by step.
#[derive(Debug, Clone, Copy)]
struct Tracker {
    /// Final value and band half-width (None: `band` times the running
    /// peak of |y|, the load's recovery).
    fin: f64,
    lim: Option<f64>,
    band: f64,
    peak: f64,
    hi: Extreme,
    lo: Extreme,
    /// The step of the last exit from the band, and where in it the
    /// signal was last out (0, or an extremum between in-band samples).
    out_seg: Option<(Seg, f64)>,
    out_at_end: bool,
    abs_err: f64,
    rise: [f64; 2],
}

impl Tracker {
    fn new(fin: f64, lim: Option<f64>, band: f64) -> Self {
        Tracker {
            fin,
            lim,
            band,
            peak: 0.0,
            hi: Extreme::new(),
            lo: Extreme::new(),
            out_seg: None,
            out_at_end: false,
            abs_err: 0.0,
            rise: [f64::NAN; 2],
        }
    }

    fn limit(&self) -> f64 {
        self.lim.unwrap_or(self.band * self.peak)
    }

    /// The step `s` from sample k - 1 to sample k; `levels` are the rise
    /// time's (10 % and 90 %), `two_sided` tracks the minimum as well (for
    /// the peak of |y|).
    #[inline]
    fn step(&mut self, k: usize, s: &Seg, levels: Option<[f64; 2]>, two_sided: bool) {
        let fin = self.fin;
        if k == 1 {
            self.peak = s.y0.abs();
            self.out_at_end = (s.y0 - fin).abs() > self.limit();
        }
        self.hi.step(k, s);
        if two_sided {
            self.lo.step(k, &s.negated());
        }
        // With a running limit, an exit before a new peak is superseded: the
        // peak itself lies out of the band, so the last exit comes after it.
        self.peak = self.peak.max(s.y1.abs());
        let lim = self.limit();
        let out1 = (s.y1 - fin).abs() > lim;
        if !out1 {
            if self.out_at_end {
                self.out_seg = Some((*s, 0.0));
            } else if s.d0 * s.d1 < 0.0 {
                // Both samples in the band: a peak between them may not be.
                let dev = s.shifted(fin);
                let (theta, v) = if s.d0 > 0.0 {
                    dev.argmax()
                } else {
                    dev.negated().argmax()
                };
                if v > lim {
                    self.out_seg = Some((*s, theta));
                }
            }
        }
        self.out_at_end = out1;
        self.abs_err += s.shifted(fin).abs_integral();
        if let Some(lv) = levels {
            if self.rise[1].is_nan() && s.y1 >= lv[0] {
                for (r, level) in self.rise.iter_mut().zip(lv) {
                    if r.is_nan() && s.y1 >= level {
                        *r = if s.y0 >= level {
                            s.t0
                        } else {
                            s.crossing(0.0, |y| y - level)
                        };
                    }
                }
            }
        }
    }

    /// Last exit from the band: 0 if never out, inf if out at the end.
    fn last_exit(&self) -> f64 {
        if self.out_at_end {
            return f64::INFINITY;
        }
        // A running limit ends at the peak refined between samples.
        let lim = self.lim.unwrap_or(self.band * self.refined_peak());
        let fin = self.fin;
        match self.out_seg {
            None => 0.0,
            Some((s, theta)) => s.crossing(theta, |y| (y - fin).abs() - lim),
        }
    }

    /// max |y|, refined between samples.
    fn refined_peak(&self) -> f64 {
        self.hi.refined().max(self.lo.refined())
    }
}

/// The shared one-step maps of the plant with a delayed, cubic input.
struct DelayStep {
    n: usize,
    phi: Vec<f64>,
    /// Γ for (v0, s0, v1, s1), each of length n.
    gam: [Vec<f64>; 4],
    /// ∫ y dt over the step: row on x, and on (v0, s0, v1, s1).
    int_x: Vec<f64>,
    int_q: [f64; 4],
    c: Vec<f64>,
    ca: Vec<f64>,
    cb: f64,
    lag: usize,
}

impl DelayStep {
    fn new(plant: &Plant, h: f64, lag: usize) -> Self {
        // Strictly proper with a delay (a biproper one is refused by Plant).
        let (a, b, c, _) = realise(plant);
        let n = a.nrows();
        // [x; ∫y; η0..η3]' with w = η0 and η_m' = η_{m+1}: the input is
        // the polynomial Σ a_m t^m/m!, and exp gives x(h), ∫y on it.
        let size = n + 5;
        let mut m = DMatrix::zeros(size, size);
        for i in 0..n {
            for j in 0..n {
                m[(i, j)] = a[(i, j)];
            }
            m[(i, n + 1)] = b[i];
            m[(n, i)] = c[i];
        }
        for k in 0..3 {
            m[(n + 1 + k, n + 2 + k)] = 1.0;
        }
        let e = (m * h).exp();
        // Hermite (v0, s0, v1, s1) -> monomial coefficients (a0..a3).
        let (h2, h3) = (h * h, h * h * h);
        let basis = [
            [1.0, 0.0, -6.0 / h2, 12.0 / h3],
            [0.0, 1.0, -4.0 / h, 6.0 / h2],
            [0.0, 0.0, 6.0 / h2, -12.0 / h3],
            [0.0, 0.0, -2.0 / h, 6.0 / h2],
        ];
        let col = |row: usize, q: usize| -> f64 {
            (0..4).map(|k| basis[q][k] * e[(row, n + 1 + k)]).sum()
        };
        let gam = std::array::from_fn(|q| (0..n).map(|i| col(i, q)).collect());
        let int_q = std::array::from_fn(|q| col(n, q));
        let ca: Vec<f64> = (0..n)
            .map(|j| (0..n).map(|i| c[i] * a[(i, j)]).sum())
            .collect();
        DelayStep {
            n,
            phi: (0..n * n).map(|k| e[(k / n, k % n)]).collect(),
            gam,
            int_x: (0..n).map(|j| e[(n, j)]).collect(),
            int_q,
            cb: c.dot(&b),
            c: c.iter().copied().collect(),
            ca,
            lag,
        }
    }
}

/// One thread's scratch: state, the controller output's history, and the
/// plant's step maps by steps per delay.
#[derive(Default)]
struct Scratch {
    x: Vec<f64>,
    nx: Vec<f64>,
    v: Vec<f64>,
    dv: Vec<f64>,
    maps: Vec<(usize, DelayStep)>,
}

/// One controller's load response (d = 1 at the plant input, r = 0) with
/// the delay, fed sample by sample to `visit`.
fn run_delay(
    st: &DelayStep,
    kp: f64,
    ki: f64,
    steps: usize,
    sc: &mut Scratch,
    mut visit: impl FnMut(usize, Sample),
) {
    let (n, lag) = (st.n, st.lag);
    let ring = lag + 1;
    sc.x.clear();
    sc.x.resize(n, 0.0);
    sc.nx.resize(n, 0.0);
    sc.v.clear();
    sc.v.resize(ring, 0.0);
    sc.dv.clear();
    sc.dv.resize(ring, 0.0);
    let mut zeta = 0.0; // ∫y; the controller's integral state is -zeta.
    let mut dv_kink = 0.0;
    let mut w_left = 0.0;
    let dot = |r: &[f64], x: &[f64]| r.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
    let wrap = |i: usize| if i >= ring { i - ring } else { i };
    // Ring slots of t_k, t_{k-lag} and t_{k-lag+1} (ring = lag + 1), kept
    // without a division per step.
    let mut now = 0;
    for k in 0..=steps {
        let (old, next) = (wrap(now + 1), wrap(now + 2));
        let y = dot(&st.c, &sc.x);
        let cax = dot(&st.ca, &sc.x);
        // The plant sees v(t - τ): rest before the step, v(0+) from t = τ on.
        let w0 = if k >= lag { sc.v[old] } else { 0.0 };
        let right = cax + st.cb * w0;
        let left = cax + st.cb * w_left;
        // u = -kp y + ki z, z = -ζ; v = u + d; v' = -kp y' - ki y.
        sc.v[now] = -kp * y - ki * zeta + 1.0;
        sc.dv[now] = -kp * right - ki * y;
        if k == lag {
            // v' just before τ, where the plant still saw rest.
            dv_kink = -kp * left - ki * y;
        }
        visit(
            k,
            Sample {
                y,
                right,
                left,
                integral: zeta,
            },
        );
        if k == steps {
            break;
        }
        let q = if k >= lag {
            let s1 = if k + 1 == 2 * lag {
                dv_kink
            } else {
                sc.dv[next]
            };
            [sc.v[old], sc.dv[old], sc.v[next], s1]
        } else {
            [0.0; 4]
        };
        w_left = q[2];
        for i in 0..n {
            let row = &st.phi[i * n..(i + 1) * n];
            // The input's part does not wait for x: off the critical path.
            let input = (st.gam[0][i] * q[0] + st.gam[1][i] * q[1])
                + (st.gam[2][i] * q[2] + st.gam[3][i] * q[3]);
            sc.nx[i] = dot(row, &sc.x) + input;
        }
        zeta += dot(&st.int_x, &sc.x) + dot(&st.int_q, &q);
        std::mem::swap(&mut sc.x, &mut sc.nx);
        now = wrap(now + 1);
    }
}

/// One controller's load response without a delay: the closed loop
/// discretised exactly.
fn run_rational(
    plant: &Plant,
    kp: f64,
    ki: f64,
    h: f64,
    steps: usize,
    mut visit: impl FnMut(usize, Sample),
) {
    // X = [x; z; 1]; y = oy·X, X' = M X.
    let (m, oy, _) = closed_loop(plant, kp, ki, Input::Load);
    let n = m.nrows() - 2;
    let phi = (&m * h).exp();
    let slope = m.transpose() * &oy;
    let mut x = DVector::zeros(n + 2);
    x[n + 1] = 1.0;
    for k in 0..=steps {
        let y = oy.dot(&x);
        let d = slope.dot(&x);
        // z' = r - y with r = 0: ∫y = -z.
        visit(
            k,
            Sample {
                y,
                right: d,
                left: d,
                integral: -x[n],
            },
        );
        if k < steps {
            x = &phi * &x;
        }
    }
}

/// `lim y(t)` of the stable loop for each input (see `final_value` in Python).
fn final_values(plant: &Plant, kp: f64, ki: f64) -> (f64, f64) {
    let (cn0, cd0) = if ki != 0.0 { (ki, 0.0) } else { (kp, 1.0) };
    let n0 = *plant.num().last().unwrap();
    let d0 = *plant.den().last().unwrap();
    let char0 = cd0 * d0 + cn0 * n0;
    if char0 == 0.0 {
        return (f64::NAN, f64::NAN);
    }
    (cn0 * n0 / char0, cd0 * n0 / char0)
}

/// The simulator of one plant's loops.
struct Simulator<'a> {
    plant: &'a Plant,
    band: f64,
}

impl Simulator<'_> {
    /// The load response over `steps` steps of `h` (with a delay, h divides it).
    fn run(
        &self,
        kp: f64,
        ki: f64,
        (h, steps): (f64, usize),
        sc: &mut Scratch,
        visit: impl FnMut(usize, Sample),
    ) {
        if !self.plant.has_delay() {
            return run_rational(self.plant, kp, ki, h, steps, visit);
        }
        let lag = (self.plant.delay() / h).round() as usize;
        let at = match sc.maps.iter().position(|(m, _)| *m == lag) {
            Some(at) => at,
            None => {
                sc.maps.push((lag, DelayStep::new(self.plant, h, lag)));
                sc.maps.len() - 1
            }
        };
        // The map leaves the cache while it runs: the history needs `sc` too.
        let (m, st) = sc.maps.swap_remove(at);
        run_delay(&st, kp, ki, steps, sc, visit);
        sc.maps.push((m, st));
    }

    /// Both responses' measures, simulated over `steps` steps of `h`.
    fn measure(&self, kp: f64, ki: f64, (h, steps): (f64, usize), sc: &mut Scratch) -> Metrics {
        let band = self.band;
        let (fr, fd) = final_values(self.plant, kp, ki);
        // The reference is measured relative to its final value, as in
        // `step_response`; without a nonzero one there is nothing to settle to.
        let settles = fr.is_finite() && fr != 0.0;
        let scale = if settles { 1.0 / fr } else { 0.0 };
        let mut rt = Tracker::new(1.0, Some(band), band);
        // The load's band follows its peak. With a nonzero final value (P
        // control) the peak's exit rule does not hold: a second pass.
        let fd0 = if fd.is_finite() { fd } else { 0.0 };
        let mut lt = Tracker::new(fd0, None, band);
        let seg = |k: usize, a: (f64, f64), b: (f64, f64)| Seg {
            t0: (k - 1) as f64 * h,
            h,
            y0: a.0,
            d0: a.1,
            y1: b.0,
            d1: b.1,
        };
        let mut prev: Option<(Sample, f64)> = None;
        self.run(kp, ki, (h, steps), sc, |k, s| {
            // y_r = kp y_d + ki ∫y_d, y_r' = kp y_d' + ki y_d.
            let yr = scale * (kp * s.y + ki * s.integral);
            if let Some((p, pr)) = prev {
                let r0 = scale * (kp * p.right + ki * p.y);
                let r1 = scale * (kp * s.left + ki * s.y);
                rt.step(k, &seg(k, (pr, r0), (yr, r1)), Some([0.1, 0.9]), false);
                lt.step(k, &seg(k, (p.y, p.right), (s.y, s.left)), None, true);
            }
            prev = Some((s, yr));
        });
        if fd0 != 0.0 {
            let mut again = Tracker::new(fd0, Some(band * lt.peak), band);
            let mut prev: Option<Sample> = None;
            self.run(kp, ki, (h, steps), sc, |k, s| {
                if let Some(p) = prev {
                    again.step(k, &seg(k, (p.y, p.right), (s.y, s.left)), None, true);
                }
                prev = Some(s);
            });
            lt = again;
        }
        let inf = f64::INFINITY;
        let (settling_time, overshoot, rise_time) = if settles {
            (
                rt.last_exit(),
                (rt.hi.refined() - 1.0).max(0.0) * 100.0,
                rt.rise[1] - rt.rise[0],
            )
        } else {
            (inf, f64::NAN, f64::NAN)
        };
        Metrics {
            settling_time,
            overshoot,
            rise_time,
            // The errors settle to 0 only under integral action.
            iae: if fr == 1.0 { rt.abs_err } else { inf },
            load_iae: if fd == 0.0 { lt.abs_err } else { inf },
            load_peak: lt.refined_peak(),
            load_recovery_time: if fd.is_finite() { lt.last_exit() } else { inf },
            horizon: steps as f64 * h,
            step: h,
            stable: true,
        }
    }
}

/// The fastest closed-loop root that still shapes the response: the largest
/// modulus among the roots decaying at most 20 times faster than the
/// slowest (the rise is made of those; a stiff plant pole far beyond them
/// leaves a residue too small to resolve) and, with a delay, below π/delay:
/// a stable loop oscillates below its ultimate frequency, and the chain of
/// roots beyond carries little (the Padé model's are not even those roots).
fn dominant_speed(roots: &[C], abscissa: f64, delay: f64) -> f64 {
    let top = if delay > 0.0 {
        std::f64::consts::PI / delay
    } else {
        f64::INFINITY
    };
    roots
        .iter()
        .filter(|z| z.re >= 20.0 * abscissa && z.norm() <= top)
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// The smallest of m, ⌈2^{1/4}⌉-spaced, at least m: few distinct delay
/// steps in a grid, so each thread computes few step maps.
fn quantised(m: f64) -> usize {
    let j = (4.0 * m.max(1.0).log2()).ceil();
    (2f64.powf(j / 4.0) - 1e-9).ceil().max(m.ceil()) as usize
}

/// Measures of every controller (kp[i], ki[i]), in parallel.
///
/// Each stable controller is simulated over its own horizon (or the common
/// one given) with a step that gives `timing.steps` steps over it and
/// resolves its fastest relevant root (4 steps per radian); with a delay
/// the step divides the delay.
pub fn time_sweep(plant: &Plant, kp: &[f64], ki: &[f64], timing: Timing) -> Result<Vec<Metrics>> {
    let Timing {
        band,
        horizon,
        steps,
        cap,
    } = timing;
    if !(band > 0.0 && band < 1.0) {
        return Err(Error::argument(
            "band",
            format!("must lie in (0, 1), got {band}"),
        ));
    }
    for (name, value) in [("t", horizon), ("max_horizon", cap)] {
        if let Some(t) = value {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::argument(
                    name,
                    format!("the horizon must be finite and > 0, got {t}"),
                ));
            }
        }
    }
    if !(2..=MAX_STEPS).contains(&steps) {
        return Err(Error::argument(
            "steps",
            format!("must lie in [2, {MAX_STEPS}], got {steps}"),
        ));
    }
    // Stability by the certified count. A horizon and a step need only time
    // scales: the model's roots, or the certified ones where the model
    // disagrees with the verdict (a model root right of the axis).
    let stab = Stability::new(plant)?;
    let roots = crate::map_pairs(kp, ki, |p, i, ws| {
        if !stab.holds(p, i, f64::NAN, ws) {
            return (false, f64::NAN, 0.0);
        }
        let model = stab.finder(i).model_roots(p, i, ws);
        let a = model.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        if a < 0.0 {
            return (true, a, dominant_speed(model, a, plant.delay()));
        }
        let a = stab.abscissa(p, i, ws);
        (true, a, dominant_speed(&ws.roots, a, plant.delay()))
    })?;
    let rule = (50.0 / band).ln();
    let own = |a: f64| {
        if a < 0.0 {
            (plant.delay() + rule / -a).min(cap.unwrap_or(f64::INFINITY))
        } else {
            f64::INFINITY
        }
    };
    // Stable by the count with an uncertified abscissa: the longest span.
    let longest = roots
        .iter()
        .filter(|r| r.0)
        .map(|r| own(r.1))
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max);
    let sim = Simulator { plant, band };
    let mut out = vec![Metrics::default(); kp.len()];
    let mut failed = false;
    for (o, &(stable, a, speed)) in out.iter_mut().zip(&roots) {
        if !stable {
            continue;
        }
        let span = horizon.unwrap_or_else(|| match own(a) {
            t if t.is_finite() => t,
            _ => cap.unwrap_or(longest),
        });
        if span == 0.0 {
            failed = true;
            continue;
        }
        let mut h = (span / steps as f64).max(span / MAX_STEPS as f64);
        if speed > 0.0 {
            h = h.min(0.25 / speed).max(span / MAX_STEPS as f64);
        }
        if plant.has_delay() {
            h = plant.delay() / quantised(plant.delay() / h) as f64;
        }
        // Marks the work: the step, and the span in `horizon`.
        o.step = h;
        o.horizon = span;
    }
    if failed {
        return Err(Error::argument(
            "t",
            "a stable loop has no certified decay to derive a horizon from; pass one",
        ));
    }
    out.par_iter_mut()
        .enumerate()
        .with_min_len(if kp.len() < 16 { usize::MAX } else { 1 })
        .for_each_init(Scratch::default, |sc, (i, o)| {
            if o.step.is_finite() {
                let h = o.step;
                let n = ((o.horizon / h - 1e-9).ceil() as usize).clamp(1, MAX_STEPS);
                *o = sim.measure(kp[i], ki[i], (h, n), sc);
            }
        });
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::step_response;

    fn timing(horizon: Option<f64>, steps: usize) -> Timing {
        Timing {
            band: 0.02,
            horizon,
            steps,
            cap: None,
        }
    }

    #[test]
    fn first_order_loop_has_closed_form_measures() {
        // G = 1/(s+1), kp = ki = 1: C G = 1/s, y_r = 1 - e^{-t}, y_d = t e^{-t}.
        let p = Plant::new(&[1.0], &[1.0, 1.0], 0.0).unwrap();
        let m = time_sweep(&p, &[1.0], &[1.0], timing(Some(12.0), 300)).unwrap();
        let m = m[0];
        assert!(m.stable && (m.horizon - 12.0).abs() < 1e-9);
        // Cubic interpolation within a step of 0.04: error ~ h^4.
        assert!((m.settling_time - 50f64.ln()).abs() < 1e-7, "{m:?}");
        assert!((m.rise_time - 9f64.ln()).abs() < 1e-7);
        assert!(m.overshoot.abs() < 1e-12);
        assert!((m.iae - (1.0 - (-12f64).exp())).abs() < 1e-7);
        assert!((m.load_peak - (-1f64).exp()).abs() < 1e-8);
        assert!((m.load_iae - (1.0 - 13.0 * (-12f64).exp())).abs() < 1e-7);
        // t e^{-t} = 0.02/e on the tail.
        let mut t: f64 = 6.0;
        for _ in 0..50 {
            let f = t * (-t).exp() - 0.02 * (-1f64).exp();
            t -= f / ((1.0 - t) * (-t).exp());
        }
        assert!(
            (m.load_recovery_time - t).abs() < 1e-8,
            "{} {t}",
            m.load_recovery_time
        );
    }

    /// Settling time, overshoot and the load's measures from a step
    /// response on a fine grid of `sim` (RK4), by linear interpolation.
    fn reference_measures(p: &Plant, kp: f64, ki: f64, span: f64) -> [f64; 4] {
        let lag = 400.0;
        let h = p.delay() / lag;
        let steps = (span / h).round() as usize;
        let run = |input| step_response(p, kp, ki, input, h, steps, &[]).unwrap().0;
        let (r, d) = (run(Input::Reference), run(Input::Load));
        let last_exit = |t: &[f64], y: &[f64], fin: f64, lim: f64| {
            let k = (0..y.len())
                .rev()
                .find(|&k| (y[k] - fin).abs() > lim)
                .unwrap();
            let (a, b) = ((y[k] - fin).abs(), (y[k + 1] - fin).abs());
            t[k] + (a - lim) * (t[k + 1] - t[k]) / (a - b)
        };
        let peak = d.y.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let over = (r.y.iter().fold(f64::MIN, |m, v| m.max(*v)) - 1.0) * 100.0;
        [
            last_exit(&r.t, &r.y, 1.0, 0.02),
            over,
            peak,
            last_exit(&d.t, &d.y, 0.0, 0.02 * peak),
        ]
    }

    #[test]
    fn delay_loops_agree_with_a_fine_rk4_solve() {
        let cstr = Plant::new(&[1.308], &[13.515 * 6.241, 13.515 + 6.241, 1.0], 4.896).unwrap();
        let lag1 = Plant::new(&[1.0], &[2.0, 1.0], 1.0).unwrap();
        for (p, kp, ki, span) in [(&cstr, 0.6, 0.04, 400.0), (&lag1, 0.5, 0.3, 60.0)] {
            let m = time_sweep(p, &[kp], &[ki], timing(Some(span), 1500)).unwrap()[0];
            let lag = p.delay() / m.step;
            assert!(m.step <= span / 1500.0 && (lag - lag.round()).abs() < 1e-9);
            let want = reference_measures(p, kp, ki, span);
            let got = [
                m.settling_time,
                m.overshoot,
                m.load_peak,
                m.load_recovery_time,
            ];
            for (g, w) in got.iter().zip(want) {
                assert!((g - w).abs() < 2e-4 * w.abs().max(1.0), "{got:?} {want:?}");
            }
        }
    }

    #[test]
    fn unstable_loops_are_not_simulated() {
        let p = Plant::new(&[1.0], &[10.0, 1.0], 2.0).unwrap();
        let m = time_sweep(&p, &[20.0, 1.0], &[20.0, 0.1], timing(None, 500)).unwrap();
        assert!(!m[0].stable && m[0].settling_time.is_infinite() && m[0].horizon == 0.0);
        assert!(m[1].stable && m[1].settling_time.is_finite());
        // Its own horizon: delay + ln(2500)/|abscissa|.
        assert!(m[1].horizon > m[1].settling_time);
    }

    #[test]
    fn p_control_settles_to_its_offset() {
        // G = 1/(s+1), kp = 1, ki = 0: y_r = 0.5 (1 - e^{-2t}), y_d = 0.5 (1 - e^{-2t}).
        let p = Plant::new(&[1.0], &[1.0, 1.0], 0.0).unwrap();
        let m = time_sweep(&p, &[1.0], &[0.0], timing(Some(10.0), 400)).unwrap();
        let m = m[0];
        assert!((m.settling_time - 50f64.ln() / 2.0).abs() < 1e-7, "{m:?}");
        assert!(m.iae.is_infinite() && m.load_iae.is_infinite());
        assert!((m.load_peak - 0.5 * (1.0 - (-20f64).exp())).abs() < 1e-9);
        // |y_d - 0.5| = 0.02 · peak.
        let t = -(0.04 * m.load_peak).ln() / 2.0;
        assert!(
            (m.load_recovery_time - t).abs() < 1e-6,
            "{} {t}",
            m.load_recovery_time
        );
    }

    #[test]
    fn a_peak_between_in_band_samples_is_an_exit() {
        // Samples at 1.01 (in the 2 % band around 1) with slopes ±1 over a
        // unit step: the cubic peaks at 1.26 in between, then falls back.
        let mut t = Tracker::new(1.0, Some(0.02), 0.02);
        let seg = |k: usize, y0: f64, d0: f64, y1: f64, d1: f64| Seg {
            t0: (k - 1) as f64,
            h: 1.0,
            y0,
            d0,
            y1,
            d1,
        };
        t.step(1, &seg(1, 0.0, 0.0, 1.01, 0.0), None, false);
        t.step(2, &seg(2, 1.01, 1.0, 1.01, -1.0), None, false);
        t.step(3, &seg(3, 1.01, 0.0, 1.0, 0.0), None, false);
        // y(θ) - 1 = 0.01 + θ(1 - θ)... on (0.5, 1): y = 1.02 near θ = 0.96.
        let exit = t.last_exit();
        let s = seg(2, 1.01, 1.0, 1.01, -1.0);
        assert!(exit > 1.5 && exit < 2.0, "{exit}");
        assert!((s.at(exit - 1.0) - 1.02).abs() < 1e-12);
    }

    #[test]
    fn bad_timing_is_refused() {
        let p = Plant::new(&[1.0], &[1.0, 1.0], 0.5).unwrap();
        assert!(time_sweep(&p, &[1.0], &[1.0], timing(Some(f64::NAN), 100)).is_err());
        assert!(time_sweep(&p, &[1.0], &[1.0], timing(None, 1)).is_err());
        let bad = Timing {
            band: 1.5,
            horizon: None,
            steps: 100,
            cap: None,
        };
        assert!(time_sweep(&p, &[1.0], &[1.0], bad).is_err());
        assert!(time_sweep(&p, &[1.0, 2.0], &[1.0], timing(None, 100)).is_err());
    }
}
