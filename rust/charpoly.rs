//! The closed-loop characteristic function of a PI loop,
//! Δ(s) = s·den(s) + (kp·s + ki)·num(s)·exp(-delay·s),
//! stored as three polynomials of one length so that its coefficients are
//! affine in (kp, ki): p = a + kp·bs + ki·b.
use crate::plant::Plant;
use crate::poly;
use num_complex::Complex64 as C;

#[derive(Debug, Clone)]
pub struct CharPoly {
    /// s·den(s)
    pub a: Vec<f64>,
    /// s·num(s), padded
    pub bs: Vec<f64>,
    /// num(s), padded
    pub b: Vec<f64>,
    pub delay: f64,
}

impl CharPoly {
    pub fn new(plant: &Plant) -> Self {
        Self::from_parts(plant.num(), plant.den(), plant.delay())
    }

    /// The loop under a P controller, den(s) + kp·num(s)·exp(-delay·s): the
    /// PI loop with ki = 0 and the controller's root at s = 0 cancelled.
    /// (ki multiplies a zero polynomial here.)
    pub fn proportional(plant: &Plant) -> Self {
        let a = plant.den().to_vec();
        let len = a.len().max(plant.num().len());
        CharPoly {
            bs: poly::pad(plant.num(), len),
            b: vec![0.0; len],
            a: poly::pad(&a, len),
            delay: plant.delay(),
        }
    }

    fn from_parts(num: &[f64], den: &[f64], delay: f64) -> Self {
        let mut a = den.to_vec();
        a.push(0.0);
        let len = a.len();
        let mut bs = num.to_vec();
        bs.push(0.0);
        CharPoly {
            bs: poly::pad(&bs, len),
            b: poly::pad(num, len),
            a,
            delay,
        }
    }

    /// The same loop seen from z = s + sigma: roots of the result right of
    /// the imaginary axis are roots of Δ right of -sigma.
    pub fn shifted(&self, sigma: f64) -> Self {
        CharPoly {
            a: poly::taylor_shift(&self.a, -sigma),
            bs: poly::taylor_shift(&self.bs, -sigma),
            b: poly::taylor_shift(&self.b, -sigma),
            delay: self.delay,
        }
    }

    /// Coefficients of the delay-free closed-loop polynomial into `out`.
    #[inline]
    pub fn coeffs_into(&self, kp: f64, ki: f64, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.a
                .iter()
                .zip(&self.bs)
                .zip(&self.b)
                .map(|((&a, &bs), &b)| a + kp * bs + ki * b),
        );
    }

    /// Δ(s) and Δ'(s), with the exact delay. Q = kp·bs + ki·b is formed
    /// term by term, not as (kp s + ki)·b: a P loop's `bs` is not s·b.
    pub fn eval_with_derivative(&self, s: C, kp: f64, ki: f64) -> (C, C) {
        let (a, da) = poly::eval_with_derivative(&self.a, s);
        let (mut q, mut dq) = (C::new(0.0, 0.0), C::new(0.0, 0.0));
        for (&bs, &b) in self.bs.iter().zip(&self.b) {
            dq = dq * s + q;
            q = q * s + (kp * bs + ki * b);
        }
        let e = (-self.delay * s).exp();
        (a + q * e, da + (dq - q * self.delay) * e)
    }

    /// The delay-free characteristic polynomial with exp(-delay·s) ≈ pn/pd:
    /// s·den·pd + (kp s + ki)·num·pn, as a `CharPoly` without delay.
    pub fn with_delay_model(&self, pn: &[f64], pd: &[f64]) -> Self {
        let a = poly::mul(&self.a, pd);
        let len = a.len();
        CharPoly {
            bs: poly::pad(poly::strip(&poly::mul(&self.bs, pn)), len),
            b: poly::pad(poly::strip(&poly::mul(&self.b, pn)), len),
            a,
            delay: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p_loop_is_den_plus_kp_num_delayed() {
        let p = Plant::new(&[1.308, 0.5], &[84.347, 19.756, 1.0], 4.896).unwrap();
        let s = C::new(-0.1, 0.3);
        let kp = 2.0;
        let want = poly::eval(p.den(), s) + poly::eval(p.num(), s) * kp * (-4.896 * s).exp();
        let (v, _) = CharPoly::proportional(&p).eval_with_derivative(s, kp, 7.0);
        assert!((v - want).norm() < 1e-12 * want.norm());
    }

    #[test]
    fn derivative_matches_difference() {
        let p = Plant::new(&[1.308, 0.5], &[84.347, 19.756, 1.0], 4.896).unwrap();
        for cp in [CharPoly::new(&p), CharPoly::proportional(&p)] {
            let s = C::new(-0.1, 0.3);
            let h = 1e-6;
            let (_, d) = cp.eval_with_derivative(s, 2.0, 0.3);
            let (vp, _) = cp.eval_with_derivative(s + h, 2.0, 0.3);
            let (vm, _) = cp.eval_with_derivative(s - h, 2.0, 0.3);
            assert!(((vp - vm) / (2.0 * h) - d).norm() < 1e-6 * d.norm());
        }
    }
}
