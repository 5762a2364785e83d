//! End-to-end test of `bn-cli report --quick`: every output file exists and
//! is what it claims to be, the numbers are `eval`'s for the same seed,
//! `--reuse` reruns nothing, and bad input leaves no report behind.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;
use tempfile::TempDir;

fn bn_cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bn-cli"))
        .args(args)
        .output()
        .expect("cannot run the bn-cli binary")
}

fn check(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what} failed: {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

const FIGURES: [&str; 10] = [
    "fig3-constant-velocity-trajectory",
    "fig4-constant-velocity-sweep",
    "fig5-circle-trajectory",
    "fig6-circle-sweep",
    "fig7-nonholonomic-trajectory",
    "fig8-nonholonomic-histogram",
    "fig9-noise-trajectory",
    "fig10-noise-histogram",
    "fig11-fast-target",
    "fig12-fast-trajectory",
];

const EXPERIMENTS: [&str; 17] = [
    "fig4-constant-velocity",
    "fig6-circle",
    "table1-nonholonomic",
    "filters-whole",
    "filters-k60",
    "filters-nees-cv",
    "table2-sigma00",
    "table2-sigma01",
    "table2-sigma02",
    "table2-sigma03",
    "table2c-sigma00",
    "table2c-sigma01",
    "table2c-sigma02",
    "table2c-sigma03",
    "fig11-fast-constant-velocity",
    "fig11-fast-circle",
    "fig11-fast-nonholonomic",
];

fn read_json(path: &Path) -> Value {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The `mean ± std` cells of `eval`'s printed summary, per method label.
fn eval_cells(stdout: &str) -> Vec<(String, String, String)> {
    stdout
        .lines()
        .filter(|l| l.contains('|') && l.contains('±'))
        .filter_map(|l| {
            let cols: Vec<&str> = l.split('|').map(str::trim).collect();
            (cols.len() >= 3).then(|| {
                (
                    cols[0].to_string(),
                    cols[1].to_string(),
                    cols[2].to_string(),
                )
            })
        })
        .collect()
}

#[test]
fn quick_report_writes_every_file_with_eval_numbers() {
    let dir = TempDir::new().expect("temp dir");
    let out = dir.path().join("report");
    let out_s = out.to_str().expect("utf-8 path");
    let run = bn_cli(&["report", "--quick", "--out", out_s]);
    check(&run, "bn-cli report --quick");

    // Figures: PNG and SVG for each, both non-trivial.
    for stem in FIGURES {
        let png = fs::read(out.join("figures").join(format!("{stem}.png")))
            .unwrap_or_else(|e| panic!("{stem}.png: {e}"));
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png is not a PNG");
        assert!(png.len() > 20_000, "{stem}.png is only {} bytes", png.len());
        let svg = fs::read_to_string(out.join("figures").join(format!("{stem}.svg")))
            .unwrap_or_else(|e| panic!("{stem}.svg: {e}"));
        assert!(svg.contains("<svg"), "{stem}.svg is not an SVG");
        // Titles, axis labels and legends are text.
        assert!(
            svg.matches("<text").count() > 10,
            "{stem}.svg has no labels"
        );
    }

    // Data: each experiment in eval --json's format, with its trials.
    for id in EXPERIMENTS {
        let v = read_json(&out.join("data").join(format!("{id}.json")));
        assert_eq!(v["format_version"], 2, "{id}");
        let trials = v["scenario"]["trials"].as_u64().expect("trials");
        assert_eq!(
            v["trials"].as_array().map(Vec::len),
            Some(trials as usize),
            "{id}"
        );
    }
    let t1 = read_json(&out.join("data/table1-nonholonomic.json"));
    assert_eq!(t1["scenario"]["trials"], 50, "quick Table I has 50 trials");
    for id in ["table2-sigma00", "table2-sigma03"] {
        let v = read_json(&out.join("data").join(format!("{id}.json")));
        assert_eq!(v["scenario"]["trials"], 25, "{id}");
        assert_eq!(v["scenario"]["steps"], 500, "{id}");
    }
    let sigma3 = read_json(&out.join("data/table2-sigma03.json"));
    assert_eq!(sigma3["scenario"]["noise"]["input_std"], 0.3);

    // MCAP recordings of the trajectory trials.
    for stem in [
        "fig3-constant-velocity-trajectory",
        "fig5-circle-trajectory",
        "fig7-nonholonomic-trajectory",
        "fig12-fast-trajectory",
    ] {
        let bytes = fs::read(out.join("mcap").join(format!("{stem}.mcap"))).expect("mcap");
        assert_eq!(&bytes[..8], b"\x89MCAP0\r\n", "{stem}.mcap magic");
        // It reads back with the mcap crate: the scene and one error channel
        // per method, every message in order of simulated time.
        let summary = mcap::Summary::read(&bytes)
            .expect("a valid MCAP file")
            .expect("a summary section");
        let schemas: Vec<String> = summary
            .channels
            .values()
            .filter_map(|c| c.schema.as_ref().map(|s| s.name.clone()))
            .collect();
        assert!(
            schemas.iter().any(|s| s == "foxglove.SceneUpdate"),
            "{stem}: {schemas:?}"
        );
        assert_eq!(
            schemas.iter().filter(|s| *s == "bn.StepErrors").count(),
            4,
            "{stem}: one error channel per method"
        );
        let mut last = 0u64;
        let mut scene = 0usize;
        for message in mcap::MessageStream::new(&bytes).expect("messages") {
            let message = message.expect("a message");
            if message.channel.topic == "/scene" {
                assert!(message.log_time >= last, "{stem}: time goes back");
                last = message.log_time;
                scene += 1;
            }
        }
        let trajectory = read_json(&out.join("data").join(format!("{stem}.json")));
        let steps = trajectory["runs"][0]["agent"]
            .as_array()
            .map_or(0, Vec::len);
        assert_eq!(scene, steps, "{stem}: one scene per step");
    }

    // The report: Table I with the paper's numbers beside ours, Table II,
    // every figure linked, the quick-mode warning.
    let md = fs::read_to_string(out.join("report.md")).expect("report.md");
    for needle in [
        "## Table I",
        "## Table II",
        "2.406 ± 1.440",
        "0.819 ± 0.236",
        "1.414 ± 0.341",
        "Quick mode",
        "Where Table I differs",
    ] {
        assert!(md.contains(needle), "report.md lacks `{needle}`");
    }
    for stem in FIGURES {
        assert!(
            md.contains(&format!("figures/{stem}.png")),
            "report.md does not show {stem}"
        );
    }

    // The numbers are eval's for the same seed and trials: same JSON
    // summary, and eval's printed cells appear in the report.
    let eval_json = dir.path().join("eval.json");
    let eval = bn_cli(&[
        "eval",
        "nonholonomic",
        "--trials",
        "50",
        "--seed",
        "0",
        "--json",
        eval_json.to_str().expect("utf-8"),
    ]);
    check(&eval, "bn-cli eval nonholonomic --trials 50");
    assert_eq!(read_json(&eval_json)["summary"], t1["summary"]);
    let cells = eval_cells(&String::from_utf8_lossy(&eval.stdout));
    assert_eq!(cells.len(), 10, "eval prints the ten default methods");
    for (label, control, estimation) in cells {
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {label} |")))
            .unwrap_or_else(|| panic!("report.md has no Table I row for {label}"));
        assert!(
            row.contains(&control) && row.contains(&estimation),
            "{label}: eval prints {control} / {estimation}, the report says {row}"
        );
    }

    // --reuse rebuilds from the data without rerunning anything.
    let again = bn_cli(&["report", "--quick", "--reuse", "--out", out_s]);
    check(&again, "bn-cli report --quick --reuse");
    let stderr = String::from_utf8_lossy(&again.stderr);
    for id in EXPERIMENTS {
        assert!(
            stderr.contains(&format!("{id}: reused")),
            "{id} was rerun: {stderr}"
        );
    }
    let md2 = fs::read_to_string(out.join("report.md")).expect("report.md");
    // Equal but for the command line it names.
    let strip = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with("bn-cli report"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&md), strip(&md2), "the rebuilt report differs");
}

#[test]
fn report_refuses_bad_paths_and_leaves_nothing() {
    let dir = TempDir::new().expect("temp dir");
    let file = dir.path().join("a-file");
    fs::write(&file, "x").expect("write");
    let run = bn_cli(&["report", "--quick", "--out", file.to_str().expect("utf-8")]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("not a directory"), "{err}");

    let out = dir.path().join("report");
    let missing = dir.path().join("no-weights");
    let run = bn_cli(&[
        "report",
        "--quick",
        "--out",
        out.to_str().expect("utf-8"),
        "--weights-dir",
        missing.to_str().expect("utf-8"),
    ]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("lstm-h64.safetensors"), "{err}");
    assert!(
        !out.join("report.md").exists(),
        "a failed report left report.md"
    );
}
