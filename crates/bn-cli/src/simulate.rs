//! `bn-cli simulate`: one closed-loop run of every method, recorded as an
//! MCAP file for Foxglove, or served to Foxglove live (`--live`, cargo
//! feature `live`).

use core::time::Duration;
use std::io::Cursor;
use std::path::PathBuf;

use anyhow::{Context, Result};
use bn_sim::mcap_log::{MethodRun, record_methods, write_mcap};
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
    /// Where the MCAP recording goes (at least one of --mcap and --live).
    #[arg(long, value_name = "PATH", required_unless_present = "live")]
    pub mcap: Option<PathBuf>,
    /// Serve the run live to Foxglove over a WebSocket server on localhost
    /// (connect to ws://localhost:PORT), paced at simulated time / --speed;
    /// the server stops by itself after the last step. Needs a build with
    /// `--features live`.
    #[arg(long)]
    pub live: bool,
    /// The live server's port (0: a free one, printed on stderr).
    #[arg(long, value_name = "PORT", default_value_t = 8765, requires = "live")]
    pub live_port: u16,
    /// Simulated seconds per wall-clock second of the live run.
    #[arg(long, value_name = "X", default_value_t = 1.0, requires = "live")]
    pub speed: f64,
    /// Seconds the live run waits for Foxglove to subscribe to /scene
    /// before it starts anyway.
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 30.0,
        requires = "live"
    )]
    pub live_wait: f64,
    /// Seconds the live server stays up after the last step.
    #[arg(long, value_name = "SECONDS", default_value_t = 2.0, requires = "live")]
    pub live_linger: f64,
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
    let live = live_options(args)?;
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
        r.checked_add(if args.mcap.is_some() {
            bn_sim::limits::product(&[methods.len(), scenario.steps, MCAP_BYTES_PER_STEP])?
        } else {
            0
        })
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
    let out = args.mcap.as_deref().map(PendingFile::new).transpose()?;
    let runs = record_methods(&scenario, &methods, &models, args.trial)?;
    if let (Some(out), Some(path)) = (out, &args.mcap) {
        let mut buffer = Cursor::new(Vec::new());
        let stats = write_mcap(&mut buffer, &runs, scenario.control.d_star, scenario.dt)
            .context("writing the MCAP recording")?;
        let bytes = buffer.into_inner();
        out.commit(&bytes)?;
        output::note(format_args!(
            "wrote {} ({} steps, {} methods, {:.1} MB): topics {}",
            path.display(),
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
    }
    if let Some(options) = live {
        serve(&runs, scenario.control.d_star, scenario.dt, options)?;
    }
    Ok(())
}

/// `--live`'s options, checked before the run is simulated.
#[derive(Debug, Clone, Copy)]
// Read only by the `live` feature's `serve`.
#[cfg_attr(not(feature = "live"), allow(dead_code))]
struct Live {
    port: u16,
    speed: f64,
    wait_for_client: Duration,
    linger: Duration,
}

/// The error of `--live` in a build without the feature.
const NO_LIVE: &str = "--live needs a bn-cli built with the `live` feature: \
     cargo build --release -p bn-cli --features live \
     (or cargo run --release -p bn-cli --features live -- simulate ... --live)";

/// `--live*` and `--speed` checked (`None` without `--live`); without the
/// `live` feature, `--live` is an error.
fn live_options(args: &SimulateArgs) -> Result<Option<Live>> {
    if !args.live {
        return Ok(None);
    }
    if cfg!(not(feature = "live")) {
        anyhow::bail!(NO_LIVE);
    }
    if !(args.speed.is_finite() && args.speed > 0.0) {
        anyhow::bail!("--speed {} must be a finite number above 0", args.speed);
    }
    let seconds = |name: &str, s: f64| {
        Duration::try_from_secs_f64(s)
            .map_err(|_| anyhow::anyhow!("{name} {s} must be a number of seconds, 0 or more"))
    };
    Ok(Some(Live {
        port: args.live_port,
        speed: args.speed,
        wait_for_client: seconds("--live-wait", args.live_wait)?,
        linger: seconds("--live-linger", args.live_linger)?,
    }))
}

/// Serves the run live on localhost (feature `live`).
#[cfg(feature = "live")]
fn serve(runs: &[MethodRun], d_star: f64, dt: f64, live: Live) -> Result<()> {
    let options = bn_sim::live::LiveOptions {
        port: live.port,
        speed: live.speed,
        wait_for_client: live.wait_for_client,
        linger: live.linger,
        ..bn_sim::live::LiveOptions::default()
    };
    let simulated = runs.first().map_or(0, |r| r.steps.len()) as f64 * dt;
    let stats = bn_sim::live::serve(runs, d_star, dt, &options, |port| {
        output::note(format_args!(
            "live: serving on ws://{}:{port}; in Foxglove: Open connection > Foxglove WebSocket > \
             ws://localhost:{port}, then Layouts > Import from file: docs/foxglove-layout.json",
            options.host
        ));
        output::note(format_args!(
            "live: waiting up to {} s for a client to subscribe to /scene, then {simulated:.1} simulated s at {}x",
            live.wait_for_client.as_secs_f64(),
            live.speed
        ));
    })
    .context("serving the run live")?;
    output::note(format_args!(
        "live: published {} steps{}; server stopped",
        stats.steps,
        if stats.client_at_start {
            ""
        } else {
            " (no client had subscribed to /scene at the start)"
        }
    ));
    Ok(())
}

/// Without the feature there is nothing to serve with ([`live_options`]
/// refused `--live` already).
#[cfg(not(feature = "live"))]
fn serve(_: &[MethodRun], _: f64, _: f64, _: Live) -> Result<()> {
    anyhow::bail!(NO_LIVE)
}
