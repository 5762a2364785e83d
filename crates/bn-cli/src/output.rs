//! Output files that appear whole or not at all.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use tempfile::NamedTempFile;

/// A file that is created as a temporary beside its final path when the
/// command starts (so an unwritable path fails at once) and renamed into
/// place only by [`commit`](Self::commit). If the command fails first,
/// the temporary is removed and nothing appears at the path.
pub struct PendingFile {
    path: PathBuf,
    temp: NamedTempFile,
}

impl PendingFile {
    /// Checks that `path` can be written and reserves a temporary beside it.
    pub fn new(path: &Path) -> Result<Self> {
        if path.is_dir() {
            bail!("output path `{}` is a directory", path.display());
        }
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            bail!(
                "cannot write `{}`: directory `{}` does not exist",
                path.display(),
                dir.display()
            );
        }
        let temp = tempfile::Builder::new()
            .prefix(".bn-cli-")
            .suffix(".partial")
            .tempfile_in(dir)
            .with_context(|| format!("cannot write `{}`", path.display()))?;
        Ok(Self {
            path: path.to_path_buf(),
            temp,
        })
    }

    /// Writes `bytes` and moves the file to its final path.
    pub fn commit(mut self, bytes: &[u8]) -> Result<()> {
        let shown = self.path.display().to_string();
        self.temp
            .write_all(bytes)
            .and_then(|()| self.temp.flush())
            .with_context(|| format!("cannot write `{shown}`"))?;
        // Temporaries are created owner-only; results are ordinary files.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = self
                .temp
                .as_file()
                .set_permissions(std::fs::Permissions::from_mode(0o644));
        }
        self.temp
            .persist(&self.path)
            .map_err(|e| e.error)
            .with_context(|| format!("cannot write `{shown}`"))?;
        Ok(())
    }
}

/// The largest input file `read_input` reads (1 GiB).
pub const MAX_INPUT_BYTES: u64 = 1 << 30;

/// Reads an input file whole, after checking that it is a regular file of
/// at most [`MAX_INPUT_BYTES`] (a directory, device or FIFO is refused by
/// name rather than read without end).
pub fn read_input(path: &Path) -> Result<Vec<u8>> {
    let meta =
        std::fs::metadata(path).with_context(|| format!("cannot read `{}`", path.display()))?;
    if !meta.is_file() {
        anyhow::bail!("`{}` is not a regular file", path.display());
    }
    if meta.len() > MAX_INPUT_BYTES {
        anyhow::bail!(
            "`{}` is {} bytes, more than the {MAX_INPUT_BYTES} this command reads",
            path.display(),
            meta.len()
        );
    }
    std::fs::read(path).with_context(|| format!("cannot read `{}`", path.display()))
}
