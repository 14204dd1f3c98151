//! Rule sets, LTL evaluators and the scripted ego as a user drives them: `rulesim rules check`,
//! `rulesim run --rules/--no-rules --planner script:PATH`, violations in results, recordings
//! and replays.

use rulesim_e2e::{hand_scenario_count, rulesim, scratch, stderr, stdout};
use rulesim_schemas::recording::{Frame, Recording, encode_frame, encode_preamble};

fn ok_json(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
    serde_json::from_str(stdout(o).trim())
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

fn failed(o: &std::process::Output) -> String {
    assert!(!o.status.success(), "expected failure, got: {}", stdout(o));
    let e = stderr(o);
    assert!(e.starts_with("error: "), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
    e
}

const MERGE: &str = "scenarios/rules/merge.toml";

#[test]
fn rules_check_reports_automata_and_errors_with_positions() {
    let o = rulesim(&["rules", "check", MERGE]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("rule set 'merge' is valid, 3 rules"),
        "{text}"
    );
    assert!(
        text.contains("zipper: 4 states, 7 atoms, 2 agent placeholders, safety"),
        "{text}"
    );
    let j = ok_json(&rulesim(&["rules", "check", MERGE, "--json"]));
    let rules = j["rules"].as_array().unwrap();
    assert_eq!(rules.len(), 3);
    assert_eq!(rules[1]["name"], "safe_distance");
    assert_eq!(rules[1]["states"], 2);

    let dir = scratch("rules_check");
    let bad = dir.join("bad.toml");
    let head = "format = \"rulesim-rules\"\nversion = 1\nname = \"bad\"\n[[rules]]\nname = \"x\"\n";
    std::fs::write(&bad, format!("{head}formula = \"G (sd_front U)\"\n")).unwrap();
    let e = failed(&rulesim(&["rules", "check", bad.to_str().unwrap()]));
    assert!(
        e.contains("bad.toml:6:25: rule 'x': expected an operand"),
        "{e}"
    );
    std::fs::write(&bad, format!("{head}formula = \"G !tailgating\"\n")).unwrap();
    let e = failed(&rulesim(&["rules", "check", bad.to_str().unwrap()]));
    assert!(
        e.contains(
            "bad.toml:6:15: rule 'x': unknown label 'tailgating'; known labels: in_direct_front#k"
        ),
        "{e}"
    );
    std::fs::write(
        &bad,
        format!("{head}formula = \"G sd_front\"\nweight = 1.0\n"),
    )
    .unwrap();
    let e = failed(&rulesim(&["rules", "check", bad.to_str().unwrap()]));
    assert!(
        e.contains("bad.toml:7:10: weight must be a finite penalty <= 0"),
        "{e}"
    );
    let e = failed(&rulesim(&[
        "rules",
        "check",
        dir.join("missing.toml").to_str().unwrap(),
    ]));
    assert!(e.contains("cannot read rule set"), "{e}");
}

#[test]
fn scripted_egos_give_the_expected_violations() {
    // (scenario, script, rule set, rule, violated)
    let merge = "scenarios/rules/merge.toml";
    let simple = "scenarios/rules/merge_simple.toml";
    let cases = [
        // following a leader through the merge with nobody waiting: no zipper violation...
        ("zipper_follow", "gap_keeping", merge, "zipper", false),
        // ...but one of rule-monitoring's grid-world formula
        (
            "zipper_follow",
            "gap_keeping",
            simple,
            "zipper_simple",
            true,
        ),
        ("zipper_let_in", "let_in", merge, "zipper", false),
        ("zipper_let_in", "let_in", simple, "zipper_simple", false),
        // a vehicle waits at the lane end beside the gap: cutting it off violates, letting it
        // in does not
        ("zipper_waiting", "cut_off", merge, "zipper", true),
        ("zipper_waiting", "let_waiting_in", merge, "zipper", false),
        ("tailgating", "tailgate", merge, "safe_distance", true),
        ("crash", "accelerate", merge, "collision", true),
    ];
    for (scenario, script, rules, rule, violated) in cases {
        let r = ok_json(&rulesim(&[
            "run",
            "--scenario",
            &format!("scenarios/scripted/{scenario}.toml"),
            "--planner",
            &format!("script:scenarios/scripted/{script}.txt"),
            "--rules",
            rules,
            "--json",
        ]));
        let n = r["violations"][rule].as_u64().unwrap();
        assert_eq!(
            n > 0,
            violated,
            "{scenario} with {rules}: {rule} = {n} in {}",
            r["violations"]
        );
        assert_eq!(
            r["violation_first_tick"][rule].is_null(),
            !violated,
            "{scenario}"
        );
        assert!(r["planner"].as_str().unwrap().starts_with("script:"));
    }
}

/// The scripted tailgater run with the bundled rules and recorded into a scratch folder of
/// `test`: its result and the recording's path.
fn record_tailgating(test: &str) -> (serde_json::Value, std::path::PathBuf) {
    let rec = scratch(test).join("tailgate.rsrec");
    let r = ok_json(&rulesim(&[
        "run",
        "--scenario",
        "scenarios/scripted/tailgating.toml",
        "--planner",
        "script:scenarios/scripted/tailgate.txt",
        "--record",
        rec.to_str().unwrap(),
        "--json",
    ]));
    (r, rec)
}

#[test]
fn an_unsafe_start_is_a_violation_at_tick_0_in_results_and_recordings() {
    // the tailgating ego starts too close behind its leader: the initial state (tick 0) is
    // read before the first action
    let (r, rec) = record_tailgating("rules_initial");
    assert_eq!(r["violation_first_tick"]["safe_distance"], 0, "{r}");
    let first = &r["violation_events"][0];
    assert_eq!(
        (first["rule"].as_str(), first["tick"].as_u64()),
        (Some("safe_distance"), Some(0))
    );
    // the recording carries it and replay re-finds it (replay compares every event)
    let back = Recording::decode(&std::fs::read(&rec).unwrap()).unwrap();
    assert_eq!(
        (back.violations[0].rule.as_str(), back.violations[0].tick),
        ("safe_distance", 0)
    );
    let rep = ok_json(&rulesim(&["replay", rec.to_str().unwrap(), "--json"]));
    assert_eq!(
        rep["violations"],
        r["violation_events"].as_array().unwrap().len(),
        "{rep}"
    );
}
#[test]
fn rule_options_and_script_errors() {
    let dir = scratch("rule_options");
    let scenario = "scenarios/scripted/tailgating.toml";
    let script = "script:scenarios/scripted/tailgate.txt";
    let none = ok_json(&rulesim(&[
        "run",
        "--scenario",
        scenario,
        "--planner",
        script,
        "--no-rules",
        "--json",
    ]));
    assert_eq!(none["violations"], serde_json::json!({}));
    assert_eq!(none["rule_set"], serde_json::Value::Null);
    // a custom rule set with a shorter reaction time sees fewer unsafe steps
    let custom = dir.join("quick.toml");
    std::fs::write(
        &custom,
        "format = \"rulesim-rules\"\nversion = 1\nname = \"quick\"\n[labels]\nsd_reaction_time_s = 0.1\n\
         [[rules]]\nname = \"sd\"\nformula = \"G sd_front\"\n",
    )
    .unwrap();
    let full = ok_json(&rulesim(&[
        "run",
        "--scenario",
        scenario,
        "--planner",
        script,
        "--json",
    ]));
    let quick = ok_json(&rulesim(&[
        "run",
        "--scenario",
        scenario,
        "--planner",
        script,
        "--rules",
        custom.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(quick["rule_set"], "quick");
    let (q, f) = (
        quick["violations"]["sd"].as_u64().unwrap(),
        full["violations"]["safe_distance"].as_u64().unwrap(),
    );
    assert!(q < f, "δ = 0.1 s: {q}, δ = 1 s: {f}");
    // the trajectory does not depend on the rules
    assert_eq!(quick["final_digest"], full["final_digest"]);
    assert_eq!(none["final_digest"], full["final_digest"]);

    let e = failed(&rulesim(&[
        "run",
        "--scenario",
        scenario,
        "--planner",
        script,
        "--rules",
        MERGE,
        "--no-rules",
    ]));
    assert!(e.contains("exclude each other"), "{e}");
    let bad = dir.join("bad.txt");
    std::fs::write(&bad, "keep_0 x3\nkeep_7\n").unwrap();
    let e = failed(&rulesim(&[
        "run",
        "--scenario",
        scenario,
        "--planner",
        &format!("script:{}", bad.display()),
    ]));
    assert!(
        e.contains("bad.txt:2:1: unknown macro action 'keep_7'"),
        "{e}"
    );
    // an unknown planner names the table of built-in planners and the variants
    let o = rulesim(&["run", "--scenario", scenario, "--planner", "magic"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains(
            "unknown planner 'magic', expected idm, constant, mobil, script:PATH, \
             mcts[:VARIANT[:ITERATIONS]] or a variant's name (sa, sa-lex,"
        ),
        "{}",
        stderr(&o)
    );
    // a script that runs out ends the episode as aborted, with the reason
    std::fs::write(&bad, "keep_0 x3\n").unwrap();
    let r = ok_json(&rulesim(&[
        "run",
        "--scenario",
        scenario,
        "--planner",
        &format!("script:{}", bad.display()),
        "--json",
    ]));
    assert_eq!(r["outcome"], "aborted");
    assert!(
        r["reason"].as_str().unwrap().contains("ran out at tick 3"),
        "{}",
        r["reason"]
    );
}

#[test]
fn every_bundled_scenario_reports_violation_counts() {
    let o = rulesim(&[
        "run",
        "--scenario",
        "scenarios/hand",
        "--planner",
        "mobil",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), hand_scenario_count());
    let mut zipper = 0;
    for r in &lines {
        for rule in ["zipper", "safe_distance", "collision"] {
            assert!(
                r["violations"][rule].is_u64(),
                "{}: {rule} in {}",
                r["scenario"],
                r["violations"]
            );
        }
        let events = r["violation_events"].as_array().unwrap().len() as u64;
        let total: u64 = r["violations"]
            .as_object()
            .unwrap()
            .values()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(events, total, "{}", r["scenario"]);
        zipper += u64::from(r["violations"]["zipper"].as_u64().unwrap() > 0);
    }
    assert!(
        zipper >= 1,
        "MOBIL never violates the zipper rule on the bundled set?"
    );
}

#[test]
fn recordings_carry_the_violation_timeline_and_replay_checks_it() {
    let (r, rec) = record_tailgating("rules_replay");
    let dir = rec.parent().unwrap().to_path_buf();
    let back = Recording::decode(&std::fs::read(&rec).unwrap()).unwrap();
    let total: u64 = r["violations"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(back.violations.len() as u64, total);
    assert_eq!(
        back.header.rules.as_ref().unwrap().path,
        "<bundled scenarios/rules/merge.toml>"
    );
    let rep = ok_json(&rulesim(&["replay", rec.to_str().unwrap(), "--json"]));
    assert_eq!(rep["violations"], total);

    // drop one violation from the timeline: replay finds the difference
    let mut tampered = back.clone();
    tampered.violations.remove(3);
    let bad = dir.join("tampered.rsrec");
    std::fs::write(&bad, tampered.encode()).unwrap();
    let e = failed(&rulesim(&["replay", bad.to_str().unwrap()]));
    assert!(e.contains("replay diverged in rule violation 4"), "{e}");

    // a recording without rules replays without evaluators
    let mut plain = back.clone();
    plain.header.rules = None;
    plain.violations.clear();
    let mut bytes = encode_preamble();
    bytes.extend(encode_frame(&Frame::Header(plain.header.clone())));
    for t in &plain.ticks {
        bytes.extend(encode_frame(&Frame::Tick(*t)));
    }
    let p = dir.join("plain.rsrec");
    std::fs::write(&p, bytes).unwrap();
    let rep = ok_json(&rulesim(&["replay", p.to_str().unwrap(), "--json"]));
    assert_eq!(rep["violations"], 0);
    assert_eq!(rep["truncated"], false);
}

#[test]
fn rules_lint_finds_the_zipper_rules_loophole_and_nothing_in_the_others() {
    let o = rulesim(&["rules", "lint", MERGE]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1, "{text}");
    assert!(
        lines[0].starts_with(
            "scenarios/rules/merge.toml:23: postponable: zipper: keeping merged_ego false"
        ),
        "{text}"
    );
    assert!(lines[0].contains("liveness part (F merged_ego)"), "{text}");
    let j = ok_json(&rulesim(&["rules", "lint", MERGE, "--json"]));
    let rules = j["rules"].as_array().unwrap();
    assert_eq!(rules.len(), 3);
    assert_eq!(rules[0]["name"], "zipper");
    assert_eq!(rules[0]["findings"][0]["kind"], "postponable");
    assert_eq!(
        rules[0]["findings"][0]["labels"],
        serde_json::json!(["merged_ego"])
    );
    for r in &rules[1..] {
        assert_eq!(r["findings"], serde_json::json!([]), "{r}");
    }
    assert_eq!(j["findings"], serde_json::json!([]), "{j}");
    // the two examples, and a file that does not parse
    let d = scratch("rules_lint");
    let f = d.join("r.toml");
    std::fs::write(
        &f,
        "format = \"rulesim-rules\"\nversion = 1\nname = \"t\"\n\n[[rules]]\nname = \"never_ok\"\n\
         formula = \"G(sd_front & !sd_front)\"\nweight = -1.0\n\n[[rules]]\nname = \"always_ok\"\n\
         formula = \"G((merged_ego & !merged_ego) -> collide)\"\nweight = -1.0\n",
    )
    .unwrap();
    let o = rulesim(&["rules", "lint", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.contains("r.toml:6: always_violated: never_ok"),
        "{text}"
    );
    assert!(
        text.contains("r.toml:11: never_violable: always_ok"),
        "{text}"
    );
    // label parameters nothing reads: set-wide (no rule reads it) and a rule's own
    std::fs::write(
        &f,
        "format = \"rulesim-rules\"\nversion = 1\nname = \"t\"\n[labels]\nnear_distance_m = 5.0\n\
         [[rules]]\nname = \"sd\"\nformula = \"G sd_front\"\n\
         labels = { lane_end_distance_m = 40.0, sd_reaction_time_s = 2.0 }\n",
    )
    .unwrap();
    let o = rulesim(&["rules", "lint", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert_eq!(
        text.trim_end(),
        format!(
            "{0}:5:19: unused_parameter: the rule set's [labels] sets `near_distance_m`, which no label of any rule reads (it is read by near)\n\
             {0}:9:34: unused_parameter: rule 'sd' sets `lane_end_distance_m`, which no label of the rule reads (it is read by at_lane_end)",
            f.display()
        ),
        "{text}"
    );
    let j = ok_json(&rulesim(&["rules", "lint", f.to_str().unwrap(), "--json"]));
    assert_eq!(j["findings"][0]["kind"], "unused_parameter");
    assert_eq!(j["findings"][0]["labels"], serde_json::json!(["near"]));
    assert_eq!(j["rules"][0]["findings"][0]["kind"], "unused_parameter");
    assert_eq!(
        j["rules"][0]["findings"][0]["labels"],
        serde_json::json!(["at_lane_end"])
    );
    std::fs::write(&f, "format = \"rulesim-rules\"\nversion = 1\nname = \"t\"\n\n[[rules]]\nname = \"x\"\nformula = \"G((\"\nweight = -1.0\n").unwrap();
    let e = failed(&rulesim(&["rules", "lint", f.to_str().unwrap()]));
    assert!(e.contains("r.toml:7:"), "{e}");
}

#[test]
fn rules_lint_counts_what_a_scenario_set_activates_violates_and_leaves_pending() {
    let d = scratch("rules_lint_coverage");
    let f = d.join("r.toml");
    let merge = std::fs::read_to_string(rulesim_e2e::root().join(MERGE)).unwrap();
    // a rule idm never exercises: it keeps its lane
    std::fs::write(
        &f,
        format!(
            "{merge}\n[[rules]]\nname = \"calm_change\"\nformula = \"G !(collide & lane_change)\"\nweight = -1.0\n"
        ),
    )
    .unwrap();
    let j = ok_json(&rulesim(&[
        "rules",
        "lint",
        f.to_str().unwrap(),
        "--scenarios",
        "scenarios/hand",
        "--json",
    ]));
    // the violations as `rulesim run` counts them, episode by episode
    let o = rulesim(&[
        "run",
        "--scenario",
        "scenarios/hand",
        "--in-process",
        "--json",
        "--rules",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let results: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(results.len(), hand_scenario_count());
    for r in j["rules"].as_array().unwrap() {
        let name = r["name"].as_str().unwrap();
        let c = &r["coverage"];
        let violated = results
            .iter()
            .filter(|x| x["violations"][name].as_u64().unwrap_or(0) > 0)
            .count() as u64;
        assert_eq!(
            c["episodes"].as_u64(),
            Some(hand_scenario_count() as u64),
            "{r}"
        );
        assert_eq!(c["violated"].as_u64(), Some(violated), "{name}: {r}");
        assert!(c["activated"].as_u64() >= Some(violated), "{r}");
    }
    let by = |n: &str| {
        j["rules"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["name"] == n)
            .unwrap()["coverage"]
            .clone()
    };
    assert!(
        by("zipper")["activated"].as_u64().unwrap() > by("zipper")["violated"].as_u64().unwrap()
    );
    assert_eq!(by("calm_change")["activated"], 0);
    let o = rulesim(&[
        "rules",
        "lint",
        f.to_str().unwrap(),
        "--scenarios",
        "scenarios/hand",
    ]);
    let text = stdout(&o);
    assert!(
        text.contains("coverage: calm_change activated in 0 of 12 episodes of scenarios/hand, violated in 0, pending at the end in 0: never activated, this set does not test it"),
        "{text}"
    );
}
