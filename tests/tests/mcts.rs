//! The MCTS planner from the command line: `rulesim run --planner mcts` and
//! `rulesim bench mcts`.

use rulesim_e2e::{rulesim, stderr, stdout};

fn ok_json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
    serde_json::from_str(stdout(o).trim())
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

const SCENARIO: &str = "scenarios/hand/hand_02_ego_left_merger_ahead.toml";

#[test]
fn run_with_mcts_reports_planning_statistics_and_is_reproducible() {
    let args = [
        "run",
        "--scenario",
        SCENARIO,
        "--planner",
        "mcts",
        "--variant",
        "sa-lex-zip-sd",
        "--iterations",
        "50",
        "--seed",
        "4",
        "--json",
    ];
    let r = ok_json(&rulesim(&args));
    assert_eq!(r["planner"], "mcts:sa-lex-zip-sd:50");
    for k in ["planning_ms_mean", "planning_ms_max", "iterations_per_s"] {
        assert!(r[k].as_f64().unwrap() > 0.0, "{k} in {r}");
    }
    assert!(r["planning_ms_max"].as_f64() >= r["planning_ms_mean"].as_f64());
    assert!(r["violations"]["zipper"].is_u64());
    let again = ok_json(&rulesim(&args));
    assert_eq!(
        again["final_digest"], r["final_digest"],
        "same seed, same episode"
    );

    // configuration errors are clear
    let o = rulesim(&[
        "run",
        "--scenario",
        SCENARIO,
        "--planner",
        "mcts",
        "--set",
        "discount=2",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("discount must be in (0, 1]"),
        "{}",
        stderr(&o)
    );
    let o = rulesim(&[
        "run",
        "--scenario",
        SCENARIO,
        "--planner",
        "mcts",
        "--variant",
        "sa-lex-zip",
        "--no-rules",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains(
            "scenarios/mcts/variants.toml:25:26: variant 'sa-lex-zip': element 'zipper' is neither"
        ),
        "{}",
        stderr(&o)
    );
    // sa needs no rules
    let r = ok_json(&rulesim(&[
        "run",
        "--scenario",
        SCENARIO,
        "--planner",
        "mcts",
        "--variant",
        "sa",
        "--iterations",
        "20",
        "--no-rules",
        "--json",
    ]));
    assert_eq!(r["violations"], serde_json::json!({}));
}

/// A small `bench mcts` workload.
const BENCH_SMALL: &[&str] = &[
    "bench",
    "mcts",
    "--variant",
    "sa-lex-sd-zip",
    "--iterations",
    "30",
    "--vehicles",
    "6",
    "--decisions",
    "2",
];

#[test]
fn bench_mcts_prints_its_figures() {
    let j = ok_json(&rulesim(&[BENCH_SMALL, &["--json"]].concat()));
    assert_eq!(j["variant"], "sa-lex-sd-zip");
    assert!(j["planning_ms_mean"].as_f64().unwrap() > 0.0);
    assert!(j["iterations_per_s"].as_f64().unwrap() > 0.0);
    let share = j["share_outside_prediction_labels_monitors"]
        .as_f64()
        .unwrap();
    assert!((0.0..1.0).contains(&share), "{share}");
    assert_eq!(j["sets"], serde_json::json!([]));
    // --set overrides the planner's parameters (the JSON names them), and a bad value is
    // refused with the parameter's own message
    let edge = ok_json(&rulesim(
        &[BENCH_SMALL, &["--set", "monitor=edge", "--json"]].concat(),
    ));
    assert_eq!(edge["sets"], serde_json::json!(["monitor=edge"]));
    assert!(edge["model_steps_per_decision"].as_f64().unwrap() > 0.0);
    let o = rulesim(&["bench", "mcts", "--set", "monitor=sometimes"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown variant `sometimes`"),
        "{}",
        stderr(&o)
    );
    // with --threads 2 the same run also times 1 and 2 threads, with the speed-up of each
    let j = ok_json(&rulesim(&[
        "bench",
        "mcts",
        "--variant",
        "sa-lex",
        "--iterations",
        "30",
        "--vehicles",
        "6",
        "--decisions",
        "2",
        "--threads",
        "2",
        "--json",
    ]));
    assert_eq!(j["threads"], 2);
    let per = j["speedup_by_threads"].as_array().unwrap();
    assert_eq!(per.len(), 2);
    assert_eq!(per[0]["threads"], 1);
    assert_eq!(per[0]["speedup"], 1.0);
    assert!(per[1]["speedup"].as_f64().unwrap() > 0.0);
    assert!(per[1]["model_steps_per_decision"].as_f64().unwrap() > 0.0);
    // and the curve on paper: one tree of ceil(30 / N) iterations per thread count
    let paper = j["projected_speedup_by_threads"].as_array().unwrap();
    let counts: Vec<(u64, u64)> = paper
        .iter()
        .map(|v| {
            (
                v["threads"].as_u64().unwrap(),
                v["tree_iterations"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(counts, [(2, 15), (4, 8), (8, 4), (16, 2)]);
    assert!(
        paper.iter().all(|v| v["speedup"].as_f64().unwrap() > 0.0
            && v["tree_model_steps"].as_f64().unwrap() > 0.0)
    );
}

/// The rulesim profile's settings (grids/paper-rulesim.toml; the golden test checks they are
/// the grid's).
fn rulesim_profile() -> Vec<&'static str> {
    [rulesim_e2e::RULESIM_MCTS_SETS, rulesim_e2e::RULESIM_WORLD].concat()
}

/// One in-process MCTS episode of a scenario with more `rulesim run` arguments, as JSON.
fn run_mcts_with(
    scenario: &str,
    variant: &str,
    iterations: u32,
    extra: &[&str],
) -> serde_json::Value {
    let it = iterations.to_string();
    let mut args = vec![
        "run",
        "--in-process",
        "--scenario",
        scenario,
        "--planner",
        "mcts",
        "--variant",
        variant,
        "--iterations",
        &it,
        "--json",
    ];
    args.extend_from_slice(extra);
    ok_json(&rulesim(&args))
}

#[test]
fn a_zipper_aware_planner_lets_the_waiting_vehicle_in_and_sa_cuts_it_off() {
    // hand_12: vehicle 3 stands at the end of the ending lane beside the gap behind the ego's
    // leader; at 500 iterations SA-Lex (Zip) opens the gap, lets it in and reaches the goal
    // without a zipper violation, with the reference's semantics and with the rulesim profile
    let run = |variant: &str, extra: &[&str]| {
        run_mcts_with(
            "scenarios/hand/hand_12_waiting_at_lane_end.toml",
            variant,
            500,
            extra,
        )
    };
    let profile = rulesim_profile();
    for extra in [&[][..], &profile] {
        let zip = run("sa-lex-zip", extra);
        assert_eq!(zip["outcome"], "goal", "{extra:?}: {zip}");
        assert_eq!(zip["violations"]["zipper"], 0, "{extra:?}: {zip}");
    }
    // with the rulesim profile SA drives past and violates the rule; letting the vehicle in
    // costs time, not the goal. (With the reference's semantics SA, whose keep-lane actions
    // hold a chosen lane change, follows closely and reaches the goal in 61 steps without
    // cutting it off: 0 zipper, 42 safe-distance violations.)
    let zip = run("sa-lex-zip", &profile);
    let sa = run("sa", &profile);
    assert_eq!(sa["outcome"], "goal", "{sa}");
    assert!(sa["violations"]["zipper"].as_u64().unwrap() >= 1, "{sa}");
    assert!(zip["steps"].as_u64() > sa["steps"].as_u64(), "{zip} / {sa}");
}

#[test]
fn following_through_the_merge_with_nobody_waiting_is_no_zipper_violation_and_no_crawl() {
    // hand_11: one leader, an empty ending lane; no variant violates the zipper rule, with the
    // reference's semantics and with the rulesim profile
    let steps = |variant: &str, extra: &[&str]| {
        let r = run_mcts_with(
            "scenarios/hand/hand_11_follow_nobody_waiting.toml",
            variant,
            500,
            extra,
        );
        assert_eq!(r["outcome"], "goal", "{r}");
        assert_eq!(r["violations"]["zipper"], 0, "{variant} {extra:?}: {r}");
        r["steps"].as_u64().unwrap()
    };
    for v in ["sa-lex", "sa-lex-sd", "sa-lex-zip-sd", "sa-lex-sd-zip"] {
        steps(v, &[]);
    }
    // with the rulesim profile the zipper-aware variant is not slower than SA by more than a
    // quarter (no crawl: nobody waits, so there is no obligation). With the reference's
    // semantics it is (71 steps against 45, measured): not the rule, the keep-lane actions
    // that hold a chosen lane change make the search's random rollouts drive into the
    // ending lane, so speed looks dangerous (docs/FIDELITY.md, "Keep-lane actions after a
    // lane change")
    let profile = rulesim_profile();
    let sa = steps("sa", &profile);
    let zip = steps("sa-lex-zip", &profile);
    assert!(zip * 4 <= sa * 5, "SA-Lex (Zip) {zip} steps, SA {sa}");
}

#[test]
fn a_multi_agent_variant_plays_the_same_episode_in_process_and_over_ipc() {
    let dir = rulesim_e2e::scratch("mcts_multi_agent");
    let variants = dir.join("ma.toml");
    std::fs::write(
        &variants,
        "format = \"rulesim-variants\"\nversion = 1\n[[variants]]\nname = \"ma3\"\n\
         label = \"SA-Lex (Zip > SD), 3 planning agents\"\n\
         elements = [\"collision\", \"zipper\", \"safe_distance\", \"base\"]\nagents = 3\n",
    )
    .unwrap();
    let v = variants.display().to_string();
    let dense = "scenarios/hand/hand_08_dense_twenty.toml";
    let run = |planner: &str, extra: &[&str]| {
        let mut args = vec![
            "run",
            "--scenario",
            dense,
            "--planner",
            planner,
            "--variants",
            &v,
            "--json",
        ];
        args.extend_from_slice(extra);
        ok_json(&rulesim(&args))
    };
    let ipc = run("mcts:ma3:50", &[]);
    assert_eq!(ipc["planner"], "mcts:ma3:50");
    let again = run("mcts:ma3:50", &[]);
    let local = run("mcts:ma3:50", &["--in-process"]);
    assert_eq!(ipc["final_digest"], again["final_digest"], "twice the same");
    assert_eq!(
        ipc["final_digest"], local["final_digest"],
        "in-process = IPC"
    );
    assert_eq!(ipc["steps"], local["steps"]);
    // the others' planning changes the ego's decisions on a dense merge
    let single = run("mcts:sa-lex-zip-sd:50", &["--in-process"]);
    assert_ne!(single["final_digest"], local["final_digest"]);
    // a bad key of a multi-agent variant is refused with its position
    std::fs::write(
        &variants,
        "format = \"rulesim-variants\"\nversion = 1\n[[variants]]\nname = \"ma9\"\nlabel = \"x\"\n\
         elements = [\"collision\", \"base\"]\nagents = 9\n",
    )
    .unwrap();
    let o = rulesim(&[
        "run",
        "--scenario",
        dense,
        "--planner",
        "mcts:ma9:5",
        "--variants",
        &v,
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains(
            "ma.toml:7:10: variant 'ma9': agents = 9: at most 3 other agents plan in the tree"
        ),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bench_mcts_times_every_number_of_planning_agents_in_one_run() {
    let j = ok_json(&rulesim(&[
        "bench",
        "mcts",
        "--iterations",
        "30",
        "--vehicles",
        "8",
        "--decisions",
        "2",
        "--agents",
        "0,1,2,3",
        "--json",
    ]));
    let rows = j["by_agents"].as_array().unwrap();
    let ks: Vec<u64> = rows.iter().map(|r| r["agents"].as_u64().unwrap()).collect();
    assert_eq!(ks, [0, 1, 2, 3]);
    for r in rows {
        assert!(r["iterations_per_s"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["planning_ms_max"].as_f64() >= r["planning_ms_mean"].as_f64());
    }
    let o = rulesim(&["bench", "mcts", "--agents", "4"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--agents 4: at most 3"),
        "{}",
        stderr(&o)
    );
}
