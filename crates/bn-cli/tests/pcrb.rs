//! End-to-end test of `bn-cli eval --pcrb`: the block after the table and
//! the report's `"pcrb"` field.

use std::process::{Command, Output};

use serde_json::Value;
use tempfile::TempDir;

fn bn_cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bn-cli"))
        .args(args)
        .output()
        .expect("cannot run the bn-cli binary")
}

fn stdout_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn assert_success(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: expected success, got {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        stdout_of(out),
        String::from_utf8_lossy(&out.stderr)
    );
}

const RUN: [&str; 8] = [
    "eval",
    "nonholonomic",
    "--trials",
    "4",
    "--steps",
    "200",
    "--methods",
    "bearing-nav,imm",
];

/// The numbers of a block row `  NAME | a | b | c`.
fn row_numbers(line: &str) -> Vec<f64> {
    line.split('|')
        .skip(1)
        .map(|cell| {
            cell.trim()
                .parse()
                .unwrap_or_else(|_| panic!("not a number in `{line}`"))
        })
        .collect()
}

#[test]
fn pcrb_prints_its_block_and_adds_its_json_field() {
    let dir = TempDir::new().unwrap();
    let json = dir.path().join("report.json");
    let json_arg = json.to_str().unwrap();
    let mut args = RUN.to_vec();
    args.extend(["--pcrb", "--json", json_arg]);
    let out = bn_cli(&args);
    assert_success(&out, "eval --pcrb");
    let stdout = stdout_of(&out);

    // The table comes first, unchanged: the same run without --pcrb prints
    // exactly the text before the block.
    let plain = bn_cli(&RUN);
    assert_success(&plain, "eval");
    let plain = stdout_of(&plain);
    let start = stdout
        .find("\nPCRB of position (σ = 0.01 rad: the filters' assumed noise")
        .unwrap_or_else(|| panic!("no PCRB block:\n{stdout}"));
    assert_eq!(&stdout[..start], plain.as_str());

    let block: Vec<&str> = stdout[start..].lines().skip(2).collect();
    assert!(
        block[0].starts_with("  whole-trial mean ") && block[0].contains("| per-trial bound |"),
        "{block:?}"
    );
    for (line, label) in block[1..3].iter().zip(["bearing-nav", "IMM (CV+CT)"]) {
        assert!(line.trim_start().starts_with(label), "{line}");
        // Per-trial bound, pooled PCRB, RMS error and the two ratios; the
        // pooled PCRB is the lower bound.
        let values = row_numbers(line);
        assert_eq!(values.len(), 5, "{line}");
        assert!(values.iter().all(|v| v.is_finite() && *v > 0.0), "{line}");
        assert!(values[1] <= values[0], "{line}");
    }
    assert!(block[3].contains("not an RMS"), "{block:?}");

    let report: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let pcrb = &report["pcrb"];
    assert_eq!(pcrb["bearing_std"], 0.01);
    assert_eq!(pcrb["bearing_std_source"], "filters");
    assert_eq!(pcrb["model"], "nh-ekf");
    let methods = pcrb["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 2);
    assert_eq!(methods[0]["method"], "bearing-nav");
    for m in methods {
        for field in ["bound", "pooled_bound", "rms_error"] {
            for average in ["whole", "last"] {
                let v = m[field][average].as_f64().unwrap();
                assert!(v.is_finite() && v > 0.0, "{m}");
            }
        }
    }
    // Without --pcrb the report has no such field.
    let plain_json = dir.path().join("plain.json");
    let mut args = RUN.to_vec();
    args.extend(["--json", plain_json.to_str().unwrap()]);
    assert_success(&bn_cli(&args), "eval --json");
    let plain: Value =
        serde_json::from_str(&std::fs::read_to_string(&plain_json).unwrap()).unwrap();
    assert!(plain.get("pcrb").is_none());
    assert_eq!(plain["summary"], report["summary"]);
}

#[test]
fn pcrb_takes_the_sensors_noise_and_shows_the_window() {
    let dir = TempDir::new().unwrap();
    let scenario = dir.path().join("noisy.toml");
    std::fs::write(
        &scenario,
        "base = \"circle\"\ntrials = 3\nsteps = 300\n[sensor]\nbearing_std = 0.02\n",
    )
    .unwrap();
    let out = bn_cli(&[
        "eval",
        scenario.to_str().unwrap(),
        "--methods",
        "bearing-nav",
        "--pcrb",
    ]);
    assert_success(&out, "eval noisy.toml --pcrb");
    let stdout = stdout_of(&out);
    let start = stdout
        .find("\nPCRB of position (σ = 0.02 rad: the scenario's [sensor] bearing_std;")
        .unwrap_or_else(|| panic!("no PCRB block:\n{stdout}"));
    let block: Vec<&str> = stdout[start..].lines().skip(2).collect();
    // The circle preset averages over its last 250 steps: both windows.
    assert!(block[0].starts_with("  whole-trial mean "), "{block:?}");
    assert!(block[2].starts_with("  last 250 steps "), "{block:?}");
    for line in [block[1], block[3]] {
        assert!(line.trim_start().starts_with("bearing-nav"), "{line}");
        let values = row_numbers(line);
        assert_eq!(values.len(), 5, "{line}");
        assert!(values.iter().all(|v| v.is_finite() && *v > 0.0), "{line}");
    }
}

#[test]
fn pcrb_over_the_memory_limit_is_refused_before_it_starts() {
    let mut args = RUN.to_vec();
    args.extend(["--pcrb", "--max-bytes", "200000"]);
    let out = bn_cli(&args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("the PCRB's per-step terms of 4 trials × 2 methods × 200 steps")
            && stderr.contains("--max-bytes"),
        "{stderr}"
    );
    assert!(stdout_of(&out).is_empty());
    // Without --pcrb the same limit is enough.
    let mut args = RUN.to_vec();
    args.extend(["--max-bytes", "200000"]);
    assert_success(&bn_cli(&args), "eval --max-bytes 200000");
}
