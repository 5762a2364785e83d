//! # bn-sim
//!
//! The closed-loop simulator of bearing-nav: target models, the bearing
//! sensor, the single-integrator agent, the episode loop, the metrics, the
//! registry of methods and the runners.
//!
//! "spec §N" in this crate's documentation means section §N of
//! `docs/spec.md` in the bearing-nav repository, the specification the
//! code follows; "seed §II-C" is Section II-C of the paper itself (Torok,
//! Deghat, Song, arXiv 2504.19463).
//!
//! The data path of one step (spec §6) is a straight line:
//! target → [`sensor`] → estimator (`bn-estimators`) → controller
//! (`bn-control`) → [`agent`] → [`metrics`]. The [`episode`] module alone
//! steps the world: [`episode::Episode`] one trial, [`episode::EpisodeLanes`]
//! several in lock step (the same laws, bit for bit); runners differ only in
//! what they put between its `measure` and `act` (the estimator and
//! controller, the training schedule's mixing, a recorder) and the batch
//! width. [`episode::run_episode`] runs one (trial, method) pair;
//! [`runner::summarize_trials`] runs many trials of one method by the one
//! execution policy (Deghat through the lane runner [`batch`], the LSTM in
//! [`lockstep`] for large models, everything else trial by trial), and
//! [`eval::evaluate`] runs a whole [`Scenario`] for several [`Method`]s
//! with it, in parallel and deterministically.
//!
//! A [`Method`] is an estimator paired with a controller, both chosen by
//! name from the [`method::Registry`]; their parameters come from the
//! scenario's `[estimators.NAME]` and `[controllers.NAME]` tables. See
//! [`method`] for picking a pair and adding an estimator.
//!
//! Every law (estimator, controller, agent, bearing, errors, loss of track,
//! target motion) has one home, written on scalars or over a lane count, so
//! that the lane runner calls the same code as the per-trial runner and
//! stays bit-identical to it.
//!
//! The modules form layers, and imports only go down
//! (`tests/module_graph.rs` checks it):
//!
//! | layer | modules |
//! |---|---|
//! | basics | [`error`], [`input`], [`limits`], [`math`], [`rng`], [`param`] |
//! | world | [`target`], [`sensor`], [`agent`], [`team`], [`targets`], [`scan`], [`network`], [`standoff`], [`scenario`], [`grid`], [`models`] |
//! | loop | [`estimator`], [`fusion`], [`tracker`], [`truth`], [`tracking_metrics`], [`metrics`], [`gospa`], [`episode`] |
//! | methods | [`method`] |
//! | runners | [`batch`], [`lockstep`], [`collect`], [`runner`] |
//! | outputs | [`eval`], [`record`], `mcap_log` (feature `mcap`), `live` (feature `live`), [`experiments`], [`pcrb`] |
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
//! let methods = bn_sim::method::Registry::builtin().methods("deghat,oracle+sui-t-pi").unwrap();
//! let report = evaluate(&scenario, &methods, &Models::default(), &|_| {}).unwrap();
//! assert_eq!(report.trials.len(), 4);
//! assert_eq!(report.methods[1].name(), "oracle+sui-t-pi");
//! ```

extern crate alloc;

pub mod agent;
pub mod batch;
pub mod collect;
pub mod episode;
pub mod error;
pub mod estimator;
pub mod eval;
pub mod experiments;
pub mod fusion;
pub mod gospa;
pub mod grid;
pub mod input;
pub mod limits;
#[cfg(feature = "live")]
pub mod live;
pub mod lockstep;
pub mod math;
#[cfg(feature = "mcap")]
pub mod mcap_log;
pub mod method;
pub mod metrics;
pub mod models;
pub mod network;
pub mod param;
pub mod pcrb;
pub mod record;
pub mod replay;
pub mod rng;
pub mod runner;
pub mod scan;
pub mod scan_record;
pub mod scenario;
pub mod scenario_dump;
pub mod sensor;
pub mod standoff;
pub mod target;
pub mod targets;
pub mod team;
pub mod tracker;
pub mod tracking_metrics;
pub mod truth;

pub use error::SimError;
pub use method::Method;
pub use models::Models;
pub use scenario::Scenario;
