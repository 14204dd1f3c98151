//! Writing recordings frame by frame, flushed as they are written, so that a crash keeps every
//! completed tick.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use rulesim_schemas::recording::{Frame, encode_frame, encode_preamble};

/// An open recording file.
pub struct RecordingWriter {
    path: PathBuf,
    out: BufWriter<File>,
}

impl RecordingWriter {
    /// Creates the file and writes the preamble.
    pub fn create(path: &Path) -> Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let file = File::create(path)
            .with_context(|| format!("cannot create recording {}", path.display()))?;
        let mut w = Self {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
        };
        w.out
            .write_all(&encode_preamble())
            .with_context(|| format!("cannot write {}", w.path.display()))?;
        Ok(w)
    }

    /// Appends a frame and flushes it to the OS.
    pub fn write(&mut self, frame: &Frame) -> Result<()> {
        self.out
            .write_all(&encode_frame(frame))
            .and_then(|()| self.out.flush())
            .with_context(|| format!("cannot write recording {}", self.path.display()))
    }

    /// Flushes and syncs the file.
    pub fn finish(mut self) -> Result<()> {
        self.out.flush()?;
        self.out
            .get_ref()
            .sync_all()
            .with_context(|| format!("cannot sync {}", self.path.display()))
    }
}
