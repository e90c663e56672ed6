//! `mmrl slurm`: the script's content, and a real round trip through Slurm: a single-node
//! cluster on loopback (slurmctld + slurmd, `auth/none`, in a temporary directory) runs a 4-task
//! array written by `mmrl slurm`, and the runs and the report are checked. The round trip is
//! skipped, saying so, where Slurm is not installed (`.ci/run` installs Debian's slurm-wlm).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const STUDY: &str = r#"[study]
name = "slurm-tiny"
seeds = 2
steps = 60
eval_every = 60
eval_episodes = 1
final_eval_episodes = 1
checkpoint_every = 30

[env]
kind = "pendulum"
episode_length = 30

[[modality]]
kind = "state"

[encoder]
kind = "mlp"
hidden = [16]
latent = 8

[value]
kind = "gve"
hidden = [16]

[sac]
batch_size = 8
init_steps = 20
replay_capacity = 200
actor_hidden = [16]
aux = { hidden = 16 }

[[variant]]
name = "a"

[[variant]]
name = "b"
value = { kind = "gve", hidden = [8] }
"#;

fn mmrl(args: &[&str], cwd: &Path) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).current_dir(cwd).output().unwrap();
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

#[test]
fn the_script_runs_every_index_with_quoted_paths_and_the_options() {
    let dir = tempfile::tempdir().unwrap();
    let odd = dir.path().join("it's a dir");
    std::fs::create_dir_all(&odd).unwrap();
    std::fs::write(odd.join("study.toml"), STUDY).unwrap();
    let (ok, out) = mmrl(
        &[
            "slurm",
            "study.toml",
            "--partition",
            "gpu",
            "--time",
            "02:00:00",
            "--gpus-per-task",
            "1",
            "--constraint",
            "avx512&epyc",
            "--nodelist",
            "node[01-02]",
            "--steps",
            "40",
            "--out",
            "out dir",
        ],
        &odd,
    );
    assert!(ok, "{out}");
    assert!(out.contains("(4 array tasks)") && out.contains("sbatch '") && out.contains("report '"), "{out}");
    let script = std::fs::read_to_string(odd.join("out dir/slurm-tiny/slurm/array.sbatch")).unwrap();
    for line in [
        "#SBATCH --array=0-3",
        "#SBATCH --partition=gpu",
        "#SBATCH --time=02:00:00",
        "#SBATCH --gpus-per-task=1",
        "#SBATCH --cpus-per-task=2",
        "#SBATCH --job-name=mmrl-slurm-tiny",
        "#SBATCH --constraint=avx512&epyc",
        "#SBATCH --nodelist=node[01-02]",
    ] {
        assert!(script.lines().any(|l| l == line), "missing `{line}` in\n{script}");
    }
    let quoted_dir = odd.display().to_string().replace('\'', r"'\''");
    assert!(script.contains(&format!("run '{quoted_dir}/study.toml' --index \"$SLURM_ARRAY_TASK_ID\" --no-report --device cuda --steps 40 --out '{quoted_dir}/out dir'")), "{script}");
    let (ok, err) = mmrl(&["slurm", "study.toml", "--partition", "gpu\n#SBATCH --mem=1T"], &odd);
    assert!(!ok && err.contains("--partition: `gpu"), "{err}");
    let (ok, err) = mmrl(&["slurm", "study.toml", "--constraint", "a b"], &odd);
    assert!(!ok && err.contains("--constraint: `a b` is not allowed"), "{err}");
    // --script names one array script; the sequential rule writes its own per look.
    let (ok, err) = mmrl(&["slurm", "study.toml", "--until-decided", "--script", "x.sbatch"], &odd);
    assert!(!ok && err.contains("cannot be used with"), "{err}");
    // A study with one variant has no pair to decide, said before anything is submitted.
    let one = STUDY.split("[[variant]]").next().unwrap().to_string() + "[[variant]]\nname = \"a\"\n";
    std::fs::write(odd.join("one.toml"), one).unwrap();
    let (ok, err) = mmrl(&["slurm", "one.toml", "--until-decided"], &odd);
    assert!(!ok && err.contains("has one variant"), "{err}");
    assert!(!odd.join("runs/slurm-tiny/slurm/until-decided.json").exists());
}

/// Say `message` on the process's real stderr: libtest captures `eprintln!` of passing tests,
/// and CI's log must show that the round trips ran rather than skipped.
fn say(message: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr().lock(), "tests/slurm.rs: {message}");
}

/// Skip (saying so) where Slurm cannot run, unless `MMRL_REQUIRE_SLURM` is set (as `.ci/run`
/// sets it once Slurm is installed): then a skip is a failure.
fn skip(why: &str) {
    assert!(std::env::var_os("MMRL_REQUIRE_SLURM").is_none(), "MMRL_REQUIRE_SLURM is set, but {why}");
    say(&format!("SKIPPED: {why}"));
}

fn find(binary: &str) -> Option<PathBuf> {
    let dirs = std::env::var("PATH").unwrap_or_default();
    dirs.split(':').chain(["/usr/sbin", "/usr/bin", "/sbin"]).map(|d| Path::new(d).join(binary)).find(|p| p.is_file())
}

/// The daemons, killed when the test ends however it ends.
struct Cluster(Vec<Child>);

impl Drop for Cluster {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A single-node cluster on loopback, with its configuration and Slurm's client commands; the
/// daemons are killed when it is dropped.
struct TestCluster {
    _daemons: Cluster,
    conf: PathBuf,
    sbatch: PathBuf,
    squeue: PathBuf,
    _dir: tempfile::TempDir,
    base: PathBuf,
}

impl TestCluster {
    /// Start one (`port_offset` keeps two tests' clusters apart); `None`, having said why, where
    /// Slurm is missing or the cluster does not come up.
    fn start(port_offset: u16) -> Option<TestCluster> {
        let tools: Vec<Option<PathBuf>> =
            ["slurmctld", "slurmd", "sbatch", "squeue", "sinfo"].iter().map(|b| find(b)).collect();
        if tools.iter().any(Option::is_none) {
            skip("Slurm is not installed (apt-get install slurm-wlm); the round trip did not run");
            return None;
        }
        let [ctld, slurmd, sbatch, squeue, sinfo] = [0, 1, 2, 3, 4].map(|i| tools[i].clone().unwrap());
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().to_path_buf();
        let host =
            String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout).unwrap().trim().to_string();
        let user =
            String::from_utf8(Command::new("id").arg("-un").output().unwrap().stdout).unwrap().trim().to_string();
        let port = 20000 + (std::process::id() % 10000) as u16 * 4 + port_offset * 2;
        for sub in ["state", "spool"] {
            std::fs::create_dir_all(base.join(sub)).unwrap();
        }
        let b = base.display();
        let conf = format!(
            "ClusterName=mmrltest{port_offset}\nSlurmctldHost={host}(127.0.0.1)\nAuthType=auth/none\nCredType=cred/none\n\
             SlurmUser={user}\nSlurmdUser={user}\nSlurmctldPort={port}\nSlurmdPort={}\nStateSaveLocation={b}/state\n\
             SlurmdSpoolDir={b}/spool\nSlurmctldPidFile={b}/ctld.pid\nSlurmdPidFile={b}/d.pid\n\
             SlurmctldLogFile={b}/ctld.log\nSlurmdLogFile={b}/d.log\nProctrackType=proctrack/linuxproc\n\
             TaskPlugin=task/none\nSelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nReturnToService=2\n\
             MpiDefault=none\nJobAcctGatherType=jobacct_gather/none\nAccountingStorageType=accounting_storage/none\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\n\
             PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            port + 1
        );
        let conf_path = base.join("slurm.conf");
        std::fs::write(&conf_path, conf).unwrap();
        let spawn = |bin: &Path, args: &[&str]| {
            Command::new(bin)
                .args(args)
                .env("SLURM_CONF", &conf_path)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        };
        let conf_arg = conf_path.display().to_string();
        let mut daemons = Cluster(vec![spawn(&ctld, &["-D", "-i", "-f", &conf_arg])]);
        std::thread::sleep(Duration::from_millis(500));
        daemons.0.push(spawn(&slurmd, &["-D", "-f", &conf_arg, "-N", &host]));
        let cluster = TestCluster { _daemons: daemons, conf: conf_path, sbatch, squeue, _dir: dir, base };
        let start = Instant::now();
        while !cluster.query(&sinfo, &["-h", "-o", "%T"]).contains("idle") {
            if start.elapsed() > Duration::from_secs(60) {
                let log = std::fs::read_to_string(cluster.base.join("ctld.log")).unwrap_or_default();
                skip(&format!(
                    "the single-node Slurm cluster did not come up in 60 s on this machine; slurmctld log:\n{log}"
                ));
                return None;
            }
            std::thread::sleep(Duration::from_millis(300));
        }
        Some(cluster)
    }

    fn query(&self, bin: &Path, args: &[&str]) -> String {
        let out = Command::new(bin).args(args).env("SLURM_CONF", &self.conf).output().unwrap();
        String::from_utf8_lossy(&out.stdout).to_string()
    }

    /// `mmrl ARGS` in the cluster's directory, as a user on its login node would run it.
    fn mmrl(&self, args: &[&str]) -> (bool, String) {
        let out = Command::new(env!("CARGO_BIN_EXE_mmrl"))
            .args(args)
            .current_dir(&self.base)
            .env("SLURM_CONF", &self.conf)
            .output()
            .unwrap();
        (
            out.status.success(),
            format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)),
        )
    }

    /// Wait until the queue is empty (at most `limit`).
    fn wait_for_empty_queue(&self, limit: Duration) {
        let start = Instant::now();
        loop {
            std::thread::sleep(Duration::from_secs(1));
            if self.query(&self.squeue, &["-h"]).trim().is_empty() {
                return;
            }
            assert!(start.elapsed() < limit, "the jobs did not finish in {limit:?}");
        }
    }
}

/// Every log under `dir`, for a failing assertion's message.
fn logs(dir: &Path) -> String {
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| {
                let p = e.unwrap().path();
                let text = std::fs::read_to_string(&p).ok()?;
                Some(format!("== {}\n{text}", p.display()))
            })
            .collect::<Vec<_>>()
            .join("\n")
        })
        .unwrap_or_default()
}

#[test]
fn a_real_slurm_array_runs_the_study_and_the_report_follows() {
    let Some(cluster) = TestCluster::start(0) else { return };
    let base = cluster.base.clone();
    std::fs::write(base.join("study.toml"), STUDY).unwrap();
    let (ok, out) = mmrl(&["slurm", "study.toml", "--cpus-per-task", "1", "--out", "runs"], &base);
    assert!(ok, "{out}");
    let script = base.join("runs/slurm-tiny/slurm/array.sbatch");
    let submitted = Command::new(&cluster.sbatch).arg(&script).env("SLURM_CONF", &cluster.conf).output().unwrap();
    assert!(submitted.status.success(), "sbatch: {}", String::from_utf8_lossy(&submitted.stderr));
    let start = Instant::now();
    cluster.wait_for_empty_queue(Duration::from_secs(600));
    let logs_dir = base.join("runs/slurm-tiny/slurm");
    for variant in ["a", "b"] {
        for seed in 0..2 {
            let run = base.join(format!("runs/slurm-tiny/{variant}/default/seed-{seed}"));
            assert!(
                run.join("summary.json").is_file(),
                "{} did not finish; task logs:\n{}",
                run.display(),
                logs(&logs_dir)
            );
        }
    }
    assert_eq!(
        std::fs::read_dir(&logs_dir)
            .unwrap()
            .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "log"))
            .count(),
        4
    );
    say(&format!("the Slurm array ran all 4 runs in {:.1} s", start.elapsed().as_secs_f64()));
    let (ok, out) = mmrl(&["report", "runs/slurm-tiny"], &base);
    assert!(ok, "{out}");
    let report = std::fs::read_to_string(base.join("runs/slurm-tiny/report.md")).unwrap();
    assert!(report.contains("| condition | a | b |") && report.contains("(2)"), "{report}");
}

/// Two arms that differ by construction (episodes of 20 against 100 steps: the shorter collects
/// far less negative return) and a third equal to the first but for its name, compared with
/// the first: at the first look (4 v 4) `short` vs `long` is decided, `short` vs `twin` is not
/// (equal runs, p = 1) and goes on to the second look (6 v 6) with only its two arms.
const SEQUENTIAL_STUDY: &str = "[study]\nname = \"seq\"\nseeds = 4\nsteps = 120\neval_every = 120\n\
    eval_episodes = 1\nfinal_eval_episodes = 1\ncheckpoint_every = 120\n\
    [env]\nkind = \"pendulum\"\nepisode_length = 20\n[[modality]]\nkind = \"state\"\n\
    [encoder]\nkind = \"mlp\"\nhidden = [8]\nlatent = 4\n[value]\nkind = \"gve\"\nhidden = [8]\n\
    [sac]\nbatch_size = 8\ninit_steps = 100\nreplay_capacity = 200\nactor_hidden = [8]\naux = { hidden = 8 }\n\
    [[variant]]\nname = \"short\"\n[[variant]]\nname = \"long\"\nenv = { episode_length = 100 }\n\
    [[variant]]\nname = \"twin\"\n[report]\nfocus = \"short\"\n";

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

#[test]
fn until_decided_runs_its_looks_as_slurm_jobs_and_resubmits_what_did_not_finish() {
    let Some(cluster) = TestCluster::start(1) else { return };
    let base = cluster.base.clone();
    std::fs::write(base.join("seq.toml"), SEQUENTIAL_STUDY).unwrap();
    let decide = ["slurm", "seq.toml", "--until-decided", "--stages", "4,6", "--cpus-per-task", "1", "--out", "runs"];
    let started = Instant::now();
    let (ok, out) = cluster.mmrl(&decide);
    assert!(ok, "{out}");
    assert!(out.contains("look 1 of 2: 12 run(s) submitted as array job"), "{out}");
    let study = base.join("runs/seq");
    let slurm_dir = study.join("slurm");
    // The plan is fixed before any run.
    let plan = json(&study.join("sequential.json"));
    assert_eq!(plan["stages"], serde_json::json!([4, 6]));
    assert_eq!(plan["looks"], serde_json::json!([]));
    // The same command while the jobs are queued submits nothing.
    let (ok, again) = cluster.mmrl(&decide);
    assert!(ok && again.contains("still in the queue") && again.contains("nothing submitted"), "{again}");
    cluster.wait_for_empty_queue(Duration::from_secs(600));
    say(&format!("--until-decided: the two looks ran through Slurm in {:.1} s", started.elapsed().as_secs_f64()));
    let jobs = json(&slurm_dir.join("until-decided.json"));
    let record = json(&study.join("sequential.json"));
    let looks = record["looks"].as_array().unwrap_or_else(|| panic!("{record}\n{}", logs(&slurm_dir)));
    assert_eq!(looks.len(), 2, "{record}\n{jobs}\n{}", logs(&slurm_dir));
    // Look 1 decides short vs long; only the open pair goes on to look 2.
    let first = looks[0].as_array().unwrap();
    let long = first.iter().find(|p| p["y"] == "long").unwrap();
    assert_eq!(long["decided"], "ahead", "{record}");
    assert_eq!(first.iter().find(|p| p["y"] == "twin").unwrap()["decided"], "", "{record}");
    assert!(looks[1].as_array().unwrap().iter().all(|p| p["y"] == "twin" && p["n"] == serde_json::json!([6, 6])));
    let seeds = |arm: &str| std::fs::read_dir(study.join(arm).join("default")).unwrap().count();
    assert_eq!((seeds("short"), seeds("long"), seeds("twin")), (6, 4, 6));
    // Two stages were submitted, each with its look job; the second only for the open arms.
    let subs = jobs["submissions"].as_array().unwrap();
    assert_eq!(subs.len(), 2, "{jobs}");
    assert_eq!((subs[0]["runs"].as_array().unwrap().len(), subs[1]["runs"].as_array().unwrap().len()), (12, 4));
    assert!(jobs["finished"].as_str().unwrap().contains("1 pair(s) decided, 1 not told apart"), "{jobs}");
    for log in ["look-1.log", "look-2.log", "look-1.sbatch", "decide-2.sbatch"] {
        assert!(slurm_dir.join(log).is_file(), "{log}");
    }
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    assert!(md.contains("| default | short vs long | look 1 of 2 | 4 vs 4 |"), "{md}");
    let (ok, status) = cluster.mmrl(&["status", "seq.toml", "--out", "runs"]);
    assert!(ok, "{status}");
    assert!(
        status.contains("2 of 2 look(s) taken") && status.contains("look 1 (4 seeds per arm): 1 decided"),
        "{status}"
    );
    assert!(status.contains("cluster jobs") && status.contains("ended") && status.contains("finished:"), "{status}");
    let decided = std::fs::read_to_string(study.join("sequential.json")).unwrap();

    // A lost run: its directory gone, and a file in its place so that its next task fails.
    let lost = study.join("twin/default/seed-5");
    std::fs::remove_dir_all(&lost).unwrap();
    std::fs::write(&lost, "in the way").unwrap();
    let (ok, out) = cluster.mmrl(&decide);
    assert!(ok && out.contains("look 2 of 2: 1 run(s) submitted"), "{out}");
    cluster.wait_for_empty_queue(Duration::from_secs(300));
    let jobs = json(&slurm_dir.join("until-decided.json"));
    let failed = jobs["failed"].as_array().unwrap();
    assert!(failed.len() == 1 && failed[0].as_str().unwrap().ends_with("twin/default/seed-5"), "{jobs}");
    assert!(logs(&slurm_dir).contains("did not finish although their array job ended"), "{}", logs(&slurm_dir));
    let (_, status) = cluster.mmrl(&["status", "seq.toml", "--out", "runs"]);
    assert!(status.contains("1 run(s) did not finish") && status.contains("twin/default/seed-5"), "{status}");
    // Running the same command again resubmits it, and the looks come out as before.
    std::fs::remove_file(&lost).unwrap();
    let (ok, out) = cluster.mmrl(&decide);
    assert!(ok && out.contains("look 2 of 2: 1 run(s) submitted"), "{out}");
    cluster.wait_for_empty_queue(Duration::from_secs(300));
    let jobs = json(&slurm_dir.join("until-decided.json"));
    assert!(jobs["failed"].as_array().unwrap().is_empty() && jobs["finished"] != "", "{jobs}\n{}", logs(&slurm_dir));
    assert_eq!(std::fs::read_to_string(study.join("sequential.json")).unwrap(), decided);
    assert!(lost.join("summary.json").is_file());
    let (_, status) = cluster.mmrl(&["status", "seq.toml", "--out", "runs"]);
    let tail: Vec<&str> = status.lines().skip_while(|l| !l.starts_with("until decided")).collect();
    say(&format!("--until-decided round trip done; mmrl status says:\n{}", tail.join("\n")));
}
