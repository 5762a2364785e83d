//! The paper's experiments as `eval` runs: what each one runs, with which
//! weights, the single recorded trials behind the trajectory figures, and
//! the key of what produced each one's data ([`Experiment::key`],
//! [`TrajectorySpec::key`]), with which a report decides whether an earlier
//! report's data can be reused. `bn-cli report` runs this plan (and keeps
//! the keys, with a hash of every file, in its `manifest.json`); tests and
//! other front ends can run it too.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::error::SimError;
use crate::grid::Grid;
use crate::method::Method;
use crate::models::Models;
use crate::record::{MethodRun, record_methods};
use crate::scenario::Scenario;

/// The shipped model (k_t = 60, k_r = 10, no noise).
pub const WEIGHTS_MAIN: &str = "lstm-h64.safetensors";
/// The fast-target model (k_t = 25, k_r = 4).
pub const WEIGHTS_FAST: &str = "lstm-h64-fast.safetensors";
/// The learned estimator of bearing-nav mode: partial windows (estimates
/// from step 0), validated with the exact orbit law.
pub const WEIGHTS_K0: &str = "lstm-h64-k0.safetensors";
/// The learned pair the report runs with [`WEIGHTS_K0`].
pub const LEARNED_METHOD: &str = "lstm+exact-orbit";

/// A noise level σ of the report, its scenario file and the model run at it.
pub type NoiseLevel = (f64, &'static str, &'static str);

/// Table II's noise levels, each with its scenario file and model.
pub const NOISE_LEVELS: [NoiseLevel; 4] = [
    (
        0.0,
        include_str!("../../../configs/eval/table2-sigma00.toml"),
        WEIGHTS_MAIN,
    ),
    (
        0.1,
        include_str!("../../../configs/eval/table2-sigma01.toml"),
        "lstm-h64-noise01.safetensors",
    ),
    (
        0.2,
        include_str!("../../../configs/eval/table2-sigma02.toml"),
        "lstm-h64-noise02.safetensors",
    ),
    (
        0.3,
        include_str!("../../../configs/eval/table2-sigma03.toml"),
        "lstm-h64-noise03.safetensors",
    ),
];

/// Table II's trials with the noise on the sensor (the controller sees it
/// too) instead of the network's input, per σ > 0: the scenario file and
/// that σ's model (`configs/eval/table2-sensor-sigmaNN.toml`).
pub const SENSOR_NOISE_LEVELS: [NoiseLevel; 3] = [
    (
        0.1,
        include_str!("../../../configs/eval/table2-sensor-sigma01.toml"),
        "lstm-h64-noise01.safetensors",
    ),
    (
        0.2,
        include_str!("../../../configs/eval/table2-sensor-sigma02.toml"),
        "lstm-h64-noise02.safetensors",
    ),
    (
        0.3,
        include_str!("../../../configs/eval/table2-sensor-sigma03.toml"),
        "lstm-h64-noise03.safetensors",
    ),
];

/// Table II's noise levels with a model of the learned pair (the exact law
/// steering by the controller's true bearing), per σ: the scenario file
/// (`configs/eval/table2-learned-sigmaNN.toml`) and that σ's model.
pub const LEARNED_NOISE_LEVELS: [NoiseLevel; 2] = [
    (
        0.2,
        include_str!("../../../configs/eval/table2-learned-sigma02.toml"),
        "lstm-h64-k0-noise02.safetensors",
    ),
    (
        0.3,
        include_str!("../../../configs/eval/table2-learned-sigma03.toml"),
        "lstm-h64-k0-noise03.safetensors",
    ),
];

/// One swept grid of the report (`configs/eval/FAMILY-NAME.toml`): a
/// sensor-fault grid ([`FAULT_GRIDS`]) or a team sweep ([`TEAM_GRIDS`]).
#[derive(Debug, Clone, Copy)]
pub struct ReportGrid {
    /// The family, the file name's first part (`faults`, `teams`).
    pub family: &'static str,
    /// File-name part and id suffix (`FAMILY-NAME-II`).
    pub name: &'static str,
    /// What the grid steps or holds fixed, for a table or figure.
    pub title: &'static str,
    /// The grid's scenario document (TOML).
    pub document: &'static str,
}

/// A sensor-fault grid of the report (`configs/eval/faults-NAME.toml`).
pub type FaultGrid = ReportGrid;

/// A sweep of the report's teams section (`configs/eval/teams-NAME.toml`,
/// docs/teams.md).
pub type TeamGrid = ReportGrid;

impl ReportGrid {
    /// The grid as written in its file.
    pub fn grid(&self) -> Result<Grid, SimError> {
        embedded_grid(self.document, &format!("{}-{}", self.family, self.name))
    }

    /// The id of point `index` in the report's plan.
    pub fn point_id(&self, index: usize) -> String {
        format!("{}-{}-{index:02}", self.family, self.name)
    }
}

/// An embedded grid document (`configs/eval/STEM.toml`), parsed and its
/// points checked.
fn embedded_grid(doc: &str, stem: &str) -> Result<Grid, SimError> {
    Grid::from_value(document(doc)?)?.ok_or_else(|| SimError::Document {
        message: format!("configs/eval/{stem}.toml has no [grid] table"),
    })
}

/// The sensor-fault grids, one fault stepped at a time.
pub const FAULT_GRIDS: [FaultGrid; 7] = [
    ReportGrid {
        family: "faults",
        name: "noise",
        title: "Bearing noise",
        document: include_str!("../../../configs/eval/faults-noise.toml"),
    },
    ReportGrid {
        family: "faults",
        name: "dropout",
        title: "Dropouts (bursts of 5)",
        document: include_str!("../../../configs/eval/faults-dropout.toml"),
    },
    ReportGrid {
        family: "faults",
        name: "burst",
        title: "Burst length (10 % dropped)",
        document: include_str!("../../../configs/eval/faults-burst.toml"),
    },
    ReportGrid {
        family: "faults",
        name: "outlier",
        title: "Outliers",
        document: include_str!("../../../configs/eval/faults-outlier.toml"),
    },
    ReportGrid {
        family: "faults",
        name: "latency",
        title: "Latency",
        document: include_str!("../../../configs/eval/faults-latency.toml"),
    },
    ReportGrid {
        family: "faults",
        name: "bias",
        title: "Bearing bias",
        document: include_str!("../../../configs/eval/faults-bias.toml"),
    },
    ReportGrid {
        family: "faults",
        name: "velocity",
        title: "Agent-velocity noise",
        document: include_str!("../../../configs/eval/faults-velocity.toml"),
    },
];

/// The combined "field" sensor (`configs/eval/faults-field.toml`).
pub const FAULTS_FIELD: &str = include_str!("../../../configs/eval/faults-field.toml");

/// The stand-off experiment's scenario (`configs/eval/standoff.toml`):
/// Table I's targets, 0.01 rad of bearing noise, the agent to stay behind.
pub const STANDOFF: &str = include_str!("../../../configs/eval/standoff.toml");

/// The stand-off experiment's methods: the three stand-off laws on the
/// nonholonomic EKF, and bearing-nav's orbit beside them.
pub const STANDOFF_METHODS: &str =
    "nh-ekf+standoff-pursuit,nh-ekf+standoff-weave,nh-ekf+standoff-info,bearing-nav";

/// The several-targets experiments (docs/targets.md): their ids, configs
/// and methods, each at Table II's trial count (500). The three-agent case
/// is also run without clutter, with 5 false bearings per scan and with
/// P_D 0.7, for the report's GOSPA curves.
pub const TARGETS: [(&str, &str, &str, &str); 5] = [
    (
        "targets-2",
        "configs/eval/targets-2.toml",
        include_str!("../../../configs/eval/targets-2.toml"),
        "gnn-ekf,jpda-ekf,bearing-nav",
    ),
    (
        "targets-3-team",
        "configs/eval/targets-3-team.toml",
        include_str!("../../../configs/eval/targets-3-team.toml"),
        TARGETS_TEAM_METHODS,
    ),
    (
        "targets-3-team-clutter0",
        "configs/eval/targets-3-team-clutter0.toml",
        include_str!("../../../configs/eval/targets-3-team-clutter0.toml"),
        TARGETS_TEAM_METHODS,
    ),
    (
        "targets-3-team-clutter5",
        "configs/eval/targets-3-team-clutter5.toml",
        include_str!("../../../configs/eval/targets-3-team-clutter5.toml"),
        TARGETS_TEAM_METHODS,
    ),
    (
        "targets-3-team-pd07",
        "configs/eval/targets-3-team-pd07.toml",
        include_str!("../../../configs/eval/targets-3-team-pd07.toml"),
        TARGETS_TEAM_METHODS,
    ),
];

/// The methods of the three-agent several-targets experiments: each agent
/// alone, and one tracker fed every scan, by GNN and by JPDA.
pub const TARGETS_TEAM_METHODS: &str = "gnn-ekf,central:gnn-ekf,central:jpda-ekf";

/// The team sweeps, each at Table I's trial count: the team's size on a
/// perfect network, then the message loss with no latency and with 2
/// steps of it (three agents); all with 0.01 rad of bearing noise.
pub const TEAM_GRIDS: [TeamGrid; 3] = [
    ReportGrid {
        family: "teams",
        name: "agents",
        title: "0.01 rad, perfect network",
        document: include_str!("../../../configs/eval/teams-agents.toml"),
    },
    ReportGrid {
        family: "teams",
        name: "loss",
        title: "3 agents, 0.01 rad, no latency",
        document: include_str!("../../../configs/eval/teams-loss.toml"),
    },
    ReportGrid {
        family: "teams",
        name: "loss-latency2",
        title: "3 agents, 0.01 rad, 2 steps of latency",
        document: include_str!("../../../configs/eval/teams-loss-latency2.toml"),
    },
];

/// The teams section's exact-bearings case: its id, config and document
/// (three agents, a perfect network; `configs/eval/team-3.toml`).
pub const TEAM_EXACT: (&str, &str, &str) = (
    "teams-exact",
    "configs/eval/team-3.toml",
    include_str!("../../../configs/eval/team-3.toml"),
);

/// The methods of the teams section: the classical system (Deghat's
/// observer with the ring law), bearing-nav on each agent alone, and
/// bearing-nav fed every agent's bearings, centrally and per agent.
pub const TEAM_METHODS: &str = "deghat,bearing-nav,central:bearing-nav,distributed:bearing-nav";

/// The methods of the fault grids: the paper's three, the Bayesian
/// filters that the field compares, and bearing-nav.
pub const FAULT_METHODS: &str = "deghat,sui,lstm,ekf,ukf,imm,bearing-nav";

/// The three fast-target patterns (spec §4(e)).
pub const FAST_PRESETS: [&str; 3] = ["fast-constant-velocity", "fast-circle", "fast-nonholonomic"];

/// One `eval` run of the report.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// File stem of its JSON (`data/<id>.json`).
    pub id: String,
    /// The scenario exactly as run.
    pub scenario: Scenario,
    /// Methods, in column order.
    pub methods: Vec<Method>,
    /// The LSTM weights' file name in the weights directory, if it runs `lstm`.
    pub weights: Option<&'static str>,
    /// The equivalent `bn-cli eval` command, for the report.
    pub command: String,
}

/// One recorded trial of several runs, for a trajectory figure.
#[derive(Debug, Clone)]
pub struct TrajectorySpec {
    /// File stem of its JSON and figure.
    pub id: String,
    /// A title for the figure.
    pub title: String,
    /// The runs: a label, the scenario, the method and its weights.
    pub runs: Vec<(String, Scenario, Method, Option<&'static str>)>,
    /// The trial index (the same for every run).
    pub trial: usize,
}

impl TrajectorySpec {
    /// Whether the runs fit one MCAP recording: its topics are per method,
    /// so every run must be a different method.
    pub fn fits_mcap(&self) -> bool {
        distinct(&self.runs.iter().map(|r| r.2).collect::<Vec<_>>())
    }
}

/// True when no method appears twice.
pub fn distinct(methods: &[Method]) -> bool {
    methods
        .iter()
        .enumerate()
        .all(|(i, m)| !methods[..i].contains(m))
}

/// A recorded trial: per run, the paths and errors at every step, in `f32`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// As in [`TrajectorySpec::id`].
    pub id: String,
    /// As in [`TrajectorySpec::title`].
    pub title: String,
    /// Control period (s).
    pub dt: f64,
    /// Desired orbit radius (m).
    pub d_star: f64,
    /// One entry per run.
    pub runs: Vec<TrajectoryRun>,
}

/// One run of a [`Trajectory`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRun {
    /// Legend label.
    pub label: String,
    /// The method.
    pub method: Method,
    /// Target position per step (m).
    pub target: Vec<[f32; 2]>,
    /// Agent position per step (m).
    pub agent: Vec<[f32; 2]>,
    /// Estimated target position per step (m).
    pub estimate: Vec<[f32; 2]>,
    /// Control error per step (m).
    pub control: Vec<f32>,
    /// Estimation error per step (m).
    pub estimation: Vec<f32>,
}

impl TrajectoryRun {
    /// The figure's view of a recorded run.
    pub fn from_run(label: String, run: &MethodRun) -> Self {
        let xy = |v: &crate::math::Vec2| [v.x as f32, v.y as f32];
        Self {
            label,
            method: run.method,
            target: run.steps.iter().map(|s| xy(&s.target_position)).collect(),
            agent: run.steps.iter().map(|s| xy(&s.agent_position)).collect(),
            estimate: run.steps.iter().map(|s| xy(&s.estimate_position)).collect(),
            control: run.steps.iter().map(|s| s.errors.control as f32).collect(),
            estimation: run
                .steps
                .iter()
                .map(|s| s.errors.estimation as f32)
                .collect(),
        }
    }
}

/// Trial counts of the report: the paper's, or a quick run's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Size {
    /// Table I trials (1000 in the paper).
    pub table1_trials: usize,
    /// Table II trials per σ (500 per the paper's text).
    pub table2_trials: usize,
    /// Table II trials per σ under the caption's 1000-step protocol (1000).
    pub table2_caption_trials: usize,
    /// Trials at each value of each sensor-fault grid (200; absent from
    /// the manifests of reports older than the fault experiment, whose
    /// data is then not reused).
    #[serde(default)]
    pub fault_trials: usize,
}

impl Size {
    /// The paper's protocol.
    pub const FULL: Self = Self {
        table1_trials: 1000,
        table2_trials: 500,
        table2_caption_trials: 1000,
        fault_trials: 200,
    };
    /// A quick run for the tests: everything else is unchanged (the sweeps
    /// and the fast-target sets are small already; the field case runs
    /// Table I's trial count).
    pub const QUICK: Self = Self {
        table1_trials: 50,
        table2_trials: 25,
        table2_caption_trials: 25,
        fault_trials: 1,
    };
}

fn preset(name: &str, seed: u64) -> Result<Scenario, SimError> {
    let mut s = Scenario::preset(name)?;
    s.seed = seed;
    Ok(s)
}

fn eval_command(scenario: &str, s: &Scenario, methods: &str, weights: Option<&str>) -> String {
    let mut c = format!(
        "cargo run --release -p bn-cli -- eval {scenario} --trials {} --seed {}",
        s.trials, s.seed
    );
    c.push_str(&format!(" --methods {methods}"));
    if let Some(w) = weights {
        c.push_str(&format!(" --weights weights/{w}"));
    }
    c
}

/// The report's `eval` runs, in report order.
pub fn experiments(size: Size, seed: u64) -> Result<Vec<Experiment>, SimError> {
    // The paper's three, the oracle, and bearing-nav (our own method).
    let all = "deghat,sui,lstm,oracle,bearing-nav";
    let methods = Method::parse_list(all)?;
    let mut out = Vec::new();
    for (id, name) in [
        ("fig4-constant-velocity", "constant-velocity"),
        ("fig6-circle", "circle"),
    ] {
        let scenario = preset(name, seed)?;
        out.push(Experiment {
            id: id.into(),
            command: eval_command(name, &scenario, all, Some(WEIGHTS_MAIN)),
            scenario,
            methods: methods.clone(),
            weights: Some(WEIGHTS_MAIN),
        });
    }
    // Table I with the default methods (the paper's, the oracle and the
    // Bayesian filters), then the same trials averaged from k = 60 on, with
    // the particle filter as well.
    let table1_methods = Method::parse_list(crate::method::DEFAULT_METHODS)?;
    let mut table1 = preset("nonholonomic", seed)?;
    table1.trials = size.table1_trials;
    out.push(Experiment {
        id: "table1-nonholonomic".into(),
        command: eval_command(
            "nonholonomic",
            &table1,
            crate::method::DEFAULT_METHODS,
            Some(WEIGHTS_MAIN),
        ),
        scenario: table1.clone(),
        methods: table1_methods,
        weights: Some(WEIGHTS_MAIN),
    });
    let filters_list = "filters";
    let mut whole = table1.clone();
    whole.name = "nonholonomic-filters".into();
    out.push(Experiment {
        id: "filters-whole".into(),
        command: eval_command("nonholonomic", &whole, filters_list, None),
        scenario: whole,
        methods: crate::method::Registry::builtin().methods(filters_list)?,
        weights: None,
    });
    let k60_list = "lstm,oracle,filters,truth,bearing-nav";
    let table1_scenario = table1.clone();
    let mut k60 = table1;
    k60.name = "nonholonomic-k60".into();
    k60.metric.average = crate::scenario::Average::Last;
    k60.metric.last_steps = k60.steps.saturating_sub(60);
    out.push(Experiment {
        id: "filters-k60".into(),
        command: eval_command(
            "configs/eval/filters-k60.toml",
            &k60,
            k60_list,
            Some(WEIGHTS_MAIN),
        ),
        scenario: k60.clone(),
        methods: crate::method::Registry::builtin().methods(k60_list)?,
        weights: Some(WEIGHTS_MAIN),
    });
    let k60_scenario = k60;
    // The learned estimator from step 0 with the exact orbit law, whole
    // trial and k >= 60, on the same trials.
    for (id, scenario, file) in [
        ("learned-whole", &table1_scenario, "nonholonomic"),
        (
            "learned-k60",
            &k60_scenario,
            "configs/eval/filters-k60.toml",
        ),
    ] {
        out.push(Experiment {
            id: id.into(),
            command: eval_command(file, scenario, LEARNED_METHOD, Some(WEIGHTS_K0)),
            scenario: scenario.clone(),
            methods: Method::parse_list(LEARNED_METHOD)?,
            weights: Some(WEIGHTS_K0),
        });
    }
    // Consistency on a target that matches the constant-velocity model.
    let nees_list = "filters";
    let mut nees = noise_scenario(include_str!("../../../configs/eval/filters-nees-cv.toml"))?;
    nees.seed = seed;
    out.push(Experiment {
        id: "filters-nees-cv".into(),
        command: eval_command("configs/eval/filters-nees-cv.toml", &nees, nees_list, None),
        scenario: nees,
        methods: crate::method::Registry::builtin().methods(nees_list)?,
        weights: None,
    });
    for (sigma, doc, weights) in NOISE_LEVELS {
        let mut scenario = noise_scenario(doc)?;
        scenario.seed = seed;
        scenario.trials = size.table2_trials;
        let file = format!("configs/eval/table2-sigma{}.toml", sigma_tag(sigma));
        // The LSTM first: the noise histogram plots each run's first method.
        let table2_methods = "lstm,bearing-nav";
        out.push(Experiment {
            id: format!("table2-sigma{}", sigma_tag(sigma)),
            command: eval_command(&file, &scenario, table2_methods, Some(weights)),
            scenario: scenario.clone(),
            methods: Method::parse_list(table2_methods)?,
            weights: Some(weights),
        });
        // The caption's protocol (1000 × 1000), for comparison.
        scenario.trials = size.table2_caption_trials;
        scenario.steps = 1000;
        let mut command = eval_command(&file, &scenario, "lstm", Some(weights));
        command.push_str(" --steps 1000");
        out.push(Experiment {
            id: format!("table2c-sigma{}", sigma_tag(sigma)),
            command,
            scenario,
            methods: vec![Method::LSTM],
            weights: Some(weights),
        });
    }
    // The learned pair trained with each σ, in Table II's protocol; then
    // the same trials with the noise on the sensor, which the controller
    // sees too (no clean bearing reaches the loop).
    let variants: [(&str, &str, &[NoiseLevel], &str); 2] = [
        ("table2k", "learned", &LEARNED_NOISE_LEVELS, LEARNED_METHOD),
        (
            "table2s",
            "sensor",
            &SENSOR_NOISE_LEVELS,
            "lstm,bearing-nav",
        ),
    ];
    for (id, file, levels, methods) in variants {
        for &(sigma, doc, weights) in levels {
            let mut scenario = noise_scenario(doc)?;
            scenario.seed = seed;
            scenario.trials = size.table2_trials;
            let tag = sigma_tag(sigma);
            let file = format!("configs/eval/table2-{file}-sigma{tag}.toml");
            out.push(Experiment {
                id: format!("{id}-sigma{tag}"),
                command: eval_command(&file, &scenario, methods, Some(weights)),
                scenario,
                methods: Method::parse_list(methods)?,
                weights: Some(weights),
            });
        }
    }
    for name in FAST_PRESETS {
        let scenario = preset(name, seed)?;
        out.push(Experiment {
            id: format!("fig11-{name}"),
            command: eval_command(name, &scenario, all, Some(WEIGHTS_FAST)),
            scenario,
            methods: methods.clone(),
            weights: Some(WEIGHTS_FAST),
        });
    }
    // Sensor faults: the combined field case at Table I's scale with every
    // default method, then each fault's grid.
    let mut field = noise_scenario(FAULTS_FIELD)?;
    field.seed = seed;
    field.trials = size.table1_trials;
    out.push(Experiment {
        id: "faults-field".into(),
        command: eval_command(
            "configs/eval/faults-field.toml",
            &field,
            crate::method::DEFAULT_METHODS,
            Some(WEIGHTS_MAIN),
        ),
        scenario: field,
        methods: Method::parse_list(crate::method::DEFAULT_METHODS)?,
        weights: Some(WEIGHTS_MAIN),
    });
    // Stand-off tracking at Table I's scale.
    let mut standoff = noise_scenario(STANDOFF)?;
    standoff.seed = seed;
    standoff.trials = size.table1_trials;
    out.push(Experiment {
        id: "standoff".into(),
        command: eval_command(
            "configs/eval/standoff.toml",
            &standoff,
            STANDOFF_METHODS,
            None,
        ),
        scenario: standoff,
        methods: Method::parse_list(STANDOFF_METHODS)?,
        weights: None,
    });
    // Several targets, at Table II's trial count.
    for (id, file, doc, methods) in TARGETS {
        let mut scenario = noise_scenario(doc)?;
        scenario.seed = seed;
        scenario.trials = size.table2_trials;
        out.push(Experiment {
            id: id.into(),
            command: eval_command(file, &scenario, methods, None),
            scenario,
            methods: Method::parse_list(methods)?,
            weights: None,
        });
    }
    // Teams, at Table I's trial count: three agents with exact bearings,
    // then each sweep's points.
    let team_methods = Method::parse_list(TEAM_METHODS)?;
    let (id, file, doc) = TEAM_EXACT;
    let mut exact = noise_scenario(doc)?;
    exact.seed = seed;
    exact.trials = size.table1_trials;
    out.push(Experiment {
        id: id.into(),
        command: eval_command(file, &exact, TEAM_METHODS, None),
        scenario: exact,
        methods: team_methods.clone(),
        weights: None,
    });
    for sweep in TEAM_GRIDS {
        let mut grid = sweep.grid()?;
        grid.base.trials = size.table1_trials;
        grid.base.seed = seed;
        let file = format!("configs/eval/teams-{}.toml", sweep.name);
        let command = eval_command(&file, &grid.base, TEAM_METHODS, None);
        for (index, scenario) in grid.points()?.into_iter().enumerate() {
            out.push(Experiment {
                id: sweep.point_id(index),
                command: command.clone(),
                scenario,
                methods: team_methods.clone(),
                weights: None,
            });
        }
    }
    let fault_methods = Method::parse_list(FAULT_METHODS)?;
    for fault in FAULT_GRIDS {
        let mut grid = fault.grid()?;
        grid.base.trials = size.fault_trials;
        grid.base.seed = seed;
        let file = format!("configs/eval/faults-{}.toml", fault.name);
        let command = eval_command(&file, &grid.base, FAULT_METHODS, Some(WEIGHTS_MAIN));
        for (index, scenario) in grid.points()?.into_iter().enumerate() {
            out.push(Experiment {
                id: fault.point_id(index),
                command: command.clone(),
                scenario,
                methods: fault_methods.clone(),
                weights: Some(WEIGHTS_MAIN),
            });
        }
    }
    Ok(out)
}

/// `0.1` → `"01"`, the file-name form of a noise level.
pub fn sigma_tag(sigma: f64) -> String {
    format!("{:02}", (sigma * 10.0).round() as u32)
}

fn noise_scenario(doc: &str) -> Result<Scenario, SimError> {
    Scenario::from_value(document(doc)?)
}

/// An embedded `configs/eval/*.toml` document, parsed.
fn document(doc: &str) -> Result<Value, SimError> {
    toml::from_str(doc).map_err(|e| SimError::Parse {
        path: "configs/eval/*.toml (embedded)".into(),
        message: e.to_string(),
    })
}

/// The trajectory figures (the paper's Figs. 3, 5, 7, 9 and 12, then
/// stand-off tracking's).
pub fn trajectories(seed: u64) -> Result<Vec<TrajectorySpec>, SimError> {
    let methods = [Method::DEGHAT, Method::SUI, Method::LSTM, Method::ORACLE];
    let per_method = |scenario: &Scenario, weights: &'static str| {
        methods
            .iter()
            .map(|&m| {
                let w = m.needs_lstm().then_some(weights);
                (m.label().to_string(), scenario.clone(), m, w)
            })
            .collect::<Vec<_>>()
    };
    let mut out = Vec::new();

    let cv = preset("constant-velocity", seed)?;
    out.push(TrajectorySpec {
        id: "fig3-constant-velocity-trajectory".into(),
        title: "Constant velocity, v = 9 m/s".into(),
        runs: per_method(&cv, WEIGHTS_MAIN),
        trial: 8,
    });
    let circle = preset("circle", seed)?;
    out.push(TrajectorySpec {
        id: "fig5-circle-trajectory".into(),
        title: "Circle, ω = 0.4 rad/s, r = 20 m".into(),
        runs: per_method(&circle, WEIGHTS_MAIN),
        trial: 14,
    });
    let mut nh = preset("nonholonomic", seed)?;
    nh.trials = 1;
    out.push(TrajectorySpec {
        id: "fig7-nonholonomic-trajectory".into(),
        title: format!("Nonholonomic target, trial 0 (seed {seed})"),
        runs: per_method(&nh, WEIGHTS_MAIN),
        trial: 0,
    });
    // Fig. 9: the LSTM at each noise level on the v = 15 m/s constant-velocity
    // case over 250 steps.
    let mut noisy = Vec::new();
    for (sigma, _, weights) in NOISE_LEVELS {
        let mut s = preset("constant-velocity", seed)?;
        s.steps = 250;
        s.noise.input_std = sigma;
        noisy.push((format!("LSTM, σ = {sigma}"), s, Method::LSTM, Some(weights)));
    }
    out.push(TrajectorySpec {
        id: "fig9-noise-trajectory".into(),
        title: "Input noise: the LSTM per σ, constant velocity v = 15 m/s, 250 steps".into(),
        runs: noisy,
        trial: 14,
    });
    let fast = preset("fast-constant-velocity", seed)?;
    out.push(TrajectorySpec {
        id: "fig12-fast-trajectory".into(),
        title: "Fast target: constant velocity v = 24 m/s, k_t = 25, k_r = 4".into(),
        runs: per_method(&fast, WEIGHTS_FAST),
        trial: 14,
    });
    // Stand-off: the first 10 s of trial 0, every stand-off law and the orbit.
    let mut standoff = noise_scenario(STANDOFF)?;
    standoff.seed = seed;
    standoff.trials = 1;
    standoff.steps = 500;
    out.push(TrajectorySpec {
        id: "standoff-trajectory".into(),
        title: format!("Stand-off behind a nonholonomic target, trial 0 (seed {seed}), 10 s"),
        runs: Method::parse_list(STANDOFF_METHODS)?
            .into_iter()
            .map(|m| (m.label().to_string(), standoff.clone(), m, None))
            .collect(),
        trial: 0,
    });
    Ok(out)
}

/// Records a trajectory spec's runs; `models(scenario, method, weights)`
/// supplies each run's models (the front end knows where weights live).
pub fn record<E: From<SimError>>(
    spec: &TrajectorySpec,
    models: impl Fn(&Scenario, Method, Option<&str>) -> Result<Models, E>,
) -> Result<(Trajectory, Vec<MethodRun>), E> {
    let mut runs = Vec::new();
    let mut recorded = Vec::new();
    for (label, scenario, method, weights) in &spec.runs {
        let m = models(scenario, *method, *weights)?;
        let mut run = record_methods(scenario, &[*method], &m, spec.trial)?;
        let run = run.remove(0);
        runs.push(TrajectoryRun::from_run(label.clone(), &run));
        recorded.push(run);
    }
    let (dt, d_star) = spec
        .runs
        .first()
        .map_or((0.0, 0.0), |r| (r.1.dt, r.1.control.d_star));
    Ok((
        Trajectory {
            id: spec.id.clone(),
            title: spec.title.clone(),
            dt,
            d_star,
            runs,
        },
        recorded,
    ))
}

/// 64-bit FNV-1a of `bytes`: the fingerprint of the weights in a key, and
/// the hash of every file in a report's manifest. It notices changed or
/// stale files; it is no defence against a deliberate forgery.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// [`fnv1a64`] of a file, to notice changed weights on reuse.
fn fingerprint(path: &Path) -> Option<String> {
    let bytes =
        crate::input::read_file(path, "weights file", crate::input::MAX_WEIGHTS_BYTES).ok()?;
    Some(format!("{:016x}", fnv1a64(&bytes)))
}

fn weights_key(dir: &Path, weights: Option<&str>) -> Value {
    match weights {
        Some(w) => json!({ "file": w, "fnv1a": fingerprint(&dir.join(w)) }),
        None => Value::Null,
    }
}

impl Experiment {
    /// What produced this experiment's data: scenario, methods and the
    /// weights' fingerprint in `weights_dir`.
    pub fn key(&self, weights_dir: &Path) -> Value {
        json!({
            "scenario": self.scenario,
            "methods": self.methods,
            "weights": weights_key(weights_dir, self.weights),
        })
    }
}

impl TrajectorySpec {
    /// What produced this figure's data (as [`Experiment::key`]).
    pub fn key(&self, weights_dir: &Path) -> Value {
        json!({
            "trial": self.trial,
            "title": self.title,
            "runs": self.runs.iter().map(|(label, scenario, method, weights)| json!({
                "label": label,
                "scenario": scenario,
                "method": method,
                "weights": weights_key(weights_dir, *weights),
            })).collect::<Vec<_>>(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::fnv1a64;

    #[test]
    fn fnv1a64_matches_the_reference_vectors() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
