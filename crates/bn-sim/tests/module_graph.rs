//! The structure of `bn-sim`: no import circle between its source files,
//! none between its top-level modules, and every import goes down (or
//! across) the layers the crate documents:
//!
//! | layer | modules |
//! |---|---|
//! | 0 basics | `error`, `input`, `limits`, `math`, `rng`, `param` |
//! | 1 world | `target`, `sensor`, `agent`, `team`, `targets`, `scan`, `network`, `scenario`, `grid`, `models` |
//! | 2 loop | `estimator`, `fusion`, `tracker`, `truth`, `metrics`, `gospa`, `tracking_metrics`, `episode` |
//! | 3 methods | `method` |
//! | 4 runners | `batch`, `lockstep`, `collect`, `runner` |
//! | 5 outputs | `eval`, `record`, `scan_record`, `replay`, `mcap_log`, `live`, `experiments`, `pcrb`, `scenario_dump` |
//!
//! `live` (feature `live`) serves what `mcap_log` records, with its
//! message builders: an output beside it, importing across its layer.
//!
//! Every `.rs` file under `src/` is a module (`method/registry.rs` is
//! `method::registry`, `method/mod.rs` is `method`). A file depends on the
//! module that *defines* each item it names through `crate::…`, `super::…`,
//! `self::…` or a child module's name, in `use` declarations and in code
//! (comments and strings left out). A re-export (`pub use child::Item` in a
//! `mod.rs`) is looked through: naming `super::Item` depends on `child`, and
//! the re-export alone is no dependency of the file that writes it (only its
//! own use of the name is). The crate root `lib.rs` is no module of the graph.

extern crate alloc;

use alloc::collections::{BTreeMap, BTreeSet};
use std::path::Path;

const LAYERS: [&[&str]; 6] = [
    &["error", "input", "limits", "math", "rng", "param"],
    &[
        "target", "sensor", "agent", "team", "targets", "scan", "network", "standoff", "scenario",
        "grid", "models",
    ],
    &[
        "estimator",
        "fusion",
        "truth",
        "metrics",
        "gospa",
        "tracker",
        "tracking_metrics",
        "episode",
    ],
    &["method"],
    &["batch", "lockstep", "collect", "runner"],
    &[
        "eval",
        "record",
        "scan_record",
        "replay",
        "mcap_log",
        "live",
        "experiments",
        "pcrb",
        "scenario_dump",
    ],
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

/// A module path from the crate root (`["method", "registry"]`; `[]` is
/// `lib.rs`).
type ModPath = Vec<String>;

/// Shown as `method::registry` (`crate` for the root).
fn show(m: &[String]) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

// ---------------------------------------------------------------- lexing

/// The source without comments, string and character literals (each
/// replaced by a space), so that only code is left.
fn strip(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
        } else if c[i] == 'r' && matches!(next, Some('"' | '#')) && !ident_before(&c, i) {
            // A raw string r"…" or r#"…"# (r#ident is an identifier).
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) == Some(&'"') {
                j += 1;
                'raw: while j < c.len() {
                    if c[j] == '"' && (0..hashes).all(|h| c.get(j + 1 + h) == Some(&'#')) {
                        j += 1 + hashes;
                        break 'raw;
                    }
                    j += 1;
                }
                out.push(' ');
                i = j;
            } else {
                out.push(c[i]);
                i += 1;
            }
        } else if c[i] == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push(' ');
        } else if c[i] == '\'' {
            // A character literal ('a', '\n', '\u{41}'), else a lifetime.
            if next == Some('\\') {
                let mut j = i + 2;
                while j < c.len() && c[j] != '\'' {
                    j += 1;
                }
                i = j + 1;
                out.push(' ');
            } else if c.get(i + 2) == Some(&'\'') {
                i += 3;
                out.push(' ');
            } else {
                out.push(c[i]);
                i += 1;
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

fn ident_before(c: &[char], i: usize) -> bool {
    i > 0 && (c[i - 1].is_alphanumeric() || c[i - 1] == '_')
}

/// Identifiers, `::` and single punctuation characters.
fn tokens(code: &str) -> Vec<String> {
    let c: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if c[i].is_alphanumeric() || c[i] == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            out.push(c[start..i].iter().collect());
        } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
            out.push("::".into());
            i += 2;
        } else if c[i].is_whitespace() {
            i += 1;
        } else {
            out.push(c[i].to_string());
            i += 1;
        }
    }
    out
}

fn is_ident(t: &str) -> bool {
    t.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
}

// ---------------------------------------------------------------- parsing

/// One name a `use` declaration brings in: its path and the name it goes
/// by (`None` for a glob).
#[derive(Debug, Clone)]
struct UseLeaf {
    path: Vec<String>,
    local: Option<String>,
}

/// Parses the use tree of `t[*i..]` (after `use`, up to `;`), with `prefix`.
fn use_tree(t: &[String], i: &mut usize, prefix: &[String], out: &mut Vec<UseLeaf>) {
    let mut path = prefix.to_vec();
    if t.get(*i).map(String::as_str) == Some("::") {
        *i += 1;
    }
    loop {
        match t.get(*i).map(String::as_str) {
            Some("{") => {
                *i += 1;
                loop {
                    match t.get(*i).map(String::as_str) {
                        Some("}") => {
                            *i += 1;
                            break;
                        }
                        Some(",") => *i += 1,
                        None => return,
                        _ => use_tree(t, i, &path, out),
                    }
                }
                return;
            }
            Some("*") => {
                *i += 1;
                out.push(UseLeaf { path, local: None });
                return;
            }
            Some(seg) if is_ident(seg) => {
                *i += 1;
                if t.get(*i).map(String::as_str) == Some("::") {
                    path.push(seg.to_string());
                    *i += 1;
                    continue;
                }
                // The last segment, perhaps renamed.
                let mut local = seg.to_string();
                if seg == "self" {
                    local = path.last().cloned().unwrap_or_default();
                } else {
                    path.push(seg.to_string());
                }
                if t.get(*i).map(String::as_str) == Some("as") {
                    local = t.get(*i + 1).cloned().unwrap_or_default();
                    *i += 2;
                }
                out.push(UseLeaf {
                    path,
                    local: Some(local),
                });
                return;
            }
            _ => return,
        }
    }
}

/// One `use` declaration: where it is (the module path, inline modules
/// included), whether it re-exports (`pub …`) and what it brings in.
#[derive(Debug)]
struct UseDecl {
    scope: ModPath,
    public: bool,
    leaves: Vec<UseLeaf>,
}

/// A path in code (not in a `use`), with the module path it is written in.
#[derive(Debug)]
struct CodePath {
    scope: ModPath,
    path: Vec<String>,
}

/// What one file says: its `use` declarations, the paths of its code and
/// the identifiers of its code outside `use` declarations.
#[derive(Debug, Default)]
struct Parsed {
    uses: Vec<UseDecl>,
    paths: Vec<CodePath>,
    idents: BTreeSet<String>,
}

/// Parses file `module`'s source; `children` are the names of its child
/// modules (a path may start with one).
fn parse(module: &[String], text: &str, children: &BTreeSet<String>) -> Parsed {
    let t = tokens(&strip(text));
    let mut parsed = Parsed::default();
    // Inline modules (`mod tests { … }`): (name, brace depth inside).
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    // Inside a `#[cfg(test)] mod … { … }`: its brace depth.
    let mut test_depth: Option<usize> = None;
    let scope = |inline: &[(String, usize)]| {
        let mut s = module.to_vec();
        s.extend(inline.iter().map(|(n, _)| n.clone()));
        s
    };
    let mut i = 0;
    while i < t.len() {
        let tok = t[i].as_str();
        match tok {
            "{" => {
                depth += 1;
                i += 1;
            }
            "}" => {
                if inline.last().is_some_and(|(_, d)| *d == depth) {
                    inline.pop();
                }
                if test_depth == Some(depth) {
                    test_depth = None;
                }
                depth = depth.saturating_sub(1);
                i += 1;
            }
            "mod" if t.get(i + 2).map(String::as_str) == Some("{") => {
                if test_depth.is_none() && cfg_test_before(&t, i) {
                    test_depth = Some(depth + 1);
                }
                inline.push((t[i + 1].clone(), depth + 1));
                i += 2;
            }
            _ if test_depth.is_some() => i += 1,
            "use" => {
                // `pub use`, `pub(crate) use`, `pub(super) use`.
                let public = (i >= 1 && t[i - 1] == "pub")
                    || (i >= 4 && t[i - 1] == ")" && t[i - 4] == "pub");
                i += 1;
                let mut leaves = Vec::new();
                use_tree(&t, &mut i, &[], &mut leaves);
                while i < t.len() && t[i] != ";" {
                    i += 1;
                }
                parsed.uses.push(UseDecl {
                    scope: scope(&inline),
                    public,
                    leaves,
                });
            }
            _ if is_ident(tok) => {
                let after_path = i >= 1 && (t[i - 1] == "::" || t[i - 1] == ".");
                let starts = matches!(tok, "crate" | "super" | "self")
                    || (inline.is_empty() && children.contains(tok));
                if !after_path && starts && t.get(i + 1).map(String::as_str) == Some("::") {
                    let mut path = vec![tok.to_string()];
                    let mut j = i + 1;
                    while t.get(j).map(String::as_str) == Some("::")
                        && t.get(j + 1).is_some_and(|s| is_ident(s))
                    {
                        path.push(t[j + 1].clone());
                        j += 2;
                    }
                    parsed.paths.push(CodePath {
                        scope: scope(&inline),
                        path,
                    });
                    i = j;
                } else {
                    parsed.idents.insert(tok.to_string());
                    i += 1;
                }
            }
            _ => i += 1,
        }
    }
    parsed
}

/// True if the `mod` at `t[at]` has a `#[cfg(test)]` attribute: unit tests
/// are no part of the library's module structure.
fn cfg_test_before(t: &[String], at: usize) -> bool {
    let mut k = at;
    // Over `pub`, `pub(crate)` and attributes `#[…]`, backwards.
    while k > 0 {
        match t[k - 1].as_str() {
            "pub" => k -= 1,
            ")" if k >= 4 && t[k - 4] == "pub" => k -= 4,
            "]" => {
                let Some(open) = t[..k - 1].iter().rposition(|s| s == "#") else {
                    return false;
                };
                let attr = &t[open..k];
                if attr
                    .windows(3)
                    .any(|w| w[0] == "cfg" && w[1] == "(" && w[2] == "test")
                {
                    return true;
                }
                k = open;
            }
            _ => return false,
        }
    }
    false
}

// ---------------------------------------------------------------- the graph

/// The crate's files as modules, with their sources.
fn sources() -> BTreeMap<ModPath, String> {
    fn walk(dir: &Path, at: &[String], out: &mut BTreeMap<ModPath, String>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .expect("src is readable")
            .map(|e| e.expect("entry").path())
            .collect();
        entries.sort();
        for path in entries {
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("")
                .to_string();
            let mut here = at.to_vec();
            if path.is_dir() {
                here.push(stem);
                walk(&path, &here, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                if stem != "mod" && !(at.is_empty() && stem == "lib") {
                    here.push(stem);
                }
                let text = std::fs::read_to_string(&path).expect("source is readable");
                out.insert(here, text);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &[],
        &mut out,
    );
    out
}

/// The module graph of a set of files: who depends on whom.
struct Graph {
    modules: BTreeSet<ModPath>,
    /// Per module, its re-exports: name → absolute path of the item.
    reexports: BTreeMap<ModPath, BTreeMap<String, Vec<String>>>,
    edges: BTreeMap<ModPath, BTreeSet<ModPath>>,
}

impl Graph {
    fn new(files: &BTreeMap<ModPath, String>) -> Self {
        let modules: BTreeSet<ModPath> = files.keys().cloned().collect();
        let children = |m: &[String]| -> BTreeSet<String> {
            modules
                .iter()
                .filter(|c| c.len() == m.len() + 1 && c.starts_with(m))
                .filter_map(|c| c.last().cloned())
                .collect()
        };
        let parsed: BTreeMap<ModPath, Parsed> = files
            .iter()
            .map(|(m, text)| (m.clone(), parse(m, text, &children(m))))
            .collect();
        let mut graph = Self {
            modules: modules.clone(),
            reexports: BTreeMap::new(),
            edges: BTreeMap::new(),
        };
        for (m, p) in &parsed {
            for u in p.uses.iter().filter(|u| u.public && u.scope == *m) {
                for leaf in &u.leaves {
                    if let (Some(local), Some(abs)) = (&leaf.local, graph.absolute(m, &leaf.path)) {
                        graph
                            .reexports
                            .entry(m.clone())
                            .or_default()
                            .insert(local.clone(), abs);
                    }
                }
            }
        }
        for (m, p) in &parsed {
            if m.is_empty() {
                continue;
            }
            let mut deps = BTreeSet::new();
            for u in &p.uses {
                for leaf in &u.leaves {
                    // A re-export is a dependency only where the file itself
                    // uses the name.
                    let used =
                        !u.public || leaf.local.as_ref().is_some_and(|l| p.idents.contains(l));
                    if used && let Some(d) = graph.resolve(&u.scope, &leaf.path) {
                        deps.insert(d);
                    }
                }
            }
            for c in &p.paths {
                if let Some(d) = graph.resolve(&c.scope, &c.path) {
                    deps.insert(d);
                }
            }
            deps.remove(m);
            deps.remove(&Vec::new());
            graph.edges.insert(m.clone(), deps);
        }
        graph
    }

    /// `path` as written in `scope`, from the crate root; `None` for another
    /// crate's.
    fn absolute(&self, scope: &[String], path: &[String]) -> Option<Vec<String>> {
        let (mut base, mut rest): (Vec<String>, &[String]) = (scope.to_vec(), path);
        match rest.first().map(String::as_str) {
            Some("crate") => {
                base.clear();
                rest = &rest[1..];
            }
            Some("super" | "self") => {
                while let Some(s) = rest.first().map(String::as_str) {
                    match s {
                        "super" => {
                            base.pop();
                        }
                        "self" => {}
                        _ => break,
                    }
                    rest = &rest[1..];
                }
            }
            Some(first) => {
                // A bare path starts at a child module of the file, or is
                // another crate's.
                let file = self.file_of(scope);
                let mut child = file.clone();
                child.push(first.to_string());
                if !self.modules.contains(&child) {
                    return None;
                }
                base = file;
            }
            None => return None,
        }
        base.extend(rest.iter().cloned());
        Some(base)
    }

    /// The file a (possibly inline) module path is written in.
    fn file_of(&self, scope: &[String]) -> ModPath {
        let mut m = scope.to_vec();
        while !self.modules.contains(&m) && !m.is_empty() {
            m.pop();
        }
        m
    }

    /// The module that defines what `path` (written in `scope`) names.
    fn resolve(&self, scope: &[String], path: &[String]) -> Option<ModPath> {
        let abs = self.absolute(scope, path)?;
        Some(self.defining(&abs, 0))
    }

    /// The module that defines the item at absolute path `abs`, looking
    /// through re-exports.
    fn defining(&self, abs: &[String], hops: usize) -> ModPath {
        let mut module: ModPath = Vec::new();
        let mut k = 0;
        while k < abs.len() {
            let mut next = module.clone();
            next.push(abs[k].clone());
            if self.modules.contains(&next) {
                module = next;
                k += 1;
            } else {
                break;
            }
        }
        if k < abs.len()
            && hops < 16
            && let Some(target) = self.reexports.get(&module).and_then(|r| r.get(&abs[k]))
        {
            let mut further = target.clone();
            further.extend(abs[k + 1..].iter().cloned());
            return self.defining(&further, hops + 1);
        }
        module
    }

    /// The graph of the top-level modules (`method::registry` → `method`).
    fn top_level(&self) -> BTreeMap<String, BTreeSet<String>> {
        let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (m, deps) in &self.edges {
            let top = m[0].clone();
            let entry = g.entry(top.clone()).or_default();
            for d in deps {
                if d[0] != top {
                    entry.insert(d[0].clone());
                }
            }
        }
        g
    }
}

/// The first import circle of `g`, as `a -> b -> a`, if there is one.
fn circle<N: Ord + Clone>(
    g: &BTreeMap<N, BTreeSet<N>>,
    name: impl Fn(&N) -> String,
) -> Option<String> {
    // Depth-first search with colours: 1 = on the stack, 2 = done.
    fn visit<N: Ord + Clone>(
        m: &N,
        g: &BTreeMap<N, BTreeSet<N>>,
        colour: &mut BTreeMap<N, u8>,
        stack: &mut Vec<N>,
    ) -> Option<Vec<N>> {
        colour.insert(m.clone(), 1);
        stack.push(m.clone());
        for d in g.get(m).into_iter().flatten() {
            match colour.get(d).copied().unwrap_or(0) {
                1 => {
                    let start = stack.iter().position(|s| s == d).unwrap_or(0);
                    let mut cycle = stack[start..].to_vec();
                    cycle.push(d.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(d, g, colour, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        colour.insert(m.clone(), 2);
        None
    }
    let mut colour = BTreeMap::new();
    for m in g.keys() {
        if colour.get(m).copied().unwrap_or(0) == 0
            && let Some(c) = visit(m, g, &mut colour, &mut Vec::new())
        {
            return Some(c.iter().map(&name).collect::<Vec<_>>().join(" -> "));
        }
    }
    None
}

fn crate_graph() -> Graph {
    Graph::new(&sources())
}

// ---------------------------------------------------------------- tests

#[test]
fn every_module_has_a_layer() {
    for module in crate_graph().top_level().keys() {
        assert!(
            layer(module).is_some(),
            "module `{module}` has no layer in this test"
        );
    }
}

#[test]
fn imports_go_down_the_layers() {
    for (module, deps) in crate_graph().top_level() {
        let l = layer(&module).unwrap_or(usize::MAX);
        for dep in deps {
            let d = layer(&dep).unwrap_or(usize::MAX);
            assert!(d <= l, "`{module}` (layer {l}) imports `{dep}` (layer {d})");
        }
    }
}

#[test]
fn there_is_no_import_circle_between_top_level_modules() {
    let g = crate_graph().top_level();
    if let Some(c) = circle(&g, String::clone) {
        panic!("import circle between top-level modules: {c}");
    }
}

#[test]
fn there_is_no_import_circle_between_files() {
    let g = crate_graph();
    if let Some(c) = circle(&g.edges, |m| show(m)) {
        panic!("import circle between the files of src/: {c}");
    }
}

/// A few files, as the crate's would be.
fn toy(files: &[(&str, &str)]) -> Graph {
    let files = files
        .iter()
        .map(|(m, text)| {
            let path: ModPath = m
                .split("::")
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect();
            (path, (*text).to_string())
        })
        .collect();
    Graph::new(&files)
}

fn deps(g: &Graph, m: &str) -> Vec<String> {
    let key: ModPath = m.split("::").map(str::to_string).collect();
    g.edges
        .get(&key)
        .into_iter()
        .flatten()
        .map(|d| show(d))
        .collect()
}

#[test]
fn the_parser_sees_imports() {
    let g = toy(&[
        ("", "pub mod a; pub mod m; pub use m::Thing;"),
        (
            "a",
            "use crate::{\n    episode::Episode,\n    rng::X,\n};\n// crate::eval\n\
             /* crate::record */ let s = \"crate::pcrb\";\n\
             let x = crate::batch::f(); let t: crate::Thing = y;",
        ),
        ("batch", ""),
        ("episode", ""),
        ("eval", ""),
        ("pcrb", ""),
        ("record", ""),
        ("rng", ""),
        (
            "m",
            "mod b; mod c; pub use b::Thing; pub use c::Other;\nfn f() -> Other { c::make() }",
        ),
        ("m::b", "pub struct Thing; fn g() { super::c::h(); }"),
        (
            "m::c",
            "use super::Thing;\n#[cfg(test)]\nmod tests { use super::*; use crate::a::Y; }\n\
             mod inner { use super::super::b::Z; }",
        ),
    ]);
    assert_eq!(deps(&g, "a"), ["batch", "episode", "m::b", "rng"]);
    // `pub use b::Thing` alone is no dependency of `m`; its code's `Other`
    // and `c::make` are.
    assert_eq!(deps(&g, "m"), ["m::c"]);
    // `super::Thing` is `m::b`'s (through the re-export), as is the inline
    // module's `super::super::b::Z`; unit tests (`crate::a`) do not count.
    assert_eq!(deps(&g, "m::c"), ["m::b"]);
    assert_eq!(deps(&g, "m::b"), ["m::c"]);
    let found = circle(&g.edges, |m| show(m));
    assert_eq!(found.as_deref(), Some("m::b -> m::c -> m::b"));
}

#[test]
fn an_item_of_a_parent_closes_a_circle() {
    // A child naming an item its `mod.rs` defines, while the `mod.rs` uses
    // the child: the circle the registry and `Method` once made.
    let g = toy(&[
        ("m", "pub mod r; pub struct Method; fn f() { r::helper(); }"),
        ("m::r", "use super::Method;"),
    ]);
    assert_eq!(
        circle(&g.edges, |m| show(m)).as_deref(),
        Some("m -> m::r -> m")
    );
    let g = toy(&[
        ("m", "pub mod p; pub mod r; pub use p::Method;"),
        ("m::p", "pub struct Method;"),
        ("m::r", "use super::Method;"),
    ]);
    assert_eq!(circle(&g.edges, |m| show(m)), None);
}
