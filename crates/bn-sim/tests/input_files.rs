//! The weights loader refuses what it must not read (a FIFO, a device, a
//! directory, a file over the limit, a file whose first 8 bytes are no
//! safetensors header length) at once, by name, without reading it; and
//! still loads every committed weights file.

#![allow(clippy::unwrap_used)]

use core::time::Duration;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Instant;

use bn_sim::input::{FileKind, InputError, MAX_WEIGHTS_BYTES};
use bn_sim::{Models, SimError};

/// `Models::with_lstm_file(path)` on another thread; fails (instead of
/// hanging the test run) when it takes over 10 s.
fn load(path: &Path) -> Result<Models, SimError> {
    let path = path.to_path_buf();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(Models::with_lstm_file(&path));
    });
    rx.recv_timeout(Duration::from_secs(10))
        .expect("loading the weights blocked for 10 s")
}

fn input_error(result: Result<Models, SimError>) -> InputError {
    match result {
        Err(SimError::Input(e)) => *e,
        Err(e) => panic!("expected an input error, got {e:?}"),
        Ok(_) => panic!("loaded weights from a path that must be refused"),
    }
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn committed_weights_still_load() {
    let mut n = 0;
    for entry in std::fs::read_dir(root().join("weights")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "safetensors") {
            let models =
                Models::with_lstm_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(models.lstm.is_some());
            n += 1;
        }
    }
    assert!(n >= 6, "{n} weights files");
}

#[cfg(unix)]
#[test]
fn dev_zero_is_refused_as_not_a_regular_file() {
    let e = input_error(load(Path::new("/dev/zero")));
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
    assert_eq!(
        e.to_string(),
        "weights file `/dev/zero` is a character device, not a regular file"
    );
}

#[cfg(unix)]
#[test]
fn a_fifo_errors_immediately() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("weights.safetensors");
    match std::process::Command::new("mkfifo").arg(&fifo).status() {
        Ok(s) if s.success() => {}
        other => {
            eprintln!("skipped: mkfifo is unavailable ({other:?})");
            return;
        }
    }
    let e = input_error(load(&fifo));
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
    assert!(
        e.to_string()
            .contains("is a FIFO (named pipe), not a regular file"),
        "{e}"
    );
    assert!(e.to_string().contains(&fifo.display().to_string()), "{e}");
}

#[test]
fn a_directory_is_refused_as_a_directory() {
    let dir = tempfile::tempdir().unwrap();
    let e = input_error(load(dir.path()));
    assert!(e.to_string().contains("is a directory"), "{e}");
    assert!(
        e.to_string().contains(&dir.path().display().to_string()),
        "{e}"
    );
}

#[test]
fn a_file_over_the_cap_is_refused_without_reading() {
    let dir = tempfile::tempdir().unwrap();
    // Sparse: 1 GiB + 1 byte on paper, nothing on disk.
    let path = dir.path().join("huge.safetensors");
    std::fs::File::create(&path)
        .unwrap()
        .set_len(MAX_WEIGHTS_BYTES + 1)
        .unwrap();
    let started = Instant::now();
    let e = input_error(load(&path));
    assert!(
        matches!(e, InputError::TooLarge { size, limit: MAX_WEIGHTS_BYTES, .. } if size == MAX_WEIGHTS_BYTES + 1),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("over the limit of 1073741824 bytes (1.0 GiB)"),
        "{e}"
    );
    // Reading 1 GiB would take far longer (and 1 GiB of memory).
    assert!(
        started.elapsed() < Duration::from_secs(2),
        "{:?}",
        started.elapsed()
    );
}

#[test]
fn a_header_length_the_file_cannot_hold_is_refused_after_8_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lies.safetensors");
    // Says 2^40 header bytes; the file has 16 after the length.
    let mut bytes = (1u64 << 40).to_le_bytes().to_vec();
    bytes.extend(b"{}              ");
    std::fs::write(&path, &bytes).unwrap();
    let e = input_error(load(&path));
    assert!(
        matches!(e, InputError::BadSafetensorsHeader { header_len, size: 24, .. } if header_len == 1 << 40),
        "{e:?}"
    );
    assert!(e.to_string().contains("is not a safetensors file"), "{e}");
    let mut bytes = 17u64.to_le_bytes().to_vec();
    bytes.extend(b"{}              ");
    std::fs::write(&path, &bytes).unwrap();
    let e = input_error(load(&path));
    assert!(e.to_string().contains("holds only 16 bytes"), "{e}");
}

#[test]
fn a_missing_file_names_the_path() {
    let e = input_error(load(Path::new("/nonexistent/weights.safetensors")));
    assert!(matches!(e, InputError::Open { .. }), "{e:?}");
    assert!(
        e.to_string().contains("/nonexistent/weights.safetensors"),
        "{e}"
    );
}
