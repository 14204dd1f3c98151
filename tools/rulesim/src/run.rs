//! `rulesim run`: one episode in-process, optionally recorded.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result};
use rulesim_schemas::recording::{
    EndRecord, Frame, RecordingHeader, RulesSource, SimParams, TickRecord,
};
use rulesim_schemas::result::digest_hex;
use rulesim_schemas::{ActionScript, EpisodeResult, Outcome, SourceText};
use rulesim_world::episode::{ConstantPlanner, IdmPlanner, MobilPlanner, ScriptPlanner};
use rulesim_world::{Episode, Planner, RuleBook, World};

use crate::load::{Loaded, load_scenario};
use crate::record::RecordingWriter;
use crate::{MctsArgs, PlannerArg, PlannerKind, out};

/// Builds an in-process planner for an episode of `loaded` (a script is read and checked
/// here; MCTS needs the ego's goal and the rule set).
pub fn planner(
    arg: &PlannerArg,
    mcts: &MctsArgs,
    loaded: &Loaded,
    rules: Option<&Arc<RuleBook>>,
) -> Result<Box<dyn Planner>> {
    Ok(match arg {
        PlannerArg::Mcts => Box::new(mcts_planner(mcts, loaded, rules)?),
        PlannerArg::Builtin(PlannerKind::Idm) => Box::new(IdmPlanner),
        PlannerArg::Builtin(PlannerKind::Constant) => Box::new(ConstantPlanner),
        PlannerArg::Builtin(PlannerKind::Mobil) => Box::new(MobilPlanner::default()),
        PlannerArg::Script(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read action script {}", path.display()))?;
            let script = ActionScript::parse(&SourceText::new(path.display().to_string(), text))?;
            Box::new(ScriptPlanner::new(
                format!("script:{}", path.display()),
                script.actions,
            ))
        }
    })
}

/// The MCTS planner of the command-line options.
pub fn mcts_planner(
    mcts: &MctsArgs,
    loaded: &Loaded,
    rules: Option<&Arc<RuleBook>>,
) -> Result<rulesim_mcts::MctsPlanner> {
    let text = match &mcts.mcts_config {
        Some(p) => Some((
            p.display().to_string(),
            std::fs::read_to_string(p)
                .with_context(|| format!("cannot read MCTS config {}", p.display()))?,
        )),
        None => None,
    };
    let mut sets = mcts.sets.clone();
    if let Some(n) = mcts.iterations {
        sets.push(format!("iterations={n}"));
    }
    let cfg = rulesim_mcts::MctsConfig::load(
        text.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
        &sets,
    )?;
    let goal = loaded.episode(0, SimParams::default())?.goal().clone();
    Ok(rulesim_mcts::MctsPlanner::new(
        cfg,
        mcts.variant,
        rules.cloned(),
        goal,
    )?)
}

/// Measures the wall time of every decision of the planner it wraps (the clock is read here,
/// in the binary, never in the planner).
struct Timed<'a> {
    inner: &'a mut dyn Planner,
    ms: Vec<f64>,
}

impl Planner for Timed<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn decide(
        &mut self,
        w: &World,
        seed: u64,
    ) -> Result<rulesim_schemas::EgoAction, rulesim_world::episode::PlanError> {
        let t0 = std::time::Instant::now();
        let r = self.inner.decide(w, seed);
        self.ms.push(t0.elapsed().as_secs_f64() * 1e3);
        r
    }
    fn iterations_per_decision(&self) -> Option<u32> {
        self.inner.iterations_per_decision()
    }
}

#[allow(clippy::too_many_arguments)]
pub fn command(
    scenario: &Path,
    seed: u64,
    kind: &PlannerArg,
    mcts: &MctsArgs,
    rules: Option<Arc<RuleBook>>,
    record: Option<&Path>,
    trace_csv: Option<&Path>,
    json: bool,
) -> Result<()> {
    if scenario.is_dir() {
        if trace_csv.is_some() {
            anyhow::bail!(
                "--trace-csv writes one episode's states: give it a scenario file, not the folder {}",
                scenario.display()
            );
        }
        return command_dir(scenario, seed, kind, mcts, rules, record, json);
    }
    let _span = tracing::info_span!("run", scenario = %scenario.display(), seed).entered();
    let loaded = load_scenario(scenario)?;
    let mut p = planner(kind, mcts, &loaded, rules.as_ref())?;
    let mut trace = trace_csv.map(|_| String::from(TRACE_HEADER));
    let result = run_episode(
        &loaded,
        seed,
        p.as_mut(),
        rules.as_ref(),
        record,
        trace.as_mut(),
    )?;
    if let (Some(path), Some(csv)) = (trace_csv, trace) {
        std::fs::write(path, csv).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if json {
        out(&serde_json::to_string(&result)?)?;
    } else {
        out(&summary(&result))?;
    }
    Ok(())
}

/// Runs every `*.toml` scenario of a folder (sorted by file name); with `--record DIR` each
/// recording goes to `DIR/<scenario file stem>.rsrec`. Prints one result per scenario and,
/// without `--json`, a closing tally.
fn command_dir(
    dir: &Path,
    seed: u64,
    kind: &PlannerArg,
    mcts: &MctsArgs,
    rules: Option<Arc<RuleBook>>,
    record: Option<&Path>,
    json: bool,
) -> Result<()> {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        anyhow::bail!("{} holds no *.toml scenario files", dir.display());
    }
    let mut tally: std::collections::BTreeMap<Outcome, usize> = Default::default();
    let mut others_collisions = 0;
    let mut violated: BTreeMap<String, usize> = BTreeMap::new();
    for f in &files {
        let _span = tracing::info_span!("run", scenario = %f.display(), seed).entered();
        let loaded = load_scenario(f)?;
        let rec = record.map(|d| {
            d.join(f.file_stem().unwrap_or_default())
                .with_extension("rsrec")
        });
        let mut p = planner(kind, mcts, &loaded, rules.as_ref())?;
        let r = run_episode(
            &loaded,
            seed,
            p.as_mut(),
            rules.as_ref(),
            rec.as_deref(),
            None,
        )?;
        *tally.entry(r.outcome).or_default() += 1;
        for (rule, n) in &r.violations {
            *violated.entry(rule.clone()).or_default() += usize::from(*n > 0);
        }
        others_collisions += r.evaluators.others_collisions.len();
        out(&if json {
            serde_json::to_string(&r)?
        } else {
            summary(&r)
        })?;
    }
    if !json {
        let parts: Vec<String> = tally.iter().map(|(o, n)| format!("{n} {o}")).collect();
        let rules_part = if violated.is_empty() {
            String::new()
        } else {
            let v: Vec<String> = violated
                .iter()
                .map(|(r, n)| format!("{r} in {n}"))
                .collect();
            format!("; rules violated: {}", v.join(", "))
        };
        out(&format!(
            "{} scenarios: {}; {others_collisions} collisions among the other vehicles{rules_part}",
            files.len(),
            parts.join(", ")
        ))?;
    }
    Ok(())
}

/// Runs one episode, writing the recording frame by frame when asked.
pub fn run_episode(
    loaded: &Loaded,
    seed: u64,
    planner: &mut dyn Planner,
    rules: Option<&Arc<RuleBook>>,
    record: Option<&Path>,
    mut trace: Option<&mut String>,
) -> Result<EpisodeResult> {
    let params = SimParams::default();
    let mut episode = loaded.episode(seed, params)?;
    if let Some(book) = rules {
        episode = episode.with_rules(book.clone()).with_context(|| {
            format!(
                "rule set {} cannot be used on {}",
                book.source().name,
                loaded.scenario_src.name
            )
        })?;
    }
    let mut writer = match record {
        Some(path) => {
            let mut w = RecordingWriter::create(path)?;
            w.write(&Frame::Header(RecordingHeader {
                tool_version: env!("CARGO_PKG_VERSION").to_string(),
                scenario_path: loaded.scenario_src.name.clone(),
                scenario_text: loaded.scenario_src.text.clone(),
                map_path: loaded.map_src.name.clone(),
                map_text: loaded.map_src.text.clone(),
                seed,
                params,
                planner: planner.name(),
                initial_digest: episode.world().digest(),
                rules: rules.map(|b| RulesSource {
                    path: b.source().name.clone(),
                    text: b.source().text.clone(),
                }),
            }))?;
            Some(w)
        }
        None => None,
    };
    if let Some(csv) = trace.as_deref_mut() {
        trace_rows(episode.world(), csv);
    }
    let mut write_error = None;
    let mut written = 0;
    let mut timed = Timed {
        inner: planner,
        ms: Vec::new(),
    };
    episode.run(&mut timed, &mut |tick, action, report, ep| {
        written += report.violations;
        if let Some(csv) = trace.as_deref_mut() {
            trace_rows(ep.world(), csv);
        }
        if let (Some(w), None) = (writer.as_mut(), write_error.as_ref()) {
            let mut res = w.write(&Frame::Tick(TickRecord {
                tick,
                action: *action,
                digest: report.digest,
            }));
            // this step's violations follow its tick frame
            if let (Ok(()), Some(l)) = (&res, ep.ltl())
                && report.violations > 0
            {
                let ev = l.events();
                res = w.write(&Frame::Violations(
                    ev[ev.len() - report.violations..].to_vec(),
                ));
            }
            if let Err(e) = res {
                write_error = Some(e);
            }
        }
    });
    if let Some(e) = write_error {
        return Err(
            e.context("the recording could not be written; the episode result is not reported")
        );
    }
    let mut result = result_of(loaded, &episode, &timed.name(), record);
    if !timed.ms.is_empty() {
        let total: f64 = timed.ms.iter().sum();
        result.planning_ms_mean = Some(total / timed.ms.len() as f64);
        result.planning_ms_max = Some(timed.ms.iter().copied().fold(0.0, f64::max));
        result.iterations_per_s = timed
            .iterations_per_decision()
            .filter(|_| total > 0.0)
            .map(|n| f64::from(n) * timed.ms.len() as f64 / (total / 1e3));
    }
    if let Some(mut w) = writer {
        // final transits of an episode that ended outside a step (an abort)
        if let Some(l) = episode.ltl()
            && l.events().len() > written
        {
            w.write(&Frame::Violations(l.events()[written..].to_vec()))?;
        }
        w.write(&Frame::End(EndRecord {
            outcome: result.outcome,
            reason: result.reason.clone(),
            steps: result.steps,
            final_digest: episode.world().digest(),
        }))?;
        w.finish().context("closing the recording")?;
    }
    Ok(result)
}

/// The result of a finished episode.
pub fn result_of(
    loaded: &Loaded,
    e: &Episode,
    planner: &str,
    record: Option<&Path>,
) -> EpisodeResult {
    let w = e.world();
    let outcome = e.outcome().unwrap_or(Outcome::Aborted);
    EpisodeResult {
        scenario: loaded.scenario.name.clone(),
        ego: w.ego_id(),
        seed: e.seed(),
        planner: planner.to_string(),
        outcome,
        reason: e.reason().map(str::to_string),
        steps: w.tick(),
        sim_time_s: w.time(),
        collided: outcome == Outcome::Collision,
        reached_goal: outcome == Outcome::Goal,
        final_digest: digest_hex(w.digest()),
        recording: record.map(|p| p.display().to_string()),
        evaluators: e.evaluators().clone(),
        rule_set: e.ltl().map(|l| l.book().name().to_string()),
        violations: e
            .ltl()
            .map(|l| {
                l.book()
                    .rules()
                    .iter()
                    .zip(l.tallies())
                    .map(|(r, t)| (r.name().to_string(), t.count))
                    .collect()
            })
            .unwrap_or_default(),
        violation_first_tick: e
            .ltl()
            .map(|l| {
                l.book()
                    .rules()
                    .iter()
                    .zip(l.tallies())
                    .map(|(r, t)| (r.name().to_string(), t.first_tick))
                    .collect()
            })
            .unwrap_or_default(),
        violation_events: e.ltl().map(|l| l.events().to_vec()).unwrap_or_default(),
        planning_ms_mean: None,
        planning_ms_max: None,
        iterations_per_s: None,
    }
}

/// One human line.
pub fn summary(r: &EpisodeResult) -> String {
    let mut s = format!(
        "{} (ego {}, seed {}, planner {}): {} after {} steps ({:.1} s), digest {}",
        r.scenario, r.ego, r.seed, r.planner, r.outcome, r.steps, r.sim_time_s, r.final_digest
    );
    if let Some(reason) = &r.reason {
        s.push_str(&format!(", reason: {reason}"));
    }
    if !r.violations.is_empty() {
        let v: Vec<String> = r
            .violations
            .iter()
            .map(|(rule, n)| format!("{rule} {n}"))
            .collect();
        s.push_str(&format!(", violations: {}", v.join(", ")));
    }
    if !r.evaluators.others_collisions.is_empty() {
        s.push_str(&format!(
            ", {} collisions among the others",
            r.evaluators.others_collisions.len()
        ));
    }
    if let Some(p) = &r.recording {
        s.push_str(&format!(", recording {p}"));
    }
    s
}

/// CSV header of `--trace-csv`.
pub const TRACE_HEADER: &str = "tick,id,ego,x,y,theta,v,accel,steer,corridor,changing\n";

/// Appends every active vehicle's state as CSV rows.
pub fn trace_rows(w: &World, csv: &mut String) {
    use std::fmt::Write as _;
    for v in w.vehicles() {
        let _ = writeln!(
            csv,
            "{},{},{},{:.4},{:.4},{:.5},{:.4},{:.4},{:.5},{},{}",
            w.tick(),
            v.id,
            u8::from(v.id == w.ego_id()),
            v.state.x,
            v.state.y,
            v.state.theta,
            v.state.v,
            v.last_accel,
            v.last_steer,
            v.corridor,
            u8::from(v.changing)
        );
    }
}
