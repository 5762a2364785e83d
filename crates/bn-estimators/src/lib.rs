//! # bn-estimators
//!
//! Target estimators for bearing-only tracking and circumnavigation, written
//! for both the host and a vehicle's microcontroller.
//!
//! * `no_std` by default-capable (`default-features = false`), `f32`,
//!   [nalgebra](https://nalgebra.org) with `libm`.
//! * No heap allocation and no panics in any per-step [`Estimator::step`].
//! * Builds for `thumbv7em-none-eabihf`.
//!
//! Every estimator consumes one [`Observation`] per control step (the unit
//! bearing to the target, the agent velocity applied over the previous step
//! and the agent position) and returns an [`Estimate`] (the estimated
//! agent-to-target vector `d̂` and target velocity `v̂_T`, with a
//! [`Covariance`] where the estimator has one). [`Estimator::step`] is
//! fallible (a filter can fail numerically); [`Estimator::update`] is the
//! convenience that never fails.
//!
//! "spec §N" in this crate's documentation means section §N of
//! `docs/spec.md` in the bearing-nav repository, the specification the
//! code follows.
//!
//! Ground truth ("oracle" floors) is not an estimator a vehicle can run: it
//! lives in the simulator (`bn_sim::truth`).
//!
//! | estimator | state | source |
//! |---|---|---|
//! | [`Deghat`] | `p̂_T` | Deghat, Shames, Anderson, Yu, IEEE TAC 2014 |
//! | [`Sui`] | `p̂_T`, `v̂_T` | Sui & Deghat 2024 ("unbiased" estimator) |
//! | [`WindowedLstm`] | last `l` observations | Torok, Deghat, Song (the paper's LSTM) |
//! | [`tracker::Tracker`] | several targets' tracks, from unlabelled scans | GNN or JPDA over range-parameterised EKFs |
//!
//! ```
//! use bn_estimators::{Deghat, Estimator, Observation, math::Vec2};
//!
//! let mut est = Deghat::new(12.0, 0.02, Vec2::new(5.0, 0.0)).unwrap();
//! let obs = Observation {
//!     bearing: Vec2::new(-1.0, 0.0),
//!     agent_velocity: Vec2::zeros(),
//!     agent_position: Vec2::new(15.0, 0.0),
//! };
//! let e = est.update(&obs);
//! assert_eq!(e.relative_position, Vec2::new(-10.0, 0.0));
//! ```
#![no_std]
#![deny(unsafe_code)]

#[cfg(feature = "alloc")]
extern crate alloc;
#[cfg(feature = "std")]
extern crate std;

pub mod deghat;
pub mod error;
pub mod estimator;
pub mod filter;
pub mod lstm;
pub mod math;
pub mod observation;
pub mod sui;
pub mod tracker;

pub use deghat::Deghat;
pub use error::EstimatorError;
pub use estimator::Estimator;
pub use lstm::{LstmModel, WindowedLstm};
pub use observation::{Covariance, Estimate, Observation};
pub use sui::Sui;
