//! # bearing-nav
//!
//! Bearing-only tracking and circumnavigation of a moving target.
//!
//! This facade re-exports the workspace's libraries so that examples,
//! benches and integration tests can use one dependency:
//!
//! * [`estimators`] (`bn-estimators`): `no_std` target estimators
//!   (Deghat 2014, Sui 2024, a ground-truth oracle).
//! * [`control`] (`bn-control`): circumnavigation controllers.
//! * [`sim`] (`bn-sim`): target models, bearing sensor, closed-loop
//!   episode runner and metrics.
//!
//! "spec §N" in the workspace's documentation (these crates, `tests/`,
//! `examples/`, `configs/`) means section §N of `docs/spec.md` in this
//! repository, the specification the code follows.

pub use bn_control as control;
pub use bn_estimators as estimators;
pub use bn_sim as sim;
