//! The structure of `bn-sim`: no import circle between its modules, and
//! every import goes down (or across) the layers the crate documents:
//!
//! | layer | modules |
//! |---|---|
//! | 0 basics | `error`, `input`, `limits`, `math`, `rng`, `param` |
//! | 1 world | `target`, `sensor`, `agent`, `scenario`, `grid`, `models` |
//! | 2 loop | `estimator`, `truth`, `metrics`, `episode` |
//! | 3 methods | `method` |
//! | 4 runners | `batch`, `lockstep`, `collect`, `runner` |
//! | 5 outputs | `eval`, `record`, `mcap_log`, `live`, `experiments`, `pcrb` |
//!
//! `live` (feature `live`) serves what `mcap_log` records, with its
//! message builders: an output beside it, importing across its layer.
//!
//! A module is a top-level file or directory of `src/`; an import is any
//! `crate::NAME` outside comments.

extern crate alloc;

use alloc::collections::{BTreeMap, BTreeSet};
use std::path::Path;

const LAYERS: [&[&str]; 6] = [
    &["error", "input", "limits", "math", "rng", "param"],
    &["target", "sensor", "agent", "scenario", "grid", "models"],
    &["estimator", "truth", "metrics", "episode"],
    &["method"],
    &["batch", "lockstep", "collect", "runner"],
    &[
        "eval",
        "record",
        "replay",
        "mcap_log",
        "live",
        "experiments",
        "pcrb",
    ],
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// Every `.rs` file under `dir`, with its top-level module name.
fn files(dir: &Path, module: Option<&str>, out: &mut Vec<(String, String)>) {
    for entry in std::fs::read_dir(dir).expect("src is readable") {
        let path = entry.expect("entry").path();
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
            .to_string();
        let name = module.map_or(stem.clone(), str::to_string);
        if path.is_dir() {
            files(&path, Some(&name), out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path).expect("source is readable");
            out.push((name, text));
        }
    }
}

/// The `crate::NAME` references of `text`, comments left out.
fn imports(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            let after = &rest[i + "crate::".len()..];
            let name: String = after
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            // `crate::{a, b}` groups.
            if let Some(group) = after.strip_prefix('{') {
                let group = group.split('}').next().unwrap_or("");
                for item in group.split(',') {
                    let n: String = item
                        .trim()
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if !n.is_empty() {
                        out.insert(n);
                    }
                }
            } else if !name.is_empty() {
                out.insert(name);
            }
            rest = after;
        }
    }
    out
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut sources = Vec::new();
    files(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        None,
        &mut sources,
    );
    let modules: BTreeSet<String> = sources
        .iter()
        .map(|(m, _)| m.clone())
        .filter(|m| m != "lib")
        .collect();
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (module, text) in &sources {
        if module == "lib" {
            continue;
        }
        let deps = g.entry(module.clone()).or_default();
        for dep in imports(text) {
            if dep != *module && modules.contains(&dep) {
                deps.insert(dep);
            }
        }
    }
    g
}

#[test]
fn every_module_has_a_layer() {
    for module in graph().keys() {
        assert!(
            layer(module).is_some(),
            "module `{module}` has no layer in this test"
        );
    }
}

#[test]
fn imports_go_down_the_layers() {
    for (module, deps) in graph() {
        let l = layer(&module).unwrap_or(usize::MAX);
        for dep in deps {
            let d = layer(&dep).unwrap_or(usize::MAX);
            assert!(d <= l, "`{module}` (layer {l}) imports `{dep}` (layer {d})");
        }
    }
}

#[test]
fn there_is_no_import_circle() {
    let g = graph();
    // Depth-first search with colours: 1 = on the stack, 2 = done.
    fn visit(
        m: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        colour: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) {
        colour.insert(m.to_string(), 1);
        stack.push(m.to_string());
        for d in g.get(m).into_iter().flatten() {
            match colour.get(d.as_str()).copied().unwrap_or(0) {
                1 => panic!("import circle: {} -> {d}", stack.join(" -> ")),
                0 => visit(d, g, colour, stack),
                _ => {}
            }
        }
        stack.pop();
        colour.insert(m.to_string(), 2);
    }
    let mut colour = BTreeMap::new();
    for m in g.keys() {
        if colour.get(m.as_str()).copied().unwrap_or(0) == 0 {
            visit(m, &g, &mut colour, &mut Vec::new());
        }
    }
}

#[test]
fn the_parser_sees_imports() {
    let text = "use crate::episode::Episode;\nuse crate::{metrics, rng::X};\n// crate::eval\nlet x = crate::batch::f();";
    let found = imports(text);
    assert!(found.contains("episode") && found.contains("metrics") && found.contains("rng"));
    assert!(found.contains("batch") && !found.contains("eval"));
}
