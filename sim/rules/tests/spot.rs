//! Cross-check against Spot (PyPI `spottl`, in a venv under the target folder): runs
//! tests/spot_crosscheck.py over the formula set in tests/spot/formulas.txt plus 200 seeded
//! random formulas with Spot's operators and 200 with its bounded ones (`F[a..b]`, `G[a..b!]`,
//! `X[n]`, ...), the automata compared exhaustively, and 25 random traces per formula through
//! the offline evaluator and the monitor (over 11,000 traces). Skipped, with a message, where
//! the venv or Spot cannot be installed.

#![allow(clippy::print_stderr)]

mod python;

use std::process::Command;

#[test]
fn dfa_agrees_with_spot() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let py = match python::oracle_python("spot, buddy") {
        Ok(py) => py,
        Err(why) => {
            eprintln!("skipping the Spot cross-check: {why}");
            return;
        }
    };
    let out = Command::new(py)
        .arg(format!("{dir}/tests/spot_crosscheck.py"))
        .arg(env!("CARGO_BIN_EXE_ltlf"))
        .arg(format!("{dir}/tests/spot/formulas.txt"))
        .args(["--random", "200", "--traces", "25"])
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "Spot cross-check failed:\n{stdout}\n{stderr}"
    );
    let summary = stdout.lines().last().unwrap_or_default();
    assert!(summary.ends_with(" 0 mismatches"), "{summary}");
    let traces: usize = summary
        .split(", ")
        .find_map(|p| p.strip_suffix(" random traces"))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(traces >= 10_000, "{summary}");
    eprintln!("{summary}");
}
