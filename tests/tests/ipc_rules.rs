//! Rules and MCTS over IPC: snapshots carry the violation counts, and the MCTS planner process
//! plays exactly the in-process planner's actions.

use std::time::Duration;

use rulesim_client::{Attachment, ClientOptions, Planner};
use rulesim_e2e::{Ipc, without_timing};
use rulesim_schemas::recording::Recording;
use rulesim_schemas::wire::Snapshot;
use rulesim_schemas::{EgoAction, MacroAction};

const T: Duration = Duration::from_secs(120);

/// Keeps its lane and speed and remembers what the snapshots said about the rules.
struct Recorder {
    seen: Vec<(u64, u32, Vec<u32>)>,
}

impl Planner for Recorder {
    fn name(&self) -> String {
        "recorder".into()
    }
    fn act(&mut self, s: &Snapshot) -> EgoAction {
        let n = s.n_rules as usize;
        self.seen
            .push((s.tick, s.n_rules, s.violations[..n].to_vec()));
        EgoAction::Macro(MacroAction::KeepAccel0)
    }
}

#[test]
fn snapshots_carry_the_violation_counts_so_far() {
    let ipc = Ipc::new("ipc_rules_counts");
    let inst = "counts";
    let mut server = ipc.serve(inst, &[]);
    // this test process is the planner
    let mut opts = ClientOptions::new(inst);
    opts.prefix = Some(ipc.prefix.clone());
    opts.attach_timeout = Duration::from_secs(30);
    let planner = std::thread::spawn(move || {
        let mut att = Attachment::attach(&opts).expect("attach");
        let mut p = Recorder { seen: Vec::new() };
        att.run_episodes(&mut p, Some(1)).expect("one episode");
        p.seen
    });
    let r = ipc.episode(
        "episode",
        inst,
        &[
            "--scenario",
            "scenarios/scripted/tailgating.toml",
            "--attach-timeout-ms",
            "30000",
        ],
    );
    let seen = planner.join().expect("planner thread");
    assert_eq!(r["planner"], "recorder");
    // the ego keeps 10 m/s 3.8 m behind its leader: every state is a safe-distance violation,
    // the initial one (tick 0) included
    assert!(seen.len() > 20, "{} snapshots", seen.len());
    for (tick, n, v) in &seen {
        assert_eq!(*n, 3, "three rules at tick {tick}");
        assert_eq!(
            v[1] as u64,
            *tick + 1,
            "safe distance violated at ticks 0..={tick}"
        );
        assert_eq!(v[2], 0, "no collision yet");
    }
    let total = r["violations"]["safe_distance"].as_u64().unwrap();
    assert!(total >= seen.last().unwrap().2[1] as u64);
    ipc.shutdown(inst, &mut server);
}

#[test]
fn mcts_over_ipc_plays_the_in_process_actions() {
    mcts_ipc_equals_in_process("ipc_rules_mcts", &[]);
}

/// The root-parallel search (two trees merged in a fixed order) is as reproducible: the
/// planner process plays the in-process actions, and a second in-process run the same again.
#[test]
fn mcts_with_two_threads_over_ipc_plays_the_in_process_actions() {
    let actions = mcts_ipc_equals_in_process("ipc_rules_mcts_t2", &["--threads", "2"]);
    let again = mcts_ipc_equals_in_process("ipc_rules_mcts_t2b", &["--threads", "2"]);
    assert_eq!(actions, again, "the same actions in a second pair of runs");
}

/// Runs hand_03 with an MCTS planner over IPC and in-process (with `extra` options), checks
/// that both give the same actions, violations and results, and returns the actions.
fn mcts_ipc_equals_in_process(name: &str, extra: &[&str]) -> Vec<EgoAction> {
    let ipc = Ipc::new(name);
    let scenario = "scenarios/hand/hand_03_zipper.toml";
    let mut results = Vec::new();
    for (label, mode) in [("ipc", None), ("local", Some("--in-process"))] {
        let rec = ipc.dir.join(format!("{label}.rsrec"));
        let rec_s = rec.to_str().unwrap().to_string();
        let mut args = vec![
            "run",
            "--scenario",
            scenario,
            "--planner",
            "mcts",
            "--variant",
            "sa-lex-sd-zip",
            "--iterations",
            "40",
            "--seed",
            "11",
            "--record",
            &rec_s,
            "--json",
        ];
        args.extend(mode);
        args.extend_from_slice(extra);
        let r = ipc.run(label, &args, T).json();
        assert_eq!(r["planner"], "mcts:sa-lex-sd-zip:40");
        assert!(
            r["iterations_per_s"].as_f64().unwrap() > 0.0,
            "{label}: {r}"
        );
        let back = Recording::decode(&std::fs::read(&rec).unwrap()).unwrap();
        let actions: Vec<EgoAction> = back.ticks.iter().map(|t| t.action).collect();
        results.push((without_timing(r), actions, back.violations));
    }
    let (ipc_r, local_r) = (&results[0], &results[1]);
    assert_eq!(ipc_r.1, local_r.1, "the same action sequence");
    assert_eq!(ipc_r.2, local_r.2, "the same violation timeline");
    // the results differ only in the recording path
    let strip = |v: &serde_json::Value| {
        let mut v = v.clone();
        v.as_object_mut().unwrap().remove("recording");
        v
    };
    assert_eq!(strip(&ipc_r.0), strip(&local_r.0));
    ipc_r.1.clone()
}

#[test]
fn all_six_variants_run_as_planner_processes() {
    let ipc = Ipc::new("ipc_rules_variants");
    for v in [
        "sa",
        "sa-lex",
        "sa-lex-zip",
        "sa-lex-sd",
        "sa-lex-zip-sd",
        "sa-lex-sd-zip",
    ] {
        let r = ipc
            .run(
                v,
                &[
                    "run",
                    "--scenario",
                    "scenarios/hand/hand_09_side_by_side.toml",
                    "--planner",
                    "mcts",
                    "--variant",
                    v,
                    "--iterations",
                    "20",
                    "--json",
                ],
                T,
            )
            .json();
        assert_eq!(r["planner"], format!("mcts:{v}:20"));
        assert_ne!(r["outcome"], "aborted", "{v}: {}", r["reason"]);
        assert!(r["violations"]["zipper"].is_u64());
    }
}
