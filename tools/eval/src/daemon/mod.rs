//! `rulesim evald`: the evaluation daemon. It owns one worker pool (the batch machinery of
//! [`crate::batch`]: W server/planner pairs) and runs evaluation jobs (batch grids) in
//! submission order, one at a time on all its workers, keeping everything in its data folder
//! ([`store`]): per job a snapshot of its inputs taken at submission, its rows (as `rulesim
//! batch` writes them), its report and its state.
//!
//! - Requests arrive on the instance's control service, the simulator server's control plane
//!   (`rulesim-ipc`: bounded decoding, refusals echoing the request id): `SubmitJob` (checked
//!   as `rulesim batch` checks a grid, then copied; refused with file:line:col, nothing
//!   queued), `ListJobs`, `JobStatus`, `CancelJob`, `Status`, `Shutdown`.
//! - Nothing is lost on faults: rows are appended as episodes finish (the batch's resume), a
//!   job's state is replaced atomically, and a daemon killed at any moment and started again
//!   on the same folder resumes its running job where it stopped, then the queued ones. The
//!   folder's lock refuses a second daemon.
//! - A cancel stops the job's batch ([`BatchControl`]): its running episodes are cancelled on
//!   their servers and not written, the rows it had are kept. A shutdown (or SIGTERM) stops it
//!   the same way but leaves it `running`, to resume at the next start.
//!
//! Reads the clock: the rate and ETA of the running job, the polling of the control service.

// rates, ETAs and polling need the clock
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

pub mod store;

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use rulesim_ipc::control::{decode_control, reply_to};
use rulesim_ipc::services::{self, CONTROL_SLICE_LEN};
use rulesim_ipc::{IpcError, Role, names};
use rulesim_schemas::FormatError;
use rulesim_schemas::batch::BatchRow;
use rulesim_schemas::wire::{
    ControlReply, ControlRequest, JobState, ServerStatus, WIRE_SCHEMA_VERSION,
};

use crate::batch::{BatchControl, BatchError, BatchOptions, Progress, read_grid, run_grid};
use crate::grid::GridError;
pub use store::{JobRecord, Store};

/// Why the daemon could not start or a request could not be served.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// Another daemon holds the data folder.
    #[error("{dir} is in use by another evaluation daemon ({holder}): one daemon per data folder")]
    Locked {
        /// The data folder.
        dir: String,
        /// What the lock file says of its holder.
        holder: String,
    },
    /// Another process serves the instance.
    #[error("instance '{0}' is already served by another process")]
    AlreadyRunning(String),
    /// A file or folder of the data folder.
    #[error("{what}: {cause}")]
    Io {
        /// What was attempted.
        what: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// No job has this id.
    #[error("no job {0}")]
    NoJob(u64),
    /// The job has ended: nothing to cancel.
    #[error("job {id} is already {state}: nothing to cancel")]
    Finished {
        /// The job.
        id: u64,
        /// Its state's name.
        state: &'static str,
    },
    /// A job's record does not parse.
    #[error("{path}: {message}")]
    Record {
        /// The record file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A submitted grid does not check or run.
    #[error(transparent)]
    Batch(#[from] BatchError),
    /// A submitted grid's scenario sets cannot be listed.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// A scenario file of a submitted grid does not parse.
    #[error(transparent)]
    Format(#[from] FormatError),
    /// The iceoryx2 layer.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

/// What a daemon runs with.
#[derive(Debug, Clone)]
pub struct DaemonOptions {
    /// The instance name its control service is found by.
    pub instance: String,
    /// iceoryx2 file prefix (`None`: `$RULESIM_IOX_PREFIX` or iceoryx2's default).
    pub prefix: Option<String>,
    /// The data folder.
    pub data_dir: PathBuf,
    /// Server/planner pairs shared by the jobs.
    pub workers: usize,
    /// The rulesim binary the pairs run.
    pub exe: PathBuf,
}

/// The job running now, as the control loop sees it.
struct Running {
    id: u64,
    control: Arc<BatchControl>,
    progress: Arc<JobProgress>,
    cancel: bool,
}

/// What the control loop and the job runner share.
#[derive(Default)]
struct Shared {
    running: Option<Running>,
    shutdown: bool,
}

/// Counts a job's rows of this run, for its rate.
#[derive(Default)]
struct JobProgress {
    rows: AtomicU64,
    started: Mutex<Option<Instant>>,
}

impl JobProgress {
    fn rate_per_min(&self) -> Option<f64> {
        let rows = self.rows.load(Ordering::Relaxed);
        let started = (*self.started.lock().ok()?)?;
        let min = started.elapsed().as_secs_f64() / 60.0;
        (rows > 0 && min > 0.0).then(|| rows as f64 / min)
    }
}

impl Progress for JobProgress {
    fn start(&self, _: u64, _: f64) {
        if let Ok(mut s) = self.started.lock() {
            *s = Some(Instant::now());
        }
    }
    fn row(&self, _: &BatchRow, _: f64) {
        self.rows.fetch_add(1, Ordering::Relaxed);
    }
    fn finish(&self) {}
}

/// Runs the daemon until `Shutdown` or SIGTERM/SIGINT.
pub fn run(opts: &DaemonOptions) -> Result<(), DaemonError> {
    let inst = opts.instance.as_str();
    let _span = tracing::info_span!("evald", instance = inst).entered();
    names::check_instance(inst)?;
    // the folder first: a second daemon on it is refused before it touches the instance
    let store = Arc::new(Store::open(&opts.data_dir)?);
    let cfg = rulesim_ipc::config(opts.prefix.as_deref())?;
    rulesim_ipc::cleanup_instance(&cfg, inst);
    let node = rulesim_ipc::create_node(&cfg, Role::Server, inst)?;
    let _ = node.wait(Duration::ZERO);
    let service = rulesim_ipc::control::create_control_service(&cfg, &node, inst)?
        .ok_or_else(|| DaemonError::AlreadyRunning(inst.to_string()))?;
    let control = services::slice_server(&service, CONTROL_SLICE_LEN)?;
    tracing::info!(dir = %store.root().display(), "evaluation daemon ready");

    let shared = Arc::new(Mutex::new(Shared::default()));
    let runner = {
        let (store, shared, opts) = (store.clone(), shared.clone(), opts.clone());
        std::thread::spawn(move || run_jobs(&store, &shared, &opts))
    };
    loop {
        while let Ok(Some(req)) = control.receive() {
            let reply = match decode_control(&req) {
                Err(e) => ControlReply::Refused(e.to_string()),
                Ok(env) => handle(&store, &shared, opts, env.request),
            };
            reply_to(&req, &reply);
        }
        let stop = shared.lock().map(|s| s.shutdown).unwrap_or(true);
        if stop {
            break;
        }
        if let Err(NodeWaitFailure::Interrupt | NodeWaitFailure::TerminationRequest) =
            node.wait(Duration::from_millis(20))
        {
            tracing::info!("signal: shutting down");
            shut_down(&shared);
            break;
        }
    }
    let _ = runner.join();
    tracing::info!("evaluation daemon stopped");
    Ok(())
}

/// Stops the running job's batch without cancelling the job (it resumes at the next start)
/// and ends the runner.
fn shut_down(shared: &Mutex<Shared>) {
    let control = shared.lock().ok().and_then(|mut s| {
        s.shutdown = true;
        s.running.as_ref().map(|r| r.control.clone())
    });
    if let Some(c) = control {
        c.cancel();
    }
}

fn handle(
    store: &Store,
    shared: &Arc<Mutex<Shared>>,
    opts: &DaemonOptions,
    req: ControlRequest,
) -> ControlReply {
    let info = |r: &JobRecord| {
        let rate = shared.lock().ok().and_then(|s| {
            s.running
                .as_ref()
                .filter(|x| x.id == r.id)
                .and_then(|x| x.progress.rate_per_min())
        });
        store.info(r, rate)
    };
    let refused = |e: DaemonError| ControlReply::Refused(e.to_string());
    match req {
        ControlRequest::Status => ControlReply::Status(ServerStatus {
            schema_version: WIRE_SCHEMA_VERSION,
            instance: opts.instance.clone(),
            pid: std::process::id(),
            planner_attached: false,
            episodes_served: 0,
            running: None,
        }),
        ControlRequest::Shutdown => {
            shut_down(shared);
            ControlReply::ShuttingDown
        }
        ControlRequest::StartEpisode(_) | ControlRequest::Cancel => ControlReply::Refused(
            "this is an evaluation daemon: episodes go to a simulator server (rulesim serve); \
             submit a grid with rulesim jobs submit"
                .into(),
        ),
        ControlRequest::SubmitJob(s) => {
            let _guard = shared.lock();
            match store.submit(&s) {
                Ok(r) => {
                    tracing::info!(job = r.id, grid = %r.grid, episodes = r.episodes, "job queued");
                    ControlReply::Job(store.info(&r, None))
                }
                Err(e) => refused(e),
            }
        }
        ControlRequest::ListJobs => match store.list() {
            Ok(rs) => ControlReply::Jobs(rs.iter().map(info).collect()),
            Err(e) => refused(e),
        },
        ControlRequest::JobStatus(id) => match store.load(id) {
            Ok(r) => ControlReply::Job(info(&r)),
            Err(e) => refused(e),
        },
        ControlRequest::CancelJob(id) => {
            cancel(store, shared, id).map_or_else(refused, |r| ControlReply::Job(info(&r)))
        }
    }
}

/// Cancels a queued job at once, a running one through its batch (the runner then records it
/// `cancelled`); a finished job is refused.
fn cancel(store: &Store, shared: &Mutex<Shared>, id: u64) -> Result<JobRecord, DaemonError> {
    let mut s = shared.lock().map_err(|_| DaemonError::NoJob(id))?;
    let mut r = store.load(id)?;
    if r.state.is_final() {
        return Err(DaemonError::Finished {
            id,
            state: r.state.name(),
        });
    }
    match s.running.as_mut().filter(|x| x.id == id) {
        Some(running) => {
            running.cancel = true;
            let c = running.control.clone();
            // the servers' replies take a moment: the control loop goes on meanwhile
            std::thread::spawn(move || c.cancel());
            tracing::info!(job = id, "cancelling the running job");
        }
        None => {
            r.state = JobState::Cancelled;
            store.save(&r)?;
            tracing::info!(job = id, "queued job cancelled");
        }
    }
    Ok(r)
}

/// The job runner: the oldest job not finished (a `running` one first: it was interrupted),
/// one at a time, until the daemon shuts down.
fn run_jobs(store: &Store, shared: &Mutex<Shared>, opts: &DaemonOptions) {
    loop {
        let next = {
            let Ok(mut s) = shared.lock() else { return };
            if s.shutdown {
                return;
            }
            match store.list() {
                Ok(rs) => rs.into_iter().find(|r| !r.state.is_final()).map(|mut r| {
                    r.state = JobState::Running;
                    let control = Arc::new(BatchControl::default());
                    let progress = Arc::new(JobProgress::default());
                    s.running = Some(Running {
                        id: r.id,
                        control: control.clone(),
                        progress: progress.clone(),
                        cancel: false,
                    });
                    (r, control, progress)
                }),
                Err(e) => {
                    // a job's record is unreadable (edited by hand?): say so now and then
                    tracing::error!("cannot list the jobs: {e}; retrying in 5 s");
                    drop(s);
                    std::thread::sleep(Duration::from_secs(5));
                    continue;
                }
            }
        };
        let Some((mut r, control, progress)) = next else {
            std::thread::sleep(Duration::from_millis(100));
            continue;
        };
        let _span = tracing::info_span!("job", id = r.id).entered();
        let outcome = store
            .save(&r)
            .and_then(|()| run_job(store, &r, opts, control, &progress));
        let Ok(mut s) = shared.lock() else { return };
        let cancelled = s.running.take().is_some_and(|x| x.cancel);
        match outcome {
            _ if cancelled => r.state = JobState::Cancelled,
            // stopped by a shutdown: still running, resumed at the next start
            _ if s.shutdown => {}
            Ok(()) => r.state = JobState::Done,
            Err(e) => {
                tracing::error!("job failed: {e}");
                r.state = JobState::Failed;
                r.error = Some(e.to_string());
            }
        }
        tracing::info!(state = r.state.name(), "job stopped");
        if let Err(e) = store.save(&r) {
            tracing::error!("cannot record the job's state: {e}");
        }
    }
}

/// Runs (or resumes) one job's batch in its folder, then writes its report.
fn run_job(
    store: &Store,
    r: &JobRecord,
    opts: &DaemonOptions,
    control: Arc<BatchControl>,
    progress: &JobProgress,
) -> Result<(), DaemonError> {
    let folder = store.folder(r.id);
    let out = folder.join("out");
    let batch = BatchOptions {
        exe: opts.exe.clone(),
        out: out.clone(),
        workers: opts.workers.max(1),
        shard: r.shard(),
        record: false,
        fault_first: None,
        planner_threads: r.threads,
        planner_sets: r.sets.clone(),
        variants: r.variants.iter().map(|v| folder.join(v)).collect(),
        planner_rules: None,
        control: Some(control.clone()),
    };
    tracing::info!(episodes = r.episodes, "job runs");
    // the grid as submitted, its absolute paths resolved into the snapshot
    let (grid, base) = read_grid(&folder.join(&r.input_grid))?;
    let base = base.moved(&r.input_root, folder.join("input"));
    let summary = run_grid(&grid, &base, &batch, progress)?;
    if control.stopped() {
        return Ok(());
    }
    tracing::info!(
        ran = summary.ran,
        failed = summary.failed,
        "job's episodes done"
    );
    let csv = PathBuf::from(&summary.csv);
    crate::report::write(&[csv], Some(&out)).map_err(|e| DaemonError::Record {
        path: out.join("report.md").display().to_string(),
        message: e.to_string(),
    })?;
    Ok(())
}
