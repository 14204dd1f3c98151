//! The facts `schemas/WIRE.md` states about the wire that a client author could otherwise only
//! learn by experiment (issue 28, item 6), each checked against a real `rulesim serve` process:
//! the request id of a refused undecodable control envelope, the episode seed of
//! `planner_seed`, where `record` paths may point, how `time_limit_s` becomes a tick count,
//! what the server does with the give-up fields of macro and raw actions (issue 28), and
//! (issue 39, item 7) the integer widths a varint field takes, how request overrides show in
//! the header's `scenario_path` and `scenario_text`, which time limits are refused, and the
//! form `behavior` must have.
//!
//! The planner runs in a thread of the test process (`rulesim_client::Attachment` with a
//! planner that sets every wire field), the control requests go through
//! `rulesim_client::ControlClient`, raw control bytes through `rulesim_ipc` directly.
// waits for real processes with timeouts
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rulesim_client::{Attachment, ClientOptions, ControlClient, Planner};
use rulesim_e2e::{Ipc, Proc};
use rulesim_schemas::wire::{
    self, Action, ControlReply, ControlReplyEnvelope, ControlRequest, EpisodeEnd, EpisodeHeader,
    EpisodeRequest, Snapshot,
};
use rulesim_schemas::{EgoAction, EpisodeResult, MacroAction, Outcome};

const ZIPPER: &str = "scenarios/hand/hand_03_zipper.toml";
const T: Duration = Duration::from_secs(60);

/// The zipper scenario as an absolute path (servers may run in another folder).
fn zipper() -> String {
    rulesim_e2e::root().join(ZIPPER).display().to_string()
}

/// Starts `rulesim serve --wait event` (in `cwd`, else the workspace root) and waits until it
/// answers a status request; returns the process and a control client.
fn serve(ipc: &Ipc, inst: &str, extra: &[&str], cwd: Option<&Path>) -> (Proc, ControlClient) {
    let mut args = vec!["serve", "--instance", inst, "--wait", "event"];
    args.extend_from_slice(extra);
    let mut cmd = ipc.cmd(&args);
    cmd.env("RULESIM_LOG", "info");
    if let Some(dir) = cwd {
        cmd.current_dir(dir);
    }
    let server = ipc.spawn_cmd(&format!("serve-{inst}"), cmd);
    let control = ControlClient::connect(inst, Some(&ipc.prefix), T)
        .unwrap_or_else(|e| panic!("{inst}: {e}; server: {}", server.stderr()));
    match control.request(&ControlRequest::Status, T) {
        Ok(ControlReply::Status(st)) => assert_eq!(st.instance, inst),
        other => panic!("{inst}: status {other:?}; server: {}", server.stderr()),
    }
    (server, control)
}

/// Asks the server to stop and waits for a clean exit.
fn shutdown(control: &ControlClient, server: &mut Proc) {
    match control.request(&ControlRequest::Shutdown, T) {
        Ok(ControlReply::ShuttingDown) => {}
        other => panic!("shutdown: {other:?}"),
    }
    let st = server.expect_exit(Duration::from_secs(20));
    assert!(st.success(), "server exit {st:?}: {}", server.stderr());
}

/// A request for the zipper scenario with everything else left to the scenario and server.
fn request(seed: u64) -> EpisodeRequest {
    EpisodeRequest {
        scenario: zipper(),
        seed,
        ego: None,
        time_limit_s: None,
        step_timeout_ms: None,
        attach_timeout_ms: Some(30_000),
        record: None,
        rules: None,
        no_rules: false,
        behavior: None,
    }
}

/// Runs one episode request to its reply.
fn start(control: &ControlClient, r: EpisodeRequest) -> ControlReply {
    control
        .request(&ControlRequest::StartEpisode(r), T)
        .expect("a reply")
}

/// The result of an episode that must have run.
fn episode(control: &ControlClient, r: EpisodeRequest) -> EpisodeResult {
    match start(control, r) {
        ControlReply::Episode(res) => res,
        other => panic!("expected an episode result: {other:?}"),
    }
}

/// The reason of a request that must have been refused.
fn refusal(control: &ControlClient, r: EpisodeRequest) -> String {
    match start(control, r) {
        ControlReply::Refused(why) => why,
        other => panic!("expected a refusal: {other:?}"),
    }
}

/// What the wire actions of [`Probe`] look like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fields {
    /// As `Action::new` fills them: every field a kind does not use is zero.
    Clean,
    /// The fields a kind does not use filled with garbage: `reason_len` and `reason` for
    /// macro and raw actions, `accel` and `steer` (non-finite) for macro actions,
    /// `macro_action` (out of range) for raw actions.
    Garbage,
}

/// A planner that remembers what the server sent (headers, every snapshot's tick and planner
/// seed, the end messages) and answers with gap keeping on even ticks and a raw control on odd
/// ones, or gives up at `give_up_at` (with `accel`, `steer` and `macro_action` set).
struct Probe {
    fields: Fields,
    give_up_at: Option<u64>,
    headers: Vec<EpisodeHeader>,
    seeds: Vec<(u64, u64, u64)>,
    ends: Vec<EpisodeEnd>,
}

impl Probe {
    fn new(fields: Fields) -> Self {
        Self {
            fields,
            give_up_at: None,
            headers: Vec::new(),
            seeds: Vec::new(),
            ends: Vec::new(),
        }
    }
}

impl Planner for Probe {
    fn name(&self) -> String {
        "probe".into()
    }
    fn begin(&mut self, header: &EpisodeHeader) -> Result<(), String> {
        self.headers.push(header.clone());
        Ok(())
    }
    fn act(&mut self, _: &Snapshot) -> EgoAction {
        unreachable!("act_wire answers")
    }
    fn act_wire(&mut self, s: &Snapshot) -> Action {
        self.seeds.push((s.episode_id, s.tick, s.planner_seed));
        if self.give_up_at == Some(s.tick) {
            let mut a = Action::give_up(s.episode_id, s.tick, "stop here");
            a.accel = f64::NAN;
            a.steer = 3.0;
            a.macro_action = 99;
            return a;
        }
        let macro_tick = s.tick.is_multiple_of(2);
        let mut a = if macro_tick {
            Action::new(
                s.episode_id,
                s.tick,
                EgoAction::Macro(MacroAction::GapKeeping),
            )
        } else {
            Action::new(
                s.episode_id,
                s.tick,
                EgoAction::Raw {
                    accel: 0.25,
                    steer: 0.0,
                },
            )
        };
        if self.fields == Fields::Garbage {
            a.reason_len = 9999;
            a.reason = [0xff; wire::REASON_BYTES];
            if macro_tick {
                a.accel = f64::NAN;
                a.steer = f64::INFINITY;
            } else {
                a.macro_action = 99;
            }
        }
        a
    }
    fn end(&mut self, end: &EpisodeEnd) {
        self.ends.push(end.clone());
    }
}

/// Runs `planner` in a thread attached to `inst` until the end of the `episodes`-th episode
/// whose header it took; joining returns it.
fn attach(
    ipc: &Ipc,
    inst: &str,
    mut planner: Probe,
    episodes: u64,
) -> std::thread::JoinHandle<Probe> {
    let mut opts = ClientOptions::new(inst);
    opts.prefix = Some(ipc.prefix.clone());
    opts.attach_timeout = T;
    std::thread::spawn(move || {
        let mut att = Attachment::attach(&opts).expect("attach");
        att.run_episodes(&mut planner, Some(episodes))
            .expect("the episodes");
        planner
    })
}

/// Sends raw envelope bytes on the control service and returns the reply (the server's).
fn raw_control(ipc: &Ipc, inst: &str, server: &Proc) -> impl Fn(&[u8]) -> ControlReplyEnvelope {
    use rulesim_ipc::services::{self, Access, CONTROL_SLICE_LEN};
    let cfg = rulesim_ipc::config(Some(&ipc.prefix)).unwrap();
    let node = rulesim_ipc::create_node(&cfg, rulesim_ipc::Role::Control, inst).unwrap();
    let service = services::control(&node, inst, Access::Open).unwrap();
    let client = services::slice_client(&service, CONTROL_SLICE_LEN).unwrap();
    let stderr = server.stderr();
    move |bytes: &[u8]| {
        // the node and service live as long as the client port
        let _keep = (&node, &service);
        let pending = services::send_request(&client, bytes, "raw control").unwrap();
        let start = Instant::now();
        loop {
            if let Some(r) = pending.receive().unwrap() {
                return wire::decode("control reply", r.payload()).unwrap();
            }
            assert!(
                start.elapsed() < T,
                "no reply; the server's log when the port opened: {stderr}"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// Fact 1: an undecodable control envelope is refused with the leading varint of its bytes as
/// the reply's `request_id` (any of the four widths, non-minimal ones too), and 0 when the
/// bytes do not start with a `u64` varint; the server carries on.
#[test]
fn an_undecodable_control_envelope_is_refused_with_its_leading_varint_as_request_id() {
    let ipc = Ipc::new("wire_facts_request_id");
    let inst = "wfid";
    let (mut server, control) = serve(&ipc, inst, &[], None);
    let raw = raw_control(&ipc, inst, &server);
    let big_id = 0x0123_4567_89ab_cdef_u64;
    let mut u64_id = vec![253];
    u64_id.extend(big_id.to_le_bytes());
    u64_id.push(9);
    let mut non_minimal = vec![253];
    non_minimal.extend(5u64.to_le_bytes());
    non_minimal.push(9);
    let mut huge = vec![42];
    huge.resize(70_000, 0);
    // (bytes, the id the refusal must carry, a piece of its reason)
    let cases: Vec<(&str, Vec<u8>, u64, &str)> = vec![
        ("one-byte id, unknown request 9", vec![5, 9], 5, "variant"),
        ("u16 id 300", vec![251, 0x2c, 0x01, 9], 300, "variant"),
        (
            "u32 id",
            vec![252, 0x78, 0x56, 0x34, 0x12, 9],
            0x1234_5678,
            "variant",
        ),
        ("u64 id", u64_id, big_id, "variant"),
        ("non-minimal u64 form of 5", non_minimal, 5, "variant"),
        (
            "a valid Status envelope and a trailing byte",
            vec![7, 1, 0],
            7,
            "1 trailing bytes",
        ),
        ("the id only", vec![11], 11, ""),
        (
            "more than 64 KiB",
            huge,
            42,
            "70000 bytes, at most 65536 for a control message",
        ),
        ("empty", vec![], 0, ""),
        ("u128 tag", vec![254, 1, 2, 3], 0, ""),
        ("reserved tag 255", vec![255; 16], 0, ""),
        ("u16 tag cut short", vec![251, 1], 0, ""),
    ];
    for (what, bytes, id, why) in cases {
        let reply = raw(&bytes);
        assert_eq!(reply.request_id, id, "{what}: {reply:?}");
        match reply.reply {
            ControlReply::Refused(r) => assert!(
                r.starts_with("undecodable control message: ") && r.contains(why),
                "{what}: {r}"
            ),
            other => panic!("{what}: {other:?}"),
        }
    }
    // a decodable envelope is answered with its own id
    let reply = raw(&[250, 1]);
    assert_eq!(reply.request_id, 250);
    assert!(matches!(reply.reply, ControlReply::Status(_)), "{reply:?}");
    drop(raw);
    shutdown(&control, &mut server);
}

/// SplitMix64's finaliser, written out as WIRE.md states it.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// WIRE.md's `planner_seed` formula.
fn planner_seed(episode_seed: u64, tick: u64) -> u64 {
    splitmix(splitmix(
        splitmix(0x243f_6a88_85a3_08d3 ^ episode_seed) ^ tick,
    ))
}

/// Fact 2: the `episode_seed` of the `planner_seed` formula is `EpisodeRequest.seed` itself,
/// unchanged: the header's `seed` and the result's `seed` are that value, and every snapshot
/// (the final one of `EpisodeEnd` too) carries the formula of it and its tick.
#[test]
fn the_planner_seed_is_the_formula_of_the_requests_seed_and_the_tick() {
    let ipc = Ipc::new("wire_facts_seed");
    let inst = "wfseed";
    let (mut server, control) = serve(&ipc, inst, &[], None);
    let seeds = [0xfeed_0123_4567_89ab_u64, 0, 7];
    let planner = attach(&ipc, inst, Probe::new(Fields::Clean), seeds.len() as u64);
    let mut results = Vec::new();
    for seed in seeds {
        let mut r = request(seed);
        r.time_limit_s = Some(2.0);
        results.push(episode(&control, r));
    }
    let p = planner.join().expect("the planner thread");
    assert_eq!((p.headers.len(), p.ends.len()), (seeds.len(), seeds.len()));
    for ((seed, res), (h, end)) in seeds
        .iter()
        .zip(&results)
        .zip(p.headers.iter().zip(&p.ends))
    {
        assert_eq!(h.seed, *seed, "the header's seed is the request's");
        assert_eq!(res.seed, *seed, "the result's seed is the request's");
        let ticks: Vec<(u64, u64)> = p
            .seeds
            .iter()
            .filter(|(e, _, _)| *e == h.episode_id)
            .map(|&(_, t, s)| (t, s))
            .collect();
        assert_eq!(ticks.len() as u64, res.steps, "{res:?}");
        for (tick, got) in ticks {
            assert_eq!(
                got,
                planner_seed(*seed, tick),
                "seed {seed:#x}, tick {tick}: {got:#x}"
            );
        }
        let last = Snapshot::from_le_bytes(&end.final_snapshot).expect("a final snapshot");
        assert_eq!(last.tick, res.steps);
        assert_eq!(last.planner_seed, planner_seed(*seed, res.steps));
    }
    // the formula is not the identity: the three episodes' tick-0 seeds differ
    let first: Vec<u64> = p.seeds.iter().filter(|s| s.1 == 0).map(|s| s.2).collect();
    assert_eq!(first.len(), 3);
    assert!(first[0] != first[1] && first[1] != first[2] && first[0] != first[2]);
    shutdown(&control, &mut server);
}

/// The canonical form of a folder (the server reports canonical data directories).
fn canonical(p: &Path) -> PathBuf {
    p.canonicalize()
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Fact 3: `record` is resolved like any path the server opens: a relative one against the
/// server's working folder (not against `--data-dir`); it must lie inside `--data-dir`
/// (default `.`, the server's working folder), contain no `..`, and its missing folders are
/// created; the result names the absolute path written.
#[test]
fn record_paths_are_relative_to_the_servers_working_folder_and_must_lie_in_its_data_dir() {
    let ipc = Ipc::new("wire_facts_record");
    let with_data = ipc.dir.join("cwd-a");
    let default = ipc.dir.join("cwd-b");
    std::fs::create_dir_all(with_data.join("data")).unwrap();
    std::fs::create_dir_all(&default).unwrap();
    let (with_data, default) = (canonical(&with_data), canonical(&default));
    let record = |path: &str| {
        let mut r = request(0);
        r.time_limit_s = Some(1.0);
        r.record = Some(path.to_string());
        r
    };

    // --data-dir data, in the folder cwd-a
    let inst = "wfreca";
    let (mut server, control) = serve(&ipc, inst, &["--data-dir", "data"], Some(&with_data));
    let data = with_data.join("data");
    // a relative path is the working folder's, not the data directory's: refused
    assert_eq!(
        refusal(&control, record("x.rsrec")),
        format!(
            "x.rsrec is outside the server's data directory {} (rulesim serve --data-dir)",
            data.display()
        )
    );
    assert!(!data.join("x.rsrec").exists() && !with_data.join("x.rsrec").exists());
    // no `..`, even one that stays inside
    assert_eq!(
        refusal(&control, record("data/../data/x.rsrec")),
        "data/../data/x.rsrec: a path the server writes may not contain '..'"
    );
    let planner = attach(&ipc, inst, Probe::new(Fields::Clean), 3);
    // a path inside that cannot be created (the data directory itself, a folder) is refused
    // only once the planner took the header: that header gets no end message
    let why = refusal(&control, record("data"));
    assert!(
        why.starts_with(&format!("cannot create recording {}: ", data.display())),
        "{why}"
    );
    // relative to the working folder and inside the data directory: written, folders created
    let res = episode(&control, record("data/new/deeper/x.rsrec"));
    let written = data.join("new/deeper/x.rsrec");
    assert_eq!(res.recording, Some(written.display().to_string()));
    assert!(written.is_file(), "{res:?}");
    // an absolute path inside it too, an existing file overwritten
    let abs = data.join("abs.rsrec");
    std::fs::write(&abs, "junk").unwrap();
    let res = episode(&control, record(&abs.display().to_string()));
    assert_eq!(res.recording, Some(abs.display().to_string()));
    let bytes = std::fs::read(&abs).unwrap();
    assert!(bytes.len() > 4 && !bytes.starts_with(b"junk"), "{bytes:?}");
    let p = planner.join().expect("the planner thread");
    assert_eq!((p.headers.len(), p.ends.len()), (3, 2));
    assert_eq!(p.ends[0].episode_id, p.headers[1].episode_id);
    shutdown(&control, &mut server);

    // no --data-dir: the data directory is the server's working folder cwd-b
    let inst = "wfrecb";
    let (mut server, control) = serve(&ipc, inst, &[], Some(&default));
    let outside = ipc.dir.join("outside.rsrec");
    assert_eq!(
        refusal(&control, record(&outside.display().to_string())),
        format!(
            "{} is outside the server's data directory {} (rulesim serve --data-dir)",
            outside.display(),
            default.display()
        )
    );
    assert!(!outside.exists());
    let planner = attach(&ipc, inst, Probe::new(Fields::Clean), 1);
    let res = episode(&control, record("rec/y.rsrec"));
    let written = default.join("rec/y.rsrec");
    assert_eq!(res.recording, Some(written.display().to_string()));
    assert!(written.is_file());
    planner.join().expect("the planner thread");
    shutdown(&control, &mut server);
}

/// Fact 4: `time_limit_s = T` becomes `max_ticks = max(1, round(T / 0.2))` (to the nearest
/// whole step, neither up nor down), the episode ends `timeout` after exactly that many steps,
/// and `--max-time-limit-s` is checked against `max_ticks * 0.2`, not against `T`.
#[test]
fn the_time_limit_is_rounded_to_the_nearest_whole_step() {
    let ipc = Ipc::new("wire_facts_time_limit");
    let inst = "wftime";
    let (mut server, control) = serve(&ipc, inst, &["--max-time-limit-s", "1"], None);
    let limited = |t: f64| {
        let mut r = request(0);
        r.time_limit_s = Some(t);
        r
    };
    // 1.15 s is 5.75 steps: 6 steps (1.2 s) exceed the server's 1 s (rounding down would not)
    assert_eq!(
        refusal(&control, limited(1.15)),
        format!(
            "an episode of {} s requested ({}), this server allows at most 1 s \
             (rulesim serve --max-time-limit-s)",
            6.0 * 0.2,
            zipper()
        )
    );
    // (T, max_ticks): 1.05 s is 5.25 steps: 5 (rounding up would make 6, refused here); 0.5 s
    // is 2.5 steps: 3 (halves away from zero); 0.3 / 0.2 is 1.4999999999999998 in f64: 1 step,
    // not 2; 0.31 s: 2; 0.01 s: at least one
    let cases = [(1.05, 5), (0.5, 3), (0.3, 1), (0.31, 2), (0.01, 1)];
    let planner = attach(&ipc, inst, Probe::new(Fields::Clean), cases.len() as u64);
    for (t, ticks) in cases {
        let res = episode(&control, limited(t));
        assert_eq!(res.outcome, Outcome::Timeout, "{t} s: {res:?}");
        assert_eq!(res.steps, ticks, "{t} s");
        assert!(
            (res.sim_time_s - ticks as f64 * 0.2).abs() < 1e-9,
            "{t} s: {}",
            res.sim_time_s
        );
    }
    // 1.1 / 0.2 is 5.5: 6 steps, refused like 1.15
    assert!(refusal(&control, limited(1.1)).starts_with(&format!("an episode of {} s", 6.0 * 0.2)));
    let p = planner.join().expect("the planner thread");
    let max_ticks: Vec<u64> = p.headers.iter().map(|h| h.max_ticks).collect();
    assert_eq!(
        max_ticks,
        cases.map(|c| c.1).to_vec(),
        "EpisodeHeader.max_ticks"
    );
    shutdown(&control, &mut server);
}

/// Fact 5: the server reads of an action only the fields of its kind: non-zero `reason_len`
/// and `reason` in macro and raw actions (and non-finite `accel`/`steer` in a macro action, an
/// out-of-range `macro_action` in a raw one) are ignored, the episode is the same to the
/// digest; `accel`, `steer` and `macro_action` are not read for a give-up either.
#[test]
fn the_give_up_fields_of_macro_and_raw_actions_are_ignored() {
    let ipc = Ipc::new("wire_facts_reserved");
    let inst = "wfreserved";
    let (mut server, control) = serve(&ipc, inst, &[], None);
    let run = |fields: Fields, give_up_at: Option<u64>| {
        let mut probe = Probe::new(fields);
        probe.give_up_at = give_up_at;
        let planner = attach(&ipc, inst, probe, 1);
        let mut r = request(3);
        r.time_limit_s = Some(4.0);
        let res = episode(&control, r);
        let p = planner.join().expect("the planner thread");
        (res, p)
    };
    let (clean, _) = run(Fields::Clean, None);
    let (garbage, p) = run(Fields::Garbage, None);
    assert_ne!(clean.outcome, Outcome::Aborted, "{clean:?}");
    assert_eq!(garbage.outcome, clean.outcome, "{garbage:?}");
    assert_eq!(garbage.reason, None);
    assert_eq!(garbage.steps, clean.steps);
    assert_eq!(garbage.final_digest, clean.final_digest);
    // both kinds were sent, with the garbage
    assert!(p.seeds.len() >= 2);
    // a give-up with the other kinds' fields set still gives up with its reason
    let (gave_up, _) = run(Fields::Garbage, Some(3));
    assert_eq!(gave_up.outcome, Outcome::Aborted);
    assert_eq!(gave_up.steps, 3);
    let reason = gave_up.reason.unwrap_or_default();
    assert!(reason.ends_with("planner gave up: stop here"), "{reason}");
    shutdown(&control, &mut server);
}

/// Fact 6: a varint is read by its field's type: a `u32` field or an enum's variant index
/// sent with the tag of a `u64` (253) is refused as undecodable (`InvalidIntegerType`) even
/// when the value fits, while the `u16` and `u32` tags (251, 252) are read there, and a
/// non-minimal form is accepted in every field (a `u64` in any width).
#[test]
fn a_u64_tag_in_a_u32_field_is_refused_and_non_minimal_varints_are_read() {
    let ipc = Ipc::new("wire_facts_varint");
    let inst = "wfvarint";
    let (mut server, control) = serve(&ipc, inst, &[], None);
    let raw = raw_control(&ipc, inst, &server);
    // `ControlEnvelope { request_id: 9, request }` with the request's variant index as given
    let status = |index: &[u8]| {
        let mut b = vec![9];
        b.extend_from_slice(index);
        raw(&b)
    };
    for index in [&[1u8][..], &[251, 1, 0], &[252, 1, 0, 0, 0]] {
        let r = status(index);
        assert!(
            matches!(r.reply, ControlReply::Status(_)),
            "{index:?}: {r:?}"
        );
    }
    let r = status(&[253, 1, 0, 0, 0, 0, 0, 0, 0]);
    assert_eq!(r.request_id, 9);
    let ControlReply::Refused(why) = r.reply else {
        panic!("a u64-tagged variant index: {r:?}")
    };
    assert!(
        why.starts_with("undecodable control message: ") && why.contains("InvalidIntegerType"),
        "{why}"
    );
    // a StartEpisode whose `seed` (u64) and `ego` (Option<u32>) take the given forms, for a
    // scenario that does not exist: decoded, it is refused for the file; not, as undecodable
    let start = |seed: &[u8], ego: &[u8]| -> String {
        let mut b = vec![9, 0];
        let path = b"/no/such/scenario.toml";
        b.push(path.len() as u8);
        b.extend_from_slice(path);
        b.extend_from_slice(seed);
        b.push(1);
        b.extend_from_slice(ego);
        // time_limit_s, step_timeout_ms, attach_timeout_ms, record, rules: None; no_rules;
        // behavior: None
        b.extend_from_slice(&[0, 0, 0, 0, 0, 0, 0]);
        match raw(&b).reply {
            ControlReply::Refused(why) => why,
            other => panic!("{seed:?} {ego:?}: {other:?}"),
        }
    };
    let u64_five = [253, 5, 0, 0, 0, 0, 0, 0, 0];
    for (seed, ego) in [
        (&[5u8][..], &[3u8][..]),
        (&[251, 5, 0], &[251, 3, 0]),
        (&[252, 5, 0, 0, 0], &[252, 3, 0, 0, 0]),
        (&u64_five, &[3]),
    ] {
        let why = start(seed, ego);
        assert!(
            why.contains("/no/such/scenario.toml") && !why.starts_with("undecodable"),
            "seed {seed:?}, ego {ego:?}: {why}"
        );
    }
    let why = start(&[5], &[253, 3, 0, 0, 0, 0, 0, 0, 0]);
    assert!(
        why.starts_with("undecodable control message: ") && why.contains("InvalidIntegerType"),
        "{why}"
    );
    drop(raw);
    shutdown(&control, &mut server);
}

/// Fact 7: with overrides the header names and carries the episode as played:
/// `scenario_path` is the file, then ` (ego N)`, ` (time limit Ts)` and ` (behavior TABLE)`,
/// and `scenario_text` the file with `ego = N` replaced in place and `time_limit_s = T` and
/// `behavior = TABLE` added as top-level lines after the `ego` line (the file has neither).
#[test]
fn request_overrides_are_named_in_the_scenario_path_and_written_into_the_scenario_text() {
    let ipc = Ipc::new("wire_facts_overrides");
    let inst = "wfover";
    let (mut server, control) = serve(&ipc, inst, &[], None);
    let file = zipper();
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(
        !text.contains("time_limit_s") && !text.contains("\nbehavior"),
        "the scenario sets neither key itself"
    );
    let ego_line = text
        .lines()
        .find(|l| l.starts_with("ego = "))
        .expect("an ego line")
        .to_string();
    // another agent that enters at tick 0
    let other: u32 = if ego_line == "ego = 1" { 2 } else { 1 };
    let planner = attach(&ipc, inst, Probe::new(Fields::Clean), 1);
    let mut r = request(0);
    r.ego = Some(other);
    r.time_limit_s = Some(1.5);
    r.behavior = Some("{ cut_in_check = true }".into());
    let res = episode(&control, r);
    assert_ne!(res.outcome, Outcome::Aborted, "{res:?}");
    let p = planner.join().expect("the planner thread");
    let h = &p.headers[0];
    assert_eq!(
        h.scenario_path,
        format!("{file} (ego {other}) (time limit 1.5s) (behavior {{ cut_in_check = true }})")
    );
    let want = text.replacen(
        &format!("{ego_line}\n"),
        &format!("ego = {other}\nbehavior = {{ cut_in_check = true }}\ntime_limit_s = 1.5\n"),
        1,
    );
    assert_eq!(h.scenario_text, want);
    assert_eq!(h.ego, other);
    assert_eq!(h.max_ticks, 8, "1.5 s is 7.5 steps, rounded away from zero");
    shutdown(&control, &mut server);
}

/// Fact 8: a time limit must be a finite number above 0: NaN, infinities, 0 and negative
/// values are refused before a planner is asked, though `max(1, round(T / dt))` would make
/// them one step.
#[test]
fn a_time_limit_that_is_not_a_finite_positive_number_is_refused() {
    let ipc = Ipc::new("wire_facts_bad_limit");
    let inst = "wfbadlimit";
    let (mut server, control) = serve(&ipc, inst, &[], None);
    for t in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -0.0, -1.0] {
        let mut r = request(0);
        r.time_limit_s = Some(t);
        r.attach_timeout_ms = Some(1);
        let why = refusal(&control, r);
        assert!(
            why.contains(&format!(
                "time limit {t} s requested, expected a finite number > 0"
            )),
            "{t}: {why}"
        );
    }
    shutdown(&control, &mut server);
}

/// Fact 9: `behavior` must be an inline TOML table on one line (after trimming it starts with
/// `{` and ends with `}`, no newline inside: so no comment after it) and its numbers finite:
/// anything else is refused before a planner is asked.
#[test]
fn behavior_must_be_a_one_line_inline_table_of_finite_numbers() {
    let ipc = Ipc::new("wire_facts_behavior");
    let inst = "wfbehavior";
    let (mut server, control) = serve(&ipc, inst, &[], None);
    let one_line = "expected an inline TOML table on one line";
    for (table, want) in [
        ("{ cut_in_check = true }\n{ v0 = 3.0 }", one_line),
        ("{ cut_in_check = true } # a comment", one_line),
        ("{ cut_in_check = true,\n v0 = 3.0 }", one_line),
        ("cut_in_check = true", one_line),
        (
            "{ v0 = nan }",
            "behavior.v0: expected a finite number > 0, found NaN",
        ),
        (
            "{ headway = inf }",
            "behavior.headway: expected a finite number >= 0, found inf",
        ),
    ] {
        let mut r = request(0);
        r.behavior = Some(table.into());
        r.attach_timeout_ms = Some(1);
        let why = refusal(&control, r);
        assert!(why.contains(want), "{table:?}: {why}");
    }
    // the same table on one line, with spaces around it, runs
    let planner = attach(&ipc, inst, Probe::new(Fields::Clean), 1);
    let mut r = request(0);
    r.behavior = Some("  { cut_in_check = true, v0 = 12.0 }  ".into());
    r.time_limit_s = Some(1.0);
    assert_ne!(episode(&control, r).outcome, Outcome::Aborted);
    planner.join().expect("the planner thread");
    shutdown(&control, &mut server);
}
