//! `bn-cli eval`: run a scenario for several methods and print the table.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use bn_sim::eval::{EvalReport, evaluate};
use bn_sim::grid::Grid;
use bn_sim::method::Registry;
use bn_sim::pcrb::PcrbReport;
use bn_sim::scenario::Average;
use bn_sim::{Method, Models, Scenario, SimError};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::output::{self, Outputs};
use crate::table;

/// Arguments of `bn-cli eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// A preset (constant-velocity, circle, nonholonomic, fast-constant-velocity,
    /// fast-circle, fast-nonholonomic) or a scenario file (.toml or .json) that
    /// names the preset it starts from (`base = "circle"`). A file with a
    /// `grid` table (`parameter = "sensor.dropout"`, `values = [...]`) runs
    /// every value and prints loss and errors per value (the fault grids
    /// `configs/eval/faults-*.toml`; docs/sensor-faults.md).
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
    /// Comma-separated methods, each a named method or ESTIMATOR+CONTROLLER.
    /// Default: deghat,sui,lstm,oracle (lstm left out, with a note, when the
    /// weights do not fit the scenario's gains).
    #[arg(long, long_help = methods_help())]
    pub methods: Option<String>,
    /// LSTM weights (the project's safetensors format), for method `lstm`.
    /// Default: the shipped model, weights/lstm-h64.safetensors.
    #[arg(long, value_name = "PATH")]
    pub weights: Option<PathBuf>,
    /// Worker threads (0 = one per core, at most 1024). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Write the full report (scenario, per-trial results, summary) as JSON.
    #[arg(long, value_name = "PATH")]
    pub json: Option<PathBuf>,
    /// Write per-trial, per-method results as CSV.
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
    /// The most memory (bytes) the run's results may take; a larger request
    /// is refused before it starts.
    #[arg(long, value_name = "BYTES", default_value_t = bn_sim::limits::DEFAULT_MAX_OUTPUT_BYTES)]
    pub max_bytes: u64,
    /// Also compute the posterior Cramér–Rao bound (PCRB) of target position along
    /// each method's own path, for the nonholonomic EKF's Gaussian surrogate model
    /// (on a white-noise-acceleration target, for that target's own model; docs/pcrb.md),
    /// and print it after the table beside each method's RMS error
    /// (with --json, as the report's "pcrb" field). Its bearing noise σ is the
    /// scenario's `[sensor] bearing_std` where that is above 0, else the 0.01 rad the
    /// filters assume (the bound of an exact sensor would be 0). Runs every trial
    /// once more.
    #[arg(long)]
    pub pcrb: bool,
}

/// Bytes of JSON or CSV text per trial and method, an upper estimate (a
/// trial's JSON record is about 330 bytes per method).
const TEXT_BYTES_PER_RESULT: usize = 512;

/// The memory a run of `trials` trials and `methods` methods needs: the
/// results, and the text of each requested output file.
fn run_bytes(trials: usize, methods: usize, outputs: usize) -> Option<u64> {
    let text = bn_sim::limits::product(&[outputs, trials, methods, TEXT_BYTES_PER_RESULT])?;
    bn_sim::eval::report_bytes(trials, methods)?.checked_add(text)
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
    let (mut scenario, source) = if looks_like_file(name) {
        (
            Scenario::parse_file(path)?,
            format!("scenario file `{}`", path.display()),
        )
    } else {
        (Scenario::preset(name)?, format!("preset `{name}`"))
    };
    // (field, flag) of every override given.
    let mut overridden: Vec<(&str, String)> = Vec::new();
    if let Some(trials) = trials {
        scenario.trials = trials;
        overridden.push(("trials", format!("--trials {trials}")));
    }
    if let Some(steps) = steps {
        scenario.steps = steps;
        overridden.push(("steps", format!("--steps {steps}")));
    }
    if let Some(seed) = seed {
        scenario.seed = seed;
        overridden.push(("seed", format!("--seed {seed}")));
    }
    if let Err(e) = scenario.validate() {
        // Blame the command line only for a field it set; anything else is
        // in the file itself.
        let flag = match &e {
            SimError::InvalidScenario { field, .. } => overridden
                .iter()
                .find(|(f, _)| f == field)
                .map(|(_, flag)| flag.as_str()),
            _ => None,
        };
        let context = match flag {
            Some(flag) => format!("{source}, after applying the command-line override {flag}"),
            None => source,
        };
        return Err(anyhow::Error::new(e).context(context));
    }
    Ok(scenario)
}

/// Whether the scenario argument names a file rather than a preset.
fn looks_like_file(name: &str) -> bool {
    let path = Path::new(name);
    path.extension().is_some() || name.contains(std::path::MAIN_SEPARATOR) || path.is_file()
}

/// The grid named on the command line, with the overrides applied to its
/// base and every point checked; `None` for a preset or a file without a
/// `[grid]` table.
fn load_grid(args: &EvalArgs) -> Result<Option<Grid>> {
    if !looks_like_file(&args.scenario) {
        return Ok(None);
    }
    let path = Path::new(&args.scenario);
    let source = || format!("scenario file `{}`", path.display());
    let Some(mut grid) = Grid::parse_file(path).with_context(source)? else {
        return Ok(None);
    };
    if let Some(trials) = args.trials {
        grid.base.trials = trials;
    }
    if let Some(steps) = args.steps {
        grid.base.steps = steps;
    }
    if let Some(seed) = args.seed {
        grid.base.seed = seed;
    }
    if args.pcrb {
        anyhow::bail!(
            "--pcrb bounds one scenario, and `{}` is a grid (it has a `[grid]` table): \
             run --pcrb on a single scenario",
            path.display()
        );
    }
    grid.points()
        .with_context(|| format!("{} (with the command-line overrides)", source()))?;
    Ok(Some(grid))
}

/// The shipped model, used when `--weights` is not given.
pub const DEFAULT_WEIGHTS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../weights/lstm-h64.safetensors"
);

/// `--methods`' long help: the list of methods, estimators and controllers,
/// generated from the registry.
pub fn methods_help() -> String {
    format!(
        "Comma-separated methods, each a named method or ESTIMATOR+CONTROLLER \
         (e.g. oracle+sui-t-pi), or a group: `filters` (every Bayesian filter) or `all`. \
         Default: {DEFAULT_METHODS} (lstm left out, with a note, when the weights do not \
         fit the scenario's gains; the particle filter left out for its cost). Parameters \
         come from the scenario's [estimators.NAME] and [controllers.NAME] tables.\n\n{}",
        Registry::builtin().describe()
    )
}

/// The methods run when `--methods` is not given.
pub use bn_sim::method::DEFAULT_METHODS;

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
    let registry = Registry::builtin();
    let mut methods = registry.methods(methods.unwrap_or(DEFAULT_METHODS))?;
    if !methods.iter().any(|m| m.needs_lstm()) {
        registry.check_tables(scenario, &Models::default())?;
        return Ok((methods, Models::default()));
    }
    let loaded = Models::with_lstm_file(&weights).and_then(|m| {
        m.check_lstm(scenario)?;
        Ok(m)
    });
    let (methods, models) = match loaded {
        Ok(models) => (methods, models),
        Err(e) if explicit == (false, false) => {
            output::note(format_args!(
                "note: leaving out `lstm`: the shipped weights do not apply here ({e}); \
                 pass --weights PATH for a model trained for this scenario"
            ));
            methods.retain(|m| !m.needs_lstm());
            (methods, Models::default())
        }
        Err(e) => {
            return Err(anyhow::Error::new(e).context(format!(
                "method `lstm` cannot use the weights `{}` (pass --weights PATH)",
                weights.display()
            )));
        }
    };
    registry.check_tables(scenario, &models)?;
    Ok((methods, models))
}

/// Runs `bn-cli eval`: one scenario, or every point of a grid.
pub fn run(args: &EvalArgs) -> Result<()> {
    if let Some(grid) = load_grid(args)? {
        return run_grid(args, &grid);
    }
    let scenario = load_scenario(args)?;
    let (methods, models) =
        methods_and_models(args.methods.as_deref(), args.weights.as_deref(), &scenario)?;
    let files = usize::from(args.json.is_some()) + usize::from(args.csv.is_some());
    bn_sim::limits::check_output_bytes(
        &format!(
            "the results of {} trials × {} methods",
            scenario.trials,
            methods.len()
        ),
        run_bytes(scenario.trials, methods.len(), files),
        args.max_bytes,
    )
    .map_err(|e| {
        anyhow::anyhow!("{e} (pass a larger --max-bytes to allow it, or fewer --trials)")
    })?;
    if args.pcrb {
        bn_sim::limits::check_output_bytes(
            &format!(
                "the PCRB's per-step terms of {} trials × {} methods × {} steps",
                scenario.trials,
                methods.len(),
                scenario.steps
            ),
            bn_sim::pcrb::pcrb_bytes(scenario.trials, scenario.steps, methods.len()),
            args.max_bytes,
        )
        .map_err(|e| {
            anyhow::anyhow!("{e} (pass a larger --max-bytes to allow it, or fewer --steps)")
        })?;
    }
    let mut outputs = Outputs::new();
    let (json, csv) = open_outputs(args, &mut outputs)?;
    let pool = worker_pool(args)?;
    // The PCRB runs every (trial, method) pair once more.
    let passes = 1 + u64::from(args.pcrb);
    let progress = progress_bar(
        passes * progress_total(&scenario, &methods),
        scenario.name.clone(),
    );
    let started = Instant::now();
    let report =
        pool.install(|| evaluate(&scenario, &methods, &models, &|n| progress.inc(n as u64)))?;
    let elapsed = started.elapsed().as_secs_f64();
    let pcrb = if args.pcrb {
        let (sigma, source) = bn_sim::pcrb::default_bearing_std(&scenario);
        let mut bound = pool
            .install(|| {
                bn_sim::pcrb::pcrb(&scenario, &methods, &models, sigma, &|n| {
                    progress.inc(n as u64);
                })
            })
            .context("cannot compute the PCRB (--pcrb)")?;
        bound.bearing_std_source = Some(source);
        Some(bound)
    } else {
        None
    };
    progress.finish_and_clear();

    // The files first: they are complete whatever becomes of stdout.
    if let Some(file) = json {
        let text = match &pcrb {
            None => serde_json::to_string_pretty(&report)?,
            Some(pcrb) => serde_json::to_string_pretty(&WithPcrb {
                report: &report,
                pcrb,
            })?,
        };
        file.commit(text.as_bytes())?;
    }
    if let Some(file) = csv {
        file.commit(report.to_csv()?.as_bytes())?;
    }
    output::print(&table::render(&report))?;
    if let Some(pcrb) = &pcrb {
        output::print(&render_pcrb(pcrb))?;
    }
    let trial_steps = (scenario.trials * scenario.steps * methods.len()) as f64;
    note_rate(trial_steps, elapsed, &pool);
    Ok(())
}

/// Runs `bn-cli eval` on a grid: every point, one table of the three
/// errors against the stepped value, and one JSON/CSV file for all points.
fn run_grid(args: &EvalArgs, grid: &Grid) -> Result<()> {
    let base = &grid.base;
    let (methods, models) =
        methods_and_models(args.methods.as_deref(), args.weights.as_deref(), base)?;
    let files = usize::from(args.json.is_some()) + usize::from(args.csv.is_some());
    let trials = base.trials.saturating_mul(grid.len());
    bn_sim::limits::check_output_bytes(
        &format!(
            "the results of {} values × {} trials × {} methods",
            grid.len(),
            base.trials,
            methods.len()
        ),
        run_bytes(trials, methods.len(), files),
        args.max_bytes,
    )
    .map_err(|e| {
        anyhow::anyhow!("{e} (pass a larger --max-bytes to allow it, or fewer --trials)")
    })?;
    let mut outputs = Outputs::new();
    let (json, csv) = open_outputs(args, &mut outputs)?;
    let pool = worker_pool(args)?;
    let progress = progress_bar(
        grid.len() as u64 * progress_total(base, &methods),
        format!("{} over {}", base.name, grid.spec.parameter),
    );
    let started = Instant::now();
    let report = pool.install(|| {
        bn_sim::eval::evaluate_grid(grid, &methods, &models, &|n| progress.inc(n as u64))
    })?;
    let elapsed = started.elapsed().as_secs_f64();
    progress.finish_and_clear();
    if let Some(file) = json {
        file.commit(serde_json::to_string_pretty(&report)?.as_bytes())?;
    }
    if let Some(file) = csv {
        file.commit(report.to_csv()?.as_bytes())?;
    }
    output::print(&table::render_grid(&report))?;
    let trial_steps = (trials * base.steps * methods.len()) as f64;
    note_rate(trial_steps, elapsed, &pool);
    Ok(())
}

/// Opens `--json` and `--csv` before the run, so a bad path fails in a
/// second, not after an hour; they are only created at their final path
/// on success.
fn open_outputs(
    args: &EvalArgs,
    outputs: &mut Outputs,
) -> Result<(Option<output::PendingFile>, Option<output::PendingFile>)> {
    let json = args
        .json
        .as_deref()
        .map(|p| outputs.add("--json", p))
        .transpose()?;
    let csv = args
        .csv
        .as_deref()
        .map(|p| outputs.add("--csv", p))
        .transpose()?;
    Ok((json, csv))
}

/// The pool of `--threads` workers.
fn worker_pool(args: &EvalArgs) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("cannot start the worker threads")
}

/// The progress bar on stderr, `total` trial-method runs long.
fn progress_bar(total: u64, message: String) -> ProgressBar {
    let progress = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    progress.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} [{bar:40}] {pos}/{len} trial-method runs, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    progress.set_message(message);
    progress
}

/// The closing note: how many trial-steps ran, how fast, on how many threads.
fn note_rate(trial_steps: f64, elapsed: f64, pool: &rayon::ThreadPool) {
    output::note(format_args!(
        "{} trial-steps in {elapsed:.2} s ({} trial-steps/s on {} threads)",
        trial_steps,
        rate(trial_steps / elapsed.max(1e-9)),
        pool.current_num_threads()
    ));
}

/// The JSON report with the PCRB (`--json` with `--pcrb`): the report's
/// fields, in their order, then `"pcrb"`.
#[derive(serde::Serialize)]
struct WithPcrb<'a> {
    #[serde(flatten)]
    report: &'a EvalReport,
    pcrb: &'a PcrbReport,
}

/// The PCRB block printed after the table (`--pcrb`): one group of rows
/// per average (the whole trial, and the metric's last-N window where the
/// scenario reports it).
fn render_pcrb(pcrb: &PcrbReport) -> String {
    use core::fmt::Write;
    let mut out = String::new();
    let source = pcrb
        .bearing_std_source
        .map_or("as given", bn_sim::pcrb::NoiseSource::describe);
    let model = if pcrb.model == bn_sim::pcrb::WNA_MODEL {
        "the target's own model (white-noise acceleration, the CV EKF's)"
    } else {
        "the nonholonomic EKF's surrogate model"
    };
    let _ = writeln!(
        out,
        "\nPCRB of position (σ = {} rad: {source}; {model}; \
         along each method's own path; m):",
        pcrb.bearing_std
    );
    let mut groups = vec![("whole-trial mean".to_string(), Average::Whole)];
    if pcrb.average == Average::Last {
        groups.push((format!("last {} steps", pcrb.last_steps), Average::Last));
    }
    let w = crate::table::width_at_least(
        20,
        groups.iter().map(|(label, _)| label.clone()).chain(
            pcrb.methods
                .iter()
                .map(|row| row.method.label().into_owned()),
        ),
    );
    for (label, average) in groups {
        let _ = writeln!(
            out,
            "  {label:<w$} | {:>15} | {:>11} | {:>9} | {:>15} | {:>12}",
            "per-trial bound", "pooled PCRB", "RMS error", "RMS / per-trial", "RMS / pooled"
        );
        for row in &pcrb.methods {
            let _ = writeln!(
                out,
                "  {:<w$} | {:>15.4} | {:>11.4} | {:>9.4} | {:>15.3} | {:>12.3}",
                row.method.label(),
                row.bound.get(average),
                row.pooled_bound.get(average),
                row.rms_error.get(average),
                row.ratio(average),
                row.pooled_ratio(average)
            );
        }
    }
    let _ = writeln!(
        out,
        "per-trial bound: the mean over steps of sqrt(mean over {} trials of tr[J_k^-1]_pos), \
         J_k each trial's own information along its path; pooled PCRB: the same from the \
         information averaged over trials (the Monte Carlo PCRB proper, lower); RMS error: the \
         mean over steps of sqrt(mean over trials of the squared position error) (the table's \
         estimation error is a mean of Euclidean errors, not an RMS). {}",
        pcrb.trials,
        if pcrb.model == bn_sim::pcrb::WNA_MODEL {
            "The target moves exactly as the bound's model says, so the pooled PCRB bounds any \
             estimator's MSE, up to the prior (the target starts at a fixed point; the bound's \
             prior spreads it): see docs/pcrb.md."
        } else {
            "Floors for the EKF's Gaussian surrogate (random-walk inputs), not strict bounds for \
             the simulated target: see docs/pcrb.md."
        }
    );
    out
}

/// The progress bar's length: `evaluate` reports one step per finished
/// (trial, method) run.
fn progress_total(scenario: &Scenario, methods: &[Method]) -> u64 {
    (scenario.trials * methods.len()) as u64
}

/// A rate with three significant digits and an SI prefix: `1.23 M`,
/// `45.6 k`, `789`.
fn rate(per_second: f64) -> String {
    let (value, prefix) = if per_second >= 1e6 {
        (per_second / 1e6, " M")
    } else if per_second >= 1e3 {
        (per_second / 1e3, " k")
    } else {
        (per_second, "")
    };
    let decimals = if value >= 100.0 {
        0
    } else if value >= 10.0 {
        1
    } else {
        2
    };
    format!("{value:.decimals$}{prefix}")
}

#[cfg(test)]
mod tests {
    use core::sync::atomic::{AtomicU64, Ordering};

    use super::*;

    /// Lanes (deghat), per-trial (deghat+torok) and full-loop runners
    /// together: the progress reported adds up to the bar's length.
    #[test]
    fn progress_ends_at_its_total() {
        let mut scenario = Scenario::preset("nonholonomic").unwrap();
        scenario.trials = 13;
        scenario.steps = 30;
        let (methods, models) =
            methods_and_models(Some("deghat,sui,oracle,deghat+torok"), None, &scenario).unwrap();
        let done = AtomicU64::new(0);
        evaluate(&scenario, &methods, &models, &|n| {
            done.fetch_add(n as u64, Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(progress_total(&scenario, &methods), 13 * 4);
        assert_eq!(done.into_inner(), progress_total(&scenario, &methods));
    }

    #[test]
    fn rates_keep_three_significant_digits() {
        assert_eq!(rate(12_345_678.0), "12.3 M");
        assert_eq!(rate(787_000.0), "787 k");
        assert_eq!(rate(42_600.0), "42.6 k");
        assert_eq!(rate(1_500.0), "1.50 k");
        assert_eq!(rate(12.0), "12.0");
    }
}
