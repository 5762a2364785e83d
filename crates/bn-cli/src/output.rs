//! Where the CLI's outputs go, and what becomes of them when a command
//! fails, is interrupted or finds its standard output closed.
//!
//! # Output policy
//!
//! Every file a command writes (`eval --json/--csv`, `simulate --mcap`,
//! `replay --csv`, `train --out/--log/--summary`) is opened through
//! [`Outputs::add`] (or [`PendingFile::new`]) when the command starts, so
//! that a bad path fails at once, and written by [`PendingFile::commit`]
//! once the command has its results. What happens depends on what the path
//! names, after following symbolic links:
//!
//! - **A regular file, or a path that does not exist yet**: the bytes go to
//!   a temporary `.bn-cli-*.partial` in the directory of the final target,
//!   which is then renamed over the target, so the file appears whole or not
//!   at all. A symbolic link is followed to its final target (the link stays
//!   a link; a dangling link's target is created). An existing file must be
//!   writable by the user (as for `>` in a shell) and keeps its permission
//!   mode (and, where allowed, its owner and group); a new file gets
//!   `0666` less the umask. Other hard links to a replaced file keep the old
//!   content.
//! - **A character device, FIFO or other non-regular file** (`/dev/null`, a
//!   terminal, a pipe, `/dev/fd/N`): opened for writing when the command
//!   starts (a FIFO waits for its reader, as with `>`), then written
//!   directly: no temporary, no rename, the file itself is never replaced.
//! - **The command's own standard output or error** (`/dev/stdout`,
//!   `/dev/stderr`, `/proc/self/fd/1`, or the very file stdout is redirected
//!   to): written through the process's stream, in order with the rest of
//!   what the command prints.
//! - A directory is refused.
//!
//! Two outputs of one command may not be the same file: [`Outputs`] compares
//! existing files by device and inode and new ones by canonical parent
//! directory and file name, so `--json x.json --csv ./x.json` and a
//! symbolic-link alias are refused, naming both options. Streamed outputs
//! (devices, FIFOs, the standard streams) are exempt: they are written one
//! after the other and cannot overwrite each other (`--json /dev/null
//! --csv /dev/null` is fine).
//!
//! Commands commit their files **before** printing anything to standard
//! output, and print only through [`print()`]: if stdout is a closed pipe
//! (`| head -1`), the command stops printing and exits with status 0, as a
//! reader that has seen enough expects; any other write error on stdout
//! (`/dev/full`) is an error (status 1). Either way the files are already
//! complete.
//!
//! # Signals
//!
//! [`stop_cleanly_on_signals`] makes SIGINT, SIGTERM and SIGHUP (those not
//! ignored when the process started, as under `nohup`) remove every
//! temporary still registered here (uncommitted `.partial` files, and the
//! staging directories registered with [`remove_on_signal`]), print one
//! line on stderr and exit with status 128 + the signal number (130, 143,
//! 129). A commit in progress finishes its rename first: a target is either
//! the old file or the complete new one.

use core::fmt::Display;
use core::sync::atomic::{AtomicBool, Ordering};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

use anyhow::{Context, Result, bail};
use tempfile::NamedTempFile;

// ---------------------------------------------------------------------------
// What a signal removes.

/// Something a signal must remove before the process exits.
enum Leftover {
    /// An uncommitted temporary file.
    File(PathBuf),
    /// A directory tree (a staging directory), if it is still there.
    Dir(PathBuf),
}

/// The live leftovers, each with the id of its [`Live`] guard.
struct Registry {
    next: u64,
    live: Vec<(u64, Leftover)>,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    next: 0,
    live: Vec::new(),
});

fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Registry {
    fn add(&mut self, leftover: Leftover) -> Live {
        let id = self.next;
        self.next += 1;
        self.live.push((id, leftover));
        Live(id)
    }

    fn forget(&mut self, id: u64) {
        self.live.retain(|(i, _)| *i != id);
    }

    /// Removes every leftover; returns how many files or directories went.
    fn remove_all(&mut self) -> usize {
        self.live.drain(..).map(|(_, l)| remove(l)).sum()
    }
}

/// Removes `leftover`; returns how many files or directories went.
fn remove(leftover: Leftover) -> usize {
    match leftover {
        Leftover::File(path) => usize::from(fs::remove_file(path).is_ok()),
        Leftover::Dir(path) => {
            // First renamed out of the way, atomically: if its owner renames
            // it into place at the same moment (a report's swap), one of the
            // two renames fails and the published copy is never touched.
            // Workers still writing by path cannot add to it meanwhile.
            let away = parent_dir(&path).join(format!(".bn-cli-{}.removing", std::process::id()));
            if fs::rename(&path, &away).is_err() {
                return 0;
            }
            usize::from((0..2).any(|_| fs::remove_dir_all(&away).is_ok()))
        }
    }
}

/// A registered leftover; dropping it unregisters it (after the leftover
/// itself is gone or committed).
struct Live(u64);

impl Drop for Live {
    fn drop(&mut self) {
        registry().forget(self.0);
    }
}

/// Keeps a directory on the list a signal removes, until dropped.
pub struct SignalCleanup {
    _live: Live,
}

/// Registers the directory `dir` (a staging directory, such as `report`'s
/// `P/.N.bn-report-stage-PID`; it need not exist yet) for removal if a
/// signal stops the command, for as long as the returned guard lives. The
/// signal renames it aside before removing it, so a directory that its
/// owner renames into place meanwhile (publishes) is left alone. Register
/// only what may be lost, never the one copy of something (such as
/// `report`'s `old-PID` during its swap).
pub fn remove_on_signal(dir: &Path) -> SignalCleanup {
    SignalCleanup {
        _live: registry().add(Leftover::Dir(dir.to_path_buf())),
    }
}

/// Makes SIGINT, SIGTERM and SIGHUP stop the command cleanly: registered
/// temporaries removed, one line on stderr, exit status 128 + the signal
/// (130, 143, 129). A signal the process was started with ignored (SIGHUP
/// under `nohup`, SIGINT in a script's background job) stays ignored.
/// Call once, first thing in `main`.
#[cfg(unix)]
pub fn stop_cleanly_on_signals() {
    use signal_hook::consts::signal::{SIGHUP, SIGINT, SIGTERM};

    let ignored = ignored_at_start();
    let watched: Vec<i32> = [SIGINT, SIGTERM, SIGHUP]
        .into_iter()
        .filter(|&s| ignored & (1 << (s - 1)) == 0)
        .collect();
    if watched.is_empty() {
        return;
    }
    let mut signals = match signal_hook::iterator::Signals::new(&watched) {
        Ok(signals) => signals,
        Err(e) => {
            note(format_args!(
                "warning: cannot watch for Ctrl-C ({e}); an interrupted run may leave .partial files"
            ));
            return;
        }
    };
    let spawned = std::thread::Builder::new()
        .name("bn-cli-signals".to_string())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                let name = match signal {
                    SIGINT => "SIGINT",
                    SIGTERM => "SIGTERM",
                    _ => "SIGHUP",
                };
                stop(signal, name);
            }
        });
    if let Err(e) = spawned {
        note(format_args!("warning: cannot watch for Ctrl-C ({e})"));
    }
}

/// The set of signals (bit `n - 1` for signal `n`) ignored when the process
/// started, from `/proc/self/status` (none where there is no such file).
#[cfg(unix)]
fn ignored_at_start() -> u64 {
    fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|status| {
            status
                .lines()
                .find_map(|l| l.strip_prefix("SigIgn:"))
                .and_then(|mask| u64::from_str_radix(mask.trim(), 16).ok())
        })
        .unwrap_or(0)
}

/// Without Unix signals: Ctrl-C ends the process as the platform does.
#[cfg(not(unix))]
pub fn stop_cleanly_on_signals() {}

/// Removes the leftovers and exits with 128 + `signal`. The registry stays
/// locked until the exit, so no commit starts or half-finishes meanwhile.
#[cfg(unix)]
fn stop(signal: i32, name: &str) -> ! {
    use std::io::IsTerminal;

    let mut registry = registry();
    let removed = registry.remove_all();
    // Below a progress bar's line, if one is drawn.
    let lead = if io::stderr().is_terminal() { "\n" } else { "" };
    let what = match removed {
        0 => String::new(),
        1 => ", removed 1 unfinished output".to_string(),
        n => format!(", removed {n} unfinished outputs"),
    };
    note(format_args!("{lead}bn-cli: interrupted by {name}{what}"));
    std::process::exit(128 + signal)
}

// ---------------------------------------------------------------------------
// Standard streams.

/// Set once a write to stdout found the reader gone (EPIPE).
static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);

/// Writes `text` to standard output. A closed pipe (EPIPE) is not an error:
/// printing stops quietly and the command exits 0 (its files are already
/// committed). Any other write error is returned.
pub fn print(text: &str) -> Result<()> {
    write_stdout(text.as_bytes()).context("cannot write to standard output")
}

fn write_stdout(bytes: &[u8]) -> io::Result<()> {
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return Ok(());
    }
    let mut out = io::stdout().lock();
    match out.write_all(bytes).and_then(|()| out.flush()) {
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => {
            STDOUT_CLOSED.store(true, Ordering::Relaxed);
            Ok(())
        }
        other => other,
    }
}

/// Writes a line to standard error, ignoring errors (a closed stderr must
/// not stop a command whose results are on their way to files).
pub fn note(line: impl Display) {
    let _ = writeln!(io::stderr().lock(), "{line}");
}

// ---------------------------------------------------------------------------
// Outputs.

/// What makes two outputs the same file.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Identity {
    /// An existing file: device and inode.
    #[cfg(unix)]
    Existing(u64, u64),
    /// A file still to be created: canonical parent directory + file name.
    New(PathBuf),
    /// An existing file outside Unix, by canonical path.
    #[cfg(not(unix))]
    Path(PathBuf),
}

/// One of the process's own output streams.
#[derive(Debug, Clone, Copy)]
enum StdStream {
    Out,
    Err,
}

/// How an output is written.
enum Sink {
    /// A temporary beside the final target, renamed over it on commit.
    /// (`temp` before `live`: dropped, the file goes before its entry.)
    Replace {
        target: PathBuf,
        temp: NamedTempFile,
        keep: Option<Box<fs::Metadata>>,
        live: Live,
    },
    /// A device, FIFO or other non-regular file, written in place.
    Stream(File),
    /// The process's stdout or stderr.
    Std(StdStream),
}

/// Where a path leads, before anything is created.
enum Resolved {
    /// An existing regular file (the final target of any links).
    Regular {
        target: PathBuf,
        meta: fs::Metadata,
    },
    /// A file to create at `target` (its directory exists).
    New {
        target: PathBuf,
    },
    /// An existing non-regular file.
    Stream,
    Std(StdStream),
}

/// How many symbolic links [`final_target`] follows (Linux's limit).
const MAX_LINKS: usize = 40;

/// The end of `path`'s chain of symbolic links, for a path that does not
/// resolve to an existing file (a dangling link, or no link at all).
fn final_target(path: &Path) -> Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let next = fs::read_link(&p)
                    .with_context(|| format!("cannot follow the link `{}`", p.display()))?;
                p = match p.parent() {
                    Some(dir) if next.is_relative() => dir.join(next),
                    _ => next,
                };
            }
            _ => return Ok(p),
        }
    }
    bail!("`{}`: too many levels of symbolic links", path.display())
}

/// The directory a path's file is in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

impl Resolved {
    fn of(path: &Path) -> Result<Self> {
        let shown = path.display();
        match fs::metadata(path) {
            Ok(meta) if meta.is_dir() => bail!("output path `{shown}` is a directory"),
            Ok(meta) => {
                if let Some(s) = std_stream_of(&meta) {
                    Ok(Self::Std(s))
                } else if meta.is_file() {
                    let target = fs::canonicalize(path)
                        .with_context(|| format!("cannot write `{shown}`"))?;
                    Ok(Self::Regular { target, meta })
                } else {
                    Ok(Self::Stream)
                }
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                let target = final_target(path)?;
                if target.file_name().is_none() {
                    bail!("output path `{shown}` does not name a file");
                }
                let dir = parent_dir(&target);
                if !dir.is_dir() {
                    bail!(
                        "cannot write `{shown}`: directory `{}` does not exist",
                        dir.display()
                    );
                }
                Ok(Self::New { target })
            }
            Err(e) => Err(anyhow::Error::new(e).context(format!("cannot write `{shown}`"))),
        }
    }

    /// What compares equal for two outputs that are the same file; `None`
    /// for streamed outputs (exempt from the check).
    fn identity(&self, path: &Path) -> Result<Option<Identity>> {
        Ok(match self {
            Self::Regular { target, meta } => Some(identity_of(target, meta)?),
            Self::New { target } => {
                let dir = fs::canonicalize(parent_dir(target))
                    .with_context(|| format!("cannot write `{}`", path.display()))?;
                let name = target.file_name().unwrap_or_default();
                Some(Identity::New(dir.join(name)))
            }
            Self::Stream | Self::Std(_) => None,
        })
    }

    /// Opens the output: a registered temporary, or the stream itself.
    fn open(self, path: &Path) -> Result<Sink> {
        let cannot = || format!("cannot write `{}`", path.display());
        match self {
            Self::Std(s) => Ok(Sink::Std(s)),
            Self::Stream => {
                let file = OpenOptions::new()
                    .write(true)
                    .open(path)
                    .with_context(cannot)?;
                Ok(Sink::Stream(file))
            }
            Self::Regular { target, meta } => {
                // Refuse what `>` would refuse (a read-only file for a user
                // other than root); opening for writing changes nothing.
                OpenOptions::new()
                    .write(true)
                    .open(&target)
                    .with_context(cannot)?;
                temporary(&target, Some(Box::new(meta))).with_context(cannot)
            }
            Self::New { target } => temporary(&target, None).with_context(cannot),
        }
    }
}

/// A registered temporary in `target`'s directory. Created and registered
/// under the registry's lock, so a signal never misses it.
fn temporary(target: &Path, keep: Option<Box<fs::Metadata>>) -> io::Result<Sink> {
    let mut builder = tempfile::Builder::new();
    builder.prefix(".bn-cli-").suffix(".partial");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // A new file: what `File::create` gives (0666 less the umask). An
        // existing file's mode is set on commit (exactly, umask or not).
        if keep.is_none() {
            builder.permissions(fs::Permissions::from_mode(0o666));
        }
    }
    let mut registry = registry();
    let temp = builder.tempfile_in(parent_dir(target))?;
    let live = registry.add(Leftover::File(temp.path().to_path_buf()));
    Ok(Sink::Replace {
        target: target.to_path_buf(),
        temp,
        keep,
        live,
    })
}

#[cfg(unix)]
fn identity_of(_path: &Path, meta: &fs::Metadata) -> Result<Identity> {
    use std::os::unix::fs::MetadataExt;
    Ok(Identity::Existing(meta.dev(), meta.ino()))
}

#[cfg(not(unix))]
fn identity_of(path: &Path, _meta: &fs::Metadata) -> Result<Identity> {
    let canonical =
        fs::canonicalize(path).with_context(|| format!("cannot write `{}`", path.display()))?;
    Ok(Identity::Path(canonical))
}

/// Which of the process's streams, if any, is the file `meta` describes.
#[cfg(unix)]
fn std_stream_of(meta: &fs::Metadata) -> Option<StdStream> {
    use std::os::fd::{AsFd, BorrowedFd};
    use std::os::unix::fs::MetadataExt;

    let is = |fd: BorrowedFd<'_>| {
        fd.try_clone_to_owned()
            .ok()
            .and_then(|fd| File::from(fd).metadata().ok())
            .is_some_and(|m| m.dev() == meta.dev() && m.ino() == meta.ino())
    };
    if is(io::stdout().as_fd()) {
        Some(StdStream::Out)
    } else if is(io::stderr().as_fd()) {
        Some(StdStream::Err)
    } else {
        None
    }
}

#[cfg(not(unix))]
fn std_stream_of(_meta: &fs::Metadata) -> Option<StdStream> {
    None
}

/// The outputs of one command: each path is opened as a [`PendingFile`],
/// and two options that name the same file are refused.
#[derive(Default)]
pub struct Outputs {
    /// (option, path as given, identity) of each output so far.
    claimed: Vec<(String, PathBuf, Identity)>,
}

impl Outputs {
    /// No outputs yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Opens `path`, named on the command line by `option` (`--json`),
    /// as a [`PendingFile`]; fails if it is the same file as an earlier
    /// output of this command.
    pub fn add(&mut self, option: &str, path: &Path) -> Result<PendingFile> {
        let resolved = Resolved::of(path)?;
        if let Some(identity) = resolved.identity(path)? {
            if let Some((other, other_path, _)) =
                self.claimed.iter().find(|(_, _, id)| *id == identity)
            {
                bail!(
                    "{other} `{}` and {option} `{}` are the same file; give each output its own path",
                    other_path.display(),
                    path.display()
                );
            }
            self.claimed
                .push((option.to_string(), path.to_path_buf(), identity));
        }
        Ok(PendingFile {
            shown: path.to_path_buf(),
            sink: resolved.open(path)?,
        })
    }
}

/// An output, open since the command started and written by
/// [`commit`](Self::commit) as the module's policy says. Dropped
/// uncommitted (the command failed), it leaves nothing behind: the
/// temporary is removed and the target untouched.
pub struct PendingFile {
    shown: PathBuf,
    sink: Sink,
}

impl PendingFile {
    /// Opens a command's only output `path` (see [`Outputs::add`]).
    pub fn new(path: &Path) -> Result<Self> {
        Outputs::new().add("the output", path)
    }

    /// Writes `bytes`: renamed into place, or streamed.
    pub fn commit(self, bytes: &[u8]) -> Result<()> {
        let cannot = || format!("cannot write `{}`", self.shown.display());
        match self.sink {
            Sink::Std(StdStream::Out) => write_stdout(bytes).with_context(cannot),
            Sink::Std(StdStream::Err) => {
                let mut err = io::stderr().lock();
                err.write_all(bytes)
                    .and_then(|()| err.flush())
                    .with_context(cannot)
            }
            Sink::Stream(mut file) => file
                .write_all(bytes)
                .and_then(|()| file.flush())
                .with_context(cannot),
            Sink::Replace {
                target,
                mut temp,
                keep,
                live,
            } => {
                temp.write_all(bytes)
                    .and_then(|()| temp.flush())
                    .with_context(cannot)?;
                if let Some(meta) = &keep {
                    keep_owner_and_mode(temp.as_file(), meta).with_context(cannot)?;
                }
                temp.as_file().sync_all().with_context(cannot)?;
                // Under the lock: a signal sees the temporary or the
                // committed file, never a half-done rename.
                let mut registry = registry();
                let persisted = temp.persist(&target).map_err(|e| e.error);
                registry.forget(live.0);
                drop(registry);
                drop(live);
                persisted.map(drop).with_context(cannot)
            }
        }
    }
}

/// Gives the temporary `file` the mode (and, where the user may, the owner
/// and group) of the file it replaces.
#[cfg(unix)]
fn keep_owner_and_mode(file: &File, old: &fs::Metadata) -> io::Result<()> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt, fchown};

    let new = file.metadata()?;
    if (new.uid(), new.gid()) != (old.uid(), old.gid()) {
        // Only root may give a file away; others keep their own.
        let _ = fchown(file, Some(old.uid()), Some(old.gid()));
    }
    // After the chown, which clears set-id bits.
    file.set_permissions(fs::Permissions::from_mode(old.mode() & 0o7777))
}

#[cfg(not(unix))]
fn keep_owner_and_mode(file: &File, old: &fs::Metadata) -> io::Result<()> {
    file.set_permissions(old.permissions())
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn a_dangling_link_leads_to_its_target() {
        let dir = tempfile::tempdir().unwrap();
        let link = dir.path().join("link.json");
        std::os::unix::fs::symlink("sub/../target.json", &link).unwrap();
        fs::create_dir(dir.path().join("sub")).unwrap();
        let target = final_target(&link).unwrap();
        assert_eq!(target, dir.path().join("sub/../target.json"));
        let out = PendingFile::new(&link).unwrap();
        out.commit(b"x").unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(dir.path().join("target.json")).unwrap(), b"x");
    }

    #[test]
    fn a_link_loop_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a");
        std::os::unix::fs::symlink("b", &a).unwrap();
        std::os::unix::fs::symlink("a", dir.path().join("b")).unwrap();
        let e = PendingFile::new(&a).err().unwrap();
        assert!(format!("{e:#}").contains("symbolic links"), "{e:#}");
    }

    #[test]
    fn an_uncommitted_output_is_unregistered_and_removed() {
        let dir = tempfile::tempdir().unwrap();
        let out = PendingFile::new(&dir.path().join("x.json")).unwrap();
        let Sink::Replace { temp, .. } = &out.sink else {
            panic!("a new file is written through a temporary");
        };
        let temp = temp.path().to_path_buf();
        assert!(
            registry()
                .live
                .iter()
                .any(|(_, l)| matches!(l, Leftover::File(p) if *p == temp))
        );
        drop(out);
        assert!(!temp.exists());
        assert!(
            !registry()
                .live
                .iter()
                .any(|(_, l)| matches!(l, Leftover::File(p) if *p == temp))
        );
    }

    #[test]
    fn a_registered_directory_is_removed_if_still_there() {
        let dir = tempfile::tempdir().unwrap();
        let stage = dir.path().join(".r.bn-report-stage-1");
        // Not there (yet, or any more: published): nothing happens.
        assert_eq!(remove(Leftover::Dir(stage.clone())), 0);
        fs::create_dir_all(stage.join("data")).unwrap();
        fs::write(stage.join("data/x.json"), "{}").unwrap();
        fs::write(dir.path().join("keep.md"), "").unwrap();
        let guard = remove_on_signal(&stage);
        let leftover = {
            let mut registry = registry();
            let Some(pos) = registry
                .live
                .iter()
                .position(|(id, _)| *id == guard._live.0)
            else {
                panic!("not registered");
            };
            registry.live.remove(pos).1
        };
        assert_eq!(remove(leftover), 1);
        let left: Vec<_> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["keep.md"]);
    }
}
