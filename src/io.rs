//! Output files are written atomically: a temporary file in the target's folder, then a rename,
//! so an interrupted run never leaves a partial file behind, and of two runs writing the same
//! file at once the file is one run's whole version. The `check_*` functions try a target before
//! the work starts, so that a path that cannot be written (under a regular file, a full disk)
//! fails at once instead of after the fits.

use std::io::Write;
use std::path::{Path, PathBuf};

/// An output file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {message}")]
pub struct WriteError {
    pub path: String,
    pub message: String,
}

impl WriteError {
    fn new(path: &Path, message: impl Into<String>) -> Self {
        Self {
            path: path.display().to_string(),
            message: message.into(),
        }
    }
}

/// Bytes the probe writes and syncs: enough that a full file system refuses them (a sync of
/// delayed allocation reports ENOSPC even where the write itself succeeded).
const PROBE_BYTES: usize = 4096;

/// The folder a file path's file goes into ("." for a bare name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// A device or pipe (e.g. /dev/stdout, /dev/null): written in place, not replaced by a rename.
fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// The closest existing folder at or above `dir`, or why there is none: a regular file on
/// the way (`FILE/sub`).
fn existing_folder(dir: &Path) -> Result<PathBuf, String> {
    let mut p = dir.to_path_buf();
    loop {
        match std::fs::metadata(&p) {
            Ok(m) if m.is_dir() => return Ok(p),
            Ok(_) => return Err(format!("{} is a file, not a folder", p.display())),
            Err(_) => {}
        }
        match p.parent() {
            Some(up) if !up.as_os_str().is_empty() => p = up.to_path_buf(),
            _ => return Ok(PathBuf::from(".")),
        }
    }
}

/// Writes and syncs a temporary file in `dir` and removes it: the write and the space to
/// write, tried before the work.
fn probe_folder(dir: &Path) -> Result<(), String> {
    let strip = |e: std::io::Error| e.kind().to_string();
    let mut tmp = tempfile::Builder::new()
        .prefix(".rrfit-probe-")
        .tempfile_in(dir)
        .map_err(strip)?;
    tmp.write_all(&[0u8; PROBE_BYTES]).map_err(strip)?;
    tmp.as_file().sync_all().map_err(strip)?;
    tmp.close().map_err(strip)
}

/// A write of no bytes: a device that refuses every write (/dev/full) says so, a terminal or
/// /dev/null takes it; nothing appears in the output.
#[cfg(unix)]
fn probe_special(path: &Path) -> Result<(), String> {
    use std::os::unix::fs::FileTypeExt;
    let kind = std::fs::metadata(path).map_err(|e| e.kind().to_string())?;
    if kind.file_type().is_fifo() {
        // Opening a pipe for writing waits for its reader.
        return Ok(());
    }
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| e.kind().to_string())?;
    f.write(&[]).map(|_| ()).map_err(|e| e.kind().to_string())
}

#[cfg(not(unix))]
fn probe_special(_path: &Path) -> Result<(), String> {
    Ok(())
}

/// Why the message of a failed check says nothing was written.
fn before_work(message: String) -> String {
    format!("{message} (found before the work started; nothing was written)")
}

/// Checks before the work that [`write_atomic`] can write `path`: its folder exists and takes
/// a synced file, the path is not a folder, and a device there takes writes.
pub fn check_file_target(path: &Path) -> Result<(), WriteError> {
    let fail = |m: String| WriteError::new(path, before_work(m));
    if path.is_dir() {
        return Err(fail(format!("{} is a folder", path.display())));
    }
    if is_special(path) {
        return probe_special(path).map_err(fail);
    }
    let dir = folder_of(path);
    let found = existing_folder(dir).map_err(&fail)?;
    if found != dir {
        return Err(fail(format!(
            "the folder {} does not exist (create it first)",
            dir.display()
        )));
    }
    probe_folder(dir).map_err(fail)
}

/// Checks before the work that the output folder `dir` exists or can be made and takes a
/// synced file; nothing is created (the probe is tried in the closest existing folder).
pub fn check_folder_target(dir: &Path) -> Result<(), WriteError> {
    let fail = |m: String| WriteError::new(dir, before_work(m));
    let found = existing_folder(dir).map_err(&fail)?;
    probe_folder(&found).map_err(fail)
}

/// Creates the output folder `dir` (and its parents) when missing.
pub fn create_folder(dir: &Path) -> Result<(), WriteError> {
    std::fs::create_dir_all(dir).map_err(|e| WriteError::new(dir, e.to_string()))
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename; the
/// temporary file is removed whenever a step fails. A device or pipe at `path` (/dev/stdout)
/// is written in place.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let strip = |e: std::io::Error| WriteError::new(path, e.kind().to_string());
    if is_special(path) {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(strip)?;
        return f.write_all(bytes).and_then(|()| f.flush()).map_err(strip);
    }
    let dir = folder_of(path);
    if !dir.is_dir() {
        return Err(WriteError::new(
            path,
            format!(
                "the folder {} does not exist (create it first)",
                dir.display()
            ),
        ));
    }
    // Dropping `tmp` on any error below removes the temporary file.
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

/// serde_json writes a non-finite number as null: these read null back as +inf (a delta or a
/// condition number that was not finite), for `#[serde(deserialize_with = ...)]`.
pub mod nonfinite {
    use serde::{Deserialize, Deserializer};

    /// A number, null read as infinity (an infinite delta or condition number).
    pub fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }

    /// A number, null read as NaN (a value that is not defined, such as a correlation).
    pub fn nan_f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// The default of an absent delta or condition number.
    pub fn infinity() -> f64 {
        f64::INFINITY
    }

    /// The default of an absent time.
    pub fn nan() -> f64 {
        f64::NAN
    }

    pub fn pairs<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(f64, f64)>, D::Error> {
        let v = Vec::<(Option<f64>, Option<f64>)>::deserialize(d)?;
        let inf = |x: Option<f64>| x.unwrap_or(f64::INFINITY);
        Ok(v.into_iter().map(|(a, b)| (inf(a), inf(b))).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .expect("read dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn a_path_under_a_regular_file_fails_the_check_and_writes_nothing() {
        let dir = tempfile::tempdir().expect("tempdir");
        let file = dir.path().join("FILE");
        std::fs::write(&file, "x").expect("write");
        let e = check_file_target(&file.join("sub")).expect_err("under a file");
        assert!(e.message.contains("is a file, not a folder"), "{e}");
        let e = check_folder_target(&file.join("sub/deeper")).expect_err("under a file");
        assert!(e.message.contains("is a file, not a folder"), "{e}");
        assert_eq!(leftovers(dir.path()), ["FILE"]);
        assert_eq!(std::fs::read_to_string(&file).expect("read"), "x");
    }

    #[test]
    fn a_missing_folder_may_be_an_output_folder_but_not_a_files_folder() {
        let dir = tempfile::tempdir().expect("tempdir");
        let new = dir.path().join("a/b");
        check_folder_target(&new).expect("a folder that can be created");
        assert!(!new.exists(), "the check creates nothing");
        let e = check_file_target(&new.join("r.json")).expect_err("no folder");
        assert!(e.message.contains("does not exist"), "{e}");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_full_device_fails_the_check_and_the_write_and_stays_a_device() {
        let full = Path::new("/dev/full");
        let e = check_file_target(full).expect_err("/dev/full refuses writes");
        assert!(e.message.contains("no storage space"), "{e}");
        let e = write_atomic(full, b"report").expect_err("/dev/full refuses writes");
        assert!(e.message.contains("no storage space"), "{e}");
        assert!(is_special(full), "/dev/full was not replaced by a file");
        check_file_target(Path::new("/dev/null")).expect("/dev/null takes writes");
    }
}
