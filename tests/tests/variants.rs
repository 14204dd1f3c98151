//! Variants as data (issue 25, part 1), following docs/ARCHITECTURE.md "Adding a variant": a
//! rule set with `keep_lane = "G !lane_change"` (scenarios/examples/keep-lane-rules.toml) and a
//! variants file adding `sa-lex-keep` (scenarios/examples/keep-lane-variants.toml), over IPC
//! (the planner process gets the variants file too), and the refusals of bad variants files
//! with their position, before any planner starts; `rulesim variants`, which prints them for the
//! Python environment after the same checks.

use rulesim_e2e::{ok, refused, rulesim, scratch, stderr, stdout};

const SCENARIO: &str = "scenarios/hand/hand_01_single_merge.toml";
const RULES: &str = "scenarios/examples/keep-lane-rules.toml";
const VARIANTS: &str = "scenarios/examples/keep-lane-variants.toml";

fn run(variant: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run",
        "--scenario",
        SCENARIO,
        "--rules",
        RULES,
        "--variants",
        VARIANTS,
        "--planner",
        "mcts",
        "--variant",
        variant,
        "--iterations",
        "300",
        "--json",
    ];
    args.extend_from_slice(extra);
    let o = rulesim(&args);
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(&o));
    serde_json::from_str(stdout(&o).trim()).unwrap()
}

fn keep_lane(r: &serde_json::Value) -> u64 {
    r["violations"]["keep_lane"].as_u64().unwrap()
}

/// The done-when: SA-Lex changes lanes, SA-Lex (Keep) does not, neither collides or leaves the
/// road, with the reference's monitors per edge (the default) as with rulesim's per world step
/// (`monitor = tick`). `lane_change` holds on the one world step where the ego's centre crosses
/// into the other lane; monitors per edge read it at the edge's end against the edge's start
/// (`LabelFrame::compute_since`, as BARK's label compares with the previous history entry, one
/// per edge), so they see every change, wherever in its edge it falls.
#[test]
fn a_variant_from_a_file_optimises_a_rule_from_a_file() {
    let lex = run("sa-lex", &[]);
    let keep = run("sa-lex-keep", &[]);
    let keep_tick = run("sa-lex-keep", &["--set", "monitor=tick"]);
    assert_eq!(lex["planner"], "mcts:sa-lex:300");
    assert_eq!(keep["planner"], "mcts:sa-lex-keep:300");
    assert!(keep_lane(&lex) >= 1, "SA-Lex changes lanes: {lex}");
    assert_eq!(keep_lane(&keep), 0, "SA-Lex (Keep) keeps its lane: {keep}");
    assert_eq!(keep_lane(&keep_tick), 0, "per tick too: {keep_tick}");
    for r in [&lex, &keep, &keep_tick] {
        assert_eq!(r["violations"]["collision"], 0, "{r}");
        assert_ne!(r["outcome"], "collision", "{r}");
        assert_ne!(r["outcome"], "off_road", "{r}");
    }
}

/// A bundled variant named by a file's rule set gives the same episode with or without the
/// added file (adding variants changes nothing of the others).
#[test]
fn adding_variants_leaves_the_bundled_ones_alone() {
    let base = [
        "run",
        "--scenario",
        SCENARIO,
        "--planner",
        "mcts:sa-lex-zip:30",
        "--json",
        "--in-process",
    ];
    let plain = rulesim(&base);
    let mut with = base.to_vec();
    with.extend_from_slice(&["--variants", VARIANTS, "--rules", RULES]);
    let with = rulesim(&with);
    let d = |o: &std::process::Output| -> serde_json::Value {
        assert!(o.status.success(), "{}", stderr(o));
        serde_json::from_str::<serde_json::Value>(stdout(o).trim()).unwrap()["final_digest"].clone()
    };
    assert_eq!(d(&plain), d(&with));
}

/// Bad variants files are refused with file:line:col before anything runs.
#[test]
fn bad_variants_files_are_refused_with_their_position() {
    let dir = scratch("variants_refusals");
    let head = "format = \"rulesim-variants\"\nversion = 1\n[[variants]]\n";
    let cases: [(&str, String, &str); 4] = [
        (
            "clash",
            format!("{head}name = \"sa-lex\"\nlabel = \"X\"\nelements = [\"base\"]\n"),
            ":4:8: variant 'sa-lex' is already defined in scenarios/mcts/variants.toml",
        ),
        (
            "not_a_rule",
            format!(
                "{head}name = \"x\"\nlabel = \"X\"\nelements = [\"collision\", \"keep_lane\", \"base\"]\n"
            ),
            ":6:26: variant 'x': element 'keep_lane' is neither \"collision\", \"base\" nor a rule of rule set 'merge'",
        ),
        (
            "unknown_key",
            format!("{head}name = \"x\"\nlabel = \"X\"\nelements = [\"base\"]\nweight = 2\n"),
            ":7:1: unknown field `weight`",
        ),
        (
            "empty",
            format!("{head}name = \"x\"\nlabel = \"X\"\nelements = []\n"),
            ":6:12: variant 'x': elements must list at least one reward element",
        ),
    ];
    for (name, text, want) in cases {
        let f = dir.join(format!("{name}.toml"));
        std::fs::write(&f, text).unwrap();
        let f = f.display().to_string();
        // the bundled merge rules: keep_lane is not one of them
        let args = [
            "run",
            "--scenario",
            SCENARIO,
            "--planner",
            "mcts:sa-lex:5",
            "--variants",
            &f,
        ];
        refused(&args, &format!("{f}{want}"));
    }
    // an unknown variant names those there are
    refused(
        &[
            "run",
            "--scenario",
            SCENARIO,
            "--planner",
            "mcts:sa-lex-kep:5",
        ],
        "unknown variant 'sa-lex-kep', expected one of sa, sa-lex,",
    );
}

/// `rulesim variants` (what the Python environment reads its reward elements from): the
/// bundled six and an added file's, each element with its kind and threshold, and the rule
/// set's rules with their weights; `--variant` prints one after the checks `rulesim run` makes,
/// which refuse with the same messages.
#[test]
fn the_variants_subcommand_prints_the_variants_after_the_run_checks() {
    let json = |args: &[&str]| -> serde_json::Value {
        let o = rulesim(args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
        serde_json::from_str(stdout(&o).trim()).unwrap()
    };
    let all = json(&["variants", "--json"]);
    let names: Vec<&str> = all["variants"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["name"].as_str().unwrap())
        .collect();
    let bundled: Vec<&str> = rulesim_schemas::VariantSet::bundled()
        .variants()
        .iter()
        .map(|v| v.name.as_str())
        .collect();
    assert_eq!(names, bundled);
    assert_eq!(
        all["variants"][4],
        serde_json::json!({
            "name": "sa-lex-zip-sd",
            "label": "SA-Lex (Zip > SD)",
            "elements": [
                {"name": "collision", "kind": "collision", "threshold": null},
                {"name": "zipper", "kind": "rule", "threshold": null},
                {"name": "safe_distance", "kind": "rule", "threshold": null},
                {"name": "base", "kind": "base", "threshold": null},
            ],
            "file": "scenarios/mcts/variants.toml",
            "bundled": true,
            "default": true,
            "agents": 0,
            "cooperation": 0.0,
            "others": ["collision", "zipper", "safe_distance", "base"],
        })
    );
    // the default variant (what `mcts` runs, the Python environment's default) is said once
    assert_eq!(all["default"], "sa-lex-zip-sd");
    let defaults: Vec<&serde_json::Value> = all["variants"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v["default"] == true)
        .collect();
    assert_eq!(defaults.len(), 1);
    let only = json(&["variants", "--default", "--json"]);
    assert_eq!(only["variants"].as_array().unwrap().len(), 1);
    assert_eq!(only["variants"][0], all["variants"][4]);
    assert!(ok(&rulesim(&["variants"])).contains("sa-lex-zip-sd (default): SA-Lex (Zip > SD)"));
    refused(
        &["variants", "--no-rules", "--default"],
        "variant 'sa-lex-zip-sd': element 'zipper' is neither",
    );
    // a multi-agent variant says how many agents plan and what they optimise
    let ma = json(&[
        "variants",
        "--variants",
        "scenarios/mcts/multi-agent.toml",
        "--variant",
        "sa-lex-zip-ma3",
        "--json",
    ]);
    assert_eq!(ma["variants"][0]["agents"], 3);
    assert_eq!(
        ma["variants"][0]["others"],
        serde_json::json!(["collision", "zipper", "base"])
    );
    assert_eq!(
        all["variants"][0]["elements"],
        serde_json::json!([{"name": "collision+base", "kind": "collision+base", "threshold": null}])
    );
    // the bundled merge rules by default, in their order, with weights
    assert_eq!(all["rule_set"]["name"], "merge");
    let rules: Vec<(&str, f64)> = all["rule_set"]["rules"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r["name"].as_str().unwrap(), r["weight"].as_f64().unwrap()))
        .collect();
    assert_eq!(
        rules,
        [
            ("zipper", -1.0),
            ("safe_distance", -1.0),
            ("collision", -1.0)
        ]
    );

    // the worked example's file and rule set: one variant, the added one
    let keep = json(&[
        "variants",
        "--variants",
        VARIANTS,
        "--rules",
        RULES,
        "--variant",
        "sa-lex-keep",
        "--json",
    ]);
    assert_eq!(keep["rule_set"]["name"], "merge-keep-lane");
    assert_eq!(keep["rule_set"]["rules"][3]["name"], "keep_lane");
    assert_eq!(keep["variants"].as_array().unwrap().len(), 1);
    let v = &keep["variants"][0];
    assert_eq!(v["label"], "SA-Lex (Keep)");
    assert_eq!(v["file"], VARIANTS);
    assert_eq!(v["bundled"], false);
    let elements: Vec<(&str, &str)> = v["elements"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e["name"].as_str().unwrap(), e["kind"].as_str().unwrap()))
        .collect();
    assert_eq!(
        elements,
        [
            ("collision", "collision"),
            ("keep_lane", "rule"),
            ("base", "base")
        ]
    );

    // a threshold as the file gives it, and the text form
    let dir = scratch("variants_subcommand");
    let f = dir.join("t.toml");
    std::fs::write(
        &f,
        "format = \"rulesim-variants\"\nversion = 1\n[[variants]]\nname = \"sa-lex-keep-t\"\nlabel = \"K\"\nelements = [\"collision\", \"keep_lane\", \"base\"]\nthresholds = { keep_lane = -0.5 }\n",
    )
    .unwrap();
    let f = f.display().to_string();
    let t = json(&["variants", "--variants", &f, "--rules", RULES, "--json"]);
    assert_eq!(t["variants"].as_array().unwrap().len(), 7);
    assert_eq!(t["variants"][6]["elements"][1]["threshold"], -0.5);
    let o = rulesim(&["variants", "--variants", &f, "--rules", RULES]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.lines().any(|l| l
            == format!("sa-lex-keep-t: K = collision > keep_lane (threshold -0.5) > base ({f})")),
        "{text}"
    );
    assert!(
        text.lines()
            .any(|l| l == "sa: SA = collision+base (scenarios/mcts/variants.toml)"),
        "{text}"
    );

    // the refusals of `rulesim run`, word for word
    // an added variant naming a rule the (bundled) rule set lacks, with or without --variant
    let missing = format!(
        "{VARIANTS}:12:26: variant 'sa-lex-keep': element 'keep_lane' is neither \"collision\", \"base\" nor a rule of rule set 'merge'"
    );
    refused(&["variants", "--variants", VARIANTS], &missing);
    refused(
        &[
            "variants",
            "--variants",
            VARIANTS,
            "--variant",
            "sa",
            "--json",
        ],
        &missing,
    );
    refused(
        &["variants", "--variant", "sa-lex-kep"],
        "unknown variant 'sa-lex-kep', expected one of sa, sa-lex, sa-lex-zip, sa-lex-sd, sa-lex-zip-sd, sa-lex-sd-zip",
    );
    refused(
        &["variants", "--no-rules", "--variant", "sa-lex-zip"],
        "scenarios/mcts/variants.toml:25:26: variant 'sa-lex-zip': element 'zipper' is neither \"collision\", \"base\" nor a rule of rule set '(none)'",
    );
    // without rules, a variant without rule elements is fine
    let none = json(&["variants", "--no-rules", "--variant", "sa-lex", "--json"]);
    assert_eq!(none["rule_set"], serde_json::Value::Null);
    assert_eq!(none["variants"][0]["name"], "sa-lex");
    refused(
        &["variants", "--rules", RULES, "--no-rules"],
        "--rules and --no-rules exclude each other",
    );
    refused(
        &["variants", "--variants", "/no/such/variants.toml"],
        "cannot read variants file /no/such/variants.toml",
    );
}
