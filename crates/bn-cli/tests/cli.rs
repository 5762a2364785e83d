//! End-to-end tests of the `bn-cli` binary: eval tables and files, sweeps, determinism, bad input.

use std::ffi::OsStr;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;
use tempfile::TempDir;

#[path = "../../bn-sim/tests/support/mcap_check.rs"]
mod mcap_check;

/// Runs `bn-cli` with `args` in the current directory.
fn bn_cli<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    Command::new(env!("CARGO_BIN_EXE_bn-cli"))
        .args(args)
        .output()
        .expect("cannot run the bn-cli binary")
}

/// Runs `bn-cli` with `args` in directory `dir`.
fn bn_cli_in<I, S>(dir: &Path, args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    Command::new(env!("CARGO_BIN_EXE_bn-cli"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("cannot run the bn-cli binary")
}

fn stdout_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Panics with both streams unless the command succeeded.
fn assert_success(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: expected success, got {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        stdout_of(out),
        stderr_of(out)
    );
}

/// Panics unless the command failed with a non-zero code and its stderr
/// contains every one of `needles`.
fn assert_failure(out: &Output, needles: &[&str], what: &str) {
    let stderr = stderr_of(out);
    assert!(
        !out.status.success() && out.status.code().is_some_and(|c| c != 0),
        "{what}: expected a non-zero exit code, got {:?}\n--- stdout\n{}\n--- stderr\n{stderr}",
        out.status,
        stdout_of(out)
    );
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{what}: stderr does not mention `{needle}`:\n{stderr}"
        );
    }
}

/// Names of the `.bn-cli-*.partial` temporaries left in `dir`.
fn partial_files(dir: &Path) -> Vec<String> {
    let Ok(entries) = fs::read_dir(dir) else {
        return Vec::new();
    };
    entries
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name.starts_with(".bn-cli-") && name.ends_with(".partial"))
        .collect()
}

/// Panics if any of `paths` exists or `dir` holds a partial temporary.
fn assert_no_outputs(dir: &Path, paths: &[&Path], what: &str) {
    for path in paths {
        assert!(
            !path.exists(),
            "{what}: `{}` was left behind",
            path.display()
        );
    }
    let partial = partial_files(dir);
    assert!(partial.is_empty(), "{what}: stray temporaries {partial:?}");
}

/// Writes `text` to `dir/name` and returns the path.
fn write_file(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    fs::write(&path, text).expect("cannot write a fixture file");
    path
}

fn read_json(path: &Path) -> Value {
    let text = fs::read_to_string(path).expect("cannot read the JSON report");
    serde_json::from_str(&text).expect("the JSON report does not parse")
}

/// Lines of a sweep table: those whose first cell is a number.
fn sweep_rows(stdout: &str) -> Vec<f64> {
    stdout
        .lines()
        .filter(|line| line.contains(" | "))
        .filter_map(|line| line.split('|').next()?.trim().parse::<f64>().ok())
        .collect()
}

#[test]
fn short_eval_prints_the_table_and_writes_json_and_csv() {
    let dir = TempDir::new().unwrap();
    let json = dir.path().join("out.json");
    let csv = dir.path().join("out.csv");
    let out = bn_cli([
        OsStr::new("eval"),
        OsStr::new("nonholonomic"),
        OsStr::new("--trials"),
        OsStr::new("8"),
        OsStr::new("--steps"),
        OsStr::new("400"),
        OsStr::new("--methods"),
        OsStr::new("deghat,sui,oracle"),
        OsStr::new("--json"),
        json.as_os_str(),
        OsStr::new("--csv"),
        csv.as_os_str(),
    ]);
    assert_success(&out, "short eval");

    // The table.
    let stdout = stdout_of(&out);
    for header in ["Method", "Control error", "Estimation error", "Lost"] {
        assert!(stdout.contains(header), "no `{header}` in:\n{stdout}");
    }
    assert!(stdout.contains("8 trials"), "{stdout}");
    assert!(stdout.contains("400 steps"), "{stdout}");
    for label in ["Deghat 2014", "Sui 2024 (T-PI)", "Oracle + LSTM ctrl"] {
        let rows = stdout.lines().filter(|l| l.starts_with(label)).count();
        assert_eq!(rows, 1, "{label}: {rows} rows in:\n{stdout}");
    }
    assert!(
        !stdout.contains("Sui 2024 (plain P)"),
        "a method that was not asked for is in the table:\n{stdout}"
    );

    // The JSON report.
    let report = read_json(&json);
    assert_eq!(report["format_version"], 2);
    assert_eq!(report["scenario"]["trials"], 8);
    assert_eq!(report["scenario"]["steps"], 400);
    assert_eq!(
        report["methods"],
        serde_json::json!(["deghat", "sui", "oracle"])
    );
    assert_eq!(report["average"], "whole");
    assert!(report["sweep_label"].is_null());
    let trials = report["trials"].as_array().expect("trials is an array");
    assert_eq!(trials.len(), 8);
    for (i, trial) in trials.iter().enumerate() {
        assert_eq!(trial["index"], i);
        assert!(trial["sweep_value"].is_null());
        let results = trial["results"].as_array().expect("results is an array");
        assert_eq!(results.len(), 3, "trial {i}");
        for r in results {
            assert!(r["control"]["whole"].as_f64().is_some_and(f64::is_finite));
            assert!(
                r["estimation"]["whole"]
                    .as_f64()
                    .is_some_and(f64::is_finite)
            );
            assert!(r["lost"].is_boolean());
        }
    }
    let summary = report["summary"].as_array().expect("summary is an array");
    assert_eq!(summary.len(), 3);
    for (s, name) in summary.iter().zip(["deghat", "sui", "oracle"]) {
        assert_eq!(s["method"], name);
        for stat in ["control", "estimation"] {
            let mean = s[stat]["mean"].as_f64();
            assert!(
                mean.is_some_and(f64::is_finite),
                "{name} {stat} mean is {:?}",
                s[stat]["mean"]
            );
            assert_eq!(s[stat]["count"], 8, "{name} {stat}");
        }
    }
    assert!(report["common_trials"].as_u64().is_some_and(|c| c <= 8));

    // The CSV.
    let text = fs::read_to_string(&csv).expect("cannot read the CSV");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 8 * 3, "{text}");
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(header[0], "trial");
    assert_eq!(header[2], "method");
    for (k, line) in lines[1..].iter().enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), header.len(), "row {k}: {line}");
        assert_eq!(fields[0], (k / 3).to_string(), "row {k}: {line}");
        assert_eq!(
            fields[2],
            ["deghat", "sui", "oracle"][k % 3],
            "row {k}: {line}"
        );
        assert!(
            fields[3].parse::<f64>().is_ok_and(f64::is_finite),
            "row {k}: {line}"
        );
    }

    assert!(partial_files(dir.path()).is_empty());
}

#[test]
fn sweep_prints_one_row_per_swept_value() {
    let dir = TempDir::new().unwrap();
    let json = dir.path().join("cv.json");
    let out = bn_cli([
        OsStr::new("eval"),
        OsStr::new("constant-velocity"),
        OsStr::new("--steps"),
        OsStr::new("300"),
        OsStr::new("--json"),
        json.as_os_str(),
    ]);
    assert_success(&out, "sweep");
    let stdout = stdout_of(&out);
    let rows = sweep_rows(&stdout);
    let expected: Vec<f64> = (1..=15).map(f64::from).collect();
    assert_eq!(rows, expected, "sweep rows of:\n{stdout}");
    // A column per (default) method in the sweep table, and the summary.
    assert!(stdout.contains("deghat ctrl / est"), "{stdout}");
    assert!(stdout.contains("sui ctrl / est"), "{stdout}");
    assert!(stdout.contains("Control error"), "{stdout}");

    let report = read_json(&json);
    assert!(report["sweep_label"].is_string());
    assert_eq!(report["average"], "last");
    let values: Vec<f64> = report["trials"]
        .as_array()
        .expect("trials is an array")
        .iter()
        .map(|t| t["sweep_value"].as_f64().expect("a sweep value"))
        .collect();
    assert_eq!(values.len(), 15);
    for (v, e) in values.iter().zip(&expected) {
        assert!((v - e).abs() < 1e-9, "sweep values {values:?}");
    }
}

/// Runs the determinism scenario with `extra` arguments, writing `path`.
fn determinism_run(path: &Path, extra: &[&str]) -> Vec<u8> {
    let mut args: Vec<&OsStr> = [
        "eval",
        "nonholonomic",
        "--trials",
        "20",
        "--steps",
        "300",
        "--methods",
        "deghat,sui,sui-plain,oracle",
    ]
    .iter()
    .map(OsStr::new)
    .collect();
    args.extend(extra.iter().map(OsStr::new));
    args.push(OsStr::new("--json"));
    args.push(path.as_os_str());
    let out = bn_cli(&args);
    assert_success(&out, &format!("determinism run {extra:?}"));
    fs::read(path).expect("cannot read the JSON report")
}

#[test]
fn report_does_not_depend_on_threads_but_on_seed() {
    let dir = TempDir::new().unwrap();
    let one = determinism_run(&dir.path().join("t1.json"), &["--threads", "1"]);
    let two = determinism_run(&dir.path().join("t2.json"), &["--threads", "2"]);
    assert!(!one.is_empty());
    assert!(
        one == two,
        "--threads 1 and --threads 2 gave different JSON"
    );

    let seeded = determinism_run(
        &dir.path().join("s7.json"),
        &["--threads", "2", "--seed", "7"],
    );
    assert!(one != seeded, "--seed 7 gave the same JSON as seed 0");
    let report: Value = serde_json::from_slice(&seeded).expect("the JSON report does not parse");
    assert_eq!(report["scenario"]["seed"], 7);
    let report: Value = serde_json::from_slice(&one).expect("the JSON report does not parse");
    assert_eq!(report["scenario"]["seed"], 0);
}

/// Runs `eval` with `args` plus `--json`/`--csv` in a fresh temporary
/// directory and checks it fails naming every one of `needles`, leaving
/// no output behind.
fn assert_rejected(args: &[&str], needles: &[&str]) {
    let dir = TempDir::new().expect("cannot create a temporary directory");
    let json = dir.path().join("out.json");
    let csv = dir.path().join("out.csv");
    let mut all: Vec<&OsStr> = args.iter().map(OsStr::new).collect();
    all.extend([
        OsStr::new("--json"),
        json.as_os_str(),
        OsStr::new("--csv"),
        csv.as_os_str(),
    ]);
    let out = bn_cli(&all);
    let what = format!("{args:?}");
    assert_failure(&out, needles, &what);
    assert_no_outputs(dir.path(), &[&json, &csv], &what);
}

/// Writes `text` as `name` in a fresh temporary directory, runs
/// `eval <file> --steps 300 --json <dir>/out.json --csv <dir>/out.csv`, and
/// checks that it fails naming every one of `needles` (`{path}` stands for
/// the file's path) and leaves no output behind.
fn assert_file_rejected(name: &str, text: &str, needles: &[&str]) {
    let dir = TempDir::new().expect("cannot create a temporary directory");
    let file = write_file(dir.path(), name, text);
    let json = dir.path().join("out.json");
    let csv = dir.path().join("out.csv");
    let out = bn_cli([
        OsStr::new("eval"),
        file.as_os_str(),
        OsStr::new("--steps"),
        OsStr::new("300"),
        OsStr::new("--json"),
        json.as_os_str(),
        OsStr::new("--csv"),
        csv.as_os_str(),
    ]);
    let shown = file.display().to_string();
    let needles: Vec<String> = needles
        .iter()
        .map(|n| n.replace("{path}", &shown))
        .collect();
    let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
    let what = format!("{name}: {text:?}");
    assert_failure(&out, &needles, &what);
    assert_no_outputs(dir.path(), &[&json, &csv], &what);
}

#[test]
fn unknown_scenario_is_rejected() {
    assert_rejected(&["eval", "spiral"], &["unknown scenario", "spiral"]);
}

#[test]
fn zero_trials_are_rejected() {
    assert_rejected(&["eval", "nonholonomic", "--trials", "0"], &["trials"]);
    assert_rejected(&["eval", "circle", "--steps", "0"], &["steps"]);
}

#[test]
fn unknown_method_is_rejected() {
    assert_rejected(
        &[
            "eval",
            "nonholonomic",
            "--trials",
            "2",
            "--steps",
            "50",
            "--methods",
            "deghat,kalman",
        ],
        &["unknown method", "kalman"],
    );
    assert_rejected(
        &[
            "eval",
            "nonholonomic",
            "--trials",
            "2",
            "--steps",
            "50",
            "--methods",
            ",",
        ],
        &["no methods"],
    );
}

#[test]
fn malformed_toml_is_rejected_naming_the_file() {
    assert_file_rejected(
        "broken-syntax.toml",
        "trials = = 3\n[target\n",
        &["broken-syntax.toml", "{path}"],
    );
}

#[test]
fn malformed_json_is_rejected_naming_the_file() {
    assert_file_rejected(
        "broken-syntax.json",
        "{ \"trials\": 3, ",
        &["broken-syntax.json", "{path}"],
    );
}

#[test]
fn unknown_field_is_rejected() {
    assert_file_rejected(
        "typo.toml",
        "base = \"nonholonomic\"\ntrialz = 3\n",
        &["trialz"],
    );
    assert_file_rejected(
        "nested-typo.toml",
        "base = \"nonholonomic\"\n[control]\nk_tt = 3.0\n",
        &["k_tt"],
    );
}

#[test]
fn out_of_range_fields_are_rejected() {
    assert_file_rejected(
        "limits.toml",
        "base = \"nonholonomic\"\n[target]\nspeed_limits = [5.0, 1.0]\n",
        &["speed_limits"],
    );
    assert_file_rejected("dt.toml", "base = \"nonholonomic\"\ndt = -1.0\n", &["`dt`"]);
    assert_file_rejected(
        "gain.toml",
        "base = \"circle\"\n[control]\nk_r = 0.0\n",
        &["control.k_r"],
    );
}

#[test]
fn a_file_without_base_is_rejected_naming_base_and_the_presets() {
    let presets = [
        "constant-velocity",
        "circle",
        "nonholonomic",
        "fast-constant-velocity",
        "fast-circle",
        "fast-nonholonomic",
    ];
    let mut needles = vec!["{path}", "missing field `base`"];
    needles.extend(presets);
    // An empty file used to run the whole 1000-trial nonholonomic preset.
    assert_file_rejected("empty.toml", "", &needles);
    assert_file_rejected("empty.json", "{}", &needles);
    assert_file_rejected("no-base.toml", "trials = 3\n", &needles);
}

#[test]
fn non_finite_numbers_are_rejected_naming_the_field() {
    let circle = "base = \"circle\"\n[target]\n";
    for (text, field, found) in [
        ("radius = nan", "`target.radius`", "found nan"),
        ("radius = -inf", "`target.radius`", "found -inf"),
        (
            "radius = { uniform = [0, nan] }",
            "`target.radius.uniform[1]`",
            "found nan",
        ),
        (
            "omega = { linspace = [0.1, inf] }",
            "`target.omega.linspace[1]`",
            "found inf",
        ),
    ] {
        assert_file_rejected(
            "nan.toml",
            &format!("{circle}{text}\n"),
            &["{path}", field, "must be a finite number", found],
        );
    }
    // JSON has no NaN; a null (or any other wrong form) names the field and
    // the forms a parameter takes instead of "did not match any variant".
    assert_file_rejected(
        "null.json",
        "{ \"base\": \"circle\", \"target\": { \"radius\": null } }",
        &[
            "{path}",
            "`target.radius`",
            "invalid type: null",
            "{ uniform = [low, high] }",
        ],
    );
}

#[test]
fn errors_in_the_file_name_the_file_not_the_command_line() {
    let dir = TempDir::new().unwrap();
    let file = write_file(
        dir.path(),
        "bad-dt.toml",
        "base = \"nonholonomic\"\ndt = -1.0\n",
    );
    let shown = file.display().to_string();
    let file_context = format!("scenario file `{shown}`");
    // No override, and an override of another field: the file is named,
    // the command line is not blamed.
    for extra in [&[][..], &["--steps", "300"][..]] {
        let mut args = vec![OsStr::new("eval"), file.as_os_str()];
        args.extend(extra.iter().map(OsStr::new));
        let out = bn_cli(&args);
        assert_failure(
            &out,
            &[&file_context, "`dt`", "must be finite and > 0"],
            &format!("bad dt with {extra:?}"),
        );
        let stderr = stderr_of(&out);
        assert!(!stderr.contains("command-line"), "{stderr}");
    }
    // An override that is itself out of range is named as such.
    let out = bn_cli(["eval", "nonholonomic", "--trials", "0"]);
    assert_failure(
        &out,
        &[
            "preset `nonholonomic`, after applying the command-line override --trials 0",
            "`trials`",
        ],
        "--trials 0",
    );
    let good = write_file(dir.path(), "circle.toml", "base = \"circle\"\n");
    let out = bn_cli([
        OsStr::new("eval"),
        good.as_os_str(),
        OsStr::new("--steps"),
        OsStr::new("0"),
    ]);
    assert_failure(
        &out,
        &[
            "after applying the command-line override --steps 0",
            "`steps`",
        ],
        "--steps 0 on a file",
    );
    // An override can also repair the file: trials = 0 with --trials 2 runs.
    let zero = write_file(
        dir.path(),
        "zero-trials.toml",
        "base = \"circle\"\ntrials = 0\n",
    );
    let out = bn_cli([
        OsStr::new("eval"),
        zero.as_os_str(),
        OsStr::new("--trials"),
        OsStr::new("2"),
        OsStr::new("--steps"),
        OsStr::new("20"),
        OsStr::new("--methods"),
        OsStr::new("deghat"),
    ]);
    assert_success(&out, "trials = 0 overridden by --trials 2");
}

#[test]
fn missing_scenario_file_is_rejected_naming_the_path() {
    let dir = TempDir::new().unwrap();
    let json = dir.path().join("out.json");
    let out = bn_cli_in(
        dir.path(),
        [
            OsStr::new("eval"),
            OsStr::new("does/not/exist.toml"),
            OsStr::new("--steps"),
            OsStr::new("300"),
            OsStr::new("--json"),
            OsStr::new("out.json"),
        ],
    );
    assert_failure(&out, &["does/not/exist.toml"], "missing scenario file");
    assert_no_outputs(dir.path(), &[&json], "missing scenario file");
}

#[test]
fn unwritable_output_paths_are_rejected() {
    let dir = TempDir::new().unwrap();
    let csv = dir.path().join("out.csv");
    let common = [
        "eval",
        "nonholonomic",
        "--trials",
        "2",
        "--steps",
        "50",
        "--methods",
        "deghat",
    ];

    // A directory that does not exist.
    let mut args: Vec<&OsStr> = common.iter().map(OsStr::new).collect();
    args.extend([
        OsStr::new("--json"),
        OsStr::new("/nonexistent-dir/x.json"),
        OsStr::new("--csv"),
        csv.as_os_str(),
    ]);
    let out = bn_cli(&args);
    assert_failure(
        &out,
        &["/nonexistent-dir/x.json"],
        "--json in a missing directory",
    );
    assert!(!Path::new("/nonexistent-dir/x.json").exists());
    assert_no_outputs(dir.path(), &[&csv], "--json in a missing directory");

    // A path that is a directory.
    let sub = dir.path().join("a-directory");
    fs::create_dir(&sub).unwrap();
    let mut args: Vec<&OsStr> = common.iter().map(OsStr::new).collect();
    args.extend([
        OsStr::new("--json"),
        sub.as_os_str(),
        OsStr::new("--csv"),
        csv.as_os_str(),
    ]);
    let out = bn_cli(&args);
    assert_failure(
        &out,
        &[&sub.display().to_string()],
        "--json naming a directory",
    );
    assert!(sub.is_dir());
    assert_no_outputs(dir.path(), &[&csv], "--json naming a directory");
    assert!(partial_files(&sub).is_empty());

    // A good --json with a bad --csv leaves no JSON either.
    let json = dir.path().join("out.json");
    let mut args: Vec<&OsStr> = common.iter().map(OsStr::new).collect();
    args.extend([
        OsStr::new("--json"),
        json.as_os_str(),
        OsStr::new("--csv"),
        OsStr::new("/nonexistent-dir/x.csv"),
    ]);
    let out = bn_cli(&args);
    assert_failure(
        &out,
        &["/nonexistent-dir/x.csv"],
        "--csv in a missing directory",
    );
    assert_no_outputs(dir.path(), &[&json, &csv], "--csv in a missing directory");
}

#[test]
fn printed_scenario_round_trips_through_eval() {
    let out = bn_cli(["scenario", "circle"]);
    assert_success(&out, "scenario circle");
    let text = stdout_of(&out);
    assert!(text.contains("base = \"circle\""), "{text}");

    let dir = TempDir::new().unwrap();
    let file = write_file(dir.path(), "circle.toml", &text);
    let from_file = dir.path().join("from-file.json");
    let out = bn_cli([
        OsStr::new("eval"),
        file.as_os_str(),
        OsStr::new("--steps"),
        OsStr::new("300"),
        OsStr::new("--trials"),
        OsStr::new("4"),
        OsStr::new("--json"),
        from_file.as_os_str(),
    ]);
    assert_success(&out, "eval of the printed circle scenario");
    assert_eq!(sweep_rows(&stdout_of(&out)).len(), 4);

    // The file is the preset: the reports are identical.
    let from_preset = dir.path().join("from-preset.json");
    let out = bn_cli([
        OsStr::new("eval"),
        OsStr::new("circle"),
        OsStr::new("--steps"),
        OsStr::new("300"),
        OsStr::new("--trials"),
        OsStr::new("4"),
        OsStr::new("--json"),
        from_preset.as_os_str(),
    ]);
    assert_success(&out, "eval circle");
    assert_eq!(read_json(&from_file), read_json(&from_preset));
}

#[test]
fn unknown_preset_is_rejected_by_scenario() {
    let out = bn_cli(["scenario", "spiral"]);
    assert_failure(&out, &["unknown scenario", "spiral"], "scenario spiral");
    assert!(out.stdout.is_empty());
}

/// The random-weight H = 16 parity fixture (trained for the paper's gains).
fn fixture_weights() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../bn-estimators/tests/data/lstm_h16_l30.safetensors")
}

#[test]
fn lstm_method_runs_with_weights() {
    let dir = TempDir::new().unwrap();
    let json = dir.path().join("lstm.json");
    let weights = fixture_weights();
    let out = bn_cli([
        OsStr::new("eval"),
        OsStr::new("nonholonomic"),
        OsStr::new("--trials"),
        OsStr::new("3"),
        OsStr::new("--steps"),
        OsStr::new("120"),
        OsStr::new("--methods"),
        OsStr::new("lstm,oracle"),
        OsStr::new("--weights"),
        weights.as_os_str(),
        OsStr::new("--json"),
        json.as_os_str(),
    ]);
    assert_success(&out, "eval with lstm");
    assert!(stdout_of(&out).contains("LSTM (Torok et al.)"));
    let report: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["methods"][0], "lstm");
    assert_eq!(report["trials"].as_array().unwrap().len(), 3);
}

#[test]
fn lstm_without_or_with_bad_weights_is_rejected() {
    let dir = TempDir::new().unwrap();
    let json = dir.path().join("out.json");
    let bad = dir.path().join("bad.safetensors");
    fs::write(&bad, b"definitely not safetensors").unwrap();
    let fixture = fixture_weights();
    let missing = Path::new("no/such/file.safetensors");
    // (scenario, weights, what stderr must name); the fixture was trained
    // for k_t = 60 and the fast preset uses k_t = 25.
    let cases: [(&str, Option<&Path>, &str); 4] = [
        ("fast-circle", None, "k_t"),
        ("circle", Some(&bad), "not a safetensors file"),
        ("circle", Some(missing), "no/such/file.safetensors"),
        ("fast-circle", Some(&fixture), "k_t"),
    ];
    for (scenario, weights, needle) in cases {
        let mut args = vec![
            OsStr::new("eval"),
            OsStr::new(scenario),
            OsStr::new("--steps"),
            OsStr::new("100"),
            OsStr::new("--methods"),
            OsStr::new("lstm"),
            OsStr::new("--json"),
            json.as_os_str(),
        ];
        if let Some(w) = weights {
            args.extend([OsStr::new("--weights"), w.as_os_str()]);
        }
        let out = bn_cli(args);
        assert_failure(&out, &[needle], needle);
        assert!(!json.exists(), "{needle}: left an output file");
    }
}

#[test]
fn default_methods_are_the_baselines_the_shipped_lstm_and_the_oracle() {
    let out = bn_cli(["eval", "circle", "--trials", "2", "--steps", "100"]);
    assert_success(&out, "default methods");
    let stdout = stdout_of(&out);
    for label in [
        "deghat",
        "sui",
        "lstm",
        "oracle",
        "ekf",
        "mp-ekf",
        "ukf",
        "plkf",
        "bc-plkf",
        "imm",
        "nonholonomic",
        "Truth",
        "bearing-nav",
    ] {
        assert!(stdout.contains(label), "no `{label}` column:\n{stdout}");
    }
    assert!(
        !stdout.contains("pf ctrl"),
        "the particle filter is opt-in:\n{stdout}"
    );
    // The shipped model is trained for k_t = 60: on a fast preset the
    // defaults leave it out and say so.
    let out = bn_cli(["eval", "fast-circle", "--trials", "2", "--steps", "50"]);
    assert_success(&out, "fast preset defaults");
    assert!(
        stderr_of(&out).contains("leaving out `lstm`"),
        "{}",
        stderr_of(&out)
    );
    assert!(
        !stdout_of(&out).contains("lstm ctrl"),
        "{}",
        stdout_of(&out)
    );
}

fn tiny_config() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tiny.toml")
}

/// Without the `train` feature, `train` says how to get it and fails.
#[cfg(not(feature = "train"))]
#[test]
fn train_without_the_feature_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = bn_cli([
        OsStr::new("train"),
        OsStr::new("--config"),
        tiny_config().as_os_str(),
        OsStr::new("--out"),
        dir.path().join("m.safetensors").as_os_str(),
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--features train"), "{stderr}");
    assert!(!dir.path().join("m.safetensors").exists());
}

#[cfg(feature = "train")]
#[test]
fn train_writes_model_log_and_summary_and_eval_runs_the_model() {
    let dir = TempDir::new().unwrap();
    let model = dir.path().join("tiny.safetensors");
    let config = tiny_config();
    let out = bn_cli([
        OsStr::new("train"),
        OsStr::new("--config"),
        config.as_os_str(),
        OsStr::new("--out"),
        model.as_os_str(),
        OsStr::new("--stop-after"),
        OsStr::new("2"),
    ]);
    assert_success(&out, "train, first part");
    assert!(!model.exists(), "a stopped run must not write the model");
    assert!(stderr_of(&out).contains("--resume"), "{}", stderr_of(&out));
    // Without --resume an existing run is not overwritten.
    let again = bn_cli([
        OsStr::new("train"),
        OsStr::new("--config"),
        config.as_os_str(),
        OsStr::new("--out"),
        model.as_os_str(),
    ]);
    assert_failure(&again, &["--resume"], "existing checkpoints");
    let out = bn_cli([
        OsStr::new("train"),
        OsStr::new("--config"),
        config.as_os_str(),
        OsStr::new("--out"),
        model.as_os_str(),
        OsStr::new("--resume"),
    ]);
    assert_success(&out, "train, resumed");
    assert!(stderr_of(&out).contains("windows/s"), "{}", stderr_of(&out));
    let log = fs::read_to_string(dir.path().join("tiny.log.csv")).unwrap();
    assert!(log.starts_with("iteration,epoch,"), "{log}");
    assert_eq!(log.lines().count(), 1 + 3 * 2, "a row per epoch:\n{log}");
    let summary = read_json(&dir.path().join("tiny.train.json"));
    assert_eq!(
        summary["history"]["iterations"].as_array().unwrap().len(),
        3
    );
    assert!(summary["selected_iteration"].is_u64());
    assert!(
        dir.path()
            .join("tiny.checkpoints/iter-002.safetensors")
            .exists()
    );

    let json = dir.path().join("eval.json");
    let out = bn_cli([
        OsStr::new("eval"),
        OsStr::new("nonholonomic"),
        OsStr::new("--trials"),
        OsStr::new("2"),
        OsStr::new("--steps"),
        OsStr::new("80"),
        OsStr::new("--methods"),
        OsStr::new("lstm"),
        OsStr::new("--weights"),
        model.as_os_str(),
        OsStr::new("--json"),
        json.as_os_str(),
    ]);
    assert_success(&out, "eval of the trained model");
    assert_eq!(read_json(&json)["methods"][0], "lstm");
}

#[cfg(feature = "train")]
#[test]
fn train_rejects_bad_configs_and_paths_without_writing_anything() {
    let dir = TempDir::new().unwrap();
    let model = dir.path().join("m.safetensors");
    let tiny = fs::read_to_string(tiny_config()).unwrap();
    let cases: [(&str, String, &[&str]); 4] = [
        (
            "unknown.toml",
            tiny.replace("epochs = 2", "epochz = 2"),
            &["epochz"],
        ),
        ("syntax.toml", "seed = = 1".to_string(), &["syntax.toml"]),
        (
            "range.toml",
            tiny.replace("batch_size = 16", "batch_size = 0"),
            &["schedule.batch_size"],
        ),
        (
            "family.toml",
            tiny.replace("base = \"constant-velocity\"", "base = \"spiral\""),
            &["families[0]", "spiral"],
        ),
    ];
    for (name, text, needles) in cases {
        let config = write_file(dir.path(), name, &text);
        let out = bn_cli([
            OsStr::new("train"),
            OsStr::new("--config"),
            config.as_os_str(),
            OsStr::new("--out"),
            model.as_os_str(),
        ]);
        assert_failure(&out, needles, name);
        assert_no_outputs(dir.path(), &[&model], name);
    }
    let missing = dir.path().join("nope.toml");
    let out = bn_cli([
        OsStr::new("train"),
        OsStr::new("--config"),
        missing.as_os_str(),
        OsStr::new("--out"),
        model.as_os_str(),
    ]);
    assert_failure(&out, &["nope.toml"], "missing config");
    let out = bn_cli([
        OsStr::new("train"),
        OsStr::new("--config"),
        tiny_config().as_os_str(),
        OsStr::new("--out"),
        OsStr::new("/no/such/dir/m.safetensors"),
    ]);
    assert_failure(&out, &["/no/such/dir"], "unwritable --out");
}

#[test]
fn simulate_writes_an_mcap_that_the_mcap_crate_reads_back() {
    let dir = TempDir::new().unwrap();
    let path = dir.path().join("run.mcap");
    let out = bn_cli([
        OsStr::new("simulate"),
        OsStr::new("circle"),
        OsStr::new("--trial"),
        OsStr::new("14"),
        OsStr::new("--steps"),
        OsStr::new("90"),
        OsStr::new("--mcap"),
        path.as_os_str(),
    ]);
    assert_success(&out, "simulate");
    let bytes = fs::read(&path).unwrap();
    // Every message valid against the schema embedded in the file: the
    // scene as the Foxglove SDK's protobuf, the project's channels as JSON.
    let mut counts = std::collections::HashMap::<String, u64>::new();
    let mut last = std::collections::HashMap::<String, u64>::new();
    let checked = mcap_check::check(&bytes, |topic, log_time, body| {
        let previous = last.insert(topic.to_string(), log_time).unwrap_or(0);
        assert!(log_time >= previous, "{topic}: time goes back");
        *counts.entry(topic.to_string()).or_default() += 1;
        if let mcap_check::Body::Proto(scene) = body {
            assert_eq!(topic, "/scene");
            let entities = scene.get_field_by_name("entities").unwrap();
            assert!(entities.as_list().unwrap().len() >= 5);
        }
    })
    .unwrap();
    let topics: std::collections::HashMap<&str, &str> = checked
        .channels
        .iter()
        .map(|(t, c)| (t.as_str(), c.schema.as_str()))
        .collect();
    let scene = &checked.channels["/scene"];
    assert_eq!(
        (
            scene.schema_encoding.as_str(),
            scene.message_encoding.as_str()
        ),
        ("protobuf", "protobuf")
    );
    for (topic, c) in &checked.channels {
        if topic != "/scene" {
            assert_eq!(c.schema_encoding, "jsonschema", "{topic}");
            assert_eq!(c.message_encoding, "json", "{topic}");
        }
    }
    assert_eq!(topics["/scene"], "foxglove.SceneUpdate");
    assert_eq!(topics["/truth"], "bn.Truth");
    let defaults: Vec<&str> = bn_sim::method::DEFAULT_METHODS.split(',').collect();
    for m in &defaults {
        assert_eq!(topics[format!("/errors/{m}").as_str()], "bn.StepErrors");
        assert_eq!(
            topics[format!("/observations/{m}").as_str()],
            "bn.Observation"
        );
    }
    assert_eq!(counts.len(), 2 + 2 * defaults.len());
    assert!(counts.values().all(|&n| n == 90), "{counts:?}");
    // Simulated time after the recordings' epoch, 2000-01-01T00:00:00Z.
    assert_eq!(
        last["/truth"],
        bn_sim::mcap_log::EPOCH_NS + (89.0_f64 * 0.02 * 1e9).round() as u64
    );
    assert_eq!(bn_sim::mcap_log::EPOCH_NS, 946_684_800 * 1_000_000_000);

    let bad = dir.path().join("bad.mcap");
    let out = bn_cli([
        OsStr::new("simulate"),
        OsStr::new("circle"),
        OsStr::new("--trial"),
        OsStr::new("15"),
        OsStr::new("--mcap"),
        bad.as_os_str(),
    ]);
    assert_failure(&out, &["--trial 15"], "trial out of range");
    assert_no_outputs(dir.path(), &[&bad], "trial out of range");
}

/// `replay` on a `simulate` recording gives back, step by step, the
/// estimates the closed loop used (the MCAP observations round-trip f32
/// exactly), and on a CSV log the same numbers again.
#[test]
fn replay_reproduces_a_recorded_closed_loop() {
    let dir = TempDir::new().unwrap();
    let mcap = dir.path().join("run.mcap");
    let out = bn_cli([
        OsStr::new("simulate"),
        OsStr::new("nonholonomic"),
        OsStr::new("--trial"),
        OsStr::new("2"),
        OsStr::new("--steps"),
        OsStr::new("200"),
        OsStr::new("--methods"),
        OsStr::new("deghat,ekf"),
        OsStr::new("--mcap"),
        mcap.as_os_str(),
    ]);
    assert_success(&out, "simulate");
    let csv = dir.path().join("replayed.csv");
    let out = bn_cli([
        OsStr::new("replay"),
        mcap.as_os_str(),
        OsStr::new("--source"),
        OsStr::new("ekf"),
        OsStr::new("--estimators"),
        OsStr::new("ekf"),
        OsStr::new("--csv"),
        csv.as_os_str(),
    ]);
    assert_success(&out, "replay");
    // The closed loop's per-step estimation errors, from the recording.
    let bytes = fs::read(&mcap).unwrap();
    let mut closed = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/errors/ekf" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            closed.push(v["estimation"].as_f64().unwrap());
        }
    }
    let text = fs::read_to_string(&csv).unwrap();
    let replayed: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(12).unwrap().parse().unwrap())
        .collect();
    assert_eq!(closed.len(), 200);
    assert_eq!(replayed.len(), 200);
    for (k, (a, b)) in closed.iter().zip(&replayed).enumerate() {
        // The loop adds the f32 estimate to the f64 agent position, the
        // replay to the recorded f32 one.
        assert!(
            (a - b).abs() <= 1e-5 * (1.0 + a.abs()),
            "step {k}: {a} vs {b}"
        );
    }

    // The same trial as a CSV log, with the truth: the same errors.
    let mut log = String::from(
        "# exported\ntrial,step,bearing_x,bearing_y,agent_vx,agent_vy,agent_x,agent_y,target_x,target_y,target_vx,target_vy\n",
    );
    let mut obs = Vec::new();
    let mut truth = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        // `/scene` is protobuf; the observations and the truth are JSON.
        let json = || -> Value { serde_json::from_slice(&m.data).unwrap() };
        if m.channel.topic == "/observations/ekf" {
            obs.push(json());
        } else if m.channel.topic == "/truth" {
            truth.push(json());
        }
    }
    for (k, (o, t)) in obs.iter().zip(&truth).enumerate() {
        log += &format!(
            "0,{k},{},{},{},{},{},{},{},{},{},{}\n",
            o["bearing"]["x"],
            o["bearing"]["y"],
            o["agent_velocity"]["x"],
            o["agent_velocity"]["y"],
            o["agent_position"]["x"],
            o["agent_position"]["y"],
            t["target_position"]["x"],
            t["target_position"]["y"],
            t["target_velocity"]["x"],
            t["target_velocity"]["y"],
        );
    }
    let log_path = dir.path().join("log.csv");
    fs::write(&log_path, log).unwrap();
    let csv2 = dir.path().join("replayed2.csv");
    let out = bn_cli([
        OsStr::new("replay"),
        log_path.as_os_str(),
        OsStr::new("--estimators"),
        OsStr::new("ekf"),
        OsStr::new("--csv"),
        csv2.as_os_str(),
    ]);
    assert_success(&out, "replay of a CSV log");
    assert_eq!(fs::read_to_string(&csv2).unwrap(), text);
}

#[test]
fn replay_refuses_bad_logs_by_name() {
    let dir = TempDir::new().unwrap();
    let cases: [(&str, &str); 4] = [
        ("trial,step,bearing_x\n", "no `bearing_y` column"),
        (
            "trial,step,bearing_x,bearing_y,agent_vx,agent_vy,agent_x,agent_y\n0,1,1,0,0,0,0,0\n",
            "out of order",
        ),
        (
            "trial,step,bearing_x,bearing_y,agent_vx,agent_vy,agent_x,agent_y\n0,0,x,0,0,0,0,0\n",
            "`x` in column `bearing_x` is not a number",
        ),
        ("", "is empty"),
    ];
    for (i, (body, needle)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("bad{i}.csv"));
        fs::write(&path, body).unwrap();
        let out_csv = dir.path().join(format!("out{i}.csv"));
        let out = bn_cli([
            OsStr::new("replay"),
            path.as_os_str(),
            OsStr::new("--csv"),
            out_csv.as_os_str(),
        ]);
        assert_failure(&out, &[needle], "bad replay log");
        assert!(!out_csv.exists(), "{needle}: left an output file");
    }
    let out = bn_cli(["replay", "/no/such/file.csv"]);
    assert_failure(&out, &["/no/such/file.csv"], "missing log");
    let out = bn_cli(["replay", dir.path().to_str().unwrap()]);
    assert_failure(&out, &["not a regular file"], "a directory");
    let good = dir.path().join("good.csv");
    fs::write(
        &good,
        "trial,step,bearing_x,bearing_y,agent_vx,agent_vy,agent_x,agent_y\n0,0,-1,0,0,0,15,0\n",
    )
    .unwrap();
    let out = bn_cli(["replay", good.to_str().unwrap(), "--estimators", "oracle"]);
    assert_failure(&out, &["ground truth"], "oracle");
    let out = bn_cli(["replay", good.to_str().unwrap(), "--estimators", "kalman"]);
    assert_failure(&out, &["kalman"], "unknown estimator");
}

// ---------------------------------------------------------------------------
// Output paths, a closed stdout, signals and --threads (the output policy of
// `crates/bn-cli/src/output.rs`).

/// A short eval of one cheap method, with `extra` arguments.
fn short_eval_args<'a>(extra: &[&'a OsStr]) -> Vec<&'a OsStr> {
    let mut args: Vec<&OsStr> = [
        "eval",
        "nonholonomic",
        "--trials",
        "4",
        "--steps",
        "50",
        "--methods",
        "deghat,oracle",
    ]
    .iter()
    .map(OsStr::new)
    .collect();
    args.extend(extra);
    args
}

/// Panics unless `path` holds a complete `eval --json` report of 4 trials.
fn assert_complete_json(path: &Path, what: &str) {
    let text = fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{what}: cannot read `{}`: {e}", path.display()));
    let report: Value = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{what}: `{}` does not parse: {e}", path.display()));
    assert_eq!(report["trials"].as_array().map(Vec::len), Some(4), "{what}");
}

/// Panics if `out` shows a panic (status 101 or "panicked" on stderr).
fn assert_no_panic(out: &Output, what: &str) {
    let stderr = stderr_of(out);
    assert!(
        out.status.code() != Some(101) && !stderr.contains("panicked"),
        "{what}: the command panicked ({:?}):\n{stderr}",
        out.status
    );
}

#[cfg(unix)]
#[test]
fn device_outputs_are_written_in_place_not_replaced() {
    use std::os::unix::fs::FileTypeExt;

    // Both outputs to /dev/null: allowed (a stream is never overwritten),
    // and /dev/null stays the device.
    let out = bn_cli(short_eval_args(&[
        OsStr::new("--json"),
        OsStr::new("/dev/null"),
        OsStr::new("--csv"),
        OsStr::new("/dev/null"),
    ]));
    assert_success(&out, "--json /dev/null --csv /dev/null");
    let meta = fs::symlink_metadata("/dev/null").unwrap();
    assert!(
        meta.file_type().is_char_device(),
        "/dev/null is no longer a character device: {meta:?}"
    );
    assert!(
        fs::read_dir("/dev")
            .unwrap()
            .filter_map(Result::ok)
            .all(|e| !e.file_name().to_string_lossy().ends_with(".partial")),
        "a temporary was left in /dev"
    );

    // /dev/stdout: the JSON comes out on stdout, before the table.
    let out = bn_cli(short_eval_args(&[
        OsStr::new("--json"),
        OsStr::new("/dev/stdout"),
    ]));
    assert_success(&out, "--json /dev/stdout");
    let stdout = stdout_of(&out);
    let mut values = serde_json::Deserializer::from_str(&stdout).into_iter::<Value>();
    let report = values
        .next()
        .and_then(Result::ok)
        .unwrap_or_else(|| panic!("no JSON report on stdout:\n{stdout}"));
    assert_eq!(report["trials"].as_array().map(Vec::len), Some(4));
    assert!(
        stdout.contains("Control error"),
        "no table after it:\n{stdout}"
    );
    assert!(fs::symlink_metadata("/dev/stdout").is_ok());
}

#[cfg(unix)]
#[test]
fn symbolic_link_outputs_are_followed() {
    let dir = TempDir::new().unwrap();
    let real = dir.path().join("real");
    fs::create_dir(&real).unwrap();
    let target = write_file(&real, "target.json", "old");
    let link = dir.path().join("link.json");
    std::os::unix::fs::symlink("real/target.json", &link).unwrap();
    // A dangling link: its target is created.
    let dangling = dir.path().join("dangling.csv");
    std::os::unix::fs::symlink("real/new.csv", &dangling).unwrap();
    let out = bn_cli(short_eval_args(&[
        OsStr::new("--json"),
        link.as_os_str(),
        OsStr::new("--csv"),
        dangling.as_os_str(),
    ]));
    assert_success(&out, "outputs through links");
    for l in [&link, &dangling] {
        let meta = fs::symlink_metadata(l).unwrap();
        assert!(
            meta.file_type().is_symlink(),
            "`{}` was replaced",
            l.display()
        );
    }
    assert_complete_json(&target, "the link's target");
    let csv = fs::read_to_string(real.join("new.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4 * 2, "{csv}");
    assert!(partial_files(dir.path()).is_empty() && partial_files(&real).is_empty());
}

#[cfg(unix)]
#[test]
fn an_overwritten_output_keeps_its_mode() {
    use std::os::unix::fs::PermissionsExt;

    let dir = TempDir::new().unwrap();
    let json = write_file(dir.path(), "out.json", "old");
    fs::set_permissions(&json, fs::Permissions::from_mode(0o640)).unwrap();
    let out = bn_cli(short_eval_args(&[OsStr::new("--json"), json.as_os_str()]));
    assert_success(&out, "overwriting a 0640 file");
    assert_complete_json(&json, "overwritten");
    let mode = fs::metadata(&json).unwrap().permissions().mode() & 0o7777;
    assert_eq!(mode, 0o640, "mode {mode:o} after the overwrite");
}

#[test]
fn two_outputs_that_are_one_file_are_refused() {
    let dir = TempDir::new().unwrap();
    // A new file named two ways.
    let out = bn_cli_in(
        dir.path(),
        short_eval_args(&[
            OsStr::new("--json"),
            OsStr::new("x.json"),
            OsStr::new("--csv"),
            OsStr::new("./x.json"),
        ]),
    );
    assert_failure(
        &out,
        &["--json `x.json`", "--csv `./x.json`", "same file"],
        "x.json and ./x.json",
    );
    assert_no_outputs(dir.path(), &[&dir.path().join("x.json")], "x.json twice");

    #[cfg(unix)]
    {
        // An existing file and a link to it.
        let a = write_file(dir.path(), "a.json", "keep me");
        std::os::unix::fs::symlink("a.json", dir.path().join("b.csv")).unwrap();
        let out = bn_cli_in(
            dir.path(),
            short_eval_args(&[
                OsStr::new("--json"),
                OsStr::new("a.json"),
                OsStr::new("--csv"),
                OsStr::new("b.csv"),
            ]),
        );
        assert_failure(&out, &["--json", "--csv", "same file"], "a link alias");
        assert_eq!(fs::read_to_string(&a).unwrap(), "keep me");
        // A new file in a directory and in a link to that directory.
        fs::create_dir(dir.path().join("sub")).unwrap();
        std::os::unix::fs::symlink("sub", dir.path().join("alias")).unwrap();
        let out = bn_cli_in(
            dir.path(),
            short_eval_args(&[
                OsStr::new("--json"),
                OsStr::new("sub/n.json"),
                OsStr::new("--csv"),
                OsStr::new("alias/n.json"),
            ]),
        );
        assert_failure(
            &out,
            &["--json `sub/n.json`", "--csv `alias/n.json`"],
            "a directory alias",
        );
        assert_no_outputs(
            &dir.path().join("sub"),
            &[&dir.path().join("sub/n.json")],
            "a directory alias",
        );
    }
}

#[test]
fn a_closed_stdout_does_not_panic_and_the_files_are_written() {
    use std::process::Stdio;

    let dir = TempDir::new().unwrap();
    let json = dir.path().join("out.json");
    let csv = dir.path().join("out.csv");
    // `| head -0`: the reader is gone before the table is printed.
    let mut child = Command::new(env!("CARGO_BIN_EXE_bn-cli"))
        .args(short_eval_args(&[
            OsStr::new("--json"),
            json.as_os_str(),
            OsStr::new("--csv"),
            csv.as_os_str(),
        ]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_no_panic(&out, "closed stdout");
    assert_success(&out, "closed stdout (EPIPE is a quiet exit)");
    assert_complete_json(&json, "closed stdout");
    assert_eq!(fs::read_to_string(&csv).unwrap().lines().count(), 1 + 4 * 2);

    // A full stdout is an error, after the files are committed.
    #[cfg(target_os = "linux")]
    {
        fs::remove_file(&json).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_bn-cli"))
            .args(short_eval_args(&[OsStr::new("--json"), json.as_os_str()]))
            .stdout(fs::File::create("/dev/full").unwrap())
            .output()
            .unwrap();
        assert_no_panic(&out, "stdout at /dev/full");
        assert_failure(&out, &["standard output"], "stdout at /dev/full");
        assert_complete_json(&json, "stdout at /dev/full");
        // `scenario` prints through the same path.
        let out = Command::new(env!("CARGO_BIN_EXE_bn-cli"))
            .args(["scenario", "circle"])
            .stdout(fs::File::create("/dev/full").unwrap())
            .output()
            .unwrap();
        assert_no_panic(&out, "scenario to /dev/full");
        assert_failure(&out, &["standard output"], "scenario to /dev/full");
    }
}

/// A child process killed when dropped (so a failed test leaves no
/// long run behind).
#[cfg(unix)]
struct Running(std::process::Child);

#[cfg(unix)]
impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `args` in `dir`, waits until `ready` holds for `dir` (at most a
/// minute), sends `signal` with kill(1) and returns the exit status and
/// stderr.
#[cfg(unix)]
fn interrupt(
    dir: &Path,
    args: &[&OsStr],
    ready: &dyn Fn() -> bool,
    signal: &str,
) -> (std::process::ExitStatus, String) {
    use core::time::Duration;
    use std::io::Read;
    use std::process::Stdio;
    use std::time::Instant;

    let mut child = Running(
        Command::new(env!("CARGO_BIN_EXE_bn-cli"))
            .current_dir(dir)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("cannot run the bn-cli binary"),
    );
    let started = Instant::now();
    while !ready() {
        assert!(
            started.elapsed() < Duration::from_secs(60),
            "{signal}: the run never got ready"
        );
        assert!(
            child.0.try_wait().expect("cannot wait").is_none(),
            "{signal}: the run ended before the signal"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = child.0.id().to_string();
    let kill = Command::new("kill")
        .args([format!("-{signal}"), pid])
        .status()
        .expect("cannot run kill");
    assert!(kill.success());
    let status = loop {
        if let Some(status) = child.0.try_wait().expect("cannot wait") {
            break status;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "{signal}: the run did not stop"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    if let Some(mut e) = child.0.stderr.take() {
        e.read_to_string(&mut stderr).expect("cannot read stderr");
    }
    (status, stderr)
}

/// Whether this process (and so a child, which bn-cli then leaves alone)
/// ignores signal `number`, as a script's background job ignores SIGINT.
#[cfg(unix)]
fn ignored_here(number: u32) -> bool {
    fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("SigIgn:"))
                .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
        })
        .is_some_and(|mask| mask & (1 << (number - 1)) != 0)
}

#[cfg(unix)]
#[test]
fn sigint_and_sigterm_stop_eval_and_remove_its_temporaries() {
    for (signal, number, code) in [("INT", 2, 130), ("TERM", 15, 143)] {
        if ignored_here(number) {
            eprintln!("SIG{signal} is ignored here (inherited): not tested");
            continue;
        }
        let dir = TempDir::new().unwrap();
        // Far longer than the test: it only ends by the signal.
        let args: Vec<&OsStr> = [
            "eval",
            "nonholonomic",
            "--trials",
            "100000",
            "--steps",
            "3000",
            "--methods",
            "pf,deghat+torok",
            "--json",
            "out.json",
            "--csv",
            "out.csv",
        ]
        .iter()
        .map(OsStr::new)
        .collect();
        let (status, stderr) = interrupt(
            dir.path(),
            &args,
            &|| partial_files(dir.path()).len() == 2,
            signal,
        );
        assert_eq!(
            status.code(),
            Some(code),
            "SIG{signal}: {status:?}\n{stderr}"
        );
        assert!(
            stderr.contains(&format!("interrupted by SIG{signal}")),
            "SIG{signal}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert_no_outputs(
            dir.path(),
            &[&dir.path().join("out.json"), &dir.path().join("out.csv")],
            &format!("SIG{signal}"),
        );
    }
}

#[cfg(unix)]
#[test]
fn sigint_during_report_removes_its_staging_directory() {
    let dir = TempDir::new().unwrap();
    // `report` stages beside --out, in `.rep.bn-report-stage-PID`.
    let staging = || -> Vec<String> {
        fs::read_dir(dir.path())
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".bn-report-"))
            .collect()
    };
    let args = [
        OsStr::new("report"),
        OsStr::new("--quick"),
        OsStr::new("--out"),
        OsStr::new("rep"),
    ];
    let (signal, code) = if ignored_here(2) {
        ("TERM", 143)
    } else {
        ("INT", 130)
    };
    let (status, stderr) = interrupt(dir.path(), &args, &|| !staging().is_empty(), signal);
    assert_eq!(status.code(), Some(code), "{status:?}\n{stderr}");
    assert!(
        stderr.contains(&format!("interrupted by SIG{signal}")),
        "{stderr}"
    );
    assert_eq!(staging(), Vec::<String>::new(), "staging left behind");
    assert!(!dir.path().join("rep").exists(), "a report appeared");
}

#[test]
fn too_many_threads_are_refused() {
    let out = bn_cli(short_eval_args(&[
        OsStr::new("--threads"),
        OsStr::new("100000"),
    ]));
    assert_failure(&out, &["--threads 100000", "1024"], "--threads 100000");
    let out = bn_cli([
        "report",
        "--quick",
        "--out",
        "/nonexistent-dir/r",
        "--threads",
        "20000",
    ]);
    assert_failure(&out, &["--threads 20000"], "report --threads 20000");
    // 0 is still one per core; the cap itself is accepted.
    for n in ["0", "1024"] {
        let out = bn_cli(short_eval_args(&[OsStr::new("--threads"), OsStr::new(n)]));
        assert_success(&out, &format!("--threads {n}"));
    }
}

// Scenario limits, the LSTM's window against the trial, and short trials
// that diverge (spec §5).

#[test]
fn huge_gains_are_rejected_naming_the_field_the_value_and_the_limit() {
    assert_file_rejected(
        "huge-kt.toml",
        "base = \"nonholonomic\"\n[control]\nk_t = 1e300\n",
        &["`control.k_t`", "at most 1e6 m/s", "got 1e300"],
    );
    assert_file_rejected(
        "last-steps.toml",
        "base = \"circle\"\n[metric]\nlast_steps = 1000000000\n",
        &["`metric.last_steps`", "1..=100000000", "got 1000000000"],
    );
}

#[test]
fn an_lstm_window_as_long_as_the_trial_is_refused_or_left_out() {
    let short = ["eval", "nonholonomic", "--trials", "1", "--steps", "60"];
    let mut explicit = short.to_vec();
    explicit.extend(["--methods", "lstm"]);
    let out = bn_cli(&explicit);
    assert_failure(
        &out,
        &[
            "`steps`",
            "LSTM weights' horizon of 60 steps",
            "got 60",
            "use steps > 60",
        ],
        "lstm on 60 steps",
    );
    // The defaults leave the shipped model out and say why.
    let out = bn_cli(short);
    assert_success(&out, "default methods on 60 steps");
    let stderr = stderr_of(&out);
    assert!(
        stderr.contains("leaving out `lstm`") && stderr.contains("horizon of 60 steps"),
        "{stderr}"
    );
    let mut longer = explicit.clone();
    longer[5] = "61";
    assert_success(&bn_cli(&longer), "lstm on 61 steps");
}

#[test]
fn short_diverging_trials_are_counted_lost() {
    // k_r · dt = 4: the radial law overshoots further each step and the
    // loop overflows within 120 steps, before the loss test (30 steps
    // after step 100) could fire; such trials used to show "0.0% lost".
    let dir = TempDir::new().unwrap();
    let file = write_file(
        dir.path(),
        "unstable.toml",
        "base = \"nonholonomic\"\ntrials = 2\nsteps = 120\n[control]\nk_r = 200.0\n",
    );
    let json = dir.path().join("out.json");
    let out = bn_cli([
        OsStr::new("eval"),
        file.as_os_str(),
        OsStr::new("--methods"),
        OsStr::new("deghat,sui"),
        OsStr::new("--json"),
        json.as_os_str(),
    ]);
    assert_success(&out, "unstable 120-step trials");
    let stdout = stdout_of(&out);
    assert!(stdout.contains("100.0% (2)"), "{stdout}");
    assert!(
        stdout.contains("the 0 of 2 trials that no method lost"),
        "{stdout}"
    );
    let report: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    for summary in report["summary"].as_array().unwrap() {
        assert_eq!(summary["lost"], 2, "{summary}");
    }
    for trial in report["trials"].as_array().unwrap() {
        for result in trial["results"].as_array().unwrap() {
            let at = result["lost_at_step"].as_u64().unwrap();
            assert!(at < 119, "lost at its first non-finite step: {result}");
        }
    }
}

/// Runs too large for memory are refused before they start, naming the
/// size and the limit, and leave no output behind; `--max-bytes` raises the
/// limit.
#[test]
fn requests_over_the_memory_limit_are_refused_before_they_start() {
    let dir = TempDir::new().expect("temp dir");
    let json = dir.path().join("out.json");
    let out = bn_cli([
        OsStr::new("eval"),
        OsStr::new("nonholonomic"),
        OsStr::new("--trials"),
        OsStr::new("100000000"),
        OsStr::new("--methods"),
        OsStr::new("deghat"),
        OsStr::new("--json"),
        json.as_os_str(),
    ]);
    assert_failure(
        &out,
        &["100000000 trials", "over the limit of", "--max-bytes"],
        "eval --trials 100000000",
    );
    assert!(!json.exists());
    let mcap = dir.path().join("out.mcap");
    let out = bn_cli([
        OsStr::new("simulate"),
        OsStr::new("nonholonomic"),
        OsStr::new("--steps"),
        OsStr::new("100000000"),
        OsStr::new("--mcap"),
        mcap.as_os_str(),
    ]);
    assert_failure(
        &out,
        &["100000000 steps", "over the limit of", "--max-bytes"],
        "simulate --steps 100000000",
    );
    assert!(!mcap.exists());
    // A small limit refuses a small run; the default lets it through.
    let small = bn_cli([
        "eval",
        "nonholonomic",
        "--trials",
        "4",
        "--steps",
        "50",
        "--methods",
        "deghat",
        "--max-bytes",
        "100",
    ]);
    assert_failure(
        &small,
        &["over the limit of 100 bytes"],
        "eval --max-bytes 100",
    );
    let ok = bn_cli([
        "eval",
        "nonholonomic",
        "--trials",
        "4",
        "--steps",
        "50",
        "--methods",
        "deghat",
    ]);
    assert_success(&ok, "eval with the default limit");
}

/// `eval --pcrb`: the block after the table and the report's `"pcrb"`
/// field.
mod pcrb {
    use super::*;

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
        let plain = bn_cli(RUN);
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
        let out = bn_cli([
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
}

/// `eval` on a scenario file with a `[grid]` table (the sensor-fault grids).
mod grid {
    use super::*;

    const GRID: &str = "base = \"nonholonomic\"\nname = \"dropout-grid\"\ntrials = 3\n\
        steps = 200\n[sensor]\ndropout_burst = 5.0\n\
        [grid]\nparameter = \"sensor.dropout\"\nvalues = [0.0, 0.2, 0.4]\n";

    fn grid_file(dir: &TempDir, text: &str) -> PathBuf {
        let path = dir.path().join("grid.toml");
        fs::write(&path, text).expect("the temporary directory is writable");
        path
    }

    /// One table for every value, and each value's JSON report the same as
    /// `eval` of the scenario with that value written in.
    #[test]
    fn each_value_is_the_scenario_with_that_value() {
        let dir = TempDir::new().unwrap();
        let grid = grid_file(&dir, GRID);
        let json = dir.path().join("grid.json");
        let csv = dir.path().join("grid.csv");
        let out = bn_cli([
            "eval",
            grid.to_str().unwrap(),
            "--methods",
            "deghat,ekf",
            "--json",
            json.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
        ]);
        assert_success(&out, "eval grid.toml");
        let stdout = stdout_of(&out);
        for needle in [
            "at each of 3 values of sensor.dropout",
            "lost (% of trials)",
            "control error (m), kept tracks",
            "estimation error (m), kept tracks",
            "EKF (CV)",
        ] {
            assert!(stdout.contains(needle), "no `{needle}` in:\n{stdout}");
        }
        let report: Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(report["grid"]["parameter"], "sensor.dropout");
        let points = report["points"].as_array().unwrap();
        assert_eq!(points.len(), 3);
        // Point 1 is the scenario with dropout = 0.2: the same trials, bit
        // for bit, as eval of that scenario.
        let single = dir.path().join("single.toml");
        fs::write(
            &single,
            "base = \"nonholonomic\"\nname = \"dropout-grid\"\ntrials = 3\nsteps = 200\n\
             [sensor]\ndropout_burst = 5.0\ndropout = 0.2\n",
        )
        .unwrap();
        let single_json = dir.path().join("single.json");
        let out = bn_cli([
            "eval",
            single.to_str().unwrap(),
            "--methods",
            "deghat,ekf",
            "--json",
            single_json.to_str().unwrap(),
        ]);
        assert_success(&out, "eval single.toml");
        let single: Value =
            serde_json::from_str(&fs::read_to_string(&single_json).unwrap()).unwrap();
        assert_eq!(points[1]["trials"], single["trials"]);
        assert_eq!(points[1]["summary"], single["summary"]);
        assert_eq!(points[1]["scenario"]["sensor"]["dropout"], 0.2);
        // The CSV: one header, a row per (value, trial, method).
        let csv = fs::read_to_string(&csv).unwrap();
        let mut lines = csv.lines();
        assert!(lines.next().unwrap().starts_with("grid_value,trial,"));
        let rows: Vec<&str> = lines.collect();
        assert_eq!(rows.len(), 3 * 3 * 2);
        assert!(rows[6].starts_with("0.2,0,,deghat,"), "{}", rows[6]);
    }

    #[test]
    fn bad_grids_fail_with_the_field_named_and_no_output() {
        let dir = TempDir::new().unwrap();
        let json = dir.path().join("out.json");
        for (text, needles) in [
            (
                GRID.replace("sensor.dropout", "sensor.dropuot"),
                vec!["dropuot"],
            ),
            (
                GRID.replace("[0.0, 0.2, 0.4]", "[0.0, 1.5]"),
                vec!["sensor.dropout", "1.5"],
            ),
            (GRID.replace("[0.0, 0.2, 0.4]", "[]"), vec!["grid.values"]),
            (
                GRID.replace("parameter = ", "junk = 1\nparameter = "),
                vec!["junk"],
            ),
        ] {
            let grid = grid_file(&dir, &text);
            let out = bn_cli([
                "eval",
                grid.to_str().unwrap(),
                "--methods",
                "deghat",
                "--json",
                json.to_str().unwrap(),
            ]);
            assert_failure(&out, &needles, &text);
            assert!(!json.exists(), "{text}: an output was written");
        }
        let grid = grid_file(&dir, GRID);
        let out = bn_cli(["eval", grid.to_str().unwrap(), "--pcrb"]);
        assert_failure(&out, &["--pcrb", "grid"], "eval grid --pcrb");
        // A grid is not one scenario: simulate refuses it by name.
        let mcap = dir.path().join("run.mcap");
        let out = bn_cli([
            "simulate",
            grid.to_str().unwrap(),
            "--mcap",
            mcap.to_str().unwrap(),
        ]);
        assert_failure(&out, &["grid of scenarios"], "simulate grid.toml");
    }

    /// Every shipped fault grid parses and runs (one short trial per value).
    #[test]
    fn the_shipped_fault_grids_run() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        for name in [
            "noise", "dropout", "burst", "outlier", "latency", "bias", "velocity",
        ] {
            let file = root.join(format!("configs/eval/faults-{name}.toml"));
            let out = bn_cli([
                "eval",
                file.to_str().unwrap(),
                "--trials",
                "1",
                "--steps",
                "150",
                "--methods",
                "deghat,bearing-nav",
            ]);
            assert_success(&out, &format!("eval faults-{name}.toml"));
            assert!(stdout_of(&out).contains("kept tracks"), "{name}");
        }
    }
}

/// `simulate` needs somewhere to put the run: `--mcap` or `--live`. In a
/// build without the `live` feature, `--live` is refused up front with a
/// message naming the feature (no panic, nothing simulated).
#[test]
fn simulate_needs_mcap_or_live_and_live_needs_the_feature() {
    let out = bn_cli(["simulate", "nonholonomic", "--steps", "10"]);
    assert_failure(&out, &["--mcap"], "simulate without --mcap or --live");
    let out = bn_cli(["simulate", "nonholonomic", "--steps", "10", "--speed", "2"]);
    assert_failure(&out, &["--live"], "simulate --speed without --live");
    if cfg!(not(feature = "live")) {
        let out = bn_cli(["simulate", "nonholonomic", "--steps", "10", "--live"]);
        assert_failure(
            &out,
            &[
                "--live needs a bn-cli built with the `live` feature",
                "--features live",
            ],
            "simulate --live without the feature",
        );
        assert!(!stderr_of(&out).contains("panicked"));
    }
}
