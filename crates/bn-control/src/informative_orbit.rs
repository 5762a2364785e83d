//! The information-seeking orbit: the exact orbit law, free to move its
//! radius inside a band `d* ± δ` where that reduces the predicted position
//! covariance (see `docs/standoff.md`).

use bn_estimators::math::Vec2;

use crate::controller::{ControlInput, Controller};
use crate::error::{ControlError, check_positive};
use crate::exact::ExactOrbitController;
use crate::gains::Gains;
use crate::information::{self, assumed_covariance, horizon_trace, process_noise};

/// The most radii an [`InformativeOrbitController`] compares.
pub const MAX_RADII: usize = information::MAX_CANDIDATES as usize;

/// The exact orbit law ([`ExactOrbitController`]) at one of `radii`
/// radii `d* + δ i / ((radii − 1) / 2)`, `i ∈ [−(radii − 1)/2, (radii − 1)/2]`,
/// chosen afresh each step: the one whose next `horizon_steps` bearings,
/// on that orbit (the range closing as `e^(−k_r dt)` per step, the agent
/// turning at `k_t` m/s about the target), leave the smallest predicted
/// position-covariance trace under a constant-velocity model (the
/// criterion of `standoff-info`; ties keep the radius nearest `d*`). The
/// estimate's covariance is the prior (an assumed one where it has none).
///
/// ```
/// use bn_control::{Controller, ControlInput, Gains, InformativeOrbitController};
/// use bn_estimators::{Covariance, Estimate, math::Vec2};
/// let mut ctrl = InformativeOrbitController::new(Gains::PAPER, 0.02, 1.0, 5, 5, 2.0, 0.01).unwrap();
/// let estimate = Estimate::new(Vec2::new(10.0, 0.0), Vec2::zeros())
///     .with_covariance(Covariance::identity());
/// let u = ctrl.control(&ControlInput { step: 0, bearing: Vec2::new(1.0, 0.0), estimate });
/// // A closer orbit informs more: the inner edge of the band.
/// assert_eq!(ctrl.last_offset(), -1.0);
/// assert!(u.norm() > 50.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InformativeOrbitController {
    laws: [ExactOrbitController; MAX_RADII],
    offsets: [f32; MAX_RADII],
    radii: usize,
    gains: Gains,
    dt: f32,
    decay: f32,
    horizon_steps: u32,
    noise: bn_estimators::Covariance,
    bearing_std: f32,
    last: usize,
}

impl InformativeOrbitController {
    /// The law for gains `gains` at period `dt`, band `δ = band` (m, in
    /// `(0, d*)`), `radii` radii (odd, `3..=`[`MAX_RADII`]), a horizon of
    /// `horizon_steps` steps (`1..=50`), the criterion's acceleration PSD
    /// `accel_psd` (m²/s³) and bearing noise `bearing_std` (rad).
    ///
    /// # Errors
    /// [`ControlError::BadParameter`] naming the bad setting.
    pub fn new(
        gains: Gains,
        dt: f32,
        band: f32,
        radii: u32,
        horizon_steps: u32,
        accel_psd: f32,
        bearing_std: f32,
    ) -> Result<Self, ControlError> {
        let gains = gains.validated()?;
        let dt = check_positive("dt", dt)?;
        check_positive("band", band)?;
        if band >= gains.d_star {
            return Err(ControlError::BadParameter {
                name: "band",
                value: band,
            });
        }
        information::check_counts(horizon_steps, "radii", radii)?;
        let accel_psd = check_positive("accel_psd", accel_psd)?;
        let bearing_std = check_positive("bearing_std", bearing_std)?;
        let base = ExactOrbitController::new(gains, dt)?;
        let mut laws = [base; MAX_RADII];
        let mut offsets = [0.0; MAX_RADII];
        for c in 0..radii {
            // Ties keep the radius nearest d*.
            let offset = information::spread(band, c, radii);
            let at = Gains {
                d_star: gains.d_star + offset,
                ..gains
            };
            laws[c as usize] = ExactOrbitController::new(at, dt)?;
            offsets[c as usize] = offset;
        }
        Ok(Self {
            laws,
            offsets,
            radii: radii as usize,
            gains,
            dt,
            decay: libm::expf(-gains.k_r * dt),
            horizon_steps,
            noise: process_noise(accel_psd, dt),
            bearing_std,
            last: 0,
        })
    }

    /// The radius offset (m, from `d*`) chosen at the last step.
    pub fn last_offset(&self) -> f32 {
        self.offsets[self.last]
    }
}

impl Controller for InformativeOrbitController {
    fn control(&mut self, input: &ControlInput) -> Vec2 {
        let e = &input.estimate;
        let mut range = e.range();
        let towards = if range > 0.0 && range.is_finite() {
            e.relative_position / range
        } else {
            range = self.gains.d_star;
            input.bearing
        };
        let start = libm::atan2f(-towards.y, -towards.x);
        let prior = e
            .covariance
            .filter(|p| p.iter().all(|x| x.is_finite()))
            .unwrap_or_else(|| assumed_covariance(e, range, self.bearing_std));
        let r2 = self.bearing_std * self.bearing_std;
        let mut best = (f32::INFINITY, 0);
        for (i, law) in self.laws[..self.radii].iter().enumerate() {
            let radius = law.gains().d_star;
            let turn = self.gains.k_t * self.dt / radius;
            let (mut r, mut psi) = (range, start);
            let score = horizon_trace(&prior, &self.noise, r2, self.dt, self.horizon_steps, |_| {
                r = radius + (r - radius) * self.decay;
                psi += turn;
                (psi, r)
            });
            if score < best.0 {
                best = (score, i);
            }
        }
        self.last = best.1;
        self.laws[best.1].control(input)
    }

    fn reset(&mut self) {
        self.last = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bn_estimators::Estimate;
    use bn_estimators::observation::Covariance;

    #[test]
    fn rejects_bad_settings() {
        let new = |band, radii, h| {
            InformativeOrbitController::new(Gains::PAPER, 0.02, band, radii, h, 2.0, 0.01)
        };
        assert!(new(1.0, 5, 5).is_ok());
        assert!(new(10.0, 5, 5).is_err());
        assert!(new(0.0, 5, 5).is_err());
        assert!(new(1.0, 4, 5).is_err());
        assert!(new(1.0, 11, 5).is_err());
        assert!(new(1.0, 5, 0).is_err());
    }

    #[test]
    fn it_flies_one_of_its_orbits() {
        let mut ctrl =
            InformativeOrbitController::new(Gains::PAPER, 0.02, 1.0, 5, 5, 2.0, 0.01).unwrap();
        let input = ControlInput {
            step: 0,
            bearing: Vec2::new(1.0, 0.0),
            estimate: Estimate::new(Vec2::new(10.0, 0.0), Vec2::new(3.0, 1.0))
                .with_covariance(Covariance::identity()),
        };
        let u = ctrl.control(&input);
        let offset = ctrl.last_offset();
        let at = Gains {
            d_star: 10.0 + offset,
            ..Gains::PAPER
        };
        let mut plain = ExactOrbitController::new(at, 0.02).unwrap();
        assert_eq!(u, plain.control(&input));
        assert!((-1.0..=1.0).contains(&offset));
    }
}
