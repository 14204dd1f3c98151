//! Soak and chaos on one server: many episodes in a row with planner processes that crash
//! (abort) at random ticks, a rogue control client sending garbage between episodes, and
//! assertions that nothing is lost: every normal episode gives the in-process result, every
//! crash aborts only its own episode with the reason, the server answers throughout, its memory
//! stays within a bound, and no shared-memory entry is left behind but iceoryx2's one
//! management file per prefix. Bounded (12 episodes) in `cargo test`; `RULESIM_SOAK_EPISODES=N`
//! for a longer run. (A batch whose processes are killed and resumed is
//! `tests/batch.rs::a_killed_batch_resumes_without_losing_or_repeating_rows`.)

// timeouts for the processes of the test
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::time::{Duration, Instant};

use rulesim_e2e::{Ipc, Proc};
use rulesim_ipc::services::{self, Access, CONTROL_SLICE_LEN};
use rulesim_schemas::wire::{self, ControlReply, ControlReplyEnvelope};

const T: Duration = Duration::from_secs(60);
const SCENARIOS: [&str; 2] = [
    "scenarios/hand/hand_03_zipper.toml",
    "scenarios/hand/hand_01_single_merge.toml",
];

fn rss_kb(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap()
}

#[test]
fn many_episodes_with_crashing_planners_and_garbage_keep_the_server_whole() {
    let episodes: u64 = std::env::var("RULESIM_SOAK_EPISODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(12);
    let ipc = Ipc::new("soak");
    let inst = "soak";
    let mut server: Proc = ipc.spawn("serve", &["serve", "--instance", inst]);
    let st = ipc.run("status0", &["status", "--instance", inst, "--json"], T);
    assert!(st.status.success(), "server did not come up: {}", st.stderr);
    let expect: Vec<serde_json::Value> = SCENARIOS
        .iter()
        .map(|sc| {
            ipc.run(
                "inproc",
                &[
                    "run",
                    "--in-process",
                    "--scenario",
                    sc,
                    "--planner",
                    "idm",
                    "--json",
                ],
                T,
            )
            .result()
        })
        .collect();
    // the rogue client's raw control port
    let cfg = rulesim_ipc::config(Some(&ipc.prefix)).unwrap();
    let node = rulesim_ipc::create_node(&cfg, rulesim_ipc::Role::Control, inst).unwrap();
    let service = services::control(&node, inst, Access::Open).unwrap();
    let rogue = services::slice_client(&service, CONTROL_SLICE_LEN).unwrap();
    let mut x = 0x853c_49e6_748f_ea9bu64;
    let mut rand = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    let mut rss_after_warmup = 0;
    let (mut normal, mut crashed) = (0, 0);
    for k in 0..episodes {
        let sc = (k % 2) as usize;
        let crash_at = (rand() % 3 == 0).then(|| 1 + rand() % 30);
        let mut args = vec![
            "plan".to_string(),
            "--instance".into(),
            inst.into(),
            "--planner".into(),
            "idm".into(),
            "--episodes".into(),
            "1".into(),
        ];
        if let Some(t) = crash_at {
            args.extend(["--fault".into(), format!("abort@{t}")]);
        }
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let mut planner = ipc.spawn(&format!("plan-{k}"), &argv);
        let r = ipc
            .run(
                &format!("ep-{k}"),
                &[
                    "episode",
                    "--instance",
                    inst,
                    "--scenario",
                    SCENARIOS[sc],
                    "--json",
                ],
                T,
            )
            .result();
        match crash_at {
            None => {
                assert_eq!(r, expect[sc], "episode {k}");
                assert!(planner.expect_exit(T).success(), "planner {k}");
                normal += 1;
            }
            Some(t) => {
                assert_eq!(r["outcome"], "aborted", "episode {k}: {r}");
                let reason = r["reason"].as_str().unwrap();
                assert!(
                    reason.contains("planner process vanished") && r["steps"] == t,
                    "episode {k} crashed at {t}: {r}"
                );
                let _ = planner.wait(T);
                crashed += 1;
            }
        }
        // garbage between episodes: random bytes, truncated and length-lying envelopes
        for g in 0..1 + rand() % 3 {
            let len = (rand() % 200) as usize;
            let mut bytes: Vec<u8> = (0..len).map(|_| rand() as u8).collect();
            if g == 0 {
                bytes = vec![0x05, 0x00, 0xfd];
                bytes.extend((rand() | 1u64 << 62).to_le_bytes());
            }
            let pending = services::send_request(&rogue, &bytes, "raw control").unwrap();
            let start = Instant::now();
            let reply = loop {
                if let Some(r) = pending.receive().unwrap() {
                    break wire::decode::<ControlReplyEnvelope>("reply", r.payload()).unwrap();
                }
                assert!(
                    start.elapsed() < T,
                    "no reply to garbage: {}",
                    server.stderr()
                );
                std::thread::sleep(Duration::from_millis(2));
            };
            assert!(
                matches!(
                    &reply.reply,
                    ControlReply::Refused(_) | ControlReply::Status(_)
                ),
                "{bytes:02x?}: {:?}",
                reply.reply
            );
        }
        if k == 1 {
            rss_after_warmup = rss_kb(server.pid());
        }
    }
    let rss_end = rss_kb(server.pid());
    assert!(
        rss_end <= rss_after_warmup + 16 * 1024,
        "server memory grew from {rss_after_warmup} kB to {rss_end} kB over {episodes} episodes"
    );
    let o = ipc.run("shutdown", &["shutdown", "--instance", inst], T);
    assert!(o.status.success(), "{}", o.stderr);
    assert!(server.expect_exit(T).success(), "{}", server.stderr());
    drop(rogue);
    drop(service);
    drop(node);
    let left: Vec<String> = ipc
        .shm_entries()
        .into_iter()
        .filter(|n| !n.ends_with("global_mgmt") && !n.contains("global_mgmt"))
        .collect();
    assert!(left.is_empty(), "leaked shared memory: {left:?}");
    let _ = std::io::Write::write_all(
        &mut std::io::stderr(),
        format!(
            "soak: {episodes} episodes ({normal} normal, {crashed} planner crashes), server RSS {rss_after_warmup} -> {rss_end} kB\n"
        )
        .as_bytes(),
    );
}
