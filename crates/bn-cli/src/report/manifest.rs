//! `DIR/manifest.json`, the last file written into a report: the seed and
//! size the report was made with, each experiment's key (what produced its
//! data: scenario, methods, weights' fingerprint) and files, and the
//! FNV-1a 64 hash of every other file of the report.
//!
//! `--reuse` trusts an earlier report's file only through its manifest: an
//! experiment is reused when the manifest is for the same seed and size, its
//! key is unchanged, and each of its files still has the hash the manifest
//! lists (the bytes that are checked are the bytes that are reused). A
//! missing or unreadable manifest means nothing is reused. The hash notices
//! stale, half-written or edited files; it is no defence against a
//! deliberate forgery of the manifest itself.

use alloc::collections::BTreeMap;
use std::fs;
use std::path::Path;

use anyhow::{Context, Result};
use bn_sim::experiments::{Size, fnv1a64};
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The manifest's file name in a report.
pub const MANIFEST: &str = "manifest.json";
/// [`Manifest::format`] of a `bn-cli report` manifest.
pub const FORMAT: &str = "bn-cli report";
/// [`Manifest::version`] this code writes and reads.
pub const VERSION: u32 = 1;
/// [`Manifest::hash`]: the hash of [`Manifest::files`].
pub const HASH: &str = "fnv1a-64";

/// A report's `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// Always [`HASH`].
    pub hash: String,
    /// The seed of every experiment.
    pub seed: u64,
    /// The trial counts.
    pub size: Size,
    /// Per experiment or trajectory figure id: its key and files.
    pub experiments: BTreeMap<String, Entry>,
    /// Every file of the report but the manifest (path relative to the
    /// report, `/`-separated) with its hash, 16 hex digits.
    pub files: BTreeMap<String, String>,
}

/// One experiment's (or trajectory figure's) record in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// `Experiment::key` / `TrajectorySpec::key` of what produced the data.
    pub key: Value,
    /// Its files, which a reuse must find unchanged.
    pub files: Vec<String>,
}

/// The hash of `bytes` as the manifest writes it.
pub fn hash(bytes: &[u8]) -> String {
    format!("{:016x}", fnv1a64(bytes))
}

/// `value` as it reads back from the manifest (serde_json does not round
/// every float back to the same bits, so keys compare after one trip).
fn normalized(value: &Value) -> Value {
    serde_json::to_string(value)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

/// Every file under `dir` (anything but a directory counts as a file; links
/// are not followed), relative and `/`-separated, sorted.
pub fn list_files(dir: &Path) -> Result<Vec<String>> {
    let mut files = Vec::new();
    let mut dirs = vec![String::new()];
    while let Some(rel) = dirs.pop() {
        let here = if rel.is_empty() {
            dir.to_path_buf()
        } else {
            dir.join(&rel)
        };
        for entry in
            fs::read_dir(&here).with_context(|| format!("cannot read `{}`", here.display()))?
        {
            let entry = entry.with_context(|| format!("cannot read `{}`", here.display()))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let path = if rel.is_empty() {
                name
            } else {
                format!("{rel}/{name}")
            };
            if entry.file_type()?.is_dir() {
                dirs.push(path);
            } else {
                files.push(path);
            }
        }
    }
    files.sort();
    Ok(files)
}

impl Manifest {
    /// The manifest of the report in `dir`: every file there but the
    /// manifest, hashed as it is on disk now.
    pub fn of_dir(
        dir: &Path,
        seed: u64,
        size: Size,
        experiments: BTreeMap<String, Entry>,
    ) -> Result<Self> {
        let mut files = BTreeMap::new();
        for rel in list_files(dir)? {
            if rel == MANIFEST {
                continue;
            }
            let path = dir.join(&rel);
            let bytes =
                fs::read(&path).with_context(|| format!("cannot read `{}`", path.display()))?;
            files.insert(rel, hash(&bytes));
        }
        let experiments = experiments
            .into_iter()
            .map(|(id, e)| {
                (
                    id,
                    Entry {
                        key: normalized(&e.key),
                        files: e.files,
                    },
                )
            })
            .collect();
        Ok(Self {
            format: FORMAT.into(),
            version: VERSION,
            hash: HASH.into(),
            seed,
            size,
            experiments,
            files,
        })
    }

    /// The manifest of the report in `dir`, or why there is none that this
    /// code can trust.
    pub fn read(dir: &Path) -> core::result::Result<Self, String> {
        let path = dir.join(MANIFEST);
        let text = match fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(format!("`{}` has no {MANIFEST}", dir.display()));
            }
            Err(e) => return Err(format!("cannot read `{}`: {e}", path.display())),
        };
        let m: Self = serde_json::from_str(&text)
            .map_err(|e| format!("`{}` is not a report manifest: {e}", path.display()))?;
        if m.format != FORMAT || m.version != VERSION || m.hash != HASH {
            return Err(format!(
                "`{}` is a manifest of another kind or version ({} {}, {})",
                path.display(),
                m.format,
                m.version,
                m.hash
            ));
        }
        Ok(m)
    }

    /// Writes the manifest into `dir` (the last file of a report).
    pub fn write(&self, dir: &Path) -> Result<()> {
        let path = dir.join(MANIFEST);
        let text = serde_json::to_string_pretty(self)?;
        fs::write(&path, text).with_context(|| format!("cannot write `{}`", path.display()))
    }

    /// The bytes of experiment `id`'s `files` in `dir` if this manifest is
    /// for `seed` and `size`, lists `id` with `key` and exactly these files,
    /// and each file still has the listed hash; otherwise why not.
    pub fn reusable(
        &self,
        dir: &Path,
        seed: u64,
        size: Size,
        id: &str,
        key: &Value,
        files: &[String],
    ) -> core::result::Result<Vec<Vec<u8>>, String> {
        if self.seed != seed {
            return Err(format!("the earlier report is for seed {}", self.seed));
        }
        if self.size != size {
            return Err("the earlier report has other trial counts".into());
        }
        let entry = self
            .experiments
            .get(id)
            .ok_or_else(|| format!("{MANIFEST} has no entry for it"))?;
        if entry.key != normalized(key) {
            return Err("its scenario, methods or weights changed".into());
        }
        if entry.files != files {
            return Err(format!("{MANIFEST} lists other files for it"));
        }
        files
            .iter()
            .map(|rel| {
                let listed = self
                    .files
                    .get(rel)
                    .ok_or_else(|| format!("{MANIFEST} has no hash of {rel}"))?;
                let bytes = fs::read(dir.join(rel)).map_err(|e| format!("{rel}: {e}"))?;
                if hash(&bytes) != *listed {
                    return Err(format!("{rel} does not match {MANIFEST}"));
                }
                Ok(bytes)
            })
            .collect()
    }

    /// The files under `dir` that this manifest does not list (the manifest
    /// itself aside).
    pub fn unlisted(&self, dir: &Path) -> Result<Vec<String>> {
        Ok(list_files(dir)?
            .into_iter()
            .filter(|rel| rel != MANIFEST && !self.files.contains_key(rel))
            .collect())
    }

    /// What in `dir` differs from this manifest: listed files that are
    /// missing or changed, and files it does not list. Empty: the report
    /// verifies.
    #[cfg(test)]
    pub fn problems(&self, dir: &Path) -> Result<Vec<String>> {
        let mut problems = Vec::new();
        for (rel, listed) in &self.files {
            match fs::read(dir.join(rel)) {
                Ok(bytes) if hash(&bytes) == *listed => {}
                Ok(_) => problems.push(format!("{rel}: changed")),
                Err(e) => problems.push(format!("{rel}: {e}")),
            }
        }
        for rel in self.unlisted(dir)? {
            problems.push(format!("{rel}: not in {MANIFEST}"));
        }
        Ok(problems)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn put(dir: &Path, rel: &str, bytes: &[u8]) {
        let path = dir.join(rel);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(path, bytes).unwrap();
    }

    /// A report of two experiments, with its manifest written.
    fn report(dir: &Path) -> Manifest {
        put(dir, "report.md", b"# Report\n");
        put(dir, "data/a.json", br#"{"x": 0.1}"#);
        put(dir, "data/b.json", br#"{"x": 0.2}"#);
        put(dir, "mcap/b.mcap", b"\x89MCAP0\r\n");
        put(dir, "figures/a.svg", b"<svg/>");
        let mut experiments = BTreeMap::new();
        experiments.insert(
            "a".to_string(),
            Entry {
                key: key(),
                files: vec!["data/a.json".into()],
            },
        );
        experiments.insert(
            "b".to_string(),
            Entry {
                key: json!({ "seed": 3 }),
                files: vec!["data/b.json".into(), "mcap/b.mcap".into()],
            },
        );
        let m = Manifest::of_dir(dir, 3, Size::QUICK, experiments).unwrap();
        m.write(dir).unwrap();
        m
    }

    /// A key with floats that do not all read back to the same bits.
    fn key() -> Value {
        json!({ "seed": 3, "dt": 0.1 + 0.2, "k": [1.0 / 3.0, 2.0e-17, 123_456.789_012_345_67] })
    }

    fn files(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn hash_is_fnv1a_64_in_hex() {
        assert_eq!(hash(b""), "cbf29ce484222325");
        assert_eq!(hash(b"a"), "af63dc4c8601ec8c");
        assert_eq!(hash(b"foobar"), "85944171f73967e8");
    }

    #[test]
    fn a_written_manifest_reads_back_and_verifies() {
        let tmp = tempfile::tempdir().unwrap();
        let m = report(tmp.path());
        let back = Manifest::read(tmp.path()).unwrap();
        assert_eq!(back, m);
        assert_eq!(
            back.files.keys().collect::<Vec<_>>(),
            [
                "data/a.json",
                "data/b.json",
                "figures/a.svg",
                "mcap/b.mcap",
                "report.md"
            ]
        );
        assert_eq!(back.files["report.md"], hash(b"# Report\n"));
        assert!(back.problems(tmp.path()).unwrap().is_empty());
        // The key as computed now matches the one read back.
        let got = back
            .reusable(
                tmp.path(),
                3,
                Size::QUICK,
                "a",
                &key(),
                &files(&["data/a.json"]),
            )
            .unwrap();
        assert_eq!(got, [br#"{"x": 0.1}"#.to_vec()]);
        let got = back
            .reusable(
                tmp.path(),
                3,
                Size::QUICK,
                "b",
                &json!({ "seed": 3 }),
                &files(&["data/b.json", "mcap/b.mcap"]),
            )
            .unwrap();
        assert_eq!(got.len(), 2);
    }

    #[test]
    fn a_changed_or_missing_file_is_not_reused() {
        let tmp = tempfile::tempdir().unwrap();
        let m = report(tmp.path());
        let a = files(&["data/a.json"]);
        put(tmp.path(), "data/a.json", br#"{"x": 0.3}"#);
        let why = m
            .reusable(tmp.path(), 3, Size::QUICK, "a", &key(), &a)
            .unwrap_err();
        assert!(why.contains("data/a.json does not match"), "{why}");
        assert_eq!(m.problems(tmp.path()).unwrap(), ["data/a.json: changed"]);
        // One of two files changed: the whole experiment is recomputed.
        put(tmp.path(), "mcap/b.mcap", b"\x89MCAP0\r\nx");
        let b = files(&["data/b.json", "mcap/b.mcap"]);
        let why = m
            .reusable(tmp.path(), 3, Size::QUICK, "b", &json!({ "seed": 3 }), &b)
            .unwrap_err();
        assert!(why.contains("mcap/b.mcap"), "{why}");
        fs::remove_file(tmp.path().join("data/b.json")).unwrap();
        let why = m
            .reusable(tmp.path(), 3, Size::QUICK, "b", &json!({ "seed": 3 }), &b)
            .unwrap_err();
        assert!(why.contains("data/b.json"), "{why}");
        assert_eq!(m.problems(tmp.path()).unwrap().len(), 3);
    }

    #[test]
    fn another_seed_size_key_or_file_list_is_not_reused() {
        let tmp = tempfile::tempdir().unwrap();
        let m = report(tmp.path());
        let dir = tmp.path();
        let a = files(&["data/a.json"]);
        assert!(m.reusable(dir, 3, Size::QUICK, "a", &key(), &a).is_ok());
        let why = m
            .reusable(dir, 4, Size::QUICK, "a", &key(), &a)
            .unwrap_err();
        assert!(why.contains("seed 3"), "{why}");
        assert!(m.reusable(dir, 3, Size::FULL, "a", &key(), &a).is_err());
        let other = json!({ "seed": 3, "dt": 0.3 });
        let why = m
            .reusable(dir, 3, Size::QUICK, "a", &other, &a)
            .unwrap_err();
        assert!(why.contains("changed"), "{why}");
        assert!(m.reusable(dir, 3, Size::QUICK, "c", &key(), &a).is_err());
        let more = files(&["data/a.json", "mcap/a.mcap"]);
        assert!(m.reusable(dir, 3, Size::QUICK, "a", &key(), &more).is_err());
        // The file of another experiment, even if intact, is not this one's.
        let b = files(&["data/b.json"]);
        assert!(m.reusable(dir, 3, Size::QUICK, "a", &key(), &b).is_err());
    }

    #[test]
    fn a_missing_or_foreign_manifest_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let why = Manifest::read(tmp.path()).unwrap_err();
        assert!(why.contains("has no manifest.json"), "{why}");
        put(tmp.path(), MANIFEST, b"{ not json");
        assert!(Manifest::read(tmp.path()).is_err());
        let m = report(tmp.path());
        let mut other = m.clone();
        other.format = "something else".into();
        other.write(tmp.path()).unwrap();
        assert!(Manifest::read(tmp.path()).is_err());
        let mut later = m;
        later.version = VERSION + 1;
        later.write(tmp.path()).unwrap();
        assert!(Manifest::read(tmp.path()).is_err());
    }

    #[test]
    fn files_the_manifest_does_not_list_are_found() {
        let tmp = tempfile::tempdir().unwrap();
        let m = report(tmp.path());
        assert!(m.unlisted(tmp.path()).unwrap().is_empty());
        put(tmp.path(), "notes.txt", b"mine");
        put(tmp.path(), "data/mine/x.csv", b"1,2");
        assert_eq!(
            m.unlisted(tmp.path()).unwrap(),
            ["data/mine/x.csv", "notes.txt"]
        );
    }
}
