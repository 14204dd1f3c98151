//! Writing recordings frame by frame, flushed as they are written, so that a crash keeps every
//! completed tick.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use rulesim_schemas::recording::{Frame, encode_frame, encode_preamble};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The folder could not be created.
    #[error("cannot create {}: {err}", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        err: std::io::Error,
    },
    /// The file could not be created.
    #[error("cannot create recording {}: {err}", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        err: std::io::Error,
    },
    /// A frame could not be written.
    #[error("cannot write recording {}: {err}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        err: std::io::Error,
    },
    /// The file could not be synced.
    #[error("cannot sync {}: {err}", path.display())]
    Sync {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        err: std::io::Error,
    },
}

/// The path a request may write to: inside `data_dir` (relative paths are taken relative to the
/// server's working folder), without `..`, and with no symbolic link among its existing folders
/// leading out of it.
/// Returns the path to write (absolute); folders missing below `data_dir` may be created.
pub fn inside_data_dir(data_dir: &Path, path: &Path) -> Result<PathBuf, String> {
    let data = data_dir.canonicalize().map_err(|e| {
        format!(
            "the server's data directory {} is not usable: {e}",
            data_dir.display()
        )
    })?;
    if path
        .components()
        .any(|c| matches!(c, std::path::Component::ParentDir))
    {
        return Err(format!(
            "{}: a path the server writes may not contain '..'",
            path.display()
        ));
    }
    let full = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map_err(|e| format!("cannot read the working folder: {e}"))?
            .join(path)
    };
    // the deepest part that exists, with its links resolved, must lie inside
    let mut existing = full.as_path();
    while !existing.exists() {
        match existing.parent() {
            Some(p) => existing = p,
            None => break,
        }
    }
    let resolved = existing
        .canonicalize()
        .map_err(|e| format!("{}: {e}", existing.display()))?;
    if !resolved.starts_with(&data) {
        return Err(format!(
            "{} is outside the server's data directory {} (rulesim serve --data-dir)",
            path.display(),
            data.display()
        ));
    }
    Ok(full)
}

/// An open recording file.
pub struct RecordingWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl RecordingWriter {
    /// Creates the file and writes the preamble.
    pub fn create(path: &Path) -> Result<Self, RecordError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|err| RecordError::CreateDir {
                path: dir.to_path_buf(),
                err,
            })?;
        }
        let file = File::create(path).map_err(|err| RecordError::Create {
            path: path.to_path_buf(),
            err,
        })?;
        let mut w = Self {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
        };
        w.out
            .write_all(&encode_preamble())
            .map_err(|err| RecordError::Write {
                path: w.path.clone(),
                err,
            })?;
        Ok(w)
    }

    /// Appends a frame and flushes it to the OS.
    pub fn write(&mut self, frame: &Frame) -> Result<(), RecordError> {
        self.out
            .write_all(&encode_frame(frame))
            .and_then(|()| self.out.flush())
            .map_err(|err| RecordError::Write {
                path: self.path.clone(),
                err,
            })
    }

    /// Flushes and syncs the file.
    pub fn finish(mut self) -> Result<(), RecordError> {
        self.out.flush().map_err(|err| RecordError::Write {
            path: self.path.clone(),
            err,
        })?;
        self.out
            .get_ref()
            .sync_all()
            .map_err(|err| RecordError::Sync {
                path: self.path.clone(),
                err,
            })
    }
}

#[cfg(test)]
mod data_dir_tests {
    use super::*;

    #[test]
    fn writes_stay_inside_the_data_directory() {
        let base = std::env::temp_dir().join(format!("rulesim-datadir-{}", std::process::id()));
        let data = base.join("data");
        std::fs::create_dir_all(data.join("sub")).unwrap();
        std::fs::create_dir_all(base.join("elsewhere")).unwrap();
        // inside, also through folders that do not exist yet
        let p = data.join("sub/new/x.rsrec");
        assert_eq!(inside_data_dir(&data, &p).unwrap(), p);
        // outside, with `..`, and through a link that leads out
        let e = inside_data_dir(&data, &base.join("elsewhere/x.rsrec")).unwrap_err();
        assert!(e.contains("is outside the server's data directory"), "{e}");
        let e = inside_data_dir(&data, &data.join("../elsewhere/x.rsrec")).unwrap_err();
        assert!(e.contains("may not contain '..'"), "{e}");
        std::os::unix::fs::symlink(base.join("elsewhere"), data.join("link")).unwrap();
        let e = inside_data_dir(&data, &data.join("link/x.rsrec")).unwrap_err();
        assert!(e.contains("is outside"), "{e}");
        let e = inside_data_dir(&base.join("missing"), &p).unwrap_err();
        assert!(e.contains("data directory"), "{e}");
        std::fs::remove_dir_all(&base).unwrap();
    }
}
