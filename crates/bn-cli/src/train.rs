//! `bn-cli train`: the paper's iterative on-policy training of the LSTM
//! estimator, on Burn (`bn-train`).

//!
//! Training is behind the `train` cargo feature, so that `bn-cli eval`
//! builds without Burn:
//! `cargo run --release -p bn-cli --features train -- train --config ...`.

use std::path::PathBuf;

use clap::Args;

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
    /// Worker threads for collection and validation (0 = one per core, at most 1024).
    /// Burn trains on one thread.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// The training run itself (feature `train`).
#[cfg(feature = "train")]
mod run_training {
    use std::path::{Path, PathBuf};

    use anyhow::{Context, Result, bail};
    use bn_train::history::RunSummary;
    use bn_train::{TrainConfig, TrainEvent, TrainOptions, TrainOutcome};
    use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

    use super::TrainArgs;
    use crate::output::PendingFile;

    /// `out` with its extension replaced by `suffix` (`m.safetensors` →
    /// `m.log.csv`).
    fn beside(out: &Path, suffix: &str) -> PathBuf {
        let stem = out
            .file_stem()
            .map_or_else(|| "model".to_string(), |s| s.to_string_lossy().into_owned());
        out.with_file_name(format!("{stem}{suffix}"))
    }

    /// Where a run writes, resolved from the arguments and checked before
    /// the run: the outputs are pending until the run succeeds.
    struct Outputs {
        model: PendingFile,
        log: PendingFile,
        summary: PendingFile,
        paths: Paths,
    }

    /// The paths of a run's log, summary and checkpoints.
    struct Paths {
        log: PathBuf,
        summary: PathBuf,
        checkpoints: PathBuf,
    }

    impl Outputs {
        fn new(args: &TrainArgs) -> Result<Self> {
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
            if !args.resume && bn_train::checkpoint::CheckpointDir::new(&checkpoints).holds_run() {
                bail!(
                    "`{}` already holds a run: pass --resume to continue it, or remove it",
                    checkpoints.display()
                );
            }
            // Fail on a bad path (or two outputs that are one file) now, not
            // after the run.
            let mut outputs = crate::output::Outputs::new();
            Ok(Self {
                model: outputs.add("--out", &args.out)?,
                log: outputs.add("--log", &log_path)?,
                summary: outputs.add("--summary", &summary_path)?,
                paths: Paths {
                    log: log_path,
                    summary: summary_path,
                    checkpoints,
                },
            })
        }
    }

    /// Two progress bars (iterations, and batches of the current epoch)
    /// fed by the trainer's events; plain lines when stderr is no terminal.
    struct Progress {
        bars: MultiProgress,
        iterations: ProgressBar,
        epochs: ProgressBar,
        epochs_per_iteration: usize,
        running_loss: (f64, usize),
    }

    impl Progress {
        fn new(config: &TrainConfig) -> Self {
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
            Self {
                bars,
                iterations,
                epochs,
                epochs_per_iteration: config.schedule.epochs,
                running_loss: (0.0, 0),
            }
        }

        fn on_event(&mut self, event: &TrainEvent) {
            match event {
                TrainEvent::Started {
                    first_iteration, ..
                } => self.iterations.set_position(*first_iteration as u64),
                TrainEvent::IterationStarted {
                    iteration,
                    truth_probability,
                    learning_rate,
                } => self.iterations.set_message(format!(
                    "iteration {iteration}: s = {truth_probability:.2}, lr = {learning_rate:.1e}, collecting"
                )),
                TrainEvent::Collected {
                    iteration,
                    windows,
                    kept_windows,
                    batches,
                } => {
                    self.iterations.set_message(format!(
                        "iteration {iteration}: {windows} new windows, {kept_windows} kept"
                    ));
                    self.epochs.set_length(*batches as u64);
                    self.epochs.set_position(0);
                }
                TrainEvent::Batch {
                    epoch, batch, loss, ..
                } => {
                    if *batch == 0 {
                        self.running_loss = (0.0, 0);
                        self.epochs.set_position(0);
                    }
                    self.running_loss.0 += f64::from(*loss);
                    self.running_loss.1 += 1;
                    self.epochs.inc(1);
                    if batch % 16 == 0 {
                        self.epochs.set_message(format!(
                            "epoch {}/{}, loss {:.5}",
                            epoch + 1,
                            self.epochs_per_iteration,
                            self.running_loss.0 / self.running_loss.1 as f64
                        ));
                    }
                }
                TrainEvent::Epoch(_) => {}
                TrainEvent::Iteration(r) => {
                    self.iterations.inc(1);
                    let val = r.validation.as_ref().map_or_else(String::new, |v| {
                        format!(
                            ", validation control {:.3} m, estimation {:.3} m, lost {}",
                            v.control, v.estimation, v.lost
                        )
                    });
                    self.say(format!(
                        "iteration {}: s = {:.2}, loss {:.5}{val} (collect {:.1} s, train {:.1} s, validate {:.1} s)",
                        r.iteration,
                        r.truth_probability,
                        r.loss,
                        r.collect_seconds,
                        r.train_seconds,
                        r.validate_seconds
                    ));
                }
            }
        }

        fn say(&self, line: String) {
            if self.bars.is_hidden() {
                crate::output::note(line);
            } else {
                let _ = self.bars.println(line);
            }
        }

        fn finish(&self) {
            self.epochs.finish_and_clear();
            self.iterations.finish_and_clear();
        }
    }

    /// Runs `bn-cli train`.
    pub fn run(args: &TrainArgs) -> Result<()> {
        let mut config = TrainConfig::from_file(&args.config)?;
        if let Some(seed) = args.seed {
            config.seed = seed;
        }
        let plan = config.plan()?;
        let outputs = Outputs::new(args)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(args.threads)
            .build()
            .context("cannot start the worker threads")?;
        let options = TrainOptions {
            checkpoints: Some(outputs.paths.checkpoints.clone()),
            resume: args.resume,
            stop_after: args.stop_after,
        };
        let mut progress = Progress::new(&config);
        let outcome = pool.install(|| {
            bn_train::train(&config, &options, &mut |e: &TrainEvent| {
                progress.on_event(e)
            })
        })?;
        progress.finish();

        if outcome.finished {
            let weights = outcome
                .model
                .to_safetensors()
                .context("serialising the trained model")?;
            outputs.model.commit(&weights)?;
        }
        outputs.log.commit(outcome.history.to_csv().as_bytes())?;
        let summary = RunSummary::new(&config, &plan.encoding, &outcome);
        outputs
            .summary
            .commit(serde_json::to_string_pretty(&summary)?.as_bytes())?;
        report(args, &config, &outputs.paths, &outcome, &summary);
        Ok(())
    }

    /// The closing lines: throughput, the selected iteration, what was
    /// written.
    fn report(
        args: &TrainArgs,
        config: &TrainConfig,
        paths: &Paths,
        outcome: &TrainOutcome,
        summary: &RunSummary,
    ) {
        let s = &summary.seconds;
        crate::output::note(format_args!(
            "trained {} window-passes in {:.1} s of Burn time ({:.0} windows/s); collection {:.1} s, validation {:.1} s",
            summary.window_passes,
            s.train,
            summary.window_passes as f64 / s.train.max(1e-9),
            s.collect,
            s.validate
        ));
        if let Some(v) = outcome
            .history
            .iterations
            .get(outcome.selected_iteration)
            .and_then(|r| r.validation.as_ref())
        {
            crate::output::note(format_args!(
                "selected iteration {}: validation control {:.3} ± {:.3} m, estimation {:.3} ± {:.3} m, {} of {} lost",
                outcome.selected_iteration,
                v.control,
                v.control_std,
                v.estimation,
                v.estimation_std,
                v.lost,
                v.trials
            ));
        }
        if !outcome.finished {
            crate::output::note(format_args!(
                "stopped after iteration {} of {} as asked; continue with --resume (checkpoints in {}); wrote {}, {}",
                outcome.history.iterations.len(),
                config.schedule.iterations,
                paths.checkpoints.display(),
                paths.log.display(),
                paths.summary.display()
            ));
            return;
        }
        crate::output::note(format_args!(
            "wrote {}, {}, {} (checkpoints in {})",
            args.out.display(),
            paths.log.display(),
            paths.summary.display(),
            paths.checkpoints.display()
        ));
    }
}

#[cfg(feature = "train")]
pub use run_training::run;

/// Without the `train` feature: says how to get a build that trains.
#[cfg(not(feature = "train"))]
pub fn run(_args: &TrainArgs) -> anyhow::Result<()> {
    anyhow::bail!(
        "this bn-cli was built without training (it keeps Burn out of `eval`); rebuild with \
         the `train` feature: cargo run --release -p bn-cli --features train -- train ..."
    )
}
