//! A Python for the cross-checks: a venv under the cargo target folder with
//! `tests/python/requirements.txt` installed, created and filled on first use, and the runner
//! of a cross-check script. The crate depends on no project crate, so this is its own small
//! copy of what `rulesim-e2e` does for the workspace's oracles.

#![allow(clippy::print_stderr)]

use std::path::PathBuf;
use std::process::Command;

/// The cargo target folder: `$CARGO_TARGET_DIR`, else the workspace's `target/`.
fn target_dir() -> PathBuf {
    std::env::var("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target"))
}

fn imports(py: &PathBuf, modules: &str) -> bool {
    Command::new(py)
        .args(["-c", &format!("import {modules}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// The venv's Python, able to import `modules` (comma separated), or why there is none.
pub fn oracle_python(modules: &str) -> Result<PathBuf, String> {
    let venv = target_dir().join("rulesim-rules-oracles");
    let py = venv.join("bin").join("python");
    if !py.exists() {
        let o = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .output()
            .map_err(|e| format!("python3 cannot be started: {e}"))?;
        if !o.status.success() {
            return Err(format!(
                "python3 -m venv {} failed: {}",
                venv.display(),
                String::from_utf8_lossy(&o.stderr).trim()
            ));
        }
    }
    if imports(&py, modules) {
        return Ok(py);
    }
    let req = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/python/requirements.txt");
    let o = Command::new(&py)
        .args(["-m", "pip", "install", "-q", "-r"])
        .arg(&req)
        .output()
        .map_err(|e| format!("pip cannot be started: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "pip install -r {} failed (is PyPI reachable?): {}",
            req.display(),
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    if imports(&py, modules) {
        Ok(py)
    } else {
        Err(format!(
            "{modules} still not importable with {}",
            py.display()
        ))
    }
}

/// Runs the cross-check `script` (in `tests/`) with the venv's Python on the `ltlf` binary and
/// `args`, after checking that `modules` import; asserts it reports no mismatch on at least
/// 10,000 traces (its last line: `..., N <traces_word>, ..., 0 mismatches`) and returns that
/// line. `None` (after saying why) when the oracle cannot be installed.
pub fn crosscheck(
    what: &str,
    modules: &str,
    script: &str,
    args: &[&str],
    traces_word: &str,
) -> Option<String> {
    let py = match oracle_python(modules) {
        Ok(py) => py,
        Err(why) => {
            eprintln!("skipping the {what} cross-check: {why}");
            return None;
        }
    };
    let dir = env!("CARGO_MANIFEST_DIR");
    let out = Command::new(py)
        .arg(format!("{dir}/tests/{script}"))
        .arg(env!("CARGO_BIN_EXE_ltlf"))
        .args(args)
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{what} cross-check failed:\n{stdout}\n{stderr}"
    );
    let summary = stdout.lines().last().unwrap_or_default().to_string();
    assert!(summary.ends_with(" 0 mismatches"), "{summary}");
    let suffix = format!(" {traces_word}");
    let traces: usize = summary
        .split(", ")
        .find_map(|p| p.strip_suffix(suffix.as_str()))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(traces >= 10_000, "{summary}");
    eprintln!("{summary}");
    Some(summary)
}
