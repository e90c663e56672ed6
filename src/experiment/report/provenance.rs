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
    let hours: f64 = runs.iter().map(|r| r.core_seconds / 3600.0).sum();
    let _ = writeln!(
        md,
        "Compute: {} runs, {hours:.1} core-hours in all (wall time x threads from `summary.json`; 1 thread where \
         not recorded).",
        runs.len()
    );
    md
}

fn join(set: &BTreeSet<&str>) -> String {
    set.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
}
