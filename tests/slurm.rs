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
    ] {
        assert!(script.lines().any(|l| l == line), "missing `{line}` in\n{script}");
    }
    let quoted_dir = odd.display().to_string().replace('\'', r"'\''");
    assert!(script.contains(&format!("run '{quoted_dir}/study.toml' --index \"$SLURM_ARRAY_TASK_ID\" --no-report --device cuda --out '{quoted_dir}/out dir'")), "{script}");
    let (ok, err) = mmrl(&["slurm", "study.toml", "--partition", "gpu\n#SBATCH --mem=1T"], &odd);
    assert!(!ok && err.contains("--partition: `gpu"), "{err}");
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

#[test]
fn a_real_slurm_array_runs_the_study_and_the_report_follows() {
    let tools: Vec<Option<PathBuf>> =
        ["slurmctld", "slurmd", "sbatch", "squeue", "sinfo"].iter().map(|b| find(b)).collect();
    if tools.iter().any(Option::is_none) {
        eprintln!("SKIPPED: Slurm is not installed (apt-get install slurm-wlm); the round trip did not run");
        return;
    }
    let [ctld, slurmd, sbatch, squeue, sinfo] = [0, 1, 2, 3, 4].map(|i| tools[i].clone().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path();
    let host =
        String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout).unwrap().trim().to_string();
    let user = String::from_utf8(Command::new("id").arg("-un").output().unwrap().stdout).unwrap().trim().to_string();
    let port = 20000 + (std::process::id() % 20000) as u16;
    for sub in ["state", "spool"] {
        std::fs::create_dir_all(base.join(sub)).unwrap();
    }
    let b = base.display();
    let conf = format!(
        "ClusterName=mmrltest\nSlurmctldHost={host}(127.0.0.1)\nAuthType=auth/none\nCredType=cred/none\n\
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
    let mut cluster = Cluster(vec![spawn(&ctld, &["-D", "-i", "-f", &conf_arg])]);
    std::thread::sleep(Duration::from_millis(500));
    cluster.0.push(spawn(&slurmd, &["-D", "-f", &conf_arg, "-N", &host]));
    let query = |bin: &Path, args: &[&str]| {
        let out = Command::new(bin).args(args).env("SLURM_CONF", &conf_path).output().unwrap();
        String::from_utf8_lossy(&out.stdout).to_string()
    };
    let start = Instant::now();
    while !query(&sinfo, &["-h", "-o", "%T"]).contains("idle") {
        if start.elapsed() > Duration::from_secs(60) {
            let log = std::fs::read_to_string(base.join("ctld.log")).unwrap_or_default();
            eprintln!(
                "SKIPPED: the single-node Slurm cluster did not come up in 60 s on this machine; slurmctld log:\n{log}"
            );
            return;
        }
        std::thread::sleep(Duration::from_millis(300));
    }
    std::fs::write(base.join("study.toml"), STUDY).unwrap();
    let (ok, out) = mmrl(&["slurm", "study.toml", "--cpus-per-task", "1", "--out", "runs"], base);
    assert!(ok, "{out}");
    let script = base.join("runs/slurm-tiny/slurm/array.sbatch");
    let submitted = Command::new(&sbatch).arg(&script).env("SLURM_CONF", &conf_path).output().unwrap();
    assert!(submitted.status.success(), "sbatch: {}", String::from_utf8_lossy(&submitted.stderr));
    let start = Instant::now();
    loop {
        std::thread::sleep(Duration::from_secs(1));
        if query(&squeue, &["-h"]).trim().is_empty() {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(600), "the array did not finish in 10 minutes");
    }
    let logs = base.join("runs/slurm-tiny/slurm");
    for variant in ["a", "b"] {
        for seed in 0..2 {
            let run = base.join(format!("runs/slurm-tiny/{variant}/default/seed-{seed}"));
            assert!(
                run.join("summary.json").is_file(),
                "{} did not finish; task logs:\n{}",
                run.display(),
                std::fs::read_dir(&logs)
                    .map(|d| d
                        .filter_map(|e| std::fs::read_to_string(e.unwrap().path()).ok())
                        .collect::<Vec<_>>()
                        .join("\n---\n"))
                    .unwrap_or_default()
            );
        }
    }
    assert_eq!(
        std::fs::read_dir(&logs)
            .unwrap()
            .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "log"))
            .count(),
        4
    );
    eprintln!("the Slurm array ran all 4 runs in {:.1} s", start.elapsed().as_secs_f64());
    let (ok, out) = mmrl(&["report", "runs/slurm-tiny"], base);
    assert!(ok, "{out}");
    let report = std::fs::read_to_string(base.join("runs/slurm-tiny/report.md")).unwrap();
    assert!(report.contains("| condition | a | b |") && report.contains("(2)"), "{report}");
}
