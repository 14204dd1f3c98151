//! `rulesim-e2e`: end-to-end tests of rulesim over real processes and real files.
//!
//! Owns: helpers to build and locate the `rulesim` binary (the suite's files are this
//! package's `[[test]]` targets, listed in `tests/Cargo.toml`), to make per-test scratch folders,
//! and, for the IPC tests, a per-test iceoryx2 prefix ([`Ipc`]) with process guards ([`Proc`])
//! that kill their child on drop and wait with timeouts only; the tests themselves live in
//! `tests/tests/`.
//!
//! May depend on: every rulesim crate (it only reads their file formats, and drives the binary).
// end-to-end tests wait for real processes with timeouts
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .canonicalize()
        .expect("workspace root")
}

/// How many scenario files the bundled hand set has (`scenarios/hand/*.toml`).
pub fn hand_scenario_count() -> usize {
    std::fs::read_dir(root().join("scenarios/hand"))
        .expect("scenarios/hand")
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "toml"))
        })
        .count()
}

/// The `rulesim` binary the suite drives, built once per test process by
/// `cargo build -p rulesim --bin rulesim` in the profile the suite itself was built with (the
/// folder name above the test executable's `deps/`: `debug` is `dev`), so a warm build costs
/// cargo's freshness check only. The suite is its own package (`rulesim-e2e`), and a package
/// cannot depend on another's binary on stable cargo, so cargo does not build it for the
/// suite. The path comes from cargo's own artifact message, so `CARGO_TARGET_DIR`, a
/// `build-dir` or a `--target` are honoured as cargo honours them.
pub fn rulesim_bin() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(build_rulesim).clone()
}

/// The cargo profile the running test executable was built with.
fn test_profile() -> String {
    let exe = std::env::current_exe().expect("the test executable");
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .and_then(Path::file_name)
        .and_then(|d| d.to_str())
        .expect("the test executable is in <target>/<profile>/deps/");
    match dir {
        "debug" => "dev".into(),
        other => other.into(),
    }
}

fn build_rulesim() -> PathBuf {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let profile = test_profile();
    let o = Command::new(&cargo)
        .args(["build", "-p", "rulesim", "--bin", "rulesim", "--profile"])
        .arg(&profile)
        .args(["--message-format", "json-render-diagnostics"])
        .current_dir(root())
        .stdin(Stdio::null())
        .output()
        .expect("cargo runs");
    assert!(
        o.status.success(),
        "cargo build -p rulesim --profile {profile} failed:\n{}",
        stderr(&o)
    );
    let bin = String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|m| m["reason"] == "compiler-artifact" && m["target"]["name"] == "rulesim")
        .find_map(|m| m["executable"].as_str().map(PathBuf::from))
        .expect("cargo's artifact message names the rulesim executable");
    assert!(bin.exists(), "{} missing after cargo build", bin.display());
    bin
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

/// Standard output of a run that must have succeeded (else the test fails with its stderr).
pub fn ok(o: &Output) -> String {
    assert!(o.status.success(), "exit {:?}: {}", o.status, stderr(o));
    stdout(o)
}

/// Where a point's foot lies on a polyline: the distance, the arc length, the segment and the
/// fraction of the segment.
#[derive(Debug, Clone, Copy)]
pub struct Foot {
    /// Distance from the point.
    pub d: f64,
    /// Arc length of the foot along the line.
    pub s: f64,
    /// The segment it lies on.
    pub seg: usize,
    /// The fraction of that segment.
    pub u: f64,
}

impl Foot {
    /// The value at the foot of one given per point of the line, linear in between (a lane's
    /// width).
    pub fn interpolate(&self, values: &[f64]) -> f64 {
        values[self.seg] + (values[self.seg + 1] - values[self.seg]) * self.u
    }
}

/// The nearest foot of `p` on the polyline `line`.
pub fn foot(p: [f64; 2], line: &[[f64; 2]]) -> Foot {
    let mut best = Foot {
        d: f64::INFINITY,
        s: 0.0,
        seg: 0,
        u: 0.0,
    };
    let mut acc = 0.0;
    for (i, w) in line.windows(2).enumerate() {
        let (ax, ay, bx, by) = (w[0][0], w[0][1], w[1][0], w[1][1]);
        let (dx, dy) = (bx - ax, by - ay);
        let l2 = dx * dx + dy * dy;
        let u = (((p[0] - ax) * dx + (p[1] - ay) * dy) / l2).clamp(0.0, 1.0);
        let d = (p[0] - ax - u * dx).hypot(p[1] - ay - u * dy);
        if d < best.d {
            best = Foot {
                d,
                s: acc + u * l2.sqrt(),
                seg: i,
                u,
            };
        }
        acc += l2.sqrt();
    }
    best
}

/// The length of a polyline.
pub fn polyline_length(line: &[[f64; 2]]) -> f64 {
    line.windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum()
}

/// A JSON array of `[x, y]` points.
pub fn json_points(v: &serde_json::Value) -> Vec<[f64; 2]> {
    v.as_array()
        .expect("an array of points")
        .iter()
        .map(|p| [p[0].as_f64().expect("x"), p[1].as_f64().expect("y")])
        .collect()
}

/// A JSON array of numbers.
pub fn json_numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("an array of numbers")
        .iter()
        .map(|w| w.as_f64().expect("a number"))
        .collect()
}

/// A reference tool's centre line of one lane (`pts`, with the width at each point) against a
/// rulesim lane (`center`, `widths`): every point within `tol_d` of the lane's centre line,
/// the width there within `tol_w`, and both starting at the same end (within `tol_d`). `what`
/// and `oracle` name the lane and the tool in failures. Returns the largest deviations
/// (centre line, width).
pub fn compare_lane(
    what: &str,
    oracle: &str,
    (pts, pt_widths): (&[[f64; 2]], &[f64]),
    (center, widths): (&[[f64; 2]], &[f64]),
    (tol_d, tol_w): (f64, f64),
) -> (f64, f64) {
    let (mut worst_d, mut worst_w) = (0.0f64, 0.0f64);
    for (p, w) in pts.iter().zip(pt_widths) {
        let f = foot(*p, center);
        let (d, ow) = (f.d, f.interpolate(widths));
        assert!(
            d <= tol_d,
            "{what}: {oracle}'s centre point {p:?} is {d:.3} m off"
        );
        assert!(
            (ow - w).abs() <= tol_w,
            "{what}: width {ow:.3} at {p:?} vs {oracle}'s {w:.3}"
        );
        worst_d = worst_d.max(d);
        worst_w = worst_w.max((ow - w).abs());
    }
    let (a, b) = (pts[0], center[0]);
    assert!(
        (a[0] - b[0]).hypot(a[1] - b[1]) <= tol_d,
        "{what}: starts at {b:?}, {oracle}'s at {a:?}"
    );
    (worst_d, worst_w)
}

/// `rulesim map import MAP --out OUT` must refuse `map`: it fails, standard error says `want`
/// and no panic, and nothing is written (neither OUT nor its `.partial`).
pub fn import_refused(map: &Path, out: &Path, want: &str) {
    let o = rulesim(&[
        "map",
        "import",
        map.to_str().expect("a UTF-8 path"),
        "--out",
        out.to_str().expect("a UTF-8 path"),
    ]);
    let name = map.display();
    assert!(!o.status.success(), "{name} imported");
    let err = stderr(&o);
    assert!(err.contains(want), "{name}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists(), "{name}: an output was written");
    assert!(!out.with_extension("partial").exists());
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// grids/paper-rulesim.toml's `behavior` (the golden test checks they agree).
pub const RULESIM_BEHAVIOR: &str = r#"{ cut_in_check = true, lane_end = "bumper", ego_lane_change = "revert", idm_leader = "overlap", lane_change_targets = "longer", tracking = "pursuit" }"#;

/// The rulesim profile's rule set and behaviour, as `rulesim run` arguments.
pub const RULESIM_WORLD: &[&str] = &[
    "--rules",
    "scenarios/rules/merge-rulesim.toml",
    "--behavior",
    RULESIM_BEHAVIOR,
];

/// The rulesim profile's MCTS overrides, as `rulesim run` arguments.
pub const RULESIM_MCTS_SETS: &[&str] = &[
    "--set",
    "monitor=tick",
    "--set",
    "accel_cost=step",
    "--set",
    "predict_neighbours=own",
];

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs `rulesim` with `args` and asserts a refusal: a failing exit whose standard error
/// contains `want`.
pub fn refused(args: &[&str], want: &str) {
    let o = rulesim(args);
    assert!(!o.status.success(), "{args:?}: {}", stdout(&o));
    assert!(
        stderr(&o).contains(want),
        "{args:?}: want {want:?} in {}",
        stderr(&o)
    );
}

/// The cargo target folder: `$CARGO_TARGET_DIR`, else `target/` of the workspace. The venvs
/// live in it, and the package's build (maturin runs cargo) compiles into it too.
fn target_dir() -> PathBuf {
    std::env::var("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root().join("target"))
}

/// The Python of the venv `name` under the cargo target folder, created by `python3 -m venv`
/// when it has none (`fresh`: removed and created anew).
fn new_venv(name: &str, fresh: bool) -> Result<PathBuf, String> {
    let venv = target_dir().join(name);
    let py = venv.join("bin").join("python");
    if fresh {
        let _ = std::fs::remove_dir_all(&venv);
    }
    if py.exists() {
        return Ok(py);
    }
    let st = Command::new("python3")
        .args(["-m", "venv"])
        .arg(&venv)
        .output()
        .map_err(|e| format!("python3 cannot be started: {e}"))?;
    if !st.status.success() {
        return Err(format!(
            "python3 -m venv {} failed: {}",
            venv.display(),
            stderr(&st)
        ));
    }
    Ok(py)
}

/// Whether `py` imports `module` (a comma-separated list of modules, as `import` takes).
fn imports(py: &Path, module: &str) -> bool {
    Command::new(py)
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Runs `pip` of `py` with `args` from the workspace root; its standard output, or why not.
fn pip(py: &Path, args: &[&std::ffi::OsStr]) -> Result<String, String> {
    pip_with(py, args, |_| {})
}

/// [`pip`] with the command set up further by `set` first.
fn pip_with(
    py: &Path,
    args: &[&std::ffi::OsStr],
    set: impl FnOnce(&mut Command),
) -> Result<String, String> {
    let mut cmd = Command::new(py);
    cmd.args(["-m", "pip"])
        .args(args)
        .current_dir(root())
        .env("MATURIN_PEP517_ARGS", maturin_args());
    set(&mut cmd);
    let o = cmd
        .output()
        .map_err(|e| format!("pip cannot be started: {e}"))?;
    if o.status.success() {
        Ok(stdout(&o))
    } else {
        Err(format!(
            "pip {} failed (is PyPI reachable?): {}",
            args.iter()
                .map(|a| a.to_string_lossy())
                .collect::<Vec<_>>()
                .join(" "),
            stderr(&o)
        ))
    }
}

/// A venv `name` under the cargo target folder with the requirements file `req` (relative to
/// the workspace) installed, created and filled on first use, checked by importing `module`.
fn venv(name: &str, req: &str, module: &str) -> Result<PathBuf, String> {
    let req = root().join(req);
    venv_with(name, &["-r".as_ref(), req.as_os_str()], module)
}

/// A venv `name` under the cargo target folder, filled on first use by `pip install ARGS` run
/// from the workspace root, checked by importing `module`.
fn venv_with(name: &str, pip_args: &[&std::ffi::OsStr], module: &str) -> Result<PathBuf, String> {
    let py = new_venv(name, false)?;
    if imports(&py, module) {
        return Ok(py);
    }
    pip(
        &py,
        &[&["install".as_ref(), "-q".as_ref()], pip_args].concat(),
    )?;
    if imports(&py, module) {
        Ok(py)
    } else {
        Err(format!(
            "{module} still not importable with {}",
            py.display()
        ))
    }
}

/// A fresh venv `name` under the cargo target folder (removed and created anew), for a test
/// that installs the package as a user does; its Python. Panics when Python is unavailable.
pub fn fresh_venv(name: &str) -> PathBuf {
    new_venv(name, true).unwrap_or_else(|e| panic!("a fresh venv needs Python: {e}"))
}

/// `MATURIN_PEP517_ARGS` for the tests' builds of the package (`client-sdk/python` builds the
/// `rulesim` binary with maturin, which runs cargo in this target folder): `--profile dev`, so
/// a build reuses the binary that [`rulesim_bin`] builds (cargo has nothing left to do) instead
/// of compiling the whole workspace again in the release profile. When the variable is set,
/// its value: empty gives the release build a user's `pip install` makes.
pub fn maturin_args() -> String {
    std::env::var("MATURIN_PEP517_ARGS").unwrap_or_else(|_| "--profile dev".into())
}

/// Held while a test builds the package: maturin writes every build to the same file under
/// `target/wheels/`, so two builds of one test process must not overlap.
pub fn package_build_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// This checkout's `rulesim-client` wheel, with its `rulesim` binary, built once per test
/// process by `pip wheel --no-deps ./client-sdk/python` with `py` (into the cargo target
/// folder's `rulesim-client-wheel/`), after [`rulesim_bin`] so that the build reuses that
/// binary ([`maturin_args`]). Every venv of the test process installs this one file.
pub fn client_wheel(py: &Path) -> PathBuf {
    static WHEEL: OnceLock<PathBuf> = OnceLock::new();
    WHEEL
        .get_or_init(|| {
            rulesim_bin();
            let dir = target_dir().join("rulesim-client-wheel");
            let _ = std::fs::remove_dir_all(&dir);
            let _build = package_build_lock();
            pip(
                py,
                &[
                    "wheel".as_ref(),
                    "-q".as_ref(),
                    "--no-deps".as_ref(),
                    "-w".as_ref(),
                    dir.as_os_str(),
                    "./client-sdk/python".as_ref(),
                ],
            )
            .unwrap_or_else(|e| panic!("building the rulesim-client wheel failed: {e}"));
            let wheels: Vec<PathBuf> = std::fs::read_dir(&dir)
                .expect("the wheel folder")
                .map(|e| e.expect("a wheel folder entry").path())
                .filter(|p| p.extension().is_some_and(|x| x == "whl"))
                .collect();
            assert_eq!(
                wheels.len(),
                1,
                "one wheel in {}: {wheels:?}",
                dir.display()
            );
            // platform-tagged (it holds a binary), not `py3-none-any`
            let name = wheels[0]
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            assert!(
                name.starts_with("rulesim_client-") && !name.ends_with("-any.whl"),
                "{name}"
            );
            wheels[0].clone()
        })
        .clone()
}

/// A Python with the project's client requirements (`client-sdk/python/requirements.txt`,
/// i.e. the PyPI `iceoryx2` binding), in a venv under the cargo target folder, created and
/// filled on first use. Panics loudly when Python or PyPI is unavailable: the Python tests
/// never pass silently.
pub fn python() -> PathBuf {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| {
        venv(
            "rulesim-pyenv",
            "client-sdk/python/requirements.txt",
            "iceoryx2",
        )
        .unwrap_or_else(|e| panic!("the Python client tests need Python and PyPI: {e}"))
    })
    .clone()
}

/// A Python with this checkout's `rulesim_client` installed as a user installs it, the package
/// with its `[gym]` extra (plus `dev`, the type checker; versions pinned by
/// `client-sdk/python/constraints-gym.txt`), in a venv under the cargo target folder: from
/// [`client_wheel`], the wheel `pip install "./client-sdk/python[gym]"` builds, so it comes
/// with its `rulesim` binary. The venv is filled on first use; the package itself is
/// reinstalled from that wheel (with no cargo on the PATH) in every test process, so the tests
/// see the current sources.
/// Panics loudly when Python or PyPI is unavailable.
pub fn gym_python() -> PathBuf {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| {
        let need = "the Python environment tests need Python and PyPI";
        let py = new_venv("rulesim-gymenv", false).unwrap_or_else(|e| panic!("{need}: {e}"));
        let wheel = client_wheel(&py);
        if !imports(&py, "gymnasium, mypy, rulesim_client.env") {
            let with_extras = format!("{}[gym,dev]", wheel.display());
            pip(
                &py,
                &[
                    "install".as_ref(),
                    "-q".as_ref(),
                    "-c".as_ref(),
                    "client-sdk/python/constraints-gym.txt".as_ref(),
                    with_extras.as_ref(),
                ],
            )
            .unwrap_or_else(|e| panic!("{need}: {e}"));
        }
        // with no cargo on the PATH: the wheel installs without a Rust toolchain
        let path = std::env::var_os("PATH").unwrap_or_default();
        let no_cargo = std::env::join_paths(
            std::env::split_paths(&path).filter(|d| !d.join("cargo").exists()),
        )
        .expect("a PATH");
        pip_with(
            &py,
            &[
                "install".as_ref(),
                "-q".as_ref(),
                "--no-deps".as_ref(),
                "--force-reinstall".as_ref(),
                wheel.as_os_str(),
            ],
            |c| {
                c.env("PATH", &no_cargo).env_remove("CARGO");
            },
        )
        .unwrap_or_else(|e| panic!("reinstalling rulesim_client failed: {e}"));
        py
    })
    .clone()
}

/// A Python for a reference tool: its requirements `req` installed in its own venv `name` under
/// the cargo target folder, created and filled on first use and kept in `cell`. `None`, with the
/// reason printed, when Python or the requirements cannot be installed here: the oracle tests
/// then skip, saying so.
fn oracle_venv(
    cell: &'static OnceLock<Result<PathBuf, String>>,
    name: &str,
    req: &str,
    module: &str,
) -> Option<PathBuf> {
    match cell.get_or_init(|| venv(name, req, module)) {
        Ok(p) => Some(p.clone()),
        Err(why) => {
            // the reason goes to the test log: a skip is never silent
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED: the {module} oracle is not available: {why}"
            );
            None
        }
    }
}

/// A Python with the reference tools of `tests/oracles/requirements.txt` (the `lanelet2` wheel)
/// ([`oracle_venv`]: `None` when it cannot be installed here).
pub fn oracle_python() -> Option<PathBuf> {
    static PY: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    oracle_venv(
        &PY,
        "rulesim-oracle-env",
        "tests/oracles/requirements.txt",
        "lanelet2",
    )
}

/// A Python with pyxodr, an independent OpenDRIVE reader (`tests/oracles/requirements-pyxodr.txt`)
/// ([`oracle_venv`]: `None` when it cannot be installed here).
pub fn pyxodr_python() -> Option<PathBuf> {
    static PY: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    oracle_venv(
        &PY,
        "rulesim-pyxodr-env",
        "tests/oracles/requirements-pyxodr.txt",
        "pyxodr",
    )
}

/// A Python with commonroad-io 2024.3, CommonRoad's own reader
/// (`tests/oracles/requirements-commonroad.txt`) ([`oracle_venv`]: `None` when it cannot be
/// installed here).
pub fn commonroad_python() -> Option<PathBuf> {
    static PY: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    oracle_venv(
        &PY,
        "rulesim-commonroad-env",
        "tests/oracles/requirements-commonroad.txt",
        "commonroad",
    )
}

/// The longest a command of [`Ipc`]'s helpers may take (an MCTS episode over IPC in a debug
/// build on a busy machine included).
pub const IPC_TIMEOUT: Duration = Duration::from_secs(120);

/// One test's iceoryx2 world: a unique file prefix (passed to every process it starts as
/// `RULESIM_IOX_PREFIX`) and a scratch folder. Dropping it removes the shared-memory and
/// `/tmp/iceoryx2` entries carrying its prefix, and nothing else.
pub struct Ipc {
    /// The iceoryx2 file prefix.
    pub prefix: String,
    /// Scratch folder of the test.
    pub dir: PathBuf,
}

impl Ipc {
    /// A fresh prefix and scratch folder for a test.
    pub fn new(test: &str) -> Self {
        use std::sync::atomic::{AtomicU32, Ordering};
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let prefix = format!("rst{:x}x{n}_", std::process::id());
        let ipc = Self {
            prefix,
            dir: scratch(test),
        };
        ipc.remove_own_files();
        ipc
    }

    /// A `rulesim` command with this test's prefix, from the workspace root.
    pub fn cmd(&self, args: &[&str]) -> Command {
        let mut c = Command::new(rulesim_bin());
        c.args(args)
            .current_dir(root())
            .env("RULESIM_IOX_PREFIX", &self.prefix)
            .stdin(Stdio::null());
        c
    }

    /// Starts a long-running `rulesim` process (killed when the guard drops); its stdout and
    /// stderr go to files in the scratch folder.
    pub fn spawn(&self, label: &str, args: &[&str]) -> Proc {
        self.spawn_cmd(label, self.cmd(args))
    }

    /// Starts any program with this test's prefix (killed when the guard drops).
    pub fn spawn_program(&self, label: &str, program: &Path, args: &[&str]) -> Proc {
        let mut c = Command::new(program);
        c.args(args)
            .current_dir(root())
            .env("RULESIM_IOX_PREFIX", &self.prefix)
            .stdin(Stdio::null());
        self.spawn_cmd(label, c)
    }

    /// Starts a prepared command (killed when the guard drops).
    pub fn spawn_cmd(&self, label: &str, mut cmd: Command) -> Proc {
        let out = self.dir.join(format!("{label}.out"));
        let err = self.dir.join(format!("{label}.err"));
        let child = cmd
            .stdout(std::fs::File::create(&out).expect("stdout file"))
            .stderr(std::fs::File::create(&err).expect("stderr file"))
            .spawn()
            .expect("rulesim starts");
        Proc {
            label: label.to_string(),
            child: Some(child),
            out,
            err,
        }
    }

    /// Starts `rulesim serve --instance INSTANCE EXTRA..` (logging at info, so a failing test
    /// shows what it did) and waits until its control service answers.
    pub fn serve(&self, instance: &str, extra: &[&str]) -> Proc {
        let mut args = vec!["serve", "--instance", instance];
        args.extend_from_slice(extra);
        let mut cmd = self.cmd(&args);
        cmd.env("RULESIM_LOG", "info");
        let p = self.spawn_cmd(&format!("serve-{instance}"), cmd);
        let st = self.run(
            &format!("status-{instance}"),
            &["status", "--instance", instance, "--json"],
            IPC_TIMEOUT,
        );
        assert!(
            st.status.success(),
            "server did not come up: {} / server: {}",
            st.stderr,
            p.stderr()
        );
        p
    }

    /// Starts `rulesim plan --instance INSTANCE EXTRA..`.
    pub fn plan(&self, label: &str, instance: &str, extra: &[&str]) -> Proc {
        let mut args = vec!["plan", "--instance", instance];
        args.extend_from_slice(extra);
        self.spawn(label, &args)
    }

    /// `rulesim episode --instance INSTANCE --json EXTRA..`: the result without its timing
    /// fields (the command must succeed).
    pub fn episode(&self, label: &str, instance: &str, extra: &[&str]) -> serde_json::Value {
        let mut args = vec!["episode", "--instance", instance, "--json"];
        args.extend_from_slice(extra);
        self.run(label, &args, IPC_TIMEOUT).result()
    }

    /// `rulesim run --in-process --scenario SCENARIO --planner PLANNER --json`: the result
    /// without its timing fields.
    pub fn in_process(&self, scenario: &str, planner: &str) -> serde_json::Value {
        let args = [
            "run",
            "--in-process",
            "--scenario",
            scenario,
            "--planner",
            planner,
            "--json",
        ];
        self.run("inproc", &args, IPC_TIMEOUT).result()
    }

    /// Shuts a server down with `rulesim shutdown` and checks that it exits cleanly.
    pub fn shutdown(&self, instance: &str, server: &mut Proc) {
        let o = self.run(
            &format!("shutdown-{instance}"),
            &["shutdown", "--instance", instance],
            IPC_TIMEOUT,
        );
        assert!(o.status.success(), "{}", o.stderr);
        let st = server.expect_exit(Duration::from_secs(10));
        assert!(st.success(), "server exit {st:?}: {}", server.stderr());
    }

    /// Runs `rulesim` to its end, failing the test if it takes longer than `timeout`.
    pub fn run(&self, label: &str, args: &[&str], timeout: Duration) -> Finished {
        let mut p = self.spawn(label, args);
        let status = p
            .wait(timeout)
            .unwrap_or_else(|| panic!("{label}: still running after {timeout:?}: {}", p.stderr()));
        Finished {
            status,
            stdout: p.stdout(),
            stderr: p.stderr(),
        }
    }

    /// The `/dev/shm` entries of this test's prefix, sorted (for leak checks).
    pub fn shm_entries(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&self.prefix))
                    .collect()
            })
            .unwrap_or_default();
        v.sort();
        v
    }

    fn remove_own_files(&self) {
        rulesim_client::remove_prefix_files(&self.prefix);
    }
}

impl Drop for Ipc {
    fn drop(&mut self) {
        self.remove_own_files();
    }
}

/// A process that ran to its end.
#[derive(Debug)]
pub struct Finished {
    /// Exit status.
    pub status: ExitStatus,
    /// Its standard output.
    pub stdout: String,
    /// Its standard error.
    pub stderr: String,
}

impl Finished {
    /// The JSON of stdout without the wall-clock planning statistics
    /// ([`without_timing`]), for comparing results of different runs.
    pub fn result(&self) -> serde_json::Value {
        without_timing(self.json())
    }

    /// Standard output parsed as one JSON value (the command must have succeeded).
    pub fn json(&self) -> serde_json::Value {
        assert!(
            self.status.success(),
            "exit {:?}: {}",
            self.status,
            self.stderr
        );
        serde_json::from_str(self.stdout.trim())
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.stdout))
    }

    /// Asserts that the command failed and that its standard error says each of `needles`.
    #[track_caller]
    pub fn fails_saying(&self, needles: &[&str]) {
        assert!(
            !self.status.success(),
            "expected a failure, exit {:?}: {}",
            self.status,
            self.stdout
        );
        for n in needles {
            assert!(self.stderr.contains(n), "missing {n:?} in: {}", self.stderr);
        }
    }
}

/// A running child process, killed (SIGKILL) when dropped.
pub struct Proc {
    label: String,
    child: Option<Child>,
    out: PathBuf,
    err: PathBuf,
}

impl Proc {
    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Waits up to `timeout` for the exit.
    pub fn wait(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        let child = self.child.as_mut()?;
        loop {
            if let Some(s) = child.try_wait().expect("try_wait") {
                return Some(s);
            }
            if start.elapsed() >= timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits up to `timeout` for an exit and panics (with its stderr) if it does not come.
    pub fn expect_exit(&mut self, timeout: Duration) -> ExitStatus {
        self.wait(timeout).unwrap_or_else(|| {
            panic!(
                "{} did not exit within {timeout:?}: {}",
                self.label,
                self.stderr()
            )
        })
    }

    /// SIGKILL, and reap.
    pub fn kill(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Sends SIGTERM.
    pub fn terminate(&self) {
        let st = Command::new("kill")
            .args(["-TERM", &self.pid().to_string()])
            .status()
            .expect("kill runs");
        assert!(st.success());
    }

    /// Waits until its stderr contains `needle` (panics after `timeout`).
    pub fn wait_for_stderr(&self, needle: &str, timeout: Duration) {
        let start = Instant::now();
        while !self.stderr().contains(needle) {
            assert!(
                start.elapsed() < timeout,
                "{}: no '{needle}' on stderr within {timeout:?}: {}",
                self.label,
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Standard output so far.
    pub fn stdout(&self) -> String {
        std::fs::read_to_string(&self.out).unwrap_or_default()
    }

    /// Standard error so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.err).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

/// An episode result without its wall-clock planning statistics (`planning_ms_mean`,
/// `planning_ms_max`, `iterations_per_s`): measurements that differ between runs, unlike
/// every other field.
pub fn without_timing(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(o) = v.as_object_mut() {
        for k in ["planning_ms_mean", "planning_ms_max", "iterations_per_s"] {
            o.remove(k);
        }
    }
    v
}
