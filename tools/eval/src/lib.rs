//! `rulesim-eval`: the evaluation side of rulesim, below the command line.
//!
//! Owns: the jobs of a batch grid and their shards ([`grid`]), the server/planner process
//! pairs that run them ([`batch::pair`]), the worker pool that runs a grid and appends one result row
//! per episode ([`batch`]), the result-row files, CSV and Parquet ([`rows`]), and the report
//! that merges them into `report.md` and `report.svg` ([`report`]). The planner of a row is a
//! [`rulesim_schemas::PlannerSpec`]; the variants (names, labels, order) are a
//! [`rulesim_schemas::VariantSet`]'s.
//!
//! May depend on: `rulesim-schemas`, `rulesim-client` (control requests), `rulesim-server`
//! (rule sets); never on the world or the planners themselves (episodes run in processes).

pub mod batch;
pub mod grid;
pub mod report;
pub mod rows;

pub use batch::pair::{ChildGuard, Pair, PairError, RequestError, request_episode};
pub use batch::{
    BatchError, BatchOptions, BatchSummary, Progress, Quiet, job_work, planner_sets, read_grid,
    run_grid, run_grid_file,
};
pub use grid::{GridError, Job, Shard, grid_variants, jobs, shard_jobs};
pub use legacy::read_csv;
pub use rows::{
    CsvAppender, ResultsFile, RowsError, read_parquet, read_results, read_rows, write_parquet,
};

/// Transitional: what `rulesim experiment` (`tools/rulesim/src/experiment.rs`) reads of the
/// rows to pick the episodes that get a viewer page, under the names of result-row version 1.
/// Remove once it reads [`rows::read_csv`] and asks `r.collided || r.any_violation()` (which
/// also covers rules other than these two).
pub mod legacy {
    use std::path::Path;

    use crate::rows::RowsError;

    /// A row's recording and violations, as version 1 named them.
    #[derive(Debug, Clone, PartialEq, Eq)]
    pub struct ViewerRow {
        /// The recording's path (empty without one).
        pub recording: String,
        /// The ego collided.
        pub collided: bool,
        /// The `zipper` rule's count.
        pub violations_zipper: u32,
        /// The `safe_distance` rule's count.
        pub violations_safe_distance: u32,
    }

    /// The rows of a CSV results file ([`crate::rows::read_csv`]) as [`ViewerRow`]s.
    pub fn read_csv(path: &Path) -> Result<Vec<ViewerRow>, RowsError> {
        Ok(crate::rows::read_csv(path)?
            .into_iter()
            .map(|r| ViewerRow {
                violations_zipper: r.count("zipper"),
                violations_safe_distance: r.count("safe_distance"),
                recording: r.recording,
                collided: r.collided,
            })
            .collect())
    }
}
