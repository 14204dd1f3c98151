//! MCTS variants on the bundled scenarios, in-process.

#![allow(clippy::print_stderr)]

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rulesim_mcts::{MctsConfig, MctsPlanner, VariantDef, VariantSet};
use rulesim_schemas::map::MapFile;
use rulesim_schemas::recording::SimParams;
use rulesim_schemas::{Outcome, ScenarioFile, SourceText};
use rulesim_world::{Episode, RuleBook, build_episode};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(rel: &str) -> SourceText {
    SourceText::new(rel, std::fs::read_to_string(root().join(rel)).unwrap())
}

fn book() -> Arc<RuleBook> {
    Arc::new(RuleBook::load(&read("scenarios/rules/merge.toml")).unwrap())
}

fn episode(rel: &str) -> Episode {
    let map = MapFile::parse(&read("scenarios/maps/merging_mt.toml")).unwrap();
    let sc = ScenarioFile::parse(&read(rel)).unwrap();
    build_episode(&map, &sc, 0, SimParams::default())
        .unwrap()
        .with_rules(book())
        .unwrap()
}

fn hand() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root().join("scenarios/hand"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            format!(
                "scenarios/hand/{}",
                p.file_name().unwrap().to_string_lossy()
            )
        })
        .collect();
    v.sort();
    v
}

/// Runs a variant on every bundled scenario; returns per scenario (outcome, zipper, sd, collision
/// rule violations).
fn run_all(variant: &str, iterations: u32) -> Vec<(String, Outcome, u32, u32, u32)> {
    hand()
        .into_iter()
        .map(|s| {
            let mut e = episode(&s);
            let cfg = MctsConfig {
                iterations,
                ..MctsConfig::default()
            };
            let mut p = MctsPlanner::new(cfg, v(variant), Some(book()), e.goal().clone()).unwrap();
            e.run(&mut p, &mut |_, _, _, _| {});
            let t = e.ltl().unwrap().tallies();
            (s, e.outcome().unwrap(), t[0].count, t[1].count, t[2].count)
        })
        .collect()
}

#[test]
fn zipper_variants_obey_the_zipper_rule_and_sa_does_not() {
    let sa = run_all("sa", 200);
    let zs = run_all("sa-lex-zip-sd", 200);
    for (v, rows) in [("sa", &sa), ("sa-lex-zip-sd", &zs)] {
        for (s, o, z, sd, c) in rows.iter() {
            eprintln!("{v:14} {s:48} {o:9} zipper {z} safe_distance {sd} collision {c}");
        }
    }
    let clean = zs
        .iter()
        .filter(|r| r.2 == 0 && r.1 != Outcome::Collision)
        .count();
    assert!(
        clean >= 8,
        "sa-lex-zip-sd: {clean} of 10 without zipper violation and collision"
    );
    assert!(zs.iter().all(|r| r.1 != Outcome::Aborted));
    let sa_zipper = sa.iter().filter(|r| r.2 > 0).count();
    assert!(sa_zipper >= 1, "sa never violated the zipper rule");
    assert!(
        sa_zipper > zs.iter().filter(|r| r.2 > 0).count(),
        "the zipper penalty makes a difference"
    );
}

/// A bundled variant.
#[allow(dead_code)]
fn v(name: &str) -> &'static VariantDef {
    VariantSet::bundled().get(name).expect("a bundled variant")
}
