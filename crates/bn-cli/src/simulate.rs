//! `bn-cli simulate`: one closed-loop run of every method, recorded as an
//! MCAP file for Foxglove.

use std::io::Cursor;
use std::path::PathBuf;

use anyhow::{Context, Result};
use bn_sim::mcap_log::{record_methods, write_mcap};
use clap::Args;

use crate::eval::{methods_and_models, scenario_with};
use crate::output::{self, PendingFile};

/// Arguments of `bn-cli simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// A preset or a scenario file (.toml or .json).
    pub scenario: String,
    /// Seed of every random stream. Default: the scenario's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Which trial of the scenario to run (for a sweep: which swept value).
    #[arg(long, default_value_t = 0)]
    pub trial: usize,
    /// Steps. Default: the scenario's.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Comma-separated methods. Default: deghat,sui,lstm,oracle (as `eval`).
    #[arg(long, long_help = crate::eval::methods_help())]
    pub methods: Option<String>,
    /// LSTM weights. Default: the shipped model.
    #[arg(long, value_name = "PATH")]
    pub weights: Option<PathBuf>,
    /// Where the MCAP recording goes.
    #[arg(long, value_name = "PATH")]
    pub mcap: PathBuf,
    /// The most memory (bytes) the recording may take; a larger request is
    /// refused before it starts.
    #[arg(long, value_name = "BYTES", default_value_t = bn_sim::limits::DEFAULT_MAX_OUTPUT_BYTES)]
    pub max_bytes: u64,
}

/// Bytes of MCAP per method and step, an upper estimate (about 2.0 KB
/// measured, 26.4 MB for 1000 steps of the 13 default methods: the scene
/// in protobuf, the observation and the errors in JSON).
const MCAP_BYTES_PER_STEP: usize = 4096;

/// Runs `bn-cli simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let scenario = scenario_with(&args.scenario, None, args.steps, args.seed)?;
    if args.trial >= scenario.trials {
        anyhow::bail!(
            "--trial {} is out of range: the scenario has {} trials (0 .. {})",
            args.trial,
            scenario.trials,
            scenario.trials - 1
        );
    }
    let (methods, models) =
        methods_and_models(args.methods.as_deref(), args.weights.as_deref(), &scenario)?;
    // The recorded steps, then the MCAP file, both held in memory.
    let bytes = bn_sim::record::method_runs_bytes(methods.len(), scenario.steps).and_then(|r| {
        r.checked_add(bn_sim::limits::product(&[
            methods.len(),
            scenario.steps,
            MCAP_BYTES_PER_STEP,
        ])?)
    });
    bn_sim::limits::check_output_bytes(
        &format!(
            "the recording of {} steps × {} methods",
            scenario.steps,
            methods.len()
        ),
        bytes,
        args.max_bytes,
    )
    .map_err(|e| {
        anyhow::anyhow!("{e} (pass a larger --max-bytes to allow it, or fewer --steps)")
    })?;
    let out = PendingFile::new(&args.mcap)?;
    let runs = record_methods(&scenario, &methods, &models, args.trial)?;
    let mut buffer = Cursor::new(Vec::new());
    let stats = write_mcap(&mut buffer, &runs, scenario.control.d_star, scenario.dt)
        .context("writing the MCAP recording")?;
    let bytes = buffer.into_inner();
    out.commit(&bytes)?;
    output::note(format_args!(
        "wrote {} ({} steps, {} methods, {:.1} MB): topics {}",
        args.mcap.display(),
        stats.steps,
        methods.len(),
        bytes.len() as f64 / 1e6,
        stats
            .messages
            .iter()
            .map(|(t, n)| format!("{t} ({n})"))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    output::note(
        "open it in Foxglove: File > Open local file, then Layouts > Import from file: docs/foxglove-layout.json (a 3D panel on /scene, Plot panels on /errors/*.control and /errors/*.estimation)",
    );
    Ok(())
}
