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

/// The documentation's Rust snippets, compiled and run as doc-tests of this
/// crate (`cargo test --doc -p bearing-nav`): every ```` ```rust ```` block
/// of the README, the guide (`docs/guide/`) and the documents in `docs/`.
/// `tests/doc_snippets.rs` checks that every such Markdown file is listed.
#[cfg(doctest)]
pub mod documentation {
    #[doc = include_str!("../README.md")]
    pub struct Readme;
    #[doc = include_str!("../docs/bearing-nav-mode.md")]
    pub struct BearingNavMode;
    #[doc = include_str!("../docs/lstm-kernel.md")]
    pub struct LstmKernel;
    #[doc = include_str!("../docs/pcrb.md")]
    pub struct Pcrb;
    #[doc = include_str!("../docs/sensor-faults.md")]
    pub struct SensorFaults;
    #[doc = include_str!("../docs/spec.md")]
    pub struct Spec;
    #[doc = include_str!("../docs/training.md")]
    pub struct Training;
    #[doc = include_str!("../docs/guide/README.md")]
    pub struct GuideIndex;
    #[doc = include_str!("../docs/guide/getting-started.md")]
    pub struct GuideGettingStarted;
    #[doc = include_str!("../docs/guide/experiments.md")]
    pub struct GuideExperiments;
    #[doc = include_str!("../docs/guide/scenarios.md")]
    pub struct GuideScenarios;
    #[doc = include_str!("../docs/guide/methods.md")]
    pub struct GuideMethods;
    #[doc = include_str!("../docs/guide/sensor-faults.md")]
    pub struct GuideSensorFaults;
    #[doc = include_str!("../docs/guide/replay.md")]
    pub struct GuideReplay;
    #[doc = include_str!("../docs/guide/foxglove.md")]
    pub struct GuideFoxglove;
    #[doc = include_str!("../docs/guide/python.md")]
    pub struct GuidePython;
    #[doc = include_str!("../docs/guide/training.md")]
    pub struct GuideTraining;
    #[doc = include_str!("../docs/guide/libraries.md")]
    pub struct GuideLibraries;
    #[doc = include_str!("../docs/guide/firmware.md")]
    pub struct GuideFirmware;
    #[doc = include_str!("../docs/guide/performance.md")]
    pub struct GuidePerformance;
    #[doc = include_str!("../docs/guide/reliability.md")]
    pub struct GuideReliability;
    #[doc = include_str!("../docs/guide/specification.md")]
    pub struct GuideSpecification;
    #[doc = include_str!("../docs/guide/design.md")]
    pub struct GuideDesign;
    #[doc = include_str!("../docs/c-api.md")]
    pub struct CApi;
    #[doc = include_str!("../docs/teams.md")]
    pub struct Teams;
    #[doc = include_str!("../docs/standoff.md")]
    pub struct Standoff;
    #[doc = include_str!("../docs/targets.md")]
    pub struct Targets;
    #[doc = include_str!("../docs/book/SUMMARY.md")]
    pub struct BookSummary;
}
