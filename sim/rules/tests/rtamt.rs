//! Cross-check against rtamt (PyPI `rtamt`, discrete-time STL with past operators, offline;
//! in a venv under the target folder): runs tests/rtamt_crosscheck.py over 400 seeded random
//! formulas with past, bounded and unbounded operators, 30 random traces each (over 12,000
//! traces), comparing the offline evaluator at every position, the automaton's verdict, and
//! for pure past formulas the monitor of `G p` at every position (the past kept across its
//! resets); plus R_G1's cut-in exception in seconds at 0.1 s and 0.2 s. The script's header
//! states how rtamt's semantics map onto ours. Skipped, with a message, where the venv or
//! rtamt cannot be installed.

#![allow(clippy::print_stderr)]

mod python;

use std::process::Command;

#[test]
fn evaluator_automata_and_monitors_agree_with_rtamt() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let py = match python::oracle_python("rtamt") {
        Ok(py) => py,
        Err(why) => {
            eprintln!("skipping the rtamt cross-check: {why}");
            return;
        }
    };
    let out = Command::new(py)
        .arg(format!("{dir}/tests/rtamt_crosscheck.py"))
        .arg(env!("CARGO_BIN_EXE_ltlf"))
        .args(["--formulas", "400", "--traces", "30"])
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "rtamt cross-check failed:\n{stdout}\n{stderr}"
    );
    let summary = stdout.lines().last().unwrap_or_default();
    assert!(summary.ends_with(" 0 mismatches"), "{summary}");
    let traces: usize = summary
        .split(", ")
        .find_map(|p| p.strip_suffix(" traces"))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(traces >= 10_000, "{summary}");
    eprintln!("{summary}");
}
