//! The Gymnasium environment of the Python client (`rulesim_client.env.RulesimEnv`): its
//! unittest suite (`client-sdk/python/tests/`) against this checkout's `rulesim` binary, with
//! the package installed as a user installs it (`pip install "./client-sdk/python[gym]"`).
// the suite runs as a real process with a timeout
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::time::Duration;

use rulesim_e2e::{Ipc, root};

/// The checker, seeded episodes against `rulesim run --in-process --planner script:`, a vector
/// of four environments, a policy that raises, bad input, the version check, the registration,
/// the reward vectors of the bundled variants and of a user's variant and rule set (issue 25's
/// `sa-lex-keep` with `keep_lane`, read through `rulesim variants`): every test of the suite
/// passes, and no shared-memory file of an environment is left.
#[test]
fn the_python_environment_suite_passes() {
    let ipc = Ipc::new("py_env");
    let py = rulesim_e2e::gym_python();
    let bin = rulesim_e2e::rulesim_bin();
    let mut cmd = std::process::Command::new(&py);
    cmd.args([
        "-m",
        "unittest",
        "discover",
        "-v",
        "-s",
        "client-sdk/python/tests",
    ])
    .current_dir(root())
    .env("RULESIM_BIN", &bin)
    .stdin(std::process::Stdio::null());
    let mut p = ipc.spawn_cmd("unittest", cmd);
    let status = p
        .wait(Duration::from_secs(600))
        .unwrap_or_else(|| panic!("the suite still runs after 600 s: {}", p.stderr()));
    let log = p.stderr();
    assert!(status.success(), "{log}");
    // unittest reports on stderr: every test ran and none was skipped
    let ran = log
        .lines()
        .find_map(|l| l.strip_prefix("Ran ").and_then(|r| r.split(' ').next()))
        .and_then(|n| n.parse::<u32>().ok())
        .unwrap_or_else(|| panic!("no 'Ran N tests' line: {log}"));
    assert!(ran >= 19, "only {ran} tests ran: {log}");
    assert!(!log.contains("skipped"), "{log}");
    assert!(log.trim_end().ends_with("OK"), "{log}");
    // nothing of iceoryx2 outlived its files (iceoryx2 prints this when it does)
    assert!(!log.contains("static storage was already removed"), "{log}");
}
