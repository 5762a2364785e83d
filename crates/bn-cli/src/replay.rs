//! `bn-cli replay`: run estimators open loop on recorded observations (a
//! `bn-cli simulate` MCAP file, or a CSV flight log), and write their
//! estimates and errors.
//!
//! The CSV layout (header required, columns in any order, `#` comments):
//!
//! ```text
//! trial,step,bearing_x,bearing_y,agent_vx,agent_vy,agent_x,agent_y[,target_x,target_y,target_vx,target_vy]
//! ```
//!
//! `bearing` is the unit vector agent → target (empty or `nan` for "no
//! measurement"), `agent_v` the velocity applied over the previous step,
//! `agent` the agent position; the optional `target` columns are ground
//! truth, for errors. Steps of a trial must be `0, 1, 2, …` in order.

use alloc::collections::BTreeMap;
use core::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use bn_sim::Models;
use bn_sim::replay::{Recorded, Replayed, replay};
use clap::Args;

use crate::eval::scenario_with;
use crate::output::{self, PendingFile};

/// Arguments of `bn-cli replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The recording: an MCAP file from `bn-cli simulate` (`.mcap`) or a CSV
    /// log in the layout of `bn-cli replay --help`.
    pub file: PathBuf,
    /// Comma-separated estimators (registry names such as ekf,ukf,pf; or
    /// `filters` for every Bayesian filter).
    #[arg(long, default_value = "filters")]
    pub estimators: String,
    /// For an MCAP file: whose observations to replay (a method name as in
    /// the file's `/observations/<method>` channels). Default: the first.
    #[arg(long)]
    pub source: Option<String>,
    /// The scenario that supplies the time step, the prior p̂_T(0), the
    /// seed and the estimators' parameter tables. Default: nonholonomic.
    #[arg(long, default_value = "nonholonomic")]
    pub scenario: String,
    /// LSTM weights, for `lstm`. Default: the shipped model.
    #[arg(long, value_name = "PATH")]
    pub weights: Option<PathBuf>,
    /// Write every step's estimates (and errors, with ground truth) as CSV.
    #[arg(long, value_name = "PATH")]
    pub csv: Option<PathBuf>,
}

/// One recorded trial with its optional ground truth.
struct Log {
    observations: Recorded,
    truth: Vec<([f64; 2], [f64; 2])>,
}

/// Runs `bn-cli replay`.
pub fn run(args: &ReplayArgs) -> Result<()> {
    let mut scenario = scenario_with(&args.scenario, None, None, None)?;
    let is_mcap = args
        .file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    let (logs, source) = if is_mcap {
        read_mcap(&args.file, args.source.as_deref(), &mut scenario)?
    } else {
        if args.source.is_some() {
            bail!("--source applies to MCAP recordings only");
        }
        (read_csv(&args.file)?, "the CSV log".to_string())
    };
    let names = expand(&args.estimators)?;
    let models = if names.iter().any(|n| n == "lstm") {
        let path = args
            .weights
            .clone()
            .unwrap_or_else(|| PathBuf::from(crate::eval::DEFAULT_WEIGHTS));
        Models::with_lstm_file(&path)
            .with_context(|| format!("loading the LSTM weights `{}`", path.display()))?
    } else {
        Models::default()
    };
    let out = args.csv.as_deref().map(PendingFile::new).transpose()?;
    let trials: Vec<Recorded> = logs.iter().map(|l| l.observations.clone()).collect();
    let steps: usize = trials.iter().map(|t| t.bearing.len()).sum();
    let mut results = Vec::with_capacity(names.len());
    for name in &names {
        let r = replay(&scenario, &models, name, &trials)
            .with_context(|| format!("replaying `{name}`"))?;
        results.push((name.clone(), r));
    }
    // The file first: it is complete whatever becomes of stdout.
    if let (Some(out), Some(path)) = (out, &args.csv) {
        out.commit(csv(&logs, &results).as_bytes())?;
        output::note(format_args!("wrote {}", path.display()));
    }
    output::print(&format!(
        "{} trial(s), {steps} steps from {source} (dt {} s); estimators from step 0\n{}",
        logs.len(),
        scenario.dt,
        summary(&logs, &results)
    ))
}

/// The estimator names of `list`, with the `filters` group expanded.
fn expand(list: &str) -> Result<Vec<String>> {
    let mut out: Vec<String> = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if name.eq_ignore_ascii_case("filters") {
            out.extend(
                bn_sim::method::filters::ALL
                    .iter()
                    .map(|e| e.name.to_string()),
            );
        } else {
            bn_sim::method::Registry::builtin().estimator(name)?;
            out.push(name.to_string());
        }
    }
    out.dedup();
    if out.is_empty() {
        bail!("--estimators names no estimator");
    }
    Ok(out)
}

fn read_mcap(
    path: &Path,
    source: Option<&str>,
    scenario: &mut bn_sim::Scenario,
) -> Result<(Vec<Log>, String)> {
    let bytes = bn_sim::input::read_file(path, "recording", bn_sim::input::MAX_DATA_BYTES)?;
    let run = bn_sim::mcap_log::read_observations(&bytes, source)
        .with_context(|| format!("reading `{}`", path.display()))?;
    if let Some(dt) = run.dt
        && (dt - scenario.dt).abs() > 1e-9
    {
        output::note(format_args!(
            "note: the recording's step is {dt} s; using it instead of the scenario's {} s",
            scenario.dt
        ));
        scenario.dt = dt;
    }
    let source = format!("`{}` ({})", path.display(), run.method);
    Ok((
        vec![Log {
            observations: run.observations,
            truth: run.truth,
        }],
        source,
    ))
}

/// Parses the CSV layout of the module docs.
fn read_csv(path: &Path) -> Result<Vec<Log>> {
    let text = bn_sim::input::read_text(path, "recording", bn_sim::input::MAX_DATA_BYTES)?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((_, header)) = lines.next() else {
        bail!("`{}` is empty", path.display());
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let col = |name: &str| cols.iter().position(|c| *c == name);
    let required = [
        "trial",
        "step",
        "bearing_x",
        "bearing_y",
        "agent_vx",
        "agent_vy",
        "agent_x",
        "agent_y",
    ];
    let mut idx = [0usize; 8];
    for (i, name) in required.iter().enumerate() {
        idx[i] = col(name).with_context(|| {
            format!(
                "`{}`: the header has no `{name}` column (needs {})",
                path.display(),
                required.join(",")
            )
        })?;
    }
    let truth_cols: Option<Vec<usize>> = ["target_x", "target_y", "target_vx", "target_vy"]
        .iter()
        .map(|n| col(n))
        .collect();
    let mut trials: BTreeMap<u64, Log> = BTreeMap::new();
    for (line_no, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let at = |i: usize| -> Result<f64> {
            let f = fields.get(i).copied().unwrap_or("");
            if f.is_empty() || f.eq_ignore_ascii_case("nan") {
                return Ok(f64::NAN);
            }
            f.parse::<f64>().with_context(|| {
                format!(
                    "`{}` line {}: `{f}` in column `{}` is not a number",
                    path.display(),
                    line_no + 1,
                    cols.get(i).copied().unwrap_or("?")
                )
            })
        };
        let whole = |i: usize| -> Result<u64> {
            let v = at(i)?;
            if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v < 1e15 {
                Ok(v as u64)
            } else {
                bail!(
                    "`{}` line {}: `{}` must be a whole number >= 0",
                    path.display(),
                    line_no + 1,
                    cols[i]
                )
            }
        };
        let (trial, step) = (whole(idx[0])?, whole(idx[1])?);
        let log = trials.entry(trial).or_insert_with(|| Log {
            observations: Recorded::default(),
            truth: Vec::new(),
        });
        if step as usize != log.observations.bearing.len() {
            bail!(
                "`{}` line {}: trial {trial} step {step} out of order (expected step {})",
                path.display(),
                line_no + 1,
                log.observations.bearing.len()
            );
        }
        let v = |i: usize| at(idx[i]).map(|x| x as f32);
        log.observations.bearing.push([v(2)?, v(3)?]);
        log.observations.agent_velocity.push([v(4)?, v(5)?]);
        log.observations.agent_position.push([v(6)?, v(7)?]);
        for (name, p) in [
            ("agent_vx", log.observations.agent_velocity.last()),
            ("agent_x", log.observations.agent_position.last()),
        ] {
            if p.is_some_and(|p| !(p[0].is_finite() && p[1].is_finite())) {
                bail!(
                    "`{}` line {}: the agent columns from `{name}` must be finite",
                    path.display(),
                    line_no + 1
                );
            }
        }
        if let Some(t) = &truth_cols {
            log.truth
                .push(([at(t[0])?, at(t[1])?], [at(t[2])?, at(t[3])?]));
        }
    }
    if trials.is_empty() {
        bail!("`{}` has a header but no rows", path.display());
    }
    Ok(trials.into_values().collect())
}

/// Position and velocity error of one estimate against the truth, if both
/// are there.
fn errors(log: &Log, r: &Replayed, k: usize) -> Option<(f64, f64)> {
    let (p, v) = log.truth.get(k)?;
    let e = r.estimates[k];
    let a = log.observations.agent_position[k];
    if r.failed[k] || !p[0].is_finite() {
        return None;
    }
    let ex = f64::from(a[0]) + f64::from(e[0]) - p[0];
    let ey = f64::from(a[1]) + f64::from(e[1]) - p[1];
    let (evx, evy) = (f64::from(e[2]) - v[0], f64::from(e[3]) - v[1]);
    Some((ex.hypot(ey), evx.hypot(evy)))
}

fn summary(logs: &[Log], results: &[(String, Vec<Replayed>)]) -> String {
    let has_truth = logs.iter().any(|l| !l.truth.is_empty());
    let mut out = String::new();
    let w = crate::table::width_at_least(10, results.iter().map(|(name, _)| name));
    let _ = writeln!(
        out,
        "\n{:<w$} | {:>10} | {:>22} | {:>22}",
        "estimator", "failed", "position error (m)", "velocity error (m/s)"
    );
    let _ = writeln!(out, "{}", "-".repeat(w + 64));
    for (name, runs) in results {
        let failed: usize = runs
            .iter()
            .map(|r| r.failed.iter().filter(|&&f| f).count())
            .sum();
        let (mut sp, mut sv, mut n) = (0.0, 0.0, 0usize);
        for (log, r) in logs.iter().zip(runs) {
            for k in 0..r.estimates.len() {
                if let Some((p, v)) = errors(log, r, k) {
                    sp += p;
                    sv += v;
                    n += 1;
                }
            }
        }
        let (p, v) = if has_truth && n > 0 {
            (
                format!("{:.3}", sp / n as f64),
                format!("{:.3}", sv / n as f64),
            )
        } else {
            ("- (no truth)".into(), "-".into())
        };
        let _ = writeln!(out, "{name:<w$} | {failed:>10} | {p:>22} | {v:>22}");
    }
    if has_truth {
        let _ = writeln!(
            out,
            "\nerrors: mean over every step of every trial (failed steps left out)"
        );
    }
    out
}

fn csv(logs: &[Log], results: &[(String, Vec<Replayed>)]) -> String {
    let mut out = String::from(
        "estimator,trial,step,d_x,d_y,v_x,v_y,var_d_x,var_d_y,var_v_x,var_v_y,failed,position_error,velocity_error\n",
    );
    for (name, runs) in results {
        for (t, (log, r)) in logs.iter().zip(runs).enumerate() {
            for k in 0..r.estimates.len() {
                let e = r.estimates[k];
                let c = r.covariances[k];
                let (pe, ve) = errors(log, r, k)
                    .map_or((String::new(), String::new()), |(p, v)| {
                        (p.to_string(), v.to_string())
                    });
                let _ = writeln!(
                    out,
                    "{name},{t},{k},{},{},{},{},{},{},{},{},{},{pe},{ve}",
                    e[0],
                    e[1],
                    e[2],
                    e[3],
                    c[0],
                    c[5],
                    c[10],
                    c[15],
                    u8::from(r.failed[k])
                );
            }
        }
    }
    out
}
