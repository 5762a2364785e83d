//! Publishing a report by swapping whole directories (the protocol is in
//! the [module documentation of `report`](super)): the paths it uses next to
//! `DIR`, the lock, the clean-up after a killed run, the check that `DIR` is
//! a report that may be replaced, the staging directory and the swap.

use std::ffi::{OsStr, OsString};
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

use super::manifest::{MANIFEST, Manifest, list_files};

/// The kinds of directory a run makes next to `DIR`, as in
/// `.<name>.bn-report-<kind>-<pid>`.
const STAGE: &str = "stage";
const OLD: &str = "old";
const TRASH: &str = "trash";

/// Where a report goes: `DIR` = `parent/name`, and its siblings.
#[derive(Debug, Clone)]
pub struct Target {
    /// `DIR` as the user named it (links resolved).
    pub dir: PathBuf,
    /// Its parent directory, where the staging and old directories go.
    parent: PathBuf,
    /// Its file name.
    name: OsString,
}

/// What `DIR` holds before a run replaces it.
#[derive(Debug)]
pub enum Existing {
    /// Nothing: the report is new.
    Absent,
    /// An empty directory.
    Empty,
    /// A report whose manifest reads back, and no file it does not list.
    Report(Box<Manifest>),
    /// A report without a usable manifest (an older version's, with its
    /// `data/index.json`, or one whose manifest is damaged): it may be
    /// replaced, nothing in it is reused.
    Unverified(String),
}

/// `DIR`'s parent, locked against another report writing beside it; the
/// lock goes with the value (and with the process, however it ends).
#[derive(Debug)]
pub struct Lock {
    _file: Option<fs::File>,
}

/// The staging directory of this run; removed when dropped unless
/// published.
#[derive(Debug)]
pub struct Staging {
    path: PathBuf,
    published: bool,
}

impl Staging {
    /// Its path.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.published {
            let _ = fs::remove_dir_all(&self.path);
        }
    }
}

/// Removes a leftover, directory or not.
fn remove(path: &Path) -> Result<()> {
    let is_dir = fs::symlink_metadata(path).is_ok_and(|m| m.is_dir());
    if is_dir {
        fs::remove_dir_all(path)
    } else {
        fs::remove_file(path)
    }
    .with_context(|| format!("cannot remove `{}`", path.display()))
}

/// The first few of `files`, for a message.
fn shown(files: &[String]) -> String {
    const MAX: usize = 8;
    let mut out: Vec<String> = files.iter().take(MAX).map(|f| format!("`{f}`")).collect();
    if files.len() > MAX {
        out.push(format!("and {} more", files.len() - MAX));
    }
    out.join(", ")
}

impl Target {
    /// The target for `--out`; fails if it exists and is not a directory.
    pub fn new(out: &Path) -> Result<Self> {
        let mut dir = out.to_path_buf();
        if let Ok(meta) = fs::symlink_metadata(out) {
            if meta.file_type().is_symlink() {
                // Replace the directory the link names, not the link.
                dir = fs::canonicalize(out)
                    .with_context(|| format!("cannot resolve --out `{}`", out.display()))?;
            }
            if !dir.is_dir() {
                bail!("--out `{}` exists and is not a directory", out.display());
            }
        }
        let (parent, name) = match (dir.parent(), dir.file_name()) {
            (Some(parent), Some(name)) => (parent.to_path_buf(), name.to_os_string()),
            // `.`, `..`, `x/..`: the directory they name.
            _ => {
                let abs = fs::canonicalize(&dir)
                    .with_context(|| format!("cannot resolve --out `{}`", out.display()))?;
                match (abs.parent(), abs.file_name()) {
                    (Some(parent), Some(name)) => (parent.to_path_buf(), name.to_os_string()),
                    _ => bail!(
                        "--out `{}` cannot be replaced: choose a subdirectory",
                        out.display()
                    ),
                }
            }
        };
        let parent = if parent.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            parent
        };
        let dir = parent.join(&name);
        Ok(Self { dir, parent, name })
    }

    /// `.<name>.bn-report-`, the prefix of every directory a run makes
    /// beside `DIR`.
    fn prefix(&self) -> OsString {
        let mut p = OsString::from(".");
        p.push(&self.name);
        p.push(".bn-report-");
        p
    }

    /// `parent/.<name>.bn-report-<kind>-<pid>`.
    fn sibling(&self, kind: &str, pid: u32) -> PathBuf {
        let mut name = self.prefix();
        name.push(format!("{kind}-{pid}"));
        self.parent.join(name)
    }

    /// The kind of a sibling that a run made (`stage`, `old` or `trash`),
    /// if `name` is one: exactly the prefix, a kind, `-` and digits.
    fn kind_of(&self, name: &OsStr) -> Option<&'static str> {
        let prefix = self.prefix();
        let rest = name
            .as_encoded_bytes()
            .strip_prefix(prefix.as_encoded_bytes())?;
        [STAGE, OLD, TRASH].into_iter().find(|kind| {
            rest.strip_prefix(kind.as_bytes())
                .and_then(|r| r.strip_prefix(b"-"))
                .is_some_and(|pid| !pid.is_empty() && pid.iter().all(u8::is_ascii_digit))
        })
    }

    /// Creates the parent directory and locks it until the value is
    /// dropped, waiting for another `bn-cli report` that holds it. Where
    /// directories cannot be locked (not Unix, or a file system without
    /// locks), it warns and goes on unlocked.
    pub fn lock(&self) -> Result<Lock> {
        fs::create_dir_all(&self.parent)
            .with_context(|| format!("cannot create `{}`", self.parent.display()))?;
        #[cfg(unix)]
        {
            let file = fs::File::open(&self.parent)
                .with_context(|| format!("cannot open `{}`", self.parent.display()))?;
            let locked = match file.try_lock() {
                Ok(()) => Ok(()),
                Err(fs::TryLockError::WouldBlock) => {
                    eprintln!(
                        "waiting for the other `bn-cli report` that writes in `{}`",
                        self.parent.display()
                    );
                    file.lock()
                }
                Err(fs::TryLockError::Error(e)) => Err(e),
            };
            match locked {
                Ok(()) => Ok(Lock { _file: Some(file) }),
                Err(e) => {
                    eprintln!(
                        "warning: cannot lock `{}` ({e}); make sure no other `bn-cli report` \
                         writes there at the same time",
                        self.parent.display()
                    );
                    Ok(Lock { _file: None })
                }
            }
        }
        #[cfg(not(unix))]
        {
            Ok(Lock { _file: None })
        }
    }

    /// The directories that runs made beside `DIR`, by kind, sorted.
    fn leftovers(&self) -> Result<Vec<(&'static str, PathBuf)>> {
        let mut found = Vec::new();
        let entries = fs::read_dir(&self.parent)
            .with_context(|| format!("cannot read `{}`", self.parent.display()))?;
        for entry in entries {
            let entry =
                entry.with_context(|| format!("cannot read `{}`", self.parent.display()))?;
            if let Some(kind) = self.kind_of(&entry.file_name()) {
                found.push((kind, entry.path()));
            }
        }
        found.sort();
        Ok(found)
    }

    /// Cleans up after runs that were killed (call it locked): if `DIR` is
    /// missing and an old report is there (killed between moving `DIR`
    /// aside and moving the new report in), the old report goes back to
    /// `DIR`; every other staging, old and trash directory is removed.
    pub fn recover(&self) -> Result<()> {
        let mut leftovers = self.leftovers()?;
        if fs::symlink_metadata(&self.dir).is_err() {
            let olds: Vec<usize> = (0..leftovers.len())
                .filter(|&i| leftovers[i].0 == OLD)
                .collect();
            let pick = olds
                .iter()
                .copied()
                .find(|&i| Manifest::read(&leftovers[i].1).is_ok())
                .or_else(|| olds.first().copied());
            if let Some(i) = pick {
                let (_, old) = leftovers.remove(i);
                fs::rename(&old, &self.dir).with_context(|| {
                    format!(
                        "cannot restore `{}` from `{}`",
                        self.dir.display(),
                        old.display()
                    )
                })?;
                eprintln!(
                    "restored `{}` from `{}`, which a killed `bn-cli report` left",
                    self.dir.display(),
                    old.display()
                );
            }
        }
        for (_, path) in leftovers {
            remove(&path)?;
            eprintln!(
                "removed `{}`, which a killed `bn-cli report` left",
                path.display()
            );
        }
        Ok(())
    }

    /// What `DIR` holds, if a report may replace it: nothing, an empty
    /// directory or a report (its manifest lists every file in it, or, with
    /// no usable manifest, it is laid out as a report). Anything else (a
    /// directory that is not a report, or a report with files it did not
    /// write) is refused, since the whole of `DIR` is replaced.
    pub fn existing(&self) -> Result<Existing> {
        let dir = &self.dir;
        if fs::symlink_metadata(dir).is_err() {
            return Ok(Existing::Absent);
        }
        let empty = fs::read_dir(dir)
            .with_context(|| format!("cannot read `{}`", dir.display()))?
            .next()
            .is_none();
        if empty {
            return Ok(Existing::Empty);
        }
        match Manifest::read(dir) {
            Ok(manifest) => {
                let unlisted = manifest.unlisted(dir)?;
                if !unlisted.is_empty() {
                    bail!(
                        "`{}` holds files that are not part of its report: {}. A report replaces \
                         its directory as a whole: move them out of it, or choose another --out",
                        dir.display(),
                        shown(&unlisted)
                    );
                }
                Ok(Existing::Report(Box::new(manifest)))
            }
            Err(why) => {
                if report_layout(dir)? {
                    return Ok(Existing::Unverified(why));
                }
                bail!(
                    "`{}` is not empty and is not a bn-cli report (it has no valid {MANIFEST}): it \
                     holds {}. A report replaces its directory as a whole, so it will not write \
                     there: choose a new or empty directory for --out",
                    dir.display(),
                    shown(&list_files(dir)?)
                )
            }
        }
    }

    /// A new, empty staging directory beside `DIR`, removed again unless
    /// it is published.
    pub fn stage(&self) -> Result<Staging> {
        let path = self.sibling(STAGE, std::process::id());
        if fs::symlink_metadata(&path).is_ok() {
            remove(&path)?;
        }
        fs::create_dir(&path)
            .with_context(|| format!("cannot create the staging directory `{}`", path.display()))?;
        Ok(Staging {
            path,
            published: false,
        })
    }

    /// Publishes `stage` as `DIR`: `DIR` (if any) moves to the old
    /// directory, the staging directory moves to `DIR`, the old directory
    /// moves to the trash directory and is removed. If the second move
    /// fails, the old report moves back.
    pub fn swap(&self, mut stage: Staging) -> Result<()> {
        let pid = std::process::id();
        let old = self.sibling(OLD, pid);
        let had_old = fs::symlink_metadata(&self.dir).is_ok();
        if had_old {
            fs::rename(&self.dir, &old).with_context(|| {
                format!(
                    "cannot move `{}` aside to `{}`",
                    self.dir.display(),
                    old.display()
                )
            })?;
        }
        if let Err(e) = fs::rename(&stage.path, &self.dir) {
            let e = anyhow!(e).context(format!(
                "cannot move the new report `{}` to `{}`",
                stage.path.display(),
                self.dir.display()
            ));
            if had_old && let Err(back) = fs::rename(&old, &self.dir) {
                return Err(e.context(format!(
                    "and cannot move the old report back ({back}): it is in `{}`, and the next \
                     `bn-cli report --out {}` restores it",
                    old.display(),
                    self.dir.display()
                )));
            }
            return Err(e);
        }
        stage.published = true;
        if had_old {
            let trash = self.sibling(TRASH, pid);
            if let Err(e) = fs::rename(&old, &trash).and_then(|()| fs::remove_dir_all(&trash)) {
                eprintln!(
                    "warning: cannot remove the old report `{}` ({e}); the next `bn-cli report` \
                     into `{}` removes it",
                    old.display(),
                    self.dir.display()
                );
            }
        }
        Ok(())
    }
}

/// Whether `dir` is laid out as a report that has no usable manifest: a
/// `report.md`, and a `manifest.json` or the `data/index.json` of reports
/// before manifests; nothing else at the top but `data/` (JSON),
/// `figures/` (PNG, SVG), `mcap/` (MCAP) and the `.bn-report-*` staging
/// directories that killed runs of those versions left inside.
fn report_layout(dir: &Path) -> Result<bool> {
    if !dir.join("report.md").is_file()
        || !(dir.join(MANIFEST).is_file() || dir.join("data/index.json").is_file())
    {
        return Ok(false);
    }
    let flat = |sub: &str, extensions: &[&str]| -> Result<bool> {
        let path = dir.join(sub);
        for entry in
            fs::read_dir(&path).with_context(|| format!("cannot read `{}`", path.display()))?
        {
            let entry = entry?;
            let name = PathBuf::from(entry.file_name());
            let ok = entry.file_type()?.is_file()
                && name
                    .extension()
                    .and_then(OsStr::to_str)
                    .is_some_and(|e| extensions.contains(&e));
            if !ok {
                return Ok(false);
            }
        }
        Ok(true)
    };
    for entry in fs::read_dir(dir).with_context(|| format!("cannot read `{}`", dir.display()))? {
        let entry = entry?;
        let is_dir = entry.file_type()?.is_dir();
        let name = entry.file_name();
        let ok = match name.to_str() {
            Some("report.md" | "manifest.json") => !is_dir,
            Some("data") => is_dir && flat("data", &["json"])?,
            Some("figures") => is_dir && flat("figures", &["png", "svg"])?,
            Some("mcap") => is_dir && flat("mcap", &["mcap"])?,
            Some(other) => is_dir && other.starts_with(".bn-report-"),
            None => false,
        };
        if !ok {
            return Ok(false);
        }
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::collections::BTreeMap;
    use bn_sim::experiments::Size;

    fn put(dir: &Path, rel: &str, bytes: &[u8]) {
        let path = dir.join(rel);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(path, bytes).unwrap();
    }

    /// A small report with its manifest in `dir`.
    fn report(dir: &Path, text: &str) {
        put(dir, "report.md", text.as_bytes());
        put(dir, "data/a.json", b"{}");
        Manifest::of_dir(dir, 0, Size::QUICK, BTreeMap::new())
            .unwrap()
            .write(dir)
            .unwrap();
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn targets_name_their_parent_and_siblings() {
        let t = Target::new(Path::new("report/")).unwrap();
        assert_eq!(t.parent, Path::new("."));
        assert_eq!(t.dir, Path::new("./report"));
        assert_eq!(
            t.sibling(STAGE, 12),
            Path::new("./.report.bn-report-stage-12")
        );
        let t = Target::new(Path::new("/tmp/x/r")).unwrap();
        assert_eq!(t.sibling(OLD, 7), Path::new("/tmp/x/.r.bn-report-old-7"));
        assert_eq!(t.kind_of(OsStr::new(".r.bn-report-old-7")), Some(OLD));
        assert_eq!(t.kind_of(OsStr::new(".r.bn-report-trash-70")), Some(TRASH));
        for other in [
            "r.old-7",
            ".r.bn-report-old-",
            ".r.bn-report-old-7x",
            ".rr.bn-report-old-7",
            ".r.bn-report-backup-7",
            ".bn-report-stage-7",
        ] {
            assert_eq!(t.kind_of(OsStr::new(other)), None, "{other}");
        }
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("f");
        fs::write(&file, "x").unwrap();
        let err = Target::new(&file).unwrap_err().to_string();
        assert!(err.contains("not a directory"), "{err}");
    }

    #[test]
    fn recovery_restores_the_old_report_when_dir_is_missing() {
        let tmp = tempfile::tempdir().unwrap();
        let t = Target::new(&tmp.path().join("report")).unwrap();
        report(&t.sibling(OLD, 41), "old");
        put(&t.sibling(STAGE, 41), "report.md", b"half");
        // Not ours: left alone.
        put(tmp.path(), "report.old-2024/notes.txt", b"mine");
        put(tmp.path(), ".other.bn-report-stage-3/x", b"theirs");
        t.recover().unwrap();
        assert_eq!(
            names(tmp.path()),
            [".other.bn-report-stage-3", "report", "report.old-2024"]
        );
        assert_eq!(fs::read_to_string(t.dir.join("report.md")).unwrap(), "old");
        match t.existing().unwrap() {
            Existing::Report(m) => assert!(m.problems(&t.dir).unwrap().is_empty()),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn recovery_removes_the_old_report_after_the_swap() {
        let tmp = tempfile::tempdir().unwrap();
        let t = Target::new(&tmp.path().join("report")).unwrap();
        report(&t.dir, "new");
        report(&t.sibling(OLD, 41), "old");
        put(&t.sibling(TRASH, 40), "data/a.json", b"{");
        put(&t.sibling(STAGE, 42), "report.md", b"half");
        t.recover().unwrap();
        assert_eq!(names(tmp.path()), ["report"]);
        assert_eq!(fs::read_to_string(t.dir.join("report.md")).unwrap(), "new");
    }

    #[test]
    fn only_reports_and_empty_directories_may_be_replaced() {
        let tmp = tempfile::tempdir().unwrap();
        let t = Target::new(&tmp.path().join("report")).unwrap();
        assert!(matches!(t.existing().unwrap(), Existing::Absent));
        fs::create_dir(&t.dir).unwrap();
        assert!(matches!(t.existing().unwrap(), Existing::Empty));
        report(&t.dir, "r");
        assert!(matches!(t.existing().unwrap(), Existing::Report(_)));
        // A file the report did not write.
        put(&t.dir, "figures/mine.png", b"png");
        let err = t.existing().unwrap_err().to_string();
        assert!(err.contains("`figures/mine.png`"), "{err}");
        // A report of the versions before manifests.
        fs::remove_dir_all(&t.dir).unwrap();
        put(&t.dir, "report.md", b"r");
        put(&t.dir, "data/index.json", b"{}");
        put(&t.dir, "figures/a.png", b"png");
        put(&t.dir, ".bn-report-x1/data/a.json", b"{}");
        assert!(matches!(t.existing().unwrap(), Existing::Unverified(_)));
        put(&t.dir, "notes.txt", b"mine");
        let err = t.existing().unwrap_err().to_string();
        assert!(
            err.contains("not a bn-cli report") && err.contains("`notes.txt`"),
            "{err}"
        );
        // A lone report.md is somebody's, not a report.
        fs::remove_dir_all(&t.dir).unwrap();
        put(&t.dir, "report.md", b"mine");
        assert!(t.existing().is_err());
    }

    #[test]
    fn a_swap_replaces_the_whole_directory_and_leaves_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let t = Target::new(&tmp.path().join("report")).unwrap();
        // A new report.
        let stage = t.stage().unwrap();
        report(stage.path(), "first");
        t.swap(stage).unwrap();
        assert_eq!(names(tmp.path()), ["report"]);
        // Over an earlier one, whose files all go.
        put(&t.dir, "data/gone.json", b"{}");
        let stage = t.stage().unwrap();
        report(stage.path(), "second");
        t.swap(stage).unwrap();
        assert_eq!(names(tmp.path()), ["report"]);
        assert_eq!(
            fs::read_to_string(t.dir.join("report.md")).unwrap(),
            "second"
        );
        assert!(!t.dir.join("data/gone.json").exists());
        // A staging directory that is not published is removed.
        let stage = t.stage().unwrap();
        put(stage.path(), "report.md", b"never");
        drop(stage);
        assert_eq!(names(tmp.path()), ["report"]);
    }

    #[cfg(unix)]
    #[test]
    fn the_parent_is_locked_while_a_report_is_written() {
        let tmp = tempfile::tempdir().unwrap();
        let t = Target::new(&tmp.path().join("report")).unwrap();
        let lock = t.lock().unwrap();
        assert!(lock._file.is_some());
        let other = fs::File::open(tmp.path()).unwrap();
        assert!(matches!(
            other.try_lock(),
            Err(fs::TryLockError::WouldBlock)
        ));
        drop(lock);
        other.try_lock().unwrap();
    }
}
