//! The real `ltlf` binary: both commands, their formats and the error paths.

use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::{Command, Output};

const ZIPPER: &str = "(in_direct_front#0 & !merged_ego & (in_direct_front#0 | merged#0) U merged_ego) -> G(merged_ego & merged#0 -> !in_direct_front#0)";

fn ltlf(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ltlf"))
        .args(args)
        .output()
        .expect("run ltlf")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

/// A unique temporary file with `content`.
fn temp_file(name: &str, content: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rulesim-rules-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, content).unwrap();
    p
}

/// The JSON values of the output's lines.
fn json_lines(o: &Output) -> Vec<Value> {
    stdout(o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn assert_one_line_error(o: &Output, needle: &str) {
    assert!(!o.status.success(), "expected failure, got {:?}", o.status);
    let err = stderr(o);
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one-line cause: {err}");
    assert!(err.contains(needle), "stderr {err:?} lacks {needle:?}");
}

#[test]
fn dfa_json_of_g_a() {
    let o = ltlf(&["dfa", "G a"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.starts_with("{\"atoms\": "), "{text}");
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        v,
        json!({
            "atoms": ["a"], "states": 2, "initial": 0, "accepting": [0], "dead": [1],
            "resets": [[1, 0]], "safety": true,
            "transitions": [[0, 0, 1], [0, 1, 0], [1, 0, 1], [1, 1, 1]]
        })
    );
}

#[test]
fn dfa_json_of_the_zipper_rule_uses_atom_bits() {
    let o = ltlf(&["dfa", ZIPPER, "--format", "json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    let atoms: Vec<&str> = v["atoms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert_eq!(atoms, ["in_direct_front#0", "merged#0", "merged_ego"]);
    let n = v["states"].as_u64().unwrap();
    let trans = v["transitions"].as_array().unwrap();
    assert_eq!(
        trans.len() as u64,
        n * 8,
        "complete: every state has 8 letters"
    );
    let step = |q: u64, l: u64| -> u64 {
        trans
            .iter()
            .find(|t| t[0] == q && t[1] == l)
            .map(|t| t[2].as_u64().unwrap())
            .unwrap()
    };
    // (merged_ego, merged#0, in_direct_front#0) -> letter bits over `atoms`.
    let letter = |s: &str| -> u64 {
        let b: Vec<bool> = s.chars().map(|c| c == 'T').collect();
        (b[2] as u64) | (b[1] as u64) << 1 | (b[0] as u64) << 2
    };
    let dead: Vec<u64> = v["dead"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    let mut q = v["initial"].as_u64().unwrap();
    for s in ["FFT", "FTF"] {
        q = step(q, letter(s));
        assert!(!dead.contains(&q));
    }
    q = step(q, letter("TTT"));
    assert!(dead.contains(&q), "FFT, FTF, TTT violates");
}

#[test]
fn dfa_dot() {
    let o = ltlf(&["dfa", "G(a -> X[!] b)", "--format", "dot"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.starts_with("digraph dfa {"), "{text}");
    assert!(text.contains("doublecircle"));
    assert!(text.contains("(dead)"));
    assert!(text.contains("start -> 0;"));
    assert!(text.trim_end().ends_with('}'));
}

#[test]
fn dfa_parse_error_names_the_column() {
    let o = ltlf(&["dfa", "G (a & )"]);
    assert_one_line_error(&o, "column 8");
    assert!(stderr(&o).contains("expected an operand"));
}

#[test]
fn dfa_unknown_format_is_a_usage_error() {
    let o = ltlf(&["dfa", "G a", "--format", "svg"]);
    assert!(!o.status.success());
    assert!(!stderr(&o).contains("panicked"));
}

fn trace(steps: &[&str]) -> String {
    let steps: Vec<Value> = steps
        .iter()
        .map(|s| {
            let b: Vec<bool> = s.chars().map(|c| c == 'T').collect();
            json!({"merged_ego": b[0], "merged#0": b[1], "in_direct_front#0": b[2]})
        })
        .collect();
    serde_json::to_string(&steps).unwrap()
}

#[test]
fn monitor_zipper_cases() {
    let lines = [
        trace(&["FFT", "FTF", "TTT"]),
        trace(&["FFT", "FTF", "FTF", "TTF"]),
        trace(&["FFF", "FFT", "FTT", "TTT"]),
        trace(&["FFT", "FTT", "FTF", "TTF", "TTT"]),
        "[]".to_string(),
    ];
    let f = temp_file("zipper.jsonl", &(lines.join("\n") + "\n"));
    let o = ltlf(&["monitor", ZIPPER, "--traces", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = json_lines(&o);
    assert_eq!(
        out,
        [
            json!({"penalties": [0.0, 0.0, -1.0], "violations": 1, "final_penalty": 0.0}),
            json!({"penalties": [0.0, 0.0, 0.0, 0.0], "violations": 0, "final_penalty": 0.0}),
            json!({"penalties": [0.0, 0.0, 0.0, 0.0], "violations": 0, "final_penalty": 0.0}),
            json!({"penalties": [0.0, 0.0, 0.0, 0.0, -1.0], "violations": 1, "final_penalty": 0.0}),
            json!({"penalties": [], "violations": 0, "final_penalty": 0.0}),
        ]
    );
    assert!(stdout(&o).starts_with("{\"penalties\": "));
}

#[test]
fn monitor_weight_and_final_penalty() {
    let f = temp_file(
        "f.jsonl",
        "[{\"label\": false}, {\"label\": false}]\n[{\"label\": true}]\n[]\n",
    );
    let path = f.to_str().unwrap();
    for (args, w) in [
        (vec!["--weight", "-2.5"], -2.5),
        (vec!["--weight=-3"], -3.0),
        (vec![], -1.0),
    ] {
        let mut a = vec!["monitor", "F label", "--traces", path];
        a.extend(args);
        let o = ltlf(&a);
        assert!(o.status.success(), "{}", stderr(&o));
        let out = json_lines(&o);
        assert_eq!(
            out,
            [
                json!({"penalties": [0.0, 0.0], "violations": 0, "final_penalty": w}),
                json!({"penalties": [0.0], "violations": 0, "final_penalty": 0.0}),
                json!({"penalties": [], "violations": 0, "final_penalty": w}),
            ]
        );
    }
    // G label with repeated violations and extra keys ignored.
    let f = temp_file(
        "g.jsonl",
        "[{\"label\": true, \"other\": 1}, {\"label\": false}, {\"label\": false}]\n",
    );
    let o = ltlf(&["monitor", "G label", "--traces", f.to_str().unwrap()]);
    assert_eq!(
        serde_json::from_str::<Value>(stdout(&o).trim()).unwrap(),
        json!({"penalties": [0.0, -1.0, -1.0], "violations": 2, "final_penalty": 0.0})
    );
}

#[test]
fn monitor_malformed_line_reports_its_number() {
    let f = temp_file("bad.jsonl", "[{\"a\": true}]\n\n[{\"a\": tru]\n");
    let o = ltlf(&["monitor", "G a", "--traces", f.to_str().unwrap()]);
    assert_one_line_error(&o, "line 3");
    assert!(stderr(&o).contains("malformed"));
    let f = temp_file("notarray.jsonl", "{\"a\": true}\n");
    let o = ltlf(&["monitor", "G a", "--traces", f.to_str().unwrap()]);
    assert_one_line_error(&o, "line 1");
    let f = temp_file("notbool.jsonl", "[{\"a\": 1}]\n");
    let o = ltlf(&["monitor", "G a", "--traces", f.to_str().unwrap()]);
    assert_one_line_error(&o, "expected true or false");
}

#[test]
fn monitor_missing_atom_is_named() {
    let f = temp_file("missing.jsonl", "[{\"a\": true}, {\"a\": true}]\n");
    let o = ltlf(&[
        "monitor",
        "G(a -> merged#0)",
        "--traces",
        f.to_str().unwrap(),
    ]);
    assert_one_line_error(&o, "`merged#0`");
    assert!(stderr(&o).contains("line 1"));
}

#[test]
fn monitor_other_errors() {
    let o = ltlf(&["monitor", "G a", "--traces", "/nonexistent/traces.jsonl"]);
    assert_one_line_error(&o, "cannot read traces file");
    let f = temp_file("ok.jsonl", "[]\n");
    let o = ltlf(&[
        "monitor",
        "G a",
        "--traces",
        f.to_str().unwrap(),
        "--weight",
        "2",
    ]);
    assert_one_line_error(&o, "weight");
    let o = ltlf(&["monitor", "G a U", "--traces", f.to_str().unwrap()]);
    assert_one_line_error(&o, "column 6");
}

#[test]
fn eval_gives_the_truth_at_every_position() {
    let f = temp_file(
        "eval.jsonl",
        "[{\"a\": true}, {\"a\": true}, {\"a\": false}, {\"a\": true}]\n[]\n",
    );
    let o = ltlf(&["eval", "G(a -> Y a)", "--traces", f.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = json_lines(&o);
    assert_eq!(
        out,
        [
            json!({"truth": [false, false, false, false], "holds": false}),
            json!({"truth": [], "holds": true}),
        ]
    );
    let o = ltlf(&["eval", "a -> Y a", "--traces", f.to_str().unwrap()]);
    let first: Value = serde_json::from_str(stdout(&o).lines().next().unwrap()).unwrap();
    assert_eq!(first["truth"], json!([false, true, true, false]));
}

#[test]
fn bounds_in_seconds_need_the_step() {
    let o = ltlf(&["dfa", "G(a -> F[0,0.4s] b)"]);
    assert_one_line_error(&o, "column 12: bound 0.4s is in seconds");
    let o = ltlf(&["dfa", "G(a -> F[0,0.4s] b)", "--step", "0.3"]);
    assert_one_line_error(&o, "1.333 steps of 0.3s");
    let o = ltlf(&["dfa", "G(a -> F[0,0.4s] b)", "--step", "-1"]);
    assert_one_line_error(&o, "--step");
    let o = ltlf(&["dfa", "G(a -> F[0,0.4s] b)", "--step", "0.2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let steps = ltlf(&["dfa", "G(a -> F[0,2] b)"]);
    assert_eq!(stdout(&o), stdout(&steps), "0.4 s at 0.2 s is 2 steps");
    let f = temp_file(
        "window.jsonl",
        "[{\"a\": true, \"b\": false}, {\"a\": false, \"b\": false}, {\"a\": false, \"b\": false}]\n",
    );
    let o = ltlf(&[
        "monitor",
        "G(a -> F[0,0.4s] b)",
        "--step",
        "0.2",
        "--traces",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        serde_json::from_str::<Value>(stdout(&o).trim()).unwrap(),
        json!({"penalties": [0.0, 0.0, -1.0], "violations": 1, "final_penalty": 0.0})
    );
    let o = ltlf(&["eval", "F[0,1s] a", "--traces", f.to_str().unwrap()]);
    assert_one_line_error(&o, "no step size");
}

#[test]
fn dfa_json_lists_the_reset_targets_of_past_memory() {
    let o = ltlf(&["dfa", "Y a"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    // the first step always violates (nothing before it); the restart remembers a: two
    // dead markers restart at 0 (a was false) and at another state (a held); the initial
    // state is dead too (every step from it violates) and restarts where it is
    let resets = v["resets"].as_array().unwrap();
    assert_eq!(resets.len(), 3, "{v}");
    assert!(resets.contains(&json!([0, 0])), "{v}");
    let dead: Vec<u64> = v["dead"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect();
    assert!(dead.contains(&0), "the initial state is dead: {v}");
    let targets: Vec<u64> = resets.iter().map(|r| r[1].as_u64().unwrap()).collect();
    assert!(
        targets.contains(&0) && targets.iter().any(|&t| t != 0),
        "{v}"
    );
}

#[test]
fn help_states_the_syntax() {
    let o = ltlf(&["dfa", "--help"]);
    assert!(o.status.success());
    let h = stdout(&o);
    for needle in ["F[a,b] (strong)", "Z (weak", "O[a,b]", "--step", "seconds"] {
        assert!(h.contains(needle), "{needle} not in {h}");
    }
    let o = ltlf(&["--help"]);
    assert!(stdout(&o).contains("eval"));
}
