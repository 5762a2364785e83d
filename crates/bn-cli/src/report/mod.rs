//! `bn-cli report`: every experiment of the paper, its figures and a
//! Markdown report with the project's numbers beside the paper's.
//!
//! ```text
//! DIR/report.md
//! DIR/data/<experiment>.json   each eval run, in `eval --json`'s format
//! DIR/data/<figure>.json       the recorded trials behind trajectory figures
//! DIR/figures/<figure>.{png,svg}
//! DIR/mcap/<figure>.mcap       the trajectory trials, for Foxglove
//! DIR/manifest.json            written last: seed, trial counts, each
//!                              experiment's key and files, and the FNV-1a 64
//!                              hash of every other file (see `manifest`)
//! ```
//!
//! # Publishing
//!
//! A report is built whole in a staging directory beside `DIR` (in its
//! parent, so on the same file system) and replaces `DIR` as a whole, by
//! renaming directories; no file is ever moved into an existing report.
//! With `P` the parent of `DIR`, `N` its name and `PID` this process:
//!
//! 1. Lock `P` (an advisory `flock` on the directory, released however the
//!    process ends): one `bn-cli report` at a time writes beside `DIR`;
//!    another waits.
//! 2. Clean up after killed runs: if `DIR` is missing and an old report
//!    `P/.N.bn-report-old-*` is there, rename it back to `DIR`; remove every
//!    other `P/.N.bn-report-{stage,old,trash}-*`. These names are hidden and
//!    tagged so that nobody's own `N.old-2024` is taken for a leftover.
//! 3. Check that `DIR` may be replaced: missing, empty, or a report: its
//!    manifest lists every file in it, or, without a usable manifest, it is
//!    laid out as a report (`report.md` with the `data/index.json` of the
//!    versions before manifests or a damaged `manifest.json`, and only
//!    `data/`, `figures/` and `mcap/` beside them). Anything else, a user's
//!    directory or a report with files added to it, is refused with the
//!    files named, before anything runs, and left untouched: a report never
//!    deletes a file it did not write.
//! 4. With `--reuse`, read `DIR/manifest.json`: an experiment is reused only
//!    if the manifest is for the same seed and trial counts, its key
//!    (scenario, methods, weights' fingerprint) is unchanged and each of its
//!    files (the data, and the MCAP recording of a trajectory) still has the
//!    listed hash; the verified bytes are what the new report holds. A
//!    missing or damaged manifest means everything is recomputed.
//! 5. Write the whole report into `P/.N.bn-report-stage-PID`,
//!    `manifest.json` last. On an error the staging directory is removed.
//! 6. Check `DIR` again (as in 3), then rename `DIR` to
//!    `P/.N.bn-report-old-PID` (if it exists),
//! 7. rename the staging directory to `DIR` (if that fails, the old report
//!    is renamed back),
//! 8. rename the old directory to `P/.N.bn-report-trash-PID` and remove it.
//!
//! What a kill leaves, and what the next run (step 2) does with it:
//!
//! | killed          | `DIR` is                        | beside it                             | next run                      |
//! |-----------------|---------------------------------|---------------------------------------|-------------------------------|
//! | in steps 1–6    | the old report, untouched (or missing if there was none) | `stage-PID`, part of a report | removes it                    |
//! | between 6 and 7 | missing                         | the whole old report in `old-PID`, `stage-PID` | renames `old-PID` to `DIR`, removes `stage-PID` |
//! | between 7 and 8 | the whole new report            | `old-PID`                             | removes it                    |
//! | in step 8       | the whole new report            | part of `trash-PID`                   | removes it                    |
//!
//! So `DIR` holds the complete old or the complete new report, never a mix:
//! only between the renames of steps 6 and 7 is it missing, for an instant,
//! with the old report whole in `old-PID`. Writes and renames are not
//! `fsync`ed: this covers a killed process, not a power cut (after which the
//! manifest's hashes still keep `--reuse` from trusting a damaged file).

mod experiments;
mod figures;
mod manifest;
mod markdown;
mod paper;
mod publish;
mod supersample;

use alloc::collections::BTreeMap;
use std::fs;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use bn_sim::eval::{EvalReport, evaluate};
use bn_sim::mcap_log::write_mcap;
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::Value;

use bn_sim::experiments::{Experiment, Size, Trajectory, TrajectorySpec};
use figures::{Figure, GridCurves, Histogram, method_color, palette};
use manifest::{Entry, Manifest};
use publish::{Existing, Target};

/// Arguments of `bn-cli report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Output directory: created if missing, else replaced as a whole by the
    /// new report once it is complete; it must be empty or hold an earlier
    /// report (no other files).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Few trials (Table I: 50, Table II: 25 per σ and protocol) to check the pipeline in
    /// seconds; the numbers are then not the paper's protocol.
    #[arg(long)]
    pub quick: bool,
    /// Reuse the data of the earlier report in DIR where its manifest.json
    /// is for the same seed and trial counts, the scenario, methods and
    /// weights are unchanged and the files still match their hashes,
    /// instead of rerunning.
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

/// One planned item (an experiment or a trajectory figure) with its reuse
/// key, its files and, if an earlier report's files are still valid, their
/// data.
struct Planned<P, D> {
    item: P,
    key: Value,
    files: Vec<String>,
    reused: Option<Reused<D>>,
    /// Why an earlier report's data is not reused (with `--reuse`).
    why: Option<String>,
}

/// An earlier report's data for an item: parsed, and the verified bytes of
/// each of its files.
struct Reused<D> {
    data: D,
    bytes: Vec<Vec<u8>>,
}

impl<P, D> Planned<P, D> {
    /// The plan of `item`: reuse its files from `earlier` (the report in
    /// `dir` and its manifest) if they verify and `parse` accepts them.
    fn new(
        item: P,
        key: Value,
        files: Vec<String>,
        earlier: Option<(&Path, &Manifest, u64, Size)>,
        id: &str,
        parse: impl FnOnce(&[u8]) -> core::result::Result<D, String>,
    ) -> Self {
        let found = earlier.map(
            |(dir, m, seed, size)| -> core::result::Result<Reused<D>, String> {
                let bytes = m.reusable(dir, seed, size, id, &key, &files)?;
                let (Some(first), Some(name)) = (bytes.first(), files.first()) else {
                    return Err("it has no files".into());
                };
                let data = parse(first).map_err(|e| format!("{name}: {e}"))?;
                Ok(Reused { data, bytes })
            },
        );
        let (reused, why) = match found {
            Some(Ok(r)) => (Some(r), None),
            Some(Err(why)) => (None, Some(why)),
            None => (None, None),
        };
        Self {
            item,
            key,
            files,
            reused,
            why,
        }
    }
}

/// Writes an item's reused `files` into `stage`, as they were verified.
fn write_reused<D>(stage: &Path, files: &[String], reused: &Reused<D>) -> Result<()> {
    for (rel, bytes) in files.iter().zip(&reused.bytes) {
        write(stage, rel, bytes)?;
    }
    Ok(())
}

/// What the report will do: the plan, what each item's data key is, and
/// what an earlier report in `--out` already holds (with `--reuse`).
struct Plan {
    experiments: Vec<Planned<Experiment, EvalReport>>,
    trajectories: Vec<Planned<TrajectorySpec, Trajectory>>,
}

impl Plan {
    /// The paper's plan for `args`, reusing what `earlier` (the report in
    /// `dir`, with `--reuse`) verifies; fails if anything that must run
    /// needs weights that `weights_dir` lacks.
    fn new(
        args: &ReportArgs,
        size: Size,
        weights_dir: &Path,
        dir: &Path,
        earlier: Option<&Manifest>,
    ) -> Result<Self> {
        let earlier = earlier.map(|m| (dir, m, args.seed, size));
        let experiments: Vec<_> = bn_sim::experiments::experiments(size, args.seed)?
            .into_iter()
            .map(|e| {
                let key = e.key(weights_dir);
                let files = vec![format!("data/{}.json", e.id)];
                let id = e.id.clone();
                let (seed, trials, methods) =
                    (e.scenario.seed, e.scenario.trials, e.methods.clone());
                Planned::new(e, key, files, earlier, &id, |bytes| {
                    let r: EvalReport = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
                    if r.scenario.seed != seed
                        || r.scenario.trials != trials
                        || r.methods != methods
                    {
                        return Err(format!(
                            "it was made with seed {}, {} trials or other methods",
                            r.scenario.seed, r.scenario.trials
                        ));
                    }
                    Ok(r)
                })
            })
            .collect();
        let trajectories: Vec<_> = bn_sim::experiments::trajectories(args.seed)?
            .into_iter()
            .map(|t| {
                let key = t.key(weights_dir);
                let mut files = vec![format!("data/{}.json", t.id)];
                if t.fits_mcap() {
                    files.push(format!("mcap/{}.mcap", t.id));
                }
                let id = t.id.clone();
                Planned::new(t, key, files, earlier, &id, |bytes| {
                    let r: Trajectory = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
                    if r.id != id {
                        return Err(format!("it holds `{}`", r.id));
                    }
                    Ok(r)
                })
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
/// key and files into `entries`.
fn run_experiments(
    planned: Vec<Planned<Experiment, EvalReport>>,
    weights_dir: &Path,
    pool: &rayon::ThreadPool,
    progress: &ProgressBar,
    stage: &Path,
    entries: &mut BTreeMap<String, Entry>,
) -> Result<Vec<(Experiment, EvalReport)>> {
    let mut runs = Vec::new();
    for Planned {
        item: e,
        key,
        files,
        reused,
        why,
    } in planned
    {
        let report = match reused {
            Some(reused) => {
                say(progress, format!("{}: reused {}", e.id, files.join(", ")));
                write_reused(stage, &files, &reused)?;
                reused.data
            }
            None => {
                if let Some(why) = why {
                    say(progress, format!("{}: recomputed ({why})", e.id));
                }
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
                write(
                    stage,
                    &format!("data/{}.json", e.id),
                    serde_json::to_string_pretty(&report)?.as_bytes(),
                )?;
                report
            }
        };
        entries.insert(e.id.clone(), Entry { key, files });
        runs.push((e, report));
    }
    Ok(runs)
}

/// Records (or reuses) every trajectory figure's trial; writes its data
/// and MCAP recording into `stage` and its key and files into `entries`.
fn record_trajectories(
    planned: Vec<Planned<TrajectorySpec, Trajectory>>,
    weights_dir: &Path,
    pool: &rayon::ThreadPool,
    stage: &Path,
    entries: &mut BTreeMap<String, Entry>,
) -> Result<Vec<Trajectory>> {
    let mut trajectories = Vec::new();
    for Planned {
        item: spec,
        key,
        files,
        reused,
        why,
    } in planned
    {
        let t = match reused {
            Some(reused) => {
                eprintln!("{}: reused {}", spec.id, files.join(", "));
                write_reused(stage, &files, &reused)?;
                reused.data
            }
            None => {
                if let Some(why) = why {
                    eprintln!("{}: recomputed ({why})", spec.id);
                }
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
                write(
                    stage,
                    &format!("data/{}.json", spec.id),
                    serde_json::to_string(&t)?.as_bytes(),
                )?;
                t
            }
        };
        entries.insert(spec.id.clone(), Entry { key, files });
        trajectories.push(t);
    }
    Ok(trajectories)
}

/// The earlier report's manifest that `--reuse` may trust, or `None` (and
/// why, on stderr).
fn earlier_manifest(
    args: &ReportArgs,
    size: Size,
    target: &Target,
    existing: Existing,
) -> Option<Manifest> {
    let dir = target.dir.display();
    let why = match existing {
        Existing::Report(m) if m.seed != args.seed => format!(
            "the report in `{dir}` is for seed {}, this one for seed {}",
            m.seed, args.seed
        ),
        Existing::Report(m) if m.size != size => format!(
            "the report in `{dir}` has other trial counts (with{} --quick)",
            if args.quick { "out" } else { "" }
        ),
        Existing::Report(m) => return Some(*m),
        Existing::Unverified(why) => why,
        Existing::Absent | Existing::Empty => format!("there is no report in `{dir}`"),
    };
    eprintln!("--reuse: {why}; nothing is reused");
    None
}

/// Runs `bn-cli report`.
pub fn run(args: &ReportArgs) -> Result<()> {
    let started = Instant::now();
    let weights_dir = args
        .weights_dir
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_WEIGHTS_DIR));
    let size = if args.quick { Size::QUICK } else { Size::FULL };
    let target = Target::new(&args.out)?;
    let _lock = target.lock()?;
    target.recover()?;
    let existing = target.existing()?;
    let earlier = if args.reuse {
        earlier_manifest(args, size, &target, existing)
    } else {
        None
    };
    let plan = Plan::new(args, size, &weights_dir, &target.dir, earlier.as_ref())?;

    // Removed on every error from here on.
    let stage = target.stage()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()
        .context("cannot start the worker threads")?;
    let progress = progress_bar(plan.runs_to_do());
    let mut entries = BTreeMap::new();
    let runs = run_experiments(
        plan.experiments,
        &weights_dir,
        &pool,
        &progress,
        stage.path(),
        &mut entries,
    )?;
    progress.finish_and_clear();
    let trajectories = record_trajectories(
        plan.trajectories,
        &weights_dir,
        &pool,
        stage.path(),
        &mut entries,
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
    // Last: the manifest of everything above, as it is on disk.
    let manifest = Manifest::of_dir(stage.path(), args.seed, size, entries)?;
    manifest.write(stage.path())?;
    // Files put into DIR while this ran would go with it.
    target.existing()?;
    target.swap(stage)?;
    let files: Vec<&String> = manifest.files.keys().collect();
    eprintln!(
        "wrote {} files to {} in {:.1} s: report.md, {} figures (PNG + SVG), {} data files, {}",
        files.len() + 1,
        target.dir.display(),
        started.elapsed().as_secs_f64(),
        files.iter().filter(|f| f.ends_with(".png")).count(),
        files.iter().filter(|f| f.starts_with("data/")).count(),
        manifest::MANIFEST,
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

/// The fault grids' runs, in [`bn_sim::experiments::FAULT_GRIDS`] order,
/// each point's value read back from its scenario's stepped field.
fn fault_curves(runs: &[(Experiment, EvalReport)]) -> Result<Vec<GridCurves<'_>>> {
    let mut grids = Vec::new();
    for fault in bn_sim::experiments::FAULT_GRIDS {
        let grid = fault.grid()?;
        let points = (0..grid.len())
            .map(|i| Ok((grid.value(i), report(runs, &fault.point_id(i))?)))
            .collect::<Result<Vec<_>>>()?;
        grids.push(GridCurves {
            title: fault.title.to_string(),
            parameter: grid.spec.parameter,
            points,
        });
    }
    Ok(grids)
}

/// The team sweeps' runs, in [`bn_sim::experiments::TEAM_GRIDS`] order
/// (the team-size sweep, then the message loss per latency), each titled
/// by what it holds fixed.
fn team_curves(runs: &[(Experiment, EvalReport)]) -> Result<Vec<GridCurves<'_>>> {
    let mut grids = Vec::new();
    for sweep in bn_sim::experiments::TEAM_GRIDS {
        let grid = sweep.grid()?;
        let points = (0..grid.len())
            .map(|i| Ok((grid.value(i), report(runs, &sweep.point_id(i))?)))
            .collect::<Result<Vec<_>>>()?;
        grids.push(GridCurves {
            title: sweep.title.to_string(),
            parameter: grid.spec.parameter,
            points,
        });
    }
    Ok(grids)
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
    let grids = fault_curves(runs)?;
    Figure::Faults(&grids).write(
        &dir.join("faults-grid"),
        (1500, 40 + 300 * grids.len() as u32),
    )?;

    let targets = [
        GridCurves {
            title: "3 targets, 3 agents, P_D 0.9".into(),
            parameter: "sensor.clutter_rate (false bearings per scan)".into(),
            points: vec![
                (0.0, report(runs, "targets-3-team-clutter0")?),
                (2.0, report(runs, "targets-3-team")?),
                (5.0, report(runs, "targets-3-team-clutter5")?),
            ],
        },
        GridCurves {
            title: "3 targets, 3 agents, clutter 2".into(),
            parameter: "sensor.detection_probability".into(),
            points: vec![
                (0.7, report(runs, "targets-3-team-pd07")?),
                (0.9, report(runs, "targets-3-team")?),
            ],
        },
    ];
    Figure::Targets(&targets).write(&dir.join("targets-gospa"), (1500, 560))?;

    let mut teams = team_curves(runs)?.into_iter();
    let agents = teams.next().context("no team-size sweep")?;
    let agents = GridCurves {
        parameter: "team.agents (N)".into(),
        ..agents
    };
    // The loss sweeps' lines are told apart by their latency.
    let loss: Vec<GridCurves> = teams
        .map(|g| GridCurves {
            title: g.points.first().map_or_else(String::new, |(_, r)| {
                format!("latency {} steps", r.scenario.network.latency_steps)
            }),
            parameter: "network.loss (share of messages lost)".into(),
            ..g
        })
        .collect();
    Figure::Teams {
        agents: &agents,
        loss: &loss,
        loss_title: "3 agents, 0.01 rad",
    }
    .write(&dir.join("teams"), (1800, 860))?;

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
