//! Methods: an estimator paired with a controller, both chosen by name from
//! one [`Registry`].
//!
//! `deghat`, `sui`, `lstm` and `oracle` are estimators with the controller
//! they were published with; `sui-plain` is Sui's estimator with the plain
//! proportional controller; `ESTIMATOR+CONTROLLER` (say `oracle+sui-t-pi`)
//! selects any pair.
//!
//! ```
//! use bn_sim::method::{Method, Registry};
//! let registry = Registry::builtin();
//! let m = registry.method("oracle+sui-t-pi").unwrap();
//! assert_eq!(m.estimator().name, "oracle");
//! assert_eq!(m.controller().name, "sui-t-pi");
//! assert_eq!(registry.method("sui+sui-p").unwrap(), Method::SUI_PLAIN);
//! assert_eq!(Method::SUI_PLAIN.name(), "sui-plain");
//! ```
//!
//! ## Adding an estimator
//!
//! One type implementing [`bn_estimators::Estimator`] (or
//! [`TrialEstimator`](crate::estimator::TrialEstimator) to read the simulator's truth), one constructor and
//! one `static` [`EstimatorEntry`], registered with
//! [`Registry::with_estimator`]. The entry's parameters are read from the
//! scenario's `[estimators.NAME]` table through [`Setup::params`];
//! `examples/custom_estimator.rs` shows a full one.
//!
//! ```
//! use bn_estimators::Deghat;
//! use bn_sim::method::{BuiltEstimator, EstimatorEntry, Registry, Rgb, Setup};
//! use bn_sim::{Models, Scenario, SimError, eval::evaluate};
//!
//! fn build<'a>(setup: &Setup<'a>) -> Result<BuiltEstimator<'a>, SimError> {
//!     let deghat = Deghat::new(24.0, setup.dt(), setup.initial_estimate())?;
//!     Ok(BuiltEstimator::boxed(deghat))
//! }
//!
//! static DEGHAT_24: EstimatorEntry = EstimatorEntry {
//!     name: "deghat-24",
//!     label: "Deghat, k = 24",
//!     about: "Deghat's observer with gain 24",
//!     colour: Rgb(170, 60, 160),
//!     needs_weights: false,
//!     controller: "deghat",
//!     build,
//! };
//!
//! let registry = Registry::builtin().with_estimator(&DEGHAT_24)?;
//! let methods = registry.methods("deghat,deghat-24,deghat-24+torok")?;
//! let mut scenario = Scenario::preset("nonholonomic")?;
//! scenario.trials = 2;
//! scenario.steps = 100;
//! let report = evaluate(&scenario, &methods, &Models::default(), &|_| {})?;
//! assert_eq!(report.summary[2].method.name(), "deghat-24+torok");
//! # Ok::<(), SimError>(())
//! ```

//!
//! ## Modules
//!
//! [`entry`](EstimatorEntry)'s types (the entries, [`Setup`]) and
//! [`built`]'s (what a constructor returns) depend on nothing else here;
//! [`builtin`] and [`filters`] define the project's entries with them;
//! `Method` pairs two entries; [`registry`] collects the entries and reads
//! method names. No module imports one that imports it
//! (`tests/module_graph.rs` checks it).

pub mod built;
pub mod builtin;
mod entry;
pub mod filters;
mod pair;
pub mod registry;
pub mod team;
pub mod tracker;

pub use built::{BuiltController, BuiltEstimator, PairVisitor};
#[cfg(test)]
pub(crate) use entry::field_names;
pub use entry::{
    BuildController, BuildEstimator, ControllerEntry, EstimatorEntry, MethodAlias, Rgb, Setup,
};
pub use pair::Method;
pub use registry::{ParamTable, Registry};
pub use team::Fusion;

/// The methods `bn-cli eval` runs (and `report` tabulates for Table I)
/// when none are named: the paper's three, the oracle floor, every
/// Bayesian filter but the particle filter, which costs about 26 µs a step
/// (some 13 s of the 1000-trial Table I run) and is in the `filters` and
/// `all` groups, then bearing-nav mode: the floor of its control law
/// (`truth`) and the `bearing-nav` pair itself.
pub const DEFAULT_METHODS: &str =
    "deghat,sui,lstm,oracle,ekf,mp-ekf,ukf,plkf,bc-plkf,imm,nh-ekf,truth,bearing-nav";
