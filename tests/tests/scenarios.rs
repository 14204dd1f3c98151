//! `rulesim scenarios record|build` as a user runs them: deterministic synthetic recordings in
//! the INTERACTION track format, scenarios built from them that load and run, malformed track
//! files rejected with file:line, and the bundled `scenarios/merge100` (straight map) and
//! `scenarios/deu100` (the paper's DEU map) sets reproduced exactly from the commands in
//! `scenarios/README.md`.

use std::path::Path;

use rulesim_e2e::{RULESIM_BEHAVIOR, root, rulesim, scratch, stderr, stdout};

fn ok(o: &std::process::Output) -> String {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
    stdout(o)
}

fn record(dir: &Path, seed: &str, minutes: &str) -> String {
    record_on(dir, seed, minutes, None)
}

/// `scenarios record`, on a map other than the default one with `map`.
fn record_on(dir: &Path, seed: &str, minutes: &str, map: Option<&str>) -> String {
    let mut args = vec!["scenarios", "record", "--seed", seed, "--minutes", minutes];
    args.extend(map.iter().flat_map(|m| ["--map", *m]));
    args.extend(["--out", dir.to_str().unwrap()]);
    ok(&rulesim(&args));
    std::fs::read_to_string(dir.join("vehicle_tracks_000.csv")).unwrap()
}

fn build(csv: &Path, out: &Path) -> String {
    build_on(csv, out, None)
}

fn build_on(csv: &Path, out: &Path, map: Option<&str>) -> String {
    let mut args = vec!["scenarios", "build", csv.to_str().unwrap()];
    args.extend(map.iter().flat_map(|m| ["--map", *m]));
    args.extend(["--out", out.to_str().unwrap()]);
    ok(&rulesim(&args))
}

fn toml_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn recordings_are_deterministic_and_build_into_runnable_scenarios() {
    let dir = scratch("scenarios_record");
    let a = record(&dir.join("a"), "5", "1.5");
    let b = record(&dir.join("b"), "5", "1.5");
    let c = record(&dir.join("c"), "6", "1.5");
    assert_eq!(a, b, "same seed, same bytes");
    assert_ne!(a, c, "another seed, other traffic");
    assert!(
        a.starts_with("track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n")
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("a/recording.json")).unwrap())
            .unwrap();
    assert_eq!(meta["seed"], 5);
    assert_eq!(meta["minutes"], 1.5);
    let tracks = meta["counts"]["tracks"].as_u64().unwrap();
    assert!(tracks > 10, "{meta}");

    let out = dir.join("built");
    let line = build(&dir.join("a/vehicle_tracks_000.csv"), &out);
    let files = toml_files(&out);
    assert!(
        line.contains(&format!(
            "built {} scenarios from {tracks} tracks",
            files.len()
        )),
        "{line}"
    );
    let skipped: u64 = line
        .split("skipped ")
        .nth(1)
        .and_then(|s| s.split([' ', ';']).next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no skipped count in {line}"));
    assert_eq!(files.len() as u64 + skipped, tracks, "{line}");
    let name = files[0].file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with("s0001_ego") && name.ends_with(".toml"),
        "{name}"
    );
    // every built scenario loads and runs in-process with the IDM ego; among other agents that
    // decide as the recording's drivers do (rulesim's traffic rules: BARK's drivers cut in
    // without checking that the follower can stop, and an IDM ego is hit in about a quarter of
    // the episodes, docs/FIDELITY.md "Physical check") the ego rarely collides
    let o = rulesim(&[
        "run",
        "--in-process",
        "--planner",
        "idm",
        "--no-rules",
        "--behavior",
        RULESIM_BEHAVIOR,
        "--scenario",
        out.to_str().unwrap(),
    ]);
    let text = ok(&o);
    let runs = text.lines().filter(|l| l.contains("(ego ")).count();
    assert_eq!(runs, files.len(), "{text}");
    let collided = text.lines().filter(|l| l.contains(": collision")).count();
    assert!(
        collided * 5 <= runs,
        "{collided} of {runs} egos collided:\n{text}"
    );
}

#[test]
fn malformed_track_files_are_rejected_with_file_and_line() {
    let dir = scratch("scenarios_malformed");
    let good = "track_id,frame_id,timestamp_ms,agent_type,x,y,vx,vy,psi_rad,length,width\n\
                1,1,100,car,5,0,9,0,0,4,1.8\n1,2,200,car,5.9,0,9,0,0,4,1.8\n";
    let cases = [
        (good.replace("vx,vy", "vy,vx"), ":1:", "expected `vx`"),
        (
            good.replace("1,2,200,car,5.9", "1,2,200,car,abc"),
            ":3:",
            "column `x`",
        ),
        (
            good.replace("1,2,200,", "1,1,100,"),
            ":3:",
            "strictly increasing",
        ),
        (
            good.replace("0,0,4,1.8\n1,2", "0,0,400,1.8\n1,2"),
            ":2:",
            "column `length`",
        ),
    ];
    for (k, (text, at, what)) in cases.iter().enumerate() {
        let p = dir.join(format!("bad{k}.csv"));
        std::fs::write(&p, text).unwrap();
        let o = rulesim(&[
            "scenarios",
            "build",
            p.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ]);
        assert!(!o.status.success(), "case {k} accepted");
        let e = stderr(&o);
        assert!(
            e.contains(&format!("bad{k}.csv{at}")) && e.contains(what),
            "case {k}: {e}"
        );
    }
}

/// The commands of scenarios/README.md for a bundled set, into a scratch folder: the same
/// files as the bundled ones, but for the map path, which is relative to the output folder.
fn reproduces(set: &str, map: Option<&str>, map_line: &str) {
    let dir = scratch(&format!("scenarios_{set}"));
    record_on(&dir.join("rec"), "1", "6.5", map);
    let out = dir.join(set);
    build_on(&dir.join("rec/vehicle_tracks_000.csv"), &out, map);
    let bundled = toml_files(&root().join("scenarios").join(set));
    let rebuilt = toml_files(&out);
    assert!(bundled.len() >= 90, "{} bundled scenarios", bundled.len());
    assert_eq!(
        bundled.iter().map(|p| p.file_name()).collect::<Vec<_>>(),
        rebuilt.iter().map(|p| p.file_name()).collect::<Vec<_>>()
    );
    let strip = |p: &Path| {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with("map = "))
            .collect::<Vec<_>>()
            .join("\n")
    };
    for (a, b) in bundled.iter().zip(&rebuilt) {
        assert_eq!(strip(a), strip(b), "{} differs", a.display());
        assert!(std::fs::read_to_string(a).unwrap().contains(map_line));
    }
}

#[test]
fn the_bundled_merge100_set_is_reproduced_by_its_commands() {
    reproduces("merge100", None, "map = \"../maps/merging_mt.toml\"");
}

#[test]
fn the_bundled_deu100_set_on_the_papers_map_is_reproduced_by_its_commands() {
    let map = root().join("scenarios/maps/deu_merging_mt.toml");
    reproduces(
        "deu100",
        Some(map.to_str().unwrap()),
        "map = \"../maps/deu_merging_mt.toml\"",
    );
}
