//! Output files are written atomically: a temporary file in the target's folder, then a rename,
//! so an interrupted run never leaves a partial file behind.

use std::io::Write;
use std::path::Path;

/// An output file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {message}")]
pub struct WriteError {
    pub path: String,
    pub message: String,
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let fail = |message: String| WriteError {
        path: path.display().to_string(),
        message,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(fail(format!(
            "the folder {} does not exist (create it first)",
            dir.display()
        )));
    }
    let strip = |e: std::io::Error| fail(e.kind().to_string());
    let mut tmp = tempfile::Builder::new()
        .prefix(".rrfit-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(strip)?;
    tmp.write_all(bytes).map_err(strip)?;
    tmp.as_file().sync_all().map_err(strip)?;
    tmp.persist(path).map_err(|e| strip(e.error))?;
    Ok(())
}
