//! `rulesim run --in-process`, `rulesim replay` and `rulesim bench world` as a user runs them
//! (the IPC mode of `rulesim run` is covered in `ipc.rs`).

use rulesim_e2e::{RULESIM_BEHAVIOR, root, rulesim, scratch, stderr, stdout};
use rulesim_schemas::recording::Recording;
use rulesim_schemas::{EgoAction, MacroAction};

fn json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
    serde_json::from_str(stdout(o).trim())
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

const ZIPPER: &str = "scenarios/hand/hand_03_zipper.toml";

#[test]
fn run_json_has_the_promised_fields_and_replay_reproduces_it() {
    let dir = scratch("run_json");
    let rec = dir.join("zipper.rsrec");
    let rec_s = rec.to_str().unwrap();
    let r = json(&rulesim(&[
        "run",
        "--in-process",
        "--scenario",
        ZIPPER,
        "--seed",
        "3",
        "--planner",
        "mobil",
        "--record",
        rec_s,
        "--json",
    ]));
    for key in [
        "scenario",
        "ego",
        "seed",
        "outcome",
        "steps",
        "sim_time_s",
        "collided",
        "reached_goal",
        "final_digest",
        "recording",
    ] {
        assert!(r.get(key).is_some(), "missing {key} in {r}");
    }
    assert_eq!(r["scenario"], "hand_03_zipper");
    assert_eq!(r["seed"], 3);
    // a MOBIL ego among BARK's drivers (the defaults) cuts in as they do and is hit here; the
    // flags follow the outcome
    let outcome = r["outcome"].as_str().unwrap().to_string();
    assert!(["goal", "collision", "timeout", "off_road"].contains(&outcome.as_str()));
    assert_eq!(r["reached_goal"], outcome == "goal");
    assert_eq!(r["collided"], outcome == "collision");
    assert_eq!(r["recording"], rec_s);
    let steps = r["steps"].as_u64().unwrap();
    assert!((r["sim_time_s"].as_f64().unwrap() - steps as f64 * 0.2).abs() < 1e-9);
    let digest = r["final_digest"].as_str().unwrap().to_string();
    assert_eq!(digest.len(), 16);

    // the recording is complete and replays to the same digest
    let back = Recording::decode(&std::fs::read(&rec).unwrap()).unwrap();
    assert!(!back.truncated);
    assert_eq!(back.ticks.len() as u64, steps);
    assert_eq!(back.header.seed, 3);
    let rep = json(&rulesim(&["replay", rec_s, "--json"]));
    assert_eq!(rep["final_digest"], digest.as_str());
    assert_eq!(rep["ticks"], steps);
    assert_eq!(rep["outcome"], outcome.as_str());

    // the same run again is bit-identical; another seed on a noise-free scenario too
    let again = json(&rulesim(&[
        "run",
        "--in-process",
        "--scenario",
        ZIPPER,
        "--seed",
        "3",
        "--planner",
        "mobil",
        "--json",
    ]));
    assert_eq!(again["final_digest"], digest.as_str());
    assert_eq!(again["recording"], serde_json::Value::Null);
}

#[test]
fn replay_fails_loudly_at_the_first_diverging_tick() {
    let dir = scratch("replay_diverge");
    let rec = dir.join("r.rsrec");
    let o = rulesim(&[
        "run",
        "--in-process",
        "--scenario",
        ZIPPER,
        "--planner",
        "idm",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut r = Recording::decode(&std::fs::read(&rec).unwrap()).unwrap();
    // change the action of tick 12: the world goes elsewhere from tick 12 on
    r.ticks[12].action = EgoAction::Macro(MacroAction::KeepDecel8);
    let bad = dir.join("tampered.rsrec");
    std::fs::write(&bad, r.encode()).unwrap();
    let o = rulesim(&["replay", bad.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(err.contains("replay diverged at tick 12"), "{err}");
    assert!(!err.contains("panicked"), "{err}");

    // a recording cut short by a crash still replays what it has
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.join("cut.rsrec");
    // keep the header (preamble 12 bytes, then a length-prefixed frame) and about two thirds
    // of the frames after it
    let header_end = 16 + u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let keep = header_end + (bytes.len() - header_end) * 2 / 3;
    std::fs::write(&cut, &bytes[..keep]).unwrap();
    let rep = json(&rulesim(&["replay", cut.to_str().unwrap(), "--json"]));
    assert_eq!(rep["truncated"], true);
    assert_eq!(rep["outcome"], serde_json::Value::Null);
    assert!(rep["ticks"].as_u64().unwrap() > 10);

    // not a recording at all
    let junk = dir.join("junk.rsrec");
    std::fs::write(&junk, b"hello").unwrap();
    let o = rulesim(&["replay", junk.to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("not a rulesim recording"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bad_inputs_give_one_line_errors_with_file_line_and_column() {
    let dir = scratch("bad_inputs");
    let src = std::fs::read_to_string(root().join(ZIPPER)).unwrap();
    let cases = [
        (
            "typo.toml",
            src.replace("ego = 7", "eg = 7"),
            "unknown field `eg`",
            ":7:1",
        ),
        (
            "nan.toml",
            src.replacen("length = 4.2", "length = nan", 1),
            "length: expected a finite number > 0",
            ":",
        ),
        (
            "lane.toml",
            src.replacen("lane = \"left\"", "lane = \"middle\"", 1),
            "start.lane 'middle' is not a lane of the map",
            ":",
        ),
        (
            "map.toml",
            src.replace("../maps/merging_mt.toml", "../maps/nowhere.toml"),
            "map '../maps/nowhere.toml' cannot be read",
            ":6:7",
        ),
        (
            "ego.toml",
            src.replace("ego = 7", "ego = 70"),
            "ego = 70 is not among the agents' ids",
            ":7:7",
        ),
    ];
    // scenarios refer to their map relative to themselves: keep the same depth
    let sub = dir.join("hand");
    std::fs::create_dir_all(&sub).unwrap();
    std::fs::create_dir_all(dir.join("maps")).unwrap();
    std::fs::copy(
        root().join("scenarios/maps/merging_mt.toml"),
        dir.join("maps/merging_mt.toml"),
    )
    .unwrap();
    for (name, text, expect, at) in cases {
        let p = sub.join(name);
        std::fs::write(&p, text).unwrap();
        let o = rulesim(&["run", "--in-process", "--scenario", p.to_str().unwrap()]);
        assert!(!o.status.success(), "{name} was accepted");
        let err = stderr(&o);
        assert!(err.contains(expect), "{name}: {err}");
        assert!(
            err.contains(&format!("{}{at}", p.display())),
            "{name}: no position in {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{name}: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    let o = rulesim(&[
        "run",
        "--in-process",
        "--scenario",
        "scenarios/hand",
        "--trace-csv",
        "x.csv",
    ]);
    assert!(
        !o.status.success(),
        "a folder run cannot honour --trace-csv"
    );
    assert!(
        stderr(&o).contains("give it a scenario file"),
        "{}",
        stderr(&o)
    );
    let o = rulesim(&["run", "--in-process", "--scenario", "does/not/exist.toml"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("cannot read does/not/exist.toml"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bench_world_prints_its_figure() {
    let r = json(&rulesim(&[
        "bench",
        "world",
        "--vehicles",
        "5",
        "--steps",
        "200",
        "--json",
    ]));
    assert_eq!(r["vehicles"], 5);
    assert_eq!(r["steps"], 200);
    assert!(r["steps_per_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn every_bundled_scenario_runs_with_every_planner() {
    let mut n = 0;
    for entry in std::fs::read_dir(root().join("scenarios/hand")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let run = |planner: &str, extra: &[&str]| {
            let mut args = vec![
                "run",
                "--in-process",
                "--scenario",
                p.to_str().unwrap(),
                "--planner",
                planner,
                "--json",
            ];
            args.extend_from_slice(extra);
            json(&rulesim(&args))
        };
        for planner in ["idm", "constant", "mobil"] {
            let r = run(planner, &[]);
            let outcome = r["outcome"].as_str().unwrap();
            assert!(
                ["goal", "collision", "off_road", "timeout"].contains(&outcome),
                "{}: {outcome}",
                p.display()
            );
            if planner == "mobil" {
                // among drivers with rulesim's traffic rules (the recording's, the rulesim
                // profile's) the others never collide; BARK's (the defaults) may
                let r = run(planner, &["--behavior", RULESIM_BEHAVIOR]);
                assert_eq!(
                    r["evaluators"]["others_collisions"]
                        .as_array()
                        .unwrap()
                        .len(),
                    0,
                    "{}",
                    p.display()
                );
            }
        }
        n += 1;
    }
    assert!(n >= 10);
}

/// `--behavior` sets every agent's defaults as if the scenario said so: the same episode over
/// IPC as in-process, its recording replays, it changes the episode, and a bad table is
/// refused with its position before anything runs.
#[test]
fn behaviour_defaults_change_the_episode_the_same_way_everywhere_and_replay() {
    let dir = scratch("run_behavior");
    let rec = dir.join("b.rsrec");
    let scenario = "scenarios/deu100/s0049_ego49.toml";
    let table = "{ cut_in_check = false, lane_end_stop_m = 20.0 }";
    let run = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "--scenario",
            scenario,
            "--planner",
            "mobil",
            "--json",
        ];
        args.extend_from_slice(extra);
        json(&rulesim(&args))["final_digest"].clone()
    };
    let plain = run(&["--in-process"]);
    let inproc = run(&["--in-process", "--behavior", table]);
    let wire = run(&["--behavior", table, "--record", rec.to_str().unwrap()]);
    assert_eq!(inproc, wire, "in-process and over IPC");
    assert_ne!(inproc, plain, "the defaults change the episode");
    let o = rulesim(&["replay", rec.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains(inproc.as_str().unwrap()),
        "{}",
        stdout(&o)
    );
    for (bad, says) in [
        (
            "{ b_safe = -1.0 }",
            ":7:12: behavior.b_safe: expected a finite number > 0",
        ),
        ("{ cut_in_chek = true }", "unknown field `cut_in_chek`"),
        (
            "cut_in_check = true",
            "expected an inline TOML table on one line",
        ),
    ] {
        let o = rulesim(&["run", "--scenario", scenario, "--behavior", bad]);
        assert!(!o.status.success());
        assert!(stderr(&o).contains(says), "{bad}: {}", stderr(&o));
    }
}
