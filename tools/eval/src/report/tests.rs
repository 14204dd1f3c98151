//! The report: Wilson intervals, variant order and labels, links, and the golden numbers of
//! the fixture shards in both formats.

use std::path::{Path, PathBuf};

use rulesim_schemas::batch::BatchRow;

use super::*;
use crate::rows::{read_results, read_rows};
use std::collections::BTreeSet;

#[test]
fn wilson_matches_a_hand_computation() {
    // k = 3, n = 10, z = 1.96: centre (0.3 + 0.19208) / 1.38416 = 0.35551,
    // half 1.96 * sqrt(0.021 + 0.009604) / 1.38416 = 0.24772 -> [0.1078, 0.6032]
    let s = Share::wilson(3, 10);
    assert!((s.lo - 0.1078).abs() < 1e-4, "{s:?}");
    assert!((s.hi - 0.6032).abs() < 1e-4, "{s:?}");
    assert_eq!(s.display(), "30.0 % [10.8–60.3]");
    let z = Share::wilson(0, 10);
    assert_eq!(z.lo, 0.0);
    assert!((z.hi - 0.2775).abs() < 1e-4, "{z:?}");
    let a = Share::wilson(10, 10);
    assert!((a.lo - 0.7225).abs() < 1e-4 && a.hi == 1.0, "{a:?}");
}

#[test]
fn variant_order_and_labels() {
    let mut v = vec!["zz", "sa-lex-sd-zip", "aa", "sa", "sa-lex-zip"];
    v.sort_by_key(|v| variant_rank(v));
    assert_eq!(v, vec!["sa", "sa-lex-zip", "sa-lex-sd-zip", "aa", "zz"]);
    assert_eq!(label("sa-lex-zip-sd"), "SA-Lex (Zip > SD)");
    assert_eq!(label("mine"), "mine");
}

#[test]
fn relative_links() {
    let d = std::env::temp_dir().join(format!("rulesim-rel-{}", std::process::id()));
    std::fs::create_dir_all(d.join("out")).unwrap();
    std::fs::create_dir_all(d.join("rec/a")).unwrap();
    assert_eq!(
        relative(&d.join("out"), &d.join("rec/a/x.html")),
        "../rec/a/x.html"
    );
    assert_eq!(relative(&d, &d.join("rec/a/x.html")), "rec/a/x.html");
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/report")
        .join(name)
}

/// The report without its list of sources (file names differ between formats).
fn body(md: &str) -> String {
    md.lines()
        .filter(|l| !l.starts_with("Sources:"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn golden_numbers_from_the_fixture_shards() {
    let files = vec![fixture("shard_a.csv"), fixture("shard_b.csv")];
    let Merged {
        rows: merged,
        rules,
    } = merge(&files).unwrap();
    // version-1 files: the rules of their rows, those with columns of their own first
    assert_eq!(rules, ["zipper", "safe_distance", "collision"]);
    // 21 + 22 rows, one identical duplicate, one key failed in a and ok in b
    assert_eq!(merged.len(), 41);
    let rows: Vec<BatchRow> = merged.iter().map(|s| s.row.clone()).collect();
    let kept = rows
        .iter()
        .find(|r| r.key == "merge/s03/sa-lex-zip-sd/200/0")
        .unwrap();
    assert_eq!(kept.status, "ok");
    let stats = summarize(&rows, &rules);
    let got: Vec<(String, u32, usize, usize, Vec<usize>)> = stats
        .iter()
        .map(|g| {
            let k = metrics(g).iter().map(|(_, m)| m.k).collect();
            (g.variant.clone(), g.iterations, g.ok, g.failed, k)
        })
        .collect();
    // collision, success, zipper, safe_distance, collision rule
    assert_eq!(
        got,
        vec![
            ("sa".into(), 200, 10, 0, vec![1, 8, 3, 6, 1]),
            ("sa".into(), 500, 10, 0, vec![0, 9, 2, 5, 0]),
            ("sa-lex-zip-sd".into(), 200, 10, 0, vec![0, 10, 0, 1, 0]),
            ("sa-lex-zip-sd".into(), 500, 10, 1, vec![1, 9, 0, 2, 1]),
        ]
    );
    let titles: Vec<String> = metrics(&stats[0]).into_iter().map(|(t, _)| t).collect();
    assert_eq!(
        titles,
        [
            "Collision",
            "Success",
            "zipper violation",
            "safe_distance violation",
            "collision violation"
        ]
    );
    assert_eq!(stats[3].planning_ms_mean, Some(30.5));
    let md = markdown(&stats, &files, &[]);
    for line in [
        "| Variant | Iterations | Episodes (ok/failed) | Collision | Success | zipper violation | safe_distance violation | collision violation | Planning ms (mean) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
        "| SA | 200 | 10 (10/0) | 10.0 % [1.8–40.4] | 80.0 % [49.0–94.3] | 30.0 % [10.8–60.3] | 60.0 % [31.3–83.2] | 10.0 % [1.8–40.4] | 10.0 |",
        "| SA | 500 | 10 (10/0) | 0.0 % [0.0–27.8] | 90.0 % [59.6–98.2] | 20.0 % [5.7–51.0] | 50.0 % [23.7–76.3] | 0.0 % [0.0–27.8] | 25.0 |",
        "| SA-Lex (Zip > SD) | 200 | 10 (10/0) | 0.0 % [0.0–27.8] | 100.0 % [72.2–100.0] | 0.0 % [0.0–27.8] | 10.0 % [1.8–40.4] | 0.0 % [0.0–27.8] | 12.0 |",
        "| SA-Lex (Zip > SD) | 500 | 11 (10/1) | 10.0 % [1.8–40.4] | 90.0 % [59.6–98.2] | 0.0 % [0.0–27.8] | 20.0 % [5.7–51.0] | 10.0 % [1.8–40.4] | 30.5 |",
        "| Variant | Iterations | Collision | Success | zipper violation | safe_distance violation | collision violation |",
        "|---|---:|---:|---:|---:|---:|---:|",
        "| SA | 200 | 1/10 | 8/10 | 3/10 | 6/10 | 1/10 |",
        "- `merge/s11/sa-lex-zip-sd/500/0`: scenario merge/s11.toml: 3:1: unknown field `egoo`",
    ] {
        assert!(md.contains(line), "missing {line}\n{md}");
    }
    let svg = svg(&stats);
    // 5 panels (3 x 2) x 4 groups, every group has ok episodes
    assert_eq!(svg.matches(r#"class="panel""#).count(), 5);
    assert!(svg.contains(">zipper violation</text>"), "{svg}");
    assert!(svg.contains(r#"width="1864" height="762""#), "{svg}");
    assert_eq!(svg.matches(r#"class="bar""#).count(), 20);
    assert_eq!(svg.matches(r#"class="whisker""#).count(), 20);
    assert_eq!(svg.matches(r#"class="legend""#).count(), 2);

    // the same rows as Parquet shards give the same report
    let d = std::env::temp_dir().join(format!("rulesim-golden-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let pq: Vec<PathBuf> = files
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let p = d.join(format!("shard{i}.parquet"));
            let file = read_results(f).unwrap();
            crate::rows::write_parquet(&p, &file.layout, &file.rows).unwrap();
            p
        })
        .collect();
    let merged_pq = merge(&pq).unwrap();
    assert_eq!(merged_pq.rules, rules);
    let rows_pq: Vec<BatchRow> = merged_pq.rows.into_iter().map(|s| s.row).collect();
    // today's version has every rule's columns: a failed row reads back with 0 and no tick
    let mut filled = rows.clone();
    for r in filled.iter_mut() {
        for rule in &rules {
            r.violations.entry(rule.clone()).or_default();
        }
    }
    assert_eq!(rows_pq, filled);
    let stats_pq = summarize(&rows_pq, &rules);
    assert_eq!(body(&markdown(&stats_pq, &pq, &[])), body(&md));
    assert_eq!(crate::report::svg(&stats_pq), svg);
}

#[test]
fn committed_parquet_fixture_matches_its_csv() {
    // shard_b.parquet is shard_b.csv written by write_parquet of result-row version 1 (used
    // by the e2e test; kept as it was: a file of that version)
    let csv_rows = read_rows(&fixture("shard_b.csv")).unwrap();
    assert_eq!(read_rows(&fixture("shard_b.parquet")).unwrap(), csv_rows);
}

#[test]
fn a_rule_beyond_the_papers_gets_its_column_panel_and_link() {
    let mut rows = read_rows(&fixture("shard_a.csv")).unwrap();
    rows.retain(|r| r.status == "ok" && r.variant == "sa" && r.iterations == 200);
    let n = rows.len();
    for (i, r) in rows.iter_mut().enumerate() {
        r.violations.insert(
            "keep_lane".into(),
            rulesim_schemas::batch::RuleViolations {
                count: u32::from(i < 2),
                first_tick: (i < 2).then_some(12),
            },
        );
    }
    let rules: Vec<String> = ["zipper", "safe_distance", "collision", "keep_lane"]
        .map(String::from)
        .into();
    let stats = summarize(&rows, &rules);
    assert_eq!(stats[0].rule("keep_lane"), Some(Share::wilson(2, n)));
    let md = markdown(&stats, &[], &[]);
    assert!(
        md.contains("| collision violation | keep_lane violation | Planning ms (mean) |"),
        "{md}"
    );
    assert!(md.contains(&format!(" 2/{n} |\n")), "{md}");
    let svg = svg(&stats);
    assert_eq!(svg.matches(r#"class="panel""#).count(), 6);
    assert!(svg.contains(">keep_lane violation</text>"), "{svg}");
    // a violation of it links the episode's viewer page
    let d = std::env::temp_dir().join(format!("rulesim-keep-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let file = d.join("results.csv");
    let mut row = rows[0].clone();
    row.violations.retain(|r, _| r == "keep_lane");
    row.collided = false;
    row.recording = "r0.rsrec".into();
    std::fs::write(d.join("r0.html"), "<html></html>").unwrap();
    let links = violation_links(&[Sourced { row, file }], &rules, &d);
    assert_eq!(links.len(), 1);
    assert_eq!(links[0].what, "keep_lane 1");
    std::fs::remove_dir_all(&d).unwrap();
}

fn event(rule: &str, tick: u64, at_end: bool) -> rulesim_schemas::ViolationEvent {
    rulesim_schemas::ViolationEvent {
        rule: rule.into(),
        tick,
        agents: vec![3],
        at_end,
    }
}

#[test]
fn start_tells_initial_from_later_violations_of_every_rule() {
    let set = |v: &[&str]| {
        v.iter()
            .map(|s| s.to_string())
            .collect::<BTreeSet<String>>()
    };
    let s = Start::of(&[event("safe_distance", 0, false), event("zipper", 9, false)]);
    assert_eq!(
        s,
        Start {
            initial: set(&["safe_distance"]),
            later: set(&["zipper"])
        }
    );
    let s = Start::of(&[event("zipper", 0, false), event("safe_distance", 4, false)]);
    assert_eq!(
        (s.initial, s.later),
        (set(&["zipper"]), set(&["safe_distance"]))
    );
    // a final transit at tick 0 (an episode of no steps) is not the initial state's verdict
    let s = Start::of(&[event("safe_distance", 0, true)]);
    assert_eq!((s.initial, s.later), (set(&[]), set(&["safe_distance"])));
    assert_eq!(Start::of(&[]), Start::default());
}

/// A recording of `events` written to `path`.
fn write_recording(path: &Path, events: Vec<rulesim_schemas::ViolationEvent>) {
    use rulesim_schemas::recording::{Recording, RecordingHeader, SimParams, TickRecord};
    let rec = Recording {
        header: RecordingHeader {
            tool_version: "0.1.0".into(),
            scenario_path: "s.toml".into(),
            scenario_text: String::new(),
            map_path: "m.toml".into(),
            map_text: String::new(),
            seed: 0,
            params: SimParams::default(),
            planner: "idm".into(),
            initial_digest: 0,
            rules: None,
        },
        // ten steps: a violation is written after the step that found it
        ticks: (0..10)
            .map(|tick| TickRecord {
                tick,
                action: rulesim_schemas::EgoAction::Macro(rulesim_schemas::MacroAction::GapKeeping),
                digest: tick,
            })
            .collect(),
        end: None,
        violations: events,
        truncated: false,
    };
    std::fs::write(path, rec.encode()).unwrap();
}

#[test]
fn initial_state_shares_come_from_the_recordings_and_only_when_all_were_read() {
    let d = std::env::temp_dir().join(format!("rulesim-starts-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let file = d.join("results.csv");
    let mut rows: Vec<Sourced> = read_rows(&fixture("shard_a.csv"))
        .unwrap()
        .into_iter()
        .filter(|r| r.variant == "sa" && r.iterations == 200 && r.status == "ok")
        .map(|row| Sourced {
            row,
            file: file.clone(),
        })
        .collect();
    assert!(rows.len() >= 3, "fixture has {} rows", rows.len());
    // the first episode starts unsafe, the second becomes unsafe later, the rest stay safe;
    // recordings relative to the results file's folder
    for (i, s) in rows.iter_mut().enumerate() {
        let name = format!("r{i}.rsrec");
        let events = match i {
            0 => vec![event("safe_distance", 0, false)],
            1 => vec![event("safe_distance", 7, false)],
            _ => vec![],
        };
        write_recording(&d.join(&name), events);
        s.row.recording = name;
    }
    let plain: Vec<BatchRow> = rows.iter().map(|s| s.row.clone()).collect();
    let starts = read_starts(&rows);
    assert_eq!(starts.len(), rows.len());
    let rules = ["zipper".to_string(), "safe_distance".to_string()];
    let g = &summarize_with(&plain, &rules, &starts)[0];
    let n = rows.len();
    // every rule gets the split, none by its name
    let split: Vec<(&str, Share, Share)> = g
        .starts
        .as_ref()
        .unwrap()
        .iter()
        .map(|s| (s.rule.as_str(), s.initial, s.later))
        .collect();
    assert_eq!(
        split,
        [
            ("zipper", Share::wilson(0, n), Share::wilson(0, n)),
            ("safe_distance", Share::wilson(1, n), Share::wilson(1, n))
        ]
    );
    let md = markdown(std::slice::from_ref(g), std::slice::from_ref(&file), &[]);
    assert!(md.contains("## Violations and the initial state"), "{md}");
    assert!(
        md.contains(
            "| zipper: initial | zipper: later | safe_distance: initial | safe_distance: later |"
        ),
        "{md}"
    );
    assert!(
        md.contains(&format!(
            "| 0/{n} (0.0 %) | 0/{n} (0.0 %) | 1/{n} ({:.1} %) | 1/{n} ({:.1} %) |",
            100.0 / n as f64,
            100.0 / n as f64
        )),
        "{md}"
    );

    // one recording of an older version: that group's shares stay unknown
    std::fs::write(d.join("r2.rsrec"), b"RSIMREC\0\x02\0\0\0").unwrap();
    let starts = read_starts(&rows);
    assert_eq!(starts.len(), rows.len() - 1);
    let g = &summarize_with(&plain, &rules, &starts)[0];
    assert_eq!(g.starts, None);
    assert!(!markdown(std::slice::from_ref(g), &[file], &[]).contains("initial state"));
    // without recordings, summarize leaves them out too
    assert!(summarize(&plain, &rules)[0].starts.is_none());
    // nor without rules
    let g = &summarize_with(&plain, &[], &starts)[0];
    assert!(!markdown(std::slice::from_ref(g), &[], &[]).contains("initial state"));
    std::fs::remove_dir_all(&d).unwrap();
}
