//! The evaluation daemon (`rulesim evald`) and its client (`rulesim jobs`) over real
//! processes: jobs give exactly the rows `rulesim batch` gives, a daemon killed with SIGKILL
//! and started again resumes them with no row lost or repeated, cancel keeps a job's rows, a
//! bad grid is refused at submission with its position, one daemon per data folder, and the
//! Python client speaks the same requests.

// waiting for real processes with deadlines
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use rulesim_e2e::{Ipc, Proc, root};

const T: Duration = Duration::from_secs(300);

/// A grid over the hand scenarios (12) with these variants, budget and seeds.
fn grid(dir: &Path, name: &str, variants: &str, iterations: u32, seeds: &str) -> String {
    let g = dir.join(format!("{name}.toml"));
    std::fs::write(
        &g,
        format!(
            "format = \"rulesim-grid\"\nversion = 1\nname = \"{name}\"\nscenario_sets = [\"{}\"]\n\
             variants = {variants}\niterations = [{iterations}]\nseeds = {seeds}\n",
            root().join("scenarios/hand").display()
        ),
    )
    .unwrap();
    g.display().to_string()
}

/// key -> (final digest, status) of a results CSV, checking that no key is there twice.
fn rows(csv: &Path) -> BTreeMap<String, (String, String)> {
    let text = std::fs::read_to_string(csv).unwrap_or_else(|e| panic!("{}: {e}", csv.display()));
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |n: &str| {
        head.iter()
            .position(|h| *h == n)
            .unwrap_or_else(|| panic!("no {n}"))
    };
    let (key, digest, status) = (col("key"), col("final_digest"), col("status"));
    let mut out = BTreeMap::new();
    for l in lines {
        // the fixed columns before `reason` hold no commas; the digest is counted from the end
        let f: Vec<&str> = l.split(',').collect();
        let from_end = head.len() - digest;
        let d = f[f.len() - from_end].to_string();
        let before = out.insert(f[key].to_string(), (d, f[status].to_string()));
        assert!(before.is_none(), "{} twice in {}", f[key], csv.display());
    }
    out
}

fn evald(ipc: &Ipc, label: &str, inst: &str, data: &Path) -> Proc {
    let p = ipc.spawn(
        label,
        &[
            "evald",
            "--instance",
            inst,
            "--data-dir",
            data.to_str().unwrap(),
            "--workers",
            "2",
        ],
    );
    // ready when it answers
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let o = ipc.run("list", &["jobs", "--daemon", inst, "list"], T);
        if o.status.success() {
            return p;
        }
        assert!(
            Instant::now() < deadline,
            "the daemon did not come up: {}",
            p.stderr()
        );
    }
}

fn jobs_json(ipc: &Ipc, args: &[&str]) -> serde_json::Value {
    let mut a = vec!["jobs", "--json"];
    a.extend_from_slice(args);
    let o = ipc.run("jobs", &a, T);
    assert!(
        o.status.success() || args[0] == "wait",
        "{args:?}: {}",
        o.stderr
    );
    serde_json::from_str(o.stdout.trim()).unwrap_or_else(|e| panic!("{e}: {}", o.stdout))
}

fn batch_rows(ipc: &Ipc, grid: &str, out: &Path) -> BTreeMap<String, (String, String)> {
    let o = ipc.run(
        "batch",
        &[
            "batch",
            "--grid",
            grid,
            "--out",
            out.to_str().unwrap(),
            "--workers",
            "2",
            "--json",
        ],
        T,
    );
    assert!(o.status.success(), "{}", o.stderr);
    rows(&out.join("results.csv"))
}

#[test]
fn jobs_give_the_rows_of_batch_and_a_killed_daemon_resumes_them() {
    let ipc = Ipc::new("jobs_kill");
    let data = ipc.dir.join("data");
    let a = grid(&ipc.dir, "a", "[\"sa-lex\"]", 60, "[0, 1]");
    let b = grid(&ipc.dir, "b", "[\"idm\", \"sa\"]", 20, "[0]");
    let inst = "evald-kill";
    let mut d = evald(&ipc, "evald", inst, &data);
    let ja = jobs_json(&ipc, &["--daemon", inst, "submit", &a]);
    let jb = jobs_json(&ipc, &["--daemon", inst, "submit", &b]);
    assert_eq!((ja["id"].as_u64(), jb["id"].as_u64()), (Some(1), Some(2)));
    assert_eq!(ja["state"], "queued");
    assert_eq!(ja["episodes"], 24);
    // SIGKILL while the first job runs, once it has rows
    let deadline = Instant::now() + T;
    loop {
        let s = jobs_json(&ipc, &["--daemon", inst, "status", "1"]);
        if s["done"].as_u64().unwrap() >= 3 {
            assert_eq!(s["state"], "running", "{s}");
            assert!(s["done"].as_u64().unwrap() < 24, "{s}");
            break;
        }
        assert!(Instant::now() < deadline, "no rows: {s}");
        std::thread::sleep(Duration::from_millis(200));
    }
    d.kill();
    // no daemon: said at once
    let t0 = Instant::now();
    let o = ipc.run("gone", &["jobs", "--daemon", inst, "list"], T);
    assert!(!o.status.success());
    assert!(
        o.stderr
            .contains("no evaluation daemon 'evald-kill' is running"),
        "{}",
        o.stderr
    );
    assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", t0.elapsed());
    // restarted on the same folder: both jobs finish, every episode counted once
    let mut d = evald(&ipc, "evald-2", inst, &data);
    for id in ["1", "2"] {
        let w = jobs_json(&ipc, &["--daemon", inst, "wait", id]);
        assert_eq!(w["state"], "done", "{w}");
        assert_eq!(w["done"], w["episodes"], "{w}");
        assert_eq!(w["failed"], 0, "{w}");
        assert!(Path::new(w["report"].as_str().unwrap()).is_file(), "{w}");
    }
    let job_rows = |id: &str| {
        let s = jobs_json(&ipc, &["--daemon", inst, "status", id]);
        assert!(
            s["results"]
                .as_str()
                .unwrap()
                .starts_with(data.to_str().unwrap()),
            "{s}"
        );
        rows(Path::new(s["results"].as_str().unwrap()))
    };
    assert_eq!(
        job_rows("1"),
        batch_rows(&ipc, &a, &ipc.dir.join("batch-a"))
    );
    assert_eq!(
        job_rows("2"),
        batch_rows(&ipc, &b, &ipc.dir.join("batch-b"))
    );
    let list = jobs_json(&ipc, &["--daemon", inst, "list"]);
    assert_eq!(list.as_array().unwrap().len(), 2);
    let o = ipc.run("shutdown", &["shutdown", "--instance", inst], T);
    assert!(o.status.success(), "{}", o.stderr);
    assert!(
        d.expect_exit(Duration::from_secs(30)).success(),
        "{}",
        d.stderr()
    );
}

#[test]
fn cancel_keeps_the_rows_bad_grids_and_second_daemons_are_refused() {
    let ipc = Ipc::new("jobs_cancel");
    let data = ipc.dir.join("data");
    let inst = "evald-cancel";
    let mut d = evald(&ipc, "evald", inst, &data);

    // one daemon per data folder
    let o = ipc.run(
        "second",
        &[
            "evald",
            "--instance",
            "evald-other",
            "--data-dir",
            data.to_str().unwrap(),
        ],
        T,
    );
    assert!(!o.status.success());
    assert!(
        o.stderr.contains("in use by another evaluation daemon"),
        "{}",
        o.stderr
    );

    // a malformed grid: refused with its position, nothing queued
    let bad = ipc.dir.join("bad.toml");
    std::fs::write(&bad, "format = \"rulesim-grid\"\nversion = 1\nname = 3\n").unwrap();
    let o = ipc.run(
        "bad",
        &["jobs", "--daemon", inst, "submit", bad.to_str().unwrap()],
        T,
    );
    assert!(!o.status.success());
    assert!(o.stderr.contains("bad.toml:3:8"), "{}", o.stderr);
    assert_eq!(
        jobs_json(&ipc, &["--daemon", inst, "list"]),
        serde_json::json!([])
    );

    // a queued job is cancelled at once, a running one stops with the rows it had
    let long = grid(&ipc.dir, "long", "[\"sa-lex\"]", 200, "[0, 1, 2]");
    let j1 = jobs_json(&ipc, &["--daemon", inst, "submit", &long]);
    let j2 = jobs_json(&ipc, &["--daemon", inst, "submit", &long]);
    let c2 = jobs_json(&ipc, &["--daemon", inst, "cancel", &j2["id"].to_string()]);
    assert_eq!(c2["state"], "cancelled", "{c2}");
    let id = j1["id"].to_string();
    let deadline = Instant::now() + T;
    while jobs_json(&ipc, &["--daemon", inst, "status", &id])["done"].as_u64() < Some(1) {
        assert!(Instant::now() < deadline);
        std::thread::sleep(Duration::from_millis(200));
    }
    jobs_json(&ipc, &["--daemon", inst, "cancel", &id]);
    let o = ipc.run(
        "wait",
        &["jobs", "--daemon", inst, "--json", "wait", &id],
        T,
    );
    assert!(!o.status.success(), "a cancelled job is not done");
    let w: serde_json::Value = serde_json::from_str(o.stdout.trim()).unwrap();
    assert_eq!(w["state"], "cancelled", "{w}");
    let kept = rows(Path::new(w["results"].as_str().unwrap()));
    assert_eq!(kept.len() as u64, w["done"].as_u64().unwrap());
    assert!(!kept.is_empty() && kept.len() < 36, "{}", kept.len());
    assert!(kept.values().all(|(_, s)| s == "ok"), "{kept:?}");
    let o = ipc.run("again", &["jobs", "--daemon", inst, "cancel", &id], T);
    assert!(o.stderr.contains("already cancelled"), "{}", o.stderr);

    // the daemon refuses episodes, a simulator server refuses jobs
    let o = ipc.run(
        "ep",
        &[
            "episode",
            "--instance",
            inst,
            "--scenario",
            "scenarios/hand/hand_03_zipper.toml",
        ],
        T,
    );
    assert!(
        o.stderr.contains("this is an evaluation daemon"),
        "{}",
        o.stderr
    );
    let mut server = ipc.serve("sim", &[]);
    let o = ipc.run("nojobs", &["jobs", "--daemon", "sim", "list"], T);
    assert!(
        o.stderr.contains("this is a simulator server"),
        "{}",
        o.stderr
    );
    ipc.shutdown("sim", &mut server);
    ipc.shutdown(inst, &mut d);
}

#[test]
fn the_python_jobs_client_submits_follows_and_waits() {
    let ipc = Ipc::new("jobs_py");
    let data = ipc.dir.join("data");
    let inst = "evald-py";
    let mut d = evald(&ipc, "evald", inst, &data);
    let g = grid(&ipc.dir, "py", "[\"idm\"]", 1, "[0]");
    let script = format!(
        "import json, sys\nsys.path.insert(0, 'client-sdk/python')\n\
         from rulesim_client.jobs import JobsClient, JobRefused\n\
         c = JobsClient({inst:?})\n\
         j = c.submit({g:?})\n\
         w = c.wait(j['id'], timeout=120)\n\
         try:\n    c.cancel(j['id'])\n    refused = ''\nexcept JobRefused as e:\n    refused = str(e)\n\
         s = c.wait(c.submit({g:?}, shard='1/2')['id'], timeout=120)\n\
         print(json.dumps({{'submitted': j, 'done': w, 'list': c.list(), 'refused': refused, 'shard': s}}))\n"
    );
    let py = rulesim_e2e::python();
    let mut p = ipc.spawn_program("py-jobs", &py, &["-c", &script]);
    assert!(p.expect_exit(T).success(), "{}", p.stderr());
    let r: serde_json::Value = serde_json::from_str(p.stdout().trim()).unwrap();
    assert_eq!(r["submitted"]["state"], "queued", "{r}");
    assert_eq!(r["done"]["state"], "done", "{r}");
    assert_eq!(r["done"]["done"], 12, "{r}");
    assert_eq!(r["list"].as_array().unwrap().len(), 2, "{r}");
    // a shard of the grid: half its episodes, in the shard's results file
    assert_eq!(r["shard"]["state"], "done", "{r}");
    assert_eq!(r["shard"]["episodes"], 6, "{r}");
    assert_eq!(r["shard"]["done"], 6, "{r}");
    assert!(
        r["shard"]["results"]
            .as_str()
            .unwrap()
            .ends_with("out/results-shard-1-of-2.csv"),
        "{r}"
    );
    assert!(
        r["refused"].as_str().unwrap().contains("already done"),
        "{r}"
    );
    // the same rows as the command line's daemon would give: batch's
    let got = rows(&data.join("jobs/000001/out/results.csv"));
    assert_eq!(got, batch_rows(&ipc, &g, &ipc.dir.join("batch")));
    ipc.shutdown(inst, &mut d);
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
        }
    }
}

#[test]
fn a_job_runs_on_the_snapshot_taken_at_submission() {
    let ipc = Ipc::new("jobs_snapshot");
    // a scenario set of our own, named by an absolute path, with the maps it reads
    let sc = ipc.dir.join("sc");
    copy_dir(&root().join("scenarios/hand"), &sc.join("hand"));
    copy_dir(&root().join("scenarios/maps"), &sc.join("maps"));
    let g = ipc.dir.join("g.toml");
    std::fs::write(
        &g,
        format!(
            "format = \"rulesim-grid\"\nversion = 1\nname = \"g\"\nscenario_sets = [\"{}\"]\n\
             variants = [\"idm\"]\niterations = [1]\nseeds = [3]\n",
            sc.join("hand").display()
        ),
    )
    .unwrap();
    let g = g.display().to_string();
    let want = batch_rows(&ipc, &g, &ipc.dir.join("batch"));
    let data = ipc.dir.join("data");
    let inst = "evald-snap";
    let mut d = evald(&ipc, "evald", inst, &data);
    let j = jobs_json(&ipc, &["--daemon", inst, "submit", &g]);
    // the files the job reads are gone right after its submission
    std::fs::remove_dir_all(&sc).unwrap();
    let w = jobs_json(&ipc, &["--daemon", inst, "wait", &j["id"].to_string()]);
    assert_eq!(w["state"], "done", "{w}");
    assert_eq!(w["failed"], 0, "{w}");
    assert_eq!(rows(Path::new(w["results"].as_str().unwrap())), want);
    ipc.shutdown(inst, &mut d);
}
