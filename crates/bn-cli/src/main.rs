//! `bn-cli`: the command-line front end of bearing-nav.
//!
//! ```text
//! bn-cli eval nonholonomic --trials 1000          # the paper's Table I
//! bn-cli eval constant-velocity --json cv.json    # a sweep, saved
//! bn-cli eval my-scenario.toml --methods deghat,sui,oracle
//! bn-cli scenario circle > circle.toml            # a preset as a file to edit
//! bn-cli simulate circle --trial 14 --mcap run.mcap   # a run for Foxglove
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
    /// Record one closed-loop run of every method as an MCAP file for Foxglove.
    Simulate(simulate::SimulateArgs),
    /// Run estimators open loop on recorded observations (an MCAP recording of `simulate`,
    /// or a CSV log) and report their estimates and errors.
    Replay(replay::ReplayArgs),
    /// Run every experiment of the paper and write figures and a Markdown report.
    Report(report::ReportArgs),
    /// Train the LSTM estimator by the paper's iterative on-policy scheme (needs a build
    /// with `--features train`).
    Train(train::TrainArgs),
    /// Print a preset scenario as TOML, to start a scenario file from.
    Scenario {
        /// Preset name (constant-velocity, circle, nonholonomic, fast-constant-velocity,
        /// fast-circle, fast-nonholonomic).
        name: String,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Eval(args) => eval::run(&args),
        Command::Train(args) => train::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Report(args) => report::run(&args),
        Command::Scenario { name } => print_scenario(&name),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn print_scenario(name: &str) -> anyhow::Result<()> {
    let scenario = bn_sim::Scenario::preset(name)?;
    let body = toml::to_string_pretty(&scenario)?;
    print!(
        "# The `{name}` preset with every field spelled out.\n# Load it with `bn-cli eval FILE.toml`; delete what you keep as is.\nbase = \"{name}\"\n{body}"
    );
    Ok(())
}
