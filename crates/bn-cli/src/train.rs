//! `bn-cli train`: the paper's iterative on-policy training of the LSTM
//! estimator, on Burn (`bn-train`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use bn_train::{TrainConfig, TrainEvent, TrainOptions};
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::output::PendingFile;

/// Arguments of `bn-cli train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Training config (TOML), e.g. configs/lstm-h64.toml.
    #[arg(long, value_name = "PATH")]
    pub config: PathBuf,
    /// Where the trained model goes (the project's safetensors format).
    #[arg(long, value_name = "PATH")]
    pub out: PathBuf,
    /// Override the config's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Checkpoint directory. Default: OUT with `.checkpoints` in place of its extension.
    #[arg(long, value_name = "DIR")]
    pub checkpoints: Option<PathBuf>,
    /// Continue the run in the checkpoint directory.
    #[arg(long)]
    pub resume: bool,
    /// Training log, one row per epoch (CSV). Default: OUT with `.log.csv`.
    #[arg(long, value_name = "PATH")]
    pub log: Option<PathBuf>,
    /// Run summary (config, history, timing) as JSON. Default: OUT with `.train.json`.
    #[arg(long, value_name = "PATH")]
    pub summary: Option<PathBuf>,
    /// Run at most N iterations now, checkpoint and stop; continue with --resume.
    #[arg(long, value_name = "N")]
    pub stop_after: Option<usize>,
    /// Worker threads for collection and validation (0 = one per core).
    /// Burn trains on one thread.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

fn beside(out: &Path, suffix: &str) -> PathBuf {
    let stem = out
        .file_stem()
        .map_or_else(|| "model".to_string(), |s| s.to_string_lossy().into_owned());
    out.with_file_name(format!("{stem}{suffix}"))
}

/// Runs `bn-cli train`.
pub fn run(args: &TrainArgs) -> Result<()> {
    let mut config = TrainConfig::from_file(&args.config)?;
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    let plan = config.plan()?;
    let log_path = args
        .log
        .clone()
        .unwrap_or_else(|| beside(&args.out, ".log.csv"));
    let summary_path = args
        .summary
        .clone()
        .unwrap_or_else(|| beside(&args.out, ".train.json"));
    let checkpoints = args
        .checkpoints
        .clone()
        .unwrap_or_else(|| beside(&args.out, ".checkpoints"));
    let paths = [&args.out, &log_path, &summary_path];
    for (i, a) in paths.iter().enumerate() {
        if paths[..i].contains(a) {
            bail!("two outputs name the same file `{}`", a.display());
        }
    }
    // Fail on a bad path now, not after the run.
    let out = PendingFile::new(&args.out)?;
    let log = PendingFile::new(&log_path)?;
    let summary = PendingFile::new(&summary_path)?;
    if !args.resume && checkpoints.join("state.json").exists() {
        bail!(
            "`{}` already holds a run: pass --resume to continue it, or remove it",
            checkpoints.display()
        );
    }

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("cannot start the worker threads")?;
    let options = TrainOptions {
        checkpoints: Some(checkpoints.clone()),
        resume: args.resume,
        stop_after: args.stop_after,
    };
    let bars = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
    let style = |template: &str| {
        ProgressStyle::with_template(template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ")
    };
    let iterations = bars.add(ProgressBar::new(config.schedule.iterations as u64));
    iterations.set_style(style(
        "iterations [{bar:30}] {pos}/{len} {msg} ({elapsed}, eta {eta})",
    ));
    let epochs = bars.add(ProgressBar::new(0));
    epochs.set_style(style("epoch      [{bar:30}] {pos}/{len} batches {msg}"));
    let epochs_per_iteration = config.schedule.epochs;
    let mut running = (0.0f64, 0usize);
    let mut on_event = |event: &TrainEvent| {
        match event {
        TrainEvent::Started {
            first_iteration, ..
        } => iterations.set_position(*first_iteration as u64),
        TrainEvent::IterationStarted {
            iteration,
            truth_probability,
            learning_rate,
        } => iterations.set_message(format!(
            "iteration {iteration}: s = {truth_probability:.2}, lr = {learning_rate:.1e}, collecting"
        )),
        TrainEvent::Collected {
            iteration,
            windows,
            kept_windows,
            batches,
        } => {
            iterations.set_message(format!(
                "iteration {iteration}: {windows} new windows, {kept_windows} kept"
            ));
            epochs.set_length(*batches as u64);
            epochs.set_position(0);
        }
        TrainEvent::Batch {
            epoch, batch, loss, ..
        } => {
            if *batch == 0 {
                running = (0.0, 0);
                epochs.set_position(0);
            }
            running.0 += f64::from(*loss);
            running.1 += 1;
            epochs.inc(1);
            if batch % 16 == 0 {
                epochs.set_message(format!(
                    "epoch {}/{epochs_per_iteration}, loss {:.5}",
                    epoch + 1,
                    running.0 / running.1 as f64
                ));
            }
        }
        TrainEvent::Epoch(_) => {}
        TrainEvent::Iteration(r) => {
            iterations.inc(1);
            let val = r.validation.as_ref().map_or_else(String::new, |v| {
                format!(
                    ", validation control {:.3} m, estimation {:.3} m, lost {}",
                    v.control, v.estimation, v.lost
                )
            });
            let line = format!(
                "iteration {}: s = {:.2}, loss {:.5}{val} (collect {:.1} s, train {:.1} s, validate {:.1} s)",
                r.iteration,
                r.truth_probability,
                r.loss,
                r.collect_seconds,
                r.train_seconds,
                r.validate_seconds
            );
            if bars.is_hidden() {
                eprintln!("{line}");
            } else {
                let _ = bars.println(line);
            }
        }
    }
    };
    let outcome = pool.install(|| bn_train::train(&config, &options, &mut on_event))?;
    epochs.finish_and_clear();
    iterations.finish_and_clear();

    if outcome.finished {
        let weights = outcome
            .model
            .to_safetensors()
            .context("serialising the trained model")?;
        out.commit(&weights)?;
    }
    log.commit(outcome.history.to_csv().as_bytes())?;
    let (collect, train, validate) = outcome.history.seconds();
    let report = serde_json::json!({
        "config": config,
        "encoding": {
            "hidden_size": plan.encoding.hidden_size,
            "horizon": plan.encoding.horizon,
            "frame": plan.encoding.frame.name(),
            "k_t": plan.encoding.k_t, "k_r": plan.encoding.k_r,
            "d_star": plan.encoding.d_star, "dt": plan.encoding.dt,
        },
        "selected_iteration": outcome.selected_iteration,
        "seconds": { "collect": collect, "train": train, "validate": validate,
                     "this_process": outcome.seconds },
        "window_passes": outcome.history.window_passes(),
        "history": outcome.history,
    });
    summary.commit(serde_json::to_string_pretty(&report)?.as_bytes())?;
    let passes = outcome.history.window_passes();
    eprintln!(
        "trained {} window-passes in {:.1} s of Burn time ({:.0} windows/s); collection {:.1} s, validation {:.1} s",
        passes,
        train,
        passes as f64 / train.max(1e-9),
        collect,
        validate
    );
    if let Some(v) = outcome
        .history
        .iterations
        .get(outcome.selected_iteration)
        .and_then(|r| r.validation.as_ref())
    {
        eprintln!(
            "selected iteration {}: validation control {:.3} ± {:.3} m, estimation {:.3} ± {:.3} m, {} of {} lost",
            outcome.selected_iteration,
            v.control,
            v.control_std,
            v.estimation,
            v.estimation_std,
            v.lost,
            v.trials
        );
    }
    if !outcome.finished {
        eprintln!(
            "stopped after iteration {} of {} as asked; continue with --resume (checkpoints in {}); wrote {}, {}",
            outcome.history.iterations.len(),
            config.schedule.iterations,
            checkpoints.display(),
            log_path.display(),
            summary_path.display()
        );
        return Ok(());
    }
    eprintln!(
        "wrote {}, {}, {} (checkpoints in {})",
        args.out.display(),
        log_path.display(),
        summary_path.display(),
        checkpoints.display()
    );
    Ok(())
}
