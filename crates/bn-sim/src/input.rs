//! Input files, read whole but bounded: every file the simulator, the CLI
//! and the wheel read (weights, scenario and training configs, recordings
//! to replay, checkpoints) goes through [`read_file`], [`read_text`] or
//! [`read_safetensors`].
//!
//! Each one
//!
//! 1. looks at the path without opening it and refuses anything that is not
//!    a regular file (after symlinks): a directory, a FIFO (opening one
//!    blocks until a writer appears), a character or block device
//!    (`/dev/zero` never ends), a socket;
//! 2. opens it (non-blocking on Unix, so a FIFO swapped in after the check
//!    cannot hang the open), checks the opened file again, and refuses it
//!    when its size is over the caller's limit, before reading a byte;
//! 3. reads at most `limit` bytes (a file that grows past the limit while it
//!    is read is refused too).
//!
//! The limits are the constants below; a caller may pass a smaller one.
//!
//! | file | limit |
//! |---|---|
//! | weights (safetensors), checkpoint models and optimiser state | [`MAX_WEIGHTS_BYTES`], 1 GiB |
//! | scenario files, training configs, checkpoint state (TOML, JSON) | [`MAX_DOCUMENT_BYTES`], 64 MiB |
//! | recordings to replay (MCAP, CSV), report data | [`MAX_DATA_BYTES`], 1 GiB |
//!
//! [`read_safetensors`] also checks the header length in the first 8 bytes
//! against the file's size (and the format's 100 MB header limit) before it
//! reads the header, so a file that is not safetensors is refused after
//! 8 bytes.
//!
//! ```
//! use bn_sim::input::{InputError, MAX_DOCUMENT_BYTES, read_text};
//! let dir = std::env::temp_dir();
//! let e = read_text(&dir, "scenario file", MAX_DOCUMENT_BYTES).unwrap_err();
//! assert!(matches!(e, InputError::NotRegular { .. }));
//! assert!(e.to_string().contains("is a directory"), "{e}");
//! ```

use alloc::string::{String, ToString};
use alloc::vec::Vec;
use core::fmt;
use std::fs::{File, Metadata};
use std::io::Read;
use std::path::Path;

use bn_estimators::lstm::MAX_HEADER_LEN;

/// The largest weights file read (1 GiB): safetensors weights, checkpoint
/// models and the optimiser state. The project's models are under 1 MiB.
pub const MAX_WEIGHTS_BYTES: u64 = 1 << 30;

/// The largest text document read (64 MiB): scenario files (TOML, JSON),
/// training configs, a checkpoint's `state.json`.
pub const MAX_DOCUMENT_BYTES: u64 = 64 << 20;

/// The largest data file read (1 GiB): recordings replayed by `bn-cli
/// replay` (MCAP, CSV), a report's data files.
pub const MAX_DATA_BYTES: u64 = 1 << 30;

/// What a path names when it is not a regular file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// A directory.
    Directory,
    /// A FIFO (named pipe).
    Fifo,
    /// A character device (`/dev/zero`, a terminal).
    CharDevice,
    /// A block device (a disk).
    BlockDevice,
    /// A Unix socket.
    Socket,
    /// Anything else that is not a regular file.
    Other,
}

impl fmt::Display for FileKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Directory => "a directory",
            Self::Fifo => "a FIFO (named pipe)",
            Self::CharDevice => "a character device",
            Self::BlockDevice => "a block device",
            Self::Socket => "a socket",
            Self::Other => "not a regular file",
        })
    }
}

/// Why an input file was refused or could not be read. Every variant names
/// the file and what it is for (`what`: "weights file", "scenario file",
/// ...); the OS error of [`Open`](Self::Open) and [`Read`](Self::Read) is
/// their [`source`](core::error::Error::source) (`{:#}` with anyhow shows it).
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The path cannot be looked at or opened (missing, permissions).
    #[error("cannot open {what} `{path}`")]
    Open {
        /// What the file is for.
        what: &'static str,
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The path names a directory, FIFO, device or socket.
    #[error("{what} `{path}` is {kind}, not a regular file")]
    NotRegular {
        /// What the file is for.
        what: &'static str,
        /// The file.
        path: String,
        /// What it is instead.
        kind: FileKind,
    },
    /// The file is larger than the limit (checked before it is read; or it
    /// grew past the limit while it was read).
    #[error(
        "{what} `{path}` is {size} bytes{}, over the limit of {limit} bytes{}",
        human(*.size),
        human(*.limit)
    )]
    TooLarge {
        /// What the file is for.
        what: &'static str,
        /// The file.
        path: String,
        /// Its size (at least; when it grew while read, what was read).
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// Reading failed.
    #[error("cannot read {what} `{path}`")]
    Read {
        /// What the file is for.
        what: &'static str,
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A text file is not UTF-8.
    #[error("{what} `{path}` is not UTF-8 text (invalid byte at offset {offset})")]
    NotUtf8 {
        /// What the file is for.
        what: &'static str,
        /// The file.
        path: String,
        /// Offset of the first invalid byte.
        offset: usize,
    },
    /// The first 8 bytes of a safetensors file give a header length that
    /// the file cannot hold (or over the format's 100 MB limit).
    #[error(
        "{what} `{path}` is not a safetensors file: its first 8 bytes give a header of \
         {header_len} bytes, but {}",
        if *.header_len > MAX_HEADER_LEN as u64 {
            "the format's limit is 100000000".to_string()
        } else {
            format!("the file holds only {} bytes after them", .size.saturating_sub(8))
        }
    )]
    BadSafetensorsHeader {
        /// What the file is for.
        what: &'static str,
        /// The file.
        path: String,
        /// The header length read.
        header_len: u64,
        /// The file's size.
        size: u64,
    },
}

/// ` (1.0 GiB)` for sizes of a KiB and more, else nothing.
fn human(bytes: u64) -> String {
    const UNITS: [&str; 6] = ["KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    if bytes < 1024 {
        return String::new();
    }
    let mut value = bytes as f64 / 1024.0;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    format!(" ({value:.1} {})", UNITS[unit])
}

impl InputError {
    /// The file the error is about.
    pub fn path(&self) -> &str {
        match self {
            Self::Open { path, .. }
            | Self::NotRegular { path, .. }
            | Self::TooLarge { path, .. }
            | Self::Read { path, .. }
            | Self::NotUtf8 { path, .. }
            | Self::BadSafetensorsHeader { path, .. } => path,
        }
    }
}

fn kind_of(meta: &Metadata) -> Option<FileKind> {
    let t = meta.file_type();
    if t.is_file() {
        return None;
    }
    if t.is_dir() {
        return Some(FileKind::Directory);
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return Some(FileKind::Fifo);
        }
        if t.is_char_device() {
            return Some(FileKind::CharDevice);
        }
        if t.is_block_device() {
            return Some(FileKind::BlockDevice);
        }
        if t.is_socket() {
            return Some(FileKind::Socket);
        }
    }
    Some(FileKind::Other)
}

/// A regular file of at most `limit` bytes, opened, with its size.
fn open_regular(path: &Path, what: &'static str, limit: u64) -> Result<(File, u64), InputError> {
    let shown = || path.display().to_string();
    let open_error = |source| InputError::Open {
        what,
        path: shown(),
        source,
    };
    let check = |meta: &Metadata| match kind_of(meta) {
        Some(kind) => Err(InputError::NotRegular {
            what,
            path: shown(),
            kind,
        }),
        None if meta.len() > limit => Err(InputError::TooLarge {
            what,
            path: shown(),
            size: meta.len(),
            limit,
        }),
        None => Ok(meta.len()),
    };
    // Before opening: opening a FIFO would block.
    check(&std::fs::metadata(path).map_err(open_error)?)?;
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // No effect on a regular file; a FIFO put in its place after the
        // check opens at once (and is refused below) instead of blocking.
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(open_error)?;
    // The file actually opened is the one that counts.
    let size = check(&file.metadata().map_err(open_error)?)?;
    Ok((file, size))
}

/// Reads the rest of `file` after `prefix` (`size` bytes in all expected),
/// refusing more than `limit`.
fn read_rest(
    mut file: File,
    prefix: &[u8],
    size: u64,
    limit: u64,
    path: &Path,
    what: &'static str,
) -> Result<Vec<u8>, InputError> {
    let read_error = |source| InputError::Read {
        what,
        path: path.display().to_string(),
        source,
    };
    let mut bytes = Vec::new();
    // `size <= limit`, which the caller chose to be able to hold.
    let capacity = usize::try_from(size).unwrap_or(usize::MAX);
    bytes
        .try_reserve_exact(capacity)
        .map_err(|_| read_error(std::io::ErrorKind::OutOfMemory.into()))?;
    bytes.extend_from_slice(prefix);
    let left = limit.saturating_sub(prefix.len() as u64);
    // One byte past the limit tells a file that grew from one that did not.
    file.by_ref()
        .take(left.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(read_error)?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge {
            what,
            path: path.display().to_string(),
            size: bytes.len() as u64,
            limit,
        });
    }
    Ok(bytes)
}

/// The bytes of the regular file `path` (see the [module docs](self)):
/// refused without being read when it is not a regular file or is over
/// `limit` bytes. `what` names the file's role in errors ("weights file").
pub fn read_file(path: &Path, what: &'static str, limit: u64) -> Result<Vec<u8>, InputError> {
    let (file, size) = open_regular(path, what, limit)?;
    read_rest(file, &[], size, limit, path, what)
}

/// [`read_file`] for a UTF-8 text file.
pub fn read_text(path: &Path, what: &'static str, limit: u64) -> Result<String, InputError> {
    let bytes = read_file(path, what, limit)?;
    String::from_utf8(bytes).map_err(|e| InputError::NotUtf8 {
        what,
        path: path.display().to_string(),
        offset: e.utf8_error().valid_up_to(),
    })
}

/// [`read_file`] for a safetensors file: after the size check, the header
/// length in the first 8 bytes must be at most the format's 100 MB and fit
/// in the file, before anything else is read. A file under 8 bytes is
/// returned as is (the parser refuses it as not safetensors).
pub fn read_safetensors(
    path: &Path,
    what: &'static str,
    limit: u64,
) -> Result<Vec<u8>, InputError> {
    let (mut file, size) = open_regular(path, what, limit)?;
    if size < 8 {
        return read_rest(file, &[], size, limit, path, what);
    }
    let mut first = [0u8; 8];
    file.read_exact(&mut first)
        .map_err(|source| InputError::Read {
            what,
            path: path.display().to_string(),
            source,
        })?;
    let header_len = u64::from_le_bytes(first);
    if header_len > MAX_HEADER_LEN as u64 || header_len > size - 8 {
        return Err(InputError::BadSafetensorsHeader {
            what,
            path: path.display().to_string(),
            header_len,
            size,
        });
    }
    read_rest(file, &first, size, limit, path, what)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use core::time::Duration;
    use std::io::Write;
    use std::sync::mpsc;

    fn file_with(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let path = dir.join(name);
        std::fs::File::create(&path)
            .unwrap()
            .write_all(bytes)
            .unwrap();
        path
    }

    /// Runs `f` on another thread and fails (instead of hanging) when it
    /// takes more than 10 s.
    fn within_10s<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(f());
        });
        rx.recv_timeout(Duration::from_secs(10))
            .expect("the read blocked for 10 s")
    }

    #[test]
    fn reads_regular_files_and_symlinks_to_them() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let path = file_with(&dir, "a.txt", b"hello");
        assert_eq!(read_file(&path, "test file", 5).unwrap(), b"hello");
        assert_eq!(read_text(&path, "test file", 100).unwrap(), "hello");
        let empty = file_with(&dir, "empty", b"");
        assert!(read_file(&empty, "test file", 0).unwrap().is_empty());
        #[cfg(unix)]
        {
            let link = dir.join("link");
            std::os::unix::fs::symlink(&path, &link).unwrap();
            assert_eq!(read_file(&link, "test file", 5).unwrap(), b"hello");
        }
    }

    #[test]
    fn a_directory_is_refused_by_name() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let e = read_file(&dir, "weights file", MAX_WEIGHTS_BYTES).unwrap_err();
        assert!(
            matches!(
                e,
                InputError::NotRegular {
                    kind: FileKind::Directory,
                    ..
                }
            ),
            "{e:?}"
        );
        let text = e.to_string();
        assert!(text.contains("is a directory"), "{text}");
        assert!(text.contains(&dir.display().to_string()), "{text}");
        assert!(text.contains("weights file"), "{text}");
    }

    #[cfg(unix)]
    #[test]
    fn dev_zero_is_refused_as_a_device() {
        let e = within_10s(|| read_file(Path::new("/dev/zero"), "weights file", MAX_WEIGHTS_BYTES))
            .unwrap_err();
        assert!(
            matches!(
                e,
                InputError::NotRegular {
                    kind: FileKind::CharDevice,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .contains("`/dev/zero` is a character device, not a regular file"),
            "{e}"
        );
        // Through a symlink too.
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let link = dir.join("zero.safetensors");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        let e = within_10s(move || read_safetensors(&link, "weights file", MAX_WEIGHTS_BYTES))
            .unwrap_err();
        assert!(matches!(e, InputError::NotRegular { .. }), "{e:?}");
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_refused_at_once() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let fifo = dir.join("weights.fifo");
        match std::process::Command::new("mkfifo").arg(&fifo).status() {
            Ok(s) if s.success() => {}
            other => {
                eprintln!("skipped: mkfifo is unavailable ({other:?})");
                return;
            }
        }
        // With no writer, opening the FIFO for reading would block forever.
        let e =
            within_10s(move || read_file(&fifo, "weights file", MAX_WEIGHTS_BYTES)).unwrap_err();
        assert!(
            matches!(
                e,
                InputError::NotRegular {
                    kind: FileKind::Fifo,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("is a FIFO (named pipe)"), "{e}");
    }

    #[test]
    fn a_file_over_the_limit_is_refused_before_reading() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let path = file_with(&dir, "big", &[7u8; 100]);
        let e = read_file(&path, "recording", 99).unwrap_err();
        assert!(
            matches!(
                e,
                InputError::TooLarge {
                    size: 100,
                    limit: 99,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(
            e.to_string()
                .contains("is 100 bytes, over the limit of 99 bytes"),
            "{e}"
        );
        assert_eq!(read_file(&path, "recording", 100).unwrap().len(), 100);
        // A sparse file of 3 GiB: refused at once, without reading 3 GiB.
        let sparse = dir.join("sparse.safetensors");
        std::fs::File::create(&sparse)
            .unwrap()
            .set_len(3 << 30)
            .unwrap();
        let started = std::time::Instant::now();
        let e = read_safetensors(&sparse, "weights file", MAX_WEIGHTS_BYTES).unwrap_err();
        assert!(
            matches!(e, InputError::TooLarge { size, .. } if size == 3 << 30),
            "{e:?}"
        );
        assert!(e.to_string().contains("(3.0 GiB)"), "{e}");
        assert!(e.to_string().contains("(1.0 GiB)"), "{e}");
        assert!(started.elapsed() < Duration::from_secs(5));
    }

    #[test]
    fn an_implausible_safetensors_header_length_is_refused_after_8_bytes() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let mut bytes = 200u64.to_le_bytes().to_vec();
        bytes.extend([b' '; 100]);
        let short = file_with(&dir, "short.safetensors", &bytes);
        let e = read_safetensors(&short, "weights file", MAX_WEIGHTS_BYTES).unwrap_err();
        assert!(
            matches!(
                e,
                InputError::BadSafetensorsHeader {
                    header_len: 200,
                    size: 108,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("holds only 100 bytes"), "{e}");
        // Text is not safetensors: "{\"a\": 1}" read as a length is huge.
        let text = file_with(&dir, "text.safetensors", b"{\"a\": 1}\n");
        let e = read_safetensors(&text, "weights file", MAX_WEIGHTS_BYTES).unwrap_err();
        assert!(e.to_string().contains("100000000"), "{e}");
        // A plausible length is read whole; under 8 bytes is left to the parser.
        let mut ok = 100u64.to_le_bytes().to_vec();
        ok.extend([b' '; 100]);
        let path = file_with(&dir, "ok.safetensors", &ok);
        assert_eq!(
            read_safetensors(&path, "weights file", MAX_WEIGHTS_BYTES).unwrap(),
            ok
        );
        let tiny = file_with(&dir, "tiny.safetensors", b"abc");
        assert_eq!(
            read_safetensors(&tiny, "weights file", MAX_WEIGHTS_BYTES).unwrap(),
            b"abc"
        );
    }

    #[test]
    fn missing_files_and_bad_text_name_the_path() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().to_path_buf();
        let missing = dir.join("missing.toml");
        let e = read_text(&missing, "scenario file", MAX_DOCUMENT_BYTES).unwrap_err();
        assert!(matches!(e, InputError::Open { .. }), "{e:?}");
        assert!(e.to_string().contains("missing.toml"), "{e}");
        assert_eq!(e.path(), missing.display().to_string());
        let latin1 = file_with(&dir, "latin1.toml", b"a = \"\xe9\"");
        let e = read_text(&latin1, "scenario file", MAX_DOCUMENT_BYTES).unwrap_err();
        assert!(matches!(e, InputError::NotUtf8 { offset: 5, .. }), "{e:?}");
    }
}
