//! End-to-end test of `bn-cli report --quick`: every output file exists and
//! is what it claims to be, the numbers are `eval`'s for the same seed,
//! `--reuse` reruns nothing, and bad input leaves no report behind.
//!
//! Publishing: `--reuse` trusts only files that match `manifest.json` (a
//! stale or tampered file is recomputed), a run cleans up after a run killed
//! while it swapped directories, and a directory that is not a report is
//! never replaced.

extern crate alloc;

use alloc::collections::BTreeMap;
use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;
use tempfile::TempDir;

#[path = "../../bn-sim/tests/support/mcap_check.rs"]
mod mcap_check;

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

const FIGURES: [&str; 13] = [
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
    "standoff-trajectory",
    "targets-gospa",
    "teams",
];

const EXPERIMENTS: [&str; 35] = [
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
    "standoff",
    "targets-2",
    "targets-3-team",
    "targets-3-team-clutter0",
    "targets-3-team-clutter5",
    "targets-3-team-pd07",
    "teams-exact",
    "teams-agents-00",
    "teams-agents-01",
    "teams-agents-02",
    "teams-agents-03",
    "teams-agents-04",
    "teams-loss-00",
    "teams-loss-01",
    "teams-loss-02",
    "teams-loss-latency2-00",
    "teams-loss-latency2-01",
    "teams-loss-latency2-02",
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
    // The teams section: Table I's trial count, the sweeps' last points,
    // and a team's metrics where there is a team (N = 1 has none).
    let n6 = read_json(&out.join("data/teams-agents-04.json"));
    assert_eq!(n6["scenario"]["trials"], 50, "quick teams have 50 trials");
    assert_eq!(n6["scenario"]["team"]["agents"], 6);
    assert!(n6["summary"][3]["team"]["spacing_last_deg"]["mean"].is_number());
    let n1 = read_json(&out.join("data/teams-agents-00.json"));
    assert!(n1["summary"][0].get("team").is_none(), "one agent, no team");
    let lossy = read_json(&out.join("data/teams-loss-latency2-02.json"));
    assert_eq!(lossy["scenario"]["network"]["loss"], 0.3);
    assert_eq!(lossy["scenario"]["network"]["latency_steps"], 2);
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
        // Every message valid against the schema embedded in the file (the
        // scene: the Foxglove SDK's protobuf), in order of simulated time
        // from the recordings' epoch.
        let mut last = 0u64;
        let mut scene = 0usize;
        let checked = mcap_check::check(&bytes, |topic, log_time, _| {
            if topic == "/scene" {
                assert!(log_time >= last, "{stem}: time goes back");
                assert!(
                    log_time >= bn_sim::mcap_log::EPOCH_NS,
                    "{stem}: before the epoch"
                );
                last = log_time;
                scene += 1;
            }
        })
        .unwrap_or_else(|e| panic!("{stem}: {e}"));
        assert_eq!(checked.channels["/scene"].message_encoding, "protobuf");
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
        "## Teams",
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
    assert_eq!(
        cells.len(),
        bn_sim::method::DEFAULT_METHODS.split(',').count(),
        "eval prints every default method"
    );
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

fn report(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "report",
        "--quick",
        "--out",
        out.to_str().expect("utf-8 path"),
    ];
    args.extend_from_slice(extra);
    bn_cli(&args)
}

/// Every file under `dir`, by path relative to it (`/`-separated).
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, rel: &str, out: &mut BTreeMap<String, Vec<u8>>) {
        let here = if rel.is_empty() {
            root.to_path_buf()
        } else {
            root.join(rel)
        };
        for entry in fs::read_dir(&here).unwrap_or_else(|e| panic!("{}: {e}", here.display())) {
            let entry = entry.expect("a directory entry");
            let name = entry.file_name().into_string().expect("utf-8 name");
            let rel = if rel.is_empty() {
                name
            } else {
                format!("{rel}/{name}")
            };
            if entry.file_type().expect("file type").is_dir() {
                walk(root, &rel, out);
            } else {
                out.insert(rel, fs::read(entry.path()).expect("read"));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, "", &mut out);
    out
}

fn copy_dir(from: &Path, to: &Path) {
    for (rel, bytes) in tree(from) {
        let path = to.join(&rel);
        fs::create_dir_all(path.parent().expect("a parent")).expect("mkdir");
        fs::write(path, bytes).expect("write");
    }
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .expect("read_dir")
        .map(|e| e.expect("entry").file_name().into_string().expect("utf-8"))
        .collect();
    names.sort();
    names
}

/// report.md without the line that names the command that wrote it.
fn strip_command(md: &[u8]) -> String {
    String::from_utf8_lossy(md)
        .lines()
        .filter(|l| !l.starts_with("bn-cli report"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Two reports hold the same files with the same bytes, but for the
/// command line in report.md and the manifest (which hashes report.md).
fn assert_same_report(got: &Path, want: &Path, what: &str) {
    let got = tree(got);
    let want = tree(want);
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>(),
        "{what}: not the same files"
    );
    for (rel, bytes) in &want {
        match rel.as_str() {
            "manifest.json" => {}
            "report.md" => assert_eq!(
                strip_command(&got[rel]),
                strip_command(bytes),
                "{what}: report.md differs"
            ),
            _ => assert!(got[rel] == *bytes, "{what}: {rel} differs"),
        }
    }
}

fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// `dir/manifest.json` names every other file of `dir`, each with its
/// hash, and the seed; returns the manifest.
fn assert_manifest_verifies(dir: &Path, seed: u64) -> Value {
    let manifest = read_json(&dir.join("manifest.json"));
    assert_eq!(manifest["seed"], seed, "manifest seed");
    assert_eq!(manifest["hash"], "fnv1a-64");
    let listed = manifest["files"].as_object().expect("manifest files");
    let mut files = tree(dir);
    files.remove("manifest.json");
    assert_eq!(
        listed.keys().collect::<Vec<_>>(),
        files.keys().collect::<Vec<_>>(),
        "the manifest lists exactly the report's files"
    );
    for (rel, bytes) in &files {
        assert_eq!(listed[rel], fnv1a64(bytes), "{rel}: hash");
    }
    for id in EXPERIMENTS {
        assert!(
            manifest["experiments"][id]["key"].is_object(),
            "the manifest has no key for {id}"
        );
    }
    manifest
}

#[test]
fn reuse_with_another_seed_takes_every_number_from_the_new_seed() {
    let tmp = TempDir::new().expect("temp dir");
    let seed0 = tmp.path().join("seed0");
    let fresh = tmp.path().join("seed1");
    check(&report(&seed0, &[]), "report --seed 0");
    check(&report(&fresh, &["--seed", "1"]), "report --seed 1");
    // What a run with --seed 1 killed while it published left before: the
    // new report.md and index beside the old data.
    let stale = tmp.path().join("stale");
    copy_dir(&seed0, &stale);
    for rel in ["report.md", "manifest.json", "data/index.json"] {
        if fresh.join(rel).exists() {
            fs::copy(fresh.join(rel), stale.join(rel)).expect("copy");
        }
    }
    for (dir, what) in [
        (&stale, "over a half-published one"),
        (&seed0, "over a seed-0 report"),
    ] {
        let run = report(dir, &["--reuse", "--seed", "1"]);
        check(&run, &format!("report --reuse --seed 1 {what}"));
        assert_same_report(dir, &fresh, what);
        assert_manifest_verifies(dir, 1);
        let md = fs::read_to_string(dir.join("report.md")).expect("report.md");
        assert!(md.contains("Every experiment uses seed 1."), "{what}");
    }
}

#[test]
fn reuse_recomputes_a_tampered_experiment() {
    let tmp = TempDir::new().expect("temp dir");
    let out = tmp.path().join("report");
    check(&report(&out, &[]), "report");
    let original = tmp.path().join("original");
    copy_dir(&out, &original);

    // One number of Table I changed, one byte of a recording flipped.
    let table1 = out.join("data/table1-nonholonomic.json");
    let mut v = read_json(&table1);
    v["summary"][0]["control"]["mean"] = serde_json::json!(0.125);
    fs::write(&table1, serde_json::to_string_pretty(&v).expect("json")).expect("write");
    let mcap = out.join("mcap/fig3-constant-velocity-trajectory.mcap");
    let mut bytes = fs::read(&mcap).expect("mcap");
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x55;
    fs::write(&mcap, bytes).expect("write");

    let run = report(&out, &["--reuse"]);
    check(&run, "report --reuse after tampering");
    let stderr = String::from_utf8_lossy(&run.stderr);
    for id in EXPERIMENTS {
        let reused = stderr.contains(&format!("{id}: reused"));
        assert_eq!(
            reused,
            id != "table1-nonholonomic",
            "{id}: reused = {reused}\n{stderr}"
        );
    }
    assert!(
        !stderr.contains("fig3-constant-velocity-trajectory: reused"),
        "the tampered recording was reused: {stderr}"
    );
    assert!(
        stderr.contains("fig5-circle-trajectory: reused"),
        "an intact trajectory was rerun: {stderr}"
    );
    assert_same_report(&out, &original, "after --reuse");
    assert_manifest_verifies(&out, 0);
}

#[test]
fn next_run_cleans_up_after_a_killed_swap() {
    let tmp = TempDir::new().expect("temp dir");
    let out = tmp.path().join("report");
    check(&report(&out, &[]), "report");
    let original = tmp.path().join("original");
    copy_dir(&out, &original);
    let only_the_report = |when: &str| {
        assert_eq!(
            names(tmp.path()),
            ["original", "report"],
            "{when}: leftovers beside the report"
        );
    };

    // Killed between "DIR → old" and "staging → DIR": no DIR, the complete
    // old report, and a staging directory (here half written).
    fs::rename(&out, tmp.path().join(".report.bn-report-old-4000000")).expect("rename");
    let stage = tmp.path().join(".report.bn-report-stage-4000000");
    fs::create_dir_all(stage.join("data")).expect("mkdir");
    fs::write(stage.join("data/table1-nonholonomic.json"), "{").expect("write");
    fs::write(stage.join("report.md"), "half a report").expect("write");
    let run = report(&out, &["--reuse"]);
    check(&run, "report --reuse after a kill mid-swap");
    // The old report came back and was trusted: nothing reran.
    let stderr = String::from_utf8_lossy(&run.stderr);
    for id in EXPERIMENTS {
        assert!(stderr.contains(&format!("{id}: reused")), "{id}: {stderr}");
    }
    only_the_report("after a kill mid-swap");
    assert_same_report(&out, &original, "after a kill mid-swap");
    assert_manifest_verifies(&out, 0);

    // Killed after the swap, while removing the old report.
    copy_dir(&out, &tmp.path().join(".report.bn-report-old-4000001"));
    let trash = tmp.path().join(".report.bn-report-trash-4000002/data");
    fs::create_dir_all(&trash).expect("mkdir");
    fs::write(trash.join("fig6-circle.json"), "[").expect("write");
    check(
        &report(&out, &["--reuse"]),
        "report --reuse after a kill while removing the old report",
    );
    only_the_report("after a kill while removing the old report");
    assert_same_report(&out, &original, "after a kill while removing");
    assert_manifest_verifies(&out, 0);

    // A run that fails half way leaves the report as it was and no staging
    // directory (weights that do not load: the first experiment fails).
    let weights = tmp.path().join("bad-weights");
    fs::create_dir(&weights).expect("mkdir");
    for w in [
        "lstm-h64.safetensors",
        "lstm-h64-fast.safetensors",
        "lstm-h64-noise01.safetensors",
        "lstm-h64-noise02.safetensors",
        "lstm-h64-noise03.safetensors",
        "lstm-h64-k0.safetensors",
        "lstm-h64-k0-noise02.safetensors",
        "lstm-h64-k0-noise03.safetensors",
    ] {
        fs::write(weights.join(w), "not safetensors").expect("write");
    }
    let run = report(&out, &["--weights-dir", weights.to_str().expect("utf-8")]);
    assert!(
        !run.status.success(),
        "a report with broken weights succeeded"
    );
    fs::remove_dir_all(&weights).expect("rm");
    only_the_report("after a failed run");
    assert_same_report(&out, &original, "after a failed run");
    assert_manifest_verifies(&out, 0);
}

#[test]
fn report_refuses_a_directory_that_is_not_a_report() {
    let tmp = TempDir::new().expect("temp dir");
    let mine = tmp.path().join("mine");
    fs::create_dir_all(mine.join("sub")).expect("mkdir");
    fs::write(mine.join("notes.txt"), "my notes").expect("write");
    fs::write(mine.join("sub/data.csv"), "1,2,3\n").expect("write");
    let before = tree(&mine);
    for extra in [&[][..], &["--reuse"][..]] {
        let run = report(&mine, extra);
        assert!(!run.status.success(), "report {extra:?} wrote into `mine`");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains("not a bn-cli report"), "{err}");
        assert!(err.contains("notes.txt"), "{err}");
        assert_eq!(tree(&mine), before, "`mine` was changed");
        assert_eq!(names(tmp.path()), ["mine"], "leftovers beside `mine`");
    }
}

#[test]
fn a_failed_report_leaves_no_directory_behind() {
    let tmp = TempDir::new().expect("temp dir");
    let weights = tmp.path().join("weights");
    fs::create_dir(&weights).expect("mkdir");
    for w in [
        "lstm-h64.safetensors",
        "lstm-h64-fast.safetensors",
        "lstm-h64-noise01.safetensors",
        "lstm-h64-noise02.safetensors",
        "lstm-h64-noise03.safetensors",
        "lstm-h64-k0.safetensors",
        "lstm-h64-k0-noise02.safetensors",
        "lstm-h64-k0-noise03.safetensors",
    ] {
        fs::write(weights.join(w), "not safetensors").expect("write");
    }
    let out = tmp.path().join("report");
    let run = report(&out, &["--weights-dir", weights.to_str().expect("utf-8")]);
    assert!(
        !run.status.success(),
        "a report with broken weights succeeded"
    );
    assert_eq!(names(tmp.path()), ["weights"], "a failed run left files");
}
