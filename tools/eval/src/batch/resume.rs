//! What a batch resumes from an existing results file.

use super::*;

/// What a batch resumes: the keys done and the layout to append in, and the file's rows if it
/// must first be rewritten in that layout (a file of an older result-row version, or a header
/// of other rules without rows).
pub(super) struct Resume {
    pub(super) done: BTreeSet<String>,
    pub(super) layout: RowLayout,
    rewrite: Option<crate::rows::ResultsFile>,
}

/// Reads an existing results file (if any) for a batch of `layout`'s rules: the file's own
/// layout if its rows have those rules (in any order), else refused. Writes nothing.
pub(super) fn resume(csv: &Path, layout: RowLayout) -> Result<Resume, BatchError> {
    if !csv.exists() {
        return Ok(Resume {
            done: BTreeSet::new(),
            layout,
            rewrite: None,
        });
    }
    let file = read_csv_file(csv)?;
    let sorted = |l: &RowLayout| l.rules().iter().cloned().collect::<BTreeSet<String>>();
    // version-1 rows name their rules only when they ran: a file of failures has none
    let known = file.version == ROW_VERSION || file.rows.iter().any(|r| !r.violations.is_empty());
    if !file.rows.is_empty() && known && sorted(&file.layout) != sorted(&layout) {
        return Err(BatchError::RulesDiffer {
            csv: csv.display().to_string(),
            recorded: file.layout.rules().join(", "),
            requested: layout.rules().join(", "),
        });
    }
    let done = file.rows.iter().map(|r| r.key.clone()).collect();
    Ok(if file.version == ROW_VERSION && !file.rows.is_empty() {
        Resume {
            done,
            layout: file.layout,
            rewrite: None,
        }
    } else {
        let same = file.version == ROW_VERSION && file.layout == layout;
        Resume {
            done,
            layout,
            rewrite: (!same).then_some(file),
        }
    })
}

impl Resume {
    /// Rewrites the file in the layout to append in, if it must be.
    pub(super) fn rewrite(&self, csv: &Path) -> Result<(), BatchError> {
        let Some(file) = &self.rewrite else {
            return Ok(());
        };
        rewrite_csv(csv, &self.layout, &file.rows)?;
        if file.version != ROW_VERSION {
            tracing::warn!(
                "{}: upgraded from result-row version {} to {ROW_VERSION} ({} rows; every rule its own columns, the first-violation ticks of these rows empty: version {} did not record them)",
                csv.display(),
                file.version,
                file.rows.len(),
                file.version
            );
        }
        Ok(())
    }
}
