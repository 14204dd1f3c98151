//! The Gymnasium environment of the Python client (`rulesim_client.env.RulesimEnv`): its
//! unittest suite (`client-sdk/python/tests/`) against this checkout's `rulesim` binary, with
//! the package installed as a user installs it (`pip install "./client-sdk/python[gym]"`); and
//! that install alone, in a fresh venv, bringing its own server.
// the suite runs as a real process with a timeout; the install is timed
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::ffi::OsString;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use rulesim_e2e::{Ipc, root};

/// Held by each test of this file for all its run: a build of the package (maturin runs cargo)
/// relinks `target/debug/rulesim`, which the suite runs, leaving it missing for a while.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The checker, seeded episodes against `rulesim run --in-process --planner script:`, a vector
/// of four environments, a policy that raises, bad input, the version check, the registration,
/// the reward vectors of the bundled variants and of a user's variant and rule set (issue 25's
/// `sa-lex-keep` with `keep_lane`, read through `rulesim variants`): every test of the suite
/// passes, and no shared-memory file of an environment is left.
#[test]
fn the_python_environment_suite_passes() {
    let _alone = one_at_a_time();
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
    assert!(ran >= 22, "only {ran} tests ran: {log}");
    assert!(!log.contains("skipped"), "{log}");
    assert!(log.trim_end().ends_with("OK"), "{log}");
    // nothing of iceoryx2 outlived its files (iceoryx2 prints this when it does)
    assert!(!log.contains("static storage was already removed"), "{log}");
}

/// The episode of the fresh-install test, run by the venv's python (not activated): it prints
/// the binary the package found and the end of an episode played with gap keeping.
const OWN_SERVER_SCRIPT: &str = r#"
import json, os, shutil, sys
assert sys.prefix != sys.base_prefix, "runs in the venv"
assert "VIRTUAL_ENV" not in os.environ and "RULESIM_BIN" not in os.environ, "not activated"
assert shutil.which("rulesim") is None, shutil.which("rulesim")
from rulesim_client import wire
from rulesim_client.env import RulesimEnv
from rulesim_client.server import bundled_binary, find_binary
env = RulesimEnv("scenarios/hand/hand_02_ego_left_merger_ahead.toml")
obs, info = env.reset(seed=0)
steps, done = 0, False
while not done:
    obs, reward, terminated, truncated, info = env.step(wire.GAP_KEEPING)
    steps += 1
    done = terminated or truncated
env.close()
print(json.dumps({"found": find_binary(), "bundled": bundled_binary(), "steps": steps,
                  "tick": info["tick"], "outcome": info["outcome"],
                  "terminated": terminated, "truncated": truncated}))
"#;

/// Where `name` is on `path`, if anywhere.
fn which(name: &str, path: &OsString) -> Option<PathBuf> {
    std::env::split_paths(path)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// Issue 28's done-when: in a fresh venv, with no `rulesim` on the PATH and no $RULESIM_BIN,
/// `pip install "./client-sdk/python[gym]"` builds the binary and installs it with the
/// package, and `RulesimEnv("scenarios/hand/hand_02_ego_left_merger_ahead.toml")`, run by the
/// venv's python by its absolute path (the venv not activated, as a notebook kernel runs it),
/// finds that binary, resets and steps to the end of an episode. The build is the tests' dev
/// profile after `rulesim_bin` (`rulesim_e2e::maturin_args`; `MATURIN_PEP517_ARGS= cargo test
/// ...` builds in the release profile, as a user's install does).
#[test]
fn a_fresh_pip_install_brings_its_own_server() {
    let _alone = one_at_a_time();
    rulesim_e2e::rulesim_bin(); // then maturin's cargo build has nothing left to do
    let ipc = Ipc::new("py_own_server");
    let py = rulesim_e2e::fresh_venv("rulesim-fresh-venv");
    let venv_bin = py.parent().expect("the venv's bin/").to_path_buf();
    // the PATH less every folder holding a `rulesim`; cargo and rustc, which the build needs,
    // linked into a folder of their own when they were in one of those
    let path = std::env::var_os("PATH").unwrap_or_default();
    let mut kept: Vec<PathBuf> = std::env::split_paths(&path)
        .filter(|d| !d.join("rulesim").exists())
        .collect();
    let tools = ipc.dir.join("tools");
    std::fs::create_dir_all(&tools).unwrap();
    for tool in ["cargo", "rustc"] {
        let stripped = std::env::join_paths(&kept).unwrap();
        if which(tool, &stripped).is_none() {
            let at = which(tool, &path).unwrap_or_else(|| panic!("no {tool} on the PATH"));
            std::os::unix::fs::symlink(at, tools.join(tool)).unwrap();
        }
    }
    kept.push(tools);
    let path = std::env::join_paths(kept).unwrap();
    assert!(which("rulesim", &path).is_none());
    let clean = |cmd: &mut Command| {
        cmd.current_dir(root())
            .env("PATH", &path)
            .env("MATURIN_PEP517_ARGS", rulesim_e2e::maturin_args())
            .env_remove("RULESIM_BIN")
            .env_remove("VIRTUAL_ENV")
            .env_remove("PYTHONPATH")
            .stdin(Stdio::null());
    };

    let start = Instant::now();
    let mut install = Command::new(&py);
    install.args(["-m", "pip", "install", "-q", "./client-sdk/python[gym]"]);
    clean(&mut install);
    let o = {
        let _build = rulesim_e2e::package_build_lock();
        install.output().expect("pip runs")
    };
    let installed = start.elapsed();
    assert!(o.status.success(), "{}", rulesim_e2e::stderr(&o));
    let bundled = venv_bin.join("rulesim");
    assert!(bundled.is_file(), "{} not installed", bundled.display());

    let script = ipc.dir.join("own_server.py");
    std::fs::write(&script, OWN_SERVER_SCRIPT).unwrap();
    let start = Instant::now();
    let mut run = Command::new(&py);
    run.arg(&script);
    clean(&mut run);
    let mut p = ipc.spawn_cmd("own_server", run);
    let status = p
        .wait(Duration::from_secs(300))
        .unwrap_or_else(|| panic!("the episode still runs after 300 s: {}", p.stderr()));
    assert!(status.success(), "{}", p.stderr());
    let played = start.elapsed();
    let got: serde_json::Value = serde_json::from_str(p.stdout().trim())
        .unwrap_or_else(|e| panic!("{e}: {} {}", p.stdout(), p.stderr()));
    let bundled = bundled.to_str().unwrap();
    assert_eq!(got["found"], bundled, "{got}");
    assert_eq!(got["bundled"], bundled, "{got}");
    let steps = got["steps"].as_u64().unwrap();
    assert!(steps > 0, "{got}");
    assert_eq!(got["tick"], steps, "{got}");
    assert!(
        ["goal", "collision", "off_road", "timeout"].contains(&got["outcome"].as_str().unwrap()),
        "{got}"
    );
    assert!(
        got["terminated"] == true || got["truncated"] == true,
        "{got}"
    );
    // the times, to the test log (straight to stderr: shown without `--nocapture` too)
    let _ = writeln!(
        std::io::stderr(),
        "pip install (MATURIN_PEP517_ARGS={:?}) {:.1} s; the episode, {steps} steps, {:.1} s",
        rulesim_e2e::maturin_args(),
        installed.as_secs_f64(),
        played.as_secs_f64()
    );
}
