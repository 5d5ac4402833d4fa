//! Rival dips beside a delay: how far below its samples a dip of |1 + L|²
//! can lie, so that a map's cell refines every grid minimum that could hold
//! a deeper peak than the one it found (a sharp dip on one turn of e^{-jωτ}
//! sampled above a shallower one), and the floor of |1 + L| over intervals
//! too long for that argument.
//!
//! If the least |1 + L|², d², lies at ω* inside [ω_a, ω_b], the nearer end
//! is within h/2 of ω*, where f = |1 + L|² has f' = 0: f there is at most
//! d² + max f''·h²/8, and the lower end is a local minimum of the samples
//! when f is convex over the neighbouring intervals (the grid follows the
//! turns of e^{-jωτ}: TURN) . With f'' = 2(|F'|² + Re(F̄·F'')), F = 1 + L,
//! and |F| <= d + |F'|·h/2 there, every grid minimum whose value lies below
//! the cell's least sample plus that bound is refined. |F'| and |F''| are
//! bounded from G, G', G'' at the ends, at most twice the larger end's (the
//! grid resolves the rational part, as `peak::cover` assumes).
use crate::criterion::BLOCK;
use num_complex::Complex64 as C;

/// Largest turn τ·h of exp(-jωτ) over an interval whose samples follow the
/// rotation (`peak::cover` splits a longer one; here its floor is checked).
pub(crate) const TURN: f64 = 0.4;

/// Coefficients of the bounds |F'| <= p1·|kp| + q1·|ki| and
/// |F''| <= p2·|kp| + q2·|ki| over a block's intervals (twice the largest of
/// its points' and their neighbours'), and its longest interval h of those
/// no longer than TURN (0: none).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Reach {
    p1: f64,
    q1: f64,
    p2: f64,
    q2: f64,
    h: f64,
}

impl Reach {
    /// The least sample a grid minimum of this block may have and still
    /// sit on a dip deeper than `least` (the cell's least |1 + L|² on the
    /// grid), for a controller with gains of moduli (kp, ki).
    #[inline(always)]
    pub(crate) fn threshold(&self, least: f64, kp: f64, ki: f64) -> f64 {
        let f1 = self.p1 * kp + self.q1 * ki;
        let f2 = self.p2 * kp + self.q2 * ki;
        let s = least.sqrt();
        let curvature = 2.0 * (f1 * f1 + (s + 0.5 * f1 * self.h) * f2);
        // Above rounding of the samples themselves.
        least * (1.0 + 1e-12) + 0.125 * curvature * self.h * self.h
    }
}

/// What the screen of a grid beside a delay needs.
#[derive(Debug, Default)]
pub(crate) struct Screen {
    /// One per block of `BLOCK` frequencies.
    pub(crate) blocks: Vec<Reach>,
    /// Whether each interval [ω_k, ω_k+1] is longer than TURN.
    pub(crate) long: Vec<bool>,
    /// |L| <= a·|kp| + b·|ki| over the long intervals (a bound
    /// |C(ω)| <= |kp| + |ki|/ω_a and |G| at most twice the larger end's);
    /// None when the grid has none.
    floor: Option<(f64, f64)>,
}

impl Screen {
    /// From the grid and G, G', G'' at its points; None without a delay.
    pub(crate) fn new(tau: f64, w: &[f64], g: &[C], dg: &[C], d2g: &[C]) -> Option<Self> {
        if tau == 0.0 || w.is_empty() {
            return None;
        }
        let n = w.len();
        let point = |k: usize| {
            let (x, g0, g1, g2) = (w[k], g[k].norm(), dg[k].norm(), d2g[k].norm());
            [
                g1,
                g1 / x + g0 / (x * x),
                g2,
                g2 / x + 2.0 * g1 / (x * x) + 2.0 * g0 / (x * x * x),
            ]
        };
        let points: Vec<[f64; 4]> = (0..n).map(point).collect();
        let spacing = |k: usize| if k + 1 < n { w[k + 1] - w[k] } else { 0.0 };
        let blocks = (0..n)
            .step_by(BLOCK)
            .map(|start| {
                let end = (start + BLOCK).min(n);
                let mut r = Reach::default();
                for p in &points[start.saturating_sub(1)..(end + 1).min(n)] {
                    r.p1 = r.p1.max(2.0 * p[0]);
                    r.q1 = r.q1.max(2.0 * p[1]);
                    r.p2 = r.p2.max(2.0 * p[2]);
                    r.q2 = r.q2.max(2.0 * p[3]);
                }
                // Long intervals are left to the floor (`floor_holds`).
                r.h = (start.saturating_sub(1)..end)
                    .map(spacing)
                    .filter(|&h| tau * h <= TURN)
                    .fold(0.0, f64::max);
                r
            })
            .collect();
        let long: Vec<bool> = (0..n.saturating_sub(1))
            .map(|k| tau * spacing(k) > TURN)
            .collect();
        let floor = (0..n.saturating_sub(1))
            .filter(|&k| long[k])
            .map(|k| {
                let most = 2.0 * g[k].norm().max(g[k + 1].norm());
                (most, most / w[k])
            })
            .reduce(|x, y| (x.0.max(y.0), x.1.max(y.1)));
        Some(Screen {
            blocks,
            long,
            floor,
        })
    }

    /// Whether |1 + L| >= 1 - |L| stays at or above the cell's least
    /// |1 + L|², `least`, over every long interval (else the cell is
    /// covered interval by interval: `peak::cover`).
    pub(crate) fn floor_holds(&self, (kp, ki): (f64, f64), least: f64) -> bool {
        self.floor.is_none_or(|(a, b)| {
            let floor = 1.0 - (a * kp.abs() + b * ki.abs());
            floor > 0.0 && floor * floor >= least
        })
    }
}
