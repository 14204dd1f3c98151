//! `rulesim study` as a user runs it: one grid over two hand scenarios, planned with the bundled
//! merge rules and with the same rules with the zipper rule's exited ghost (`keep_exited_agents`
//! switched), evaluated with the first; real server and planner processes over iceoryx2.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use rulesim_e2e::{Ipc, root};

const T: Duration = Duration::from_secs(600);
const MERGE: &str = "scenarios/rules/merge.toml";
const GHOST: &str = "scenarios/rules/merge-rulesim.toml";

/// A scenario folder with copies of two hand scenarios (their map made absolute) and a grid
/// over it: SA-Lex (Zip) at 50 iterations.
fn two_hand_grid(dir: &Path) -> String {
    let set = dir.join("set");
    std::fs::create_dir_all(&set).unwrap();
    let maps = root().join("scenarios/maps");
    for s in ["hand_02_ego_left_merger_ahead", "hand_06_slow_leader"] {
        let text =
            std::fs::read_to_string(root().join(format!("scenarios/hand/{s}.toml"))).unwrap();
        let text = text.replace("map = \"../maps/", &format!("map = \"{}/", maps.display()));
        assert!(
            text.contains(&maps.display().to_string()),
            "{s}: no map line"
        );
        std::fs::write(set.join(format!("{s}.toml")), text).unwrap();
    }
    let grid = dir.join("grid.toml");
    std::fs::write(
        &grid,
        "format = \"rulesim-grid\"\nversion = 1\nname = \"two-hand\"\nscenario_sets = [\"set\"]\n\
         variants = [\"sa-lex-zip\"]\niterations = [50]\n",
    )
    .unwrap();
    grid.display().to_string()
}

/// The rows of `study.csv` as maps from column to value.
fn study_rows(csv: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    lines
        .map(|l| {
            head.iter()
                .cloned()
                .zip(l.split(',').map(str::to_string))
                .collect()
        })
        .collect()
}

#[test]
fn a_study_plans_each_rule_set_evaluates_with_one_and_reports_them_side_by_side() {
    let ipc = Ipc::new("study_two_sets");
    let grid = two_hand_grid(&ipc.dir);
    let out = ipc.dir.join("out");
    let out_s = out.display().to_string();
    let args = [
        "study",
        "--grid",
        &grid,
        "--rules",
        MERGE,
        "--rules",
        GHOST,
        "--out",
        &out_s,
        "--workers",
        "2",
        "--json",
    ];
    let j = ipc.run("study", &args, T).json();
    assert_eq!(j["rows"], 4, "{j}");
    assert_eq!(j["sets"][0]["set"], "1-merge");
    assert_eq!(j["sets"][1]["set"], "2-merge-rulesim");
    assert_eq!(j["sets"][1]["batch"]["ran"], 2);

    // every episode evaluated with the first set: the rows carry its name and its rules
    let rows = study_rows(&out.join("study.csv"));
    assert_eq!(rows.len(), 4);
    for set in ["1-merge", "2-merge-rulesim"] {
        let res = std::fs::read_to_string(out.join("sets").join(set).join("results.csv")).unwrap();
        let head = res.lines().next().unwrap();
        let col = head.split(',').position(|c| c == "rule_set").unwrap();
        for l in res.lines().skip(1) {
            assert_eq!(l.split(',').nth(col), Some("merge"), "{set}: {l}");
        }
    }
    // the planner's rule set is recorded beside its results
    let settings =
        std::fs::read_to_string(out.join("sets/2-merge-rulesim/results.settings.json")).unwrap();
    assert!(
        settings.contains("\"planner_rules\"") && settings.contains("merge-rulesim.toml"),
        "{settings}"
    );
    let first = std::fs::read_to_string(out.join("sets/1-merge/results.settings.json")).unwrap();
    assert!(first.contains("scenarios/rules/merge.toml"), "{first}");

    // the zipper variant's success differs between the formalisations (the exited ghost keeps
    // the obligation of a leader that left the map: the ego waits)
    let goals = |set: &str| {
        rows.iter()
            .filter(|r| r["planner_rules"] == set && r["reached_goal"] == "true")
            .count()
    };
    assert_ne!(goals("1-merge"), goals("2-merge-rulesim"), "{rows:?}");

    // the report names both sets, what differs between them, and the differences
    let md = std::fs::read_to_string(out.join("study.md")).unwrap();
    for needle in [
        "# Rule-set study: two-hand",
        "| 1-merge | merge |",
        "| 2-merge-rulesim | merge-rulesim |",
        "2-merge-rulesim `zipper`: the same formula with keep_exited_agents = true (evaluation: keep_exited_agents = false)",
        "### SA-Lex (Zip), 50 iterations",
        "| Set | Episodes | Steps to the goal | Collision | Success | zipper violation | safe_distance violation | collision violation |",
        "evaluated with **merge**",
    ] {
        assert!(md.contains(needle), "missing {needle:?} in\n{md}");
    }
    let ghost_line = md
        .lines()
        .find(|l| l.starts_with("| 2-merge-rulesim | 2 |"))
        .unwrap_or_else(|| panic!("no result line of the second set in\n{md}"));
    let (g1, g2) = (goals("1-merge"), goals("2-merge-rulesim"));
    let want = format!("Δ {:+.1} pp", (g2 as f64 - g1 as f64) / 2.0 * 100.0);
    assert!(ghost_line.contains(&want), "{want} not in {ghost_line}");
    let svg = std::fs::read_to_string(out.join("study.svg")).unwrap();
    assert!(svg.contains("1-merge") && svg.contains("2-merge-rulesim"));
    // 2 groups of bars (collision, success, 3 rules = 5 panels) per set
    assert_eq!(svg.matches("<rect class=\"bar\"").count(), 2 * 5);

    // in-process = IPC with a planner rule set: the second set's episode again, in-process
    let scenario = ipc.dir.join("set/hand_02_ego_left_merger_ahead.toml");
    let one = ipc
        .run(
            "in-process",
            &[
                "run",
                "--scenario",
                &scenario.display().to_string(),
                "--planner",
                "mcts:sa-lex-zip:50",
                "--planner-rules",
                GHOST,
                "--in-process",
                "--json",
            ],
            T,
        )
        .json();
    let row = rows
        .iter()
        .find(|r| {
            r["planner_rules"] == "2-merge-rulesim"
                && r["scenario"] == "hand_02_ego_left_merger_ahead"
        })
        .unwrap();
    assert_eq!(
        one["final_digest"].as_str().unwrap(),
        row["final_digest"],
        "{one}"
    );

    // a rerun resumes: nothing runs again
    let again = ipc.run("again", &args, T).json();
    assert_eq!(again["sets"][0]["batch"]["ran"], 0, "{again}");
    assert_eq!(again["sets"][1]["batch"]["skipped"], 2, "{again}");
    // another study into the same folder is refused, naming both
    let other = [
        "study",
        "--grid",
        &grid,
        "--rules",
        MERGE,
        "--rules",
        "studies/zipper/zipper-lapse.toml",
        "--out",
        &out_s,
    ];
    ipc.run("other", &other, T).fails_saying(&[
        "study.json holds a study of [",
        "zipper-lapse.toml]: rerun with the same --grid, --rules and --evaluate",
    ]);
}

#[test]
fn a_study_refuses_bad_rule_sets_before_anything_runs() {
    let ipc = Ipc::new("study_refused");
    let grid = two_hand_grid(&ipc.dir);
    let out_s = ipc.dir.join("out").display().to_string();
    ipc.run(
        "one",
        &["study", "--grid", &grid, "--rules", MERGE, "--out", &out_s],
        T,
    )
    .fails_saying(&["a study compares rule sets: give at least two"]);
    // a set without the rule the grid's zipper variant optimises
    let no_zipper = ipc.dir.join("no_zipper.toml");
    std::fs::write(
        &no_zipper,
        "format = \"rulesim-rules\"\nversion = 1\nname = \"sd\"\n[[rules]]\nname = \"safe_distance\"\nformula = \"G sd_front\"\n",
    )
    .unwrap();
    let nz = no_zipper.display().to_string();
    ipc.run(
        "no-zipper",
        &[
            "study", "--grid", &grid, "--rules", MERGE, "--rules", &nz, "--out", &out_s,
        ],
        T,
    )
    .fails_saying(&["rule set ", "no_zipper.toml", "zipper"]);
    assert!(!ipc.dir.join("out/sets").exists(), "nothing ran");
    // --planner-rules is for MCTS planners only
    ipc.run(
        "idm",
        &[
            "run",
            "--scenario",
            "scenarios/hand/hand_01_single_merge.toml",
            "--planner-rules",
            GHOST,
        ],
        T,
    )
    .fails_saying(&["--planner-rules: only an MCTS planner optimises rules, not 'idm'"]);
}
