//! `rulesim batch` over real server and planner processes: resumption after a kill loses and
//! repeats nothing, shards partition the grid, a crashing planner gives a failure row and the
//! batch goes on.
// waits for real processes with timeouts
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::collections::BTreeSet;
use std::path::Path;
use std::time::{Duration, Instant};

use rulesim_e2e::{Ipc, hand_scenario_count, root};

const T: Duration = Duration::from_secs(300);

fn grid(dir: &Path, seeds: &str) -> String {
    grid_of(
        dir,
        &format!("variants = [\"idm\"]\niterations = [1]\nseeds = {seeds}\n"),
    )
}

/// A grid file over the hand scenarios with the given variants, budgets and options.
fn grid_of(dir: &Path, rest: &str) -> String {
    let g = dir.join("grid.toml");
    std::fs::write(
        &g,
        format!(
            "format = \"rulesim-grid\"\nversion = 1\nname = \"t\"\nscenario_sets = [\"{}\"]\n{rest}",
            root().join("scenarios/hand").display()
        ),
    )
    .unwrap();
    g.display().to_string()
}

/// The first row's final digest of a results CSV, counted from the row's end (the quoted
/// violations column before it holds commas).
fn first_digest(csv: &Path) -> String {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let from_end = head.len() - head.iter().position(|c| *c == "final_digest").unwrap();
    let cells: Vec<&str> = lines.next().unwrap().split(',').collect();
    cells[cells.len() - from_end].to_string()
}

/// The data rows' keys (first column) of a results CSV.
fn keys(csv: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(csv).unwrap_or_default();
    let mut lines = text.lines();
    assert_eq!(lines.next().map(|h| h.split(',').next()), Some(Some("key")));
    lines
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect()
}

#[test]
fn a_killed_batch_resumes_without_losing_or_repeating_rows() {
    let ipc = Ipc::new("batch_resume");
    let g = grid(&ipc.dir, "[0, 1, 2]");
    let out = ipc.dir.join("out");
    let out_s = out.display().to_string();
    let csv = out.join("results.csv");
    let jobs = 3 * hand_scenario_count();
    let mut p = ipc.spawn("batch1", &["batch", "--grid", &g, "--out", &out_s]);
    let start = Instant::now();
    while keys_or_none(&csv) < 3 {
        assert!(start.elapsed() < T, "no rows appeared");
        std::thread::sleep(Duration::from_millis(20));
    }
    p.kill();
    let before = keys(&csv);
    assert!(
        before.len() >= 3 && before.len() < jobs,
        "{} rows at the kill",
        before.len()
    );
    let o = ipc.run(
        "batch2",
        &["batch", "--grid", &g, "--out", &out_s, "--json"],
        T,
    );
    let s = o.json();
    assert_eq!(s["jobs"].as_u64(), Some(jobs as u64));
    assert_eq!(s["skipped"].as_u64().unwrap() as usize, before.len());
    let after = keys(&csv);
    let unique: BTreeSet<&String> = after.iter().collect();
    assert_eq!(after.len(), jobs, "every job once");
    assert_eq!(unique.len(), jobs, "no repeats");
    assert_eq!(
        &after[..before.len()],
        &before[..],
        "the rows before the kill are kept"
    );
    assert!(out.join("results.parquet").exists());
    // a third run has nothing to do
    let s = ipc
        .run(
            "batch3",
            &["batch", "--grid", &g, "--out", &out_s, "--json"],
            T,
        )
        .json();
    assert_eq!(
        (s["ran"].as_u64(), s["skipped"].as_u64()),
        (Some(0), Some(jobs as u64))
    );
    // the rows were made with one search thread: resuming them with two is refused, nothing
    // appended, the settings kept
    let settings = out.join("results.settings.json");
    assert_eq!(
        std::fs::read_to_string(&settings).unwrap().trim(),
        r#"{"planner_threads":1}"#
    );
    let o = ipc.run(
        "batch4",
        &["batch", "--grid", &g, "--out", &out_s, "--threads", "2"],
        T,
    );
    assert!(!o.status.success());
    assert!(
        o.stderr
            .contains("results made with 1 search thread(s) per planner, this run asks for 2: rerun with --threads 1"),
        "{}",
        o.stderr
    );
    assert_eq!(keys(&csv).len(), jobs);
    assert_eq!(
        std::fs::read_to_string(&settings).unwrap().trim(),
        r#"{"planner_threads":1}"#
    );
}

fn keys_or_none(csv: &Path) -> usize {
    std::fs::read_to_string(csv)
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

#[test]
fn shards_partition_the_grid_exactly() {
    let ipc = Ipc::new("batch_shards");
    let g = grid(&ipc.dir, "[0, 1]");
    let full = ipc.dir.join("full");
    let parts = ipc.dir.join("parts");
    let (full_s, parts_s) = (full.display().to_string(), parts.display().to_string());
    ipc.run(
        "full",
        &[
            "batch",
            "--grid",
            &g,
            "--out",
            &full_s,
            "--workers",
            "2",
            "--json",
        ],
        T,
    )
    .json();
    let all: BTreeSet<String> = keys(&full.join("results.csv")).into_iter().collect();
    let jobs = 2 * hand_scenario_count();
    assert_eq!(all.len(), jobs);
    let mut union = BTreeSet::new();
    let mut total = 0;
    for i in 0..3 {
        let shard = format!("{i}/3");
        ipc.run(
            &format!("s{i}"),
            &[
                "batch", "--grid", &g, "--out", &parts_s, "--shard", &shard, "--json",
            ],
            T,
        )
        .json();
        let k = keys(&parts.join(format!("results-shard-{i}-of-3.csv")));
        total += k.len();
        union.extend(k);
    }
    assert_eq!(total, jobs, "disjoint");
    assert_eq!(union, all, "complete");
    // the index can come from a Kubernetes Indexed Job's environment
    let mut c = ipc.cmd(&[
        "batch", "--grid", &g, "--out", &parts_s, "--shards", "3", "--json",
    ]);
    c.env("JOB_COMPLETION_INDEX", "1");
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["ran"], 0, "shard 1 of 3 is done already");
    assert!(
        s["csv"]
            .as_str()
            .unwrap()
            .ends_with("results-shard-1-of-3.csv")
    );
}

#[test]
fn a_crashing_planner_is_a_failure_row_and_the_batch_goes_on() {
    let ipc = Ipc::new("batch_crash");
    let g = grid(&ipc.dir, "[0]");
    let n = hand_scenario_count();
    let out = ipc.dir.join("out");
    let out_s = out.display().to_string();
    let s = ipc
        .run(
            "batch",
            &[
                "batch",
                "--grid",
                &g,
                "--out",
                &out_s,
                "--fault-first",
                "abort@3",
                "--json",
            ],
            T,
        )
        .json();
    assert_eq!(
        (s["jobs"].as_u64(), s["ran"].as_u64()),
        (Some(n as u64), Some(n as u64))
    );
    assert_eq!(s["failed"], 1);
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let failed: Vec<&str> = text.lines().filter(|l| l.contains(",failed,")).collect();
    assert_eq!(failed.len(), 1, "{text}");
    assert!(failed[0].contains("vanished"), "{}", failed[0]);
    assert_eq!(text.lines().filter(|l| l.contains(",ok,")).count(), n - 1);
}

#[test]
fn bad_grids_are_reported_with_positions() {
    let ipc = Ipc::new("batch_bad");
    let g = ipc.dir.join("g.toml");
    std::fs::write(
        &g,
        "format = \"rulesim-grid\"\nversion = 1\nname = \"t\"\nscenario_sets = [\"x\"]\nvariants = [\"sa\"]\niterations = [0]\n",
    )
    .unwrap();
    let o = ipc.run("bad", &["batch", "--grid", g.to_str().unwrap()], T);
    assert!(!o.status.success());
    assert!(
        o.stderr
            .contains("g.toml:6:14: iterations must be at least 1"),
        "{}",
        o.stderr
    );
}

/// `batch --set` reaches every MCTS planner process, is kept beside the results and named by
/// the report, and a resume without it is refused; overrides the batch decides itself, bad
/// values and variants naming rules the rule set lacks are refused before anything starts.
#[test]
fn mcts_overrides_reach_the_planners_and_are_kept_with_the_results() {
    let ipc = Ipc::new("batch_sets");
    let g = grid_of(
        &ipc.dir,
        "variants = [\"sa-lex-zip\"]\niterations = [5]\nlimit = 1\n",
    );
    let out = ipc.dir.join("out");
    let out_s = out.display().to_string();
    let run = |name: &str, extra: &[&str]| {
        let mut args = vec!["batch", "--grid", &g, "--out", &out_s, "--json"];
        args.extend_from_slice(extra);
        ipc.run(name, &args, T)
    };
    // an added variant the rule set cannot serve is refused, with its position, before any
    // planner starts
    let variants = ipc.dir.join("nope.toml");
    std::fs::write(
        &variants,
        "format = \"rulesim-variants\"\nversion = 1\n[[variants]]\nname = \"sa-lex-nope\"\nlabel = \"N\"\nelements = [\"collision\", \"nope\", \"base\"]\n",
    )
    .unwrap();
    let v = variants.display().to_string();
    run("missing_rule", &["--variants", &v]).fails_saying(&[
        &format!("{v}:6:26: variant 'sa-lex-nope': element 'nope' is neither"),
        "nor a rule of rule set 'merge'",
    ]);
    assert!(!out.join("results.csv").exists());
    // the former rule-name keys of the config are gone: a variant names its rules
    run("old_key", &["--set", "zipper_rule=zipper"]).fails_saying(&["unknown field `zipper_rule`"]);
    assert!(!out.join("results.csv").exists());
    // an override the planner processes apply: a one-edge horizon plans another episode
    let default = run("default", &[]);
    assert!(default.status.success(), "{}", default.stderr);
    let digest_default = first_digest(&out.join("results.csv"));
    assert_eq!(digest_default.len(), 16, "{digest_default}");
    std::fs::remove_dir_all(&out).unwrap();
    let short = run("short", &["--set", "horizon=1"]);
    assert!(short.status.success(), "{}", short.stderr);
    assert_ne!(first_digest(&out.join("results.csv")), digest_default);
    std::fs::remove_dir_all(&out).unwrap();
    // the planners' monitors once per edge: the episode runs, the setting is recorded
    let o = run("edge", &["--set", "monitor=edge"]);
    assert!(o.status.success(), "{}", o.stderr);
    assert_eq!(
        (o.json()["ran"].as_u64(), o.json()["failed"].as_u64()),
        (Some(1), Some(0))
    );
    let settings = out.join("results.settings.json");
    assert_eq!(
        std::fs::read_to_string(&settings).unwrap().trim(),
        r#"{"planner_threads":1,"planner_sets":["monitor=edge"]}"#
    );
    // the report says what the rows were made with
    let csv = out.join("results.csv").display().to_string();
    let o = ipc.run("report", &["report", &csv], T);
    assert!(o.status.success(), "{}", o.stderr);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("1 search thread(s) per MCTS planner; MCTS overrides `monitor=edge`."),
        "{md}"
    );
    run("resume_without", &[]).fails_saying(&[
        "made with the MCTS settings [monitor=edge], this run asks for []: rerun with the same --set options",
    ]);
    let o = run("resume_with", &["--set", "monitor=edge"]);
    assert_eq!(
        (o.json()["ran"].as_u64(), o.json()["skipped"].as_u64()),
        (Some(0), Some(1))
    );
    for (bad, says) in [
        ("iterations=9", "the grid gives the iteration budgets"),
        ("threads=2", "use --threads"),
        (
            "monitor=often",
            "unknown variant `often`, expected `tick` or `edge`",
        ),
    ] {
        run("bad", &["--set", bad]).fails_saying(&[says]);
    }
}

/// A grid's own `planner_set` reaches the planners as `--set` does, before the command line's
/// (a later override of a key wins), and is recorded with them; a bad value names the grid.
#[test]
fn grid_overrides_apply_before_the_command_lines() {
    let ipc = Ipc::new("batch_grid_sets");
    let base = "variants = [\"sa-lex-zip\"]\niterations = [5]\nlimit = 1\n";
    let out = ipc.dir.join("out");
    let out_s = out.display().to_string();
    // one episode per configuration, in a fresh results folder: (digest, recorded settings)
    let run = |name: &str, grid_sets: &str, extra: &[&str]| {
        let g = grid_of(&ipc.dir, &format!("{base}{grid_sets}"));
        let _ = std::fs::remove_dir_all(&out);
        let mut args = vec!["batch", "--grid", &g, "--out", &out_s, "--json"];
        args.extend_from_slice(extra);
        let o = ipc.run(name, &args, T);
        assert!(o.status.success(), "{name}: {}", o.stderr);
        let settings = std::fs::read_to_string(out.join("results.settings.json")).unwrap();
        (
            first_digest(&out.join("results.csv")),
            settings.trim().to_string(),
        )
    };
    let (default, _) = run("default", "", &[]);
    let (cli, _) = run("cli", "", &["--set", "horizon=1"]);
    assert_ne!(cli, default);
    let (grid, settings) = run("grid", "planner_set = [\"horizon=1\"]\n", &[]);
    assert_eq!(grid, cli, "the grid's override plans as the command line's");
    assert_eq!(
        settings,
        r#"{"planner_threads":1,"planner_sets":["horizon=1"]}"#
    );
    // the command line's comes after the grid's: the default horizon again
    let (both, settings) = run(
        "both",
        "planner_set = [\"horizon=1\"]\n",
        &["--set", "horizon=17"],
    );
    assert_eq!(both, default);
    assert_eq!(
        settings,
        r#"{"planner_threads":1,"planner_sets":["horizon=1","horizon=17"]}"#
    );
    let g = grid_of(
        &ipc.dir,
        &format!("{base}planner_set = [\"monitor=often\"]\n"),
    );
    ipc.run("bad_value", &["batch", "--grid", &g, "--out", &out_s], T)
        .fails_saying(&[
            "grid.toml: planner_set",
            "unknown variant `often`, expected `tick` or `edge`",
        ]);
    let g = grid_of(&ipc.dir, &format!("{base}planner_set = [\"threads=2\"]\n"));
    ipc.run("bad_key", &["batch", "--grid", &g, "--out", &out_s], T)
        .fails_saying(&[
            "grid.toml:8:16: planner_set 'threads=2': the thread count is `--threads`",
        ]);
}
