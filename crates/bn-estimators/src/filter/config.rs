//! What every Bayesian filter is configured with: the time step, the
//! noise levels and the Gaussian prior.

use crate::error::{EstimatorError, check_dt};
use crate::math::{Real, Vec2, is_finite};

/// A filter's state `[p_Tx, p_Ty, v_Tx, v_Ty]` (target position and
/// velocity in the world frame).
pub type State = nalgebra::Vector4<Real>;

/// A 4 × 4 matrix over the state (covariances, transitions).
pub type Matrix = nalgebra::Matrix4<Real>;

/// The model, noise and prior shared by the Bayesian filters.
///
/// * Motion: nearly constant velocity driven by white acceleration of
///   power spectral density [`accel_psd`](Self::accel_psd) (`q`, m²/s³) on
///   each axis (see [`crate::filter::cv`]).
/// * Measurement: the bearing angle `β = atan2(d_y, d_x)` with Gaussian
///   noise of standard deviation [`bearing_std`](Self::bearing_std) (rad).
/// * Prior: `N([p̂_T(0), v̂_T(0)], diag(σ_p², σ_p², σ_v², σ_v²))`.
///
/// ```
/// use bn_estimators::filter::FilterConfig;
/// use bn_estimators::math::Vec2;
/// let c = FilterConfig::new(0.02, Vec2::new(5.0, 0.0));
/// assert!(c.validated().is_ok());
/// assert!(FilterConfig { bearing_std: 0.0, ..c }.validated().is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterConfig {
    /// Control period `dt` (s).
    pub dt: Real,
    /// White-acceleration spectral density `q` of the motion model (m²/s³).
    pub accel_psd: Real,
    /// Standard deviation of the bearing angle noise (rad).
    pub bearing_std: Real,
    /// Prior mean of the target position `p̂_T(0)` (m).
    pub initial_position: Vec2,
    /// Prior mean of the target velocity `v̂_T(0)` (m/s).
    pub initial_velocity: Vec2,
    /// Prior standard deviation of each position component `σ_p` (m).
    pub position_std: Real,
    /// Prior standard deviation of each velocity component `σ_v` (m/s).
    pub velocity_std: Real,
    /// Outlier gate: a bearing whose normalised innovation `ν² / S`
    /// exceeds this χ² (1 degree of freedom) threshold is rejected as an
    /// outlier and the step only predicts. A huge value (say 1e30) turns
    /// gating off.
    pub innovation_gate: Real,
    /// How a far bearing is weighed: behind the gate above (the default)
    /// or by a heavy-tailed likelihood, which ignores the gate
    /// ([`BearingLikelihood`](super::gaussian::BearingLikelihood)).
    pub likelihood: super::gaussian::BearingLikelihood,
}

impl FilterConfig {
    /// Default white-acceleration density `q` (m²/s³): a target whose
    /// acceleration of a few m/s² changes every second or two.
    pub const DEFAULT_ACCEL_PSD: Real = 10.0;
    /// Default bearing noise (rad): about 0.57°.
    pub const DEFAULT_BEARING_STD: Real = 0.01;
    /// Default prior position spread (m): half the desired orbit radius.
    pub const DEFAULT_POSITION_STD: Real = 5.0;
    /// Default prior velocity spread (m/s).
    pub const DEFAULT_VELOCITY_STD: Real = 5.0;
    /// Default outlier gate on `ν²/S`: 30, about 5.5 standard deviations.
    /// Loose on purpose: through a target's turns these constant-velocity
    /// filters are overconfident, and a tight gate then rejects the very
    /// bearings that would pull them back (measured on Table I's targets
    /// with 0.01 rad of bearing noise: at the 99.9 % point, 10.83, the EKF
    /// diverged in some trials; at 30 it matched the ungated filter). The
    /// particle filter, whose gate is a soft floor on its likelihood, does
    /// better with 10.83 (`bn-sim`'s `pf` entry uses that).
    pub const DEFAULT_INNOVATION_GATE: Real = 30.0;
    /// The particle filter's recommended gate (its likelihood floor): the
    /// 99.9 % point of χ² with one degree of freedom.
    pub const PARTICLE_INNOVATION_GATE: Real = 10.83;

    /// The defaults above, at period `dt`, with the prior centred on
    /// `initial_position` and a zero velocity.
    pub const fn new(dt: Real, initial_position: Vec2) -> Self {
        Self {
            dt,
            accel_psd: Self::DEFAULT_ACCEL_PSD,
            bearing_std: Self::DEFAULT_BEARING_STD,
            initial_position,
            initial_velocity: Vec2::new(0.0, 0.0),
            position_std: Self::DEFAULT_POSITION_STD,
            velocity_std: Self::DEFAULT_VELOCITY_STD,
            innovation_gate: Self::DEFAULT_INNOVATION_GATE,
            likelihood: super::gaussian::BearingLikelihood::Gated,
        }
    }

    /// The configuration, checked: `dt`, the noise levels and the prior
    /// spreads finite and positive (`q` may be zero), the prior mean finite.
    pub fn validated(self) -> Result<Self, EstimatorError> {
        check_dt(self.dt)?;
        let positive = |name: &'static str, value: Real| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(EstimatorError::BadGain { name, value })
            }
        };
        if !(self.accel_psd.is_finite() && self.accel_psd >= 0.0) {
            return Err(EstimatorError::BadGain {
                name: "accel_psd",
                value: self.accel_psd,
            });
        }
        positive("bearing_std", self.bearing_std)?;
        positive("position_std", self.position_std)?;
        positive("velocity_std", self.velocity_std)?;
        if self.innovation_gate.is_nan() || self.innovation_gate <= 0.0 {
            return Err(EstimatorError::BadGain {
                name: "innovation_gate",
                value: self.innovation_gate,
            });
        }
        self.likelihood.validated()?;
        if !is_finite(&self.initial_position) {
            return Err(EstimatorError::NonFiniteInitialState("target position"));
        }
        if !is_finite(&self.initial_velocity) {
            return Err(EstimatorError::NonFiniteInitialState("target velocity"));
        }
        Ok(self)
    }

    /// The prior mean `[p̂_T(0), v̂_T(0)]`.
    pub fn initial_state(&self) -> State {
        State::new(
            self.initial_position.x,
            self.initial_position.y,
            self.initial_velocity.x,
            self.initial_velocity.y,
        )
    }

    /// The prior covariance `diag(σ_p², σ_p², σ_v², σ_v²)`.
    pub fn initial_covariance(&self) -> Matrix {
        let p = self.position_std * self.position_std;
        let v = self.velocity_std * self.velocity_std;
        Matrix::from_diagonal(&State::new(p, p, v, v))
    }

    /// The bearing noise variance `R = σ_β²`.
    pub fn bearing_variance(&self) -> Real {
        self.bearing_std * self.bearing_std
    }
}
