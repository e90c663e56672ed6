//! `mmrl report` on fabricated run directories: the aggregation against hand-computed means,
//! sample standard deviations and bootstrap intervals, the best-per-condition marking, the CSV
//! and the plots.

use mmrl::experiment::report::write_report;
use serde_json::json;
use std::path::Path;

fn fabricate(study: &Path, variant: &str, condition: &str, seed: u64, ret: f64, distance: f64) {
    let dir = study.join(variant).join(condition).join(format!("seed-{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let summary = json!({
        "dir": dir, "variant": variant, "condition": condition, "seed": seed, "steps": 2000, "updates": 1000,
        "seconds": 1.0,
        "final_eval": { "step": 2000, "returns": [ret - 1.0, ret + 1.0], "mean_return": ret, "std_return": 1.0,
                        "distances": [distance, distance], "collisions": [0.0, 2.0] }
    });
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    let eval = format!(
        "step,mean_return,std_return,mean_distance,mean_collisions,episodes\n1000,{},0,0,0,2\n2000,{ret},1,{distance},1,2\n",
        ret / 2.0
    );
    std::fs::write(dir.join("eval.csv"), eval).unwrap();
    std::fs::write(
        dir.join("metrics.csv"),
        "step,metric,value\n1000,fusion/weight_rgb,0.25\n2000,fusion/weight_rgb,0.5\n",
    )
    .unwrap();
}

#[test]
fn report_tables_match_hand_computed_statistics() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("demo");
    // HAVE on ClearNoon: returns 10, 20, 30 -> mean 20, sample std 10; with 3 seeds the 95 %
    // bootstrap interval of the mean is their range (the all-lowest resample has p = 1/27).
    for (seed, r) in [(0, 10.0), (1, 20.0), (2, 30.0)] {
        fabricate(&study, "HAVE", "ClearNoon", seed, r, 100.0 + r);
    }
    // GVE on ClearNoon: 12 and 16 -> mean 14, sample std sqrt(8) = 2.83, interval [12, 16].
    for (seed, r) in [(0, 12.0), (1, 16.0)] {
        fabricate(&study, "GVE", "ClearNoon", seed, r, 50.0);
    }
    fabricate(&study, "GVE", "ClearNight", 0, 5.0, 7.0);
    let files = write_report(&study).unwrap();
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    let csv = std::fs::read_to_string(study.join("report.csv")).unwrap();
    assert!(md.contains("| ClearNoon | 14.0 +- 2.8 (2) [12.0, 16.0] | **20.0 +- 10.0 (3) [10.0, 30.0]** |"), "{md}");
    assert!(md.contains("| ClearNight | 5.0 +- - (1) [5.0, 5.0] | - |"), "{md}");
    // D (m): HAVE 110, 120, 130 -> 120 +- 10; best.
    assert!(md.contains("**120.0 +- 10.0 (3) [110.0, 130.0]**"), "{md}");
    // The area under the D curve: eval.csv has D 0 at step 1000, then the final D.
    assert!(md.contains("## D (m) AUC") && md.contains("**60.0 +- 5.0 (3) [55.0, 65.0]**"), "{md}");
    assert!(csv.contains("ER,ClearNoon,HAVE,20,10,3,10,30,NaN"), "{csv}");
    assert!(csv.contains("ER,ClearNoon,GVE,14,2.8284271247461903,2,12,16,NaN"), "{csv}");
    // The comparisons: HAVE vs GVE on ClearNoon's final D (120 vs 50: every HAVE seed above).
    assert!(md.contains("## Comparisons on D (m) (the claims' measure)"), "{md}");
    assert!(md.contains("| ClearNoon | GVE vs HAVE | -70.0 ["), "{md}");
    assert!(md.contains("leaning behind (n = 2 vs 3 too few to decide)"), "{md}");
    assert!(md.contains("2 vs 3: 0.200"), "the smallest p at these seed counts: {md}");
    // Per seed: each run's D at each evaluation (eval.csv has D 0 at step 1000, then the final D).
    assert!(
        md.contains("### ClearNoon: evaluation D (m) at each evaluation step\n\n| variant | seed | 1000 | 2000 |"),
        "{md}"
    );
    assert!(md.contains("| GVE | 1 | 0.0 | 50.0 |") && md.contains("| HAVE | 2 | 0.0 | 130.0 |"), "{md}");
    assert!(md.contains("| GVE | 0 | 0.0 | 7.0 |"), "ClearNight has its own table: {md}");
    for name in ["curves_ClearNoon.png", "curves_ClearNoon.svg", "curves_ClearNight.png", "weights_HAVE_ClearNoon.png"]
    {
        let p = study.join("plots").join(name);
        assert!(files.contains(&p) && std::fs::metadata(&p).unwrap().len() > 1000, "{name}");
    }
}

#[test]
fn an_empty_directory_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let err = write_report(tmp.path()).unwrap_err();
    assert!(err.contains("no finished runs"), "{err}");
}

#[test]
fn metrics_no_env_reports_are_left_out_of_the_report() {
    // A non-driving env: its evaluations have no distances or collisions (empty lists).
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("control");
    for (seed, r) in [(0, 300.0), (1, 500.0)] {
        fabricate(&study, "HAVE", "cheetah-run", seed, r, 0.0);
        let path = study.join("HAVE/cheetah-run").join(format!("seed-{seed}/summary.json"));
        let text = std::fs::read_to_string(&path).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["final_eval"]["distances"] = json!([]);
        v["final_eval"]["collisions"] = json!([]);
        std::fs::write(&path, v.to_string()).unwrap();
        // Training leaves eval.csv's distance and collision cells empty for such an env.
        let eval = format!(
            "step,mean_return,std_return,mean_distance,mean_collisions,episodes\n1000,{},0,,,2\n2000,{r},1,,,2\n",
            r / 2.0
        );
        std::fs::write(study.join(format!("HAVE/cheetah-run/seed-{seed}/eval.csv")), eval).unwrap();
    }
    write_report(&study).unwrap();
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    assert!(md.contains("| cheetah-run | 400.0 +- 141.4 (2) [300.0, 500.0] |"), "{md}");
    assert!(!md.contains("## D (m)") && !md.contains("## collisions"), "{md}");
    // Without distances the per-seed table shows the return (step 1000: half the final return).
    assert!(md.contains("### cheetah-run: evaluation return at each evaluation step"), "{md}");
    assert!(md.contains("| HAVE | 1 | 250.0 | 500.0 |"), "{md}");
    let csv = std::fs::read_to_string(study.join("report.csv")).unwrap();
    assert!(!csv.contains("D (m),") && !csv.contains("collisions,"), "{csv}");
}

#[test]
fn the_late_collision_share_is_a_diagnostic_without_a_best() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("late");
    // Seed 0: 4 collision steps, 3 after 10 s (75 %); seed 1: 2, 1 late (50 %); seed 2: none (left out).
    for (seed, late, all) in [(0, [1.0, 2.0], [2.0, 2.0]), (1, [0.0, 1.0], [1.0, 1.0]), (2, [0.0, 0.0], [0.0, 0.0])] {
        fabricate(&study, "blind", "ClearNoon", seed, 1.0, 10.0);
        let path = study.join(format!("blind/ClearNoon/seed-{seed}/summary.json"));
        let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        v["final_eval"]["collisions"] = json!(all);
        v["final_eval"]["late_collisions"] = json!(late);
        std::fs::write(&path, v.to_string()).unwrap();
    }
    fabricate(&study, "random", "ClearNoon", 0, 0.0, 1.0);
    write_report(&study).unwrap();
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    assert!(md.contains("## collision steps after 10 s (%)"), "{md}");
    // (75 + 50) / 2 over the two seeds with collisions; the random run has none recorded as late
    // (an older summary without the field): no value.
    assert!(md.contains("| ClearNoon | 62.5 +- 17.7 (2) [50.0, 75.0] | - |"), "{md}");
}

#[test]
fn every_run_s_final_weights_are_listed_and_plotted_one_line_per_seed() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("weights");
    // Two seeds that settle on opposite weightings: a mean over seeds (0.5) would hide both.
    for (seed, w) in [(0u64, 0.01), (1, 0.99)] {
        fabricate(&study, "HAVE", "ClearNight", seed, 1.0, 10.0);
        // 12 logged points: the first two are left out of the last-10 mean.
        let mut metrics = String::from("step,metric,value\n");
        for k in 1..=12 {
            let rgb = if k <= 2 { 0.5 } else { w };
            metrics.push_str(&format!(
                "{},fusion/weight_rgb,{rgb}\n{},fusion/weight_events,{}\n",
                100 * k,
                100 * k,
                1.0 - rgb
            ));
            metrics.push_str(&format!("{},losses/qf_loss,3.0\n", 100 * k));
            if seed == 1 {
                // Seed 1 also logs the batch spread (runs trained before it was logged do not).
                metrics.push_str(&format!("{},fusion_spread/weight_rgb,0.1\n", 100 * k));
            }
        }
        std::fs::write(study.join(format!("HAVE/ClearNight/seed-{seed}/metrics.csv")), metrics).unwrap();
    }
    fabricate(&study, "GVE", "ClearNight", 0, 1.0, 10.0);
    std::fs::write(study.join("GVE/ClearNight/seed-0/metrics.csv"), "step,metric,value\n100,losses/qf_loss,1\n")
        .unwrap();
    write_report(&study).unwrap();
    let md = std::fs::read_to_string(study.join("report.md")).unwrap();
    assert!(md.contains("| variant | condition | seed | weight of events | weight of rgb |"), "{md}");
    assert!(md.contains("| HAVE | ClearNight | 0 | 0.990 | 0.010 |"), "{md}");
    assert!(md.contains("| HAVE | ClearNight | 1 | 0.010 | 0.990 (0.100) |"), "{md}");
    assert!(!md.contains("| GVE | ClearNight |"), "GVE logs no weights: {md}");
    // One polyline per seed and modality, where a mean-and-band plot draws one per modality.
    let svg = std::fs::read_to_string(study.join("plots/weights_HAVE_ClearNight.svg")).unwrap();
    let seed_lines = svg.lines().filter(|l| l.contains("<polyline") && l.contains("opacity=\"0.8\"")).count();
    assert_eq!(seed_lines, 4, "{svg}");
    assert!(!svg.contains("<polygon"), "no std band: {svg}");
    assert!(!study.join("plots/weights_GVE_ClearNight.svg").exists());
}
