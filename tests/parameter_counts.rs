//! The memory estimate's parameter count is exact: for every built-in encoder, fusion and value
//! estimator, the count taken from the configs (before anything is built) equals the number of
//! weights the built agent holds, every network and target copy included.

use mmrl::config::parse_study;
use mmrl::engine::device::cpu;
use mmrl::experiment::memory::parameter_count;
use mmrl::sac::Agent;
use std::path::Path;

mod common;
use common::tiny_pixels;

/// Build `text`'s first variant and compare its counted parameters with the built ones.
fn counted_equals_built(label: &str, text: &str) {
    let study = parse_study(Path::new("t.toml"), text).unwrap_or_else(|e| panic!("{label}: {e}"));
    let v = &study.variants[0];
    let counted = parameter_count(v);
    assert!(counted.uncounted.is_empty(), "{label}: built-in plugins all count: {:?}", counted.uncounted);
    let agent = Agent::new(v, 1, &cpu()).unwrap_or_else(|e| panic!("{label}: {e}"));
    let built: u64 = agent.named_params().iter().map(|p| p.values.len() as u64).sum();
    assert_eq!(counted.weights(), built, "{label}: counted {counted:?}");
    assert!(counted.targets > 0 && counted.trained > counted.targets, "{label}: {counted:?}");
}

#[test]
fn every_fusion_is_counted_exactly() {
    for fusion in [
        "kind = \"concat\"",
        "kind = \"fc-concat\"\nlatent = 12",
        "kind = \"transfuser\"\nlayers = 2\nheads = 2\nexpansion = 3\ngrid = 2\nlatent = 6",
        "kind = \"efnet\"\nheads = 2\nexpansion = 2\nlatent = 10",
    ] {
        counted_equals_built(fusion, &tiny_pixels(fusion, "kind = \"gve\"\nhidden = [16, 16]", ""));
    }
}

#[test]
fn every_value_estimator_is_counted_exactly() {
    for value in [
        "kind = \"gve\"\nhidden = [16, 8]",
        "kind = \"lve\"\nhidden = [16]\nmixer = { embed = 4, hidden = 6 }",
        "kind = \"have\"\nhidden = [16, 16]\nmixer = { embed = 4, hidden = 6 }\nhyper = { embed = 5, hidden = 7 }",
        "kind = \"have\"\nhidden = [16, 16]\nmonotonic = true",
        "kind = \"direct-mean\"\nhidden = [12]",
        "kind = \"direct-mean\"\nhidden = [12]\nlearned_weight = true",
        "kind = \"uni-level\"\nhidden = [16, 16]\nmixer = { embed = 4, hidden = 6 }",
    ] {
        counted_equals_built(value, &tiny_pixels("kind = \"concat\"", value, ""));
    }
}

#[test]
fn aux_models_and_schedules_are_counted_exactly() {
    let have = "kind = \"have\"\nhidden = [16, 16]";
    for sac in [
        "aux = { hidden = 16, transition_global = false, reward = false }",
        "schedule = \"fused\"",
        "aux = { hidden = 16, transition_local = false }",
    ] {
        let text = tiny_pixels("kind = \"fc-concat\"", have, "").replace("aux = { hidden = 16 }", sac);
        counted_equals_built(sac, &text);
    }
}

#[test]
fn every_encoder_is_counted_exactly() {
    // sac-ae is tiny_pixels' own; conv4 needs 64 px to keep a map; mlp encodes a state vector.
    counted_equals_built("sac-ae", &tiny_pixels("kind = \"concat\"", "kind = \"gve\"\nhidden = [8]", ""));
    let conv4 = tiny_pixels("kind = \"concat\"", "kind = \"gve\"\nhidden = [8]", "")
        .replace("height = 16\nwidth = 16", "height = 64\nwidth = 64")
        .replace("kind = \"sac-ae\"\nfilters = 8\nlatent = 8", "kind = \"conv4\"\nlatent = 8");
    counted_equals_built("conv4", &conv4);
    let pendulum = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/pendulum-tiny.toml"))
        .expect("examples/pendulum-tiny.toml");
    counted_equals_built("mlp (pendulum-tiny)", &pendulum);
    counted_equals_built("mlp without hidden layers", &pendulum.replace("hidden = [64]\nlatent = 32", "hidden = []"));
}
