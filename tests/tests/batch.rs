//! `rulesim batch` over real server and planner processes: resumption after a kill loses and
//! repeats nothing, shards partition the grid, a crashing planner gives a failure row and the
//! batch goes on, every rule of the grid's rule set has its columns (a rule beyond the paper's
//! too), a results file of result-row version 1 resumes, and a grid runs every planner the
//! command line takes (`mobil`, `script:PATH`, a variant's name).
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

/// `rulesim batch --grid G --out DIR/out --json`: the output folder and the summary.
fn batch_json(ipc: &Ipc, grid: &str) -> (std::path::PathBuf, serde_json::Value) {
    let out = ipc.dir.join("out");
    let out_s = out.display().to_string();
    let s = ipc
        .run(
            "batch",
            &["batch", "--grid", grid, "--out", &out_s, "--json"],
            T,
        )
        .json();
    (out, s)
}

/// The first row's final digest of a results CSV, counted from the row's end (a quoted
/// reason before it may hold commas).
fn first_digest(csv: &Path) -> String {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let from_end = head.len() - head.iter().position(|c| *c == "final_digest").unwrap();
    let cells: Vec<&str> = lines.next().unwrap().split(',').collect();
    cells[cells.len() - from_end].to_string()
}

/// The data rows' keys (the `key` column, after `row_version`) of a results CSV.
fn keys(csv: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(csv).unwrap_or_default();
    let mut lines = text.lines();
    assert_eq!(
        lines
            .next()
            .map(|h| h.split(',').take(2).collect::<Vec<_>>()),
        Some(vec!["row_version", "key"])
    );
    lines
        .map(|l| l.split(',').nth(1).unwrap().to_string())
        .collect()
}

/// A results CSV without quoted fields (no reasons) as maps from column name to text, in row
/// order, with its header.
fn table(csv: &Path) -> (Vec<String>, Vec<std::collections::BTreeMap<String, String>>) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            assert!(!l.contains('"'), "{l}");
            head.iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect();
    (head, rows)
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

/// A grid names planners as `rulesim run --planner` does (one parse, `rulesim_planners::parse`):
/// `mobil`, `constant`, a script relative to the grid file's folder and a variant's name run,
/// each row the episode `rulesim run` plays with that planner in process (its digest), the MCTS
/// row with its search rate from the budget the planner process acknowledged; a budget in a
/// grid's planner name is refused, the grid's `iterations` give them.
#[test]
fn a_grid_runs_every_planner_the_command_line_takes() {
    let ipc = Ipc::new("batch_planners");
    std::fs::write(ipc.dir.join("steady.txt"), "gap_keeping x400\n").unwrap();
    let g = grid_of(
        &ipc.dir,
        "variants = [\"mobil\", \"constant\", \"script:steady.txt\", \"sa\"]\niterations = [5]\nlimit = 1\n",
    );
    let (out, s) = batch_json(&ipc, &g);
    let out_s = out.display().to_string();
    assert_eq!(
        (s["ran"].as_u64(), s["failed"].as_u64()),
        (Some(4), Some(0)),
        "{s}"
    );
    let (_, rows) = table(&out.join("results.csv"));
    let scenario = "scenarios/hand/hand_01_single_merge.toml";
    let script = ipc.dir.join("steady.txt").display().to_string();
    for (variant, planner) in [
        ("mobil", "mobil".to_string()),
        ("constant", "constant".to_string()),
        ("script:steady.txt", format!("script:{script}")),
        ("sa", "mcts:sa:5".to_string()),
    ] {
        let row = rows
            .iter()
            .find(|r| r["variant"] == variant)
            .unwrap_or_else(|| panic!("no row of {variant}: {rows:?}"));
        assert_eq!(row["status"], "ok", "{row:?}");
        assert_eq!(row["scenario"], "hand_01_single_merge");
        let alone = ipc.in_process(scenario, &planner);
        assert_eq!(
            row["final_digest"],
            alone["final_digest"].as_str().unwrap(),
            "{variant}: the grid's episode is `rulesim run --planner {planner}`'s"
        );
        let rate: f64 = row["iterations_per_s"].parse().unwrap();
        assert_eq!(rate > 0.0, variant == "sa", "{variant}: {row:?}");
    }
    let bad = grid_of(&ipc.dir, "variants = [\"mcts:sa:5\"]\niterations = [5]\n");
    let o = ipc.run("budget", &["batch", "--grid", &bad, "--out", &out_s], T);
    assert!(!o.status.success());
    assert!(
        o.stderr
            .contains("planner 'mcts:sa:5' in a grid: the grid's `iterations` give the budgets"),
        "{}",
        o.stderr
    );
    let bad = grid_of(
        &ipc.dir,
        "variants = [\"script:missing.txt\"]\niterations = [5]\n",
    );
    let o = ipc.run("missing", &["batch", "--grid", &bad, "--out", &out_s], T);
    assert!(!o.status.success());
    assert!(
        o.stderr
            .contains("the grid's planner script:missing.txt: cannot read action script"),
        "{}",
        o.stderr
    );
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

/// The done-when of issue 25's results: a grid whose rule set adds `keep_lane = "G !lane_change"`
/// (scenarios/examples/keep-lane-rules.toml) and whose variants file adds `sa-lex-keep` has a
/// `violations_keep_lane` column (and its first tick), in the rule set's order, in CSV and
/// Parquet, and the report's table and figure show `keep_lane` (and label `sa-lex-keep` as
/// the recorded variants file does).
#[test]
fn every_rule_of_the_grids_rule_set_has_its_columns_and_report_panel() {
    let ipc = Ipc::new("batch_keep_lane");
    let examples = root().join("scenarios/examples");
    let g = grid_of(
        &ipc.dir,
        &format!(
            "variants = [\"sa-lex\", \"sa-lex-keep\"]\niterations = [300]\nlimit = 1\nplanner_set = [\"monitor=tick\"]\nrules = \"{}\"\nvariants_file = \"{}\"\n",
            examples.join("keep-lane-rules.toml").display(),
            examples.join("keep-lane-variants.toml").display()
        ),
    );
    let (out, s) = batch_json(&ipc, &g);
    let out_s = out.display().to_string();
    assert_eq!(
        (s["ran"].as_u64(), s["failed"].as_u64()),
        (Some(2), Some(0))
    );
    let (head, rows) = table(&out.join("results.csv"));
    let rule_columns: Vec<&str> = head
        .iter()
        .map(String::as_str)
        .skip_while(|c| *c != "sim_time_s")
        .skip(1)
        .take_while(|c| *c != "planning_ms_mean")
        .collect();
    assert_eq!(
        rule_columns,
        [
            "violations_zipper",
            "first_violation_tick_zipper",
            "violations_safe_distance",
            "first_violation_tick_safe_distance",
            "violations_collision",
            "first_violation_tick_collision",
            "violations_keep_lane",
            "first_violation_tick_keep_lane",
        ]
    );
    assert!(!head.iter().any(|c| c == "violations_json"), "{head:?}");
    let by = |v: &str| rows.iter().find(|r| r["variant"] == v).unwrap();
    let (lex, keep) = (by("sa-lex"), by("sa-lex-keep"));
    // SA-Lex changes lanes (at its first violation's tick), SA-Lex (Keep) does not
    assert!(
        lex["violations_keep_lane"].parse::<u32>().unwrap() >= 1,
        "{lex:?}"
    );
    assert!(
        lex["first_violation_tick_keep_lane"].parse::<u64>().is_ok(),
        "{lex:?}"
    );
    assert_eq!(keep["violations_keep_lane"], "0", "{keep:?}");
    assert_eq!(keep["first_violation_tick_keep_lane"], "", "{keep:?}");
    for r in [lex, keep] {
        assert_eq!(r["row_version"], "2");
        assert_eq!(r["rule_set"], "merge-keep-lane");
        assert_eq!(r["collided"], "false");
    }
    // the variants file is recorded with the results
    let settings = std::fs::read_to_string(out.join("results.settings.json")).unwrap();
    assert!(
        settings.contains(r#""variants_files":["#) && settings.contains("keep-lane-variants.toml"),
        "{settings}"
    );
    // the report, from the Parquet twin: a column and a panel for keep_lane
    let pq = out.join("results.parquet").display().to_string();
    let o = ipc.run("report", &["report", &pq], T);
    assert!(o.status.success(), "{}", o.stderr);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        md.contains("| collision violation | keep_lane violation | Planning ms (mean) |"),
        "{md}"
    );
    assert!(md.contains("| SA-Lex | 300 | 0/1 | 1/1 | 0/1 |"), "{md}");
    assert!(
        md.contains("| 0/1 | 1/1 |\n"),
        "SA-Lex violated keep_lane: {md}"
    );
    assert!(md.contains("keep-lane-variants.toml"), "{md}");
    // the added variant by the label its recorded variants file gives it
    assert!(md.contains("| SA-Lex (Keep) | 300 | 1 (1/0) |"), "{md}");
    let svg = std::fs::read_to_string(out.join("report.svg")).unwrap();
    assert!(svg.contains(">keep_lane violation</text>"), "{svg}");
    assert_eq!(svg.matches(r#"class="panel""#).count(), 6);
    // another rule set's results are not resumed
    let other = grid_of(
        &ipc.dir,
        "variants = [\"sa-lex\"]\niterations = [300]\nlimit = 1\n",
    );
    ipc.run("other_rules", &["batch", "--grid", &other, "--out", &out_s], T)
        .fails_saying(&[
            "holds results of the rules [zipper, safe_distance, collision, keep_lane], this grid's rule set has [zipper, safe_distance, collision]: resume them with their rule set, or choose another --out",
        ]);
}

/// A results file of result-row version 1 (written by rulesim before the per-rule columns:
/// tests/fixtures/batch-v1/, two of its grid's four jobs done) resumes: the file is upgraded
/// to version 2 (its rows kept, their first ticks empty), the other two jobs run and give the
/// digests that version gave them. A file of a later version is refused naming both.
#[test]
fn a_results_file_of_row_version_1_resumes() {
    let ipc = Ipc::new("batch_v1");
    let fixtures = root().join("tests/fixtures/batch-v1");
    let g = fixtures.join("grid.toml").display().to_string();
    let out = ipc.dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    for f in ["results.csv", "results.settings.json"] {
        std::fs::copy(fixtures.join(f), out.join(f)).unwrap();
    }
    let out_s = out.display().to_string();
    // a resume refused for its settings leaves the file as it was
    let before = std::fs::read_to_string(out.join("results.csv")).unwrap();
    ipc.run(
        "threads",
        &["batch", "--grid", &g, "--out", &out_s, "--threads", "2"],
        T,
    )
    .fails_saying(&["rerun with --threads 1"]);
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv")).unwrap(),
        before
    );
    let o = ipc.run(
        "resume",
        &["batch", "--grid", &g, "--out", &out_s, "--json"],
        T,
    );
    let s = o.json();
    assert_eq!(
        (s["jobs"].as_u64(), s["skipped"].as_u64(), s["ran"].as_u64()),
        (Some(4), Some(2), Some(2))
    );
    assert!(
        o.stderr
            .contains("upgraded from result-row version 1 to 2 (2 rows;"),
        "{}",
        o.stderr
    );
    let (head, rows) = table(&out.join("results.csv"));
    assert_eq!(head[0], "row_version");
    assert!(head.contains(&"first_violation_tick_zipper".to_string()));
    assert_eq!(rows.len(), 4);
    let set = "../../../scenarios/hand";
    let row = |scenario: &str, variant: &str| {
        let key = format!("{set}/{scenario}/{variant}/5/0");
        rows.iter()
            .find(|r| r["key"] == key)
            .unwrap_or_else(|| panic!("{key}"))
    };
    // the version-1 rows, as they were (hand_02 violated the zipper rule), no first ticks
    let old = row("hand_02_ego_left_merger_ahead", "sa");
    assert_eq!(
        (
            old["final_digest"].as_str(),
            old["violations_zipper"].as_str()
        ),
        ("534fe67472e1a442", "1")
    );
    assert_eq!(old["first_violation_tick_zipper"], "");
    assert_eq!(
        row("hand_01_single_merge", "sa")["final_digest"],
        "725bdaea8a5802f5"
    );
    // the resumed jobs: as a fresh run of the grid makes them (version 1 gave them
    // f0b3e32b567687ef and d27c4f32bb6fea02; a later change of the simulation may not)
    let fresh = ipc.dir.join("fresh");
    let fresh_s = fresh.display().to_string();
    ipc.run(
        "fresh",
        &["batch", "--grid", &g, "--out", &fresh_s, "--json"],
        T,
    )
    .json();
    let (_, fresh_rows) = table(&fresh.join("results.csv"));
    for scenario in ["hand_02_ego_left_merger_ahead", "hand_01_single_merge"] {
        let key = format!("{set}/{scenario}/idm/5/0");
        let want = fresh_rows.iter().find(|r| r["key"] == key).unwrap();
        let got = row(scenario, "idm");
        for c in [
            "final_digest",
            "violations_zipper",
            "first_violation_tick_zipper",
            "steps",
        ] {
            assert_eq!(got[c], want[c], "{key} {c}");
        }
    }
    let idm2 = row("hand_02_ego_left_merger_ahead", "idm");
    assert_eq!(idm2["final_digest"].len(), 16, "{idm2:?}");
    // and a third run has nothing to do
    let s = ipc
        .run(
            "again",
            &["batch", "--grid", &g, "--out", &out_s, "--json"],
            T,
        )
        .json();
    assert_eq!(
        (s["ran"].as_u64(), s["skipped"].as_u64()),
        (Some(0), Some(4))
    );
    // a file of a later version is refused, naming both versions and what to do
    let csv = out.join("results.csv");
    let text = std::fs::read_to_string(&csv)
        .unwrap()
        .replace("\n2,", "\n3,");
    std::fs::write(&csv, &text).unwrap();
    ipc.run("later", &["batch", "--grid", &g, "--out", &out_s], T)
        .fails_saying(&[
            "results.csv:2: written as result-row version 3, this rulesim (0.1.0) reads versions 1 to 2: read or resume it with the rulesim that wrote it (its tool_version column), or choose another --out",
        ]);
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), text, "left alone");
}
