//! The server and its planners over real processes and real shared memory: every test has its
//! own instance names and iceoryx2 prefix, waits only with timeouts, and kills what it started.
// waits for real processes with timeouts
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::time::Duration;

use rulesim_e2e::Ipc;
use rulesim_schemas::recording::Recording;

const ZIPPER: &str = "scenarios/hand/hand_03_zipper.toml";
const T: Duration = Duration::from_secs(60);

fn lines_json(s: &str) -> Vec<serde_json::Value> {
    s.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .map(rulesim_e2e::without_timing)
        .collect()
}

#[test]
fn run_over_ipc_prints_the_in_process_results_and_recordings_replay() {
    let ipc = Ipc::new("ipc_digests");
    for planner in ["idm", "constant"] {
        let over = ipc.run(
            "run-ipc",
            &[
                "run",
                "--scenario",
                "scenarios/hand",
                "--planner",
                planner,
                "--json",
            ],
            T,
        );
        assert!(over.status.success(), "{}", over.stderr);
        let local = ipc.run(
            "run-local",
            &[
                "run",
                "--in-process",
                "--scenario",
                "scenarios/hand",
                "--planner",
                planner,
                "--json",
            ],
            T,
        );
        assert!(local.status.success(), "{}", local.stderr);
        let (a, b) = (lines_json(&over.stdout), lines_json(&local.stdout));
        assert!(a.len() >= 10);
        // the whole JSON, digests included, is the same
        assert_eq!(a, b, "{planner}");
    }
    // a recording written by the server replays
    let rec = ipc.dir.join("zipper.rsrec");
    let r = ipc
        .run(
            "run-rec",
            &[
                "run",
                "--scenario",
                ZIPPER,
                "--record",
                rec.to_str().unwrap(),
                "--json",
            ],
            T,
        )
        .result();
    assert_eq!(r["recording"], rec.to_str().unwrap());
    let rep = ipc
        .run("replay", &["replay", rec.to_str().unwrap(), "--json"], T)
        .result();
    assert_eq!(rep["final_digest"], r["final_digest"]);
    assert_eq!(rep["ticks"], r["steps"]);
    // bad input in the default mode: the same one-line error, nothing spawned
    let o = ipc.run("bad", &["run", "--scenario", "does/not/exist.toml"], T);
    assert!(!o.status.success());
    assert!(
        o.stderr.contains("cannot read does/not/exist.toml"),
        "{}",
        o.stderr
    );
    assert_eq!(o.stderr.trim().lines().count(), 1, "{}", o.stderr);
}

#[test]
fn a_server_started_by_hand_serves_planners_swapped_between_episodes() {
    let ipc = Ipc::new("ipc_swap");
    let inst = "swap";
    let mut server = ipc.serve(inst, &[]);
    // no planner yet: a clear refusal, not a hang
    let o = ipc.run(
        "no-planner",
        &[
            "episode",
            "--instance",
            inst,
            "--scenario",
            ZIPPER,
            "--attach-timeout-ms",
            "300",
            "--json",
        ],
        T,
    );
    assert!(!o.status.success());
    assert!(o.stderr.contains("no planner attached"), "{}", o.stderr);

    let expect_idm = ipc.in_process(ZIPPER, "idm");
    let expect_const = ipc.in_process(ZIPPER, "constant");
    let mut p1 = ipc.plan("plan-idm", inst, &["--planner", "idm", "--episodes", "1"]);
    let r = ipc.episode("ep1", inst, &["--scenario", ZIPPER]);
    assert_eq!(r, expect_idm);
    assert!(p1.expect_exit(Duration::from_secs(10)).success());

    let mut p2 = ipc.plan("plan-const", inst, &["--planner", "constant"]);
    let r = ipc.episode("ep2", inst, &["--scenario", ZIPPER]);
    assert_eq!(r, expect_const);
    let st = ipc
        .run("status", &["status", "--instance", inst, "--json"], T)
        .result();
    assert_eq!(st["episodes_served"], 2);
    assert_eq!(st["planner_attached"], true);

    // a second server on the same instance is refused
    let o = ipc.run("dup", &["serve", "--instance", inst], T);
    assert!(!o.status.success());
    assert!(o.stderr.contains("already running"), "{}", o.stderr);

    ipc.shutdown(inst, &mut server);
    // the planner is told and exits cleanly
    assert!(p2.expect_exit(Duration::from_secs(10)).success());
}

#[test]
fn a_killed_planner_aborts_the_episode_keeps_the_recording_and_the_next_one_succeeds() {
    let ipc = Ipc::new("ipc_kill");
    let inst = "kill";
    let mut server = ipc.serve(inst, &["--step-timeout-ms", "30000"]);
    let mut p = ipc.plan(
        "plan-stall",
        inst,
        &["--planner", "idm", "--fault", "stall@20:600000"],
    );
    let rec = ipc.dir.join("aborted.rsrec");
    let mut ep = ipc.spawn(
        "ep-kill",
        &[
            "episode",
            "--instance",
            inst,
            "--scenario",
            ZIPPER,
            "--record",
            rec.to_str().unwrap(),
            "--json",
        ],
    );
    p.wait_for_stderr("fault Stall", T);
    p.kill();
    assert!(ep.expect_exit(T).success(), "{}", ep.stderr());
    let r: serde_json::Value = serde_json::from_str(ep.stdout().trim()).unwrap();
    assert_eq!(r["outcome"], "aborted");
    let reason = r["reason"].as_str().unwrap();
    assert!(reason.contains("planner process vanished"), "{reason}");
    assert!(reason.contains("at tick 20"), "{reason}");
    assert_eq!(r["steps"], 20);
    // the recording up to that tick is kept and replays
    let back = Recording::decode(&std::fs::read(&rec).unwrap()).unwrap();
    assert_eq!(back.ticks.len(), 20);
    assert_eq!(
        back.end.as_ref().map(|e| e.outcome),
        Some(rulesim_schemas::Outcome::Aborted)
    );
    let rep = ipc
        .run("replay", &["replay", rec.to_str().unwrap(), "--json"], T)
        .result();
    assert_eq!(rep["ticks"], 20);

    // a new planner attaches to the same server and the next episode succeeds
    let _p2 = ipc.plan("plan-new", inst, &["--planner", "idm"]);
    let r = ipc.episode("ep-next", inst, &["--scenario", ZIPPER]);
    assert_eq!(r, ipc.in_process(ZIPPER, "idm"));

    // a control client that vanishes mid-request does not block the server
    drop(_p2);
    let p3 = ipc.plan(
        "plan-slow",
        inst,
        &["--planner", "idm", "--fault", "stall@5:1500"],
    );
    let mut gone = ipc.spawn(
        "ep-gone",
        &["episode", "--instance", inst, "--scenario", ZIPPER],
    );
    let start = std::time::Instant::now();
    while !p3.stderr().contains("fault Stall") {
        assert!(
            start.elapsed() < T,
            "no stall: planner {} / client {} / server {}",
            p3.stderr(),
            gone.stderr(),
            server.stderr()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    gone.kill();
    // the server finishes that episode, then serves this one
    let r = ipc.episode("ep-after", inst, &["--scenario", ZIPPER]);
    assert_eq!(r["outcome"], "timeout", "{r}");
    let st = ipc
        .run("status", &["status", "--instance", inst, "--json"], T)
        .result();
    assert_eq!(st["episodes_served"], 4, "{}", server.stderr());
    ipc.shutdown(inst, &mut server);
}

#[test]
fn invalid_actions_wrong_ticks_and_stalls_abort_with_the_reason() {
    let ipc = Ipc::new("ipc_faults");
    let inst = "faults";
    let mut server = ipc.serve(inst, &["--step-timeout-ms", "300"]);
    let expect = ipc.in_process(ZIPPER, "idm");
    let cases = [
        ("nan@5", "invalid action: raw accel NaN", 5),
        ("unknown@6", "invalid action: unknown macro primitive 99", 6),
        ("wrong-tick@7", "planner answered for tick 6 at tick 7", 7),
        ("wrong-episode@8", "planner answered for episode", 8),
        (
            "stall@9:1200",
            "planner timed out after 300 ms at tick 9",
            9,
        ),
    ];
    for (i, (fault, reason, tick)) in cases.iter().enumerate() {
        let mut p = ipc.plan(
            &format!("plan-{i}"),
            inst,
            &["--planner", "idm", "--episodes", "2", "--fault", fault],
        );
        let r = ipc.episode(&format!("ep-{i}"), inst, &["--scenario", ZIPPER]);
        assert_eq!(r["outcome"], "aborted", "{fault}: {r}");
        let got = r["reason"].as_str().unwrap();
        assert!(got.contains(reason), "{fault}: {got}");
        assert_eq!(r["steps"], *tick, "{fault}");
        // the same planner process, fault spent, plays the next episode normally
        let r = ipc.episode(&format!("ep-{i}-next"), inst, &["--scenario", ZIPPER]);
        assert_eq!(r, expect, "{fault}");
        assert!(p.expect_exit(Duration::from_secs(20)).success(), "{fault}");
    }
    ipc.shutdown(inst, &mut server);
}

/// `mobil` and `script:` run as planner processes too (on their own copy of the world), with
/// the in-process digests; a script that runs out gives up over the wire with its reason, and
/// the same planner process plays the next episode.
#[test]
fn mobil_and_scripts_run_over_ipc_and_a_planner_gives_up_with_its_reason() {
    let ipc = Ipc::new("ipc_give_up");
    let inst = "giveup";
    let mut server = ipc.serve(inst, &[]);
    let waiting = "scenarios/scripted/zipper_waiting.toml";
    let script = "script:scenarios/scripted/cut_off.txt";
    for planner in ["mobil", script] {
        let mut p = ipc.plan("plan", inst, &["--planner", planner, "--episodes", "1"]);
        let r = ipc.episode("ep", inst, &["--scenario", waiting]);
        assert_eq!(r, ipc.in_process(waiting, planner), "{planner}");
        assert!(p.expect_exit(T).success(), "{planner}: {}", p.stderr());
    }
    let short = ipc.dir.join("short.txt");
    std::fs::write(&short, "keep_0 x10\n").unwrap();
    let short_planner = format!("script:{}", short.display());
    let mut p = ipc.plan(
        "plan-short",
        inst,
        &["--planner", &short_planner, "--episodes", "2"],
    );
    for k in 0..2 {
        let r = ipc.episode(&format!("short-{k}"), inst, &["--scenario", waiting]);
        assert_eq!(r["outcome"], "aborted", "{r}");
        assert_eq!(r["steps"], 10, "{r}");
        let reason = r["reason"].as_str().unwrap();
        assert!(
            reason.ends_with("planner gave up: the script has 10 actions and ran out at tick 10"),
            "{reason}"
        );
    }
    assert!(p.expect_exit(T).success(), "{}", p.stderr());
    ipc.shutdown(inst, &mut server);
}

/// A Python planner whose `act` raises ends that episode `aborted` with the Python error in the
/// reason, and plays the next episode normally.
#[test]
fn a_python_planner_that_raises_gives_up_the_episode_and_goes_on() {
    let ipc = Ipc::new("py_raise");
    let py = rulesim_e2e::python();
    let inst = "pyraise";
    let mut server = ipc.serve(inst, &[]);
    let script = ipc.dir.join("raising.py");
    std::fs::write(
        &script,
        format!(
            "import sys\nsys.path.insert(0, {:?})\nfrom rulesim_client import Attachment, wire\n\nclass P:\n    name = 'idm'\n    episodes = 0\n    def act(self, s):\n        if self.episodes == 0 and s.tick == 7:\n            self.episodes += 1\n            raise ValueError('no idea at tick 7')\n        return wire.macro(s, wire.GAP_KEEPING)\n\nn = Attachment({inst:?}).run(P(), max_episodes=2)\nprint(f'{{n}} episodes', file=sys.stderr)\n",
            rulesim_e2e::root().join("client-sdk/python").display().to_string()
        ),
    )
    .unwrap();
    let mut p = ipc.spawn_program("py", &py, &[script.to_str().unwrap()]);
    let r = ipc.episode(
        "ep1",
        inst,
        &["--scenario", ZIPPER, "--attach-timeout-ms", "30000"],
    );
    assert_eq!(r["outcome"], "aborted", "{r}");
    assert_eq!(r["steps"], 7, "{r}");
    assert!(
        r["reason"]
            .as_str()
            .unwrap()
            .ends_with("planner gave up: ValueError: no idea at tick 7"),
        "{r}"
    );
    let r = ipc.episode("ep2", inst, &["--scenario", ZIPPER]);
    assert_eq!(r, ipc.in_process(ZIPPER, "idm"));
    let st = p.expect_exit(T);
    assert!(st.success(), "{}", p.stderr());
    assert!(p.stderr().contains("2 episodes"), "{}", p.stderr());
    ipc.shutdown(inst, &mut server);
}

/// While an episode runs, `status` answers with its tick and `rulesim episode --cancel` ends it
/// `aborted` with the reason `cancelled`; the recording up to then is kept and replays, and the
/// server serves the next episode. With no episode running, a cancel is refused.
#[test]
fn a_running_episode_answers_status_and_can_be_cancelled() {
    let ipc = Ipc::new("ipc_cancel");
    let inst = "cancel";
    let mut server = ipc.serve(inst, &[]);
    let o = ipc.run(
        "cancel-idle",
        &["episode", "--instance", inst, "--cancel"],
        T,
    );
    assert!(!o.status.success());
    assert!(
        o.stderr
            .contains("no episode is running: nothing to cancel"),
        "{}",
        o.stderr
    );
    // a slow planner: MCTS with a large budget takes long per step (1000 iterations: a few
    // tenths of a second per step, so the status sees tick 2 soon also on a busy machine, and
    // the episode's 150 steps outlast the cancel)
    let _p = ipc.plan(
        "plan-slow",
        inst,
        &["--planner", "mcts", "--iterations", "1000"],
    );
    let rec = ipc.dir.join("cancelled.rec");
    let mut ep = ipc.spawn(
        "ep-long",
        &[
            "episode",
            "--instance",
            inst,
            "--scenario",
            ZIPPER,
            "--record",
            rec.to_str().unwrap(),
            "--json",
        ],
    );
    // status reports the running episode and its tick
    let mut seen = None;
    for _ in 0..1200 {
        let st = ipc
            .run("status", &["status", "--instance", inst, "--json"], T)
            .json();
        if let Some(tick) = st["running"]["tick"].as_u64()
            && tick >= 2
        {
            seen = Some(tick);
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let tick = seen.expect("status never showed the running episode past tick 2");
    let o = ipc.run("cancel", &["episode", "--instance", inst, "--cancel"], T);
    assert!(o.status.success(), "{}", o.stderr);
    assert!(o.stdout.starts_with("cancelling episode "), "{}", o.stdout);
    assert!(ep.expect_exit(T).success(), "{}", ep.stderr());
    let r: serde_json::Value = serde_json::from_str(ep.stdout().trim()).unwrap();
    assert_eq!(r["outcome"], "aborted", "{r}");
    assert_eq!(r["reason"], "cancelled", "{r}");
    let steps = r["steps"].as_u64().unwrap();
    assert!(
        steps >= tick && steps < 150,
        "cancelled at step {steps}, status saw {tick}"
    );
    let back = Recording::decode(&std::fs::read(&rec).unwrap()).unwrap();
    assert_eq!(back.ticks.len() as u64, steps);
    let rep = ipc
        .run("replay", &["replay", rec.to_str().unwrap(), "--json"], T)
        .result();
    assert_eq!(rep["ticks"], steps);
    ipc.shutdown(inst, &mut server);
}

/// The server writes only inside its `--data-dir`: a recording path outside it is refused before
/// the episode runs, and no folder is created for it.
#[test]
fn recordings_outside_the_data_directory_are_refused() {
    let ipc = Ipc::new("ipc_datadir");
    let inst = "datadir";
    let data = ipc.dir.join("data");
    std::fs::create_dir_all(&data).unwrap();
    let mut server = ipc.serve(inst, &["--data-dir", data.to_str().unwrap()]);
    let _p = ipc.plan("plan", inst, &["--planner", "idm"]);
    let outside = ipc.dir.join("outside/deep/x.rsrec");
    let o = ipc.run(
        "ep-out",
        &[
            "episode",
            "--instance",
            inst,
            "--scenario",
            ZIPPER,
            "--record",
            outside.to_str().unwrap(),
        ],
        T,
    );
    assert!(!o.status.success());
    assert!(
        o.stderr.contains("is outside the server's data directory"),
        "{}",
        o.stderr
    );
    assert!(
        !ipc.dir.join("outside").exists(),
        "a folder was created outside"
    );
    let inside = data.join("new/x.rsrec");
    let r = ipc.episode(
        "ep-in",
        inst,
        &["--scenario", ZIPPER, "--record", inside.to_str().unwrap()],
    );
    assert_ne!(r["outcome"], "aborted", "{r}");
    assert!(inside.exists());
    ipc.shutdown(inst, &mut server);
}

#[test]
fn two_servers_run_side_by_side_without_interfering() {
    let ipc = Ipc::new("ipc_two");
    let mut a = ipc.serve("left", &[]);
    let mut b = ipc.serve("right", &["--wait", "event"]);
    let _pa = ipc.plan("plan-left", "left", &["--planner", "idm"]);
    let _pb = ipc.plan("plan-right", "right", &["--planner", "constant"]);
    let mut ea = ipc.spawn(
        "ep-left",
        &[
            "episode",
            "--instance",
            "left",
            "--scenario",
            "scenarios/hand/hand_01_single_merge.toml",
            "--json",
        ],
    );
    let mut eb = ipc.spawn(
        "ep-right",
        &[
            "episode",
            "--instance",
            "right",
            "--scenario",
            "scenarios/hand/hand_01_single_merge.toml",
            "--json",
        ],
    );
    assert!(ea.expect_exit(T).success(), "{}", ea.stderr());
    assert!(eb.expect_exit(T).success(), "{}", eb.stderr());
    let ra = rulesim_e2e::without_timing(serde_json::from_str(ea.stdout().trim()).unwrap());
    let rb = rulesim_e2e::without_timing(serde_json::from_str(eb.stdout().trim()).unwrap());
    assert_eq!(
        ra,
        ipc.in_process("scenarios/hand/hand_01_single_merge.toml", "idm")
    );
    assert_eq!(
        rb,
        ipc.in_process("scenarios/hand/hand_01_single_merge.toml", "constant")
    );
    ipc.shutdown("left", &mut a);
    // the other one is untouched
    let st = ipc
        .run("status", &["status", "--instance", "right", "--json"], T)
        .result();
    assert_eq!(st["episodes_served"], 1);
    ipc.shutdown("right", &mut b);
}

#[test]
fn server_death_makes_the_planner_exit_with_an_error_and_a_new_server_cleans_up() {
    let ipc = Ipc::new("ipc_death");
    let inst = "death";
    let mut server = ipc.serve(inst, &[]);
    let mut p = ipc.plan(
        "plan",
        inst,
        &["--planner", "idm", "--server-timeout-ms", "500"],
    );
    let r = ipc.episode("ep", inst, &["--scenario", ZIPPER]);
    assert_eq!(r["planner"], "idm");
    server.kill();
    let st = p.expect_exit(Duration::from_secs(20));
    assert!(
        !st.success(),
        "the planner must fail when the server vanishes"
    );
    assert!(p.stderr().contains("vanished"), "{}", p.stderr());

    // a planner started with no server gives up with an error, never hangs
    let o = ipc.run(
        "plan-none",
        &["plan", "--instance", "nobody", "--attach-timeout-ms", "300"],
        T,
    );
    assert!(!o.status.success());
    assert!(o.stderr.contains("no rulesim server"), "{}", o.stderr);

    // a new server on the instance serves again
    let mut server = ipc.serve(inst, &[]);
    let mut p2 = ipc.plan("plan2", inst, &["--planner", "idm"]);
    let r2 = ipc.episode("ep2", inst, &["--scenario", ZIPPER]);
    assert_eq!(r2, r);

    // both killed: nobody cleaned up; the next server removes the stale resources at start
    server.kill();
    p2.kill();
    let mut server = ipc.serve(inst, &[]);
    let _p3 = ipc.plan("plan3", inst, &["--planner", "idm"]);
    let r3 = ipc.episode("ep3", inst, &["--scenario", ZIPPER]);
    assert_eq!(r3, r);
    ipc.shutdown(inst, &mut server);
}

#[test]
fn sigterm_stops_the_server_cleanly_and_releases_the_planner() {
    let ipc = Ipc::new("ipc_sigterm");
    let inst = "term";
    let mut server = ipc.serve(inst, &[]);
    let mut p = ipc.plan("plan", inst, &["--planner", "constant"]);
    let r = ipc.episode("ep", inst, &["--scenario", ZIPPER]);
    assert_eq!(r["planner"], "constant");
    server.terminate();
    let st = server.expect_exit(Duration::from_secs(10));
    assert!(st.success(), "{st:?}: {}", server.stderr());
    assert!(
        p.expect_exit(Duration::from_secs(10)).success(),
        "{}",
        p.stderr()
    );
}

#[test]
fn bench_ipc_prints_its_figures() {
    let ipc = Ipc::new("ipc_bench");
    let r = ipc
        .run("bench", &["bench", "ipc", "--steps", "2000", "--json"], T)
        .result();
    for mode in ["spin", "event", "in_process"] {
        assert!(r[mode]["median_us"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r[mode]["p99_us"].as_f64().unwrap() >= r[mode]["median_us"].as_f64().unwrap());
        assert!(r[mode]["steps_per_s"].as_f64().unwrap() > 0.0, "{r}");
    }
    assert_eq!(r["steps"], 2000);
}

#[test]
fn python_layouts_match_rust() {
    use core::mem::{align_of, offset_of, size_of};
    use rulesim_schemas::wire::{self, Action, AgentState, Snapshot};
    let ipc = Ipc::new("py_layout");
    let py = rulesim_e2e::python();
    let o = ipc.spawn_program("layout", &py, &["client-sdk/python/layout.py"]);
    let mut o = o;
    assert!(o.expect_exit(T).success(), "{}", o.stderr());
    let got: serde_json::Value = serde_json::from_str(o.stdout().trim()).unwrap();
    macro_rules! offsets {
        ($t:ty; $($f:ident),*) => {
            serde_json::json!({ $(stringify!($f): offset_of!($t, $f)),* })
        };
    }
    let want = serde_json::json!({
        wire::AGENT_STATE_TYPE_NAME: {
            "size": size_of::<AgentState>(), "align": align_of::<AgentState>(),
            "offsets": offsets!(AgentState; id, lane, corridor, flags, x, y, theta, v, accel,
                steer, length, width, s, d),
        },
        wire::SNAPSHOT_TYPE_NAME: {
            "size": size_of::<Snapshot>(), "align": align_of::<Snapshot>(),
            "offsets": offsets!(Snapshot; schema_version, n_others, episode_id, tick,
                planner_seed, state_digest, sim_time_s, min_front_gap_m, status, others_exited,
                n_others_total, n_rules, violations, ego, others),
        },
        wire::ACTION_TYPE_NAME: {
            "size": size_of::<Action>(), "align": align_of::<Action>(),
            "offsets": offsets!(Action; schema_version, kind, episode_id, tick, macro_action,
                reason_len, accel, steer, reason),
        },
    });
    assert_eq!(got, want);
}

#[test]
fn the_python_planner_completes_episodes_like_the_rust_one() {
    let ipc = Ipc::new("py_planner");
    let py = rulesim_e2e::python();
    let inst = "py";
    let mut server = ipc.serve(inst, &[]);
    let mut p = ipc.spawn_program(
        "py-planner",
        &py,
        &[
            "client-sdk/python/examples/idm_planner.py",
            "--instance",
            inst,
        ],
    );
    let r = ipc.episode(
        "ep",
        inst,
        &["--scenario", ZIPPER, "--attach-timeout-ms", "30000"],
    );
    assert_eq!(r, ipc.in_process(ZIPPER, "idm"), "{}", p.stderr());
    let r = ipc.episode(
        "ep2",
        inst,
        &["--scenario", "scenarios/hand/hand_01_single_merge.toml"],
    );
    assert_eq!(
        r,
        ipc.in_process("scenarios/hand/hand_01_single_merge.toml", "idm")
    );
    ipc.shutdown(inst, &mut server);
    let st = p.expect_exit(Duration::from_secs(10));
    assert!(st.success(), "{}", p.stderr());
    assert!(p.stderr().contains("2 episodes"), "{}", p.stderr());

    // a vanished server makes the Python planner exit with an error too
    let mut server = ipc.serve(inst, &[]);
    let mut p = ipc.spawn_program(
        "py-planner-2",
        &py,
        &[
            "client-sdk/python/examples/idm_planner.py",
            "--instance",
            inst,
        ],
    );
    let r = ipc.episode(
        "ep3",
        inst,
        &["--scenario", ZIPPER, "--attach-timeout-ms", "30000"],
    );
    assert_eq!(r["planner"], "idm");
    server.kill();
    let st = p.expect_exit(Duration::from_secs(20));
    assert!(!st.success());
    assert!(p.stderr().contains("vanished"), "{}", p.stderr());
}

#[test]
fn a_planner_rides_out_a_server_restart_within_its_timeout() {
    let ipc = Ipc::new("ipc_restart");
    let inst = "restart";
    let mut server = ipc.serve(inst, &[]);
    let mut p = ipc.plan(
        "plan",
        inst,
        &["--planner", "idm", "--server-timeout-ms", "20000"],
    );
    let r = ipc.episode("ep1", inst, &["--scenario", ZIPPER]);
    server.kill();
    // the planner still holds the session and step services: the new server opens them
    let mut server = ipc.serve(inst, &[]);
    let r2 = ipc.episode("ep2", inst, &["--scenario", ZIPPER]);
    assert_eq!(r2, r);
    ipc.shutdown(inst, &mut server);
    assert!(
        p.expect_exit(Duration::from_secs(10)).success(),
        "{}",
        p.stderr()
    );
}

#[test]
fn another_ego_can_be_chosen_and_its_recording_replays() {
    let ipc = Ipc::new("ipc_ego");
    let inst = "ego";
    let mut server = ipc.serve(inst, &[]);
    let _p = ipc.plan("plan", inst, &["--planner", "idm"]);
    let usual = ipc.episode("ep7", inst, &["--scenario", ZIPPER]);
    assert_eq!(usual["ego"], 7);
    let rec = ipc.dir.join("ego1.rsrec");
    let r = ipc.episode(
        "ep1",
        inst,
        &[
            "--scenario",
            ZIPPER,
            "--ego",
            "1",
            "--record",
            rec.to_str().unwrap(),
        ],
    );
    assert_eq!(r["ego"], 1);
    assert_ne!(r["final_digest"], usual["final_digest"]);
    let rep = ipc
        .run("replay", &["replay", rec.to_str().unwrap(), "--json"], T)
        .result();
    assert_eq!(rep["final_digest"], r["final_digest"]);
    // a shorter time limit (the bundled scenario has none: the key is added) also replays
    let rec5 = ipc.dir.join("short.rsrec");
    let r = ipc.episode(
        "ep-short",
        inst,
        &[
            "--scenario",
            ZIPPER,
            "--time-limit-s",
            "5",
            "--record",
            rec5.to_str().unwrap(),
        ],
    );
    assert_eq!(
        (r["outcome"].as_str(), r["steps"].as_u64()),
        (Some("timeout"), Some(25))
    );
    let rep = ipc
        .run("replay5", &["replay", rec5.to_str().unwrap(), "--json"], T)
        .result();
    assert_eq!(rep["final_digest"], r["final_digest"]);
    assert_eq!(rep["outcome"], "timeout");
    // an ego that is not an agent: the scenario's own check, with its position
    let o = ipc.run(
        "ep70",
        &[
            "episode",
            "--instance",
            inst,
            "--scenario",
            ZIPPER,
            "--ego",
            "70",
        ],
        T,
    );
    assert!(!o.status.success());
    assert!(
        o.stderr.contains("(ego 70):7:7") && o.stderr.contains("ego = 70 is not among"),
        "{}",
        o.stderr
    );
    ipc.shutdown(inst, &mut server);
}

#[test]
fn a_server_spawned_by_run_does_not_outlive_its_parent() {
    let ipc = Ipc::new("ipc_orphan");
    let bin = rulesim_e2e::rulesim_bin();
    // a parent that starts the server the way `rulesim run` does, then dies
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "'{}' serve --instance orphan --parent-pid $$ >/dev/null 2>&1 & echo $!",
            bin.display()
        ))
        .env("RULESIM_IOX_PREFIX", &ipc.prefix)
        .current_dir(rulesim_e2e::root())
        .output()
        .unwrap();
    let pid: u32 = String::from_utf8_lossy(&o.stdout).trim().parse().unwrap();
    let gone = |pid: u32| {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map_or(true, |s| s.split_whitespace().nth(2) == Some("Z"))
    };
    let start = std::time::Instant::now();
    while !gone(pid) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "server {pid} outlived its parent"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_control_message_lying_about_its_length_is_refused_and_the_server_carries_on() {
    use rulesim_ipc::services::{self, Access, CONTROL_SLICE_LEN};
    use rulesim_schemas::wire::{self, ControlReply, ControlReplyEnvelope};
    let ipc = Ipc::new("ipc_lying_control");
    let inst = "lying";
    let mut server = ipc.serve(inst, &[]);
    let cfg = rulesim_ipc::config(Some(&ipc.prefix)).unwrap();
    let node = rulesim_ipc::create_node(&cfg, rulesim_ipc::Role::Control, inst).unwrap();
    let service = services::control(&node, inst, Access::Open).unwrap();
    let client = services::slice_client(&service, CONTROL_SLICE_LEN).unwrap();
    // a StartEpisode envelope whose scenario string claims 2^63 - 1 bytes: 11 bytes that used to
    // abort the server ("memory allocation of 9223372036854775807 bytes failed")
    let mut lie = vec![0x05, 0x00, 0xfd];
    lie.extend(((1u64 << 63) - 1).to_le_bytes());
    for bytes in [lie.clone(), lie[..5].to_vec(), vec![0xff; 64]] {
        let pending = services::send_request(&client, &bytes, "raw control").unwrap();
        let start = std::time::Instant::now();
        let reply = loop {
            if let Some(r) = pending.receive().unwrap() {
                break wire::decode::<ControlReplyEnvelope>("control reply", r.payload()).unwrap();
            }
            assert!(start.elapsed() < T, "no reply; server: {}", server.stderr());
            std::thread::sleep(Duration::from_millis(5));
        };
        match reply.reply {
            ControlReply::Refused(why) => assert!(why.contains("undecodable control"), "{why}"),
            other => panic!("{bytes:02x?}: {other:?}"),
        }
    }
    // and it still answers
    let st = ipc
        .run("status-after", &["status", "--instance", inst, "--json"], T)
        .result();
    assert_eq!(st["instance"], inst, "{st}");
    ipc.shutdown(inst, &mut server);
}

/// A 10 MB control request (a scenario path of 10 MB) is refused unread and the server's memory
/// comes back to where it was once the client is gone: nothing of it is kept.
#[test]
fn a_huge_control_request_is_refused_and_leaves_no_memory_behind() {
    use rulesim_schemas::wire::{ControlReply, ControlRequest, EpisodeRequest};
    let ipc = Ipc::new("ipc_huge");
    let inst = "huge";
    let mut server = ipc.serve(inst, &[]);
    let rss = |pid: u32| -> u64 {
        std::fs::read_to_string(format!("/proc/{pid}/status"))
            .unwrap()
            .lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap()
    };
    let before = rss(server.pid());
    let client =
        rulesim_client::ControlClient::connect(inst, Some(&ipc.prefix), Duration::from_secs(10))
            .unwrap();
    for _ in 0..3 {
        let req = ControlRequest::StartEpisode(EpisodeRequest {
            scenario: "x".repeat(10 << 20),
            seed: 0,
            ego: None,
            time_limit_s: None,
            step_timeout_ms: None,
            attach_timeout_ms: None,
            record: None,
            rules: None,
            no_rules: false,
            behavior: None,
        });
        match client.request(&req, T).unwrap() {
            ControlReply::Refused(why) => assert!(
                why.contains("undecodable control message")
                    && why.contains("bytes, at most 65536 for a control message"),
                "{why}"
            ),
            other => panic!("{other:?}"),
        }
    }
    let field = |pid: u32, key: &str| -> u64 {
        std::fs::read_to_string(format!("/proc/{pid}/status"))
            .unwrap()
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    };
    let (after, anon, shmem) = (
        rss(server.pid()),
        field(server.pid(), "RssAnon:"),
        field(server.pid(), "RssShmem:"),
    );
    drop(client);
    let st = ipc
        .run("status-after", &["status", "--instance", inst, "--json"], T)
        .result();
    assert_eq!(st["instance"], inst);
    let (later, later_anon, later_shmem) = (
        rss(server.pid()),
        field(server.pid(), "RssAnon:"),
        field(server.pid(), "RssShmem:"),
    );
    let _ = std::io::Write::write_all(
        &mut std::io::stderr(),
        format!(
            "server RSS {before} kB -> {after} kB (anon {anon}, shmem {shmem}) after three 10 MB requests, {later} kB (anon {later_anon}, shmem {later_shmem}) after the client left\n"
        )
        .as_bytes(),
    );
    assert!(
        later < before + 4 * 1024,
        "server memory grew from {before} kB to {later} kB"
    );
    ipc.shutdown(inst, &mut server);
}

#[test]
fn requests_beyond_the_servers_limits_are_refused_and_it_carries_on() {
    let ipc = Ipc::new("ipc_limits");
    let inst = "limits";
    let mut server = ipc.serve(inst, &["--max-time-limit-s", "60"]);
    let refused = |label: &str, extra: &[&str]| {
        let mut args = vec!["episode", "--instance", inst, "--scenario", ZIPPER];
        args.extend_from_slice(extra);
        let o = ipc.run(label, &args, T);
        assert!(!o.status.success(), "{label}: {}", o.stdout);
        o.stderr
    };
    // the 10^6-second episode, the scenario's own 30 s are fine
    let e = refused("long", &["--time-limit-s", "1000000"]);
    assert!(
        e.contains("an episode of 1000000 s requested")
            && e.contains("at most 60 s (rulesim serve --max-time-limit-s)"),
        "{e}"
    );
    let e = refused("step", &["--step-timeout-ms", "4000000000"]);
    assert!(
        e.contains("step timeout of 4000000000 ms requested, this server allows at most 600000 ms"),
        "{e}"
    );
    let st = ipc
        .run("status-after", &["status", "--instance", inst, "--json"], T)
        .result();
    assert_eq!(st["instance"], inst, "{st}");
    ipc.shutdown(inst, &mut server);
}

/// `rulesim run` over IPC (no prefix set) gives its server and planner a private iceoryx2
/// prefix and removes that prefix's files when both are gone: nothing of the run stays in
/// `/dev/shm` or `/tmp/iceoryx2`.
#[test]
fn a_run_over_ipc_leaves_no_shared_memory_files() {
    let mut cmd = std::process::Command::new(rulesim_e2e::rulesim_bin());
    cmd.args(["run", "--scenario", ZIPPER, "--planner", "idm", "--json"])
        .current_dir(rulesim_e2e::root())
        .env_remove("RULESIM_IOX_PREFIX")
        .env("RULESIM_LOG", "rulesim_eval=debug")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let child = cmd.spawn().expect("rulesim starts");
    // the pair's private prefix: "rsp" + the run's pid in hex + "x0_"
    let prefix = format!("rsp{:x}x", child.id());
    let out = child.wait_with_output().expect("rulesim ends");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["outcome"], "timeout", "{r}");
    // the log says which prefix went and that it had files (iceoryx2's management file)
    let log = String::from_utf8_lossy(&out.stderr);
    let mut plain = String::new();
    let mut esc = false;
    for c in log.chars() {
        match (esc, c) {
            (false, '\u{1b}') => esc = true,
            (true, 'm') => esc = false,
            (false, c) => plain.push(c),
            _ => {}
        }
    }
    let removed = plain
        .lines()
        .find(|l| l.contains("private prefix removed"))
        .unwrap_or_else(|| panic!("no removal logged: {plain}"));
    assert!(removed.contains(&format!("prefix={prefix}0_")), "{removed}");
    let files: u32 = removed
        .rsplit("files=")
        .next()
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("{removed}"));
    assert!(files >= 1, "{removed}");
    let mut left = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2/nodes", "/tmp/iceoryx2/services"] {
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(&prefix) {
                left.push(format!("{dir}/{name}"));
            }
        }
    }
    assert!(left.is_empty(), "left behind: {left:?}");
}
