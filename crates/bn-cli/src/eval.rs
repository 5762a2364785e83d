//! `bn-cli eval`: run a scenario for several methods and print the table.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use bn_sim::eval::{EvalReport, evaluate};
use bn_sim::{Method, Models, Scenario};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::output::PendingFile;
use crate::table;

/// Arguments of `bn-cli eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A preset (constant-velocity, circle, nonholonomic, fast-constant-velocity,
    /// fast-circle, fast-nonholonomic) or a scenario file (.toml or .json).
    pub scenario: String,
    /// Number of trials (for a sweep: the number of swept values). Default: the preset's.
    #[arg(long)]
    pub trials: Option<usize>,
    /// Steps per trial (dt = 0.02 s each). Default: the preset's.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Seed of every random stream. Default: the scenario's (0 for presets).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Comma-separated methods: deghat, sui, sui-plain, lstm, oracle.
    /// Default: deghat,sui,lstm,oracle (lstm left out, with a note, when the
    /// weights do not fit the scenario's gains).
    #[arg(long)]
    pub methods: Option<String>,
    /// LSTM weights (the project's safetensors format), for method `lstm`.
    /// Default: the shipped model, weights/lstm-h64.safetensors.
    #[arg(long, value_name = "PATH")]
    pub weights: Option<PathBuf>,
    /// Worker threads (0 = one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Write the full report (scenario, per-trial results, summary) as JSON.
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,
    /// Write per-trial, per-method results as CSV.
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
}

/// Loads the scenario named on the command line and applies the overrides.
pub fn load_scenario(args: &EvalArgs) -> Result<Scenario> {
    scenario_with(&args.scenario, args.trials, args.steps, args.seed)
}

/// Loads a preset or scenario file and applies the command-line overrides.
pub fn scenario_with(
    name: &str,
    trials: Option<usize>,
    steps: Option<usize>,
    seed: Option<u64>,
) -> Result<Scenario> {
    let path = Path::new(name);
    let looks_like_file =
        path.extension().is_some() || name.contains(std::path::MAIN_SEPARATOR) || path.is_file();
    let mut scenario = if looks_like_file {
        Scenario::parse_file(path)?
    } else {
        Scenario::preset(name)?
    };
    if let Some(trials) = trials {
        scenario.trials = trials;
    }
    if let Some(steps) = steps {
        scenario.steps = steps;
    }
    if let Some(seed) = seed {
        scenario.seed = seed;
    }
    scenario
        .validate()
        .context("after applying the command-line overrides")?;
    Ok(scenario)
}

/// The shipped model, used when `--weights` is not given.
pub const DEFAULT_WEIGHTS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../weights/lstm-h64.safetensors"
);

/// The methods run when `--methods` is not given.
pub const DEFAULT_METHODS: &str = "deghat,sui,lstm,oracle";

/// The methods and models to run: explicit choices are honoured (and fail
/// loudly); the defaults drop `lstm` with a note when its weights are
/// missing or were trained for other gains.
pub fn methods_and_models(
    methods: Option<&str>,
    weights: Option<&Path>,
    scenario: &Scenario,
) -> Result<(Vec<Method>, Models)> {
    let explicit = (methods.is_some(), weights.is_some());
    let weights = weights.map_or_else(|| PathBuf::from(DEFAULT_WEIGHTS), Path::to_path_buf);
    let mut methods = Method::parse_list(methods.unwrap_or(DEFAULT_METHODS))?;
    if !methods.iter().any(|m| m.needs_lstm()) {
        return Ok((methods, Models::default()));
    }
    let loaded = Models::with_lstm_file(&weights).and_then(|m| {
        m.check_lstm(scenario)?;
        Ok(m)
    });
    match loaded {
        Ok(models) => Ok((methods, models)),
        Err(e) if explicit == (false, false) => {
            eprintln!(
                "note: leaving out `lstm`: the shipped weights do not apply here ({e}); \
                 pass --weights PATH for a model trained for this scenario"
            );
            methods.retain(|m| !m.needs_lstm());
            Ok((methods, Models::default()))
        }
        Err(e) => Err(anyhow::Error::new(e).context(format!(
            "method `lstm` cannot use the weights `{}`",
            weights.display()
        ))),
    }
}

/// Runs `bn-cli eval`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let scenario = load_scenario(args)?;
    let (methods, models) =
        methods_and_models(args.methods.as_deref(), args.weights.as_deref(), &scenario)?;
    // Open the outputs before the run, so a bad path fails in a second, not
    // after an hour; they are only created at their final path on success.
    if let (Some(j), Some(c)) = (&args.json, &args.csv)
        && j == c
    {
        bail!("--json and --csv name the same file `{}`", j.display());
    }
    let json = args.json.as_deref().map(PendingFile::new).transpose()?;
    let csv = args.csv.as_deref().map(PendingFile::new).transpose()?;

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("cannot start the worker threads")?;
    let progress =
        ProgressBar::with_draw_target(Some(scenario.trials as u64), ProgressDrawTarget::stderr());
    progress.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} [{bar:40}] {pos}/{len} trial-method runs, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    progress.set_message(scenario.name.clone());
    let started = Instant::now();
    let report =
        pool.install(|| evaluate(&scenario, &methods, &models, &|n| progress.inc(n as u64)))?;
    progress.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();

    print!("{}", table::render(&report));
    let trial_steps = (scenario.trials * scenario.steps * methods.len()) as f64;
    eprintln!(
        "{} trial-steps in {elapsed:.2} s ({:.1} M trial-steps/s on {} threads)",
        trial_steps,
        trial_steps / elapsed.max(1e-9) / 1e6,
        pool.current_num_threads()
    );

    if let Some(file) = json {
        let text = serde_json::to_string_pretty(&report)?;
        file.commit(text.as_bytes())?;
    }
    if let Some(file) = csv {
        file.commit(csv_of(&report)?.as_bytes())?;
    }
    Ok(())
}

/// Per-trial, per-method rows.
pub fn csv_of(report: &EvalReport) -> Result<String> {
    use core::fmt::Write;
    let mut out = String::from(
        "trial,sweep_value,method,control_whole,control_last,estimation_whole,estimation_last,lost,lost_at_step,mean_target_speed\n",
    );
    for trial in &report.trials {
        if trial.results.len() != report.methods.len() {
            bail!(
                "trial {} has {} results for {} methods",
                trial.index,
                trial.results.len(),
                report.methods.len()
            );
        }
        for (method, r) in report.methods.iter().zip(&trial.results) {
            writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{}",
                trial.index,
                trial.sweep_value.map(|v| v.to_string()).unwrap_or_default(),
                method,
                r.control.whole,
                r.control.last,
                r.estimation.whole,
                r.estimation.last,
                r.lost,
                r.lost_at_step.map(|k| k.to_string()).unwrap_or_default(),
                r.mean_target_speed,
            )?;
        }
    }
    Ok(out)
}
