//! The Rust SDK's example planner (`client-sdk/sdk/examples/keep_lane.rs`) plans an episode
//! against a real `rulesim serve` process over shared memory: the example's own code, compiled
//! here as a module, attaches from a thread of this test with the test's iceoryx2 prefix.

use std::time::Duration;

use rulesim_client::ClientOptions;
use rulesim_e2e::Ipc;
use rulesim_schemas::wire::{AgentState, Snapshot};

#[path = "../../client-sdk/sdk/examples/keep_lane.rs"]
#[allow(dead_code)] // its `main` is the command line's
mod keep_lane;

const ZIPPER: &str = "scenarios/hand/hand_03_zipper.toml";
const T: Duration = Duration::from_secs(60);

#[test]
fn the_sdk_example_measures_the_gap_ahead_in_its_own_corridor_only() {
    let mut s = Snapshot::default();
    s.ego = AgentState {
        corridor: 1,
        s: 100.0,
        length: 4.0,
        ..AgentState::default()
    };
    let car = |corridor, at| AgentState {
        corridor,
        s: at,
        length: 5.0,
        ..AgentState::default()
    };
    s.others[0] = car(1, 90.0); // behind
    s.others[1] = car(0, 104.0); // ahead, other corridor
    s.others[2] = car(1, 120.0); // ahead: 20 - 4.5 = 15.5 m
    s.others[3] = car(1, 108.0); // nearest ahead: 8 - 4.5 = 3.5 m
    s.n_others = 3;
    assert_eq!(keep_lane::gap_ahead(&s), Some(15.5));
    s.n_others = 4;
    assert_eq!(keep_lane::gap_ahead(&s), Some(3.5));
    s.n_others = 2;
    assert_eq!(keep_lane::gap_ahead(&s), None);
}

#[test]
fn the_sdk_example_plans_an_episode_over_ipc() {
    let ipc = Ipc::new("sdk_example");
    let inst = "example";
    let mut server = ipc.serve(inst, &[]);
    let mut opts = ClientOptions::new(inst);
    opts.prefix = Some(ipc.prefix.clone());
    opts.attach_timeout = T;
    let planner = std::thread::spawn(move || keep_lane::plan(&opts, 1));
    let r = ipc.episode(
        "episode",
        inst,
        &["--scenario", ZIPPER, "--attach-timeout-ms", "30000"],
    );
    let summary = planner
        .join()
        .expect("the planner thread")
        .expect("the example plans");
    assert_eq!(r["planner"], "keep-lane-example", "{r}");
    assert_ne!(r["outcome"], "aborted", "{r}");
    assert_eq!(summary.episodes, 1);
    assert_eq!(Some(summary.steps), r["steps"].as_u64(), "{r}");
    ipc.shutdown(inst, &mut server);
}
