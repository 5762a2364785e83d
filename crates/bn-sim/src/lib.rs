//! # bn-sim
//!
//! The closed-loop simulator of bearing-nav: target models, the bearing
//! sensor, the single-integrator agent, the episode runner and the metrics.
//!
//! The data path of one step (spec §6) is a straight line:
//! target → [`sensor`] → estimator (`bn-estimators`) → controller
//! (`bn-control`) → [`agent`] → [`metrics`]. [`episode::run_episode`] runs
//! it for one (trial, method) pair; [`eval::evaluate`] runs a whole
//! [`Scenario`] for several [`Method`]s, in parallel and deterministically;
//! it runs Deghat's method through [`batch`], eight trials in lock step with
//! bit-identical results.
//!
//! The world is simulated in `f64`; estimators and controllers run in `f32`,
//! as they would on a vehicle.
//!
//! ```
//! use bn_sim::{Method, Models, Scenario, eval::evaluate};
//!
//! let mut scenario = Scenario::preset("nonholonomic").unwrap();
//! scenario.trials = 4;
//! scenario.steps = 200;
//! let report = evaluate(&scenario, &[Method::Deghat, Method::Sui], &Models::default(), &|_| {}).unwrap();
//! assert_eq!(report.trials.len(), 4);
//! ```

extern crate alloc;

pub mod agent;
pub mod batch;
pub mod collect;
pub mod episode;
pub mod error;
pub mod eval;
pub mod lockstep;
pub mod math;
#[cfg(feature = "mcap")]
pub mod mcap_log;
pub mod method;
pub mod metrics;
pub mod models;
pub mod param;
pub mod record;
pub mod rng;
pub mod scenario;
pub mod sensor;
pub mod target;

pub use error::SimError;
pub use method::Method;
pub use models::Models;
pub use scenario::Scenario;
