use serde::{Deserialize, Serialize};

use crate::error::{SimError, invalid};
use crate::math::Vec2;
use crate::param::Param;
use crate::rng::CounterRng;

/// Parameters of the white-noise-acceleration target: the nearly-constant-
/// velocity model of the CV filters (and of Stone Soup's
/// `ConstantVelocity` transition), sampled exactly.
///
/// Per axis the state `[p, v]` steps by `F = [1, dt; 0, 1]` plus a
/// Gaussian `w ~ N(0, Q)`, `Q = q [dt³/3, dt²/2; dt²/2, dt]`: the exact
/// discretisation of a white acceleration of density `q`. The start is the
/// scenario's target start; the initial velocity is `speed [cos ψ, sin ψ]`
/// plus `N(0, velocity_std²)` on each axis. Nothing clips the speed, so
/// the motion is exactly the model's, and the model-matched filter is the
/// CV EKF with `accel_psd = q` and `velocity_std` the same as here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WhiteNoiseAccelerationSpec {
    /// Acceleration density `q` (m²/s³), `>= 0`.
    pub accel_psd: f64,
    /// Mean initial speed (m/s), `>= 0`.
    pub speed: Param,
    /// Heading `ψ` (rad) of the mean initial velocity, from +x.
    pub heading: Param,
    /// Spread of the initial velocity on each axis (m/s), `>= 0`.
    pub velocity_std: f64,
}

impl Default for WhiteNoiseAccelerationSpec {
    fn default() -> Self {
        Self {
            accel_psd: 1.0,
            speed: Param::Fixed(0.0),
            heading: Param::Fixed(0.0),
            velocity_std: 5.0,
        }
    }
}

impl WhiteNoiseAccelerationSpec {
    pub(crate) fn validate(&self) -> Result<(), SimError> {
        let check = |field: &str, value: f64| {
            if value.is_finite() && (0.0..=1e4).contains(&value) {
                Ok(())
            } else {
                Err(invalid(
                    format!("target.{field}"),
                    format!("must be finite and within [0, 10000], got {value}"),
                ))
            }
        };
        check("accel_psd", self.accel_psd)?;
        check("velocity_std", self.velocity_std)?;
        self.speed.check_within("target.speed", 0.0, 1e4)?;
        self.heading.check_within("target.heading", -1e3, 1e3)
    }

    /// The per-axis Cholesky factor `[a, 0; b, c]` of the step's `Q`.
    fn noise_factor(&self, dt: f64) -> [f64; 3] {
        let q = self.accel_psd;
        let a = (q * dt * dt * dt / 3.0).sqrt();
        // Q = L Lᵀ: b = (q dt²/2) / a = a · (3 / (2 dt)), c² = q dt − b² = q dt / 4.
        let b = if a > 0.0 { 1.5 * a / dt } else { 0.0 };
        let c = 0.5 * (q * dt).sqrt();
        [a, b, c]
    }

    pub(crate) fn build(
        &self,
        index: usize,
        trials: usize,
        start: Vec2,
        dt: f64,
        mut rng: CounterRng,
    ) -> WhiteNoiseAcceleration {
        let speed = self.speed.value(index, trials, &mut rng);
        let heading = self.heading.value(index, trials, &mut rng);
        let spread = Vec2::new(rng.standard_normal(), rng.standard_normal()) * self.velocity_std;
        WhiteNoiseAcceleration {
            position: start,
            velocity: Vec2::new(heading.cos(), heading.sin()) * speed + spread,
            factor: self.noise_factor(dt),
            dt,
            rng,
        }
    }
}

/// A white-noise-acceleration target's state for one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct WhiteNoiseAcceleration {
    position: Vec2,
    velocity: Vec2,
    /// `[a, b, c]` of [`WhiteNoiseAccelerationSpec::noise_factor`].
    factor: [f64; 3],
    dt: f64,
    rng: CounterRng,
}

impl WhiteNoiseAcceleration {
    /// Position at the current step.
    #[inline]
    pub fn position(&self) -> Vec2 {
        self.position
    }

    /// Velocity at the current step.
    #[inline]
    pub fn velocity(&self) -> Vec2 {
        self.velocity
    }

    /// Moves to the next step: `x ← F x + L n`, two standard normals `n`
    /// per axis (x's, then y's) from the trial's target stream.
    #[inline]
    pub fn advance(&mut self) {
        let [a, b, c] = self.factor;
        let (n1x, n2x) = (self.rng.standard_normal(), self.rng.standard_normal());
        let (n1y, n2y) = (self.rng.standard_normal(), self.rng.standard_normal());
        self.position += self.velocity * self.dt + Vec2::new(a * n1x, a * n1y);
        self.velocity += Vec2::new(b * n1x + c * n2x, b * n1y + c * n2y);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Stream;

    #[test]
    fn the_steps_have_the_models_covariance() {
        let spec = WhiteNoiseAccelerationSpec {
            accel_psd: 2.0,
            velocity_std: 0.0,
            ..Default::default()
        };
        let dt = 0.1;
        let [a, b, c] = spec.noise_factor(dt);
        let q = 2.0;
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs().max(1.0);
        assert!(close(a * a, q * dt * dt * dt / 3.0));
        assert!(close(a * b, q * dt * dt / 2.0));
        assert!(close(b * b + c * c, q * dt));
        // The sampled one-step increments match Q (Monte Carlo, 4σ).
        let n = 20_000;
        let (mut pp, mut pv, mut vv) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let rng = CounterRng::new(7, i, Stream::Target);
            let mut t = spec.build(0, 1, Vec2::zeros(), dt, rng);
            t.advance();
            let (dp, dv) = (t.position().x, t.velocity().x);
            pp += dp * dp;
            pv += dp * dv;
            vv += dv * dv;
        }
        let n = n as f64;
        let (qpp, qpv, qvv) = (q * dt * dt * dt / 3.0, q * dt * dt / 2.0, q * dt);
        // 4 standard errors of a Gaussian product's mean:
        // Var(x y) = E[x²] E[y²] + E[x y]².
        let within = |got: f64, want: f64, sx: f64, sy: f64| {
            (got / n - want).abs() < 4.0 * ((sx * sy + want * want) / n).sqrt()
        };
        assert!(within(pp, qpp, qpp, qpp), "{}", pp / n);
        assert!(within(pv, qpv, qpp, qvv), "{}", pv / n);
        assert!(within(vv, qvv, qvv, qvv), "{}", vv / n);
    }

    #[test]
    fn without_noise_it_is_a_straight_line() {
        let spec = WhiteNoiseAccelerationSpec {
            accel_psd: 0.0,
            velocity_std: 0.0,
            speed: Param::Fixed(3.0),
            heading: Param::Fixed(0.0),
        };
        let mut t = spec.build(
            0,
            1,
            Vec2::new(1.0, 2.0),
            0.5,
            CounterRng::new(0, 0, Stream::Target),
        );
        for _ in 0..4 {
            t.advance();
        }
        assert_eq!(t.position(), Vec2::new(7.0, 2.0));
        assert_eq!(t.velocity(), Vec2::new(3.0, 0.0));
    }

    #[test]
    fn bad_parameters_name_their_field() {
        for (spec, field) in [
            (
                WhiteNoiseAccelerationSpec {
                    accel_psd: -1.0,
                    ..Default::default()
                },
                "target.accel_psd",
            ),
            (
                WhiteNoiseAccelerationSpec {
                    velocity_std: f64::NAN,
                    ..Default::default()
                },
                "target.velocity_std",
            ),
        ] {
            let err = spec.validate().unwrap_err().to_string();
            assert!(err.contains(field), "{err}");
        }
    }
}
