//! # bn-control
//!
//! Circumnavigation controllers: each turns the bearing `φ(k)` and an
//! [`Estimate`](bn_estimators::Estimate) into the agent's velocity command `u(k)`. Controllers see only
//! bearings and estimates (and, with several targets, the confirmed tracks
//! through [`Controller::observe_tracks`]), never the simulator's truth.
//!
//! "spec §N" in this crate's documentation means section §N of
//! `docs/spec.md` in the bearing-nav repository, the specification the
//! code follows.
//!
//! | controller | law | used by |
//! |---|---|---|
//! | [`TorokController`] | `k_t φ̄ + k_r(‖d̂‖ − d*) φ + v̂_T`, tangential only while `k < l` | the LSTM method (paper eq. 2) |
//! | [`DeghatController`] | `k_r(‖d̂‖ − d*) φ + k_t φ̄` | Deghat 2014 |
//! | [`SuiController`] | Sui-T-PI (default) or the plain P variant | Sui 2024 |
//! | [`ExactOrbitController`] | the velocity that puts the agent on the orbit one step ahead | bearing-nav mode |
//! | [`InformativeOrbitController`] | the exact orbit law at the radius in `d* ± δ` that minimises the predicted position covariance | the information-seeking orbit |
//! | [`EncloseController`] | the exact orbit law about the confirmed tracks' centroid, at `R = max_i ‖p̂_i − c‖ + d*` | enclosing a group of targets |
//! | [`StandoffController`] | hold `d*` at an angle `θ*` to the target's heading, by pursuit, a weave or an information criterion | stand-off tracking |
//!
//! `no_std`, `f32`, no allocation and no panics in [`Controller::control`].
//!
//! ```
//! use bn_control::{Controller, ControlInput, DeghatController, Gains};
//! use bn_estimators::{Estimate, math::Vec2};
//!
//! let mut ctrl = DeghatController::new(Gains::PAPER).unwrap();
//! let u = ctrl.control(&ControlInput {
//!     step: 0,
//!     bearing: Vec2::new(-1.0, 0.0),
//!     estimate: Estimate::new(Vec2::new(-10.0, 0.0), Vec2::zeros()),
//! });
//! assert_eq!(u, Vec2::new(0.0, 60.0)); // on the orbit: tangential only
//! ```
#![no_std]
#![forbid(unsafe_code)]

#[cfg(feature = "std")]
extern crate std;

pub mod controller;
pub mod deghat;
pub mod enclose;
pub mod error;
pub mod exact;
pub mod gains;
mod information;
pub mod informative_orbit;
pub mod standoff;
pub mod sui;
pub mod team;
pub mod torok;

pub use controller::{ControlInput, Controller, TrackInput};
pub use deghat::DeghatController;
pub use enclose::{EncloseController, Group};
pub use error::ControlError;
pub use exact::{ExactOrbitController, Steering};
pub use gains::Gains;
pub use informative_orbit::InformativeOrbitController;
pub use standoff::{InfoSeeking, StandoffController, StandoffGeometry, StandoffLaw, Weave};
pub use sui::{SuiController, SuiVariant};
pub use team::OrbitGap;
pub use torok::TorokController;
