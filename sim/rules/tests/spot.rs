//! Cross-check against Spot (`pip install spottl`): runs tests/spot_crosscheck.py over the
//! formula set in tests/spot/formulas.txt plus 200 seeded random formulas. Skipped, with a
//! message, where python3 or the Spot module is absent.

#![allow(clippy::print_stderr)]

use std::process::Command;

#[test]
fn dfa_agrees_with_spot() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let probe = Command::new("python3")
        .args(["-c", "import spot, buddy"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        _ => {
            eprintln!(
                "skipping the Spot cross-check: python3 with the `spot` module is not available (pip install spottl)"
            );
            return;
        }
    }
    let out = Command::new("python3")
        .arg(format!("{dir}/tests/spot_crosscheck.py"))
        .arg(env!("CARGO_BIN_EXE_ltlf"))
        .arg(format!("{dir}/tests/spot/formulas.txt"))
        .args(["--random", "200"])
        .output()
        .expect("run python3");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "Spot cross-check failed:\n{stdout}\n{stderr}"
    );
    let summary = stdout.lines().last().unwrap_or_default();
    assert!(summary.ends_with(" 0 mismatches"), "{summary}");
    eprintln!("{summary}");
}
