//! Result rows of version 1 (rulesim before the per-rule columns), read as today's rows.
//!
//! Version 1's columns were today's fixed ones ([`HEAD`], [`TAIL`]) with, between them,
//! `violations_zipper`, `violations_safe_distance`, `violations_collision` (`u32`) and
//! `violations_json` (every rule's count, `{"rule": n, ...}`), and no `row_version`. A row's
//! rules are the keys of its `violations_json` (a failed row has none), with no first ticks.

use std::collections::BTreeSet;

use rulesim_schemas::batch::{
    BatchRow, Cell, CellKind, ColumnDef, HEAD, RowLayout, RuleViolations, TAIL,
};

/// The rules version 1 had columns of their own, in column order.
const FIXED_RULES: [&str; 3] = ["zipper", "safe_distance", "collision"];
/// Version 1's column of every rule's count.
const JSON_COLUMN: &str = "violations_json";

/// Version 1's columns, in order.
pub fn columns() -> Vec<ColumnDef> {
    let fixed = |f: &rulesim_schemas::batch::Field| ColumnDef {
        name: f.name.into(),
        kind: f.kind,
    };
    let mut c: Vec<ColumnDef> = HEAD.iter().map(fixed).collect();
    c.extend(FIXED_RULES.iter().map(|r| ColumnDef {
        name: format!("violations_{r}"),
        kind: CellKind::U32,
    }));
    c.push(ColumnDef {
        name: JSON_COLUMN.into(),
        kind: CellKind::Str,
    });
    c.extend(TAIL.iter().map(fixed));
    c
}

/// The names are version 1's columns.
pub fn is_v1(names: &[&str]) -> bool {
    let c = columns();
    c.len() == names.len() && c.iter().zip(names).all(|(c, n)| c.name == *n)
}

/// The row of version 1's cells (in [`columns`] order, of their kinds).
pub fn row(cells: Vec<Cell>) -> Result<BatchRow, String> {
    let n = HEAD.len() + FIXED_RULES.len() + 1 + TAIL.len();
    if cells.len() != n {
        return Err(format!("{} values, expected {n}", cells.len()));
    }
    let mut cells = cells.into_iter();
    let mut row = BatchRow::default();
    let set = |fields: &[rulesim_schemas::batch::Field],
               row: &mut BatchRow,
               cells: &mut dyn Iterator<Item = Cell>| {
        for f in fields {
            let c = cells.next().ok_or("too few values")?;
            f.set(row, c)
                .ok_or_else(|| format!("column {}: expected {}", f.name, f.kind.expected()))?;
        }
        Ok::<(), String>(())
    };
    set(HEAD, &mut row, &mut cells)?;
    let mut fixed = Vec::new();
    for r in FIXED_RULES {
        match cells.next() {
            Some(Cell::U32(v)) => fixed.push((r, v)),
            _ => return Err(format!("column violations_{r}: expected a count")),
        }
    }
    let Some(Cell::Str(json)) = cells.next() else {
        return Err(format!("column {JSON_COLUMN}: expected text"));
    };
    let counts: std::collections::BTreeMap<String, u32> =
        serde_json::from_str(&json).map_err(|e| {
            format!("column {JSON_COLUMN}: expected {{\"rule\": count, ...}} ({e}), found '{json}'")
        })?;
    row.violations = counts
        .into_iter()
        .map(|(rule, count)| {
            (
                rule,
                RuleViolations {
                    count,
                    first_tick: None,
                },
            )
        })
        .collect();
    for (rule, count) in fixed {
        match row.violations.get(rule) {
            Some(v) if v.count != count => {
                return Err(format!(
                    "column violations_{rule}: {count}, but {JSON_COLUMN} says {}",
                    v.count
                ));
            }
            Some(_) => {}
            // version 1 wrote 0 for a rule the rule set did not have
            None if count == 0 => {}
            None => {
                row.violations.insert(
                    rule.to_string(),
                    RuleViolations {
                        count,
                        first_tick: None,
                    },
                );
            }
        }
    }
    set(TAIL, &mut row, &mut cells)?;
    Ok(row)
}

/// The rules of version-1 rows in today's order: those version 1 had columns for (in their
/// order) that some row has, then the others by name.
pub fn rule_order(rows: &[BatchRow]) -> RowLayout {
    let all: BTreeSet<&str> = rows
        .iter()
        .flat_map(|r| r.violations.keys().map(String::as_str))
        .collect();
    let mut rules: Vec<&str> = FIXED_RULES
        .iter()
        .copied()
        .filter(|r| all.contains(r))
        .collect();
    rules.extend(all.iter().filter(|r| !FIXED_RULES.contains(r)));
    RowLayout::new(rules).expect("names from a set are distinct")
}
