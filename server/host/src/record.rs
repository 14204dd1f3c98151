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
