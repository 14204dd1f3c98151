//! Unit tests of the batch runner.

use super::*;

fn job(scenario: &str, variant: &str, it: u32) -> Job {
    Job {
        key: format!("set/{scenario}/{variant}/{it}/0"),
        set: "set".into(),
        file: format!("{scenario}.toml").into(),
        variant: variant.into(),
        planner: crate::grid::grid_planner(
            variant,
            it,
            rulesim_schemas::VariantSet::bundled(),
            &GridBase::new("."),
        )
        .unwrap(),
        iterations: it,
        seed: 0,
    }
}

#[test]
fn jobs_run_dearest_first_mixed_among_equals_and_always_in_one_order() {
    let mut grid = Vec::new();
    for s in ["s1", "s2", "s3", "s4"] {
        for v in ["sa", "sa-lex", "idm"] {
            for it in [200, 500, 1000] {
                grid.push(job(s, v, it));
            }
        }
    }
    let mut a = grid.clone();
    run_order(&mut a);
    let works: Vec<f64> = a.iter().map(job_work).collect();
    assert!(works.windows(2).all(|w| w[0] >= w[1]), "{works:?}");
    assert_eq!(works[0], 1020.0);
    assert_eq!(*works.last().unwrap(), 20.0, "IDM costs no search");
    // the eight 1000-iteration searches come first, not in grid order (scenario by
    // scenario) but mixed over the scenarios
    let first: Vec<&str> = a[..8].iter().map(|j| j.key.as_str()).collect();
    let in_grid_order: Vec<&str> = grid
        .iter()
        .filter(|j| j.iterations == 1000 && j.variant != "idm")
        .map(|j| j.key.as_str())
        .collect();
    assert_ne!(first, in_grid_order);
    let mut sorted = first.clone();
    sorted.sort();
    let mut expected = in_grid_order.clone();
    expected.sort();
    assert_eq!(sorted, expected);
    // the order depends on the jobs only, not on the order they came in
    let mut b = grid.clone();
    b.reverse();
    run_order(&mut b);
    let keys = |v: &[Job]| v.iter().map(|j| j.key.clone()).collect::<Vec<_>>();
    assert_eq!(keys(&a), keys(&b));
}

#[test]
fn recording_names_have_no_parent_steps() {
    assert_eq!(
        recording_name("../scenarios/merge100/s0001_ego1/sa/200/0"),
        "up__scenarios__merge100__s0001_ego1__sa__200__0"
    );
    assert_eq!(recording_name("hand/h1/sa/5/0"), "hand__h1__sa__5__0");
}

fn ours(threads: u32, sets: &[String]) -> BatchSettings {
    BatchSettings {
        planner_threads: threads,
        planner_sets: sets.to_vec(),
        variants_files: Vec::new(),
        planner_rules: None,
    }
}

#[test]
fn resuming_with_another_thread_count_is_refused() {
    let dir = std::env::temp_dir().join(format!("rulesim-settings-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("results.csv");
    let settings = dir.join("results.settings.json");
    let _ = std::fs::remove_file(&settings);
    // results from before the settings file count as one thread
    assert!(check_settings(&csv, true, &ours(1, &[])).is_ok());
    assert!(matches!(
        check_settings(&csv, true, &ours(2, &[])),
        Err(BatchError::ThreadsDiffer {
            recorded: 1,
            requested: 2,
            ..
        })
    ));
    // a fresh batch writes its number, a resumed one must match it
    check_settings(&csv, false, &ours(2, &[])).unwrap();
    assert_eq!(
        std::fs::read_to_string(&settings).unwrap(),
        "{\"planner_threads\":2}\n"
    );
    assert!(check_settings(&csv, true, &ours(2, &[])).is_ok());
    let e = check_settings(&csv, true, &ours(1, &[]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(
            "made with 2 search thread(s) per planner, this run asks for 1: rerun with --threads 2"
        ),
        "{e}"
    );
    // the MCTS overrides are recorded and must match as well
    let edge = ["monitor=\"edge\"".to_string()];
    check_settings(&csv, false, &ours(2, &edge)).unwrap();
    assert_eq!(
        std::fs::read_to_string(&settings).unwrap(),
        "{\"planner_threads\":2,\"planner_sets\":[\"monitor=\\\"edge\\\"\"]}\n"
    );
    assert!(check_settings(&csv, true, &ours(2, &edge)).is_ok());
    // the report names them
    assert_eq!(
        settings_sentence(&csv.with_extension("parquet")).unwrap(),
        format!(
            "Planner settings of `{}`: 2 search thread(s) per MCTS planner; MCTS overrides `monitor=\"edge\"`.",
            csv.with_extension("parquet").display()
        )
    );
    assert_eq!(settings_sentence(&dir.join("other.csv")), None);
    let e = check_settings(&csv, true, &ours(2, &[]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("made with the MCTS settings [monitor=\"edge\"], this run asks for []"),
        "{e}"
    );
    // the variants files are recorded and named; results that name none resume with any
    // (they may predate the record), others must match
    let with = |files: &[&str]| BatchSettings {
        variants_files: files.iter().map(|f| f.to_string()).collect(),
        ..ours(2, &[])
    };
    check_settings(&csv, false, &with(&["/g/v.toml"])).unwrap();
    assert_eq!(
        std::fs::read_to_string(&settings).unwrap(),
        "{\"planner_threads\":2,\"variants_files\":[\"/g/v.toml\"]}\n"
    );
    assert!(
        settings_sentence(&csv)
            .unwrap()
            .ends_with("the MCTS defaults; variants files `/g/v.toml`."),
        "{:?}",
        settings_sentence(&csv)
    );
    assert!(check_settings(&csv, true, &with(&["/g/v.toml"])).is_ok());
    let e = check_settings(&csv, true, &with(&[]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("made with the variants files [/g/v.toml], this run has []: rerun with the same grid variants_file and --variants"),
        "{e}"
    );
    // the planner's own rule set is recorded and must match, both ways
    let planning = |r: Option<&str>| BatchSettings {
        planner_rules: r.map(str::to_string),
        ..ours(2, &[])
    };
    check_settings(&csv, false, &planning(Some("/s/lapse.toml"))).unwrap();
    assert!(
        settings_sentence(&csv)
            .unwrap()
            .ends_with("planning with the rule set `/s/lapse.toml`."),
        "{:?}",
        settings_sentence(&csv)
    );
    assert!(check_settings(&csv, true, &planning(Some("/s/lapse.toml"))).is_ok());
    let e = check_settings(&csv, true, &planning(None))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("planned with the rule set [/s/lapse.toml], this run plans with []"),
        "{e}"
    );
    check_settings(&csv, false, &planning(None)).unwrap();
    assert!(check_settings(&csv, true, &planning(Some("/s/lapse.toml"))).is_err());
    std::fs::write(&settings, "{\"planner_threads\": \"x\"}").unwrap();
    let e = check_settings(&csv, true, &ours(2, &[]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("results.settings.json: line 1 column"), "{e}");
    assert!(
        settings_sentence(&csv).unwrap().contains(": unreadable ("),
        "{:?}",
        settings_sentence(&csv)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
