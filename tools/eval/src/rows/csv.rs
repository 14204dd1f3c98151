//! Result rows as CSV: appended row by row while a batch runs (each row one flushed write),
//! read back with a partial last line (a crash mid-write) ignored.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use rulesim_schemas::batch::{BatchRow, Cell, ColumnDef, ROW_VERSION, RowLayout};

use super::{Columns, ResultsFile, RowFailure, RowsError, io_error};

/// One CSV record of texts, with its newline.
fn record_bytes<I: AsRef<[u8]>>(fields: impl IntoIterator<Item = I>) -> Result<Vec<u8>, String> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    w.write_record(fields).map_err(|e| e.to_string())?;
    w.into_inner().map_err(|e| e.error().to_string())
}

/// The header line of a CSV results file of `layout` (with its newline).
pub(crate) fn header_line(layout: &RowLayout) -> String {
    let names: Vec<String> = layout.columns().into_iter().map(|c| c.name).collect();
    String::from_utf8(record_bytes(&names).unwrap_or_default()).unwrap_or_default()
}

/// One row as CSV bytes in `layout`, with its newline.
pub(crate) fn row_bytes(layout: &RowLayout, row: &BatchRow) -> Result<Vec<u8>, String> {
    let cells = layout.cells(row).map_err(|e| e.to_string())?;
    record_bytes(cells.iter().map(Cell::to_text))
}

/// The rows of several groups as one CSV text: a first column `label_column` holding each
/// group's label, then the result-row columns of `layout` (the row macro's fields and the
/// rules', as in a results file), every record written and quoted as a results file's (`rulesim
/// study`'s `study.csv`).
pub fn labelled_csv(
    label_column: &str,
    layout: &RowLayout,
    groups: &[(&str, &[BatchRow])],
) -> Result<String, RowsError> {
    let names = std::iter::once(label_column.to_string())
        .chain(layout.columns().into_iter().map(|c| c.name));
    let mut bytes = record_bytes(names).map_err(RowsError::Csv)?;
    for (label, rows) in groups {
        for r in *rows {
            let cells = layout
                .cells(r)
                .map_err(|e| RowsError::Csv(format!("{label}: row {}: {e}", r.key)))?;
            let texts = std::iter::once(label.to_string()).chain(cells.iter().map(Cell::to_text));
            bytes.extend(record_bytes(texts).map_err(RowsError::Csv)?);
        }
    }
    String::from_utf8(bytes).map_err(|e| RowsError::Csv(e.to_string()))
}

/// Appends rows to a CSV results file, one flushed write per row, in one layout.
pub struct CsvAppender {
    file: File,
    path: PathBuf,
    layout: RowLayout,
}

impl CsvAppender {
    /// Opens for appending rows of `layout`: creates the file with the header if missing; if
    /// it exists, checks that its header is the layout's (error naming file and expected
    /// columns; a file of another version or rule set is [`rewrite_csv`]'s or the caller's to
    /// handle) and, if the file ends inside a line (a crash mid-write), truncates that partial
    /// line so appends stay well-formed.
    pub fn open(path: &Path, layout: &RowLayout) -> Result<CsvAppender, RowsError> {
        let _span = tracing::info_span!("csv_open", path = %path.display()).entered();
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(io_error("opening", path))?;
        let mut data = Vec::new();
        file.read_to_end(&mut data)
            .map_err(io_error("reading", path))?;
        let header = header_line(layout);
        let keep = if data.is_empty()
            || header.as_bytes().starts_with(&data) && data.len() < header.len()
        {
            // new, or a crash while the header was written
            file.set_len(0)
                .and_then(|()| file.seek(SeekFrom::Start(0)))
                .and_then(|_| file.write_all(header.as_bytes()))
                .map_err(io_error("writing the header of", path))?;
            header.len() as u64
        } else {
            let scan = scan_csv(path, &data)?;
            if format!("{}\n", scan.header.join(",")) != header {
                return Err(RowsError::Csv(format!(
                    "{}:1: the header must be the columns {}, found {}",
                    path.display(),
                    header.trim_end(),
                    scan.header.join(",")
                )));
            }
            if let Some(partial) = &scan.partial {
                tracing::warn!(
                    "{}:{}: cutting off an incomplete last line ({} of {} fields)",
                    path.display(),
                    partial.line,
                    partial.fields,
                    scan.header.len()
                );
            }
            scan.complete_len
        };
        file.set_len(keep).map_err(io_error("truncating", path))?;
        file.seek(SeekFrom::End(0))
            .map_err(io_error("seeking the end of", path))?;
        file.sync_data().ok();
        Ok(CsvAppender {
            file,
            path: path.to_path_buf(),
            layout: layout.clone(),
        })
    }

    /// Appends one row and flushes it to the OS (nothing is lost if the process dies after).
    pub fn append(&mut self, row: &BatchRow) -> Result<(), RowsError> {
        let bytes = row_bytes(&self.layout, row).map_err(|e| {
            RowsError::Csv(format!("{}: row {}: {e}", self.path.display(), row.key))
        })?;
        self.file
            .write_all(&bytes)
            .and_then(|()| self.file.flush())
            .map_err(io_error("appending to", &self.path))
    }
}

struct Partial {
    line: u64,
    fields: usize,
}

struct Scan {
    /// The header's column names.
    header: Vec<String>,
    records: Vec<(u64, csv::StringRecord)>,
    /// Byte length of the header and every complete row.
    complete_len: u64,
    partial: Option<Partial>,
}

/// Parses a CSV results file's records and header; finds a partial last line.
fn scan_csv(path: &Path, data: &[u8]) -> Result<Scan, RowsError> {
    let located =
        |line: u64, what: String| RowsError::Csv(format!("{}:{line}: {what}", path.display()));
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(data);
    let mut rec = csv::ByteRecord::new();
    let mut records: Vec<(u64, csv::ByteRecord)> = Vec::new();
    let mut ends = Vec::new();
    let mut first = true;
    let mut header = Vec::new();
    loop {
        let start_line = rdr.position().line();
        let more = rdr
            .read_byte_record(&mut rec)
            .map_err(|e| located(start_line, format!("not CSV: {e}")))?;
        if !more {
            break;
        }
        let line = rec.position().map_or(start_line, csv::Position::line);
        if first {
            first = false;
            header = rec
                .iter()
                .map(|f| String::from_utf8(f.to_vec()))
                .collect::<Result<_, _>>()
                .map_err(|e| located(1, format!("invalid UTF-8 in the header ({e})")))?;
            ends.push(rdr.position().byte());
            continue;
        }
        records.push((line, rec.clone()));
        ends.push(rdr.position().byte());
    }
    let total = data.len() as u64;
    let mut complete_len = ends.last().copied().unwrap_or(0).min(total);
    let mut partial = None;
    if let Some((line, last)) = records.last() {
        let starts = ends[ends.len() - 2];
        // a cut inside a quoted field that contains a newline can end at a newline and still
        // give every field: then the last record's text has an odd number of quotes (a
        // well-formed record has an even number: each quoted field opens and closes, inner
        // quotes are doubled)
        let tail = usize::try_from(starts).map_or(&[][..], |s| &data[s.min(data.len())..]);
        let open_quote = tail.iter().filter(|&&b| b == b'"').count() % 2 == 1;
        let cut_char = std::str::from_utf8(last.as_slice()).is_err();
        if !data.ends_with(b"\n") || last.len() < header.len() || open_quote || cut_char {
            partial = Some(Partial {
                line: *line,
                fields: last.len(),
            });
            records.pop();
            complete_len = starts;
        }
    } else if first {
        return Err(RowsError::Csv(format!(
            "{}: empty (no header)",
            path.display()
        )));
    } else if !data.ends_with(b"\n") {
        // header without its newline: keep it and end the line
        complete_len = total;
    }
    let records = records
        .into_iter()
        .map(|(line, r)| {
            csv::StringRecord::from_byte_record(r)
                .map(|r| (line, r))
                .map_err(|e| located(line, format!("invalid UTF-8 ({e})")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Scan {
        header,
        records,
        complete_len,
        partial,
    })
}

/// Reads a CSV results file of any version this build reads; a malformed line is an error
/// with file:line and the column; an incomplete last line (no trailing newline, too few
/// fields) is ignored with a warning.
pub fn read_csv_file(path: &Path) -> Result<ResultsFile, RowsError> {
    let _span = tracing::info_span!("read_csv", path = %path.display()).entered();
    let data = rulesim_schemas::input::read_bytes(path, rulesim_schemas::input::MAX_DATA_BYTES)
        .map_err(io_error("reading", path))?;
    let scan = scan_csv(path, &data)?;
    if let Some(p) = &scan.partial {
        tracing::warn!(
            "{}:{}: ignoring an incomplete last line ({} of {} fields; a batch interrupted mid-write?)",
            path.display(),
            p.line,
            p.fields,
            scan.header.len()
        );
    }
    let names: Vec<&str> = scan.header.iter().map(String::as_str).collect();
    let columns = Columns::of(&names).map_err(|(e, versioned)| {
        // a later version's header: its rows say which
        if versioned
            && let Some((line, rec)) = scan.records.first()
            && let Some(Ok(found)) = rec.get(0).map(str::parse::<u32>)
            && found != ROW_VERSION
        {
            return RowsError::Version {
                path: format!("{}:{line}", path.display()),
                found,
            };
        }
        RowsError::Csv(format!(
            "{}:1: not a rulesim results file: {e}",
            path.display()
        ))
    })?;
    let defs = columns.defs();
    let mut rows = Vec::with_capacity(scan.records.len());
    for (line, rec) in &scan.records {
        let at = |what: String| RowsError::Csv(format!("{}:{line}: {what}", path.display()));
        let cells = cells_of(rec, &defs).map_err(at)?;
        rows.push(columns.row(cells).map_err(|e| match e {
            RowFailure::Version(found) => RowsError::Version {
                path: format!("{}:{line}", path.display()),
                found,
            },
            RowFailure::Bad(what) => at(what),
        })?);
    }
    Ok(columns.file(rows))
}

/// A record's cells, parsed as the columns say.
fn cells_of(rec: &csv::StringRecord, columns: &[ColumnDef]) -> Result<Vec<Cell>, String> {
    if rec.len() != columns.len() {
        return Err(format!(
            "{} fields, expected {} ({})",
            rec.len(),
            columns.len(),
            columns
                .iter()
                .map(|c| c.name.as_str())
                .collect::<Vec<_>>()
                .join(",")
        ));
    }
    rec.iter()
        .zip(columns)
        .map(|(text, c)| Cell::parse(c.kind, text).map_err(|e| format!("column {}: {e}", c.name)))
        .collect()
}

/// The rows of [`read_csv_file`].
pub fn read_csv(path: &Path) -> Result<Vec<BatchRow>, RowsError> {
    read_csv_file(path).map(|f| f.rows)
}

/// Writes `rows` as a CSV results file of `layout` in place of `path`, atomically (a temp
/// file beside it, then a rename): how a batch upgrades a file of an older version before it
/// appends to it.
pub fn rewrite_csv(path: &Path, layout: &RowLayout, rows: &[BatchRow]) -> Result<(), RowsError> {
    let mut bytes = header_line(layout).into_bytes();
    for r in rows {
        bytes.extend(
            row_bytes(layout, r)
                .map_err(|e| RowsError::Csv(format!("{}: row {}: {e}", path.display(), r.key)))?,
        );
    }
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    let written = File::create(&tmp)
        .and_then(|mut f| f.write_all(&bytes).and_then(|()| f.sync_all()))
        .map_err(io_error("writing", &tmp))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(io_error("replacing", path)));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
