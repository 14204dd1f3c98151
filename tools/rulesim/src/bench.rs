//! Quick benchmark commands beside the criterion suites: `rulesim bench world` (world steps per
//! second), `rulesim bench mcts` (planning step time, iterations/s and the search's overhead
//! share) and `rulesim bench ipc` (the lock-step round trip over iceoryx2 against the same loop
//! in-process).

use std::time::Instant;

use anyhow::{Context, Result, bail};
use rulesim_schemas::{EgoAction, MacroAction, VariantDef, VariantSet};
use std::sync::Arc;

use rulesim_lanelet2::{ExportOptions, ImportOptions};
use rulesim_schemas::SourceText;
use rulesim_schemas::map::MapFile;
use rulesim_world::Road;
use rulesim_world::generation::{dense_merge, dense_merge_on, merge_map_text};

use crate::out;

/// `rulesim bench`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: BenchCommand,
}

#[derive(clap::Subcommand)]
enum BenchCommand {
    /// Time per planning step and iterations/s of an MCTS variant on a dense merge.
    Mcts {
        /// The variant (bundled, or of a --variants file).
        #[arg(long, default_value = "sa-lex-zip-sd")]
        variant: String,
        /// Add the variants of this file (format "rulesim-variants") to the bundled six
        /// (repeatable; their rules must be the bundled merge rules').
        #[arg(long = "variants", value_name = "FILE")]
        variants: Vec<std::path::PathBuf>,
        /// Iterations per planning step.
        #[arg(long, default_value_t = 1000)]
        iterations: u32,
        /// Number of vehicles.
        #[arg(long, default_value_t = 15)]
        vehicles: usize,
        /// Number of planning steps to time.
        #[arg(long, default_value_t = 10)]
        decisions: u32,
        /// Search threads (root parallelisation). With N > 1 the planner is also timed at
        /// 1..N threads in the same run, interleaved, for the speed-up per thread count, and
        /// the speed-up at 2, 4, 8 and 16 threads is projected from one tree of I/N iterations
        /// timed alone (what N trees take with a core each).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
        threads: u32,
        /// Override one MCTS parameter (as `rulesim run --set`; iterations and threads come
        /// from their own options), e.g. --set monitor=edge (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Time the variant with each of these numbers of other planning agents in its tree
        /// (the multi-agent search: `agents` of the variants file), e.g. --agents 0,1,2,3:
        /// interleaved in one run, iterations/s per count (one thread).
        #[arg(long, value_delimiter = ',', conflicts_with = "threads")]
        agents: Vec<u32>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// World steps per second on a dense merge.
    World {
        /// Number of vehicles.
        #[arg(long, default_value_t = 20)]
        vehicles: usize,
        /// Number of world steps to time.
        #[arg(long, default_value_t = 20_000)]
        steps: u64,
        /// Bend the dense merge along an arc of this radius (m), through its Lanelet2 form
        /// (`rulesim map export --bend-radius`, then the import): curved, many-point lanes.
        #[arg(long)]
        bend_radius: Option<f64>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Lock-step round trip over iceoryx2 (spin and event waiting) against the same loop
    /// in-process.
    Ipc {
        /// Number of lock-step exchanges per mode.
        #[arg(long, default_value_t = 100_000)]
        steps: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn command(a: Args) -> Result<()> {
    match a.what {
        BenchCommand::World {
            vehicles,
            steps,
            bend_radius,
            json,
        } => world(vehicles, steps, bend_radius, json),
        BenchCommand::Mcts {
            variant,
            variants,
            iterations,
            vehicles,
            decisions,
            threads,
            sets,
            agents,
            json,
        } => {
            let b = MctsBench {
                variant: bench_variant(&variant, &variants)?,
                iterations,
                vehicles,
                decisions,
                threads,
            };
            if agents.is_empty() {
                mcts(&b, &sets, json)
            } else {
                mcts_agents(&b, &agents, &sets, json)
            }
        }
        BenchCommand::Ipc { steps, json } => ipc(steps, json),
    }
}

/// The variant `bench mcts` times, its rules and those of every added variant checked against
/// the bundled merge rules it runs with.
fn bench_variant(name: &str, files: &[std::path::PathBuf]) -> Result<VariantDef> {
    let set = VariantSet::load(files)?;
    let book = crate::rules::bundled()?;
    for v in set.added_variants() {
        rulesim_mcts::drive::element_rules(v, Some(&book))?;
    }
    Ok(set.get(name)?.clone())
}

/// What `rulesim bench mcts` times.
#[derive(Clone)]
struct MctsBench {
    variant: VariantDef,
    iterations: u32,
    vehicles: usize,
    decisions: u32,
    threads: u32,
}

/// Steps per segment before the dense merge is reset to its start (keeps the vehicle count).
const SEGMENT: u64 = 25;

/// The stretched merge bent along an arc: exported as Lanelet2, imported back.
fn bent_merge_road(radius: f64, two_lane: f64, taper: f64, downstream: f64) -> Result<Arc<Road>> {
    let text = merge_map_text(two_lane, taper, downstream);
    let map = MapFile::parse(&SourceText::new("generated", text))?;
    let opts = ExportOptions {
        bend_radius: Some(radius),
        ..ExportOptions::default()
    };
    let osm = rulesim_lanelet2::export(&map, &opts)?;
    let im = rulesim_lanelet2::import("bent.osm", &osm, &ImportOptions::default())?;
    let map = MapFile::parse(&SourceText::new("bent.osm (imported)", im.text))?;
    Ok(Arc::new(
        Road::from_map(&map).map_err(|e| anyhow::anyhow!("bent map: {}", e.message))?,
    ))
}

fn world(vehicles: usize, steps: u64, bend_radius: Option<f64>, json: bool) -> Result<()> {
    if vehicles == 0 || steps == 0 {
        bail!("--vehicles and --steps must be at least 1");
    }
    if vehicles > rulesim_world::generation::MAX_DENSE {
        bail!(
            "--vehicles {vehicles}: a dense merge has at most {}",
            rulesim_world::generation::MAX_DENSE
        );
    }
    let start = match bend_radius {
        None => dense_merge(vehicles, 7).world().clone(),
        Some(r) => dense_merge_on(vehicles, 7, |a, b, c| bent_merge_road(r, a, b, c))?
            .world()
            .clone(),
    };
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
            &serde_json::json!({"vehicles": vehicles, "steps": steps, "steps_per_s": sps, "step_us": 1e6 / sps, "bend_radius": bend_radius})
                .to_string(),
        )?;
    } else {
        out(&format!(
            "{vehicles} vehicles: {sps:.0} world steps/s over {steps} steps"
        ))?;
    }
    Ok(())
}

/// `rulesim bench mcts`: time per planning step and iterations per second of a variant on a
/// dense merge, and the share of the time spent outside world prediction, labels and monitors
/// (the search's own overhead: selection, statistics, copying states).
fn mcts(b: &MctsBench, sets: &[String], json: bool) -> Result<()> {
    use rulesim_mcts::search::Model;
    use rulesim_mcts::{DriveModel, MctsConfig, MctsPlanner};
    use rulesim_world::Policy;
    let MctsBench {
        variant,
        iterations,
        vehicles,
        decisions,
        threads,
    } = b;
    let (iterations, vehicles, decisions, threads) = (*iterations, *vehicles, *decisions, *threads);
    if vehicles == 0 || iterations == 0 || decisions == 0 {
        bail!("--vehicles, --iterations and --decisions must be at least 1");
    }
    let book = crate::rules::bundled()?;
    let cfg = MctsConfig {
        iterations,
        threads,
        ..MctsConfig::load(None, sets).context("bench mcts --set")?
    };
    // a state 2 s into the merge, with rule history
    let mut e = dense_merge(vehicles, 3).with_rules(book.clone())?;
    for _ in 0..10 {
        e.step(&EgoAction::Macro(MacroAction::GapKeeping))?;
    }
    // one planner per thread count 1..=threads (only `threads` itself without a sweep), timed
    // in interleaved rounds so that the machine's load hits them alike
    let counts: Vec<u32> = if threads > 1 {
        (1..=threads).collect()
    } else {
        vec![1]
    };
    let mut planners = Vec::new();
    for &t in &counts {
        let c = MctsConfig {
            threads: t,
            ..cfg.clone()
        };
        let mut p = MctsPlanner::new(c, variant, Some(book.clone()), e.goal().clone())?;
        p.decide(e.world(), 0)?; // warm-up: the arenas grow once
        planners.push(p);
    }
    let mut per_count = vec![(0.0f64, 0.0f64, 0u64); counts.len()];
    for seed in 1..=u64::from(decisions) {
        for (p, acc) in planners.iter_mut().zip(per_count.iter_mut()) {
            let t0 = Instant::now();
            p.decide(e.world(), seed)?;
            let dt = t0.elapsed().as_secs_f64();
            acc.0 += dt;
            acc.1 = acc.1.max(dt * 1e3);
            acc.2 += p.last_stats().counts.steps;
        }
    }
    // the scaling curve on paper for more threads than this machine has cores: N trees of
    // ceil(I / N) iterations run side by side, so with a core per tree a search takes as long
    // as one such tree alone (the merge of the root statistics is negligible); each is timed
    // here on one core, in rounds interleaved with the one-tree search of I iterations
    let projected: Vec<serde_json::Value> = if threads > 1 {
        let mut trees = Vec::new();
        for n in PROJECTED_THREADS {
            let c = MctsConfig {
                iterations: iterations.div_ceil(n),
                threads: 1,
                ..cfg.clone()
            };
            let mut p = MctsPlanner::new(c, variant, Some(book.clone()), e.goal().clone())?;
            p.decide(e.world(), 0)?;
            trees.push((n, p, 0.0f64, 0u64));
        }
        let mut whole = 0.0f64;
        for seed in 1..=u64::from(decisions) {
            let t0 = Instant::now();
            planners[0].decide(e.world(), seed)?;
            whole += t0.elapsed().as_secs_f64();
            for (_, p, spent, steps) in &mut trees {
                let t0 = Instant::now();
                p.decide(e.world(), seed)?;
                *spent += t0.elapsed().as_secs_f64();
                *steps += p.last_stats().counts.steps;
            }
        }
        trees
            .iter()
            .map(|(n, _, spent, steps)| {
                serde_json::json!({
                    "threads": n,
                    "tree_iterations": iterations.div_ceil(*n),
                    "tree_ms_mean": spent / f64::from(decisions) * 1e3,
                    "tree_model_steps": *steps as f64 / f64::from(decisions),
                    "speedup": whole / spent,
                })
            })
            .collect()
    } else {
        Vec::new()
    };
    let (total, max_ms, steps) = per_count[per_count.len() - 1];
    let p = &planners[0];
    let one_ms = per_count[0].0 / f64::from(decisions) * 1e3;
    let speedup: Vec<serde_json::Value> = counts
        .iter()
        .zip(&per_count)
        .map(|(&t, &(tot, _, st))| {
            let ms = tot / f64::from(decisions) * 1e3;
            serde_json::json!({
                "threads": t,
                "planning_ms_mean": ms,
                "speedup": one_ms / ms,
                "model_steps_per_decision": st as f64 / f64::from(decisions),
            })
        })
        .collect();
    // the share outside the model: the same searches with a model wrapper that times every
    // model call (prediction, labels, monitors); the clock is read here, not in the planner
    struct TimedModel {
        inner: DriveModel,
        spent: f64,
    }
    impl Model for TimedModel {
        type State = rulesim_mcts::DriveState;
        fn num_actions(&self) -> usize {
            self.inner.num_actions()
        }
        fn elements(&self) -> usize {
            self.inner.elements()
        }
        fn blank(&self, like: &Self::State) -> Self::State {
            self.inner.blank(like)
        }
        fn copy_state(&self, dst: &mut Self::State, src: &Self::State) {
            self.inner.copy_state(dst, src)
        }
        fn step(
            &mut self,
            s: &mut Self::State,
            a: usize,
            r: &mut rulesim_mcts::search::Rewards,
        ) -> bool {
            let t0 = Instant::now();
            let t = self.inner.step(s, a, r);
            self.spent += t0.elapsed().as_secs_f64();
            t
        }
        fn final_reward(&mut self, s: &Self::State, r: &mut rulesim_mcts::search::Rewards) {
            let t0 = Instant::now();
            self.inner.final_reward(s, r);
            self.spent += t0.elapsed().as_secs_f64();
        }
    }
    let mut inner = DriveModel::new(cfg.clone(), variant, Some(book), e.goal().clone())?;
    inner.set_instances(p.model().instances().to_vec());
    let params = inner.search_params();
    let mut timed = TimedModel { inner, spent: 0.0 };
    let root = p.search().node_state(0).clone();
    let mut search: rulesim_mcts::Search<TimedModel> = rulesim_mcts::Search::new();
    search.run(&mut timed, &root, &params, 0);
    timed.spent = 0.0;
    let mut timed_total = 0.0;
    for seed in 1..=u64::from(decisions) {
        let t0 = Instant::now();
        search.run(&mut timed, &root, &params, seed);
        timed_total += t0.elapsed().as_secs_f64();
    }
    let one_thread_steps = per_count[0].2;
    let per_step = timed.spent / one_thread_steps.max(1) as f64;
    let ms_mean = total / f64::from(decisions) * 1e3;
    let ips = f64::from(iterations) * f64::from(decisions) / total;
    let outside = 1.0 - timed.spent / timed_total;
    if json {
        out(&serde_json::json!({
            "variant": variant.name,
            "iterations": iterations,
            "vehicles": vehicles,
            "horizon": cfg.horizon,
            "decisions": decisions,
            "planning_ms_mean": ms_mean,
            "planning_ms_max": max_ms,
            "iterations_per_s": ips,
            "model_steps_per_decision": steps as f64 / f64::from(decisions),
            "model_step_us": per_step * 1e6,
            "share_outside_prediction_labels_monitors": outside,
            "threads": threads,
            "sets": sets,
            "speedup_by_threads": speedup,
            "projected_speedup_by_threads": projected,
        })
        .to_string())?;
    } else {
        out(&format!(
            "{} at {iterations} iterations, {vehicles} vehicles, {threads} threads: {ms_mean:.1} ms per planning step (max {max_ms:.1}), {ips:.0} iterations/s, {:.1} µs per model step, {:.0} % of the time outside prediction, labels and monitors",
            variant.name,
            per_step * 1e6,
            outside * 100.0
        ))?;
        if counts.len() > 1 {
            for v in &speedup {
                out(&format!(
                    "  {} threads: {:.1} ms per planning step, speed-up {:.2}x",
                    v["threads"],
                    v["planning_ms_mean"].as_f64().unwrap_or(0.0),
                    v["speedup"].as_f64().unwrap_or(0.0)
                ))?;
            }
            for v in &projected {
                out(&format!(
                    "  {} threads on paper (a core per tree; one tree of {} iterations: {:.1} ms): speed-up {:.2}x",
                    v["threads"],
                    v["tree_iterations"],
                    v["tree_ms_mean"].as_f64().unwrap_or(0.0),
                    v["speedup"].as_f64().unwrap_or(0.0)
                ))?;
            }
        }
    }
    Ok(())
}

/// `rulesim bench mcts --agents 0,1,2,3`: the variant with each number of other planning agents
/// (0: the single-agent search), timed in interleaved rounds on the same dense merge state.
fn mcts_agents(b: &MctsBench, ks: &[u32], sets: &[String], json: bool) -> Result<()> {
    use rulesim_mcts::{MctsConfig, MctsPlanner};
    use rulesim_world::Policy;
    let max = rulesim_schemas::variant::MAX_PLANNING_AGENTS;
    if let Some(k) = ks.iter().find(|&&k| k > max) {
        bail!("--agents {k}: at most {max} other agents plan in the tree");
    }
    if b.vehicles == 0 || b.iterations == 0 || b.decisions == 0 {
        bail!("--vehicles, --iterations and --decisions must be at least 1");
    }
    let book = crate::rules::bundled()?;
    let cfg = MctsConfig {
        iterations: b.iterations,
        threads: 1,
        ..MctsConfig::load(None, sets).context("bench mcts --set")?
    };
    let mut e = dense_merge(b.vehicles, 3).with_rules(book.clone())?;
    for _ in 0..10 {
        e.step(&EgoAction::Macro(MacroAction::GapKeeping))?;
    }
    let mut planners = Vec::new();
    for &k in ks {
        let v = VariantDef {
            agents: k,
            ..b.variant.clone()
        };
        let mut p = MctsPlanner::new(cfg.clone(), &v, Some(book.clone()), e.goal().clone())?;
        p.decide(e.world(), 0)?; // warm-up: the arenas grow once
        planners.push((k, p, 0.0f64, 0.0f64));
    }
    for seed in 1..=u64::from(b.decisions) {
        for (_, p, total, max_ms) in &mut planners {
            let t0 = Instant::now();
            p.decide(e.world(), seed)?;
            let dt = t0.elapsed().as_secs_f64();
            *total += dt;
            *max_ms = max_ms.max(dt * 1e3);
        }
    }
    let rows: Vec<serde_json::Value> = planners
        .iter()
        .map(|(k, _, total, max_ms)| {
            serde_json::json!({
                "agents": k,
                "planning_ms_mean": total / f64::from(b.decisions) * 1e3,
                "planning_ms_max": max_ms,
                "iterations_per_s": f64::from(b.iterations) * f64::from(b.decisions) / total,
            })
        })
        .collect();
    if json {
        return out(&serde_json::json!({
            "variant": b.variant.name,
            "iterations": b.iterations,
            "vehicles": b.vehicles,
            "decisions": b.decisions,
            "sets": sets,
            "by_agents": rows,
        })
        .to_string());
    }
    out(&format!(
        "{} at {} iterations, {} vehicles, {} planning steps each, interleaved:",
        b.variant.name, b.iterations, b.vehicles, b.decisions
    ))?;
    let base = rows[0]["iterations_per_s"].as_f64().unwrap_or(0.0);
    for r in &rows {
        let ips = r["iterations_per_s"].as_f64().unwrap_or(0.0);
        out(&format!(
            "  {} other planning agents: {:.1} ms per planning step (max {:.1}), {ips:.0} iterations/s ({:.2}x of {} agents')",
            r["agents"],
            r["planning_ms_mean"].as_f64().unwrap_or(0.0),
            r["planning_ms_max"].as_f64().unwrap_or(0.0),
            ips / base.max(f64::MIN_POSITIVE),
            rows[0]["agents"]
        ))?;
    }
    Ok(())
}

/// The thread counts of `bench mcts`'s scaling curve on paper.
const PROJECTED_THREADS: [u32; 4] = [2, 4, 8, 16];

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
/// process (`rulesim plan --echo`: `keep_0` without a world), spin and event waiting, against the same loop
/// in-process, all in one run. The snapshot is a real one (a 20-vehicle dense merge).
fn ipc(steps: u64, json: bool) -> Result<()> {
    use rulesim_client::Planner as _;
    use rulesim_eval::batch::pair::fresh_instance;
    use rulesim_schemas::wire::{Snapshot, WaitMode};
    use rulesim_server::{ServeOptions, SimServer};
    use rulesim_world::episode::snapshot_of;

    if steps == 0 {
        bail!("--steps must be at least 1");
    }
    let instance = fresh_instance("bench");
    let mut server = SimServer::start(ServeOptions::new(&instance))?;
    let exe = std::env::current_exe().context("cannot locate the rulesim binary")?;
    let planner = rulesim_eval::ChildGuard::spawn(
        "planner",
        &exe,
        &["plan", "--instance", &instance, "--echo"],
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
    let mut p = crate::plan::Echo;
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
