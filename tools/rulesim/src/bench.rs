//! `rulesim bench world` (world steps per second beside the criterion suite) and
//! `rulesim bench ipc` (the lock-step round trip over iceoryx2 against the same loop in-process).

use std::time::Instant;

use anyhow::{Result, bail};
use rulesim_schemas::{EgoAction, MacroAction};
use rulesim_world::synthetic::dense_merge;

use crate::out;

/// Steps per segment before the dense merge is reset to its start (keeps the vehicle count).
const SEGMENT: u64 = 25;

pub fn world(vehicles: usize, steps: u64, json: bool) -> Result<()> {
    if vehicles == 0 || steps == 0 {
        bail!("--vehicles and --steps must be at least 1");
    }
    let start = dense_merge(vehicles, 7).world().clone();
    let action = EgoAction::Macro(MacroAction::GapKeeping);
    let mut done = 0;
    let mut elapsed = 0.0;
    let mut sink = 0u64;
    while done < steps {
        let mut w = start.clone();
        let n = SEGMENT.min(steps - done);
        let t0 = Instant::now();
        for _ in 0..n {
            w.step(&action)?;
        }
        elapsed += t0.elapsed().as_secs_f64();
        sink ^= w.digest();
        done += n;
    }
    let sps = steps as f64 / elapsed;
    tracing::debug!(sink, "bench done");
    if json {
        out(
            &serde_json::json!({"vehicles": vehicles, "steps": steps, "steps_per_s": sps})
                .to_string(),
        )?;
    } else {
        out(&format!(
            "{vehicles} vehicles: {sps:.0} world steps/s over {steps} steps"
        ))?;
    }
    Ok(())
}

/// Median, p99 (µs) and steps/s of a set of round trips.
fn stats(rtts: &mut [u64], wall: std::time::Duration) -> serde_json::Value {
    rtts.sort_unstable();
    let pick = |q: f64| {
        let i = ((rtts.len() as f64 - 1.0) * q).round() as usize;
        rtts.get(i).copied().unwrap_or(0) as f64 / 1000.0
    };
    let mean = rtts.iter().sum::<u64>() as f64 / rtts.len().max(1) as f64 / 1000.0;
    serde_json::json!({
        "median_us": pick(0.5),
        "p99_us": pick(0.99),
        "mean_us": mean,
        "max_us": pick(1.0),
        "steps_per_s": rtts.len() as f64 / wall.as_secs_f64(),
    })
}

/// `rulesim bench ipc`: the lock-step round trip (snapshot -> action) with a trivial planner
/// process (`rulesim plan --planner constant`), spin and event waiting, against the same loop
/// in-process, all in one run. The snapshot is a real one (a 20-vehicle dense merge).
pub fn ipc(steps: u64, json: bool) -> Result<()> {
    use rulesim_client::Planner as _;
    use rulesim_schemas::wire::{Snapshot, WaitMode};
    use rulesim_server::{ServeOptions, SimServer, serve::snapshot_of};

    if steps == 0 {
        bail!("--steps must be at least 1");
    }
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let instance = format!("bench-{}-{nanos:08x}", std::process::id());
    let mut server = SimServer::start(ServeOptions::new(&instance))?;
    let planner = crate::control::ChildGuard::spawn_self(
        "planner",
        &["plan", "--instance", &instance, "--planner", "constant"],
    )?;
    let ep = dense_merge(20, 7);
    let base: Snapshot = snapshot_of(ep.world(), 1, 0, f64::NAN);
    let warm = (steps / 10).clamp(100, 10_000);
    server
        .bench_lockstep(warm, WaitMode::Spin, &base)
        .map_err(anyhow::Error::msg)?;
    let (mut spin, spin_wall) = server
        .bench_lockstep(steps, WaitMode::Spin, &base)
        .map_err(anyhow::Error::msg)?;
    let (mut event, event_wall) = server
        .bench_lockstep(steps, WaitMode::Event, &base)
        .map_err(anyhow::Error::msg)?;
    server.release_planner();
    planner.finish(std::time::Duration::from_secs(5))?;
    drop(server);

    // the same loop in-process: snapshot copy, planner call, validation
    let mut p = crate::plan::FixedPlanner::new(crate::plan::WirePlannerKind::Constant);
    let mut local = Vec::with_capacity(steps as usize);
    let mut sink = 0u64;
    let t0 = Instant::now();
    for tick in 0..steps {
        let mut snap = std::hint::black_box(base);
        snap.tick = tick;
        let t = Instant::now();
        let a = p.act_wire(&snap);
        if a.episode_id != snap.episode_id || a.tick != tick {
            bail!("in-process planner answered for the wrong tick");
        }
        let action = a.to_ego()?;
        local.push(t.elapsed().as_nanos() as u64);
        sink ^= std::hint::black_box(action.to_string().len() as u64);
    }
    let local_wall = t0.elapsed();
    tracing::debug!(sink, "bench done");
    let s = stats(&mut spin, spin_wall);
    let e = stats(&mut event, event_wall);
    let l = stats(&mut local, local_wall);
    let ratio = |a: &serde_json::Value, b: &serde_json::Value, k: &str| {
        a[k].as_f64().unwrap_or(0.0) / b[k].as_f64().unwrap_or(1.0).max(1e-9)
    };
    let report = serde_json::json!({
        "steps": steps,
        "snapshot_bytes": std::mem::size_of::<Snapshot>(),
        "spin": s,
        "event": e,
        "in_process": l,
        "event_vs_spin_median": ratio(&e, &s, "median_us"),
        "spin_vs_in_process_median": ratio(&s, &l, "median_us"),
        "in_process_vs_spin_steps_per_s": ratio(&l, &s, "steps_per_s"),
    });
    if json {
        out(&report.to_string())?;
    } else {
        for (k, v) in [("spin", &s), ("event", &e), ("in-process", &l)] {
            out(&format!(
                "{k:>10}: median {:.2} us, p99 {:.2} us, {:.0} steps/s",
                v["median_us"].as_f64().unwrap_or(0.0),
                v["p99_us"].as_f64().unwrap_or(0.0),
                v["steps_per_s"].as_f64().unwrap_or(0.0)
            ))?;
        }
    }
    Ok(())
}
