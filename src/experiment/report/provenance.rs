//! The report's provenance: which commits, instruction sets and CPUs its runs come from, and the
//! refusal to average runs of different instruction-set levels in one cell (their numerics
//! differ from the first update) unless the caller allows it.

use super::runs::RunRecord;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

/// Refuse cells whose runs ran on more than one instruction-set level (runs without provenance
/// do not count); the message names each such cell and its levels.
pub fn check_mixed_isa(runs: &[RunRecord]) -> Result<(), String> {
    let mut by_cell: BTreeMap<(&str, &str), BTreeMap<&str, Vec<u64>>> = BTreeMap::new();
    for r in runs {
        if let Some(isa) = &r.isa {
            by_cell.entry((&r.variant, &r.condition)).or_default().entry(isa).or_default().push(r.seed);
        }
    }
    let mixed: Vec<String> = by_cell
        .into_iter()
        .filter(|(_, isas)| isas.len() > 1)
        .map(|((v, c), isas)| {
            let found: Vec<String> = isas.iter().map(|(isa, seeds)| format!("{isa} (seeds {seeds:?})")).collect();
            format!("{v} / {c}: {}", found.join("; "))
        })
        .collect();
    if mixed.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "runs of different instruction-set levels in one cell compute different numbers and are not averaged:\n  {}\n\
             rerun them on one kind of CPU, or pass --allow-mixed to report them together anyway",
            mixed.join("\n  ")
        ))
    }
}

/// The CPU kind a run was computed on, as the one-kind check compares it: its instruction-set
/// key and its CPU (model name, family, model, stepping where recorded); `not recorded` for runs
/// without provenance.
pub fn cpu_kind(run: &RunRecord) -> String {
    match (&run.isa, &run.cpu) {
        (Some(isa), Some(cpu)) => format!("{cpu}; {isa}"),
        _ => "not recorded".to_string(),
    }
}

/// Whether a run's CPU label records its family and model (`AMD EPYC (family 25 model 1 ...)`),
/// not only the model name.
fn records_family(label: &str) -> bool {
    label.contains(" (family ")
}

/// Refuse a study whose runs provably come from more than one CPU kind: what a sequential study
/// checks at each look, so that every arm it compares computed on one kind of CPU. Refused: two
/// instruction-set keys; two CPUs that record family and model and differ; a run that records
/// only a model name other than theirs. Runs without provenance, and runs that record only a
/// model name matching the others', cannot be shown to differ and pass (as in the report's
/// per-cell check). The message names each kind with the cells and seeds computed on it, and
/// how to keep a cluster study on one kind.
pub fn check_one_cpu_kind(runs: &[RunRecord]) -> Result<(), String> {
    let recorded: Vec<&RunRecord> = runs.iter().filter(|r| r.isa.is_some() && r.cpu.is_some()).collect();
    let isas: BTreeSet<&str> = recorded.iter().filter_map(|r| r.isa.as_deref()).collect();
    let labels: BTreeSet<&str> = recorded.iter().filter_map(|r| r.cpu.as_deref()).collect();
    let full: BTreeSet<&str> = labels.iter().copied().filter(|l| records_family(l)).collect();
    let names: BTreeSet<&str> = labels.iter().map(|l| l.split(" (family ").next().unwrap_or(l)).collect();
    if isas.len() <= 1 && full.len() <= 1 && names.len() <= 1 {
        return Ok(());
    }
    let mut by_kind: BTreeMap<String, BTreeMap<(&str, &str), Vec<u64>>> = BTreeMap::new();
    for r in &recorded {
        by_kind.entry(cpu_kind(r)).or_default().entry((&r.variant, &r.condition)).or_default().push(r.seed);
    }
    let kinds: Vec<String> = by_kind
        .iter()
        .map(|(kind, cells)| {
            let n: usize = cells.values().map(Vec::len).sum();
            let where_: Vec<String> =
                cells.iter().map(|((v, c), seeds)| format!("{v} / {c} seeds {seeds:?}")).collect();
            format!("{kind}: {n} run(s): {}", where_.join(", "))
        })
        .collect();
    Err(format!(
        "this study's runs come from {} CPU kinds, and a sequential study compares arms of one kind only:\n  {}\n\
         The study stops here. Keep it on one kind (`mmrl slurm --constraint FEATURE`, `--nodelist` or \
         `--partition`; locally, one machine), move the other kind's runs out of the study directory, and run \
         the same command again to train them there",
        by_kind.len(),
        kinds.join("\n  ")
    ))
}

/// The Markdown section: runs by commit, instruction sets and CPU; what the report mixes; the
/// study's compute in core-hours.
pub fn section(runs: &[RunRecord]) -> String {
    let mut md = String::from("\n## Provenance and cost\n\n");
    let mut groups: BTreeMap<(String, String, String), usize> = BTreeMap::new();
    let mut unknown = 0;
    for r in runs {
        match (&r.commit, &r.isa, &r.cpu) {
            (Some(commit), Some(isa), Some(cpu)) => {
                *groups.entry((commit.clone(), isa.clone(), cpu.clone())).or_default() += 1;
            }
            _ => unknown += 1,
        }
    }
    if !groups.is_empty() {
        md.push_str("| commit | instruction sets | CPU | runs |\n|---|---|---|---|\n");
        for ((commit, isa, cpu), n) in &groups {
            let _ = writeln!(md, "| {commit} | {isa} | {cpu} | {n} |");
        }
        md.push('\n');
    }
    if unknown > 0 {
        let _ = writeln!(
            md,
            "{unknown} of {} runs record no provenance (trained before `summary.json` recorded it): their commit, \
             CPU and instruction sets are not known from the files; a study's README may say them.\n",
            runs.len()
        );
    }
    let commits: BTreeSet<&str> = groups.keys().map(|(c, _, _)| c.as_str()).collect();
    let isas: BTreeSet<&str> = groups.keys().map(|(_, i, _)| i.as_str()).collect();
    if commits.len() > 1 {
        let _ = writeln!(md, "This report mixes {} commits: {}.\n", commits.len(), join(&commits));
    }
    if isas.len() > 1 {
        let _ = writeln!(
            md,
            "This report mixes {} instruction-set levels ({}); comparisons whose arms differ in it are marked.\n",
            isas.len(),
            join(&isas)
        );
    }
    for line in mixed_cpu_models(runs) {
        let _ = writeln!(md, "{line}\n");
    }
    let hours: f64 = runs.iter().map(|r| r.core_seconds / 3600.0).sum();
    let _ = writeln!(
        md,
        "Compute: {} runs, {hours:.1} core-hours in all (wall time x threads from `summary.json`; 1 thread where \
         not recorded).",
        runs.len()
    );
    md
}

/// One line per cell whose runs share an instruction-set level but not a CPU model (other caches
/// can change gemm's blocking, so their numbers need not agree in the last bit).
pub fn mixed_cpu_models(runs: &[RunRecord]) -> Vec<String> {
    let mut by_cell: BTreeMap<(&str, &str, &str), BTreeSet<&str>> = BTreeMap::new();
    for r in runs {
        if let (Some(isa), Some(cpu)) = (&r.isa, &r.cpu) {
            by_cell.entry((&r.variant, &r.condition, isa)).or_default().insert(cpu);
        }
    }
    by_cell
        .into_iter()
        .filter(|(_, cpus)| cpus.len() > 1)
        .map(|((v, c, _), cpus)| {
            format!(
                "Cell {v} / {c} mixes {} CPU models of one instruction-set level ({}): their caches may set gemm's \
                 blocking differently.",
                cpus.len(),
                join(&cpus)
            )
        })
        .collect()
}

fn join(set: &BTreeSet<&str>) -> String {
    set.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(variant: &str, seed: u64, cpu: Option<&str>) -> RunRecord {
        RunRecord {
            variant: variant.into(),
            condition: "default".into(),
            seed,
            dir: std::path::PathBuf::from(format!("{variant}/default/seed-{seed}")),
            steps: 10,
            values: [0.0; 6],
            core_seconds: 1.0,
            commit: cpu.map(|_| "0123abcd".into()),
            isa: cpu.map(|_| "gemm x86-64-v4, simd x86-64-v4, conv avx2+fma".into()),
            cpu: cpu.map(str::to_string),
            config: None,
            curve: Vec::new(),
            distance_curve: Vec::new(),
            return_points: Vec::new(),
            final_episodes: Vec::new(),
            weights: BTreeMap::new(),
            weight_spread: BTreeMap::new(),
        }
    }

    #[test]
    fn one_cpu_kind_passes_and_two_are_named_with_their_runs() {
        let a = "AMD EPYC (family 25 model 1 stepping 1)";
        let b = "AMD EPYC (family 26 model 2 stepping 1)";
        assert!(check_one_cpu_kind(&[run("x", 0, Some(a)), run("y", 0, Some(a)), run("y", 1, Some(a))]).is_ok());
        assert!(check_one_cpu_kind(&[]).is_ok());
        let err = check_one_cpu_kind(&[run("x", 0, Some(a)), run("x", 1, Some(b)), run("y", 0, Some(a))]).unwrap_err();
        assert!(err.contains("come from 2 CPU kinds"), "{err}");
        assert!(err.contains(&format!("{a}; gemm x86-64-v4")) && err.contains("x / default seeds [1]"), "{err}");
        assert!(err.contains("--constraint"), "{err}");
        // The report notes a cell of one instruction set with two CPU models.
        let notes = mixed_cpu_models(&[run("x", 0, Some(a)), run("x", 1, Some(b)), run("y", 0, Some(a))]);
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(notes[0].starts_with("Cell x / default mixes 2 CPU models"), "{notes:?}");
        // Runs that cannot be shown to differ pass: one without provenance, one that records only
        // the same model name (recorded before family and model were).
        assert!(check_one_cpu_kind(&[run("x", 0, Some(a)), run("y", 0, None)]).is_ok());
        assert!(check_one_cpu_kind(&[run("x", 0, Some(a)), run("y", 0, Some("AMD EPYC"))]).is_ok());
        // A model name of its own does differ.
        let err = check_one_cpu_kind(&[run("x", 0, Some(a)), run("y", 0, Some("Intel Xeon"))]).unwrap_err();
        assert!(err.contains("Intel Xeon; gemm") && err.contains("y / default seeds [0]"), "{err}");
        // Two instruction sets always differ.
        let mut other = run("y", 1, Some(a));
        other.isa = Some("gemm x86-64-v3, simd x86-64-v3, conv avx2+fma".into());
        assert!(check_one_cpu_kind(&[run("x", 0, Some(a)), other]).is_err());
    }
}
