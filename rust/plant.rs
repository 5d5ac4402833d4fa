//! The plant G(s) = num(s)/den(s)·exp(-delay·s), validated once, and the
//! rational approximations of the delay that the tool offers.
use crate::error::{Error, Result};
use crate::poly;
use num_complex::Complex64 as C;

#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    num: Vec<f64>,
    den: Vec<f64>,
    delay: f64,
}

fn check_coefficients(p: &[f64], what: &str) -> Result<Vec<f64>> {
    if p.is_empty() {
        return Err(Error::Plant(format!("{what} has no coefficients")));
    }
    if let Some(c) = p.iter().find(|c| !c.is_finite()) {
        return Err(Error::Plant(format!(
            "{what} has a non-finite coefficient ({c})"
        )));
    }
    let p = poly::strip(p);
    if p.is_empty() {
        return Err(Error::Plant(format!("{what} is identically zero")));
    }
    Ok(p.to_vec())
}

impl Plant {
    /// Validates and normalises (leading zeros dropped) the plant.
    pub fn new(num: &[f64], den: &[f64], delay: f64) -> Result<Self> {
        let num = check_coefficients(num, "num")?;
        let den = check_coefficients(den, "den")?;
        if !(delay.is_finite() && delay >= 0.0) {
            return Err(Error::argument(
                "delay",
                format!("must be finite and >= 0, got {delay}"),
            ));
        }
        if num.len() > den.len() {
            return Err(Error::Plant(format!(
                "improper: numerator degree {} exceeds denominator degree {}",
                num.len() - 1,
                den.len() - 1
            )));
        }
        if num.len() == den.len() && delay > 0.0 {
            return Err(Error::Plant(
                "a biproper rational part with an exact delay gives a neutral-type loop, \
                 whose root chains need not lie left of any line; approximate the delay \
                 or make the plant strictly proper"
                    .into(),
            ));
        }
        Ok(Plant { num, den, delay })
    }

    pub fn num(&self) -> &[f64] {
        &self.num
    }
    pub fn den(&self) -> &[f64] {
        &self.den
    }
    pub fn delay(&self) -> f64 {
        self.delay
    }
    pub fn has_delay(&self) -> bool {
        self.delay > 0.0
    }
    /// deg den - deg num.
    pub fn relative_degree(&self) -> usize {
        self.den.len() - self.num.len()
    }

    /// G(s), with the exact delay.
    pub fn eval(&self, s: C) -> C {
        let (n, d) = (poly::eval(&self.num, s), poly::eval(&self.den, s));
        let r = if (n.is_finite() && d.is_finite()) || !s.is_finite() {
            poly::ratio(n, d)
        } else {
            self.reversed(s)
        };
        // Past w·delay ~ 1e308 the phase leaves doubles: a response that is
        // 0 there is 0 whatever it is (it was NaN for 1e-2464).
        if r.norm_sqr() == 0.0 {
            return r;
        }
        r * (-self.delay * s).exp()
    }

    /// The rational part where num(s) or den(s) overflows (|s|^degree past
    /// 1e308; 1e300/(s² + 0.2s + 1) at 1e160 rad/s was NaN for -1e-20):
    /// in u = 1/s, num(s)/den(s) = (Σ num_i u^i)/(Σ den_i u^i) · u^r with r
    /// the relative degree, the factors of u taken one at a time so that
    /// the quotient stays in doubles until the true value leaves them.
    fn reversed(&self, s: C) -> C {
        // (recip squares |s|, which leaves doubles past 1e154.)
        let u = poly::ratio(C::new(1.0, 0.0), s);
        let tail = |p: &[f64]| p.iter().rev().fold(C::new(0.0, 0.0), |acc, &c| acc * u + c);
        let q = poly::ratio(tail(&self.num), tail(&self.den));
        (0..self.relative_degree()).fold(q, |acc, _| acc * u)
    }

    /// The delay-free plant with exp(-delay·s) replaced by `model`.
    pub fn approximate(&self, model: DelayModel) -> Result<Plant> {
        let (pn, pd) = model.polynomials(self.delay)?;
        Plant::new(&poly::mul(&self.num, &pn), &poly::mul(&self.den, &pd), 0.0)
    }

    /// The plant's time scales as frequencies: the nonzero moduli of its
    /// poles and zeros, and 1/delay.
    fn moduli(&self) -> Vec<f64> {
        let mut out = Vec::new();
        if self.has_delay() {
            out.push(1.0 / self.delay);
        }
        let mut r = Vec::new();
        for p in [&self.num, &self.den] {
            // Aberth with exact zeros split off: nalgebra's Schur iteration
            // does not return on the nilpotent companion matrix of s^k, k >= 3.
            poly::roots(p, &mut r, false);
            out.extend(r.iter().map(|z| z.norm()).filter(|&m| m > 0.0));
        }
        out
    }

    /// A frequency scale of the plant: the largest of `moduli` (1 when
    /// there is none).
    pub fn frequency_scale(&self) -> f64 {
        self.moduli().into_iter().reduce(f64::max).unwrap_or(1.0)
    }

    /// The slowest of the plant's scales: the smallest of `moduli` (1 when
    /// there is none).
    pub fn slowest_scale(&self) -> f64 {
        self.moduli().into_iter().reduce(f64::min).unwrap_or(1.0)
    }
}

/// Rational models of exp(-delay·s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DelayModel {
    /// Padé approximant of order [n/n].
    Pade(usize),
    /// The seed's eq. 5: n second-order Padé sections of delay/n each,
    /// ((1 - x + x²/3)/(1 + x + x²/3))^n with x = s·delay/(2n).
    PadeCascade(usize),
    /// Laguerre shift ((1 - x)/(1 + x))^n.
    Laguerre(usize),
    /// Kautz shift in its all-pass form ((1 - x + x²/2)/(1 + x + x²/2))^n
    /// (the printed eq. 8 has 2x² below and is not all-pass).
    Kautz(usize),
}

impl DelayModel {
    /// Parses `"pade"`, `"pade-cascade"`, `"laguerre"`, `"kautz"` with an order.
    pub fn from_name(name: &str, order: usize) -> Result<Self> {
        if order == 0 || order > 64 {
            return Err(Error::argument(
                "order",
                format!("must be in 1..=64, got {order}"),
            ));
        }
        Ok(match name {
            "pade" => DelayModel::Pade(order),
            "pade-cascade" => DelayModel::PadeCascade(order),
            "laguerre" => DelayModel::Laguerre(order),
            "kautz" => DelayModel::Kautz(order),
            _ => {
                return Err(Error::argument(
                    "method",
                    format!(
                        "unknown delay model {name:?}; use pade, pade-cascade, laguerre or kautz"
                    ),
                ))
            }
        })
    }

    /// (numerator, denominator) of the approximation of exp(-delay·s).
    pub fn polynomials(self, delay: f64) -> Result<(Vec<f64>, Vec<f64>)> {
        if !(delay.is_finite() && delay >= 0.0) {
            return Err(Error::argument(
                "delay",
                format!("must be finite and >= 0, got {delay}"),
            ));
        }
        let section = |n: usize, c2: f64| {
            let x = delay / (2.0 * n as f64);
            (
                poly::pow(&[c2 * x * x, -x, 1.0], n),
                poly::pow(&[c2 * x * x, x, 1.0], n),
            )
        };
        Ok(match self {
            DelayModel::Pade(n) => pade(delay, n),
            DelayModel::PadeCascade(n) => section(n, 1.0 / 3.0),
            DelayModel::Laguerre(n) => {
                let x = delay / (2.0 * n as f64);
                (poly::pow(&[-x, 1.0], n), poly::pow(&[x, 1.0], n))
            }
            DelayModel::Kautz(n) => section(n, 0.5),
        })
    }
}

/// Padé [n/n] of exp(-delay·s): c_k = (2n-k)! n! / ((2n)! k! (n-k)!).
pub fn pade(delay: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut c = vec![1.0; n + 1];
    for k in 1..=n {
        c[k] = c[k - 1] * (n + 1 - k) as f64 / (k as f64 * (2 * n + 1 - k) as f64) * delay;
    }
    // Highest power first: coefficient of s^k sits at index n - k.
    let den: Vec<f64> = c.iter().rev().copied().collect();
    let num: Vec<f64> = c
        .iter()
        .enumerate()
        .rev()
        .map(|(k, &v)| if k % 2 == 1 { -v } else { v })
        .collect();
    (num, den)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_plants() {
        assert!(Plant::new(&[], &[1.0, 1.0], 0.0).is_err());
        assert!(Plant::new(&[1.0], &[f64::NAN, 1.0], 0.0).is_err());
        assert!(Plant::new(&[1.0, 0.0, 0.0], &[1.0, 1.0], 0.0).is_err());
        assert!(Plant::new(&[1.0], &[1.0, 1.0], -1.0).is_err());
        assert!(Plant::new(&[1.0, 2.0], &[1.0, 1.0], 1.0).is_err());
        assert!(Plant::new(&[0.0, 1.0, 2.0], &[1.0, 1.0], 0.0).is_ok());
    }

    #[test]
    fn approximations_are_all_pass_and_close() {
        let tau = 4.896;
        for m in [
            DelayModel::Pade(4),
            DelayModel::PadeCascade(2),
            DelayModel::Laguerre(8),
            DelayModel::Kautz(4),
        ] {
            let (n, d) = m.polynomials(tau).unwrap();
            for w in [0.01, 0.1, 0.2] {
                let s = C::new(0.0, w);
                let r = poly::eval(&n, s) / poly::eval(&d, s);
                assert!((r.norm() - 1.0).abs() < 1e-12, "{m:?} not all-pass");
                let err = (r - (-tau * s).exp()).norm();
                assert!(err < 0.05, "{m:?} error {err} at {w}");
            }
        }
    }

    #[test]
    fn pade_order_one() {
        let (n, d) = pade(2.0, 1);
        assert_eq!(n, vec![-1.0, 1.0]);
        assert_eq!(d, vec![1.0, 1.0]);
    }
}
