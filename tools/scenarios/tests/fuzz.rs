//! Fuzzing on stable Rust: one target per parser and decoder of rulesim's inputs (LTL formulas,
//! rule sets, scenarios with their episode build, maps with their road build, Lanelet2,
//! OpenDRIVE and CommonRoad maps, track CSV, batch grids, action scripts, control and session messages, recordings). Each
//! target is a `fn(&[u8])` with the signature `cargo fuzz` targets have (this toolchain is
//! stable, so `cargo fuzz` itself cannot run here): it feeds the input to the parser and checks
//! that the answer is a value or an error naming its input, never a panic.
//!
//! Two campaigns drive them with mutations of the bundled files (bytes replaced, inserted and
//! removed, the tail cut): a bounded, seeded proptest over all targets in every `cargo test`
//! (`RULESIM_FUZZ_CASES`, default 256 inputs), and a long deterministic campaign
//! (`cargo test -p rulesim-scenarios --test fuzz -- --ignored`, `RULESIM_FUZZ_LONG` inputs per
//! target, default 20,000) that prints how many inputs each target ran.

// the long campaign reports how long each target took
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::io::Write as _;
use std::sync::{Arc, OnceLock};

use proptest::prelude::*;
use rulesim_schemas::batch::GridFile;
use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::{Recording, SimParams};
use rulesim_schemas::{ActionScript, ScenarioFile, SourceText, wire};
use rulesim_world::episode::build_episode_on;
use rulesim_world::{Road, RuleBook};

const MAP: &str = include_str!("../../../scenarios/maps/merging_mt.toml");
const OSM: &str = include_str!("../../../scenarios/maps/merging_mt.osm");
const XODR: &str = include_str!("../../../scenarios/maps/deu/DR_DEU_Merging_MT_v01_shifted.xodr");
const COMMONROAD: &str = include_str!("../../../tests/data/commonroad/crime/ZAM_Zip-1_56_T-1.xml");
const SCENARIO: &str = include_str!("../../../scenarios/hand/hand_03_zipper.toml");
const RULES: &str = include_str!("../../../scenarios/rules/merge.toml");
const GRID: &str = include_str!("../../../grids/paper.toml");
const SCRIPT: &str = include_str!("../../../scenarios/scripted/cut_off.txt");
const TRACKS: &str = include_str!("../../../tests/data/interaction/vehicle_tracks_000.csv");
const FORMULA: &str = "G(((right#1 & behind#1 & near#1 & at_lane_end#1) & in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0))";

fn text(data: &[u8]) -> String {
    String::from_utf8_lossy(data).into_owned()
}

fn road() -> Arc<Road> {
    static ROAD: OnceLock<Arc<Road>> = OnceLock::new();
    ROAD.get_or_init(|| {
        let map = MapFile::parse(&SourceText::new("m.toml", MAP)).unwrap_or_else(|e| panic!("{e}"));
        Arc::new(Road::from_map(&map).unwrap_or_else(|e| panic!("{}", e.message)))
    })
    .clone()
}

/// An error must say where: its message names the input.
fn named(e: impl std::fmt::Display, name: &str) {
    let m = e.to_string();
    assert!(m.contains(name), "an error that does not name {name}: {m}");
}

/// LTL formulas: parse, and compile what parses (bounded by the parser's limits).
pub fn fuzz_formula(data: &[u8]) {
    let t = text(data);
    if let Ok(f) = rulesim_rules::Formula::parse(&t) {
        let _ = rulesim_rules::Rule::parse("f", &f.to_string(), -1.0, &Default::default());
    }
}

/// Rule sets: the file format and the rule book (labels, formulas, automata).
pub fn fuzz_rules(data: &[u8]) {
    if let Err(e) = RuleBook::load(&SourceText::new("r.toml", text(data))) {
        named(e, "r.toml");
    }
}

/// Scenarios: the file format and the episode built on the bundled road.
pub fn fuzz_scenario(data: &[u8]) {
    match ScenarioFile::parse(&SourceText::new("s.toml", text(data))) {
        Ok(sc) => {
            let _ = build_episode_on(road(), &sc, 0, SimParams::default());
        }
        Err(e) => named(e, "s.toml"),
    }
}

/// Maps: the file format and the road builder.
pub fn fuzz_map(data: &[u8]) {
    match MapFile::parse(&SourceText::new("m.toml", text(data))) {
        Ok(m) => {
            let _ = Road::from_map(&m);
        }
        Err(e) => named(e, "m.toml"),
    }
}

/// Lanelet2 OSM-XML maps (the import validates the road it writes).
pub fn fuzz_lanelet2(data: &[u8]) {
    if let Err(e) = rulesim_lanelet2::import("l.osm", &text(data), &Default::default()) {
        named(e, "l.osm");
    }
}

/// OpenDRIVE maps (the import validates the road it writes).
pub fn fuzz_opendrive(data: &[u8]) {
    if let Err(e) = rulesim_opendrive::import("o.xodr", &text(data), &Default::default()) {
        named(e, "o.xodr");
    }
}

/// CommonRoad scenarios: the map (the import validates the road it writes) and the recording.
pub fn fuzz_commonroad(data: &[u8]) {
    let t = text(data);
    if let Err(e) = rulesim_commonroad::import("c.xml", &t, &Default::default()) {
        named(e, "c.xml");
    }
    if let Ok(rec) = rulesim_commonroad::recording("c.xml", &t) {
        let _ = rec.tracks();
    }
}

/// INTERACTION track files.
pub fn fuzz_tracks(data: &[u8]) {
    if let Err(e) = rulesim_scenarios::parse_tracks("t.csv", &text(data)) {
        named(e, "t.csv");
    }
}

/// Batch grids.
pub fn fuzz_grid(data: &[u8]) {
    if let Err(e) = GridFile::parse(&SourceText::new("g.toml", text(data))) {
        named(e, "g.toml");
    }
}

/// Action scripts.
pub fn fuzz_script(data: &[u8]) {
    if let Err(e) = ActionScript::parse(&SourceText::new("a.txt", text(data))) {
        named(e, "a.txt");
    }
}

/// Control and session messages as the server and the planner decode them, and recordings.
pub fn fuzz_messages(data: &[u8]) {
    let _ = wire::decode::<wire::ControlEnvelope>("control", data);
    let _ = wire::decode::<wire::SessionMsg>("session", data);
    let _ = Recording::decode(data);
}

type Target = (&'static str, fn(&[u8]), Vec<u8>);

fn targets() -> Vec<Target> {
    let msg = wire::encode(&wire::ControlEnvelope {
        request_id: 7,
        request: wire::ControlRequest::Status,
    });
    vec![
        (
            "formula",
            fuzz_formula as fn(&[u8]),
            FORMULA.as_bytes().to_vec(),
        ),
        ("rules", fuzz_rules, RULES.as_bytes().to_vec()),
        ("scenario", fuzz_scenario, SCENARIO.as_bytes().to_vec()),
        ("map", fuzz_map, MAP.as_bytes().to_vec()),
        ("lanelet2", fuzz_lanelet2, OSM.as_bytes().to_vec()),
        ("opendrive", fuzz_opendrive, XODR.as_bytes().to_vec()),
        (
            "commonroad",
            fuzz_commonroad,
            COMMONROAD.as_bytes().to_vec(),
        ),
        ("tracks", fuzz_tracks, TRACKS.as_bytes().to_vec()),
        ("grid", fuzz_grid, GRID.as_bytes().to_vec()),
        ("script", fuzz_script, SCRIPT.as_bytes().to_vec()),
        ("messages", fuzz_messages, msg),
    ]
}

/// One mutation: replace, insert or remove bytes at fractions of the input, then maybe cut.
fn mutate(seed: &[u8], edits: &[(f64, u8, u8)], cut: Option<f64>) -> Vec<u8> {
    let mut b = seed.to_vec();
    for &(at, byte, op) in edits {
        let i = ((b.len().max(1) - 1) as f64 * at) as usize;
        match op % 3 {
            0 if !b.is_empty() => b[i] = byte,
            1 => b.insert(i.min(b.len()), byte),
            _ if !b.is_empty() => {
                b.remove(i);
            }
            _ => b.push(byte),
        }
    }
    if let Some(c) = cut {
        b.truncate((b.len() as f64 * c) as usize);
    }
    b
}

fn cases() -> u32 {
    std::env::var("RULESIM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

type Edits = (Vec<(f64, u8, u8)>, Option<f64>);

fn edits() -> impl Strategy<Value = Edits> {
    (
        proptest::collection::vec((0.0f64..1.0, any::<u8>(), any::<u8>()), 0..8),
        proptest::option::of(0.0f64..1.0),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn every_parser_survives_mutated_inputs(which in 0usize..10, (e, cut) in edits()) {
        let ts = targets();
        let (_, f, seed) = &ts[which];
        f(&mutate(seed, &e, cut));
    }
}

/// Random token soup for the formula parser: operators, atoms, parentheses and junk.
#[test]
fn formula_token_soup() {
    let tokens = [
        "G",
        "F",
        "X",
        "U",
        "R",
        "W",
        "M",
        "!",
        "&",
        "|",
        "->",
        "<->",
        "(",
        ")",
        "true",
        "false",
        "sd_front",
        "merged#0",
        "near#1",
        "at_lane_end#9",
        "#",
        "@",
        " ",
        "GGGG",
        "((((",
    ];
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..cases() * 4 {
        let mut s = String::new();
        for _ in 0..(x % 40) {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            s.push_str(tokens[(x % tokens.len() as u64) as usize]);
        }
        fuzz_formula(s.as_bytes());
    }
}

/// The long campaign: a deterministic stream of mutations per target; prints the counts.
#[test]
#[ignore = "long: run with --ignored (RULESIM_FUZZ_LONG inputs per target, default 20000)"]
fn long_campaign() {
    let n: u64 = std::env::var("RULESIM_FUZZ_LONG")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let mut x = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for (name, f, seed) in targets() {
        let start = std::time::Instant::now();
        for _ in 0..n {
            let k = next() % 8;
            let edits: Vec<(f64, u8, u8)> = (0..k)
                .map(|_| {
                    let r = next();
                    (
                        (r % 10_000) as f64 / 10_000.0,
                        (r >> 16) as u8,
                        (r >> 24) as u8,
                    )
                })
                .collect();
            let cut = (next() % 4 == 0).then(|| (next() % 1000) as f64 / 1000.0);
            f(&mutate(&seed, &edits, cut));
        }
        let _ = writeln!(
            std::io::stderr(),
            "fuzz campaign {name}: {n} inputs, none panicked ({:.1} s)",
            start.elapsed().as_secs_f64()
        );
    }
}
