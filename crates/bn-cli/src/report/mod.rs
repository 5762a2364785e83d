//! `bn-cli report`: every experiment of the paper, its figures and a
//! Markdown report with the project's numbers beside the paper's.
//!
//! ```text
//! DIR/report.md
//! DIR/data/<experiment>.json   each eval run, in `eval --json`'s format
//! DIR/data/<figure>.json       the recorded trials behind trajectory figures
//! DIR/data/index.json          what produced each data file (for --reuse)
//! DIR/figures/<figure>.{png,svg}
//! DIR/mcap/<figure>.mcap       the trajectory trials, for Foxglove
//! ```
//!
//! Everything is written into a staging directory inside `DIR` and moved
//! into place only when the whole report succeeded.

mod experiments;
mod figures;
mod markdown;
mod paper;
mod supersample;

use std::fs;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use bn_sim::eval::{EvalReport, evaluate};
use bn_sim::mcap_log::write_mcap;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::Value;

use bn_sim::experiments::{Experiment, ReuseIndex, Size, Trajectory, TrajectorySpec};
use figures::{Figure, Histogram, method_color, palette};

/// Arguments of `bn-cli report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Output directory (created if missing; the report's files in it are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Few trials (Table I: 50, Table II: 25 per σ and protocol) to check the pipeline in
    /// seconds; the numbers are then not the paper's protocol.
    #[arg(long)]
    pub quick: bool,
    /// Reuse the data of an earlier report in DIR where its scenario,
    /// methods and weights are unchanged, instead of rerunning.
    #[arg(long)]
    pub reuse: bool,
    /// Seed of every experiment.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Directory of the weights files. Default: the shipped `weights/`.
    #[arg(long, value_name = "DIR")]
    pub weights_dir: Option<PathBuf>,
    /// Worker threads (0 = one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// The shipped weights directory.
const DEFAULT_WEIGHTS_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../weights");

fn write(stage: &Path, rel: &str, bytes: &[u8]) -> Result<()> {
    let path = stage.join(rel);
    if let Some(parent) = path.parent() {
        fs::create_dir_all(parent)
            .with_context(|| format!("cannot create `{}`", parent.display()))?;
    }
    fs::write(&path, bytes).with_context(|| format!("cannot write `{}`", path.display()))
}

/// Moves every file under `stage` to the same place under `out`.
fn publish(stage: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let mut moved = Vec::new();
    let mut dirs = vec![PathBuf::new()];
    while let Some(rel) = dirs.pop() {
        let entries = fs::read_dir(stage.join(&rel))
            .with_context(|| format!("cannot read `{}`", stage.join(&rel).display()))?;
        for entry in entries {
            let entry = entry?;
            let name = rel.join(entry.file_name());
            if entry.file_type()?.is_dir() {
                fs::create_dir_all(out.join(&name))
                    .with_context(|| format!("cannot create `{}`", out.join(&name).display()))?;
                dirs.push(name);
            } else {
                fs::rename(entry.path(), out.join(&name))
                    .with_context(|| format!("cannot write `{}`", out.join(&name).display()))?;
                moved.push(name);
            }
        }
    }
    moved.sort();
    Ok(moved)
}

/// One planned item (an experiment or a trajectory figure) with its reuse
/// key and, if an earlier report's data is still valid, that data.
struct Planned<P, D> {
    item: P,
    key: Value,
    reused: Option<D>,
}

/// What the report will do: the plan, what each item's data key is, and
/// what an earlier report in `--out` already holds (with `--reuse`).
struct Plan {
    experiments: Vec<Planned<Experiment, EvalReport>>,
    trajectories: Vec<Planned<TrajectorySpec, Trajectory>>,
}

impl Plan {
    /// The paper's plan for `args`; fails if anything that must run needs
    /// weights that `weights_dir` lacks.
    fn new(args: &ReportArgs, weights_dir: &Path) -> Result<Self> {
        let size = if args.quick { Size::QUICK } else { Size::FULL };
        let index = if args.reuse {
            ReuseIndex::read(&args.out)
        } else {
            ReuseIndex::default()
        };
        let experiments: Vec<_> = bn_sim::experiments::experiments(size, args.seed)?
            .into_iter()
            .map(|e| {
                let key = e.key(weights_dir);
                let reused = index.reusable(&args.out, &e.id, &key);
                Planned {
                    item: e,
                    key,
                    reused,
                }
            })
            .collect();
        let trajectories: Vec<_> = bn_sim::experiments::trajectories(args.seed)?
            .into_iter()
            .map(|t| {
                let key = t.key(weights_dir);
                let reused = index.reusable(&args.out, &t.id, &key);
                Planned {
                    item: t,
                    key,
                    reused,
                }
            })
            .collect();
        // The weights of everything that runs must exist before the first
        // run starts.
        let needed = experiments
            .iter()
            .filter(|p| p.reused.is_none())
            .filter_map(|p| p.item.weights)
            .chain(
                trajectories
                    .iter()
                    .filter(|p| p.reused.is_none())
                    .flat_map(|p| p.item.runs.iter().filter_map(|r| r.3)),
            );
        for w in needed {
            experiments::weights_path(weights_dir, w)?;
        }
        Ok(Self {
            experiments,
            trajectories,
        })
    }

    /// Trial-method runs still to do (the progress bar's length).
    fn runs_to_do(&self) -> u64 {
        self.experiments
            .iter()
            .filter(|p| p.reused.is_none())
            .map(|p| (p.item.scenario.trials * p.item.methods.len()) as u64)
            .sum()
    }
}

/// A progress bar over the experiments' trial-method runs, with a line per
/// experiment above it (plain lines when stderr is no terminal).
fn progress_bar(len: u64) -> ProgressBar {
    let progress = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    progress.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg:28} [{bar:40}] {pos}/{len} trial-method runs, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    progress
}

fn say(progress: &ProgressBar, line: String) {
    if progress.is_hidden() {
        eprintln!("{line}");
    } else {
        progress.println(line);
    }
}

/// Runs (or reuses) every experiment; writes its data into `stage` and its
/// key into `index`.
fn run_experiments(
    planned: Vec<Planned<Experiment, EvalReport>>,
    weights_dir: &Path,
    pool: &rayon::ThreadPool,
    progress: &ProgressBar,
    stage: &Path,
    index: &mut ReuseIndex,
) -> Result<Vec<(Experiment, EvalReport)>> {
    let mut runs = Vec::new();
    for Planned {
        item: e,
        key,
        reused,
    } in planned
    {
        let report = match reused {
            Some(report) => {
                say(progress, format!("{}: reused data/{}.json", e.id, e.id));
                report
            }
            None => {
                progress.set_message(e.id.clone());
                let (methods, models) =
                    experiments::load(&e.scenario, &e.methods, e.weights, weights_dir)
                        .with_context(|| format!("experiment `{}`", e.id))?;
                let t0 = Instant::now();
                let report = pool
                    .install(|| {
                        evaluate(&e.scenario, &methods, &models, &|n| progress.inc(n as u64))
                    })
                    .with_context(|| format!("experiment `{}`", e.id))?;
                say(
                    progress,
                    format!(
                        "{}: {} trials × {} steps × {} method(s) in {:.1} s",
                        e.id,
                        e.scenario.trials,
                        e.scenario.steps,
                        methods.len(),
                        t0.elapsed().as_secs_f64()
                    ),
                );
                report
            }
        };
        write(
            stage,
            &format!("data/{}.json", e.id),
            serde_json::to_string_pretty(&report)?.as_bytes(),
        )?;
        index.insert(&e.id, key);
        runs.push((e, report));
    }
    Ok(runs)
}

/// Records (or reuses) every trajectory figure's trial; writes its data
/// and MCAP recording into `stage` and its key into `index`.
fn record_trajectories(
    planned: Vec<Planned<TrajectorySpec, Trajectory>>,
    weights_dir: &Path,
    pool: &rayon::ThreadPool,
    stage: &Path,
    index: &mut ReuseIndex,
) -> Result<Vec<Trajectory>> {
    let mut trajectories = Vec::new();
    for Planned {
        item: spec,
        key,
        reused,
    } in planned
    {
        let t = match reused {
            Some(t) => t,
            None => {
                let (t, recorded) = pool
                    .install(|| experiments::record(&spec, weights_dir))
                    .with_context(|| format!("figure `{}`", spec.id))?;
                if spec.fits_mcap() {
                    let mut buffer = Cursor::new(Vec::new());
                    write_mcap(&mut buffer, &recorded, t.d_star, t.dt)
                        .with_context(|| format!("the MCAP recording of `{}`", spec.id))?;
                    write(
                        stage,
                        &format!("mcap/{}.mcap", spec.id),
                        &buffer.into_inner(),
                    )?;
                }
                t
            }
        };
        write(
            stage,
            &format!("data/{}.json", spec.id),
            serde_json::to_string(&t)?.as_bytes(),
        )?;
        index.insert(&spec.id, key);
        trajectories.push(t);
    }
    Ok(trajectories)
}

/// Runs `bn-cli report`.
pub fn run(args: &ReportArgs) -> Result<()> {
    let started = Instant::now();
    let weights_dir = args
        .weights_dir
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_WEIGHTS_DIR));
    if args.out.exists() && !args.out.is_dir() {
        bail!(
            "--out `{}` exists and is not a directory",
            args.out.display()
        );
    }
    fs::create_dir_all(&args.out).with_context(|| {
        format!(
            "cannot create the output directory `{}`",
            args.out.display()
        )
    })?;
    let plan = Plan::new(args, &weights_dir)?;

    let stage = tempfile::Builder::new()
        .prefix(".bn-report-")
        .tempdir_in(&args.out)
        .with_context(|| format!("cannot write into `{}`", args.out.display()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("cannot start the worker threads")?;
    let progress = progress_bar(plan.runs_to_do());
    let mut index = ReuseIndex::default();
    let runs = run_experiments(
        plan.experiments,
        &weights_dir,
        &pool,
        &progress,
        stage.path(),
        &mut index,
    )?;
    progress.finish_and_clear();
    let trajectories = record_trajectories(
        plan.trajectories,
        &weights_dir,
        &pool,
        stage.path(),
        &mut index,
    )?;
    write(
        stage.path(),
        "data/index.json",
        serde_json::to_string_pretty(&index)?.as_bytes(),
    )?;
    draw_figures(stage.path(), &runs, &trajectories)?;

    let command = core::iter::once("bn-cli".to_string())
        .chain(std::env::args().skip(1))
        .map(|a| if a.contains(' ') { format!("'{a}'") } else { a })
        .collect::<Vec<_>>()
        .join(" ");
    let text = markdown::render(&markdown::Inputs {
        runs: &runs,
        quick: args.quick,
        seed: args.seed,
        command: &command,
    });
    write(stage.path(), "report.md", text.as_bytes())?;
    let files = publish(stage.path(), &args.out)?;
    eprintln!(
        "wrote {} files to {} in {:.1} s: report.md, {} figures (PNG + SVG), {} data files",
        files.len(),
        args.out.display(),
        started.elapsed().as_secs_f64(),
        files
            .iter()
            .filter(|f| f.extension().is_some_and(|e| e == "png"))
            .count(),
        files.iter().filter(|f| f.starts_with("data")).count(),
    );
    Ok(())
}

fn report<'a>(runs: &'a [(Experiment, EvalReport)], id: &str) -> Result<&'a EvalReport> {
    runs.iter()
        .find(|(e, _)| e.id == id)
        .map(|(_, r)| r)
        .with_context(|| format!("no experiment `{id}`"))
}

/// Per-trial values of one method's column, as a histogram series.
fn per_trial(
    r: &EvalReport,
    method: usize,
    label: String,
    color: plotters::style::RGBColor,
) -> (Histogram, Histogram) {
    let avg = r.average;
    let c = r
        .trials
        .iter()
        .map(|t| t.results[method].control.get(avg))
        .collect();
    let e = r
        .trials
        .iter()
        .map(|t| t.results[method].estimation.get(avg))
        .collect();
    ((label.clone(), color, c), (label, color, e))
}

fn draw_figures(
    stage: &Path,
    runs: &[(Experiment, EvalReport)],
    trajectories: &[Trajectory],
) -> Result<()> {
    let dir = stage.join("figures");
    fs::create_dir_all(&dir).with_context(|| format!("cannot create `{}`", dir.display()))?;
    for t in trajectories {
        Figure::Trajectory(t).write(&dir.join(&t.id), (1500, 700))?;
    }
    for (id, stem, title) in [
        (
            "fig4-constant-velocity",
            "fig4-constant-velocity-sweep",
            "Constant velocity",
        ),
        ("fig6-circle", "fig6-circle-sweep", "Circle"),
    ] {
        let r = report(runs, id)?;
        Figure::Sweep { report: r, title }.write(&dir.join(stem), (1500, 560))?;
    }
    let fast: Vec<(&str, &EvalReport)> = bn_sim::experiments::FAST_PRESETS
        .iter()
        .map(|name| Ok((*name, report(runs, &format!("fig11-{name}"))?)))
        .collect::<Result<_>>()?;
    Figure::Fast(&fast).write(&dir.join("fig11-fast-target"), (1800, 900))?;

    let t1 = report(runs, "table1-nonholonomic")?;
    let (control, estimation): (Vec<_>, Vec<_>) = t1
        .methods
        .iter()
        .enumerate()
        .map(|(m, &method)| per_trial(t1, m, method.label().into(), method_color(method)))
        .unzip();
    Figure::Histograms {
        title: "Nonholonomic target",
        control: &control,
        estimation: &estimation,
    }
    .write(&dir.join("fig8-nonholonomic-histogram"), (1500, 560))?;

    let (control, estimation): (Vec<_>, Vec<_>) = runs
        .iter()
        .filter(|(e, _)| e.id.starts_with("table2-"))
        .enumerate()
        .map(|(i, (_, r))| {
            let label = format!("LSTM, σ = {}", r.scenario.noise.input_std);
            per_trial(r, 0, label, palette(i))
        })
        .unzip();
    Figure::Histograms {
        title: "Input noise",
        control: &control,
        estimation: &estimation,
    }
    .write(&dir.join("fig10-noise-histogram"), (1500, 560))?;
    Ok(())
}
