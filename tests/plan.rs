//! `mmrl plan`: seeds planned from a pilot, checked against the closed-form (normal-
//! approximation) sample size on a pilot whose spreads and difference are known, the budget's
//! smallest decidable effect likewise, equivalence at a declared margin, and the refusals.

use serde_json::json;
use std::path::Path;

/// A finished run of `variant` with final D (and return) `distance`, 360 s on 1 thread.
fn fabricate(study: &Path, variant: &str, seed: u64, distance: f64) {
    let dir = study.join(variant).join("ClearNoon").join(format!("seed-{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let summary = json!({
        "dir": dir, "variant": variant, "condition": "ClearNoon", "seed": seed, "steps": 2000, "updates": 1000,
        "seconds": 360.0, "threads": 1,
        "final_eval": { "step": 2000, "returns": [distance], "mean_return": distance, "std_return": 0.0,
                        "distances": [distance], "collisions": [1.0] }
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    let eval = format!(
        "step,mean_return,std_return,mean_distance,mean_collisions,episodes\n1000,{distance},0,{distance},1,1\n2000,{distance},0,{distance},1,1\n"
    );
    std::fs::write(dir.join("eval.csv"), eval).unwrap();
}

const STUDY: &str = "[study]\nname = \"planned\"\nseeds = 3\nsteps = 2000\n[env]\nkind = \"highway\"\n\
                     [[modality]]\nkind = \"state\"\n[[variant]]\nname = \"a\"\n[[variant]]\nname = \"b\"\n\
                     [report]\nfocus = \"a\"\nmargin = 15.0\n";

fn plan(file: &Path, pilot: &Path, extra: &[&str]) -> (bool, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_mmrl"))
        .args(["plan", file.to_str().unwrap(), "--pilot", pilot.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    (o.status.success(), format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)))
}

/// The normal-approximation seeds per arm for effect `d` with stds `s` in both arms:
/// 2 (z_{0.975} + z_{0.80})^2 s^2 / d^2, rounded up.
fn closed_form_seeds(d: f64, s: f64) -> usize {
    let (za, zb): (f64, f64) = (1.959_963_984_540_054, 0.841_621_233_572_914_4);
    (2.0 * (za + zb).powi(2) * s * s / (d * d)).ceil() as usize
}

#[test]
fn the_plan_matches_the_closed_form_sample_size_and_budget() {
    let dir = tempfile::tempdir().unwrap();
    let (file, pilot) = (dir.path().join("study.toml"), dir.path().join("pilot"));
    std::fs::write(&file, STUDY).unwrap();
    // Ten seeds per arm with sample std exactly 10 (values +-10 sqrt(0.9) about the mean), means
    // 110 and 100: the observed effect is one std.
    let spread = 10.0 * 0.9f64.sqrt();
    for seed in 0..10u64 {
        let sign = if seed % 2 == 0 { 1.0 } else { -1.0 };
        fabricate(&pilot, "a", seed, 110.0 + sign * spread);
        fabricate(&pilot, "b", seed, 100.0 + sign * spread);
    }
    let (ok, out) = plan(&file, &pilot, &["--seeds", "20"]);
    assert!(ok, "{out}");
    let row = out.lines().find(|l| l.contains("| a vs b |")).unwrap_or_else(|| panic!("{out}"));
    let cells: Vec<&str> = row.split('|').map(str::trim).collect();
    // | condition | X vs Y | pilot n | X - Y | stds | effect | fixed (core-h) | sequential | smallest effect | level | margin |
    assert_eq!((cells[3], cells[4], cells[5], cells[6]), ("10 v 10", "+10.0", "10.0 / 10.0", "10.0"), "{row}");
    let fixed: usize = cells[7].split(' ').next().unwrap().parse().unwrap();
    let closed = closed_form_seeds(10.0, 10.0);
    assert_eq!(closed, 16);
    // t quantiles in place of z add a seed or two at this size.
    assert!(fixed >= closed && fixed <= closed + 2, "{fixed} vs the closed form's {closed}: {row}");
    // Its cost: n per arm x (0.1 + 0.1) core-hours.
    assert!(cells[7].ends_with(&format!("({:.1})", fixed as f64 * 0.2)), "{row}");
    // At 20 seeds per arm the smallest effect with 80 % power: (z + z) sqrt(2 s^2 / 20) = 8.86 by
    // the closed form, a little more with t quantiles.
    let smallest: f64 = cells[9].parse().unwrap();
    assert!((8.86..9.5).contains(&smallest), "{smallest}: {row}");
    // Equivalence at the declared margin of 15 m with the pilot's difference of 10 m: some seeds.
    assert!(cells[10].ends_with("(at +-15.0)"), "{row}");
    assert!(out.contains("Equivalence margin: +-15"), "{out}");
    // The sequential plan (default looks 3, 5, 7, 10 from seeds = 3) says its first look cannot decide.
    assert!(out.contains("3 (cannot decide: its alpha carried on), 5 (level 0.0310)"), "{out}");

    // Refusals: an empty pilot, a bad effect.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (ok, err) = plan(&file, &empty, &[]);
    assert!(!ok && err.contains("no finished runs to plan from"), "{err}");
    let (ok, err) = plan(&file, &pilot, &["--effect", "-3"]);
    assert!(!ok && err.contains("--effect must be a positive number"), "{err}");
}
