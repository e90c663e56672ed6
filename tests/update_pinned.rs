//! The update's numbers, pinned: every parameter after three HAVE updates (RGB + events at
//! 32 x 32, `sac-ae`, `fc-concat`, batch 8, a fixed seed, each schedule; and `paper` with the
//! paper's `conv4` at 64 x 64, whose stride-2 layers and large maps take the conv layer's
//! im2col + gemm route rather than the direct kernels) is hashed (SHA-256 of the names and the
//! values' bits) and compared with the digest recorded for this machine in
//! `tests/data/update_pinned.json`: its instruction-set key (`Isa::key`, what `mmrl report`
//! compares), its CPU family and model, and its cache sizes (gemm sizes its blocks from the
//! caches, and a different split of a matmul's inner dimension rounds differently, so two CPUs
//! of one instruction set need not agree in the last bit). A change that
//! moves one bit of any parameter (a reordered sum, a fused multiply-add split, a different
//! kernel) fails here, so speed work that must keep the numbers cannot silently change them.
//!
//! Machines without a recorded digest are reported (with the digests to record) and checked for
//! determinism and, where the CPU has AVX-512F, for the conv layer's AVX2 and AVX-512 tiles
//! giving the same parameters end to end.

use mmrl::config::{Study, parse_study};
use mmrl::engine::conv::direct::{wide_tiles, with_narrow_tiles};
use mmrl::engine::device::cpu;
use mmrl::experiment::provenance::{Isa, cpu_id};
use mmrl::sac::Agent;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::Path;

mod common;
use common::filled_buffer;

/// The pinned cases: (name in the digest file, schedule, encoder, side).
const CASES: [(&str, &str, &str, usize); 3] =
    [("paper", "paper", "sac-ae", 32), ("fused", "fused", "sac-ae", 32), ("paper conv4 64px", "paper", "conv4", 64)];

fn study(schedule: &str, encoder: &str, side: usize) -> Study {
    let text = format!(
        "[study]\nname = \"pinned\"\nseeds = 1\n[env]\nkind = \"synthetic\"\n\
         [[modality]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n\
         [[modality]]\nkind = \"events\"\nheight = {side}\nwidth = {side}\n\
         [encoder]\nkind = \"{encoder}\"\n[fusion]\nkind = \"fc-concat\"\n[value]\nkind = \"have\"\n\
         [sac]\nbatch_size = 8\nreplay_capacity = 1000\nschedule = \"{schedule}\"\n\
         aux = {{ init = \"orthogonal\" }}\n"
    );
    parse_study(Path::new("pinned.toml"), &text).unwrap_or_else(|e| panic!("{e}"))
}

/// SHA-256 (hex) of every parameter's name and values after three updates of a [`CASES`] entry.
fn digest_after_updates((_, schedule, encoder, side): (&str, &str, &str, usize)) -> String {
    let s = study(schedule, encoder, side);
    let mut agent = Agent::new(&s.variants[0], 0, &cpu()).unwrap();
    let buffer = filled_buffer(&s, 60, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..3 {
        agent.update(buffer.sample(8, &mut rng));
    }
    let mut hash = Sha256::new();
    for p in agent.named_params() {
        hash.update(p.name.as_bytes());
        for v in &p.values {
            hash.update(v.to_bits().to_le_bytes());
        }
    }
    hash.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// This machine as the digests are keyed: the instruction-set key, the CPU's family and model,
/// and its cache sizes (`provenance::cpu_id`, what every run's `summary.json` records).
fn machine() -> String {
    format!("{}; cpu {}", Isa::detect().key(), cpu_id())
}

/// The recorded digests: machine (see [`machine`]) -> schedule -> digest.
fn recorded() -> BTreeMap<String, BTreeMap<String, String>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/update_pinned.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn three_updates_give_the_recorded_parameters() {
    let key = machine();
    let recorded = recorded();
    let mut unrecorded = Vec::new();
    for case in CASES {
        let schedule = case.0;
        let digest = digest_after_updates(case);
        assert_eq!(digest, digest_after_updates(case), "{schedule}: the same seed gave other parameters");
        if wide_tiles() {
            let narrow = with_narrow_tiles(|| digest_after_updates(case));
            assert_eq!(digest, narrow, "{schedule}: the conv layer's AVX-512 and AVX2 tiles disagree");
        }
        match recorded.get(&key).and_then(|d| d.get(schedule)) {
            Some(want) => assert_eq!(
                &digest, want,
                "{schedule} on `{key}`: the update's numbers changed (every published run of this \
                 machine kind would no longer reproduce); if that is intended, record the new digest \
                 in tests/data/update_pinned.json and say why in the commit"
            ),
            None => unrecorded.push(format!("\"{schedule}\": \"{digest}\"")),
        }
    }
    if !unrecorded.is_empty() {
        eprintln!(
            "no digest recorded for `{key}`; to pin this machine kind, add to tests/data/update_pinned.json:\n  \
             \"{key}\": {{ {} }}",
            unrecorded.join(", ")
        );
    }
}

#[test]
fn the_recorded_file_names_known_schedules_and_sha256_digests() {
    // So a typo in the file cannot leave a key silently unchecked.
    let recorded = recorded();
    assert!(!recorded.is_empty(), "no instruction set recorded");
    for (key, digests) in &recorded {
        assert!(key.starts_with("gemm ") && key.contains(", conv ") && key.contains("; caches "), "{key}");
        for (schedule, digest) in digests {
            assert!(CASES.iter().any(|c| c.0 == schedule), "{key}: case `{schedule}`");
            assert!(digest.len() == 64 && digest.chars().all(|c| c.is_ascii_hexdigit()), "{key}: {digest}");
        }
    }
}
