//! Every Markdown file whose Rust snippets must compile is compiled.
//!
//! The snippets themselves are doc-tests of the root crate: `src/lib.rs`
//! includes each file (`#[doc = include_str!("../path.md")]`) under
//! `cfg(doctest)`. This test fails when `README.md`, a file of `docs/` or a
//! chapter of the guide (`docs/guide/`) is not included, so a new chapter
//! cannot leave its snippets untested.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::fs;
use std::path::Path;

fn markdown_files(root: &Path, dir: &str, out: &mut Vec<String>) {
    let Ok(entries) = fs::read_dir(root.join(dir)) else {
        return;
    };
    for entry in entries {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let rel = if dir.is_empty() {
            name
        } else {
            format!("{dir}/{name}")
        };
        if path.is_dir() && dir == "docs" {
            markdown_files(root, &rel, out);
        } else if path.extension().is_some_and(|e| e == "md") {
            out.push(rel);
        }
    }
}

#[test]
fn every_documentation_file_is_compiled_for_its_rust_snippets() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lib = fs::read_to_string(root.join("src/lib.rs")).unwrap();
    let mut files = vec!["README.md".to_owned()];
    markdown_files(root, "docs", &mut files);
    files.sort();
    assert!(files.len() > 5, "found only {files:?}");
    let missing: Vec<&String> = files
        .iter()
        .filter(|f| !lib.contains(&format!("\"../{f}\")")))
        .collect();
    assert!(
        missing.is_empty(),
        "src/lib.rs does not compile the Rust snippets of {missing:?}: add an `include_str!` item for each"
    );
}
