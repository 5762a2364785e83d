//! The text tables `bn-cli eval` prints, shaped like the paper's Table I.

use core::fmt::Write;

use bn_sim::eval::{EvalReport, GridReport};
use bn_sim::metrics::Stats;
use bn_sim::scenario::Average;

/// The width of a column holding `cells`: the longest in characters (as
/// `format!` pads), and at least `min` (the width the tables had before
/// labels could be longer, so their usual output is unchanged).
pub fn width_at_least<S: AsRef<str>>(min: usize, cells: impl IntoIterator<Item = S>) -> usize {
    cells
        .into_iter()
        .map(|c| c.as_ref().chars().count())
        .fold(min, usize::max)
}

fn pm(s: &Stats) -> String {
    if s.count == 0 {
        "-".into()
    } else {
        format!("{:.3} ± {:.3}", s.mean, s.std)
    }
}

/// Renders the header, the per-sweep-value rows (for sweeps) and the
/// per-method summary.
pub fn render(report: &EvalReport) -> String {
    let mut out = String::new();
    let s = &report.scenario;
    let average = match report.average {
        Average::Whole => "whole-trial mean".to_string(),
        Average::Last => format!(
            "mean over the last {} steps",
            s.metric.last_steps.min(s.steps)
        ),
    };
    let _ = writeln!(
        out,
        "{}: {} trials × {} steps (dt {} s), seed {}, per-trial metric: {average}",
        s.name, s.trials, s.steps, s.dt, s.seed
    );
    let _ = writeln!(
        out,
        "gains k_t = {}, k_r = {}, d* = {} m; errors in m\n",
        s.control.k_t, s.control.k_r, s.control.d_star
    );

    if let Some(label) = &report.sweep_label {
        let _ = write!(out, "{label:>20}");
        let headers: Vec<String> = report
            .methods
            .iter()
            .map(|m| format!("{} ctrl / est", m.name()))
            .collect();
        let widths: Vec<usize> = headers.iter().map(|h| width_at_least(22, [h])).collect();
        for (header, w) in headers.iter().zip(&widths) {
            let _ = write!(out, " | {header:>w$}");
        }
        out.push('\n');
        for t in &report.trials {
            let _ = write!(out, "{:>20.3}", t.sweep_value.unwrap_or(f64::NAN));
            for (r, w) in t.results.iter().zip(&widths) {
                let cell = format!(
                    "{:.3} / {:.3}{}",
                    r.control.get(report.average),
                    r.estimation.get(report.average),
                    if r.lost { " LOST" } else { "" }
                );
                let _ = write!(out, " | {cell:>w$}");
            }
            out.push('\n');
        }
        out.push('\n');
    }

    // The method column is as wide as its longest label, and at least 20.
    let w = width_at_least(20, report.summary.iter().map(|m| m.method.label()));
    // A column of track re-initialisations (divergence recovery), only
    // where some method re-initialised.
    let reinit = report.summary.iter().any(|m| m.reinitialisations > 0);
    let reinit_header = if reinit {
        format!(" | {:>22}", "Re-inits (trials)")
    } else {
        String::new()
    };
    let _ = writeln!(
        out,
        "{:<w$} | {:>17} | {:>20} | {:>12} | {:>17} | {:>20}{reinit_header}",
        "Method",
        "Control error",
        "Estimation error",
        "Lost",
        "Control (common)",
        "Estimation (common)"
    );
    let _ = writeln!(
        out,
        "{}",
        "-".repeat(w + 17 + 20 + 12 + 17 + 20 + 15 + reinit_header.chars().count())
    );
    for m in &report.summary {
        let lost = format!("{:.1}% ({})", 100.0 * m.lost_fraction, m.lost);
        let reinit_cell = if reinit {
            let cell = format!("{} ({})", m.reinitialisations, m.reinitialised_trials);
            format!(" | {cell:>22}")
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "{:<w$} | {:>17} | {:>20} | {:>12} | {:>17} | {:>20}{reinit_cell}",
            m.method.label(),
            pm(&m.control),
            pm(&m.estimation),
            lost,
            pm(&m.control_common),
            pm(&m.estimation_common),
        );
    }
    let _ = writeln!(
        out,
        "\n\"common\": the {} of {} trials that no method lost (lost: range > {} m for {} consecutive steps after step {}).",
        report.common_trials,
        s.trials,
        s.track_loss.max_range,
        s.track_loss.consecutive_steps,
        s.track_loss.after_step
    );
    for m in report.summary.iter().filter(|m| m.failed_steps > 0) {
        let _ = writeln!(
            out,
            "note: {}'s estimator failed at {} steps (numerically); the loop held its last good estimate there.",
            m.method.label(),
            m.failed_steps
        );
    }
    out += &render_team(report, w);
    out += &render_standoff(report, w);
    out += &render_targets(report, w);
    let with_nees: Vec<_> = report
        .summary
        .iter()
        .filter_map(|m| m.nees.as_ref().map(|n| (m, n)))
        .collect();
    if !with_nees.is_empty() {
        let _ = writeln!(
            out,
            "\nNEES of [d, v_T] (4 dof; mean ± std over trials of each trial's mean; a consistent filter averages 4):"
        );
        for (m, n) in with_nees {
            let ((lo, hi), verdict) = bn_sim::metrics::nees_verdict_95(4, n.count, n.mean);
            let _ = writeln!(
                out,
                "  {:<w$} {:>16}   95 % band for {} trials [{lo:.2}, {hi:.2}]: {verdict}",
                m.method.label(),
                pm(n),
                n.count
            );
        }
    }
    out
}

/// The team section of [`render`] (team scenarios only): each method's
/// spacing (RMS gap deviation from the rule's gaps, last steps and whole
/// trial), the time to 1°, the closest approach and the separation rule's
/// counts.
fn render_team(report: &EvalReport, w: usize) -> String {
    let with_team: Vec<_> = report
        .summary
        .iter()
        .filter_map(|m| m.team.as_ref().map(|t| (m, t)))
        .collect();
    if with_team.is_empty() {
        return String::new();
    }
    let s = &report.scenario;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\nTeam of {} ({} spacing; network: {}, loss {}, latency {} steps): the gaps' RMS deviation from the rule's (deg), mean ± std over trials",
        s.team.agents,
        s.team.spacing.name(),
        s.network.topology.name(),
        s.network.loss,
        s.network.latency_steps
    );
    let _ = writeln!(
        out,
        "  {:<w$} {:>18} {:>18} {:>24} {:>9} {:>10} {:>11}",
        "method",
        "last steps",
        "whole trial",
        "to 1° (s)",
        "min d (m)",
        "violations",
        "lost agents"
    );
    for (m, t) in with_team {
        let reached = if t.spacing_reached_s.count == 0 {
            "never".to_string()
        } else if t.spacing_never > 0 {
            format!("{} ({} never)", pm(&t.spacing_reached_s), t.spacing_never)
        } else {
            pm(&t.spacing_reached_s)
        };
        let _ = writeln!(
            out,
            "  {:<w$} {:>18} {:>18} {:>24} {:>9.2} {:>10} {:>11}",
            m.method.label(),
            pm(&t.spacing_last_deg),
            pm(&t.spacing_whole_deg),
            reached,
            t.min_distance,
            t.separation_violations,
            t.lost_agents
        );
    }
    let _ = writeln!(
        out,
        "  (min separation {} m; the rule changed {} commanded steps in all)",
        s.team.min_separation,
        with_team_interventions(report)
    );
    out
}

/// The stand-off section of [`render`] (scenarios with `[standoff]`):
/// each method's share of steps in the sector, its RMS range and angle
/// errors and its band violations, over the steps from `settle_s` on.
fn render_standoff(report: &EvalReport, w: usize) -> String {
    let Some(spec) = &report.scenario.standoff else {
        return String::new();
    };
    let rows: Vec<_> = report
        .summary
        .iter()
        .filter_map(|m| m.standoff.as_ref().map(|t| (m, t)))
        .collect();
    if rows.is_empty() {
        return String::new();
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\nStand-off at d* = {} m, θ* = {}°: sector ±{}°, band ±{} m, from {} s on; mean ± std over trials",
        report.scenario.control.d_star, spec.angle_deg, spec.sector_deg, spec.band, spec.settle_s
    );
    let _ = writeln!(
        out,
        "  {:<w$} {:>13} {:>12} {:>18} {:>10} {:>18}",
        "method", "in sector (%)", "outside", "range RMS (m)", "off band", "angle RMS (deg)"
    );
    for (m, t) in rows {
        let _ = writeln!(
            out,
            "  {:<w$} {:>13.2} {:>12} {:>18} {:>10} {:>18}",
            m.method.label(),
            100.0 * t.sector_kept_pooled,
            t.sector_violations,
            pm(&t.range_rms),
            t.band_violations,
            pm(&t.angle_rms_deg),
        );
    }
    out
}

/// The multi-target section of [`render`] (scenarios with scans): each
/// method's GOSPA from `settle_s` on, its missed targets and false tracks
/// per step, the identity of the designated target, and the clearance
/// `min_i ‖p_A − p_i‖ − d*` to the true targets (its mean, its smallest
/// value per trial and the share of steps below 0).
fn render_targets(report: &EvalReport, w: usize) -> String {
    let rows: Vec<_> = report
        .summary
        .iter()
        .filter_map(|m| m.targets.as_ref().map(|t| (m, t)))
        .collect();
    if rows.is_empty() {
        return String::new();
    }
    let s = &report.scenario;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\n{} target(s), detection probability {}, clutter {} per scan: GOSPA (c = {} m, p = {}, α = 2) and clearance (min_i |p_A - p_i| - d*, d* = {} m) from {} s on; mean ± std over trials",
        s.targets.count,
        s.sensor.detection_probability,
        s.sensor.clutter_rate,
        s.targets.gospa_c,
        s.targets.gospa_p,
        s.control.d_star,
        s.targets.settle_s
    );
    let _ = writeln!(
        out,
        "  {:<w$} {:>16} {:>16} {:>14} {:>14} {:>12} {:>10} {:>16} {:>16} {:>10}",
        "method",
        "GOSPA (m)",
        "localis. (m)",
        "missed/step",
        "false/step",
        "no switch",
        "switches",
        "clearance (m)",
        "min clear. (m)",
        "clear. < 0"
    );
    for (m, t) in rows {
        let trials = t.gospa.count.max(1);
        let _ = writeln!(
            out,
            "  {:<w$} {:>16} {:>16} {:>14} {:>14} {:>11.1}% {:>10} {:>16} {:>16} {:>9.2}%",
            m.method.label(),
            pm(&t.gospa),
            pm(&t.localisation),
            pm(&t.missed),
            pm(&t.false_tracks),
            100.0 * t.no_switch_trials as f64 / trials as f64,
            t.switches,
            pm(&t.clearance),
            pm(&t.min_clearance),
            100.0 * t.clearance_violation.mean,
        );
    }
    out
}

fn with_team_interventions(report: &EvalReport) -> u64 {
    report
        .summary
        .iter()
        .filter_map(|m| m.team.as_ref())
        .map(|t| t.separation_interventions)
        .sum()
}

/// Renders a grid evaluation: per method, at each value of the stepped
/// field, its loss rate and its control and estimation errors over the
/// trials it kept ([`EvalReport::tracked`]: a diverged track would swamp
/// a mean over all trials, and is counted in the loss rate instead).
pub fn render_grid(report: &GridReport) -> String {
    let mut out = String::new();
    let Some(first) = report.points.first() else {
        return out;
    };
    let s = &first.scenario;
    let average = match first.average {
        Average::Whole => "whole-trial mean".to_string(),
        Average::Last => format!(
            "mean over the last {} steps",
            s.metric.last_steps.min(s.steps)
        ),
    };
    let parameter = &report.grid.parameter;
    let _ = writeln!(
        out,
        "{}: {} trials × {} steps (dt {} s) at each of {} values of {parameter}, seed {}, \
         per-trial metric: {average}",
        s.name,
        s.trials,
        s.steps,
        s.dt,
        report.points.len(),
        s.seed
    );
    let stepped = if parameter.starts_with("control.") {
        " (at the first value)"
    } else {
        ""
    };
    let _ = writeln!(
        out,
        "gains k_t = {}, k_r = {}, d* = {} m{stepped}; errors are means over the trials each \
         method kept (not lost)\n",
        s.control.k_t, s.control.k_r, s.control.d_star
    );
    let width = report
        .grid
        .values
        .iter()
        .map(|v| v.to_string().len())
        .max()
        .unwrap_or(0)
        .max(7);
    let label_width = first
        .methods
        .iter()
        .map(|m| m.label().chars().count() + 2)
        .chain([parameter.chars().count(), 22])
        .max()
        .unwrap_or(22);
    let _ = write!(out, "{parameter:<label_width$}");
    for v in &report.grid.values {
        let _ = write!(out, " | {:>width$}", v.to_string());
    }
    out.push('\n');
    let _ = writeln!(
        out,
        "{}",
        "-".repeat(label_width + report.grid.values.len() * (width + 3))
    );
    type Cell = fn(&EvalReport, usize) -> String;
    fn error(s: Stats) -> String {
        if s.count == 0 {
            "-".to_string()
        } else {
            format!("{:.3}", s.mean)
        }
    }
    let sections: [(&str, Cell); 3] = [
        ("lost (% of trials)", |r, i| {
            r.summary
                .get(i)
                .map_or_else(|| "-".into(), |m| format!("{:.1}", 100.0 * m.lost_fraction))
        }),
        ("control error (m), kept tracks", |r, i| {
            error(r.tracked(i).0)
        }),
        ("estimation error (m), kept tracks", |r, i| {
            error(r.tracked(i).1)
        }),
    ];
    for (title, cell) in sections {
        let _ = writeln!(out, "{title}");
        for (i, method) in first.methods.iter().enumerate() {
            let _ = write!(out, "{:<label_width$}", format!("  {}", method.label()));
            for point in &report.points {
                let _ = write!(out, " | {:>width$}", cell(point, i));
            }
            out.push('\n');
        }
    }
    let _ = writeln!(
        out,
        "\nlost: range > {} m for {} consecutive steps after step {}. Every value runs the same \
         targets and the same per-trial random streams (seed {}).",
        s.track_loss.max_range, s.track_loss.consecutive_steps, s.track_loss.after_step, s.seed
    );
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // tests may unwrap

    use super::*;
    use bn_sim::eval::evaluate;
    use bn_sim::{Method, Models, Scenario};

    /// The byte offsets (in characters) of every `|` of a line.
    fn bars(line: &str) -> Vec<usize> {
        line.chars()
            .enumerate()
            .filter(|(_, c)| *c == '|')
            .map(|(i, _)| i)
            .collect()
    }

    fn report(preset: &str, methods: &str) -> EvalReport {
        let mut scenario = Scenario::preset(preset).unwrap();
        scenario.trials = 2;
        scenario.steps = 60;
        let methods = Method::parse_list(methods).unwrap();
        evaluate(&scenario, &methods, &Models::default(), &|_| {}).unwrap()
    }

    #[test]
    fn long_method_labels_widen_the_column_and_the_columns_line_up() {
        let report = report("nonholonomic", "ekf+exact-orbit,oracle+torok-k0,deghat");
        let longest = report
            .summary
            .iter()
            .map(|m| m.method.label().chars().count())
            .max()
            .unwrap();
        assert!(longest > 20, "the labels are not long: {longest}");
        let text = render(&report);
        let rows: Vec<&str> = text
            .lines()
            .skip_while(|l| !l.starts_with("Method"))
            .take(1 + 1 + report.summary.len())
            .collect();
        assert_eq!(rows.len(), 5, "{text}");
        let header = bars(rows[0]);
        assert_eq!(header.len(), 5);
        assert_eq!(header[0], longest + 1, "{text}");
        assert_eq!(rows[1].chars().count(), rows[0].chars().count(), "{text}");
        for row in &rows[2..] {
            assert_eq!(bars(row), header, "a row does not line up:\n{text}");
        }
    }

    #[test]
    fn short_labels_keep_the_width_of_twenty() {
        let report = report("nonholonomic", "deghat,sui");
        let text = render(&report);
        let header = text.lines().find(|l| l.starts_with("Method")).unwrap();
        assert_eq!(bars(header)[0], 21, "{text}");
    }

    #[test]
    fn sweep_columns_fit_long_method_names() {
        let report = report("circle", "ekf+exact-orbit,deghat");
        let text = render(&report);
        let lines: Vec<&str> = text.lines().skip(3).take(1 + report.trials.len()).collect();
        let header = bars(lines[0]);
        assert_eq!(header.len(), 2, "{text}");
        for line in &lines[1..] {
            assert_eq!(bars(line), header, "a sweep row does not line up:\n{text}");
        }
        assert!(lines[0].contains("ekf+exact-orbit ctrl / est"));
    }

    #[test]
    fn the_width_counts_characters_not_bytes() {
        assert_eq!(width_at_least(3, ["σ·σ·σ"]), 5);
        assert_eq!(width_at_least(20, ["short"]), 20);
        assert_eq!(width_at_least(0, Vec::<String>::new()), 0);
    }
}
