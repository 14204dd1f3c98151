//! Server/planner process pairs: `rulesim serve` and `rulesim plan` started from the rulesim
//! binary on a fresh instance, and episode requests to them.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use rulesim_client::{ClientError, ControlClient, PREFIX_ENV};
use rulesim_schemas::EpisodeResult;
use rulesim_schemas::wire::{ControlReply, ControlRequest, EpisodeRequest};

/// Why a process pair could not be started or stopped.
#[derive(Debug, thiserror::Error)]
pub enum PairError {
    /// The process could not be started.
    #[error("cannot start the {what} ({exe}): {cause}")]
    Spawn {
        /// "server" or "planner".
        what: &'static str,
        /// The executable.
        exe: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The server started but its control service did not appear.
    #[error("the spawned server did not come up: {0}")]
    NoServer(ClientError),
    /// A process could not be waited for.
    #[error("cannot wait for the {what}: {cause}")]
    Wait {
        /// "server" or "planner".
        what: &'static str,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// A process exited with a failure.
    #[error("the {what} exited with {status}")]
    Exit {
        /// "server" or "planner".
        what: &'static str,
        /// Its exit status.
        status: std::process::ExitStatus,
    },
    /// A process did not exit in time.
    #[error("the {what} did not exit within {ms} ms and was killed")]
    Killed {
        /// "server" or "planner".
        what: &'static str,
        /// How long it was given.
        ms: u128,
    },
}

/// Why an episode request gave no result.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    /// The control request failed (server gone, no reply in time, ...).
    #[error(transparent)]
    Client(#[from] ClientError),
    /// The server refused the episode (bad scenario, no planner, ...).
    #[error("{0}")]
    Refused(String),
    /// The server answered something else.
    #[error("unexpected reply from the server: {0}")]
    Unexpected(String),
}

/// Sends one episode request and returns the result (a refusal is an error).
pub fn request_episode(
    client: &ControlClient,
    req: &EpisodeRequest,
    timeout: Duration,
) -> Result<EpisodeResult, RequestError> {
    match client.request(&ControlRequest::StartEpisode(req.clone()), timeout)? {
        ControlReply::Episode(r) => Ok(r),
        ControlReply::Refused(msg) => Err(RequestError::Refused(msg)),
        other => Err(RequestError::Unexpected(format!("{other:?}"))),
    }
}

/// A child process killed when dropped (unless it already exited).
pub struct ChildGuard {
    what: &'static str,
    child: Option<Child>,
}

impl ChildGuard {
    /// Starts `exe` with arguments (stdin and stdout closed, stderr inherited).
    pub fn spawn(what: &'static str, exe: &Path, args: &[&str]) -> Result<Self, PairError> {
        Self::spawn_with_prefix(what, exe, args, None)
    }

    /// [`ChildGuard::spawn`] with the iceoryx2 prefix `prefix` (else the inherited one).
    pub fn spawn_with_prefix(
        what: &'static str,
        exe: &Path,
        args: &[&str],
        prefix: Option<&str>,
    ) -> Result<Self, PairError> {
        let mut cmd = Command::new(exe);
        if let Some(p) = prefix {
            cmd.env(PREFIX_ENV, p);
        }
        let child = cmd
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|cause| PairError::Spawn {
                what,
                exe: exe.display().to_string(),
                cause,
            })?;
        Ok(Self {
            what,
            child: Some(child),
        })
    }

    /// Waits up to `timeout` for the child to exit by itself, then kills it.
    pub fn finish(mut self, timeout: Duration) -> Result<(), PairError> {
        let Some(mut child) = self.child.take() else {
            return Ok(());
        };
        let what = self.what;
        let start = Instant::now();
        loop {
            if let Some(status) = child
                .try_wait()
                .map_err(|cause| PairError::Wait { what, cause })?
            {
                if !status.success() {
                    return Err(PairError::Exit { what, status });
                }
                return Ok(());
            }
            if start.elapsed() >= timeout {
                let _ = child.kill();
                let _ = child.wait();
                return Err(PairError::Killed {
                    what,
                    ms: timeout.as_millis(),
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A server and a planner process on a fresh instance, shut down on [`Pair::close`] (and
/// killed if dropped). Unless `$RULESIM_IOX_PREFIX` names a prefix, the pair gets a private
/// one whose files are removed once both processes are gone (nothing stays in `/dev/shm`).
pub struct Pair {
    /// The instance.
    pub instance: String,
    /// The control client.
    pub client: ControlClient,
    server: ChildGuard,
    planner: ChildGuard,
    // declared last: dropped after the processes and the client
    files: PrivateFiles,
}

/// The private prefix of a pair, its files removed when dropped.
struct PrivateFiles(Option<String>);

impl Drop for PrivateFiles {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            let n = rulesim_client::remove_prefix_files(&p);
            tracing::debug!(prefix = %p, files = n, "private prefix removed");
        }
    }
}

/// A fresh instance name for processes of this one: `PREFIX-PID-NANOS`.
pub fn fresh_instance(prefix: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("{prefix}-{}-{nanos:08x}", std::process::id())
}

impl Pair {
    /// Starts `EXE serve` (with `server_args`, e.g. `--wait event`) and `EXE plan` with the
    /// planner arguments `planner` (`--planner NAME` and its options) on a fresh instance; the
    /// server stops when this process is gone.
    pub fn spawn(exe: &Path, server_args: &[&str], planner: &[String]) -> Result<Self, PairError> {
        let instance = fresh_instance("run");
        let inherited = std::env::var(PREFIX_ENV).ok().filter(|p| !p.is_empty());
        let files = PrivateFiles(inherited.is_none().then(|| {
            // what a killed run left behind goes first
            rulesim_client::remove_stale_private_prefixes("p");
            rulesim_client::private_prefix("p")
        }));
        let prefix = inherited.as_deref().or(files.0.as_deref());
        let me = std::process::id().to_string();
        let mut sargs = vec!["serve", "--instance", &instance, "--parent-pid", &me];
        sargs.extend_from_slice(server_args);
        let server = ChildGuard::spawn_with_prefix("server", exe, &sargs, prefix)?;
        let client = ControlClient::connect(&instance, prefix, Duration::from_secs(10))
            .map_err(PairError::NoServer)?;
        let mut args: Vec<&str> = vec!["plan", "--instance", &instance];
        args.extend(planner.iter().map(String::as_str));
        let planner = ChildGuard::spawn_with_prefix("planner", exe, &args, prefix)?;
        Ok(Self {
            instance,
            client,
            server,
            planner,
            files,
        })
    }

    /// The iceoryx2 prefix the pair runs with (`None`: iceoryx2's default).
    pub fn prefix(&self) -> Option<String> {
        std::env::var(PREFIX_ENV)
            .ok()
            .filter(|p| !p.is_empty())
            .or_else(|| self.files.0.clone())
    }

    /// Shuts the server down (which releases the planner) and waits for both to exit.
    pub fn close(self) -> Result<(), PairError> {
        let Pair {
            instance,
            client,
            server,
            planner,
            files,
        } = self;
        let reply = client.request(&ControlRequest::Shutdown, Duration::from_secs(10));
        if !matches!(
            reply,
            Ok(ControlReply::ShuttingDown) | Err(ClientError::ServerVanished { .. })
        ) {
            tracing::warn!(?reply, "shutdown not confirmed");
        }
        tracing::debug!(%instance, "closing");
        // the server lingers until its control clients left
        drop(client);
        let s = server.finish(Duration::from_secs(5));
        let p = planner.finish(Duration::from_secs(5));
        drop(files);
        s.and(p)
    }
}

/// The running executable (the rulesim binary re-executes itself for the server and planner
/// roles).
pub fn current_exe() -> Result<PathBuf, std::io::Error> {
    std::env::current_exe()
}
