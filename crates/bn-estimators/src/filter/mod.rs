//! Bayesian filters for bearing-only tracking: the estimators users of
//! this field compare against (as in Stone Soup or FilterPy), on the same
//! [`Estimator`](crate::Estimator) API as the observers and the LSTM.
//!
//! Every filter here:
//! * tracks the target's world-frame state `[p_T, v_T]` (or an equivalent
//!   parametrisation) with a covariance, returned in the
//!   [`Estimate`](crate::Estimate);
//! * takes its model, noise and prior from one [`FilterConfig`] (defaults
//!   documented there);
//! * treats a non-finite bearing as "no measurement" (predict only);
//! * turns a non-positive-definite innovation variance or covariance into
//!   [`EstimatorError::NumericalFailure`](crate::EstimatorError), never a
//!   panic or a NaN estimate;
//! * allocates nothing (the particle filter's particles are a const
//!   generic array).
//!
//! | filter | type | source |
//! |---|---|---|
//! | EKF | [`Ekf`] | Bar-Shalom, Li, Kirubarajan 2001 |
//! | UKF | [`Ukf`] | Julier & Uhlmann 1997; van der Merwe 2004 |
//! | particle filter | [`ParticleFilter`] | Gordon, Salmond, Smith 1993 |
//! | modified-polar EKF | [`MpEkf`] | Aidala & Hammel 1983 |
//! | pseudo-linear KF | [`Plkf`] ([`PlkfVariant::Plain`]) | Lingren & Gong 1978; Aidala 1979 |
//! | bias-compensated PLKF | [`Plkf`] ([`PlkfVariant::BiasCompensated`]) | after Doğançay 2005 and Nguyen & Doğançay 2017 (first-order compensation derived in [`plkf`]) |
//! | IMM (constant velocity + coordinated turn) | [`Imm`] | Blom & Bar-Shalom 1988; Bar-Shalom, Li, Kirubarajan 2001 §11.6–11.7 |
//! | model-matched EKF (speed, heading, yaw rate, accelerations) | [`NonholonomicEkf`] | the nonholonomic target's own model |
//!
//! Two wrappers serve every filter: [`Recovering`] detects a track that
//! has run away and re-initialises it on the bearing ([`recovery`]), and
//! [`Delayed`] runs a filter behind a sensor whose bearings arrive late
//! ([`delayed`]; the EKF and the nonholonomic EKF model latency
//! themselves).
//!
//! # Conventions
//! At step `k` a filter predicts from `k − 1` (not at the first step), then
//! corrects with the bearing angle of step `k`; the estimate is the
//! posterior at `k`. The motion model is [`ConstantVelocity`] (the IMM
//! adds a [`CoordinatedTurn`] mode), the measurement the bearing angle
//! `atan2(d_y, d_x)` with Gaussian noise.

pub mod config;
pub mod cv;
pub mod delayed;
pub mod ekf;
pub mod fast;
pub mod fusion;
pub mod gaussian;
pub mod imm;
pub mod intersection;
pub mod mp_ekf;
pub mod nonholonomic;
pub mod particle;
pub mod plkf;
pub mod recovery;
pub mod rng;
pub mod ukf;

#[cfg(test)]
pub(crate) mod testing;

pub use config::{FilterConfig, Matrix, State};
pub use cv::ConstantVelocity;
pub use delayed::{Delayed, MAX_DELAY};
pub use ekf::Ekf;
pub use fusion::{FusedEstimator, MAX_FUSED_LAG, TeamBearing};
pub use gaussian::BearingLikelihood;
pub use imm::{CoordinatedTurn, CtMatrix, CtState, Imm, ImmParams};
pub use intersection::EstimateFusion;
pub use mp_ekf::MpEkf;
pub use nonholonomic::{NhMatrix, NhState, NonholonomicEkf, NonholonomicParams};
pub use particle::{ParticleFilter, ParticleParams};
pub use plkf::{Plkf, PlkfVariant};
pub use recovery::{Recovering, RecoveryParams, Restart};
pub use rng::SplitMix64;
pub use ukf::{Ukf, UnscentedParams};
