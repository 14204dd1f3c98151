//! Control-client commands: `rulesim serve`, `rulesim episode`, `rulesim status`,
//! `rulesim shutdown`, and the default mode of `rulesim run` (a server and a planner process
//! spawned from this binary on a fresh instance).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use rulesim_client::ControlClient;
use rulesim_schemas::EpisodeResult;
use rulesim_schemas::wire::{ControlReply, ControlRequest, EpisodeRequest, WaitMode};
use rulesim_server::{ServeOptions, SimServer};

use crate::out;

/// `rulesim serve`.
pub fn serve(
    instance: &str,
    wait: WaitMode,
    step_timeout_ms: u64,
    attach_timeout_ms: u64,
    parent_pid: Option<u32>,
) -> Result<()> {
    let mut opts = ServeOptions::new(instance);
    opts.parent_pid = parent_pid;
    opts.wait_mode = wait;
    opts.step_timeout = Duration::from_millis(step_timeout_ms);
    opts.attach_timeout = Duration::from_millis(attach_timeout_ms);
    let mut server = SimServer::start(opts)?;
    let stop = server.serve()?;
    tracing::info!(?stop, "served");
    Ok(())
}

/// Sends one episode request and returns the result (a refusal is an error).
pub fn request_episode(
    client: &ControlClient,
    req: &EpisodeRequest,
    timeout: Duration,
) -> Result<EpisodeResult> {
    match client.request(&ControlRequest::StartEpisode(req.clone()), timeout)? {
        ControlReply::Episode(r) => Ok(r),
        ControlReply::Refused(msg) => bail!("{msg}"),
        other => bail!("unexpected reply from the server: {other:?}"),
    }
}

fn absolute(p: &Path) -> Result<PathBuf> {
    if p.is_absolute() {
        return Ok(p.to_path_buf());
    }
    Ok(std::env::current_dir()
        .context("cannot read the current directory")?
        .join(p))
}

/// `rulesim episode`: one episode on a running server with whatever planner is attached.
#[allow(clippy::too_many_arguments)]
pub fn episode(
    instance: &str,
    scenario: &Path,
    seed: u64,
    ego: Option<u32>,
    time_limit_s: Option<f64>,
    record: Option<&Path>,
    step_timeout_ms: Option<u32>,
    attach_timeout_ms: Option<u32>,
    timeout_s: u64,
    rules: Option<&Path>,
    no_rules: bool,
    json: bool,
) -> Result<()> {
    if rules.is_some() && no_rules {
        anyhow::bail!("--rules and --no-rules exclude each other");
    }
    if let Some(r) = rules {
        // a bad rule set is reported here, with its positions, before the server sees it
        crate::rules::load(r)?;
    }
    let client = ControlClient::connect(instance, None, Duration::from_secs(5))?;
    // the server may run elsewhere: send absolute paths, print the recording path as given
    let req = EpisodeRequest {
        scenario: absolute(scenario)?.display().to_string(),
        seed,
        ego,
        time_limit_s,
        step_timeout_ms,
        attach_timeout_ms,
        record: record
            .map(absolute)
            .transpose()?
            .map(|p| p.display().to_string()),
        rules: rules
            .map(absolute)
            .transpose()?
            .map(|p| p.display().to_string()),
        no_rules,
    };
    let mut r = request_episode(&client, &req, Duration::from_secs(timeout_s))?;
    if r.recording.is_some() {
        r.recording = record.map(|p| p.display().to_string());
    }
    print_result(&r, json)
}

/// Prints a result as `rulesim run` does.
pub fn print_result(r: &EpisodeResult, json: bool) -> Result<()> {
    out(&if json {
        serde_json::to_string(r)?
    } else {
        crate::run::summary(r)
    })
}

/// `rulesim status`.
pub fn status(instance: &str, json: bool) -> Result<()> {
    let client = ControlClient::connect(instance, None, Duration::from_secs(5))?;
    match client.request(&ControlRequest::Status, Duration::from_secs(5))? {
        ControlReply::Status(s) => {
            if json {
                out(&serde_json::json!({
                    "instance": s.instance,
                    "pid": s.pid,
                    "planner_attached": s.planner_attached,
                    "episodes_served": s.episodes_served,
                    "running": s.running.map(|(e, t)| serde_json::json!({"episode": e, "tick": t})),
                })
                .to_string())
            } else {
                out(&format!(
                    "instance {} (pid {}): planner {}, {} episodes served{}",
                    s.instance,
                    s.pid,
                    if s.planner_attached {
                        "attached"
                    } else {
                        "not attached"
                    },
                    s.episodes_served,
                    s.running
                        .map(|(e, t)| format!(", episode {e} running at tick {t}"))
                        .unwrap_or_default()
                ))
            }
        }
        other => bail!("unexpected reply from the server: {other:?}"),
    }
}

/// `rulesim shutdown`.
pub fn shutdown(instance: &str) -> Result<()> {
    let client = ControlClient::connect(instance, None, Duration::from_secs(5))?;
    match client.request(&ControlRequest::Shutdown, Duration::from_secs(30)) {
        Ok(ControlReply::ShuttingDown) => Ok(()),
        // gone before its reply reached us: what was asked for
        Err(rulesim_client::ClientError::ServerVanished { .. }) => Ok(()),
        Ok(other) => bail!("unexpected reply from the server: {other:?}"),
        Err(e) => Err(e.into()),
    }
}

/// A child process killed when dropped (unless it already exited).
pub struct ChildGuard {
    what: &'static str,
    child: Option<Child>,
}

impl ChildGuard {
    /// Spawns this binary with arguments.
    pub fn spawn_self(what: &'static str, args: &[&str]) -> Result<Self> {
        let exe = std::env::current_exe().context("cannot locate the rulesim binary")?;
        let child = Command::new(&exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot start the {what} ({})", exe.display()))?;
        Ok(Self {
            what,
            child: Some(child),
        })
    }

    /// Waits up to `timeout` for the child to exit by itself, then kills it.
    pub fn finish(mut self, timeout: Duration) -> Result<()> {
        let Some(mut child) = self.child.take() else {
            return Ok(());
        };
        let start = Instant::now();
        loop {
            if let Some(status) = child.try_wait()? {
                if !status.success() {
                    bail!("the {} exited with {status}", self.what);
                }
                return Ok(());
            }
            if start.elapsed() >= timeout {
                let _ = child.kill();
                let _ = child.wait();
                bail!(
                    "the {} did not exit within {} ms and was killed",
                    self.what,
                    timeout.as_millis()
                );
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
/// killed if dropped).
pub struct Pair {
    /// The instance.
    pub instance: String,
    /// The control client.
    pub client: ControlClient,
    server: ChildGuard,
    planner: ChildGuard,
}

impl Pair {
    /// Spawns `rulesim serve` and `rulesim plan` with the planner arguments `planner`
    /// (`--planner NAME` and its options).
    pub fn spawn(planner: &[String]) -> Result<Self> {
        Self::spawn_with(&[], planner)
    }

    /// [`Pair::spawn`] with extra `rulesim serve` arguments (e.g. `--wait event`).
    pub fn spawn_with(server_args: &[&str], planner: &[String]) -> Result<Self> {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let instance = format!("run-{}-{nanos:08x}", std::process::id());
        let me = std::process::id().to_string();
        let mut sargs = vec!["serve", "--instance", &instance, "--parent-pid", &me];
        sargs.extend_from_slice(server_args);
        let server = ChildGuard::spawn_self("server", &sargs)?;
        let client = ControlClient::connect(&instance, None, Duration::from_secs(10))
            .context("the spawned server did not come up")?;
        let mut args: Vec<&str> = vec!["plan", "--instance", &instance];
        args.extend(planner.iter().map(String::as_str));
        let planner = ChildGuard::spawn_self("planner", &args)?;
        Ok(Self {
            instance,
            client,
            server,
            planner,
        })
    }

    /// Shuts the server down (which releases the planner) and waits for both to exit.
    pub fn close(self) -> Result<()> {
        let Pair {
            instance,
            client,
            server,
            planner,
        } = self;
        let reply = client.request(&ControlRequest::Shutdown, Duration::from_secs(10));
        if !matches!(
            reply,
            Ok(ControlReply::ShuttingDown)
                | Err(rulesim_client::ClientError::ServerVanished { .. })
        ) {
            tracing::warn!(?reply, "shutdown not confirmed");
        }
        tracing::debug!(%instance, "closing");
        // the server lingers until its control clients left
        drop(client);
        let s = server.finish(Duration::from_secs(5));
        let p = planner.finish(Duration::from_secs(5));
        s.and(p)
    }
}
