//! The documentation's runnable commands run.
//!
//! Every fenced block tagged ```` ```sh runnable ```` in `README.md`,
//! `python/README.md`, `weights/*.md` and `docs/**/*.md` is executed, line
//! by line (backslash continuations joined, `#` comments left to the shell),
//! through `sh -c`:
//!
//! * each command must start with `bn-cli`, `target/release/bn-cli` or
//!   `cargo run --release -p bn-cli --` (with or without `--release`); that
//!   prefix is replaced by the `bn-cli` binary under test, so the docs'
//!   commands run on this build without a second compilation;
//! * `--trials N` above [`MAX_TRIALS`] is lowered to it, and an `eval`
//!   without `--trials` gets `--trials 20` (the guide's conventions say
//!   so: "the tests run each command with `--trials 20`");
//! * the commands of one Markdown file run in order in one scratch
//!   directory, in which `configs`, `weights`, `examples`, `docs` and
//!   `python` are links to the repository's, so a block may write a file
//!   that a later block of the same file reads; output paths in the docs
//!   are relative.
//!
//! Every failure is listed with its `file:line`, the command and its stderr.

#![allow(clippy::unwrap_used)] // tests may unwrap

use core::fmt::Write as _;
use core::time::Duration;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::thread;
use std::time::Instant;

/// The most trials a documented command runs with here.
const MAX_TRIALS: u64 = 20;

/// How long one command may run before it counts as failed (and is killed).
const COMMAND_TIMEOUT: Duration = Duration::from_secs(300);

/// The prefixes a runnable command may start with, longest first; each is
/// replaced by the binary under test.
const PREFIXES: [&str; 4] = [
    "cargo run --release -p bn-cli --",
    "cargo run -p bn-cli --",
    "target/release/bn-cli",
    "bn-cli",
];

/// Repository directories linked into each scratch directory.
const LINKED_DIRS: [&str; 5] = ["configs", "weights", "examples", "docs", "python"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// One fenced code block: its info string, the line of its first content
/// line (1-based) and its lines.
#[derive(Debug, PartialEq)]
struct Block {
    info: String,
    first_line: usize,
    lines: Vec<String>,
}

/// The fenced code blocks of a Markdown text (backtick or tilde fences of
/// three or more, possibly indented; a fence closes on a line of at least
/// as many of the same character and nothing else).
fn fenced_blocks(text: &str) -> Vec<Block> {
    let mut blocks = Vec::new();
    let mut open: Option<(char, usize, Block)> = None;
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        let fence_char = trimmed.chars().next().filter(|c| *c == '`' || *c == '~');
        let run = fence_char.map_or(0, |c| trimmed.chars().take_while(|x| *x == c).count());
        match open.take() {
            None => {
                if let Some(c) = fence_char.filter(|_| run >= 3) {
                    let info = trimmed[run..].trim().to_owned();
                    open = Some((
                        c,
                        run,
                        Block {
                            info,
                            first_line: i + 2,
                            lines: Vec::new(),
                        },
                    ));
                }
            }
            Some((c, n, mut block)) => {
                if fence_char == Some(c) && run >= n && trimmed[run..].trim().is_empty() {
                    blocks.push(block);
                } else {
                    block.lines.push(line.to_owned());
                    open = Some((c, n, block));
                }
            }
        }
    }
    blocks
}

/// Whether a block's info string marks it as runnable shell.
fn is_runnable_shell(info: &str) -> bool {
    let mut words = info.split_whitespace();
    words.next() == Some("sh") && words.any(|w| w == "runnable")
}

/// The commands of a shell block: continuation lines joined, blank and
/// comment-only lines dropped; each with the line it starts on.
fn commands(block: &Block) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut current: Option<(usize, String)> = None;
    for (k, line) in block.lines.iter().enumerate() {
        let line_no = block.first_line + k;
        let text = line.trim();
        let (start, mut acc) = match current.take() {
            Some(c) => c,
            None => {
                if text.is_empty() || text.starts_with('#') {
                    continue;
                }
                (line_no, String::new())
            }
        };
        if let Some(head) = text.strip_suffix('\\') {
            acc.push_str(head.trim_end());
            acc.push(' ');
            current = Some((start, acc));
        } else {
            acc.push_str(text);
            out.push((start, acc));
        }
    }
    if let Some((start, acc)) = current {
        out.push((start, acc.trim_end().to_owned()));
    }
    out
}

/// `command` with its `bn-cli` prefix replaced by `binary` and every
/// `--trials N` above [`MAX_TRIALS`] lowered; `None` if the command does
/// not start with a known prefix.
fn rewrite(command: &str, binary: &str) -> Option<String> {
    let rest = PREFIXES.iter().find_map(|p| {
        command
            .strip_prefix(p)
            .filter(|r| r.is_empty() || r.starts_with(' '))
    })?;
    let mut out = format!("'{binary}'");
    let mut tokens = rest.split(' ').filter(|t| !t.is_empty()).peekable();
    let is_eval = tokens.peek() == Some(&"eval");
    let mut has_trials = false;
    while let Some(token) = tokens.next() {
        has_trials |= token == "--trials" || token.starts_with("--trials=");
        out.push(' ');
        if let Some(value) = token.strip_prefix("--trials=") {
            out.push_str(&format!("--trials={}", lowered(value)));
        } else if token == "--trials" {
            out.push_str(token);
            if let Some(value) = tokens.next() {
                out.push(' ');
                out.push_str(&lowered(value));
            }
        } else {
            out.push_str(token);
        }
    }
    // An `eval` without `--trials` would run the preset's 1000.
    if is_eval && !has_trials {
        out.push_str(&format!(" --trials {MAX_TRIALS}"));
    }
    Some(out)
}

/// A trial count at most [`MAX_TRIALS`] (anything that is not a number is
/// left for the CLI to refuse).
fn lowered(value: &str) -> String {
    match value.parse::<u64>() {
        Ok(n) if n > MAX_TRIALS => MAX_TRIALS.to_string(),
        _ => value.to_owned(),
    }
}

/// The documentation files whose runnable blocks are executed.
fn doc_files() -> Vec<PathBuf> {
    let root = root();
    let mut files = vec![root.join("README.md"), root.join("python/README.md")];
    let mut dirs = vec![root.join("docs"), root.join("weights")];
    while let Some(dir) = dirs.pop() {
        let mut entries: Vec<PathBuf> = fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for path in entries {
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "md") {
                files.push(path);
            }
        }
    }
    files
}

/// Runs `script` through `sh -c` in `dir`, killing it after
/// [`COMMAND_TIMEOUT`]; `Err` holds what went wrong.
fn run_in(dir: &Path, script: &str) -> Result<(), String> {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(script)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start sh: {e}"))?;
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            let out = child.wait_with_output().map_err(|e| e.to_string())?;
            if status.success() {
                return Ok(());
            }
            let stderr = String::from_utf8_lossy(&out.stderr);
            let tail: Vec<&str> = stderr.lines().rev().take(15).collect();
            let tail: Vec<&str> = tail.into_iter().rev().collect();
            return Err(format!("{status}\n      {}", tail.join("\n      ")));
        }
        if start.elapsed() > COMMAND_TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("still running after {COMMAND_TIMEOUT:?}; killed"));
        }
        thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn every_runnable_command_in_the_docs_runs() {
    let root = root();
    let binary = env!("CARGO_BIN_EXE_bn-cli");
    assert!(!binary.contains('\''), "binary path {binary:?} has a quote");
    let mut failures = String::new();
    let mut ran = 0usize;
    for file in doc_files() {
        let Ok(text) = fs::read_to_string(&file) else {
            continue;
        };
        let rel = file
            .strip_prefix(&root)
            .unwrap_or(&file)
            .display()
            .to_string();
        let runnable: Vec<Block> = fenced_blocks(&text)
            .into_iter()
            .filter(|b| is_runnable_shell(&b.info))
            .collect();
        if runnable.is_empty() {
            continue;
        }
        let scratch = tempfile::tempdir().unwrap();
        for dir in LINKED_DIRS {
            std::os::unix::fs::symlink(root.join(dir), scratch.path().join(dir)).unwrap();
        }
        for block in &runnable {
            for (line, command) in commands(block) {
                let Some(script) = rewrite(&command, binary) else {
                    let _ = writeln!(
                        failures,
                        "{rel}:{line}: `{command}` is in a runnable block but does not start with bn-cli \
                         (or `cargo run --release -p bn-cli --`); tag the block plain `sh`"
                    );
                    continue;
                };
                ran += 1;
                if let Err(why) = run_in(scratch.path(), &script) {
                    let _ = writeln!(failures, "{rel}:{line}: `{command}` failed: {why}");
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "runnable commands of the docs failed (each ran with --trials at most {MAX_TRIALS}):\n{failures}"
    );
    // The README and the guide mark their quick commands runnable; finding
    // none means the tag or the parser broke, not that all is well.
    assert!(ran >= 10, "only {ran} runnable commands found in the docs");
    eprintln!("{ran} documented commands ran");
}

#[test]
fn fences_info_strings_and_continuations_are_parsed() {
    let text = "intro\n```sh runnable\n# a comment\nbn-cli eval circle \\\n  --trials 1000\n\nbn-cli scenario circle > c.toml\n```\n\
                ````text\n```sh runnable\nnot a block\n```\n````\n  ```python\n  x = 1\n  ```\n~~~sh\nls\n~~~\n";
    let blocks = fenced_blocks(text);
    assert_eq!(blocks.len(), 4, "{blocks:?}");
    assert!(is_runnable_shell(&blocks[0].info));
    assert_eq!(blocks[0].first_line, 3);
    assert_eq!(blocks[1].info, "text");
    assert_eq!(
        blocks[1].lines.len(),
        3,
        "a longer fence holds a shorter one"
    );
    assert!(!is_runnable_shell(&blocks[1].info));
    assert_eq!(blocks[2].info, "python");
    assert_eq!(blocks[3].info, "sh");
    assert!(!is_runnable_shell("sh"));
    assert!(!is_runnable_shell("shell runnable"));
    assert_eq!(
        commands(&blocks[0]),
        vec![
            (4, "bn-cli eval circle --trials 1000".to_owned()),
            (7, "bn-cli scenario circle > c.toml".to_owned()),
        ]
    );
}

#[test]
fn commands_are_rewritten_onto_the_binary_with_few_trials() {
    let b = "/x/bn-cli";
    assert_eq!(
        rewrite(
            "cargo run --release -p bn-cli -- eval nonholonomic --trials 1000",
            b
        )
        .as_deref(),
        Some("'/x/bn-cli' eval nonholonomic --trials 20")
    );
    assert_eq!(
        rewrite("bn-cli eval circle --trials=500 --seed 3", b).as_deref(),
        Some("'/x/bn-cli' eval circle --trials=20 --seed 3")
    );
    assert_eq!(
        rewrite("target/release/bn-cli eval circle --trials 5", b).as_deref(),
        Some("'/x/bn-cli' eval circle --trials 5")
    );
    assert_eq!(rewrite("bn-cli", b).as_deref(), Some("'/x/bn-cli'"));
    assert_eq!(
        rewrite(
            "bn-cli eval configs/eval/faults-dropout.toml --methods ekf",
            b
        )
        .as_deref(),
        Some("'/x/bn-cli' eval configs/eval/faults-dropout.toml --methods ekf --trials 20")
    );
    assert_eq!(
        rewrite("bn-cli scenario circle > c.toml", b).as_deref(),
        Some("'/x/bn-cli' scenario circle > c.toml")
    );
    assert_eq!(rewrite("bn-clix eval", b), None);
    assert_eq!(rewrite("./scripts/test.sh", b), None);
    assert_eq!(
        rewrite("cargo run --release -p bn-cli --features train -- train", b),
        None
    );
}
