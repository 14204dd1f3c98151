//! `rulesim-e2e`: end-to-end tests of rulesim over real processes and real files.
//!
//! Owns: helpers to build and locate the `rulesim` binary and to make per-test scratch folders;
//! the tests themselves live in `tests/tests/`.
//!
//! May depend on: every rulesim crate (it only reads their file formats, and drives the binary).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .expect("workspace root")
}

/// The `rulesim` binary, built once per test process with the same cargo (dev profile).
pub fn rulesim_bin() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "-q", "-p", "rulesim", "--bin", "rulesim"])
            .current_dir(root())
            .status()
            .expect("cargo build runs");
        assert!(status.success(), "building rulesim failed");
        let target = std::env::var("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|_| root().join("target"));
        let bin = target.join("debug").join("rulesim");
        assert!(bin.exists(), "{} missing after the build", bin.display());
        bin
    })
    .clone()
}

/// Runs `rulesim` with arguments from the workspace root.
pub fn rulesim(args: &[&str]) -> Output {
    Command::new(rulesim_bin())
        .args(args)
        .current_dir(root())
        .output()
        .expect("rulesim runs")
}

/// A fresh scratch folder for one test (under the target folder, removed first).
pub fn scratch(test: &str) -> PathBuf {
    let dir = root().join("target").join("e2e-scratch").join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}
