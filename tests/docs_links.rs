//! The documentation resolves inside a clone of the repository.
//!
//! * Every relative Markdown link (`[text](path)`, `![alt](path)` and
//!   `[label]: path`) in `README.md`, `python/README.md`, `docs/*.md`,
//!   `docs/guide/*.md` and `weights/*.md` names an existing file or
//!   directory. A link is relative to the file that holds it and may not
//!   leave the repository; `#anchors` and `?queries` are stripped, and links
//!   with a scheme (`https:`, `mailto:`) and same-page anchors are not
//!   checked here.
//! * Every `#anchor` of such a link (same-page ones included) that points
//!   into a Markdown file is the GitHub slug of one of that file's headings.
//! * Every backticked repository path in those files (a code span whose
//!   first word starts with `docs/`, `weights/`, `configs/`, `examples/`,
//!   `crates/`, `scripts/` or `python/`) exists, relative to the repository
//!   root or to the file's own directory (`python/README.md` names
//!   `examples/…` inside `python/`). For a path with a placeholder or a
//!   glob (`<name>`, `*`, `{a,b}`) its fixed leading directory must exist.
//!   Fenced code blocks are not checked: their commands name output paths.
//! * None of those files, and no source, config or script of the workspace,
//!   cites the out-of-tree `shared` directory of the original set-up.
//! * Every "spec §N" citation (also `§N.M`, `§4(d)`, `§4d` and lists such as
//!   "§0, §4") anywhere in the workspace names a heading of `docs/spec.md`.
//! * The guide's index, `docs/guide/README.md`, links every heading the
//!   README had before the guide (`OLD_README_HEADINGS`), in its section
//!   "Where today's README sections went", to the chapter heading of the
//!   same title that holds it now; the README stays a front
//!   page (at most `README_MAX_LINES` lines), and every fenced code block of
//!   the README and the guide names its language.
//! * The book's table of contents, `docs/book/SUMMARY.md`, names every
//!   Markdown file of the repository exactly once, by its path from the
//!   repository root (`scripts/build-book.sh` builds the book from it and
//!   checks the links of the HTML it makes).
//!
//! Each failure lists every offending `file:line`.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::collections::{HashMap, HashSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The directory name the documentation must not cite, built so that this
/// file does not match a repository-wide search for it.
const OUT_OF_TREE: &str = concat!("shared", "/");

/// A code span whose first word starts with one of these is a repository path.
const PATH_PREFIXES: [&str; 7] = [
    "docs/",
    "weights/",
    "configs/",
    "examples/",
    "crates/",
    "scripts/",
    "python/",
];

/// Characters that make a path a pattern rather than a name.
const PATTERN_CHARS: [char; 10] = ['<', '>', '*', '{', '}', '?', '[', ']', '$', '…'];

/// Directories walked for sources and citations (besides the root's files).
const SOURCE_DIRS: [&str; 10] = [
    "crates", "src", "tests", "configs", "examples", "scripts", "python", "benches", "docs",
    "weights",
];

/// This file: its parser tests spell out citations on purpose.
const THIS_FILE: &str = "tests/docs_links.rs";

/// The guide: one Markdown chapter per task, and its index.
const GUIDE_DIR: &str = "docs/guide";

/// The guide's index (its table of contents).
const GUIDE_INDEX: &str = "docs/guide/README.md";

/// The most lines the README may have: it is the front page, the guide
/// holds the rest.
const README_MAX_LINES: usize = 320;

/// The section of the guide's index that says where the README's old
/// sections went.
const WHERE_WENT: &str = "Where today's README sections went";

/// Every `##` and `###` heading of the README before its sections moved
/// into the guide, by its exact title. The guide's index says where each
/// one went.
const OLD_README_HEADINGS: [&str; 27] = [
    "The two commands",
    "Results beside the paper",
    "bearing-nav mode: our own method leads",
    "Bayesian filters (beyond the paper)",
    "Sensor faults: who keeps the track",
    "Input noise (Table II)",
    "Fast target (the paper's Fig. 11)",
    "The LSTM estimator",
    "Firmware",
    "Performance",
    "`bn-cli eval`",
    "Methods: estimator × controller",
    "Every experiment of the paper: `bn-cli report`",
    "`bn-cli train`: the paper's on-policy training, on Burn",
    "Python: `pip install ./python`",
    "Replaying recorded bearings: `bn-cli replay`, `bn_sim.replay`",
    "Recordings for Foxglove: `bn-cli simulate`",
    "Viewing a recording in Foxglove",
    "Watching a run live in Foxglove: `simulate --live`",
    "Using the libraries",
    "Architecture",
    "Step order",
    "Determinism",
    "Reliability",
    "Readings of the paper, and departures",
    "Repository layout",
    "Licence",
];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// `path` relative to the repository root, with `/` separators.
fn rel(path: &Path) -> String {
    let r = path.strip_prefix(root()).unwrap_or(path);
    r.components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/")
}

fn markdown_in(dir: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = fs::read_dir(root().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "md"))
        .collect();
    files.sort();
    files
}

/// The documentation this test owns: the two READMEs, `docs/*.md`,
/// `docs/guide/*.md`, `weights/*.md`.
fn doc_files() -> Vec<PathBuf> {
    let mut files = vec![root().join("README.md"), root().join("python/README.md")];
    files.extend(markdown_in("docs"));
    files.extend(markdown_in(GUIDE_DIR));
    files.extend(markdown_in("weights"));
    files
}

/// Every workspace file with one of `exts`, sorted; build outputs, hidden
/// directories and Python caches are skipped.
fn workspace_files(exts: &[&str]) -> Vec<PathBuf> {
    fn walk(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
        let Ok(entries) = fs::read_dir(dir) else {
            return;
        };
        let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
        paths.sort();
        for p in paths {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if name.starts_with('.') || matches!(name, "target" | "__pycache__" | "node_modules") {
                continue;
            }
            if p.is_dir() {
                walk(&p, exts, out);
            } else if p
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| exts.contains(&e))
            {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    for name in ["README.md", "Cargo.toml", "clippy.toml"] {
        let p = root().join(name);
        if p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| exts.contains(&e))
        {
            out.push(p);
        }
    }
    for dir in SOURCE_DIRS {
        walk(&root().join(dir), exts, &mut out);
    }
    out
}

/// A file's text, or `None` if it vanished or is not UTF-8 (other work may
/// be editing the tree while the test runs).
fn read(path: &Path) -> Option<String> {
    fs::read_to_string(path).ok()
}

/// 1-based line of byte `offset`.
fn line_of(text: &str, offset: usize) -> usize {
    1 + text.as_bytes()[..offset]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// One link target or code span found in a Markdown file.
#[derive(Debug, PartialEq)]
struct Found {
    line: usize,
    text: String,
}

/// The links and code spans of a Markdown text, outside fenced code blocks.
#[derive(Debug, Default)]
struct Scan {
    links: Vec<Found>,
    code: Vec<Found>,
}

/// `text` with the lines of fenced code blocks (fences included) blanked,
/// so that byte offsets and line numbers stay those of `text`.
fn blank_fences(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut fence: Option<(char, usize)> = None;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        let marker = t.chars().next().filter(|c| *c == '`' || *c == '~');
        let run = marker.map_or(0, |m| t.chars().take_while(|c| *c == m).count());
        let blank = match fence {
            None if run >= 3 => {
                fence = marker.map(|m| (m, run));
                true
            }
            None => false,
            Some((m, n)) => {
                if marker == Some(m) && run >= n && t[run..].trim().is_empty() {
                    fence = None;
                }
                true
            }
        };
        if blank {
            let newline = line.ends_with('\n');
            out.extend(core::iter::repeat_n(' ', line.len() - usize::from(newline)));
            if newline {
                out.push('\n');
            }
        } else {
            out.push_str(line);
        }
    }
    out
}

/// Where the code span opened by `run` backticks before `from` closes: the
/// start of the next run of exactly `run` backticks, unless a blank line
/// (the end of the paragraph) comes first.
fn close_of_span(b: &[u8], from: usize, run: usize) -> Option<usize> {
    let mut j = from;
    while j < b.len() {
        match b[j] {
            b'\n' => {
                let rest = &b[j + 1..];
                let pad = rest
                    .iter()
                    .take_while(|c| **c == b' ' || **c == b'\t')
                    .count();
                if rest.get(pad).is_none_or(|c| *c == b'\n') {
                    return None;
                }
                j += 1;
            }
            b'`' => {
                let r = b[j..].iter().take_while(|c| **c == b'`').count();
                if r == run {
                    return Some(j);
                }
                j += r;
            }
            _ => j += 1,
        }
    }
    None
}

/// The target of the link whose `](` ends just before `s`: up to the
/// matching `)` or the first blank (a title may follow), or inside `<…>`.
fn link_target(s: &str) -> &str {
    if let Some(inner) = s.strip_prefix('<') {
        return inner.split('>').next().unwrap_or("");
    }
    let mut depth = 0usize;
    for (i, c) in s.char_indices() {
        match c {
            '(' => depth += 1,
            ')' if depth == 0 => return &s[..i],
            ')' => depth -= 1,
            c if c.is_whitespace() => return &s[..i],
            _ => {}
        }
    }
    s
}

fn scan_markdown(text: &str) -> Scan {
    let text = blank_fences(text);
    let b = text.as_bytes();
    let mut scan = Scan::default();
    // `prose` is `text` with every code span blanked (same byte offsets).
    let mut prose = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'`' {
            prose.push(b[i]);
            i += 1;
            continue;
        }
        let run = b[i..].iter().take_while(|c| **c == b'`').count();
        match close_of_span(b, i + run, run) {
            Some(end) => {
                let content = text[i + run..end].replace('\n', " ");
                scan.code.push(Found {
                    line: line_of(&text, i),
                    text: content.trim().to_owned(),
                });
                prose.extend(
                    b[i..end + run]
                        .iter()
                        .map(|c| if *c == b'\n' { b'\n' } else { b' ' }),
                );
                i = end + run;
            }
            None => {
                prose.extend_from_slice(&b[i..i + run]);
                i += run;
            }
        }
    }
    // Only ASCII bytes were replaced, by ASCII bytes: still UTF-8.
    let prose = String::from_utf8(prose).unwrap();
    for (at, _) in prose.match_indices("](") {
        scan.links.push(Found {
            line: line_of(&prose, at),
            text: link_target(&prose[at + 2..]).to_owned(),
        });
    }
    // Reference definitions `[label]: target` (not footnotes `[^1]:`).
    for (n, line) in prose.lines().enumerate() {
        let Some(rest) = line.trim_start().strip_prefix('[') else {
            continue;
        };
        let Some((label, target)) = rest.split_once("]:") else {
            continue;
        };
        if label.is_empty() || label.starts_with('^') || label.contains(['[', ']']) {
            continue;
        }
        if let Some(t) = target.split_whitespace().next() {
            scan.links.push(Found {
                line: n + 1,
                text: t.trim_start_matches('<').trim_end_matches('>').to_owned(),
            });
        }
    }
    scan
}

/// `%XX` escapes decoded (links to names with spaces).
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = b
            .get(i + 1..i + 3)
            .and_then(|h| core::str::from_utf8(h).ok())
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match (b[i], hex) {
            (b'%', Some(v)) => {
                out.push(v);
                i += 3;
            }
            (c, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// `target` joined to the repository-relative directory `base`, resolved
/// lexically; `None` if it climbs out of the repository.
fn resolve(base: &str, target: &str) -> Option<PathBuf> {
    let mut parts: Vec<&str> = base.split('/').filter(|p| !p.is_empty()).collect();
    for part in target.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                parts.pop()?;
            }
            p => parts.push(p),
        }
    }
    Some(root().join(parts.join("/")))
}

/// Whether `path` exists, and is a directory if `target` ends with `/`.
fn exists_as(path: &Path, target: &str) -> bool {
    if target.ends_with('/') {
        path.is_dir()
    } else {
        path.exists()
    }
}

/// The repository-relative directory holding `file`.
fn dir_of(file: &Path) -> String {
    let r = rel(file);
    r.rsplit_once('/')
        .map_or(String::new(), |(d, _)| d.to_owned())
}

/// Whether a link target starts with a URL scheme (`https:`, `mailto:`).
fn has_scheme(target: &str) -> bool {
    target.split_once(':').is_some_and(|(s, _)| {
        !s.is_empty()
            && s.starts_with(|c: char| c.is_ascii_alphabetic())
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
    })
}

/// Checks one link target of `file`; `Ok(true)` if it was checked and
/// resolves, `Ok(false)` if it is not a repository link.
fn check_link(file: &Path, target: &str) -> Result<bool, String> {
    let t = target.trim();
    if t.is_empty() {
        return Err("empty link target".into());
    }
    if t.starts_with('#') || has_scheme(t) {
        return Ok(false);
    }
    let path = percent_decode(t.split(['#', '?']).next().unwrap_or(""));
    if path.starts_with('/') {
        return Err("absolute path: write it relative to the file".into());
    }
    let Some(full) = resolve(&dir_of(file), &path) else {
        return Err("leaves the repository".into());
    };
    if exists_as(&full, &path) {
        Ok(true)
    } else {
        Err(format!("`{}` does not exist", rel(&full)))
    }
}

/// Checks one code span of `file`; `Ok(true)` if it is a repository path
/// that resolves, `Ok(false)` if it is not a repository path.
fn check_code_path(file: &Path, span: &str) -> Result<bool, String> {
    let Some(word) = span.split_whitespace().next() else {
        return Ok(false);
    };
    if !PATH_PREFIXES.iter().any(|p| word.starts_with(p)) {
        return Ok(false);
    }
    // `file.rs:283`, `file.rs::item` and `file.md#anchor` name the file.
    let word = word.split([':', '#']).next().unwrap_or(word);
    // A pattern: its fixed leading directory must exist.
    let (path, what) = match word.find(PATTERN_CHARS) {
        Some(at) => match word[..at].rfind('/') {
            Some(slash) => (&word[..=slash], "the leading directory of the pattern"),
            None => return Ok(false),
        },
        None => (word, "the path"),
    };
    let candidates = [resolve("", path), resolve(&dir_of(file), path)];
    if candidates.iter().flatten().any(|p| exists_as(p, path)) {
        Ok(true)
    } else {
        Err(format!(
            "{what} `{path}` exists neither in the repository root nor in `{}/`",
            dir_of(file)
        ))
    }
}

#[test]
fn markdown_links_and_repository_paths_resolve_inside_the_repository() {
    let files = doc_files();
    for owned in ["docs/spec.md", "docs/training.md", GUIDE_INDEX] {
        assert!(
            files.iter().any(|f| rel(f) == owned),
            "{owned} is missing: the specification and the guide must live in the repository"
        );
    }
    let mut broken = Vec::new();
    let (mut links, mut paths) = (0, 0);
    for file in &files {
        let text = fs::read_to_string(file)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", file.display()));
        let scan = scan_markdown(&text);
        for l in &scan.links {
            match check_link(file, &l.text) {
                Ok(checked) => links += usize::from(checked),
                Err(why) => broken.push(format!(
                    "{}:{}: link ({}): {why}",
                    rel(file),
                    l.line,
                    l.text
                )),
            }
        }
        for c in &scan.code {
            match check_code_path(file, &c.text) {
                Ok(checked) => paths += usize::from(checked),
                Err(why) => broken.push(format!(
                    "{}:{}: path `{}`: {why}",
                    rel(file),
                    c.line,
                    c.text
                )),
            }
        }
    }
    assert!(
        broken.is_empty(),
        "{} broken reference(s) in the documentation:\n{}",
        broken.len(),
        broken.join("\n")
    );
    // The scanner found something to check: it is not silently blind.
    assert!(
        links >= 10 && paths >= 10,
        "only {links} links and {paths} paths checked"
    );
}

/// The text of each ATX heading (`#` to `######`, indented at most three
/// spaces) of a Markdown text, outside fenced code blocks, without its
/// closing `#`s.
fn headings(text: &str) -> Vec<String> {
    blank_fences(text)
        .lines()
        .filter_map(|line| {
            let indent = line.len() - line.trim_start_matches(' ').len();
            let line = line.trim_start_matches(' ');
            let hashes = line.chars().take_while(|c| *c == '#').count();
            if indent > 3 || hashes == 0 || hashes > 6 {
                return None;
            }
            let rest = &line[hashes..];
            if !rest.is_empty() && !rest.starts_with([' ', '\t']) {
                return None;
            }
            let t = rest.trim();
            let open = t.trim_end_matches('#');
            let t = if open.is_empty() || open.ends_with([' ', '\t']) {
                open.trim_end()
            } else {
                t
            };
            Some(t.to_owned())
        })
        .collect()
}

/// `s` with every inline link `[text](target)` replaced by its text.
fn link_texts(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(open) = rest.find('[') {
        let Some(mid) = rest[open..].find("](").map(|m| open + m) else {
            break;
        };
        let Some(close) = rest[mid + 2..].find(')').map(|c| mid + 2 + c) else {
            break;
        };
        out.push_str(&rest[..open]);
        out.push_str(&rest[open + 1..mid]);
        rest = &rest[close + 1..];
    }
    out.push_str(rest);
    out
}

/// GitHub's anchor for a heading: its rendered text (code-span backticks
/// and link targets dropped) in lower case, without any character but
/// letters, digits, `_`, `-` and spaces, and each space turned into `-`.
fn slug(heading: &str) -> String {
    link_texts(heading)
        .replace('`', "")
        .chars()
        .flat_map(char::to_lowercase)
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '_' || c == '-' => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors GitHub gives the headings of a Markdown text: each one's
/// slug, with `-1`, `-2`, … appended to repeats.
fn anchors(text: &str) -> HashSet<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut out = HashSet::new();
    for heading in headings(text) {
        let base = slug(&heading);
        let n = seen.entry(base.clone()).or_insert(0);
        out.insert(if *n == 0 { base } else { format!("{base}-{n}") });
        *n += 1;
    }
    out
}

/// Each fenced code block's opening line (1-based) and info string.
fn fence_openings(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fence: Option<(char, usize)> = None;
    for (n, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let marker = t.chars().next().filter(|c| *c == '`' || *c == '~');
        let run = marker.map_or(0, |m| t.chars().take_while(|c| *c == m).count());
        match fence {
            None if run >= 3 => {
                fence = marker.map(|m| (m, run));
                out.push((n + 1, t[run..].trim().to_owned()));
            }
            Some((m, k)) if marker == Some(m) && run >= k && t[run..].trim().is_empty() => {
                fence = None;
            }
            None | Some(_) => {}
        }
    }
    out
}

#[test]
fn markdown_anchors_name_headings_of_their_files() {
    let mut broken = Vec::new();
    let mut checked = 0;
    for file in doc_files() {
        let Some(text) = read(&file) else { continue };
        for l in &scan_markdown(&text).links {
            let t = l.text.trim();
            let Some((path, anchor)) = t.split_once('#') else {
                continue;
            };
            if has_scheme(t) {
                continue;
            }
            let path = percent_decode(path.split('?').next().unwrap_or(""));
            let target = if path.is_empty() {
                Some(file.clone())
            } else {
                resolve(&dir_of(&file), &path)
            };
            // A missing file is the link test's to report.
            let Some(target) = target.filter(|p| p.extension().is_some_and(|e| e == "md")) else {
                continue;
            };
            let Some(target_text) = read(&target) else {
                continue;
            };
            checked += 1;
            let anchor = percent_decode(anchor);
            if !anchors(&target_text).contains(&anchor) {
                broken.push(format!(
                    "{}:{}: link ({t}): `{}` has no heading with the anchor #{anchor}",
                    rel(&file),
                    l.line,
                    rel(&target)
                ));
            }
        }
    }
    assert!(
        broken.is_empty(),
        "{} link(s) to an anchor that no heading has (anchors are GitHub's: lower case, \
         punctuation dropped, spaces as `-`):\n{}",
        broken.len(),
        broken.join("\n")
    );
    assert!(checked >= 20, "only {checked} anchors checked");
}

#[test]
fn guide_index_says_where_every_old_readme_heading_went() {
    let index = fs::read_to_string(root().join(GUIDE_INDEX))
        .unwrap_or_else(|e| panic!("cannot read {GUIDE_INDEX}: {e}"));
    let index = blank_fences(&index);
    let heading = format!("## {WHERE_WENT}\n");
    let start = index
        .find(&heading)
        .unwrap_or_else(|| panic!("{GUIDE_INDEX} has no section `{}`", heading.trim()));
    let section = &index[start + heading.len()..];
    let index = section.find("\n## ").map_or(section, |end| &section[..end]);
    let mut problems = Vec::new();
    for title in OLD_README_HEADINGS {
        let needle = format!("[{title}](");
        let Some(at) = index.find(&needle) else {
            problems.push(format!("`{title}`: no link `{needle}…)`"));
            continue;
        };
        let target = link_target(&index[at + needle.len()..]);
        let Some((path, anchor)) = target.split_once('#') else {
            problems.push(format!("`{title}`: the link ({target}) names no anchor"));
            continue;
        };
        let Some(text) = resolve(GUIDE_DIR, path).and_then(|p| read(&p)) else {
            problems.push(format!(
                "`{title}`: the link ({target}) names no readable file"
            ));
            continue;
        };
        if !headings(&text).iter().any(|h| h == title) {
            problems.push(format!(
                "`{title}`: the link ({target}) leads to a file with no heading of that title"
            ));
        }
        if anchor != slug(title) {
            problems.push(format!(
                "`{title}`: the link's anchor is #{anchor}, the heading's #{}",
                slug(title)
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "{GUIDE_INDEX} must link each old README heading to the chapter heading that holds it \
         now ({} problem(s)):\n{}",
        problems.len(),
        problems.join("\n")
    );
}

/// The book's table of contents (mdBook); its links are relative to the
/// repository root (`scripts/build-book.sh` stages the repository as the
/// book's source and puts this file at its top).
const BOOK_SUMMARY: &str = "docs/book/SUMMARY.md";

#[test]
fn the_book_summary_names_every_markdown_file_once() {
    let text = fs::read_to_string(root().join(BOOK_SUMMARY)).unwrap();
    let scan = scan_markdown(&text);
    let mut listed: HashMap<String, usize> = HashMap::new();
    let mut problems = Vec::new();
    for l in &scan.links {
        let target = l.text.trim();
        if has_scheme(target) || target.contains('#') {
            problems.push(format!(
                "{BOOK_SUMMARY}:{}: `{target}`: a chapter is a repository file, without anchor or scheme",
                l.line
            ));
            continue;
        }
        match resolve("", target) {
            Some(full) if full.is_file() && target.ends_with(".md") => {
                *listed.entry(rel(&full)).or_default() += 1;
            }
            _ => problems.push(format!(
                "{BOOK_SUMMARY}:{}: `{target}` is not a Markdown file of the repository (links here are relative to its root)",
                l.line
            )),
        }
    }
    let mut markdown: Vec<String> = workspace_files(&["md"]).iter().map(|f| rel(f)).collect();
    markdown.extend(markdown_in("fuzz").iter().map(|f| rel(f)));
    markdown.retain(|f| f != BOOK_SUMMARY);
    for file in &markdown {
        match listed.get(file) {
            None => problems.push(format!(
                "{file} is not in {BOOK_SUMMARY}: the book would render a link to it as a missing page"
            )),
            Some(n) if *n > 1 => problems.push(format!("{file} is listed {n} times in {BOOK_SUMMARY}")),
            Some(_) => {}
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert!(
        listed.len() >= 30 && listed.contains_key("README.md") && listed.contains_key(GUIDE_INDEX),
        "the summary lists only {} files",
        listed.len()
    );
}

#[test]
fn the_readme_is_a_front_page() {
    let readme = fs::read_to_string(root().join("README.md")).unwrap();
    let lines = readme.lines().count();
    assert!(
        lines <= README_MAX_LINES,
        "README.md has {lines} lines, more than {README_MAX_LINES}: move the detail into a \
         chapter of {GUIDE_DIR}/ and link it"
    );
}

#[test]
fn readme_and_guide_code_blocks_name_their_language() {
    let mut files = vec![root().join("README.md")];
    files.extend(markdown_in(GUIDE_DIR));
    assert!(files.len() >= 10, "the guide's chapters are missing");
    let mut bare = Vec::new();
    for file in &files {
        let text = fs::read_to_string(file).unwrap();
        for (line, info) in fence_openings(&text) {
            if info.is_empty() {
                bare.push(format!("{}:{line}", rel(file)));
            }
        }
    }
    assert!(
        bare.is_empty(),
        "fenced code blocks without a language (rustdoc would compile them as Rust; use \
         `text` for output):\n{}",
        bare.join("\n")
    );
}

#[test]
fn documentation_does_not_cite_the_out_of_tree_directory() {
    let mut hits = Vec::new();
    for file in doc_files() {
        let text = fs::read_to_string(&file).unwrap();
        for (n, line) in text.lines().enumerate() {
            if line.contains(OUT_OF_TREE) {
                hits.push(format!("{}:{}: {}", rel(&file), n + 1, line.trim()));
            }
        }
    }
    assert!(
        hits.is_empty(),
        "{} line(s) cite `{OUT_OF_TREE}`, which a clone does not have (cite docs/spec.md or \
         docs/training.md instead):\n{}",
        hits.len(),
        hits.join("\n")
    );
}

#[test]
fn sources_configs_and_scripts_do_not_cite_the_out_of_tree_directory() {
    let docs: HashSet<String> = doc_files().iter().map(|f| rel(f)).collect();
    let mut hits = Vec::new();
    for file in workspace_files(&["rs", "toml", "py", "pyi", "sh", "md"]) {
        if docs.contains(&rel(&file)) {
            continue; // checked by the test above
        }
        let Some(text) = read(&file) else { continue };
        for (n, line) in text.lines().enumerate() {
            if line.contains(OUT_OF_TREE) {
                hits.push(format!("{}:{}: {}", rel(&file), n + 1, line.trim()));
            }
        }
    }
    assert!(
        hits.is_empty(),
        "{} line(s) cite `{OUT_OF_TREE}`, which a clone does not have (cite docs/spec.md or \
         docs/training.md instead):\n{}",
        hits.len(),
        hits.join("\n")
    );
}

/// Characters allowed between "spec" and "§", or around a list separator:
/// blanks, line continuations and comment markers (`\`, `///`, `//!`, `#`).
fn is_filler(c: char) -> bool {
    c.is_whitespace() || matches!(c, '\\' | '/' | '!' | '#' | '*')
}

/// A section number at the start of `s` (just after `§`): `4`, `4.1`,
/// `4(d)` or `4d` (read as `4(d)`). Returns it and the rest of `s`.
fn parse_section(s: &str) -> Option<(String, &str)> {
    let digits = |t: &str| t.chars().take_while(char::is_ascii_digit).count();
    let n = digits(s);
    if n == 0 {
        return None;
    }
    let mut id = s[..n].to_owned();
    let mut rest = &s[n..];
    while let Some(after) = rest.strip_prefix('.') {
        let m = digits(after);
        if m == 0 {
            break;
        }
        id.push('.');
        id.push_str(&after[..m]);
        rest = &after[m..];
    }
    let mut chars = rest.chars();
    match (chars.next(), chars.next(), chars.next()) {
        (Some('('), Some(c), Some(')')) if c.is_ascii_lowercase() => {
            id.push_str(&format!("({c})"));
            rest = &rest[3..];
        }
        (Some(c), next, _)
            if c.is_ascii_lowercase() && !next.is_some_and(|n| n.is_alphanumeric() || n == '_') =>
        {
            id.push_str(&format!("({c})"));
            rest = &rest[1..];
        }
        _ => {}
    }
    Some((id, rest))
}

/// Every "spec §…" citation in `text`, with its line: the first section
/// after "spec" and any that follow in a list (`, §`, `and §`, `–§`).
fn spec_citations(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (at, _) in text.match_indices("spec") {
        let word_start = !text[..at]
            .chars()
            .next_back()
            .is_some_and(|c| c.is_alphanumeric() || c == '_');
        if !word_start {
            continue;
        }
        let mut s = text[at + 4..].trim_start_matches(is_filler);
        while let Some(after) = s.strip_prefix('§') {
            let Some((id, rest)) = parse_section(after) else {
                break;
            };
            out.push((line_of(text, text.len() - after.len()), id));
            let r = rest.trim_start_matches(is_filler);
            let r = r
                .strip_prefix(',')
                .or_else(|| r.strip_prefix('–'))
                .or_else(|| r.strip_prefix('-'))
                .or_else(|| r.strip_prefix('&'))
                .or_else(|| r.strip_prefix("and"))
                .unwrap_or(r)
                .trim_start_matches(is_filler);
            let r = r
                .strip_prefix("and")
                .unwrap_or(r)
                .trim_start_matches(is_filler);
            s = if r.len() == rest.len() { "" } else { r };
        }
    }
    out
}

/// The section numbers of `docs/spec.md`'s headings.
fn spec_sections() -> HashSet<String> {
    let spec = fs::read_to_string(root().join("docs/spec.md")).unwrap();
    let mut sections = HashSet::new();
    for line in spec.lines().filter(|l| l.starts_with('#')) {
        for (at, _) in line.match_indices('§') {
            if let Some((id, _)) = parse_section(&line[at + '§'.len_utf8()..]) {
                sections.insert(id);
            }
        }
    }
    sections
}

#[test]
fn spec_citations_name_sections_of_docs_spec_md() {
    let sections = spec_sections();
    let missing: Vec<String> = (0..=7)
        .map(|n| n.to_string())
        .filter(|n| !sections.contains(n))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/spec.md lacks the headings §{missing:?}"
    );

    let mut unknown = Vec::new();
    let mut cited = 0;
    for file in workspace_files(&["rs", "toml", "py", "pyi", "sh", "md"]) {
        if rel(&file) == THIS_FILE {
            continue;
        }
        let Some(text) = read(&file) else { continue };
        for (line, id) in spec_citations(&text) {
            cited += 1;
            if !sections.contains(&id) {
                unknown.push(format!("{}:{line}: spec §{id}", rel(&file)));
            }
        }
    }
    assert!(
        unknown.is_empty(),
        "{} citation(s) of sections docs/spec.md does not have (its headings: {:?}):\n{}",
        unknown.len(),
        {
            let mut s: Vec<_> = sections.iter().collect();
            s.sort();
            s
        },
        unknown.join("\n")
    );
    assert!(cited >= 10, "only {cited} spec citations found");
}

#[test]
fn the_scanners_see_links_spans_and_citations_and_skip_code() {
    let md = "See [the spec](docs/spec.md#sec) and ![fig](a(b).png \"t\").\n\
              A span `configs/x.toml` and one over\n\
              two lines: `weights/\n\
              y.md`; literal ` tick.\n\
              \n\
              ```sh\n\
              cat [no](link.md) `crates/none`\n\
              ```\n\
              [ref]: <../up.md>\n\
              [^1]: a footnote\n\
              ``a `b` c``\n";
    let scan = scan_markdown(md);
    let found = |v: &[Found]| {
        v.iter()
            .map(|f| (f.line, f.text.clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        found(&scan.links),
        [
            (1, "docs/spec.md#sec".to_owned()),
            (1, "a(b).png".to_owned()),
            (9, "../up.md".to_owned()),
        ]
    );
    assert_eq!(
        found(&scan.code),
        [
            (2, "configs/x.toml".to_owned()),
            (3, "weights/ y.md".to_owned()),
            (11, "a `b` c".to_owned()),
        ]
    );

    let readme = root().join("README.md");
    assert_eq!(check_link(&readme, "https://example.org/x"), Ok(false));
    assert_eq!(check_link(&readme, "#firmware"), Ok(false));
    assert_eq!(check_link(&readme, "docs/spec.md#anchor"), Ok(true));
    assert!(check_link(&readme, "../outside.md").is_err());
    assert!(check_link(&readme, "/etc/passwd").is_err());
    assert!(check_link(&readme, "docs/nope.md").is_err());
    assert!(
        check_link(
            &root().join("weights/lstm-h64.md"),
            "../configs/lstm-h64.toml"
        )
        .unwrap()
    );
    assert_eq!(check_code_path(&readme, "cargo test"), Ok(false));
    assert_eq!(check_code_path(&readme, "docs/spec.md:12"), Ok(true));
    assert_eq!(
        check_code_path(&readme, "configs/eval/<name>.toml"),
        Ok(true)
    );
    assert!(check_code_path(&readme, "configs/nope/*.toml").is_err());
    assert!(check_code_path(&readme, "docs/").unwrap());
    assert!(check_code_path(&readme, "docs/spec.md/").is_err());

    let rs = "/// order of spec §6.\n// (spec §0, §4) and spec §4d; spec\n/// §4(c)\n\
              // spec §2 and §11.6; TrajectorySpec §9; spec §x";
    assert_eq!(
        spec_citations(rs),
        [
            (1, "6".to_owned()),
            (2, "0".to_owned()),
            (2, "4".to_owned()),
            (2, "4(d)".to_owned()),
            (3, "4(c)".to_owned()),
            (4, "2".to_owned()),
            (4, "11.6".to_owned()),
        ]
    );
}

#[test]
fn the_heading_slug_and_fence_scanners() {
    let md = "# Title #\n\
              ## Methods: estimator × controller\n\
              ```sh runnable\n\
              # a comment, not a heading\n\
              ```\n\
              ### `bn-cli eval`\n\
              #not a heading\n\
              \x20\x20## Replaying: `bn-cli replay`, `bn_sim.replay`\n\
              ## See [the spec](docs/spec.md)\n\
              ## Step order\n\
              ## Step order\n\
              ~~~\n\
              ~~~\n";
    assert_eq!(
        headings(md),
        [
            "Title",
            "Methods: estimator × controller",
            "`bn-cli eval`",
            "Replaying: `bn-cli replay`, `bn_sim.replay`",
            "See [the spec](docs/spec.md)",
            "Step order",
            "Step order",
        ]
    );
    let mut a: Vec<String> = anchors(md).into_iter().collect();
    a.sort();
    assert_eq!(
        a,
        [
            "bn-cli-eval",
            "methods-estimator--controller",
            "replaying-bn-cli-replay-bn_simreplay",
            "see-the-spec",
            "step-order",
            "step-order-1",
            "title",
        ]
    );
    assert_eq!(
        slug("Fast target (the paper's Fig. 11)"),
        "fast-target-the-papers-fig-11"
    );
    assert_eq!(
        slug("Python: `pip install ./python`"),
        "python-pip-install-python"
    );
    assert_eq!(
        fence_openings(md),
        [(3, "sh runnable".to_owned()), (12, String::new())]
    );
}
