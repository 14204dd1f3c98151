//! `rulesim-eval`: the evaluation side of rulesim, below the command line.
//!
//! Owns: the jobs of a batch grid and their shards ([`grid`]), the server/planner process
//! pairs that run them ([`batch::pair`]), the worker pool that runs a grid and appends one result row
//! per episode ([`batch`]), the result-row files, CSV and Parquet ([`rows`]), the report
//! that merges them into `report.md` and `report.svg` ([`report`]), the evaluation daemon
//! that runs submitted grids as jobs on one worker pool ([`daemon`]), and the rule-set study
//! that runs one grid per planner rule set and compares them side by side ([`study`]). The planner of a row is a
//! [`rulesim_schemas::PlannerSpec`], named as the command line names planners
//! (`rulesim_planners::parse`, [`grid::grid_planner`]); the variants (names, labels, order) are a
//! [`rulesim_schemas::VariantSet`]'s.
//!
//! May depend on: `rulesim-schemas`, `rulesim-client` (control requests), `rulesim-ipc` (the
//! daemon's control service), `rulesim-engine` (rule sets), `rulesim-planners` and
//! `rulesim-mcts` (the checks before a grid runs), `rulesim-world` (the cancel reason); the
//! episodes themselves run in server and planner processes.

pub mod batch;
pub mod daemon;
pub mod grid;
pub mod report;
pub mod rows;
pub mod study;

pub use batch::pair::{ChildGuard, Pair, PairError, RequestError, request_episode};
pub use batch::{
    BatchControl, BatchError, BatchOptions, BatchSummary, Progress, Quiet, check_grid, job_work,
    planner_sets, read_grid, run_grid, run_grid_file,
};
pub use grid::{
    GridBase, GridError, Job, ScenarioSetError, Shard, grid_planner, grid_variants, jobs,
    scenario_files, shard_jobs,
};
pub use rows::{
    CsvAppender, ResultsFile, RowsError, read_csv, read_parquet, read_results, read_rows,
    write_parquet,
};
pub use study::{
    PreparedStudy, StudyError, StudyOptions, StudySet, StudySummary, StudyWritten, prepare_study,
    run_study, write_study,
};
