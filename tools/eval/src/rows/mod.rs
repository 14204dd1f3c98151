//! Result-row files: one [`BatchRow`] per episode, as CSV (appended row by row while a batch
//! runs, crash-tolerant; [`csv`]) and Parquet (written at once, atomically; [`parquet`]).
//!
//! Both formats carry the columns of a [`RowLayout`] (`rulesim_schemas::batch`: the one
//! definition of the row; its rules' columns come from the batch's rule set), in its order,
//! with every row's `row_version` first. Parquet types: strings `BYTE_ARRAY (UTF8)`, bools
//! `BOOLEAN`, `u32` `INT32 (INTEGER(32,false))`, `u64` `INT64 (INTEGER(64,false))` (stored
//! bit-cast, so the whole unsigned range round-trips), `f64` `DOUBLE`; every column `required`
//! except the first-violation ticks (`optional`, null without a violation); no compression.
//!
//! Files of result-row version 1 (rulesim before the per-rule columns; [`v1`]) are read as
//! rows of today's version: their rules' counts from `violations_json`, no first ticks. A
//! batch resumes one by rewriting it in today's version first ([`csv::rewrite_csv`]). A file
//! of any other version is refused naming both versions.
//!
//! A CSV file is well-formed when every row ends with a newline; [`CsvAppender::append`]
//! writes whole rows and flushes them, so a crash leaves at most one partial last line, which
//! [`read_csv`] ignores (with a warning) and [`CsvAppender::open`] cuts off before appending.

pub mod csv;
pub mod parquet;
#[cfg(test)]
mod tests;
pub mod v1;

use std::path::Path;

use rulesim_schemas::batch::{
    BatchRow, Cell, ColumnDef, LayoutError, OLDEST_ROW_VERSION, ROW_VERSION, RowError, RowLayout,
    VERSION_COLUMN,
};

pub use self::csv::{CsvAppender, labelled_csv, read_csv, read_csv_file, rewrite_csv};
pub use self::parquet::{read_parquet, read_parquet_file, write_parquet};

/// Why a results file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum RowsError {
    /// A file operation failed.
    #[error("{action} {path}: {cause}")]
    Io {
        /// What was attempted: "reading", "opening", "creating", "truncating", "appending to".
        action: &'static str,
        /// The file.
        path: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// A CSV file is not a results file or has a bad row: "file:line: ...".
    #[error("{0}")]
    Csv(String),
    /// A Parquet file could not be written.
    #[error("writing {path}: {message}")]
    WriteParquet {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// A Parquet file could not be read.
    #[error("reading {path}: {message}")]
    ReadParquet {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// A results file of a result-row version this build does not read.
    #[error(
        "{path}: written as result-row version {found}, this rulesim ({}) reads versions {OLDEST_ROW_VERSION} to {ROW_VERSION}: read or resume it with the rulesim that wrote it (its tool_version column), or choose another --out for a new batch",
        env!("CARGO_PKG_VERSION")
    )]
    Version {
        /// The file (with the line for CSV).
        path: String,
        /// The version it was written as.
        found: u32,
    },
    /// Neither `.csv` nor `.parquet`.
    #[error("{0}: unknown results format (expected a .csv or .parquet file)")]
    Format(String),
}

pub(crate) fn io_error(
    action: &'static str,
    path: &Path,
) -> impl FnOnce(std::io::Error) -> RowsError {
    let path = path.display().to_string();
    move |cause| RowsError::Io {
        action,
        path,
        cause,
    }
}

/// A results file as read: the rows in today's form and the layout they were in.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultsFile {
    /// The result-row version the file was written as.
    pub version: u32,
    /// Its columns as today's version names them (for version 1: its rules in
    /// [`v1::rule_order`]).
    pub layout: RowLayout,
    /// The rows, in file order.
    pub rows: Vec<BatchRow>,
}

/// The columns a file has: version 1's or a layout of today's (by their names).
pub(crate) enum Columns {
    /// Result-row version 1 ([`v1`]).
    V1,
    /// Today's version.
    Today(RowLayout),
}

/// Why a file's row could not be read.
pub(crate) enum RowFailure {
    /// It is a row of another version.
    Version(u32),
    /// What else is wrong.
    Bad(String),
}

impl Columns {
    /// The columns with these names; `Err` with what is wrong when they are neither version's,
    /// and, if their first column is `row_version`, that they may be a later version's.
    pub(crate) fn of(names: &[&str]) -> Result<Columns, (LayoutError, bool)> {
        if v1::is_v1(names) {
            return Ok(Columns::V1);
        }
        RowLayout::from_names(names)
            .map(Columns::Today)
            .map_err(|e| (e, names.first() == Some(&VERSION_COLUMN)))
    }

    /// The columns, in order.
    pub(crate) fn defs(&self) -> Vec<ColumnDef> {
        match self {
            Columns::V1 => v1::columns(),
            Columns::Today(l) => l.columns(),
        }
    }

    /// The row of one record's cells.
    pub(crate) fn row(&self, cells: Vec<Cell>) -> Result<BatchRow, RowFailure> {
        match self {
            Columns::V1 => v1::row(cells).map_err(RowFailure::Bad),
            Columns::Today(l) => l.row(cells).map_err(|e| match e {
                RowError::Version { found } => RowFailure::Version(found),
                e => RowFailure::Bad(e.to_string()),
            }),
        }
    }

    /// The file of these rows.
    pub(crate) fn file(self, rows: Vec<BatchRow>) -> ResultsFile {
        match self {
            Columns::V1 => ResultsFile {
                version: 1,
                layout: v1::rule_order(&rows),
                rows,
            },
            Columns::Today(layout) => ResultsFile {
                version: ROW_VERSION,
                layout,
                rows,
            },
        }
    }
}

/// By extension (.csv or .parquet); anything else is an error.
pub fn read_results(path: &Path) -> Result<ResultsFile, RowsError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("csv") => read_csv_file(path),
        Some("parquet") => read_parquet_file(path),
        _ => Err(RowsError::Format(path.display().to_string())),
    }
}

/// The rows of [`read_results`].
pub fn read_rows(path: &Path) -> Result<Vec<BatchRow>, RowsError> {
    read_results(path).map(|f| f.rows)
}
