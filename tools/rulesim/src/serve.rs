//! `rulesim serve`: the simulator server of an instance.

use std::time::Duration;

use anyhow::Result;
use clap::ValueEnum;
use rulesim_schemas::wire::WaitMode;
use rulesim_server::{ServeOptions, SimServer};

/// `rulesim serve`.
#[derive(clap::Args)]
pub struct Args {
    /// Instance name: services are `rulesim/<instance>/...`.
    #[arg(long)]
    instance: String,
    /// How the lock-step loop waits for the planner.
    #[arg(long, value_enum, default_value_t = WaitArg::Spin)]
    wait: WaitArg,
    /// With `--wait event`: how long to poll for an action before sleeping (µs; 0 sleeps at
    /// once, the better choice when more processes than cores take turns).
    #[arg(long, default_value_t = rulesim_client::EVENT_SPIN.as_micros() as u64)]
    event_spin_us: u64,
    /// Default per-step planner timeout (ms).
    #[arg(long, default_value_t = 2000)]
    step_timeout_ms: u64,
    /// How long an episode request waits for a planner to attach (ms).
    #[arg(long, default_value_t = 10_000)]
    attach_timeout_ms: u64,
    /// The longest episode a request may ask for (s); longer ones are refused.
    #[arg(long, default_value_t = 3600.0)]
    max_time_limit_s: f64,
    /// The folder the server may write recordings in (requests naming a path outside it are
    /// refused; only folders inside it are created).
    #[arg(long, default_value = ".")]
    data_dir: std::path::PathBuf,
    /// Stop once the parent process is no longer this one (used by `rulesim run`).
    #[arg(long, hide = true)]
    parent_pid: Option<u32>,
}

/// `--wait`.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum WaitArg {
    /// Busy polling with `yield_now` (lowest latency).
    Spin,
    /// iceoryx2 events (sleeps while waiting).
    Event,
}

pub fn command(a: Args) -> Result<()> {
    let mut opts = ServeOptions::new(&a.instance);
    opts.parent_pid = a.parent_pid;
    opts.wait_mode = match a.wait {
        WaitArg::Spin => WaitMode::Spin,
        WaitArg::Event => WaitMode::Event,
    };
    opts.event_spin = Duration::from_micros(a.event_spin_us);
    opts.step_timeout = Duration::from_millis(a.step_timeout_ms);
    opts.attach_timeout = Duration::from_millis(a.attach_timeout_ms);
    if !(a.max_time_limit_s.is_finite() && a.max_time_limit_s > 0.0) {
        anyhow::bail!(
            "--max-time-limit-s: expected a finite number > 0, found {}",
            a.max_time_limit_s
        );
    }
    opts.max_time_limit_s = a.max_time_limit_s;
    if !a.data_dir.is_dir() {
        anyhow::bail!("--data-dir {}: not a folder", a.data_dir.display());
    }
    opts.data_dir = a.data_dir;
    let mut server = SimServer::start(opts)?;
    let stop = server.serve()?;
    tracing::info!(?stop, "served");
    Ok(())
}
