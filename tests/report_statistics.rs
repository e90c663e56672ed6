//! `mmrl report`'s statistics on fabricated studies: verdicts follow the difference's interval,
//! the seeds-needed column, a focus variant, the same report from the same runs, and the refusal
//! to average runs of different instruction-set levels in one cell.

use mmrl::config::{ClaimMetric, ReportSettings};
use mmrl::experiment::report::{ReportOptions, write_report_with};
use serde_json::json;
use std::path::Path;

/// A finished run with final D `distance` (and return `distance`), an evaluation curve rising to
/// it, 600 s on 1 thread, trained on `isa` (no provenance when `None`).
fn fabricate(study: &Path, variant: &str, seed: u64, distance: f64, isa: Option<&str>) {
    let dir = study.join(variant).join("ClearNoon").join(format!("seed-{seed}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut summary = json!({
        "dir": dir, "variant": variant, "condition": "ClearNoon", "seed": seed, "steps": 2000, "updates": 1000,
        "seconds": 600.0, "threads": 1,
        "final_eval": { "step": 2000, "returns": [distance], "mean_return": distance, "std_return": 0.0,
                        "distances": [distance], "collisions": [1.0] }
    });
    if let Some(isa) = isa {
        summary["provenance"] = json!({
            "mmrl_version": "0.1.0", "git_commit": "0123456789abcdef", "git_dirty": "false",
            "binary_sha256": "00", "rustc": "rustc 1.95.0", "cpu_model": "Test CPU",
            "isa": { "gemm": isa, "burn_simd": isa, "conv": "avx2+fma" }, "threads": 1, "host": "h",
            "started": "2026-12-21T00:00:00Z", "finished": "2026-12-21T00:10:00Z", "first_step": 1
        });
    }
    std::fs::write(dir.join("summary.json"), summary.to_string()).unwrap();
    let eval = format!(
        "step,mean_return,std_return,mean_distance,mean_collisions,episodes\n1000,{},0,{},1,1\n2000,{distance},0,{distance},1,1\n",
        distance / 2.0,
        distance / 2.0
    );
    std::fs::write(dir.join("eval.csv"), eval).unwrap();
}

fn report(study: &Path, options: &ReportOptions) -> (String, String) {
    write_report_with(study, options).unwrap();
    (
        std::fs::read_to_string(study.join("report.md")).unwrap(),
        std::fs::read_to_string(study.join("comparisons.csv")).unwrap(),
    )
}

fn focus(name: &str, metric: ClaimMetric) -> ReportOptions {
    ReportOptions {
        settings: ReportSettings { metric, focus: Some(name.into()), ..Default::default() },
        ..ReportOptions::default()
    }
}

#[test]
fn verdicts_follow_the_interval_and_the_report_repeats_itself() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("s");
    let have = [200.0, 210.0, 190.0, 205.0, 195.0];
    let gve = [100.0, 110.0, 90.0, 105.0, 95.0];
    let lve = [150.0, 260.0, 90.0, 240.0, 180.0];
    for (seed, ((h, g), l)) in have.iter().zip(&gve).zip(&lve).enumerate() {
        fabricate(&study, "HAVE", seed as u64, *h, None);
        fabricate(&study, "GVE", seed as u64, *g, None);
        fabricate(&study, "LVE", seed as u64, *l, None);
    }
    let options = focus("HAVE", ClaimMetric::Final);
    let (md, csv) = report(&study, &options);
    assert!(md.contains("| ClearNoon | HAVE vs GVE | +100.0 ["), "{md}");
    let row = |x: &str| md.lines().find(|l| l.contains(x)).unwrap_or_else(|| panic!("{x}: {md}")).to_string();
    assert!(row("HAVE vs GVE").contains("| ahead | ahead | decided |"), "{md}");
    // LVE spreads over HAVE's values: not told apart, and the seeds it would take are given.
    let lve_row = row("HAVE vs LVE");
    assert!(lve_row.contains("not told apart at n = 5 vs 5"), "{lve_row}");
    assert!(lve_row.contains("core-h |"), "{lve_row}");
    // Without a declared margin nothing can be level, and the report says so.
    assert!(md.contains("No equivalence margin is declared"), "{md}");
    // With a focus, GVE vs LVE is not compared.
    assert!(!md.contains("GVE vs LVE"), "{md}");
    // The IQM from 4 seeds on: HAVE's middle three of five.
    assert!(md.contains("IQM 200.0"), "{md}");
    assert_eq!(csv.lines().count(), 1 + 2 * 2, "header, 2 pairs x (final, AUC): {csv}");
    assert!(
        md.find("Comparisons on D (m) (the claims' measure)") < md.find("Comparisons on D (m) AUC (for reference)")
    );
    // The same runs give the same report, byte for byte (the bootstrap is seeded).
    let again = report(&study, &options);
    assert_eq!((md.clone(), csv), again);
    // The claims' measure can be the area under the curve instead.
    let (auc, _) = report(&study, &focus("HAVE", ClaimMetric::Auc));
    assert!(auc.contains("## Comparisons on D (m) AUC (the claims' measure)"), "{auc}");
    assert!(md.contains("15 of 15 runs record no provenance"), "{md}");

    // A margin declared: HAVE vs LVE (difference +26, wide spread) is level within +-200 (its
    // 90 % Welch interval is inside), and not within +-50 % of GVE's mean (+-50), where the
    // seeds that equivalence would take are given; the decided pair stays decided.
    let with_margin = |margin: f64, of: Option<&str>| ReportOptions {
        settings: ReportSettings {
            focus: Some("HAVE".into()),
            margin: Some(margin),
            margin_of: of.map(str::to_string),
            margin_reason: Some("a test margin".into()),
            ..Default::default()
        },
        ..ReportOptions::default()
    };
    let (wide, csv) = report(&study, &with_margin(200.0, None));
    let row = |md: &str, x: &str| md.lines().find(|l| l.contains(x)).unwrap().to_string();
    assert!(row(&wide, "HAVE vs LVE").contains("| level within +-200.0 | level within +-200.0 | decided |"), "{wide}");
    assert!(row(&wide, "HAVE vs GVE").contains("| ahead |"), "{wide}");
    assert!(wide.contains("Equivalence margin +-200 (a test margin), declared in the study file"), "{wide}");
    assert!(csv.contains(",level within +-200.0,200,"), "{csv}");
    let (tight, _) = report(&study, &with_margin(0.5, Some("GVE")));
    let lve_row = row(&tight, "HAVE vs LVE");
    assert!(lve_row.contains("not told apart at n = 5 vs 5") && lve_row.contains("; level: "), "{lve_row}");
    assert!(tight.contains("Equivalence margin +-50 % of GVE's mean"), "{tight}");
    // The reference measure (AUC) has no margin: it is in the claim measure's units only.
    let auc_section = &tight[tight.find("AUC (for reference)").unwrap()..];
    assert!(!auc_section.lines().take(20).any(|l| l.contains("level within")), "{auc_section}");
}

#[test]
fn a_focus_that_is_not_a_variant_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("s");
    fabricate(&study, "HAVE", 0, 1.0, None);
    let err = write_report_with(&study, &focus("HAEV", ClaimMetric::Final)).unwrap_err();
    assert!(err.contains("focus `HAEV` is not a variant here; variants are HAVE"), "{err}");
}

#[test]
fn runs_of_different_instruction_sets_do_not_share_a_cell_unless_allowed() {
    let tmp = tempfile::tempdir().unwrap();
    let study = tmp.path().join("s");
    fabricate(&study, "HAVE", 0, 100.0, Some("x86-64-v3"));
    fabricate(&study, "HAVE", 1, 120.0, Some("x86-64-v4"));
    fabricate(&study, "GVE", 0, 80.0, Some("x86-64-v3"));
    let err = write_report_with(&study, &ReportOptions::default()).unwrap_err();
    assert!(err.contains("HAVE / ClearNoon") && err.contains("x86-64-v3") && err.contains("x86-64-v4"), "{err}");
    assert!(err.contains("--allow-mixed"), "{err}");
    assert!(!study.join("report.md").exists(), "nothing written");
    let allowed = ReportOptions { allow_mixed: true, ..ReportOptions::default() };
    let (md, _) = report(&study, &allowed);
    assert!(md.contains("mixes 2 instruction-set levels"), "{md}");
    assert!(md.contains("(arms on different instruction sets)"), "{md}");
    assert!(md.contains("| 01234567 | gemm x86-64-v3, simd x86-64-v3, conv avx2+fma | Test CPU | 2 |"), "{md}");
}
