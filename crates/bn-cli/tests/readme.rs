//! The README shows the first command's own output: this runs
//! `bn-cli eval nonholonomic --trials 1000` (the default methods and the
//! shipped weights) from the repository root and checks that its stdout is
//! the block between the README's `first-command-output` markers, byte for
//! byte.

use std::path::Path;
use std::process::Command;

const BEGIN: &str = "<!-- first-command-output: begin -->\n```text\n";
const END: &str = "```\n<!-- first-command-output: end -->";

/// The README's copy of the first command's output.
fn readme_block(readme: &str) -> Option<&str> {
    let start = readme.find(BEGIN)? + BEGIN.len();
    let len = readme[start..].find(END)?;
    Some(&readme[start..start + len])
}

/// The output's bits depend on whether the estimators' kernels fuse their
/// multiply-adds, which they do on x86-64 with FMA (AVX2 or AVX-512; the
/// README's block comes from such a CPU). Elsewhere the numbers may differ
/// in the last digit.
fn same_arithmetic_as_the_readme() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[test]
fn readme_shows_the_first_commands_output() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let Some(block) = readme_block(&readme) else {
        panic!("README.md has no block between {BEGIN:?} and {END:?}");
    };
    if !same_arithmetic_as_the_readme() {
        eprintln!(
            "skipped: this CPU lacks x86-64 FMA, so its results may round differently from the README's"
        );
        return;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_bn-cli"))
        .current_dir(&root)
        .args(["eval", "nonholonomic", "--trials", "1000"])
        .output()
        .expect("cannot run the bn-cli binary");
    assert!(
        out.status.success(),
        "the first command failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).expect("UTF-8 output");
    if stdout != block {
        let first = stdout
            .lines()
            .zip(block.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(stdout.lines().count().min(block.lines().count()));
        panic!(
            "README.md's first-command block differs from `bn-cli eval nonholonomic --trials 1000` \
             from line {} on; paste the command's stdout between the markers.\n--- command\n{stdout}\n--- README\n{block}",
            first + 1
        );
    }
}

#[test]
fn the_readme_block_is_found_between_its_markers() {
    let text = format!("before\n{BEGIN}line 1\nline 2\n{END}\nafter");
    assert_eq!(readme_block(&text), Some("line 1\nline 2\n"));
    assert_eq!(readme_block("no markers"), None);
}
