//! Where the report's weights come from, and how each experiment's models
//! are loaded; the plan itself is `bn_sim::experiments`.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use bn_sim::experiments::{Trajectory, TrajectorySpec};
use bn_sim::record::MethodRun;
use bn_sim::{Method, Models, Scenario};

use crate::eval::methods_and_models;

/// The weights file `name` in `dir`, which must exist.
pub fn weights_path(dir: &Path, name: &str) -> Result<PathBuf> {
    let path = dir.join(name);
    if !path.is_file() {
        bail!(
            "the report needs the weights `{}`, which do not exist; train them with \
             `cargo run --release -p bn-cli --features train -- train --config configs/{}.toml --out weights/{name}` \
             or pass --weights-dir",
            path.display(),
            name.trim_end_matches(".safetensors")
        );
    }
    Ok(path)
}

/// Models and methods of one experiment, with its weights loaded and
/// checked against the scenario.
pub fn load(
    scenario: &Scenario,
    methods: &[Method],
    weights: Option<&str>,
    dir: &Path,
) -> Result<(Vec<Method>, Models)> {
    let names: Vec<_> = methods.iter().map(|m| m.name()).collect();
    let path = weights.map(|w| weights_path(dir, w)).transpose()?;
    methods_and_models(Some(&names.join(",")), path.as_deref(), scenario)
}

/// Records a trajectory spec's runs with weights from `dir`.
pub fn record(spec: &TrajectorySpec, dir: &Path) -> Result<(Trajectory, Vec<MethodRun>)> {
    bn_sim::experiments::record(spec, |scenario, method, weights| {
        load(scenario, &[method], weights, dir).map(|(_, models)| models)
    })
    .map_err(|e: anyhow::Error| e.context(format!("recording `{}`", spec.id)))
}
