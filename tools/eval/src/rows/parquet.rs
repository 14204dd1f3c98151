//! Result rows as Parquet, through the low-level column API: written at once (atomically:
//! temp file + rename), read back column by column. The columns are a [`RowLayout`]'s, their
//! types as the [module](super) says.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use parquet::basic::{Compression, LogicalType, Repetition, Type as Physical};
use parquet::column::reader::get_typed_column_reader;
use parquet::data_type::{
    BoolType, ByteArray, ByteArrayType, DataType, DoubleType, Int32Type, Int64Type,
};
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{FileReader, RowGroupReader};
use parquet::file::serialized_reader::SerializedFileReader;
use parquet::file::writer::{SerializedFileWriter, SerializedRowGroupWriter};
use parquet::schema::types::Type;
use rulesim_schemas::batch::{
    BatchRow, Cell, CellKind, ColumnDef, ROW_VERSION, RowError, RowLayout,
};

use super::{Columns, ResultsFile, RowFailure, RowsError};

/// The Parquet schema of result-row files with these columns.
fn schema(columns: &[ColumnDef]) -> Result<Type, String> {
    let fields = columns
        .iter()
        .map(|c| {
            let (physical, logical) = match c.kind {
                CellKind::Str => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
                CellKind::Bool => (Physical::BOOLEAN, None),
                CellKind::U32 => (Physical::INT32, Some(LogicalType::integer(32, false))),
                CellKind::U64 | CellKind::OptU64 => {
                    (Physical::INT64, Some(LogicalType::integer(64, false)))
                }
                CellKind::F64 => (Physical::DOUBLE, None),
            };
            let repetition = if c.kind == CellKind::OptU64 {
                Repetition::OPTIONAL
            } else {
                Repetition::REQUIRED
            };
            Type::primitive_type_builder(&c.name, physical)
                .with_logical_type(logical)
                .with_repetition(repetition)
                .build()
                .map(Arc::new)
                .map_err(|e| format!("column {}: {e}", c.name))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Type::group_type_builder("batch_row")
        .with_fields(fields)
        .build()
        .map_err(|e| e.to_string())
}

/// Writes one column of a row group (`defs`: definition levels of an optional column).
fn write_column<T: DataType>(
    rg: &mut SerializedRowGroupWriter<'_, File>,
    values: &[T::T],
    defs: Option<&[i16]>,
) -> Result<(), String> {
    let mut col = rg
        .next_column()
        .map_err(|e| e.to_string())?
        .ok_or_else(|| "the schema has fewer columns than the layout".to_string())?;
    col.typed::<T>()
        .write_batch(values, defs, None)
        .map_err(|e| e.to_string())?;
    col.close().map_err(|e| e.to_string())
}

fn u32_bits(v: u32) -> i32 {
    i32::from_ne_bytes(v.to_ne_bytes())
}

fn u64_bits(v: u64) -> i64 {
    i64::from_ne_bytes(v.to_ne_bytes())
}

/// Writes the cells of column `i` of every row.
fn write_cells(
    rg: &mut SerializedRowGroupWriter<'_, File>,
    kind: CellKind,
    cells: &[Vec<Cell>],
    i: usize,
) -> Result<(), String> {
    let col = || cells.iter().map(|r| &r[i]);
    let wrong = || "a value of another kind".to_string();
    macro_rules! plain {
        ($t:ty, $variant:ident, $v:ident => $conv:expr) => {{
            let values = col()
                .map(|c| match c {
                    Cell::$variant($v) => Ok($conv),
                    _ => Err(wrong()),
                })
                .collect::<Result<Vec<_>, _>>()?;
            write_column::<$t>(rg, &values, None)
        }};
    }
    match kind {
        CellKind::Str => plain!(ByteArrayType, Str, v => ByteArray::from(v.as_bytes().to_vec())),
        CellKind::Bool => plain!(BoolType, Bool, v => *v),
        CellKind::U32 => plain!(Int32Type, U32, v => u32_bits(*v)),
        CellKind::U64 => plain!(Int64Type, U64, v => u64_bits(*v)),
        CellKind::F64 => plain!(DoubleType, F64, v => *v),
        CellKind::OptU64 => {
            let mut values = Vec::new();
            let mut defs = Vec::with_capacity(cells.len());
            for c in col() {
                let Cell::OptU64(v) = c else {
                    return Err(wrong());
                };
                defs.push(i16::from(v.is_some()));
                values.extend(v.map(u64_bits));
            }
            write_column::<Int64Type>(rg, &values, Some(&defs))
        }
    }
}

/// Writes all rows in `layout` as Parquet (one row group), atomically (temp file + rename).
pub fn write_parquet(path: &Path, layout: &RowLayout, rows: &[BatchRow]) -> Result<(), RowsError> {
    let _span =
        tracing::info_span!("write_parquet", path = %path.display(), rows = rows.len()).entered();
    let failed = |message: String| RowsError::WriteParquet {
        path: path.display().to_string(),
        message,
    };
    let columns = layout.columns();
    let schema = Arc::new(schema(&columns).map_err(|e| failed(format!("Parquet schema: {e}")))?);
    let cells = rows
        .iter()
        .map(|r| layout.cells(r))
        .collect::<Result<Vec<_>, RowError>>()
        .map_err(|e| failed(e.to_string()))?;
    let props = Arc::new(
        WriterProperties::builder()
            .set_compression(Compression::UNCOMPRESSED)
            .set_created_by(format!("rulesim {}", env!("CARGO_PKG_VERSION")))
            .build(),
    );
    let name = path
        .file_name()
        .ok_or_else(|| failed("not a file path".into()))?;
    let tmp = path.with_file_name(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<(), String> {
        let file = File::create(&tmp).map_err(|e| format!("creating {}: {e}", tmp.display()))?;
        let mut w = SerializedFileWriter::new(file, schema, props).map_err(|e| e.to_string())?;
        let mut rg = w.next_row_group().map_err(|e| e.to_string())?;
        for (i, c) in columns.iter().enumerate() {
            write_cells(&mut rg, c.kind, &cells, i)
                .map_err(|e| format!("column {}: {e}", c.name))?;
        }
        rg.close().map_err(|e| e.to_string())?;
        let file = w.into_inner().map_err(|e| e.to_string())?;
        file.sync_all().map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, path)
            .map_err(|e| format!("renaming {} to {}: {e}", tmp.display(), path.display()))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(failed)
}

/// Reads one column (`n` values) of a row group; with `defs`, an optional column's
/// definition levels too.
fn read_column<T: DataType>(
    rg: &dyn RowGroupReader,
    idx: usize,
    n: usize,
    mut defs: Option<&mut Vec<i16>>,
) -> Result<Vec<T::T>, String> {
    let mut reader =
        get_typed_column_reader::<T>(rg.get_column_reader(idx).map_err(|e| e.to_string())?);
    let mut values = Vec::with_capacity(n);
    let mut records = 0;
    while records < n {
        let (read, _, _) = reader
            .read_records(n - records, defs.as_deref_mut(), None, &mut values)
            .map_err(|e| e.to_string())?;
        if read == 0 {
            return Err(format!("{records} of {n} values"));
        }
        records += read;
    }
    Ok(values)
}

/// Column `idx` (`n` values of `kind`) of a row group as cells.
fn read_cells(
    rg: &dyn RowGroupReader,
    idx: usize,
    kind: CellKind,
    n: usize,
) -> Result<Vec<Cell>, String> {
    Ok(match kind {
        CellKind::Str => read_column::<ByteArrayType>(rg, idx, n, None)?
            .iter()
            .map(|v| {
                String::from_utf8(v.data().to_vec())
                    .map(Cell::Str)
                    .map_err(|_| "not UTF-8".to_string())
            })
            .collect::<Result<_, _>>()?,
        CellKind::Bool => read_column::<BoolType>(rg, idx, n, None)?
            .into_iter()
            .map(Cell::Bool)
            .collect(),
        CellKind::U32 => read_column::<Int32Type>(rg, idx, n, None)?
            .into_iter()
            .map(|v| Cell::U32(u32::from_ne_bytes(v.to_ne_bytes())))
            .collect(),
        CellKind::U64 => read_column::<Int64Type>(rg, idx, n, None)?
            .into_iter()
            .map(|v| Cell::U64(u64::from_ne_bytes(v.to_ne_bytes())))
            .collect(),
        CellKind::F64 => read_column::<DoubleType>(rg, idx, n, None)?
            .into_iter()
            .map(Cell::F64)
            .collect(),
        CellKind::OptU64 => {
            let mut defs = Vec::with_capacity(n);
            let mut values = read_column::<Int64Type>(rg, idx, n, Some(&mut defs))?.into_iter();
            defs.iter()
                .map(|&d| {
                    Cell::OptU64(
                        (d > 0)
                            .then(|| values.next())
                            .flatten()
                            .map(|v| u64::from_ne_bytes(v.to_ne_bytes())),
                    )
                })
                .collect()
        }
    })
}

/// Reads a Parquet results file of any version this build reads.
pub fn read_parquet_file(path: &Path) -> Result<ResultsFile, RowsError> {
    let _span = tracing::info_span!("read_parquet", path = %path.display()).entered();
    let failed = |message: String| RowsError::ReadParquet {
        path: path.display().to_string(),
        message,
    };
    let file = File::open(path).map_err(|e| failed(e.to_string()))?;
    let reader = SerializedFileReader::new(file).map_err(|e| failed(e.to_string()))?;
    let fields = reader.metadata().file_metadata().schema().get_fields();
    let names: Vec<&str> = fields.iter().map(|f| f.name()).collect();
    let columns = Columns::of(&names).map_err(|(e, versioned)| {
        // a later version's columns: its rows say which
        if versioned
            && reader.num_row_groups() > 0
            && let Ok(rg) = reader.get_row_group(0)
            && rg.metadata().num_rows() > 0
            && let Ok(v) = read_cells(rg.as_ref(), 0, CellKind::U32, 1)
            && let Some(&Cell::U32(found)) = v.first()
            && found != ROW_VERSION
        {
            return RowsError::Version {
                path: path.display().to_string(),
                found,
            };
        }
        failed(format!("not a rulesim results file: {e}"))
    })?;
    let defs = columns.defs();
    let mut rows = Vec::new();
    for g in 0..reader.num_row_groups() {
        let in_group = |e: String| failed(format!("row group {g}: {e}"));
        let rg = reader
            .get_row_group(g)
            .map_err(|e| in_group(e.to_string()))?;
        let n = usize::try_from(rg.metadata().num_rows())
            .map_err(|_| in_group("row count out of range".into()))?;
        let mut cols = defs
            .iter()
            .enumerate()
            .map(|(i, c)| {
                read_cells(rg.as_ref(), i, c.kind, n)
                    .map(Vec::into_iter)
                    .map_err(|e| in_group(format!("column {}: {e}", c.name)))
            })
            .collect::<Result<Vec<_>, _>>()?;
        for _ in 0..n {
            let cells: Vec<Cell> = cols.iter_mut().filter_map(Iterator::next).collect();
            let row = columns.row(cells).map_err(|e| match e {
                RowFailure::Version(found) => RowsError::Version {
                    path: path.display().to_string(),
                    found,
                },
                RowFailure::Bad(what) => in_group(format!("row {}: {what}", rows.len() + 1)),
            })?;
            rows.push(row);
        }
    }
    Ok(columns.file(rows))
}

/// The rows of [`read_parquet_file`].
pub fn read_parquet(path: &Path) -> Result<Vec<BatchRow>, RowsError> {
    read_parquet_file(path).map(|f| f.rows)
}
