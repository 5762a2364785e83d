//! `bn-cli`: the command-line front end of bearing-nav.
//!
//! ```text
//! bn-cli eval nonholonomic --trials 1000          # the paper's Table I
//! bn-cli eval constant-velocity --json cv.json    # a sweep, saved
//! bn-cli eval my-scenario.toml --methods deghat,sui,oracle
//! bn-cli eval nonholonomic --pcrb                 # + the position PCRB per method
//! bn-cli scenario circle > circle.toml            # a preset as a file to edit
//! bn-cli simulate circle --trial 14 --mcap run.mcap   # a run for Foxglove
//! bn-cli simulate nonholonomic --live --speed 5      # the same, live on ws://localhost:8765 (built with --features live)
//! bn-cli replay run.mcap --estimators ekf,ukf,pf      # estimators on recorded bearings
//! bn-cli report --out report/                   # every experiment, figures, Markdown
//! bn-cli train --config configs/lstm-h64.toml --out weights/lstm-h64.safetensors   # built with --features train
//! ```
//!
//! "spec §N" in this crate's documentation and in the report it writes means
//! section §N of `docs/spec.md` in the bearing-nav repository, the
//! specification the code follows.

extern crate alloc;

mod eval;
mod output;
mod replay;
mod report;
mod simulate;
mod table;
mod train;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Bearing-only tracking and circumnavigation: evaluate estimators and
/// controllers on the paper's scenarios.
#[derive(Debug, Parser)]
#[command(name = "bn-cli", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Evaluate methods on a scenario and print a table like the paper's Table I.
    Eval(eval::EvalArgs),
    /// Record one closed-loop run of every method as an MCAP file for Foxglove, or serve it to
    /// Foxglove live (`--live`, needs a build with `--features live`).
    Simulate(simulate::SimulateArgs),
    /// Run estimators open loop on recorded observations (an MCAP recording of `simulate`,
    /// or a CSV log) and report their estimates and errors.
    Replay(replay::ReplayArgs),
    /// Run every experiment of the paper and write figures and a Markdown report.
    Report(report::ReportArgs),
    /// Train the LSTM estimator by the paper's iterative on-policy scheme (needs a build
    /// with `--features train`).
    Train(train::TrainArgs),
    /// Print a preset scenario as TOML, to start a scenario file from: every
    /// field, the `[sensor]` table, and each estimator's and controller's
    /// parameters at their defaults (as commented blocks).
    Scenario {
        /// Preset name (constant-velocity, circle, nonholonomic, fast-constant-velocity,
        /// fast-circle, fast-nonholonomic).
        name: String,
    },
}

/// The most worker threads `--threads` accepts. Results never depend on
/// the count, and past the cores more threads only cost memory and start-up
/// time (20 000 of them effectively hang a small machine).
pub const MAX_THREADS: usize = 1024;

/// Refuses a `--threads` above [`MAX_THREADS`] (0 still means one per core).
fn check_threads(threads: usize) -> anyhow::Result<()> {
    if threads > MAX_THREADS {
        anyhow::bail!(
            "--threads {threads} is more than the {MAX_THREADS} worker threads bn-cli starts; \
             pass 0 for one per core ({} here)",
            std::thread::available_parallelism().map_or(1, core::num::NonZero::get)
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    output::stop_cleanly_on_signals();
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            output::note(format_args!("error: {e:#}"));
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Eval(args) => {
            check_threads(args.threads)?;
            eval::run(&args)
        }
        Command::Train(args) => {
            check_threads(args.threads)?;
            train::run(&args)
        }
        Command::Simulate(args) => simulate::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Report(args) => {
            check_threads(args.threads)?;
            // If a signal stops the run, its staging directory goes.
            let _staging = report_staging(&args.out).map(|d| output::remove_on_signal(&d));
            report::run(&args)
        }
        Command::Scenario { name } => print_scenario(&name),
    }
}

/// Where `report --out OUT` stages this run's report: `P/.N.bn-report-stage-PID`
/// beside the directory OUT names (`report::publish::Target`'s naming).
fn report_staging(out: &std::path::Path) -> Option<std::path::PathBuf> {
    let is_link = std::fs::symlink_metadata(out).is_ok_and(|m| m.file_type().is_symlink());
    let dir = match (out.parent(), out.file_name()) {
        (Some(_), Some(_)) if !is_link => out.to_path_buf(),
        _ => std::fs::canonicalize(out).ok()?,
    };
    let parent = match dir.parent()? {
        p if p.as_os_str().is_empty() => std::path::Path::new("."),
        p => p,
    };
    let mut name = std::ffi::OsString::from(".");
    name.push(dir.file_name()?);
    name.push(format!(".bn-report-stage-{}", std::process::id()));
    Some(parent.join(name))
}

fn print_scenario(name: &str) -> anyhow::Result<()> {
    let scenario = bn_sim::Scenario::preset(name)?;
    let registry = bn_sim::method::Registry::builtin();
    output::print(&bn_sim::scenario_dump::spelled_out(
        name, &scenario, &registry,
    )?)
}
