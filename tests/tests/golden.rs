//! Golden safety net: every bundled hand scenario (`scenarios/hand/*.toml`) run with
//! `rulesim run --in-process --json` and the bundled rules, for the planners `idm` and
//! `mcts --variant sa-lex-zip-sd --iterations 50`; the final digest, the violation counts per
//! rule and the outcome of each episode must equal `tests/golden/hand.json`.
//!
//! A refactoring must leave this file untouched. A change of the world's or the planner's
//! behaviour that is meant (another branch may make one) regenerates it:
//!
//! ```sh
//! RULESIM_BLESS=1 cargo test -p rulesim-e2e --test golden
//! ```
//!
//! then review the diff of `tests/golden/hand.json` and commit it with the change.

use std::collections::BTreeMap;

use rulesim_e2e::{
    RULESIM_BEHAVIOR, RULESIM_MCTS_SETS, RULESIM_WORLD, hand_scenario_count, root, rulesim, stderr,
    stdout,
};
use serde_json::{Value, json};

/// The planners of the golden runs: a name for the file and the `rulesim run` arguments.
fn planners() -> Vec<(&'static str, Vec<&'static str>)> {
    let idm = vec!["--planner", "idm"];
    let mcts = vec![
        "--planner",
        "mcts",
        "--variant",
        "sa-lex-zip-sd",
        "--iterations",
        "50",
    ];
    let with = |base: &[&'static str], extra: &[&[&'static str]]| {
        let mut v = base.to_vec();
        for e in extra {
            v.extend_from_slice(e);
        }
        v
    };
    vec![
        ("idm", idm.clone()),
        ("mcts-sa-lex-zip-sd-50", mcts.clone()),
        // the rulesim profile (grids/paper-rulesim.toml's settings): its digests are those of
        // every version before the reference became the default, bit for bit (the reference's
        // final rewards in the search changed none: the merge rules' final transits are zero)
        ("rulesim-idm", with(&idm, &[RULESIM_WORLD])),
        (
            "rulesim-mcts-sa-lex-zip-sd-50",
            with(&mcts, &[RULESIM_MCTS_SETS, RULESIM_WORLD]),
        ),
    ]
}

#[test]
fn the_rulesim_profile_here_is_the_grids() {
    let grid = std::fs::read_to_string(root().join("grids/paper-rulesim.toml")).unwrap();
    assert!(
        grid.contains(&format!("\nbehavior = {RULESIM_BEHAVIOR}\n")),
        "grids/paper-rulesim.toml's behavior differs from this test's"
    );
    // the grid's planner_set is this test's --set list
    let sets: Vec<String> = RULESIM_MCTS_SETS
        .iter()
        .filter(|a| **a != "--set")
        .map(|a| format!("\"{a}\""))
        .collect();
    assert!(
        grid.contains(&format!("planner_set = [{}]\n", sets.join(", "))),
        "grids/paper-rulesim.toml's planner_set differs from this test's"
    );
    assert!(grid.contains("rules = \"../scenarios/rules/merge-rulesim.toml\"\n"));
}

/// The golden file, relative to the workspace root.
const GOLDEN: &str = "tests/golden/hand.json";

/// What the golden file keeps of one episode's result.
fn essentials(r: &Value) -> Value {
    json!({
        "outcome": r["outcome"],
        "final_digest": r["final_digest"],
        "violations": r["violations"],
    })
}

/// Runs every hand scenario with each planner: planner -> scenario -> essentials.
fn current() -> BTreeMap<String, BTreeMap<String, Value>> {
    let mut all = BTreeMap::new();
    for (name, args) in planners() {
        let mut cmd = vec![
            "run",
            "--in-process",
            "--json",
            "--scenario",
            "scenarios/hand",
        ];
        cmd.extend_from_slice(&args);
        let o = rulesim(&cmd);
        assert!(
            o.status.success(),
            "rulesim {}: exit {:?}: {}",
            cmd.join(" "),
            o.status,
            stderr(&o)
        );
        let mut per = BTreeMap::new();
        for line in stdout(&o).lines() {
            let r: Value =
                serde_json::from_str(line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"));
            let scenario = r["scenario"].as_str().expect("scenario name").to_string();
            per.insert(scenario, essentials(&r));
        }
        let files = hand_scenario_count();
        assert_eq!(per.len(), files, "one result per hand scenario ({name})");
        all.insert((*name).to_string(), per);
    }
    all
}

#[test]
fn golden_hand_scenarios_keep_their_digests_violations_and_outcomes() {
    let got = current();
    let path = root().join(GOLDEN);
    let text = serde_json::to_string_pretty(&got).unwrap() + "\n";
    if std::env::var_os("RULESIM_BLESS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
        return;
    }
    let want: BTreeMap<String, BTreeMap<String, Value>> =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!("{}: {e} (create it with RULESIM_BLESS=1)", path.display())
        }))
        .unwrap_or_else(|e| panic!("{}: not the golden format: {e}", path.display()));
    let mut diffs = Vec::new();
    for (planner, per) in &want {
        for (scenario, w) in per {
            let g = got.get(planner).and_then(|p| p.get(scenario));
            if g != Some(w) {
                diffs.push(format!("{planner} {scenario}: golden {w}, now {g:?}"));
            }
        }
    }
    for (planner, per) in &got {
        for scenario in per.keys() {
            if want.get(planner).is_none_or(|p| !p.contains_key(scenario)) {
                diffs.push(format!("{planner} {scenario}: not in the golden file"));
            }
        }
    }
    assert!(
        diffs.is_empty(),
        "{} differs from the current behaviour (RULESIM_BLESS=1 regenerates it if the change is meant):\n{}",
        GOLDEN,
        diffs.join("\n")
    );
}
