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
use crate::charpoly::CharPoly;
use crate::error::{Error, Result};
use crate::plant::Plant;
use crate::poly;
use crate::prepared::Prepared;
use crate::roots::PADE_ORDER;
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

/// A quintic on [t0, t0 + h] from end values, slopes and curvatures
/// (Hermite): error ~(ωh)⁶/46080 of a mode of frequency ω.
#[derive(Debug, Clone, Copy, Default)]
struct Seg {
    t0: f64,
    h: f64,
    y0: f64,
    d0: f64,
    e0: f64,
    y1: f64,
    d1: f64,
    e1: f64,
}

/// Gauss–Legendre nodes and weights on [0, 1]: exact for quintics.
const GAUSS: [(f64, f64); 3] = [
    (0.112_701_665_379_258_3, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.887_298_334_620_741_7, 5.0 / 18.0),
];

impl Seg {
    /// Coefficients on the Hermite basis: values, h·slopes, h²·curvatures.
    fn basis(&self) -> [f64; 6] {
        let (h, h2) = (self.h, self.h * self.h);
        [
            self.y0,
            h * self.d0,
            h2 * self.e0,
            h2 * self.e1,
            h * self.d1,
            self.y1,
        ]
    }

    fn at(&self, t: f64) -> f64 {
        let [p0, m0, a0, a1, m1, p1] = self.basis();
        let (t2, t3) = (t * t, t * t * t);
        let (t4, t5) = (t3 * t, t3 * t2);
        p0 * (1.0 - 10.0 * t3 + 15.0 * t4 - 6.0 * t5)
            + m0 * (t - 6.0 * t3 + 8.0 * t4 - 3.0 * t5)
            + a0 * 0.5 * (t2 - 3.0 * t3 + 3.0 * t4 - t5)
            + a1 * 0.5 * (t3 - 2.0 * t4 + t5)
            + m1 * (-4.0 * t3 + 7.0 * t4 - 3.0 * t5)
            + p1 * (10.0 * t3 - 15.0 * t4 + 6.0 * t5)
    }

    /// d/dθ of `at`.
    fn slope(&self, t: f64) -> f64 {
        let [p0, m0, a0, a1, m1, p1] = self.basis();
        let (t2, t3, t4) = (t * t, t * t * t, t * t * t * t);
        p0 * (-30.0 * t2 + 60.0 * t3 - 30.0 * t4)
            + m0 * (1.0 - 18.0 * t2 + 32.0 * t3 - 15.0 * t4)
            + a0 * (t - 4.5 * t2 + 6.0 * t3 - 2.5 * t4)
            + a1 * (1.5 * t2 - 4.0 * t3 + 2.5 * t4)
            + m1 * (-12.0 * t2 + 28.0 * t3 - 15.0 * t4)
            + p1 * (30.0 * t2 - 60.0 * t3 + 30.0 * t4)
    }

    /// The θ in (θ0, θ1) where g changes sign from its sign at θ0:
    /// `iterations` bisections.
    fn root(theta0: f64, theta1: f64, iterations: usize, g: impl Fn(f64) -> f64) -> f64 {
        let (mut lo, mut hi) = (theta0, theta1);
        let positive = g(lo) > 0.0;
        for _ in 0..iterations {
            let mid = 0.5 * (lo + hi);
            if (g(mid) > 0.0) == positive {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// The time in (θ0·h, h) after t0 where g(y) changes sign (it has one
    /// sign at θ0, the other at the end).
    fn crossing(&self, theta0: f64, g: impl Fn(f64) -> f64) -> f64 {
        self.t0 + Seg::root(theta0, 1.0, 55, |t| g(self.at(t))) * self.h
    }

    /// Where `f` changes sign inside (0, 1), on four subintervals: a step
    /// resolves the relevant modes, so it holds one extremum or crossing,
    /// seldom two. The values found are second order in θ's error: 30
    /// bisections.
    fn sign_changes(f: impl Fn(f64) -> f64) -> impl Iterator<Item = f64> {
        let mut out = [f64::NAN; 4];
        let mut prev = (0.0, f(0.0));
        for (k, slot) in out.iter_mut().enumerate() {
            let t = (k + 1) as f64 / 4.0;
            let v = f(t);
            if (prev.1 > 0.0) != (v > 0.0) && prev.1 != 0.0 {
                *slot = Seg::root(prev.0, t, 30, &f);
            }
            prev = (t, v);
        }
        out.into_iter().filter(|t| !t.is_nan())
    }

    fn negated(&self) -> Seg {
        Seg {
            y0: -self.y0,
            d0: -self.d0,
            e0: -self.e0,
            y1: -self.y1,
            d1: -self.d1,
            e1: -self.e1,
            ..*self
        }
    }

    /// The quintic of y - f.
    fn shifted(&self, f: f64) -> Seg {
        Seg {
            y0: self.y0 - f,
            y1: self.y1 - f,
            ..*self
        }
    }

    /// Largest value of the quintic on the step, and where (θ).
    fn argmax(&self) -> (f64, f64) {
        let ends = if self.y0 >= self.y1 {
            (0.0, self.y0)
        } else {
            (1.0, self.y1)
        };
        Seg::sign_changes(|t| self.slope(t))
            .map(|t| (t, self.at(t)))
            .fold(ends, |best, c| if c.1 > best.1 { c } else { best })
    }

    fn max(&self) -> f64 {
        self.argmax().1
    }

    /// ∫|y| over the step, exact for the quintic: the closed form without a
    /// sign change at the ends, else Gauss–Legendre on each signed piece.
    fn abs_integral(&self) -> f64 {
        if self.y0 * self.y1 > 0.0 {
            let [p0, m0, a0, a1, m1, p1] = self.basis();
            let i = (p0 + p1) / 2.0 + (m0 - m1) / 10.0 + (a0 + a1) / 120.0;
            return (self.h * i).abs();
        }
        let mut cuts = vec![0.0];
        cuts.extend(Seg::sign_changes(|t| self.at(t)));
        cuts.push(1.0);
        cuts.windows(2)
            .map(|w| {
                let len = w[1] - w[0];
                let i: f64 = GAUSS
                    .iter()
                    .map(|(x, wt)| wt * self.at(w[0] + x * len))
                    .sum();
                (i * len).abs()
            })
            .sum::<f64>()
            * self.h
    }
}

/// One sample of the load response: y_d, its first and second derivatives
/// just after and just before the sample time, and ∫y_d.
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    y: f64,
    right: f64,
    left: f64,
    right2: f64,
    left2: f64,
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
    ca2: Vec<f64>,
    cb: f64,
    cab: f64,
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
        let times_a = |row: &[f64]| -> Vec<f64> {
            (0..n)
                .map(|j| (0..n).map(|i| row[i] * a[(i, j)]).sum())
                .collect()
        };
        let c_row: Vec<f64> = c.iter().copied().collect();
        let ca = times_a(&c_row);
        let ca2 = times_a(&ca);
        let cab = (0..n).map(|i| ca[i] * b[i]).sum();
        DelayStep {
            n,
            phi: (0..n * n).map(|k| e[(k / n, k % n)]).collect(),
            gam,
            int_x: (0..n).map(|j| e[(n, j)]).collect(),
            int_q,
            cb: c.dot(&b),
            c: c_row,
            ca,
            ca2,
            cab,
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
    // The delayed input and its slope just before t_k (the last step's end).
    let (mut w_left, mut dw_left) = (0.0, 0.0);
    let dot = |r: &[f64], x: &[f64]| r.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
    let wrap = |i: usize| if i >= ring { i - ring } else { i };
    // Ring slots of t_k, t_{k-lag} and t_{k-lag+1} (ring = lag + 1), kept
    // without a division per step.
    let mut now = 0;
    for k in 0..=steps {
        let (old, next) = (wrap(now + 1), wrap(now + 2));
        let y = dot(&st.c, &sc.x);
        let cax = dot(&st.ca, &sc.x);
        let ca2x = dot(&st.ca2, &sc.x);
        // The plant sees v(t - τ): rest before the step, v(0+) from t = τ on.
        let (w0, dw0) = if k >= lag {
            (sc.v[old], sc.dv[old])
        } else {
            (0.0, 0.0)
        };
        // y' = c(Ax + Bw), y'' = cA²x + cAB w + cB w'.
        let right = cax + st.cb * w0;
        let left = cax + st.cb * w_left;
        let right2 = ca2x + st.cab * w0 + st.cb * dw0;
        let left2 = ca2x + st.cab * w_left + st.cb * dw_left;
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
                right2,
                left2,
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
        (w_left, dw_left) = (q[2], q[3]);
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
    let curvature = m.transpose() * &slope;
    let mut x = DVector::zeros(n + 2);
    x[n + 1] = 1.0;
    for k in 0..=steps {
        let y = oy.dot(&x);
        let (d, dd) = (slope.dot(&x), curvature.dot(&x));
        // z' = r - y with r = 0: ∫y = -z.
        visit(
            k,
            Sample {
                y,
                right: d,
                left: d,
                right2: dd,
                left2: dd,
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
        // The step from sample p to sample s: the load's quintic, and the
        // reference's from y_r = kp y_d + ki ∫y_d (y_r' = kp y_d' + ki y_d,
        // y_r'' = kp y_d'' + ki y_d').
        let segs = |k: usize, p: &Sample, s: &Sample| {
            let load = Seg {
                t0: (k - 1) as f64 * h,
                h,
                y0: p.y,
                d0: p.right,
                e0: p.right2,
                y1: s.y,
                d1: s.left,
                e1: s.left2,
            };
            let r = |y: f64, d: f64| scale * (kp * y + ki * d);
            let reference = Seg {
                y0: r(p.y, p.integral),
                d0: r(p.right, p.y),
                e0: r(p.right2, p.right),
                y1: r(s.y, s.integral),
                d1: r(s.left, s.y),
                e1: r(s.left2, s.left),
                ..load
            };
            (load, reference)
        };
        let mut prev: Option<Sample> = None;
        self.run(kp, ki, (h, steps), sc, |k, s| {
            if let Some(p) = prev {
                let (load, reference) = segs(k, &p, &s);
                rt.step(k, &reference, Some([0.1, 0.9]), false);
                lt.step(k, &load, None, true);
            }
            prev = Some(s);
        });
        if fd0 != 0.0 {
            let mut again = Tracker::new(fd0, Some(band * lt.peak), band);
            let mut prev: Option<Sample> = None;
            self.run(kp, ki, (h, steps), sc, |k, s| {
                if let Some(p) = prev {
                    again.step(k, &segs(k, &p, &s).0, None, true);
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

/// The fastest closed-loop root that shapes the responses: the largest
/// modulus among the roots whose residue in the reference or the load step
/// exceeds RESIDUE (a mode below that cannot move a measure; a stiff plant
/// pole's is tiny) and, with a delay, below 2·PADE_ORDER/delay, where the
/// Padé model's roots are the loop's (beyond, the chain of delay roots
/// carries little).
///
/// Residues, for y_d = G S/s and y_r = C G S/s: PI, Δ = s·den + (kp s + ki)
/// num e^{-τs}: num e^{-τz}/Δ'(z) and (kp z + ki)/z times that; P, Δ = den +
/// kp num e^{-τs}: num e^{-τz}/(z Δ'(z)) and kp times that.
fn dominant_speed(roots: &[C], loop_: &CharPoly, plant: &Plant, (kp, ki): (f64, f64)) -> f64 {
    let top = if plant.has_delay() {
        2.0 * PADE_ORDER as f64 / plant.delay()
    } else {
        f64::INFINITY
    };
    roots
        .iter()
        .filter(|z| z.norm() <= top && z.norm() > 0.0)
        .filter(|&&z| {
            let (_, slope) = loop_.eval_with_derivative(z, kp, ki);
            let open = poly::eval(plant.num(), z) * (-plant.delay() * z).exp();
            let (load, reference) = if ki == 0.0 {
                let load = open / (z * slope);
                (load, load * kp)
            } else {
                let load = open / slope;
                (load, load * (z * kp + ki) / z)
            };
            load.norm() + reference.norm() > RESIDUE
        })
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// The highest frequency where the loop gain (|kp| + |ki|/ω)|G(jω)| still
/// reaches LOOP_GAIN, on a log grid of six decades about the plant's scale
/// (the plant's scale if it never falls that low).
fn loop_band(plant: &Plant, scale: f64, kp: f64, ki: f64) -> f64 {
    (0..=120)
        .map(|k| scale * 10f64.powf(3.0 - 6.0 * k as f64 / 120.0))
        .find(|&w| (kp.abs() + ki.abs() / w) * plant.eval(C::new(0.0, w)).norm() >= LOOP_GAIN)
        .unwrap_or(scale)
}

/// Loop gains below this are not resolved (their roots' residues are small).
const LOOP_GAIN: f64 = 0.05;
/// Most steps per delay (the history's length).
const MAX_LAG: usize = 1_000_000;

/// Residues below this leave every measure alone (the band is 1e-2 wide).
const RESIDUE: f64 = 1e-5;
/// Radians of the fastest relevant root per step: on the CSTR's stability
/// region the measured times then lie within 2e-6 of a solve 100 times
/// finer (0.25 gives 1e-8 at three times the cost).
const ANGLE: f64 = 0.8;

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
/// resolves its fastest relevant root (ANGLE radians per step); with a delay
/// the step divides the delay.
pub fn time_sweep(
    prepared: &Prepared,
    kp: &[f64],
    ki: &[f64],
    timing: Timing,
) -> Result<Vec<Metrics>> {
    let plant = prepared.plant();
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
    let stab = Stability::new(prepared)?;
    let roots = crate::map_pairs(kp, ki, |p, i, ws| {
        if !stab.holds(p, i, f64::NAN, ws) {
            return (false, f64::NAN, 0.0);
        }
        let loop_ = stab.finder(i).charpoly();
        let model = stab.finder(i).model_roots(p, i, ws);
        let a = model.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max);
        if a < 0.0 {
            return (true, a, dominant_speed(model, loop_, plant, (p, i)));
        }
        let a = stab.abscissa(p, i, ws);
        (true, a, dominant_speed(&ws.roots, loop_, plant, (p, i)))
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
    for (i, (o, &(stable, a, speed))) in out.iter_mut().zip(&roots).enumerate() {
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
        let mut h = span / steps as f64;
        if speed > 0.0 {
            h = h.min(ANGLE / speed);
        }
        if plant.has_delay() {
            // The chain of delay roots reaches up to where the loop gain
            // fades; with a long delay it decays as slowly as the dominant
            // roots, beyond the Padé model's reach.
            h = h.min(ANGLE / loop_band(plant, prepared.frequency_scale(), kp[i], ki[i]));
        }
        if plant.has_delay() {
            h = plant.delay() / quantised(plant.delay() / h).min(MAX_LAG) as f64;
        }
        // Never coarser than accuracy needs: past MAX_STEPS the horizon is
        // cut (and the loop reported as not settled within it, if so).
        let span = span.min(MAX_STEPS as f64 * h);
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
        let p = Prepared::new(Plant::new(&[1.0], &[1.0, 1.0], 0.0).unwrap());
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
        for (p, kp, ki, span) in [(cstr, 0.6, 0.04, 400.0), (lag1, 0.5, 0.3, 60.0)] {
            let p = Prepared::new(p);
            let m = time_sweep(&p, &[kp], &[ki], timing(Some(span), 1500)).unwrap()[0];
            let lag = p.plant().delay() / m.step;
            assert!(m.step <= span / 1500.0 && (lag - lag.round()).abs() < 1e-9);
            let want = reference_measures(p.plant(), kp, ki, span);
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
        let p = Prepared::new(Plant::new(&[1.0], &[10.0, 1.0], 2.0).unwrap());
        let m = time_sweep(&p, &[20.0, 1.0], &[20.0, 0.1], timing(None, 500)).unwrap();
        assert!(!m[0].stable && m[0].settling_time.is_infinite() && m[0].horizon == 0.0);
        assert!(m[1].stable && m[1].settling_time.is_finite());
        // Its own horizon: delay + ln(2500)/|abscissa|.
        assert!(m[1].horizon > m[1].settling_time);
    }

    #[test]
    fn p_control_settles_to_its_offset() {
        // G = 1/(s+1), kp = 1, ki = 0: y_r = 0.5 (1 - e^{-2t}), y_d = 0.5 (1 - e^{-2t}).
        let p = Prepared::new(Plant::new(&[1.0], &[1.0, 1.0], 0.0).unwrap());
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
        // unit step: the interpolant peaks at 1.32 in between, then falls back.
        let mut t = Tracker::new(1.0, Some(0.02), 0.02);
        let seg = |k: usize, y0: f64, d0: f64, y1: f64, d1: f64| Seg {
            t0: (k - 1) as f64,
            h: 1.0,
            y0,
            d0,
            y1,
            d1,
            ..Default::default()
        };
        t.step(1, &seg(1, 0.0, 0.0, 1.01, 0.0), None, false);
        t.step(2, &seg(2, 1.01, 1.0, 1.01, -1.0), None, false);
        t.step(3, &seg(3, 1.01, 0.0, 1.0, 0.0), None, false);
        // The exit is where the interpolant falls back through 1.02.
        let exit = t.last_exit();
        let s = seg(2, 1.01, 1.0, 1.01, -1.0);
        assert!(exit > 1.5 && exit < 2.0, "{exit}");
        assert!((s.at(exit - 1.0) - 1.02).abs() < 1e-12);
    }

    #[test]
    fn bad_timing_is_refused() {
        let p = Prepared::new(Plant::new(&[1.0], &[1.0, 1.0], 0.5).unwrap());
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
