//! The sequential rule (`stats::sequential`) on synthetic studies with known effects: with no
//! effect the chance of deciding a pair at any of the looks stays at or under alpha (while
//! testing each look at alpha would not); with a large effect the pair is decided early.

use mmrl::stats::{SequentialPlan, Spending};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const STUDIES: usize = 4000;

/// For each simulated study (arms of `stages.last()` seeds each, X shifted by `effect` standard
/// deviations), the 0-based look at which the pair is decided by `decide`, if any.
fn simulate(effect: f64, plan: &SequentialPlan, decide: impl Fn(usize, &[f64], &[f64]) -> bool) -> Vec<Option<usize>> {
    let mut rng = ChaCha8Rng::seed_from_u64(20_231_221);
    let normal = Normal::new(0.0, 1.0).unwrap();
    let n = *plan.stages.last().unwrap();
    (0..STUDIES)
        .map(|_| {
            let x: Vec<f64> = (0..n).map(|_| normal.sample(&mut rng) + effect).collect();
            let y: Vec<f64> = (0..n).map(|_| normal.sample(&mut rng)).collect();
            plan.stages
                .iter()
                .position(|&s| decide(plan.stages.iter().position(|&t| t == s).unwrap(), &x[..s], &y[..s]))
        })
        .collect()
}

fn rate(outcomes: &[Option<usize>], by_look: usize) -> f64 {
    outcomes.iter().filter(|o| o.is_some_and(|k| k <= by_look)).count() as f64 / outcomes.len() as f64
}

#[test]
fn with_no_effect_the_false_positive_rate_stays_at_or_under_alpha() {
    for spending in [Spending::Pocock, Spending::OBrienFleming] {
        let plan = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, spending).unwrap();
        let outcomes = simulate(0.0, &plan, |k, x, y| plan.look(k, x, y).decided.is_some());
        let fpr = rate(&outcomes, 3);
        eprintln!("{spending:?}: {fpr} of {STUDIES} null studies decided");
        assert!(fpr <= 0.05, "{spending:?}: {fpr} of {STUDIES} null studies decided");
        assert!(fpr > 0.0, "{spending:?}: the rule does decide sometimes");
    }
    // The same looks each tested at the full alpha: the repeated looks inflate the error.
    let plan = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, Spending::Pocock).unwrap();
    let naive = simulate(0.0, &plan, |_, x, y| mmrl::stats::welch(x, y).p < 0.05);
    eprintln!("each look at alpha: {}", rate(&naive, 3));
    assert!(rate(&naive, 3) > 0.07, "naive repeated looks: {}", rate(&naive, 3));
}

#[test]
fn a_large_effect_is_decided_early() {
    let plan = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, Spending::Pocock).unwrap();
    let outcomes = simulate(3.0, &plan, |k, x, y| plan.look(k, x, y).decided == Some(true));
    // At 3 vs 3 nothing can be decided (the smallest exact p is 0.10); by 5 seeds most are.
    eprintln!("effect 3 sd, Pocock: decided by look 2: {}, 4: {}", rate(&outcomes, 1), rate(&outcomes, 3));
    assert_eq!(rate(&outcomes, 0), 0.0);
    assert!(rate(&outcomes, 1) > 0.8, "decided by 5 seeds: {}", rate(&outcomes, 1));
    assert!(rate(&outcomes, 3) > 0.99, "decided by 10 seeds: {}", rate(&outcomes, 3));
    // A moderate effect takes more looks, and O'Brien-Fleming decides later than Pocock.
    let moderate = simulate(1.5, &plan, |k, x, y| plan.look(k, x, y).decided == Some(true));
    assert!(rate(&moderate, 1) < rate(&outcomes, 1));
    let ob = SequentialPlan::new(vec![3, 5, 7, 10], 0.05, Spending::OBrienFleming).unwrap();
    let ob_large = simulate(3.0, &ob, |k, x, y| ob.look(k, x, y).decided == Some(true));
    assert_eq!(rate(&ob_large, 1), 0.0, "O'Brien-Fleming spends too little by 5 seeds to decide there");
    assert!(rate(&ob_large, 2) > 0.8);
}

/// `mmrl run --until-decided` through the binary on a tiny pendulum study whose two arms differ
/// by construction (episodes of 20 against 100 steps: the shorter collects far less negative
/// return), and a third arm equal to the first but for its name.
#[test]
fn until_decided_adds_seeds_in_stages_and_the_report_says_at_which_look() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("seq.toml");
    std::fs::write(
        &file,
        "[study]\nname = \"seq\"\nseeds = 3\nsteps = 120\neval_every = 120\neval_episodes = 1\n\
         final_eval_episodes = 1\ncheckpoint_every = 120\n\
         [env]\nkind = \"pendulum\"\nepisode_length = 20\n[[modality]]\nkind = \"state\"\n\
         [encoder]\nkind = \"mlp\"\nhidden = [8]\nlatent = 4\n[value]\nkind = \"gve\"\nhidden = [8]\n\
         [sac]\nbatch_size = 8\ninit_steps = 100\nreplay_capacity = 200\nactor_hidden = [8]\naux = { hidden = 8 }\n\
         [[variant]]\nname = \"short\"\n[[variant]]\nname = \"long\"\nenv = { episode_length = 100 }\n\
         [[variant]]\nname = \"twin\"\n[report]\nfocus = \"short\"\n",
    )
    .unwrap();
    let out = dir.path().join("runs");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--until-decided", "--stages", "3,5,7"])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{log}");
    let study = out.join("seq");
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(study.join("sequential.json")).unwrap()).unwrap();
    let looks = record["looks"].as_array().unwrap();
    assert_eq!(looks.len(), 3, "{record}");
    // Look 1 (3 vs 3) cannot decide anything; look 2 decides short vs long.
    assert!(looks[0].as_array().unwrap().iter().all(|p| p["decided"] == ""), "{record}");
    let at_2 = looks[1].as_array().unwrap();
    let long = at_2.iter().find(|p| p["y"] == "long").unwrap();
    assert_eq!(long["decided"], "ahead", "{record}");
    // Only the open pair goes on: `long` stops at 5 seeds, `twin` gets 7.
    assert!(looks[2].as_array().unwrap().iter().all(|p| p["y"] == "twin"), "{record}");
    let seeds = |arm: &str| std::fs::read_dir(study.join(arm).join("default")).unwrap().count();
    assert_eq!((seeds("short"), seeds("long"), seeds("twin")), (7, 5, 7));
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    assert!(md.contains("## Sequential decisions"), "{md}");
    assert!(md.contains("| default | short vs long | look 2 of 3 | 5 vs 5 |"), "{md}");
    // Look 3 was the plan's last: the open pair is left undecided for good.
    assert!(md.contains("| default | short vs twin | not by the last look (3 of 3) |"), "{md}");
    assert!(md.contains("| not told apart |"), "{md}");
    // Rerunning changes nothing: every run is there, the looks are retaken from the files.
    let before = std::fs::read_to_string(study.join("sequential.json")).unwrap();
    let again = std::process::Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--until-decided", "--stages", "3,5,7"])
        .output()
        .unwrap();
    assert!(again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("0 to run"), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(std::fs::read_to_string(study.join("sequential.json")).unwrap(), before);
    // ... and trains nothing: the decided arm `long` keeps its 5 seeds (the rerun used to take
    // every arm to each stage's seeds once the record held every look).
    assert_eq!((seeds("short"), seeds("long"), seeds("twin")), (7, 5, 7));
}

/// A sequential study compares runs of one CPU kind: a look whose runs come from two (here one
/// run's recorded CPU edited to another model) stops the study with a message naming both kinds
/// and the run, instead of deciding on mixed numerics.
#[test]
fn a_look_over_runs_of_two_cpu_kinds_stops_the_study() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("kinds.toml");
    std::fs::write(
        &file,
        "[study]\nname = \"kinds\"\nseeds = 2\nsteps = 60\neval_every = 60\neval_episodes = 1\n\
         final_eval_episodes = 1\ncheckpoint_every = 60\n\
         [env]\nkind = \"pendulum\"\nepisode_length = 20\n[[modality]]\nkind = \"state\"\n\
         [encoder]\nkind = \"mlp\"\nhidden = [8]\nlatent = 4\n[value]\nkind = \"gve\"\nhidden = [8]\n\
         [sac]\nbatch_size = 8\ninit_steps = 40\nreplay_capacity = 100\nactor_hidden = [8]\naux = { hidden = 8 }\n\
         [[variant]]\nname = \"a\"\n[[variant]]\nname = \"b\"\n",
    )
    .unwrap();
    let out = dir.path().join("runs");
    let mmrl = |args: &[&str]| std::process::Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).output().unwrap();
    let (file_s, out_s) = (file.to_str().unwrap(), out.to_str().unwrap());
    let o = mmrl(&["run", file_s, "--out", out_s, "--no-report"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = out.join("kinds/b/default/seed-1/summary.json");
    let mut json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    json["provenance"]["cpu_model"] = "Another CPU".into();
    std::fs::write(&summary, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    let o = mmrl(&["run", file_s, "--out", out_s, "--until-decided", "--stages", "2,3"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("come from 2 CPU kinds"), "{err}");
    assert!(err.contains("Another CPU") && err.contains("b / default seeds [1]"), "{err}");
    assert!(err.contains("--constraint"), "{err}");
    // Nothing was decided on the mixed runs, and no third seed was trained.
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("kinds/sequential.json")).unwrap()).unwrap();
    assert_eq!(record["looks"], serde_json::json!([]), "{record}");
    assert!(!out.join("kinds/a/default/seed-2").exists());
}
