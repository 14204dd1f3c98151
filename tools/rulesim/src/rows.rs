//! Result-row files: one [`BatchRow`] per episode, as CSV (appended row by row while a batch
//! runs, crash-tolerant) and Parquet (written at once, atomically).
//!
//! Both formats carry the fields of [`BatchRow`] as columns in field order
//! ([`CSV_COLUMNS`]). Parquet types: strings `BYTE_ARRAY (UTF8)`, bools `BOOLEAN`, `u32`
//! `INT32 (INTEGER(32,false))`, `u64` `INT64 (INTEGER(64,false))` (stored bit-cast, so the
//! whole unsigned range round-trips), `f64` `DOUBLE`; every column `required`, no compression.
//!
//! A CSV file is well-formed when every row ends with a newline; [`CsvAppender::append`]
//! writes whole rows and flushes them, so a crash leaves at most one partial last line, which
//! [`read_csv`] ignores (with a warning) and [`CsvAppender::open`] cuts off before appending.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, anyhow, bail};
use parquet::basic::Compression;
use parquet::column::reader::get_typed_column_reader;
use parquet::data_type::{
    BoolType, ByteArray, ByteArrayType, DataType, DoubleType, Int32Type, Int64Type,
};
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, RowGroupReader};
use parquet::file::serialized_reader::SerializedFileReader;
use parquet::file::writer::{SerializedFileWriter, SerializedRowGroupWriter};
use parquet::schema::parser::parse_message_type;
use rulesim_schemas::batch::BatchRow;

/// Lists the columns once: name and kind, in `BatchRow` field order. Generates
/// [`CSV_COLUMNS`], the Parquet schema and the column writers/readers.
macro_rules! columns {
    ($($name:ident : $kind:ident),* $(,)?) => {
        /// The column names of result-row files: the fields of [`BatchRow`], in order.
        pub const CSV_COLUMNS: &[&str] = &[$(stringify!($name)),*];

        fn parquet_schema() -> String {
            let mut s = String::from("message batch_row {\n");
            $( s.push_str(&format!("  required {} {}{};\n", $kind::PARQUET.0, stringify!($name), $kind::PARQUET.1)); )*
            s.push('}');
            s
        }

        fn write_columns(rg: &mut SerializedRowGroupWriter<'_, File>, rows: &[BatchRow]) -> Result<()> {
            $(
                let values: Vec<_> = rows.iter().map(|r| $kind::to_parquet(&r.$name)).collect();
                write_column::<<$kind as Column>::Physical>(rg, &values)
                    .with_context(|| format!("column {}", stringify!($name)))?;
            )*
            Ok(())
        }

        fn read_row_group(rg: &dyn RowGroupReader, rows: &mut Vec<BatchRow>) -> Result<()> {
            let n = usize::try_from(rg.metadata().num_rows()).context("row count")?;
            let mut idx = 0usize;
            $(
                let $name: Vec<<<$kind as Column>::Physical as DataType>::T> =
                    read_column::<<$kind as Column>::Physical>(rg, idx, n)
                        .with_context(|| format!("column {}", stringify!($name)))?;
                idx += 1;
            )*
            let _ = idx;
            for i in 0..n {
                rows.push(BatchRow {
                    $( $name: $kind::from_parquet(&$name[i])
                        .with_context(|| format!("row {}, column {}", rows.len() + 1, stringify!($name)))?, )*
                });
            }
            Ok(())
        }
    };
}

columns! {
    key: Str,
    scenario_set: Str,
    scenario: Str,
    ego: U32,
    variant: Str,
    iterations: U32,
    seed: U64,
    status: Str,
    outcome: Str,
    reason: Str,
    collided: Bool,
    reached_goal: Bool,
    steps: U64,
    sim_time_s: F64,
    violations_zipper: U32,
    violations_safe_distance: U32,
    violations_collision: U32,
    violations_json: Str,
    planning_ms_mean: F64,
    planning_ms_max: F64,
    iterations_per_s: F64,
    final_digest: Str,
    recording: Str,
    rule_set: Str,
    tool_version: Str,
}

/// How one Rust field type maps to a Parquet column.
trait Column {
    type Rust;
    type Physical: DataType;
    /// Physical type and logical annotation.
    const PARQUET: (&'static str, &'static str);
    fn to_parquet(v: &Self::Rust) -> <Self::Physical as DataType>::T;
    fn from_parquet(v: &<Self::Physical as DataType>::T) -> Result<Self::Rust>;
}

struct Str;
struct Bool;
struct U32;
struct U64;
struct F64;

impl Column for Str {
    type Rust = String;
    type Physical = ByteArrayType;
    const PARQUET: (&'static str, &'static str) = ("binary", " (UTF8)");
    fn to_parquet(v: &String) -> ByteArray {
        ByteArray::from(v.as_bytes().to_vec())
    }
    fn from_parquet(v: &ByteArray) -> Result<String> {
        String::from_utf8(v.data().to_vec()).map_err(|_| anyhow!("not UTF-8"))
    }
}

impl Column for Bool {
    type Rust = bool;
    type Physical = BoolType;
    const PARQUET: (&'static str, &'static str) = ("boolean", "");
    fn to_parquet(v: &bool) -> bool {
        *v
    }
    fn from_parquet(v: &bool) -> Result<bool> {
        Ok(*v)
    }
}

impl Column for U32 {
    type Rust = u32;
    type Physical = Int32Type;
    const PARQUET: (&'static str, &'static str) = ("int32", " (INTEGER(32,false))");
    fn to_parquet(v: &u32) -> i32 {
        i32::from_ne_bytes(v.to_ne_bytes())
    }
    fn from_parquet(v: &i32) -> Result<u32> {
        Ok(u32::from_ne_bytes(v.to_ne_bytes()))
    }
}

impl Column for U64 {
    type Rust = u64;
    type Physical = Int64Type;
    const PARQUET: (&'static str, &'static str) = ("int64", " (INTEGER(64,false))");
    fn to_parquet(v: &u64) -> i64 {
        i64::from_ne_bytes(v.to_ne_bytes())
    }
    fn from_parquet(v: &i64) -> Result<u64> {
        Ok(u64::from_ne_bytes(v.to_ne_bytes()))
    }
}

impl Column for F64 {
    type Rust = f64;
    type Physical = DoubleType;
    const PARQUET: (&'static str, &'static str) = ("double", "");
    fn to_parquet(v: &f64) -> f64 {
        *v
    }
    fn from_parquet(v: &f64) -> Result<f64> {
        Ok(*v)
    }
}

fn write_column<T: DataType>(
    rg: &mut SerializedRowGroupWriter<'_, File>,
    values: &[T::T],
) -> Result<()> {
    let mut col = rg
        .next_column()?
        .ok_or_else(|| anyhow!("schema has fewer columns than BatchRow"))?;
    col.typed::<T>().write_batch(values, None, None)?;
    col.close()?;
    Ok(())
}

fn read_column<T: DataType>(rg: &dyn RowGroupReader, idx: usize, n: usize) -> Result<Vec<T::T>> {
    let mut reader = get_typed_column_reader::<T>(rg.get_column_reader(idx)?);
    let mut values = Vec::with_capacity(n);
    while values.len() < n {
        let (records, _, _) = reader.read_records(n - values.len(), None, None, &mut values)?;
        if records == 0 {
            bail!("{} of {n} values", values.len());
        }
    }
    Ok(values)
}

/// The header line of a CSV results file (with its newline).
fn header_line() -> String {
    format!("{}\n", CSV_COLUMNS.join(","))
}

fn row_bytes(row: &BatchRow) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    w.serialize(row)?;
    w.into_inner().map_err(|e| anyhow!("{}", e.error()))
}

/// Appends rows to a CSV results file, one flushed write per row.
pub struct CsvAppender {
    file: File,
    path: PathBuf,
}

impl CsvAppender {
    /// Opens for appending: creates the file with the header if missing; if it exists, checks
    /// the header (error naming file and expected columns) and, if the file ends inside a line
    /// (a crash mid-write), truncates that partial line so appends stay well-formed.
    pub fn open(path: &Path) -> Result<CsvAppender> {
        let _span = tracing::info_span!("csv_open", path = %path.display()).entered();
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        let mut data = Vec::new();
        file.read_to_end(&mut data)
            .with_context(|| format!("reading {}", path.display()))?;
        let header = header_line();
        let keep = if data.is_empty()
            || header.as_bytes().starts_with(&data) && data.len() < header.len()
        {
            // new, or a crash while the header was written
            file.set_len(0)?;
            file.seek(SeekFrom::Start(0))?;
            file.write_all(header.as_bytes())?;
            header.len() as u64
        } else {
            let scan = scan_csv(path, &data)?;
            if let Some(partial) = &scan.partial {
                tracing::warn!(
                    "{}:{}: cutting off an incomplete last line ({} of {} fields)",
                    path.display(),
                    partial.line,
                    partial.fields,
                    CSV_COLUMNS.len()
                );
            }
            scan.complete_len
        };
        file.set_len(keep)
            .with_context(|| format!("truncating {}", path.display()))?;
        file.seek(SeekFrom::End(0))?;
        file.sync_data().ok();
        Ok(CsvAppender {
            file,
            path: path.to_path_buf(),
        })
    }

    /// Appends one row and flushes it to the OS (nothing is lost if the process dies after).
    pub fn append(&mut self, row: &BatchRow) -> Result<()> {
        let bytes = row_bytes(row).with_context(|| format!("row {}", row.key))?;
        self.file
            .write_all(&bytes)
            .and_then(|()| self.file.flush())
            .with_context(|| format!("appending to {}", self.path.display()))
    }
}

struct Partial {
    line: u64,
    fields: usize,
}

struct Scan {
    records: Vec<(u64, csv::StringRecord)>,
    /// Byte length of the header and every complete row.
    complete_len: u64,
    partial: Option<Partial>,
}

/// Parses a CSV results file's records: checks the header; finds a partial last line.
fn scan_csv(path: &Path, data: &[u8]) -> Result<Scan> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(data);
    let mut rec = csv::ByteRecord::new();
    let mut records: Vec<(u64, csv::ByteRecord)> = Vec::new();
    let mut ends = Vec::new();
    let mut first = true;
    loop {
        let start_line = rdr.position().line();
        let more = rdr
            .read_byte_record(&mut rec)
            .with_context(|| format!("{}:{start_line}: not CSV", path.display()))?;
        if !more {
            break;
        }
        let line = rec.position().map_or(start_line, csv::Position::line);
        if first {
            first = false;
            if rec.iter().ne(CSV_COLUMNS.iter().map(|c| c.as_bytes())) {
                bail!(
                    "{}:1: not a rulesim results file: the header must be the columns {}",
                    path.display(),
                    CSV_COLUMNS.join(",")
                );
            }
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
        if !data.ends_with(b"\n") || last.len() < CSV_COLUMNS.len() || open_quote || cut_char {
            partial = Some(Partial {
                line: *line,
                fields: last.len(),
            });
            records.pop();
            complete_len = starts;
        }
    } else if first {
        bail!("{}: empty (no header)", path.display());
    } else if !data.ends_with(b"\n") {
        // header without its newline: keep it and end the line
        complete_len = total;
    }
    let records = records
        .into_iter()
        .map(|(line, r)| {
            csv::StringRecord::from_byte_record(r)
                .map(|r| (line, r))
                .map_err(|e| anyhow!("{}:{line}: invalid UTF-8 ({e})", path.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Scan {
        records,
        complete_len,
        partial,
    })
}

/// Reads a CSV results file; a malformed line is an error with file:line and the column;
/// an incomplete last line (no trailing newline, too few fields) is ignored with a warning.
pub fn read_csv(path: &Path) -> Result<Vec<BatchRow>> {
    let _span = tracing::info_span!("read_csv", path = %path.display()).entered();
    let data = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let scan = scan_csv(path, &data)?;
    if let Some(p) = &scan.partial {
        tracing::warn!(
            "{}:{}: ignoring an incomplete last line ({} of {} fields; a batch interrupted mid-write?)",
            path.display(),
            p.line,
            p.fields,
            CSV_COLUMNS.len()
        );
    }
    let headers = csv::StringRecord::from(CSV_COLUMNS.to_vec());
    let mut rows = Vec::with_capacity(scan.records.len());
    for (line, rec) in &scan.records {
        if rec.len() != CSV_COLUMNS.len() {
            bail!(
                "{}:{line}: {} fields, expected {} ({})",
                path.display(),
                rec.len(),
                CSV_COLUMNS.len(),
                CSV_COLUMNS.join(",")
            );
        }
        let row: BatchRow = rec.deserialize(Some(&headers)).map_err(|e| {
            let column = match e.kind() {
                csv::ErrorKind::Deserialize { err, .. } => err
                    .field()
                    .and_then(|f| CSV_COLUMNS.get(usize::try_from(f).ok()?))
                    .map_or(String::new(), |c| format!(" column {c}:")),
                _ => String::new(),
            };
            let detail = match e.kind() {
                csv::ErrorKind::Deserialize { err, .. } => err.kind().to_string(),
                other => format!("{other:?}"),
            };
            anyhow!("{}:{line}:{column} {detail}", path.display())
        })?;
        rows.push(row);
    }
    Ok(rows)
}

/// Writes all rows as Parquet (one row group is fine), atomically (temp file + rename).
pub fn write_parquet(path: &Path, rows: &[BatchRow]) -> Result<()> {
    let _span =
        tracing::info_span!("write_parquet", path = %path.display(), rows = rows.len()).entered();
    let schema = Arc::new(parse_message_type(&parquet_schema()).context("Parquet schema")?);
    let props = Arc::new(
        WriterProperties::builder()
            .set_compression(Compression::UNCOMPRESSED)
            .set_created_by(format!("rulesim {}", env!("CARGO_PKG_VERSION")))
            .build(),
    );
    let name = path
        .file_name()
        .ok_or_else(|| anyhow!("{}: not a file path", path.display()))?;
    let tmp = path.with_file_name(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<()> {
        let file = File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut w = SerializedFileWriter::new(file, schema, props)?;
        let mut rg = w.next_row_group()?;
        write_columns(&mut rg, rows)?;
        rg.close()?;
        let file = w.into_inner()?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
            .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("writing {}", path.display()))
}

/// Reads a Parquet results file written by [`write_parquet`].
pub fn read_parquet(path: &Path) -> Result<Vec<BatchRow>> {
    let _span = tracing::info_span!("read_parquet", path = %path.display()).entered();
    let result = (|| -> Result<Vec<BatchRow>> {
        let file = File::open(path)?;
        let reader = SerializedFileReader::new(file)?;
        let fields = reader.metadata().file_metadata().schema().get_fields();
        let names: Vec<&str> = fields.iter().map(|f| f.name()).collect();
        if names != CSV_COLUMNS {
            bail!(
                "not a rulesim results file: the columns must be {}, found {}",
                CSV_COLUMNS.join(","),
                names.join(",")
            );
        }
        let mut rows = Vec::new();
        for i in 0..reader.num_row_groups() {
            let rg = reader.get_row_group(i)?;
            read_row_group(rg.as_ref(), &mut rows).with_context(|| format!("row group {i}"))?;
        }
        Ok(rows)
    })();
    result.with_context(|| format!("reading {}", path.display()))
}

/// By extension (.csv or .parquet); anything else is an error.
pub fn read_rows(path: &Path) -> Result<Vec<BatchRow>> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("csv") => read_csv(path),
        Some("parquet") => read_parquet(path),
        _ => bail!(
            "{}: unknown results format (expected a .csv or .parquet file)",
            path.display()
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rulesim-rows-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    pub(crate) fn row(key: &str) -> BatchRow {
        BatchRow {
            key: key.into(),
            scenario_set: "scenarios/merge".into(),
            scenario: "s1".into(),
            ego: 3,
            variant: "sa".into(),
            iterations: 200,
            seed: 0,
            status: "ok".into(),
            outcome: "goal".into(),
            reason: String::new(),
            collided: false,
            reached_goal: true,
            steps: 150,
            sim_time_s: 30.0,
            violations_zipper: 0,
            violations_safe_distance: 2,
            violations_collision: 0,
            violations_json: "{\"zipper\": 0, \"safe_distance\": 2}".into(),
            planning_ms_mean: 12.5,
            planning_ms_max: 40.25,
            iterations_per_s: 16000.0,
            final_digest: "00ff00ff00ff00ff".into(),
            recording: "rec/a.rsrec".into(),
            rule_set: "merge".into(),
            tool_version: "0.1.0".into(),
        }
    }

    #[test]
    fn columns_are_the_fields_in_order() {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(row("k")).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), CSV_COLUMNS.join(","));
        assert_eq!(header_line(), format!("{}\n", text.lines().next().unwrap()));
    }

    #[test]
    fn csv_append_reopen_and_read() {
        let d = tmpdir("append");
        let p = d.join("r.csv");
        let mut a = CsvAppender::open(&p).unwrap();
        a.append(&row("a")).unwrap();
        drop(a);
        let mut a = CsvAppender::open(&p).unwrap();
        a.append(&row("b")).unwrap();
        let rows = read_csv(&p).unwrap();
        assert_eq!(rows, vec![row("a"), row("b")]);
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text.matches(CSV_COLUMNS[0]).count(), 1, "one header");
    }

    #[test]
    fn truncated_csv_is_read_without_the_partial_row_and_repaired() {
        let d = tmpdir("trunc");
        let p = d.join("r.csv");
        let mut a = CsvAppender::open(&p).unwrap();
        a.append(&row("a")).unwrap();
        a.append(&row("b")).unwrap();
        drop(a);
        // a crash in the middle of the third row
        let third = row_bytes(&row("c")).unwrap();
        let mut f = OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(&third[..third.len() / 2]).unwrap();
        drop(f);
        assert_eq!(read_csv(&p).unwrap(), vec![row("a"), row("b")]);
        // also a cut just before the newline (all fields present)
        let mut a = CsvAppender::open(&p).unwrap();
        a.append(&row("c")).unwrap();
        drop(a);
        assert_eq!(read_csv(&p).unwrap(), vec![row("a"), row("b"), row("c")]);
        let len = std::fs::metadata(&p).unwrap().len();
        let f = OpenOptions::new().write(true).open(&p).unwrap();
        f.set_len(len - 1).unwrap();
        drop(f);
        assert_eq!(read_csv(&p).unwrap(), vec![row("a"), row("b")]);
        let mut a = CsvAppender::open(&p).unwrap();
        a.append(&row("d")).unwrap();
        assert_eq!(read_csv(&p).unwrap(), vec![row("a"), row("b"), row("d")]);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.ends_with('\n'));
        assert_eq!(text.lines().count(), 4);
    }

    #[test]
    fn partial_header_is_rewritten() {
        let d = tmpdir("hdr");
        let p = d.join("r.csv");
        std::fs::write(&p, &header_line().as_bytes()[..10]).unwrap();
        let mut a = CsvAppender::open(&p).unwrap();
        a.append(&row("a")).unwrap();
        assert_eq!(read_csv(&p).unwrap(), vec![row("a")]);
    }

    #[test]
    fn bad_header_and_bad_fields_name_file_line_column() {
        let d = tmpdir("bad");
        let p = d.join("r.csv");
        std::fs::write(&p, "a,b,c\n1,2,3\n").unwrap();
        let e = CsvAppender::open(&p).err().unwrap().to_string();
        assert!(
            e.contains("r.csv:1") && e.contains("key,scenario_set,scenario,ego"),
            "{e}"
        );
        let e = read_csv(&p).unwrap_err().to_string();
        assert!(e.contains("the header must be the columns"), "{e}");

        let mut text = header_line();
        text.push_str(&String::from_utf8(row_bytes(&row("a")).unwrap()).unwrap());
        text.push_str(
            &String::from_utf8(row_bytes(&row("b")).unwrap())
                .unwrap()
                .replace(",200,", ",lots,"),
        );
        text.push_str(&String::from_utf8(row_bytes(&row("c")).unwrap()).unwrap());
        std::fs::write(&p, &text).unwrap();
        let e = read_csv(&p).unwrap_err().to_string();
        assert!(e.contains("r.csv:3: column iterations:"), "{e}");

        let mut text = header_line();
        text.push_str("x,y\n");
        text.push_str(&String::from_utf8(row_bytes(&row("c")).unwrap()).unwrap());
        std::fs::write(&p, &text).unwrap();
        let e = read_csv(&p).unwrap_err().to_string();
        assert!(e.contains("r.csv:2: 2 fields, expected 25"), "{e}");
    }

    #[test]
    fn read_rows_by_extension() {
        let d = tmpdir("ext");
        let p = d.join("r.parquet");
        write_parquet(&p, &[row("a"), row("b")]).unwrap();
        assert_eq!(read_rows(&p).unwrap(), vec![row("a"), row("b")]);
        assert!(
            !std::fs::read_dir(&d).unwrap().any(|e| e
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains(".tmp"))
        );
        let e = read_rows(&d.join("r.json")).unwrap_err().to_string();
        assert!(
            e.contains("r.json") && e.contains(".csv or .parquet"),
            "{e}"
        );
        std::fs::write(d.join("x.parquet"), b"nope").unwrap();
        let e = format!("{:#}", read_rows(&d.join("x.parquet")).unwrap_err());
        assert!(e.contains("x.parquet"), "{e}");
        write_parquet(&p, &[]).unwrap();
        assert!(read_rows(&p).unwrap().is_empty());
    }

    fn awkward() -> impl Strategy<Value = String> {
        prop_oneof![
            "[a-z0-9/_.-]{0,12}",
            "[ ,\"\n\r\t'a-zé€😀\\\\]{0,16}",
            any::<String>(),
        ]
    }

    fn finite() -> impl Strategy<Value = f64> {
        prop_oneof![
            proptest::num::f64::NORMAL | proptest::num::f64::ZERO | proptest::num::f64::SUBNORMAL,
            0.0..1.0e4f64,
        ]
    }

    prop_compose! {
        fn any_row()(
            strs in proptest::collection::vec(awkward(), 14),
            ego in any::<u32>(), iterations in any::<u32>(), seed in any::<u64>(), steps in any::<u64>(),
            collided in any::<bool>(), reached_goal in any::<bool>(),
            vz in any::<u32>(), vs in any::<u32>(), vc in any::<u32>(),
            floats in proptest::collection::vec(finite(), 4),
        ) -> BatchRow {
            BatchRow {
                key: strs[0].clone(), scenario_set: strs[1].clone(), scenario: strs[2].clone(), ego,
                variant: strs[3].clone(), iterations, seed, status: strs[4].clone(),
                outcome: strs[5].clone(), reason: strs[6].clone(), collided, reached_goal, steps,
                sim_time_s: floats[0], violations_zipper: vz, violations_safe_distance: vs,
                violations_collision: vc, violations_json: strs[7].clone(),
                planning_ms_mean: floats[1], planning_ms_max: floats[2], iterations_per_s: floats[3],
                final_digest: strs[8].clone(), recording: strs[9].clone(), rule_set: strs[10].clone(),
                tool_version: strs[11].clone() + &strs[12] + &strs[13],
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// A crash at any byte: the reader gives a prefix of the rows, and after
        /// `CsvAppender::open` the next append is a well-formed row after that prefix.
        #[test]
        fn csv_cut_anywhere_reads_a_prefix_and_repairs(
            rows in proptest::collection::vec(any_row(), 1..5),
            extra in any_row(),
            cut in 0.0..1.0f64,
        ) {
            let d = tmpdir("cut");
            let c = d.join("r.csv");
            let _ = std::fs::remove_file(&c);
            let mut a = CsvAppender::open(&c).unwrap();
            for r in &rows {
                a.append(r).unwrap();
            }
            drop(a);
            let len = std::fs::metadata(&c).unwrap().len();
            let h = header_line().len() as u64;
            let at = h + ((len - h) as f64 * cut) as u64;
            OpenOptions::new().write(true).open(&c).unwrap().set_len(at).unwrap();
            let got = read_csv(&c).unwrap();
            prop_assert!(got.len() <= rows.len());
            prop_assert_eq!(&got[..], &rows[..got.len()]);
            let mut a = CsvAppender::open(&c).unwrap();
            a.append(&extra).unwrap();
            drop(a);
            let mut want = got.clone();
            want.push(extra);
            prop_assert_eq!(read_csv(&c).unwrap(), want);
        }

        #[test]
        fn csv_and_parquet_round_trip(rows in proptest::collection::vec(any_row(), 0..6)) {
            let d = tmpdir("prop");
            let c = d.join("r.csv");
            let _ = std::fs::remove_file(&c);
            let mut a = CsvAppender::open(&c).unwrap();
            for r in &rows {
                a.append(r).unwrap();
            }
            drop(a);
            prop_assert_eq!(&read_csv(&c).unwrap(), &rows);
            let p = d.join("r.parquet");
            write_parquet(&p, &rows).unwrap();
            prop_assert_eq!(&read_parquet(&p).unwrap(), &rows);
        }
    }
}
