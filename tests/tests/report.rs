//! `rulesim report` through the real binary: CSV and Parquet shards of the fixture batch
//! (`tests/fixtures/report/`, files of result-row version 1: still read), links to viewer
//! pages, a crash-truncated CSV, bad inputs.

use std::path::{Path, PathBuf};

use rulesim_e2e::{root, rulesim, scratch, stderr, stdout};

fn fixtures() -> PathBuf {
    root().join("tests/fixtures/report")
}

fn copy_fixtures(dir: &Path) {
    for f in ["shard_a.csv", "shard_b.csv", "shard_b.parquet"] {
        std::fs::copy(fixtures().join(f), dir.join(f)).unwrap();
    }
}

fn run(args: &[&Path]) -> std::process::Output {
    let mut a = vec!["report".to_string()];
    a.extend(args.iter().map(|p| p.to_string_lossy().into_owned()));
    let refs: Vec<&str> = a.iter().map(String::as_str).collect();
    rulesim(&refs)
}

/// The report's tables: everything before the links (whose paths depend on --out) and
/// without the list of sources.
fn tables(md: &str) -> String {
    md.split("\n## Episodes with violations")
        .next()
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("Sources:"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn report_from_csv_and_parquet_shards() {
    let dir = scratch("report_shards");
    copy_fixtures(&dir);
    let rec = dir.join("recordings");
    std::fs::create_dir_all(&rec).unwrap();
    // s04: safe-distance violations, s09: zipper violations, s07: none (no link even with a page)
    for s in ["s04", "s09", "s07"] {
        std::fs::write(rec.join(format!("sa_200_{s}.html")), "<html></html>").unwrap();
    }
    let o = run(&[&dir.join("shard_a.csv"), &dir.join("shard_b.csv")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains(&dir.join("report.md").display().to_string()),
        "{}",
        stdout(&o)
    );
    assert!(stdout(&o).contains("report.svg"), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("merge/s03/sa-lex-zip-sd/200/0 appears with different contents"),
        "{}",
        stderr(&o)
    );
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        md.contains("| SA | 200 | 10 (10/0) | 10.0 % [1.8–40.4] | 80.0 % [49.0–94.3] | 30.0 % [10.8–60.3] | 60.0 % [31.3–83.2] | 10.0 % [1.8–40.4] | 10.0 |"),
        "{md}"
    );
    assert!(
        md.contains("| SA-Lex (Zip > SD) | 500 | 11 (10/1) |"),
        "{md}"
    );
    assert!(md.contains("## Failed episodes"), "{md}");
    assert!(md.contains("## Episodes with violations"), "{md}");
    assert!(md.contains("(recordings/sa_200_s04.html)"), "{md}");
    assert!(md.contains("(recordings/sa_200_s09.html)"), "{md}");
    assert!(!md.contains("sa_200_s07.html"), "{md}");
    let svg = std::fs::read_to_string(dir.join("report.svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{svg}");
    // collision, success and the three rules' panels, four groups each
    assert_eq!(svg.matches(r#"class="panel""#).count(), 5);
    assert_eq!(svg.matches(r#"class="bar""#).count(), 20);
    assert_eq!(svg.matches(r#"class="whisker""#).count(), 20);

    // a Parquet shard instead of the CSV one, into another folder
    let out = dir.join("pq");
    let o = rulesim(&[
        "report",
        &dir.join("shard_a.csv").to_string_lossy(),
        &dir.join("shard_b.parquet").to_string_lossy(),
        "--out",
        &out.to_string_lossy(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md_pq = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert_eq!(tables(&md_pq), tables(&md));
    assert!(md_pq.contains("(../recordings/sa_200_s04.html)"), "{md_pq}");
    assert_eq!(
        std::fs::read_to_string(out.join("report.svg")).unwrap(),
        svg
    );
}

#[test]
fn report_reads_a_csv_cut_off_mid_line() {
    let dir = scratch("report_truncated");
    copy_fixtures(&dir);
    let p = dir.join("shard_a.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    // cut the last row (the stale failed one) in the middle, as a crash would
    let cut = text.trim_end().rfind('\n').unwrap() + 30;
    std::fs::write(&p, &text[..cut]).unwrap();
    let o = run(&[&p, &dir.join("shard_b.csv")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("incomplete last line"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("different contents"), "{}", stderr(&o));
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        md.contains("| SA-Lex (Zip > SD) | 200 | 10 (10/0) |"),
        "{md}"
    );
}

#[test]
fn report_errors_name_the_file() {
    let dir = scratch("report_errors");
    let missing = dir.join("missing.csv");
    let o = run(&[&missing]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("missing.csv"), "{}", stderr(&o));
    let json = dir.join("rows.json");
    std::fs::write(&json, "[]").unwrap();
    let o = run(&[&json]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("rows.json") && stderr(&o).contains(".csv or .parquet"),
        "{}",
        stderr(&o)
    );
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "a,b\n1,2\n").unwrap();
    let o = run(&[&bad]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains(
            "bad.csv:1: not a rulesim results file: column 1 is 'a', expected 'row_version'"
        ) && stderr(&o).contains("row_version, key, scenario_set"),
        "{}",
        stderr(&o)
    );
    let o = rulesim(&["report"]);
    assert!(!o.status.success());
}
