//! The result-row files: columns, CSV append/repair/read, Parquet round trips, files of
//! result-row version 1 and of later versions.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::PathBuf;

use proptest::prelude::*;
use rulesim_schemas::batch::{BatchRow, RowLayout, RuleViolations};

use super::csv::{header_line, row_bytes};
use super::*;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rulesim-rows-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn layout() -> RowLayout {
    RowLayout::new(["zipper", "safe_distance", "keep-lane"]).unwrap()
}

fn row(key: &str) -> BatchRow {
    let v = |count, first_tick| RuleViolations { count, first_tick };
    BatchRow {
        key: key.into(),
        scenario_set: "scenarios/merge".into(),
        scenario: "s1".into(),
        ego: 3,
        variant: "sa".into(),
        iterations: 200,
        seed: 0,
        status: "ok".into(),
        outcome: "goal".into(),
        reason: String::new(),
        collided: false,
        reached_goal: true,
        steps: 150,
        sim_time_s: 30.0,
        violations: [
            ("zipper".to_string(), v(0, None)),
            ("safe_distance".to_string(), v(2, Some(17))),
            ("keep-lane".to_string(), v(1, Some(0))),
        ]
        .into(),
        planning_ms_mean: 12.5,
        planning_ms_max: 40.25,
        iterations_per_s: 16000.0,
        final_digest: "00ff00ff00ff00ff".into(),
        recording: "rec/a.rsrec".into(),
        rule_set: "merge".into(),
        tool_version: "0.1.0".into(),
    }
}

fn fixture(name: &str) -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures")
        .join(name)
}

#[test]
fn the_header_is_the_layouts_columns() {
    let names: Vec<String> = layout().columns().into_iter().map(|c| c.name).collect();
    assert_eq!(header_line(&layout()), format!("{}\n", names.join(",")));
    assert!(header_line(&layout()).starts_with("row_version,key,"));
    assert!(header_line(&layout()).contains(
        ",sim_time_s,violations_zipper,first_violation_tick_zipper,violations_safe_distance,"
    ));
    assert!(
        header_line(&layout())
            .contains(",violations_keep-lane,first_violation_tick_keep-lane,planning_ms_mean,")
    );
    let line = String::from_utf8(row_bytes(&layout(), &row("k")).unwrap()).unwrap();
    assert!(line.starts_with("2,k,scenarios/merge,"), "{line}");
    assert!(line.contains(",30.0,0,,2,17,1,0,12.5,"), "{line}");
}

#[test]
fn csv_append_reopen_and_read() {
    let d = tmpdir("append");
    let p = d.join("r.csv");
    let mut a = CsvAppender::open(&p, &layout()).unwrap();
    a.append(&row("a")).unwrap();
    drop(a);
    let mut a = CsvAppender::open(&p, &layout()).unwrap();
    a.append(&row("b")).unwrap();
    let file = read_csv_file(&p).unwrap();
    assert_eq!(file.rows, vec![row("a"), row("b")]);
    assert_eq!((file.version, file.layout), (2, layout()));
    let text = std::fs::read_to_string(&p).unwrap();
    assert_eq!(text.matches("row_version").count(), 1, "one header");
    // a row of a rule the file lacks is refused, not dropped
    let mut other = row("c");
    other
        .violations
        .insert("collision".into(), RuleViolations::default());
    let e = a.append(&other).unwrap_err().to_string();
    assert!(
        e.contains("row c: the rule 'collision' is not one of the file's rules"),
        "{e}"
    );
    // another rule set's layout is not appended to
    let e = CsvAppender::open(&p, &RowLayout::new(["zipper"]).unwrap())
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("r.csv:1: the header must be the columns row_version,"),
        "{e}"
    );
}

#[test]
fn truncated_csv_is_read_without_the_partial_row_and_repaired() {
    let d = tmpdir("trunc");
    let p = d.join("r.csv");
    let l = layout();
    let mut a = CsvAppender::open(&p, &l).unwrap();
    a.append(&row("a")).unwrap();
    a.append(&row("b")).unwrap();
    drop(a);
    // a crash in the middle of the third row
    let third = row_bytes(&l, &row("c")).unwrap();
    let mut f = OpenOptions::new().append(true).open(&p).unwrap();
    f.write_all(&third[..third.len() / 2]).unwrap();
    drop(f);
    assert_eq!(read_csv(&p).unwrap(), vec![row("a"), row("b")]);
    // also a cut just before the newline (all fields present)
    let mut a = CsvAppender::open(&p, &l).unwrap();
    a.append(&row("c")).unwrap();
    drop(a);
    assert_eq!(read_csv(&p).unwrap(), vec![row("a"), row("b"), row("c")]);
    let len = std::fs::metadata(&p).unwrap().len();
    let f = OpenOptions::new().write(true).open(&p).unwrap();
    f.set_len(len - 1).unwrap();
    drop(f);
    assert_eq!(read_csv(&p).unwrap(), vec![row("a"), row("b")]);
    let mut a = CsvAppender::open(&p, &l).unwrap();
    a.append(&row("d")).unwrap();
    assert_eq!(read_csv(&p).unwrap(), vec![row("a"), row("b"), row("d")]);
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.ends_with('\n'));
    assert_eq!(text.lines().count(), 4);
}

#[test]
fn partial_header_is_rewritten() {
    let d = tmpdir("hdr");
    let p = d.join("r.csv");
    std::fs::write(&p, &header_line(&layout()).as_bytes()[..10]).unwrap();
    let mut a = CsvAppender::open(&p, &layout()).unwrap();
    a.append(&row("a")).unwrap();
    assert_eq!(read_csv(&p).unwrap(), vec![row("a")]);
}

#[test]
fn bad_header_and_bad_fields_name_file_line_column() {
    let d = tmpdir("bad");
    let p = d.join("r.csv");
    std::fs::write(&p, "a,b,c\n1,2,3\n").unwrap();
    let e = CsvAppender::open(&p, &layout()).err().unwrap().to_string();
    assert!(
        e.contains("r.csv:1") && e.contains("row_version,key,scenario_set,scenario,ego"),
        "{e}"
    );
    let e = read_csv(&p).unwrap_err().to_string();
    assert!(
        e.starts_with(
            "r.csv:1: not a rulesim results file: column 1 is 'a', expected 'row_version'"
        ) || e.contains(
            "r.csv:1: not a rulesim results file: column 1 is 'a', expected 'row_version'"
        ),
        "{e}"
    );

    let l = layout();
    let mut text = header_line(&l);
    text.push_str(&String::from_utf8(row_bytes(&l, &row("a")).unwrap()).unwrap());
    text.push_str(
        &String::from_utf8(row_bytes(&l, &row("b")).unwrap())
            .unwrap()
            .replace(",200,", ",lots,"),
    );
    text.push_str(&String::from_utf8(row_bytes(&l, &row("c")).unwrap()).unwrap());
    std::fs::write(&p, &text).unwrap();
    let e = read_csv(&p).unwrap_err().to_string();
    assert!(
        e.contains("r.csv:3: column iterations: expected an unsigned 32-bit integer, found 'lots'"),
        "{e}"
    );

    let mut text = header_line(&l);
    text.push_str("x,y\n");
    text.push_str(&String::from_utf8(row_bytes(&l, &row("c")).unwrap()).unwrap());
    std::fs::write(&p, &text).unwrap();
    let e = read_csv(&p).unwrap_err().to_string();
    assert!(e.contains("r.csv:2: 2 fields, expected 28"), "{e}");
}

#[test]
fn read_rows_by_extension() {
    let d = tmpdir("ext");
    let p = d.join("r.parquet");
    write_parquet(&p, &layout(), &[row("a"), row("b")]).unwrap();
    let file = read_results(&p).unwrap();
    assert_eq!(file.rows, vec![row("a"), row("b")]);
    assert_eq!((file.version, file.layout), (2, layout()));
    assert!(
        !std::fs::read_dir(&d).unwrap().any(|e| e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains(".tmp"))
    );
    let e = read_rows(&d.join("r.json")).unwrap_err().to_string();
    assert!(
        e.contains("r.json") && e.contains(".csv or .parquet"),
        "{e}"
    );
    std::fs::write(d.join("x.parquet"), b"nope").unwrap();
    let e = format!("{:#}", read_rows(&d.join("x.parquet")).unwrap_err());
    assert!(e.contains("x.parquet"), "{e}");
    write_parquet(&p, &layout(), &[]).unwrap();
    assert!(read_rows(&p).unwrap().is_empty());
    assert_eq!(read_results(&p).unwrap().layout, layout());
    let e = write_parquet(&p, &RowLayout::new(["zipper"]).unwrap(), &[row("a")])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the rule 'keep-lane' is not one of the file's rules"),
        "{e}"
    );
}

#[test]
fn version_1_files_read_as_todays_rows_in_both_formats() {
    let csv = read_results(&fixture("report/shard_a.csv")).unwrap();
    assert_eq!(csv.version, 1);
    assert_eq!(
        csv.layout,
        RowLayout::new(["zipper", "safe_distance", "collision"]).unwrap()
    );
    let first = &csv.rows[0];
    assert_eq!(first.key, "merge/s01/sa/200/0");
    assert_eq!(first.sim_time_s, 20.0);
    assert_eq!(
        first.violations["safe_distance"],
        RuleViolations {
            count: 1,
            first_tick: None
        }
    );
    assert_eq!(first.count("collision"), 1);
    assert_eq!(first.violations.len(), 3);
    // a failed row of version 1 has no rules
    assert!(
        csv.rows
            .iter()
            .any(|r| r.status == "failed" && r.violations.is_empty())
    );
    let pq = read_results(&fixture("report/shard_b.parquet")).unwrap();
    assert_eq!(pq.version, 1);
    assert_eq!(pq.rows, read_rows(&fixture("report/shard_b.csv")).unwrap());
    // rewritten in today's version: the same rows
    let d = tmpdir("v1");
    let p = d.join("r.csv");
    rewrite_csv(&p, &csv.layout, &csv.rows).unwrap();
    let again = read_csv_file(&p).unwrap();
    assert_eq!((again.version, &again.layout), (2, &csv.layout));
    let mut want = csv.rows.clone();
    for r in want.iter_mut() {
        for rule in csv.layout.rules() {
            r.violations.entry(rule.clone()).or_default();
        }
    }
    assert_eq!(again.rows, want);
}

#[test]
fn version_1_rows_say_where_they_are_inconsistent() {
    let d = tmpdir("v1bad");
    let p = d.join("r.csv");
    let text = std::fs::read_to_string(fixture("batch-v1/results.csv")).unwrap();
    std::fs::write(
        &p,
        text.replacen("\"{\"\"collision\"\":0,", "\"{\"\"collision\"\":x,", 1),
    )
    .unwrap();
    let e = read_csv(&p).unwrap_err().to_string();
    assert!(
        e.contains("r.csv:2: column violations_json: expected {\"rule\": count"),
        "{e}"
    );
    // the zipper column says 1, the JSON 0
    std::fs::write(&p, text.replacen("\"\"zipper\"\":1", "\"\"zipper\"\":0", 1)).unwrap();
    let e = read_csv(&p).unwrap_err().to_string();
    assert!(
        e.contains("r.csv:2: column violations_zipper: 1, but violations_json says 0"),
        "{e}"
    );
}

#[test]
fn a_later_version_is_refused_naming_both() {
    let d = tmpdir("v3");
    let p = d.join("r.csv");
    let l = layout();
    // a version 3 with a column more
    let text = format!(
        "{},extra\n{},x\n",
        header_line(&l).trim_end(),
        String::from_utf8(row_bytes(&l, &row("a")).unwrap())
            .unwrap()
            .trim_end()
            .replacen('2', "3", 1)
    );
    std::fs::write(&p, text).unwrap();
    let e = read_csv(&p).unwrap_err().to_string();
    assert!(
        e.starts_with(&format!(
            "{}:2: written as result-row version 3, this rulesim (0.1.0) reads versions 1 to 2: read or resume it with the rulesim that wrote it",
            p.display()
        )),
        "{e}"
    );
    // the same columns, another version in a row
    let text = format!(
        "{}{}",
        header_line(&l),
        String::from_utf8(row_bytes(&l, &row("a")).unwrap())
            .unwrap()
            .replacen('2', "7", 1)
    );
    std::fs::write(&p, text).unwrap();
    let e = read_csv(&p).unwrap_err().to_string();
    assert!(
        e.contains("r.csv:2: written as result-row version 7"),
        "{e}"
    );
}

fn awkward() -> impl Strategy<Value = String> {
    prop_oneof![
        "[a-z0-9/_.-]{0,12}",
        "[ ,\"\n\r\t'a-zé€😀\\\\]{0,16}",
        any::<String>(),
    ]
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        proptest::num::f64::NORMAL | proptest::num::f64::ZERO | proptest::num::f64::SUBNORMAL,
        0.0..1.0e4f64,
    ]
}

prop_compose! {
    fn any_row()(
        strs in proptest::collection::vec(awkward(), 14),
        ego in any::<u32>(), iterations in any::<u32>(), seed in any::<u64>(), steps in any::<u64>(),
        collided in any::<bool>(), reached_goal in any::<bool>(),
        counts in proptest::collection::vec(any::<u32>(), 3),
        ticks in proptest::collection::vec(proptest::option::of(any::<u64>()), 3),
        floats in proptest::collection::vec(finite(), 4),
    ) -> BatchRow {
        BatchRow {
            key: strs[0].clone(), scenario_set: strs[1].clone(), scenario: strs[2].clone(), ego,
            variant: strs[3].clone(), iterations, seed, status: strs[4].clone(),
            outcome: strs[5].clone(), reason: strs[6].clone(), collided, reached_goal, steps,
            sim_time_s: floats[0],
            violations: layout()
                .rules()
                .iter()
                .zip(counts.iter().zip(&ticks))
                .map(|(r, (&count, &first_tick))| (r.clone(), RuleViolations { count, first_tick }))
                .collect(),
            planning_ms_mean: floats[1], planning_ms_max: floats[2], iterations_per_s: floats[3],
            final_digest: strs[8].clone() + &strs[7], recording: strs[9].clone(), rule_set: strs[10].clone(),
            tool_version: strs[11].clone() + &strs[12] + &strs[13],
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// A crash at any byte: the reader gives a prefix of the rows, and after
    /// `CsvAppender::open` the next append is a well-formed row after that prefix.
    #[test]
    fn csv_cut_anywhere_reads_a_prefix_and_repairs(
        rows in proptest::collection::vec(any_row(), 1..5),
        extra in any_row(),
        cut in 0.0..1.0f64,
    ) {
        let d = tmpdir("cut");
        let c = d.join("r.csv");
        let _ = std::fs::remove_file(&c);
        let mut a = CsvAppender::open(&c, &layout()).unwrap();
        for r in &rows {
            a.append(r).unwrap();
        }
        drop(a);
        let len = std::fs::metadata(&c).unwrap().len();
        let h = header_line(&layout()).len() as u64;
        let at = h + ((len - h) as f64 * cut) as u64;
        OpenOptions::new().write(true).open(&c).unwrap().set_len(at).unwrap();
        let got = read_csv(&c).unwrap();
        prop_assert!(got.len() <= rows.len());
        prop_assert_eq!(&got[..], &rows[..got.len()]);
        let mut a = CsvAppender::open(&c, &layout()).unwrap();
        a.append(&extra).unwrap();
        drop(a);
        let mut want = got.clone();
        want.push(extra);
        prop_assert_eq!(read_csv(&c).unwrap(), want);
    }

    #[test]
    fn csv_and_parquet_round_trip(rows in proptest::collection::vec(any_row(), 0..6)) {
        let d = tmpdir("prop");
        let c = d.join("r.csv");
        let _ = std::fs::remove_file(&c);
        let mut a = CsvAppender::open(&c, &layout()).unwrap();
        for r in &rows {
            a.append(r).unwrap();
        }
        drop(a);
        prop_assert_eq!(&read_csv(&c).unwrap(), &rows);
        let p = d.join("r.parquet");
        write_parquet(&p, &layout(), &rows).unwrap();
        prop_assert_eq!(&read_parquet(&p).unwrap(), &rows);
    }
}
