//! Python's wire mirror (`client-sdk/python/rulesim_client`: `wire.py`, `bincode.py`,
//! `control.py`, `jobs.py`) checked against Rust for every wire type, not only the fixed
//! layouts (`python_layouts_match_rust` in `ipc.rs`): this test writes one value of every type
//! with every field set (each field its own value, every `Option` present, every enum at a
//! variant other than its first where it has one), as its serde JSON and its wire bytes;
//! `client-sdk/python/wire_samples.py` decodes the messages a client reads with the package's
//! decoders and encodes those it writes with its encoders; both must be Rust's, value for value
//! and byte for byte.

use std::collections::BTreeMap;
use std::mem::{offset_of, size_of};

use rulesim_schemas::result::EvaluatorData;
use rulesim_schemas::wire::{
    self, Action, AgentHeader, AgentState, ControlEnvelope, ControlReply, ControlReplyEnvelope,
    ControlRequest, EpisodeEnd, EpisodeHeader, EpisodeRequest, JobInfo, JobState, JobSubmission,
    STATUS_ENDED, ServerStatus, SessionAck, SessionMsg, Snapshot, WIRE_SCHEMA_VERSION, WaitMode,
};
use rulesim_schemas::{
    BehaviorSpec, EgoAction, EgoLaneChange, EpisodeResult, IdmLeader, LaneChangeGaps,
    LaneChangeTargets, LaneEndRule, MacroAction, Outcome, Tracking, ViolationEvent,
};
use serde_json::{Value, json};

/// A behaviour with every field set, each to its own value.
fn behavior() -> BehaviorSpec {
    BehaviorSpec {
        v0: Some(13.5),
        a_max: Some(1.25),
        headway: Some(1.5),
        b_comf: Some(1.75),
        s0: Some(2.25),
        delta: Some(4.5),
        politeness: Some(0.375),
        b_safe: Some(3.5),
        a_thr: Some(0.125),
        min_rear_gap: Some(2.75),
        min_front_gap: Some(3.25),
        time_gap: Some(0.625),
        accel_noise_std: Some(0.0625),
        lane_change_gaps: Some(LaneChangeGaps::Centre),
        cut_in_check: Some(true),
        lane_end: Some(LaneEndRule::Bumper),
        lane_end_stop_m: Some(6.5),
        lane_end_brake_within_m: Some(40.5),
        ego_lane_change: Some(EgoLaneChange::Revert),
        idm_leader: Some(IdmLeader::Overlap),
        lane_change_targets: Some(LaneChangeTargets::Longer),
        lane_change_min_remaining_m: Some(12.5),
        tracking: Some(Tracking::Pursuit),
        tracking_gain: Some(0.875),
    }
}

fn agent(id: u32) -> AgentState {
    let f = f64::from(id);
    AgentState {
        id,
        lane: id + 1,
        corridor: id + 2,
        flags: wire::FLAG_CHANGING,
        x: f + 0.5,
        y: f - 0.25,
        theta: 0.125,
        v: f + 7.0,
        accel: -1.5,
        steer: 0.0625,
        length: 4.5,
        width: 1.75,
        s: f * 3.0,
        d: -0.375,
    }
}

fn snapshot() -> Snapshot {
    let mut s = Snapshot {
        n_others: 3,
        episode_id: 1 << 40,
        tick: 300,
        planner_seed: u64::MAX - 5,
        state_digest: 0xdead_beef_0bad_f00d,
        sim_time_s: 60.2,
        min_front_gap_m: 3.5,
        status: STATUS_ENDED,
        others_exited: 4,
        n_others_total: 9,
        n_rules: 2,
        ego: agent(7),
        ..Snapshot::default()
    };
    s.violations[0] = 2;
    s.violations[1] = 70_000;
    for (k, a) in s.others.iter_mut().take(3).enumerate() {
        *a = agent(10 + k as u32);
    }
    s
}

fn agent_json(a: &AgentState) -> Value {
    json!({
        "id": a.id, "lane": a.lane, "corridor": a.corridor, "flags": a.flags, "x": a.x,
        "y": a.y, "theta": a.theta, "v": a.v, "accel": a.accel, "steer": a.steer,
        "length": a.length, "width": a.width, "s": a.s, "d": a.d,
    })
}

/// A snapshot's fields as JSON (the fixed-size types have no serde form).
fn snapshot_json(s: &Snapshot) -> Value {
    json!({
        "schema_version": s.schema_version, "n_others": s.n_others, "episode_id": s.episode_id,
        "tick": s.tick, "planner_seed": s.planner_seed, "state_digest": s.state_digest,
        "sim_time_s": s.sim_time_s, "min_front_gap_m": s.min_front_gap_m, "status": s.status,
        "others_exited": s.others_exited, "n_others_total": s.n_others_total,
        "n_rules": s.n_rules, "violations": s.violations.to_vec(), "ego": agent_json(&s.ego),
        "others": s.others.iter().map(agent_json).collect::<Vec<_>>(),
    })
}

/// An action's bytes in its C layout (every byte a field's: the layout has no padding).
fn action_bytes(a: &Action) -> Vec<u8> {
    let mut b = vec![0u8; size_of::<Action>()];
    let mut put = |at: usize, bytes: &[u8]| b[at..at + bytes.len()].copy_from_slice(bytes);
    put(
        offset_of!(Action, schema_version),
        &a.schema_version.to_le_bytes(),
    );
    put(offset_of!(Action, kind), &a.kind.to_le_bytes());
    put(offset_of!(Action, episode_id), &a.episode_id.to_le_bytes());
    put(offset_of!(Action, tick), &a.tick.to_le_bytes());
    put(
        offset_of!(Action, macro_action),
        &a.macro_action.to_le_bytes(),
    );
    put(offset_of!(Action, reason_len), &a.reason_len.to_le_bytes());
    put(offset_of!(Action, accel), &a.accel.to_le_bytes());
    put(offset_of!(Action, steer), &a.steer.to_le_bytes());
    put(offset_of!(Action, reason), &a.reason);
    b
}

fn result() -> EpisodeResult {
    EpisodeResult {
        scenario: "hand_03_zipper".into(),
        ego: 4,
        seed: 1 << 33,
        planner: "mcts:sa-lex:300".into(),
        outcome: Outcome::OffRoad,
        reason: Some("left the road".into()),
        steps: 151,
        sim_time_s: 30.2,
        collided: false,
        reached_goal: true,
        final_digest: "0123456789abcdef".into(),
        recording: Some("out/x.rsrec".into()),
        evaluators: EvaluatorData {
            collision: Some((9, 140)),
            off_road_tick: Some(150),
            goal_tick: Some(120),
            others_collisions: vec![(12, 1, 5), (99, 2, 3)],
            min_front_gap_m: Some(1.5),
            others_exited: 6,
        },
        rule_set: Some("merge".into()),
        violations: BTreeMap::from([("safe_distance".into(), 3), ("zipper".into(), 1)]),
        violation_first_tick: BTreeMap::from([
            ("safe_distance".into(), Some(0)),
            ("zipper".into(), None),
        ]),
        violation_events: vec![ViolationEvent {
            rule: "zipper".into(),
            tick: 88,
            agents: vec![3, 11],
            at_end: true,
        }],
        planning_ms_mean: Some(12.5),
        planning_ms_max: Some(40.25),
        iterations_per_s: Some(24_000.0),
    }
}

fn job() -> JobInfo {
    JobInfo {
        id: 12,
        state: JobState::Running,
        grid: "grids/paper.toml".into(),
        folder: "data/jobs/000012".into(),
        episodes: 540,
        done: 77,
        failed: 2,
        rate_per_min: Some(3.5),
        eta_s: Some(7800.0),
        results: "data/jobs/000012/out/results.csv".into(),
        report: Some("data/jobs/000012/out/report.md".into()),
        error: Some("a reason".into()),
    }
}

/// One value of every wire type: its name, its serde JSON (for the fixed-size types their
/// fields) and its wire bytes.
fn samples() -> Vec<(&'static str, Value, Vec<u8>)> {
    let mut out = Vec::new();
    let mut bincode = |t: &'static str, v: Value, b: Vec<u8>| out.push((t, v, b));
    let header = EpisodeHeader {
        schema_version: WIRE_SCHEMA_VERSION,
        episode_id: 300,
        scenario_name: "zipper".into(),
        scenario_path: "scenarios/hand/hand_03_zipper.toml (ego 2)".into(),
        scenario_text: "ego = 2\nname = \"zipper\"\n".into(),
        map_path: "scenarios/maps/merge.toml".into(),
        map_text: "format = \"rulesim-map\"\n".into(),
        ego: 2,
        seed: 1 << 35,
        step_ms: 200,
        substeps: 2,
        max_ticks: 151,
        step_timeout_ms: 70_000,
        wait_mode: WaitMode::Event,
        agents: vec![
            AgentHeader {
                id: 2,
                length: 4.5,
                width: 1.75,
                entry_tick: 0,
                behavior: behavior(),
            },
            AgentHeader {
                id: 300,
                length: 5.25,
                width: 2.0,
                entry_tick: 260,
                behavior: BehaviorSpec::default(),
            },
        ],
        rules_text: "[[rules]]\nname = \"zipper\"\n".into(),
    };
    let end = EpisodeEnd {
        episode_id: 300,
        outcome: Outcome::Timeout,
        reason: Some("planner gave up: x".into()),
        steps: 151,
        final_digest: u64::MAX - 1,
        final_snapshot: snapshot().to_le_bytes(),
    };
    for m in [
        SessionMsg::Header(header),
        SessionMsg::End(end),
        SessionMsg::End(EpisodeEnd {
            final_snapshot: Vec::new(),
            reason: None,
            outcome: Outcome::Aborted,
            episode_id: 1,
            steps: 0,
            final_digest: 0,
        }),
        SessionMsg::Shutdown,
    ] {
        bincode("SessionMsg", json!(m), wire::encode(&m));
    }
    for ack in [
        SessionAck {
            schema_version: WIRE_SCHEMA_VERSION,
            planner: "mcts:sa:300".into(),
            error: String::new(),
            search_iterations: Some(300),
        },
        SessionAck {
            schema_version: WIRE_SCHEMA_VERSION,
            planner: "gym".into(),
            error: "another wire version".into(),
            search_iterations: None,
        },
    ] {
        bincode("SessionAck", json!(ack), wire::encode(&ack));
    }
    let request = EpisodeRequest {
        scenario: "/abs/scenarios/hand/hand_03_zipper.toml".into(),
        seed: 1 << 50,
        ego: Some(3),
        time_limit_s: Some(12.5),
        step_timeout_ms: Some(70_000),
        attach_timeout_ms: Some(300),
        record: Some("out/r.rsrec".into()),
        rules: Some("/abs/rules.toml".into()),
        no_rules: true,
        behavior: Some("{ cut_in_check = true }".into()),
    };
    let requests = [
        ControlRequest::StartEpisode(request),
        ControlRequest::Status,
        ControlRequest::Shutdown,
        ControlRequest::Cancel,
        ControlRequest::SubmitJob(JobSubmission {
            grid: "grids/paper.toml".into(),
            cwd: "/home/u".into(),
            sets: vec!["monitor=edge".into(), "horizon=10".into()],
            variants: vec!["v.toml".into()],
            threads: 3,
            shard: Some("1/4".into()),
        }),
        ControlRequest::ListJobs,
        ControlRequest::JobStatus(1 << 20),
        ControlRequest::CancelJob(251),
    ];
    for (i, request) in requests.into_iter().enumerate() {
        // every varint width of the id
        let request_id = [7, 250, 251, 65_536, u64::MAX][i % 5];
        let e = ControlEnvelope {
            request_id,
            request,
        };
        bincode("ControlEnvelope", json!(e), wire::encode(&e));
    }
    let replies = [
        ControlReply::Episode(result()),
        ControlReply::Refused("scenarios/x.toml:3:1: no".into()),
        ControlReply::Status(ServerStatus {
            schema_version: WIRE_SCHEMA_VERSION,
            instance: "a".into(),
            pid: 4242,
            planner_attached: true,
            episodes_served: 1 << 33,
            running: Some((9, 140)),
        }),
        ControlReply::ShuttingDown,
        ControlReply::Cancelled(1 << 17),
        ControlReply::Job(job()),
        ControlReply::Jobs(vec![
            job(),
            JobInfo {
                state: JobState::Failed,
                rate_per_min: None,
                eta_s: None,
                report: None,
                error: None,
                ..job()
            },
        ]),
    ];
    for (i, reply) in replies.into_iter().enumerate() {
        let e = ControlReplyEnvelope {
            request_id: [3, 251, u64::MAX][i % 3],
            reply,
        };
        bincode("ControlReplyEnvelope", json!(e), wire::encode(&e));
    }
    let s = snapshot();
    bincode("Snapshot", snapshot_json(&s), s.to_le_bytes());
    for a in [
        Action::new(1 << 40, 17, EgoAction::Macro(MacroAction::ChangeRight)),
        Action::new(
            2,
            18,
            EgoAction::Raw {
                accel: -2.5,
                steer: 0.0625,
            },
        ),
        Action::give_up(3, 19, "the script ran out at tick 19: é"),
    ] {
        let v = json!({
            "kind": a.kind, "episode_id": a.episode_id, "tick": a.tick,
            "macro_action": a.macro_action, "accel": a.accel, "steer": a.steer,
            "reason": a.reason_text(),
        });
        bincode("Action", v, action_bytes(&a));
    }
    out
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn python_decodes_and_encodes_one_value_of_every_wire_type() {
    let samples = samples();
    let dir = rulesim_e2e::scratch("python_wire");
    let file = dir.join("samples.json");
    let doc: Vec<Value> = samples
        .iter()
        .map(|(t, v, b)| json!({"type": t, "value": v, "bytes": hex(b)}))
        .collect();
    std::fs::write(&file, serde_json::to_string(&doc).unwrap()).unwrap();
    let py = rulesim_e2e::python();
    let o = std::process::Command::new(&py)
        .arg("client-sdk/python/wire_samples.py")
        .arg(&file)
        .current_dir(rulesim_e2e::root())
        .output()
        .expect("python runs");
    assert!(o.status.success(), "{}", rulesim_e2e::stderr(&o));
    let got: Vec<Value> = serde_json::from_str(rulesim_e2e::stdout(&o).trim()).unwrap();
    assert_eq!(got.len(), samples.len());
    let mut kinds = std::collections::BTreeSet::new();
    for ((t, v, b), g) in samples.iter().zip(&got) {
        assert_eq!(g["type"], *t);
        kinds.insert(*t);
        match (&g["decoded"], &g["encoded"]) {
            (Value::Null, Value::String(bytes)) => {
                assert_eq!(*bytes, hex(b), "{t}: Python's bytes for {v}")
            }
            (decoded, Value::Null) => assert_eq!(decoded, v, "{t}: Python read {}", hex(b)),
            _ => panic!("{t}: {g}"),
        }
    }
    // every message type of the wire, both directions of each service
    assert_eq!(
        kinds.into_iter().collect::<Vec<_>>(),
        [
            "Action",
            "ControlEnvelope",
            "ControlReplyEnvelope",
            "SessionAck",
            "SessionMsg",
            "Snapshot"
        ]
    );
}
