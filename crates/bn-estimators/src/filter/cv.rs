//! The nearly-constant-velocity motion model (discretised white-noise
//! acceleration), the prediction step of the Gaussian filters.

use super::config::{Matrix, State};
use crate::math::Real;

/// Constant velocity over one period `dt`, driven by white acceleration of
/// density `q` on each axis:
///
/// ```text
/// x⁺ = F x,     F = [I  dt·I; 0  I]
/// Q = q [dt³/3·I  dt²/2·I; dt²/2·I  dt·I]
/// ```
///
/// the same model as Stone Soup's `ConstantVelocity(q)` per axis.
///
/// ```
/// use bn_estimators::filter::{ConstantVelocity, State};
/// let cv = ConstantVelocity::new(0.5, 0.0);
/// let x = cv.predict_mean(&State::new(0.0, 0.0, 2.0, -2.0));
/// assert_eq!(x, State::new(1.0, -1.0, 2.0, -2.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantVelocity {
    /// The period `dt` (s).
    pub dt: Real,
    /// The acceleration density `q` (m²/s³).
    pub accel_psd: Real,
}

impl ConstantVelocity {
    /// The model for period `dt` and acceleration density `q`.
    pub const fn new(dt: Real, accel_psd: Real) -> Self {
        Self { dt, accel_psd }
    }

    /// The transition matrix `F`.
    pub fn transition(&self) -> Matrix {
        let mut f = Matrix::identity();
        f[(0, 2)] = self.dt;
        f[(1, 3)] = self.dt;
        f
    }

    /// The process noise covariance `Q`.
    pub fn process_noise(&self) -> Matrix {
        let (dt, q) = (self.dt, self.accel_psd);
        let (a, b, c) = (q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt);
        let mut m = Matrix::zeros();
        m[(0, 0)] = a;
        m[(1, 1)] = a;
        m[(0, 2)] = b;
        m[(2, 0)] = b;
        m[(1, 3)] = b;
        m[(3, 1)] = b;
        m[(2, 2)] = c;
        m[(3, 3)] = c;
        m
    }

    /// The prior of a filter's step: `(x, P)` predicted over one period,
    /// or as they are at the first step (`started = false`).
    #[inline]
    pub fn prior(&self, started: bool, x: &State, p: &Matrix, q: &Matrix) -> (State, Matrix) {
        if started {
            (self.predict_mean(x), self.predict_covariance(p, q))
        } else {
            (*x, *p)
        }
    }

    /// `F x` without forming `F`.
    #[inline]
    pub fn predict_mean(&self, x: &State) -> State {
        State::new(x[0] + self.dt * x[2], x[1] + self.dt * x[3], x[2], x[3])
    }

    /// `F P Fᵀ + Q` without forming `F`, made exactly symmetric.
    #[inline]
    pub fn predict_covariance(&self, p: &Matrix, q: &Matrix) -> Matrix {
        let dt = self.dt;
        // F P: rows 0,1 gain dt × rows 2,3.
        let mut fp = *p;
        for j in 0..4 {
            fp[(0, j)] += dt * p[(2, j)];
            fp[(1, j)] += dt * p[(3, j)];
        }
        // (F P) Fᵀ: columns 0,1 gain dt × columns 2,3.
        let mut out = fp;
        for i in 0..4 {
            out[(i, 0)] += dt * fp[(i, 2)];
            out[(i, 1)] += dt * fp[(i, 3)];
        }
        super::gaussian::symmetrised(&(out + q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_prediction_matches_the_matrices() {
        let cv = ConstantVelocity::new(0.02, 3.0);
        let p = Matrix::new(
            4.0, 0.5, 0.1, 0.2, 0.5, 3.0, 0.3, 0.1, 0.1, 0.3, 2.0, 0.4, 0.2, 0.1, 0.4, 1.0,
        );
        let q = cv.process_noise();
        let f = cv.transition();
        let slow = f * p * f.transpose() + q;
        assert!((cv.predict_covariance(&p, &q) - slow).abs().max() < 1e-6);
        let x = State::new(1.0, 2.0, 3.0, 4.0);
        assert_eq!(cv.predict_mean(&x), f * x);
        assert!((q - q.transpose()).abs().max() == 0.0);
    }
}
