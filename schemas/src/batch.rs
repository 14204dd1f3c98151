//! Batch evaluation formats: the grid file (`rulesim batch --grid FILE`) and the result rows
//! (one per episode, written to Parquet and a CSV twin by `rulesim-eval`).
//!
//! A row is [`BatchRow`]: its fixed fields and their columns are defined once (`batch_row!`:
//! the struct and [`HEAD`] and [`TAIL`] from one list), its rules' violations are a map. The
//! columns of a file are a [`RowLayout`]: `row_version`, the head, a `violations_<rule>` and a
//! `first_violation_tick_<rule>` column per rule of the batch's rule set (in its order), the
//! tail. [`ROW_VERSION`] says which versions there were; a new column is a new version.
//!
//! ```toml
//! format = "rulesim-grid"
//! version = 1
//! name = "paper"
//! scenario_sets = ["scenarios/merge100"]     # folders of *.toml scenarios (relative to the grid file)
//! variants = ["sa", "sa-lex", "sa-lex-zip", "sa-lex-sd", "sa-lex-zip-sd", "sa-lex-sd-zip"]
//! variants_file = "variants.toml"        # optional: a variants file (relative to the grid file)
//!                                        # whose variants are added to the bundled six
//! iterations = [200, 500, 1000]
//! seeds = [0]
//! limit = 20          # optional: only N scenarios of each set (sorted by file name): the first N,
//! spread = true       # or, with spread, N spread evenly over the set (file i * len / N)
//! rules = "scenarios/rules/merge.toml"   # optional; default the bundled merge rules
//! planner_set = ["monitor=edge"]         # optional: MCTS overrides for every MCTS planner, as
//!                                        # `--set` (applied first; the command line's after)
//! behavior = { cut_in_check = true }     # optional: behaviour defaults for every agent of every
//!                                        # scenario, as a scenario's top-level `behavior`
//! ```

use std::collections::BTreeMap;

use serde::Deserialize;
use serde_spanned::Spanned;

use crate::source::{FormatError, SourceText, check_header};

/// The grid file's format tag.
pub const GRID_FORMAT: &str = "rulesim-grid";
/// The grid format version this build reads.
pub const GRID_VERSION: u32 = 1;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGrid {
    format: Spanned<String>,
    version: Spanned<u32>,
    name: String,
    scenario_sets: Spanned<Vec<String>>,
    variants: Spanned<Vec<String>>,
    iterations: Spanned<Vec<u32>>,
    #[serde(default)]
    seeds: Option<Spanned<Vec<u64>>>,
    #[serde(default)]
    limit: Option<Spanned<usize>>,
    #[serde(default)]
    spread: bool,
    #[serde(default)]
    rules: Option<String>,
    #[serde(default)]
    variants_file: Option<String>,
    #[serde(default)]
    planner_set: Vec<Spanned<String>>,
    #[serde(default)]
    behavior: Option<Spanned<crate::scenario::BehaviorSpec>>,
}

/// A parsed grid file (paths as written: relative to the grid file's folder).
#[derive(Debug, Clone, PartialEq)]
pub struct GridFile {
    /// The grid's name.
    pub name: String,
    /// Folders of scenario files.
    pub scenario_sets: Vec<String>,
    /// Planner names, as `rulesim run --planner` takes them: a variant's name (MCTS with the
    /// grid's budgets), a built-in planner (`idm`, `constant`, `mobil`, `script:PATH` with the
    /// path relative to the grid file's folder) or `mcts:VARIANT`; checked when its jobs are
    /// named (`rulesim_planners::parse`).
    pub variants: Vec<String>,
    /// A variants file (`rulesim-variants`, relative to the grid file's folder) whose variants
    /// are added to the bundled ones.
    pub variants_file: Option<String>,
    /// Iteration budgets.
    pub iterations: Vec<u32>,
    /// Episode seeds (default `[0]`).
    pub seeds: Vec<u64>,
    /// Only N scenarios of each set: the first N, or with `spread` N spread evenly over it.
    pub limit: Option<usize>,
    /// With `limit`: take scenario `i * len / N` for `i < N` instead of the first N (a
    /// recording's vehicles become egos in time order, so the first ones see the sparse start
    /// of the traffic).
    pub spread: bool,
    /// A rule set file; `None` = the bundled merge rules.
    pub rules: Option<String>,
    /// MCTS parameter overrides (`key=value`, as `rulesim run --set`) for every MCTS planner
    /// of the grid, in order, before those of the command line. Their form is checked here
    /// (`iterations` and `threads` are the batch's own); their values by the planner crate
    /// when the batch starts.
    pub planner_set: Vec<String>,
    /// Behaviour defaults for every agent of every scenario: the inline TOML table as written
    /// (`{ cut_in_check = true }`), sent with each episode request (as if each scenario said
    /// `behavior = TABLE` at its top level; an agent's own keys still win).
    pub behavior: Option<String>,
}

impl GridFile {
    /// Parses and checks a grid file.
    pub fn parse(src: &SourceText) -> Result<GridFile, FormatError> {
        let raw: RawGrid =
            toml::from_str(&src.text).map_err(|e| FormatError::from_toml(src, &e))?;
        check_header(src, &raw.format, &raw.version, GRID_FORMAT, GRID_VERSION)?;
        let nonempty = |n: &str, len: usize, span| {
            if len == 0 {
                Err(FormatError::at_span(
                    src,
                    Some(span),
                    format!("{n} must list at least one entry"),
                ))
            } else {
                Ok(())
            }
        };
        nonempty(
            "scenario_sets",
            raw.scenario_sets.get_ref().len(),
            raw.scenario_sets.span(),
        )?;
        nonempty(
            "variants",
            raw.variants.get_ref().len(),
            raw.variants.span(),
        )?;
        nonempty(
            "iterations",
            raw.iterations.get_ref().len(),
            raw.iterations.span(),
        )?;
        if raw.iterations.get_ref().contains(&0) {
            return Err(FormatError::at_span(
                src,
                Some(raw.iterations.span()),
                "iterations must be at least 1",
            ));
        }
        let seeds = match &raw.seeds {
            Some(s) => {
                nonempty("seeds", s.get_ref().len(), s.span())?;
                s.get_ref().clone()
            }
            None => vec![0],
        };
        if let Some(l) = &raw.limit
            && *l.get_ref() == 0
        {
            return Err(FormatError::at_span(
                src,
                Some(l.span()),
                "limit must be at least 1",
            ));
        }
        for entry in &raw.planner_set {
            let text = entry.get_ref();
            let at = |what: String| {
                FormatError::at_span(
                    src,
                    Some(entry.span()),
                    format!("planner_set '{text}': {what}"),
                )
            };
            let Some((key, _)) = text.split_once('=') else {
                return Err(at("expected KEY=VALUE, e.g. \"monitor=edge\"".into()));
            };
            match key.trim() {
                "" => return Err(at("the key before '=' is empty".into())),
                "iterations" => {
                    return Err(at("the budgets are the grid's `iterations`".into()));
                }
                "threads" => return Err(at("the thread count is `--threads`".into())),
                _ => {}
            }
        }
        let behavior = match &raw.behavior {
            None => None,
            Some(b) => {
                let text = src.text.get(b.span()).unwrap_or_default().trim();
                if !(text.starts_with('{') && text.ends_with('}')) || text.contains('\n') {
                    return Err(FormatError::at_span(
                        src,
                        Some(b.span()),
                        "behavior: expected an inline table on one line, e.g. behavior = { cut_in_check = true }",
                    ));
                }
                if let Some(m) = crate::scenario::check_behavior("", b.get_ref()) {
                    return Err(FormatError::at_span(src, Some(b.span()), m));
                }
                Some(text.to_string())
            }
        };
        Ok(GridFile {
            behavior,
            name: raw.name,
            scenario_sets: raw.scenario_sets.into_inner(),
            variants: raw.variants.into_inner(),
            iterations: raw.iterations.into_inner(),
            seeds,
            limit: raw.limit.map(Spanned::into_inner),
            spread: raw.spread,
            rules: raw.rules,
            variants_file: raw.variants_file,
            planner_set: raw
                .planner_set
                .into_iter()
                .map(Spanned::into_inner)
                .collect(),
        })
    }
}

/// The version of the result-row layout this build writes (every row's `row_version` column).
///
/// - **1** (rulesim before per-rule columns): no `row_version` column; fixed
///   `violations_zipper`, `violations_safe_distance`, `violations_collision` columns and every
///   rule's count in `violations_json`; no first-violation ticks. Still read, and resumed (the
///   file is upgraded to this version first), by `rulesim-eval`'s `rows` module.
/// - **2**: see [`RowLayout`].
///
/// A change of the columns is a new version; readers name both when they refuse a file.
pub const ROW_VERSION: u32 = 2;

/// The oldest result-row version this build still reads.
pub const OLDEST_ROW_VERSION: u32 = 1;

/// One rule's violations in one episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RuleViolations {
    /// How many times the rule was violated.
    pub count: u32,
    /// The tick of the first violation; `None` if there was none, or for rows of version 1
    /// (which did not record it).
    pub first_tick: Option<u64>,
}

/// What a column holds. CSV text of each ([`Cell::to_text`]): strings as they are, bools
/// `true`/`false`, integers in decimal, `f64` in Rust's shortest round-trip form (`20.0`,
/// `1e-7`), an absent tick as the empty field. Parquet types: `rulesim-eval`'s `rows` module.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellKind {
    /// UTF-8 text.
    Str,
    /// `true` or `false`.
    Bool,
    /// An unsigned 32-bit integer.
    U32,
    /// An unsigned 64-bit integer.
    U64,
    /// A 64-bit float.
    F64,
    /// An unsigned 64-bit integer or nothing.
    OptU64,
}

impl CellKind {
    /// What a value of this kind looks like, for error messages.
    pub fn expected(self) -> &'static str {
        match self {
            CellKind::Str => "text",
            CellKind::Bool => "true or false",
            CellKind::U32 => "an unsigned 32-bit integer",
            CellKind::U64 => "an unsigned 64-bit integer",
            CellKind::F64 => "a number",
            CellKind::OptU64 => "an unsigned 64-bit integer or nothing",
        }
    }
}

/// One value of a row, as its column holds it.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// Text.
    Str(String),
    /// A flag.
    Bool(bool),
    /// A `u32`.
    U32(u32),
    /// A `u64`.
    U64(u64),
    /// An `f64`.
    F64(f64),
    /// A `u64` or nothing.
    OptU64(Option<u64>),
}

impl Cell {
    /// The kind of this value.
    pub fn kind(&self) -> CellKind {
        match self {
            Cell::Str(_) => CellKind::Str,
            Cell::Bool(_) => CellKind::Bool,
            Cell::U32(_) => CellKind::U32,
            Cell::U64(_) => CellKind::U64,
            Cell::F64(_) => CellKind::F64,
            Cell::OptU64(_) => CellKind::OptU64,
        }
    }

    /// The value's CSV text (see [`CellKind`]).
    pub fn to_text(&self) -> String {
        match self {
            Cell::Str(s) => s.clone(),
            Cell::Bool(b) => b.to_string(),
            Cell::U32(v) => v.to_string(),
            Cell::U64(v) => v.to_string(),
            Cell::F64(v) => format!("{v:?}"),
            Cell::OptU64(v) => v.map_or(String::new(), |v| v.to_string()),
        }
    }

    /// Parses CSV text as a value of `kind`; the error says what was expected and found.
    pub fn parse(kind: CellKind, text: &str) -> Result<Cell, String> {
        let bad = || format!("expected {}, found '{text}'", kind.expected());
        Ok(match kind {
            CellKind::Str => Cell::Str(text.to_string()),
            CellKind::Bool => Cell::Bool(text.parse().map_err(|_| bad())?),
            CellKind::U32 => Cell::U32(text.parse().map_err(|_| bad())?),
            CellKind::U64 => Cell::U64(text.parse().map_err(|_| bad())?),
            CellKind::F64 => Cell::F64(text.parse().map_err(|_| bad())?),
            CellKind::OptU64 if text.is_empty() => Cell::OptU64(None),
            CellKind::OptU64 => Cell::OptU64(Some(text.parse().map_err(|_| bad())?)),
        })
    }
}

/// A Rust field type that is one column.
trait CellType: Sized {
    const KIND: CellKind;
    fn cell(&self) -> Cell;
    fn from_cell(c: Cell) -> Option<Self>;
}

macro_rules! cell_type {
    ($t:ty, $kind:ident, $v:ident => $to:expr) => {
        impl CellType for $t {
            const KIND: CellKind = CellKind::$kind;
            fn cell(&self) -> Cell {
                let $v = self;
                Cell::$kind($to)
            }
            fn from_cell(c: Cell) -> Option<Self> {
                match c {
                    Cell::$kind(v) => Some(v),
                    _ => None,
                }
            }
        }
    };
}

cell_type!(String, Str, v => v.clone());
cell_type!(bool, Bool, v => *v);
cell_type!(u32, U32, v => *v);
cell_type!(u64, U64, v => *v);
cell_type!(f64, F64, v => *v);

/// One fixed column of the row: a field of [`BatchRow`] (the rule columns are not fixed).
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// The column's (and field's) name.
    pub name: &'static str,
    /// What it holds.
    pub kind: CellKind,
    get: fn(&BatchRow) -> Cell,
    set: fn(&mut BatchRow, Cell) -> Option<()>,
}

impl Field {
    /// The field's value in `row`.
    pub fn get(&self, row: &BatchRow) -> Cell {
        (self.get)(row)
    }

    /// Sets the field in `row`; `None` (and `row` unchanged) if `cell` is of another kind.
    pub fn set(&self, row: &mut BatchRow, cell: Cell) -> Option<()> {
        (self.set)(row, cell)
    }
}

/// Defines [`BatchRow`] and its fixed columns from one list: the fields before the rules'
/// columns ([`HEAD`]), the rules' violations, the fields after them ([`TAIL`]).
macro_rules! batch_row {
    (
        $(#[$doc:meta])*
        head { $( $(#[$hdoc:meta])* $head:ident : $hty:ty, )* }
        $(#[$vdoc:meta])*
        rules;
        tail { $( $(#[$tdoc:meta])* $tail:ident : $tty:ty, )* }
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Default)]
        pub struct BatchRow {
            $( $(#[$hdoc])* pub $head: $hty, )*
            $(#[$vdoc])*
            pub violations: BTreeMap<String, RuleViolations>,
            $( $(#[$tdoc])* pub $tail: $tty, )*
        }

        /// The fixed columns before the rules' columns, in order.
        pub const HEAD: &[Field] = &fields!($($head: $hty),*);

        /// The fixed columns after the rules' columns, in order.
        pub const TAIL: &[Field] = &fields!($($tail: $tty),*);
    };
}

/// The [`Field`]s of these fields of [`BatchRow`].
macro_rules! fields {
    ($($name:ident : $ty:ty),*) => {
        [$(
            Field {
                name: stringify!($name),
                kind: <$ty as CellType>::KIND,
                get: |r| r.$name.cell(),
                set: |r, c| { r.$name = <$ty as CellType>::from_cell(c)?; Some(()) },
            },
        )*]
    };
}

batch_row! {
    /// One episode of a batch: every metric, flat (one CSV/Parquet column each, in the order of
    /// [`RowLayout::columns`]). Failed episodes (a scenario that does not load, a planner that
    /// crashed) are rows with `status = "failed"` and the reason.
    head {
        /// Unique job key: `set/scenario-file-stem/variant/iterations/seed`; finished keys are
        /// skipped when a batch resumes.
        key: String,
        /// The scenario set (its folder as written in the grid).
        scenario_set: String,
        /// The scenario file's stem.
        scenario: String,
        /// The ego's agent id.
        ego: u32,
        /// The planner's name in the grid: an MCTS variant name, `idm` or `constant`.
        variant: String,
        /// Iterations per planning step.
        iterations: u32,
        /// Episode seed.
        seed: u64,
        /// `ok` or `failed`.
        status: String,
        /// `goal`, `collision`, `off_road`, `timeout`, `aborted` (empty when failed).
        outcome: String,
        /// Why it was aborted or failed (empty otherwise).
        reason: String,
        /// The ego collided.
        collided: bool,
        /// The ego reached its goal within the time limit.
        reached_goal: bool,
        /// World steps.
        steps: u64,
        /// Simulated seconds.
        sim_time_s: f64,
    }
    /// Per rule of the batch's rule set (by name): its violations, the columns
    /// `violations_<rule>` and `first_violation_tick_<rule>`. A rule missing here (a failed
    /// episode) has none: 0 and no tick.
    rules;
    tail {
        /// Mean planning time per step (ms).
        planning_ms_mean: f64,
        /// Longest planning step (ms).
        planning_ms_max: f64,
        /// Search iterations per second.
        iterations_per_s: f64,
        /// Final state digest (16 hex digits).
        final_digest: String,
        /// The recording's path (empty without one).
        recording: String,
        /// The rule set's name.
        rule_set: String,
        /// rulesim's version.
        tool_version: String,
    }
}

impl BatchRow {
    /// How often `rule` was violated (0 for a rule the row does not have).
    pub fn count(&self, rule: &str) -> u32 {
        self.violations.get(rule).map_or(0, |v| v.count)
    }

    /// Some rule was violated at least once.
    pub fn any_violation(&self) -> bool {
        self.violations.values().any(|v| v.count > 0)
    }
}

/// The column of the layout's version.
pub const VERSION_COLUMN: &str = "row_version";
/// The prefix of a rule's count column: `violations_<rule>`.
pub const COUNT_PREFIX: &str = "violations_";
/// The prefix of a rule's first-tick column: `first_violation_tick_<rule>`.
pub const FIRST_TICK_PREFIX: &str = "first_violation_tick_";

/// The columns of result rows (version [`ROW_VERSION`]) for a rule set, in this order:
/// `row_version`; the [`HEAD`] fields (`key` ... `sim_time_s`); per rule, in the rule set's
/// order, `violations_<rule>` (`u32`) and `first_violation_tick_<rule>` (`u64` or empty); the
/// [`TAIL`] fields (`planning_ms_mean` ... `tool_version`). E.g. for the bundled merge rules:
/// `..., sim_time_s, violations_zipper, first_violation_tick_zipper, violations_safe_distance,
/// first_violation_tick_safe_distance, violations_collision, first_violation_tick_collision,
/// planning_ms_mean, ...`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowLayout {
    rules: Vec<String>,
}

/// One column: its name and what it holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColumnDef {
    /// The column's name.
    pub name: String,
    /// What it holds.
    pub kind: CellKind,
}

/// Why a list of column names is not a layout of version [`ROW_VERSION`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    /// A rule name appears twice.
    #[error("the rule '{0}' appears twice")]
    DuplicateRule(String),
    /// The names do not have the form of [`RowLayout::columns`].
    #[error(
        "column {position} is '{found}', expected {expected} (columns of row version {ROW_VERSION}: {VERSION_COLUMN}, {head}, then violations_<rule> and first_violation_tick_<rule> per rule, then {tail})",
        head = names(HEAD),
        tail = names(TAIL)
    )]
    Column {
        /// 1-based.
        position: usize,
        /// The name found there (empty: none).
        found: String,
        /// What was expected.
        expected: String,
    },
}

/// Why a row cannot be turned into cells or cells into a row.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RowError {
    /// The row has a rule that the layout (the file's rule set) lacks.
    #[error("row {key}: the rule '{rule}' is not one of the file's rules ({rules})")]
    UnknownRule {
        /// The row's key.
        key: String,
        /// The rule.
        rule: String,
        /// The layout's rules, comma-separated.
        rules: String,
    },
    /// Another number of cells than columns.
    #[error("{found} values, expected {expected}")]
    Width {
        /// Cells given.
        found: usize,
        /// Columns.
        expected: usize,
    },
    /// A row of another version.
    #[error(
        "written as result-row version {found}; this rulesim reads versions {OLDEST_ROW_VERSION} to {ROW_VERSION}"
    )]
    Version {
        /// The row's `row_version`.
        found: u32,
    },
    /// A cell of the wrong kind.
    #[error("column {column}: expected {}", kind.expected())]
    Kind {
        /// The column.
        column: String,
        /// Its kind.
        kind: CellKind,
    },
}

fn names(fields: &[Field]) -> String {
    fields.iter().map(|f| f.name).collect::<Vec<_>>().join(", ")
}

impl RowLayout {
    /// The layout for these rules (the rule set's, in its order).
    pub fn new<S: Into<String>>(rules: impl IntoIterator<Item = S>) -> Result<Self, LayoutError> {
        let rules: Vec<String> = rules.into_iter().map(Into::into).collect();
        for (i, r) in rules.iter().enumerate() {
            if rules[..i].contains(r) {
                return Err(LayoutError::DuplicateRule(r.clone()));
            }
        }
        Ok(RowLayout { rules })
    }

    /// The rules, in column order.
    pub fn rules(&self) -> &[String] {
        &self.rules
    }

    /// Every column, in order.
    pub fn columns(&self) -> Vec<ColumnDef> {
        let fixed = |f: &Field| ColumnDef {
            name: f.name.to_string(),
            kind: f.kind,
        };
        let mut c = vec![ColumnDef {
            name: VERSION_COLUMN.into(),
            kind: CellKind::U32,
        }];
        c.extend(HEAD.iter().map(fixed));
        for r in &self.rules {
            c.push(ColumnDef {
                name: format!("{COUNT_PREFIX}{r}"),
                kind: CellKind::U32,
            });
            c.push(ColumnDef {
                name: format!("{FIRST_TICK_PREFIX}{r}"),
                kind: CellKind::OptU64,
            });
        }
        c.extend(TAIL.iter().map(fixed));
        c
    }

    /// The layout whose [`columns`](Self::columns) have these names.
    pub fn from_names(names: &[&str]) -> Result<Self, LayoutError> {
        let at = |i: usize, expected: String| LayoutError::Column {
            position: i + 1,
            found: names.get(i).copied().unwrap_or_default().to_string(),
            expected,
        };
        let fixed = |i: usize, f: &Field| {
            if names.get(i) == Some(&f.name) {
                Ok(())
            } else {
                Err(at(i, format!("'{}'", f.name)))
            }
        };
        if names.first() != Some(&VERSION_COLUMN) {
            return Err(at(0, format!("'{VERSION_COLUMN}'")));
        }
        let mut i = 1;
        for f in HEAD {
            fixed(i, f)?;
            i += 1;
        }
        let mut rules = Vec::new();
        while names.len().saturating_sub(i) > TAIL.len() {
            let Some(rule) = names[i].strip_prefix(COUNT_PREFIX) else {
                return Err(at(i, format!("violations_<rule> or '{}'", TAIL[0].name)));
            };
            let tick = format!("{FIRST_TICK_PREFIX}{rule}");
            if names.get(i + 1) != Some(&tick.as_str()) {
                return Err(at(i + 1, format!("'{tick}'")));
            }
            rules.push(rule.to_string());
            i += 2;
        }
        for f in TAIL {
            fixed(i, f)?;
            i += 1;
        }
        RowLayout::new(rules)
    }

    /// A row's cells, in column order (a rule the row lacks: 0 and no tick).
    pub fn cells(&self, row: &BatchRow) -> Result<Vec<Cell>, RowError> {
        if let Some(rule) = row.violations.keys().find(|r| !self.rules.contains(r)) {
            return Err(RowError::UnknownRule {
                key: row.key.clone(),
                rule: rule.clone(),
                rules: self.rules.join(", "),
            });
        }
        let mut c = Vec::with_capacity(1 + HEAD.len() + 2 * self.rules.len() + TAIL.len());
        c.push(Cell::U32(ROW_VERSION));
        c.extend(HEAD.iter().map(|f| f.get(row)));
        for r in &self.rules {
            let v = row.violations.get(r).copied().unwrap_or_default();
            c.push(Cell::U32(v.count));
            c.push(Cell::OptU64(v.first_tick));
        }
        c.extend(TAIL.iter().map(|f| f.get(row)));
        Ok(c)
    }

    /// The row of cells in column order (every rule of the layout gets an entry).
    pub fn row(&self, cells: Vec<Cell>) -> Result<BatchRow, RowError> {
        let expected = 1 + HEAD.len() + 2 * self.rules.len() + TAIL.len();
        if cells.len() != expected {
            return Err(RowError::Width {
                found: cells.len(),
                expected,
            });
        }
        let mut cells = cells.into_iter();
        let mut next = || cells.next().expect("the length was checked");
        match next() {
            Cell::U32(ROW_VERSION) => {}
            Cell::U32(found) => return Err(RowError::Version { found }),
            _ => {
                return Err(RowError::Kind {
                    column: VERSION_COLUMN.into(),
                    kind: CellKind::U32,
                });
            }
        }
        let mut row = BatchRow::default();
        let kind = |f: &Field| RowError::Kind {
            column: f.name.into(),
            kind: f.kind,
        };
        for f in HEAD {
            f.set(&mut row, next()).ok_or_else(|| kind(f))?;
        }
        for r in &self.rules {
            let bad = |prefix: &str, kind| RowError::Kind {
                column: format!("{prefix}{r}"),
                kind,
            };
            let Cell::U32(count) = next() else {
                return Err(bad(COUNT_PREFIX, CellKind::U32));
            };
            let Cell::OptU64(first_tick) = next() else {
                return Err(bad(FIRST_TICK_PREFIX, CellKind::OptU64));
            };
            row.violations
                .insert(r.clone(), RuleViolations { count, first_tick });
        }
        for f in TAIL {
            f.set(&mut row, next()).ok_or_else(|| kind(f))?;
        }
        Ok(row)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn merge_layout() -> RowLayout {
        RowLayout::new(["zipper", "safe_distance", "collision"]).unwrap()
    }

    fn names(l: &RowLayout) -> Vec<String> {
        l.columns().into_iter().map(|c| c.name).collect()
    }

    #[test]
    fn columns_are_version_head_rule_pairs_tail_in_the_rule_sets_order() {
        assert_eq!(
            names(&merge_layout()).join(","),
            "row_version,key,scenario_set,scenario,ego,variant,iterations,seed,status,outcome,\
             reason,collided,reached_goal,steps,sim_time_s,violations_zipper,\
             first_violation_tick_zipper,violations_safe_distance,\
             first_violation_tick_safe_distance,violations_collision,\
             first_violation_tick_collision,planning_ms_mean,planning_ms_max,iterations_per_s,\
             final_digest,recording,rule_set,tool_version"
        );
        let kinds: Vec<CellKind> = merge_layout().columns().iter().map(|c| c.kind).collect();
        assert_eq!(kinds[0], CellKind::U32);
        assert_eq!(kinds[15..17], [CellKind::U32, CellKind::OptU64]);
        // no rules: the fixed columns only
        assert_eq!(
            RowLayout::new(Vec::<String>::new())
                .unwrap()
                .columns()
                .len(),
            1 + HEAD.len() + TAIL.len()
        );
        assert_eq!(
            RowLayout::new(["a", "b", "a"]).unwrap_err().to_string(),
            "the rule 'a' appears twice"
        );
    }

    #[test]
    fn names_give_back_their_layout_and_bad_ones_say_where() {
        for l in [
            merge_layout(),
            RowLayout::new(["keep-lane", "violations_x", "first_violation_tick_y"]).unwrap(),
            RowLayout::new(Vec::<String>::new()).unwrap(),
        ] {
            let n = names(&l);
            let refs: Vec<&str> = n.iter().map(String::as_str).collect();
            assert_eq!(RowLayout::from_names(&refs).unwrap(), l);
        }
        let n = names(&merge_layout());
        let mut refs: Vec<&str> = n.iter().map(String::as_str).collect();
        refs.remove(16); // first_violation_tick_zipper
        let e = RowLayout::from_names(&refs).unwrap_err().to_string();
        assert!(
            e.starts_with(
                "column 17 is 'violations_safe_distance', expected 'first_violation_tick_zipper'"
            ),
            "{e}"
        );
        let e = RowLayout::from_names(&refs[1..]).unwrap_err().to_string();
        assert!(
            e.starts_with("column 1 is 'key', expected 'row_version'"),
            "{e}"
        );
        assert!(
            e.contains("columns of row version 2: row_version, key,"),
            "{e}"
        );
        // the tail cut short: too few columns for the rules' pairs and the tail
        let full: Vec<&str> = n.iter().map(String::as_str).collect();
        let e = RowLayout::from_names(&full[..22]).unwrap_err().to_string();
        assert!(
            e.starts_with("column 16 is 'violations_zipper', expected 'planning_ms_mean'"),
            "{e}"
        );
    }

    fn row() -> BatchRow {
        let mut r = BatchRow {
            key: "set/s1/sa/200/0".into(),
            status: "ok".into(),
            sim_time_s: 20.200000000000003,
            steps: 101,
            ..BatchRow::default()
        };
        r.violations.insert(
            "zipper".into(),
            RuleViolations {
                count: 2,
                first_tick: Some(40),
            },
        );
        r
    }

    #[test]
    fn cells_and_rows_round_trip_and_refuse_what_does_not_fit() {
        let l = merge_layout();
        let cells = l.cells(&row()).unwrap();
        assert_eq!(cells.len(), l.columns().len());
        assert_eq!(cells[0], Cell::U32(ROW_VERSION));
        assert_eq!(cells[15..17], [Cell::U32(2), Cell::OptU64(Some(40))]);
        // a rule the row lacks: 0 and no tick
        assert_eq!(cells[17..19], [Cell::U32(0), Cell::OptU64(None)]);
        let back = l.row(cells.clone()).unwrap();
        let mut want = row();
        for r in ["safe_distance", "collision"] {
            want.violations.insert(r.into(), RuleViolations::default());
        }
        assert_eq!(back, want);
        assert_eq!(back.count("zipper"), 2);
        assert_eq!(back.count("keep_lane"), 0);
        assert!(back.any_violation());
        // every cell through its CSV text
        let texts: Vec<Cell> = cells
            .iter()
            .map(|c| Cell::parse(c.kind(), &c.to_text()).unwrap())
            .collect();
        assert_eq!(texts, cells);
        let mut other = cells.clone();
        other[0] = Cell::U32(3);
        assert_eq!(l.row(other), Err(RowError::Version { found: 3 }));
        assert_eq!(
            RowError::Version { found: 3 }.to_string(),
            "written as result-row version 3; this rulesim reads versions 1 to 2"
        );
        let mut other = cells.clone();
        other[16] = Cell::U32(1);
        assert_eq!(
            l.row(other).unwrap_err().to_string(),
            "column first_violation_tick_zipper: expected an unsigned 64-bit integer or nothing"
        );
        assert!(matches!(
            l.row(cells[1..].to_vec()),
            Err(RowError::Width { .. })
        ));
        let only = RowLayout::new(["safe_distance"]).unwrap();
        assert_eq!(
            only.cells(&row()).unwrap_err().to_string(),
            "row set/s1/sa/200/0: the rule 'zipper' is not one of the file's rules (safe_distance)"
        );
    }

    #[test]
    fn cell_text_round_trips_and_names_what_was_expected() {
        for c in [
            Cell::F64(0.0),
            Cell::F64(1e-7),
            Cell::F64(1e20),
            Cell::F64(20.200000000000003),
            Cell::F64(f64::MAX),
            Cell::U64(u64::MAX),
            Cell::OptU64(None),
            Cell::OptU64(Some(0)),
            Cell::Bool(true),
            Cell::Str(String::new()),
        ] {
            assert_eq!(Cell::parse(c.kind(), &c.to_text()).unwrap(), c);
        }
        assert_eq!(Cell::F64(20.0).to_text(), "20.0");
        assert_eq!(
            Cell::parse(CellKind::U32, "lots").unwrap_err(),
            "expected an unsigned 32-bit integer, found 'lots'"
        );
        assert!(Cell::parse(CellKind::Bool, "yes").is_err());
    }

    #[test]
    fn grid_parses_with_defaults_and_positions() {
        let t = "format = \"rulesim-grid\"\nversion = 1\nname = \"g\"\nscenario_sets = [\"s\"]\nvariants = [\"sa\"]\niterations = [200, 500]\n";
        let g = GridFile::parse(&SourceText::new("g.toml", t)).unwrap();
        assert_eq!(g.seeds, vec![0]);
        assert_eq!(g.iterations, vec![200, 500]);
        let bad = t.replace("[200, 500]", "[0]");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert_eq!(e.to_string(), "g.toml:6:14: iterations must be at least 1");
        let bad = t.replace("variants = [\"sa\"]", "variants = []");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert!(
            e.to_string().contains("variants must list at least one"),
            "{e}"
        );
        let bad = t.replace("name", "nme");
        assert!(GridFile::parse(&SourceText::new("g.toml", bad)).is_err());
    }

    #[test]
    fn planner_overrides_are_checked_for_form_with_positions() {
        let t = "format = \"rulesim-grid\"\nversion = 1\nname = \"g\"\nscenario_sets = [\"s\"]\nvariants = [\"sa\"]\niterations = [5]\n";
        assert!(
            GridFile::parse(&SourceText::new("g.toml", t))
                .unwrap()
                .planner_set
                .is_empty()
        );
        let ok = format!("{t}planner_set = [\"monitor=edge\", \"horizon = 3\"]\n");
        let g = GridFile::parse(&SourceText::new("g.toml", ok)).unwrap();
        assert_eq!(g.planner_set, ["monitor=edge", "horizon = 3"]);
        for (entry, says) in [
            (
                "monitor",
                "g.toml:7:29: planner_set 'monitor': expected KEY=VALUE",
            ),
            (
                "=edge",
                "g.toml:7:29: planner_set '=edge': the key before '=' is empty",
            ),
            (
                "iterations=9",
                "g.toml:7:29: planner_set 'iterations=9': the budgets are the grid's",
            ),
            (
                "threads=2",
                "g.toml:7:29: planner_set 'threads=2': the thread count is `--threads`",
            ),
        ] {
            let bad = format!("{t}planner_set = [\"horizon=2\", \"{entry}\"]\n");
            let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
            assert!(e.to_string().starts_with(says), "{entry}: {e}");
        }
    }

    #[test]
    fn behaviour_defaults_are_kept_as_written_and_checked() {
        let t = "format = \"rulesim-grid\"\nversion = 1\nname = \"g\"\nscenario_sets = [\"s\"]\nvariants = [\"sa\"]\niterations = [5]\n";
        assert_eq!(
            GridFile::parse(&SourceText::new("g.toml", t))
                .unwrap()
                .behavior,
            None
        );
        let ok = format!("{t}behavior = {{ cut_in_check = true, v0 = 9.5 }}\n");
        let g = GridFile::parse(&SourceText::new("g.toml", ok)).unwrap();
        assert_eq!(
            g.behavior.as_deref(),
            Some("{ cut_in_check = true, v0 = 9.5 }")
        );
        let bad = format!("{t}behavior = {{ cut_in_chek = true }}\n");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert!(e.to_string().starts_with("g.toml:7:"), "{e}");
        assert!(e.to_string().contains("unknown field `cut_in_chek`"), "{e}");
        // the values are checked here too, not once per episode
        let bad = format!("{t}behavior = {{ b_safe = -1.0 }}\n");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("g.toml:7:12: behavior.b_safe: expected"),
            "{e}"
        );
        let bad = format!("{t}[behavior]\ncut_in_check = true\n");
        let e = GridFile::parse(&SourceText::new("g.toml", bad)).unwrap_err();
        assert!(e.to_string().contains("expected an inline table"), "{e}");
    }
}
