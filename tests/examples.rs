//! Every study file under `examples/` (the paper's experiment configs included) loads,
//! validates and expands into the matrix it describes.

// The custom plugin's own study (examples/custom_fusion/gated.toml) needs its plugin linked.
#[path = "../examples/custom_fusion/gated_concat.rs"]
mod gated_concat;

use mmrl::config::load_study;
use std::path::{Path, PathBuf};

fn study_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            study_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
}

#[test]
fn every_example_study_validates() {
    let mut files = Vec::new();
    study_files(Path::new(env!("CARGO_MANIFEST_DIR")).join("examples").as_path(), &mut files);
    assert!(files.len() >= 12, "found only {files:?}");
    for f in &files {
        let study = load_study(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(!study.matrix().is_empty(), "{}", f.display());
    }
}

#[test]
fn the_paper_configs_describe_the_papers_experiments() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/paper");
    let main = load_study(&dir.join("main.toml")).unwrap();
    assert_eq!(main.matrix().len(), 8 * 5 * 5, "8 weathers x 5 methods x 5 seeds");
    let names: Vec<&str> = main.variants.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["HAVE", "GVE", "LVE", "Transfuser", "EFNet"]);
    assert_eq!(main.settings.steps, 120_000);
    let three = load_study(&dir.join("three-modalities.toml")).unwrap();
    assert_eq!(three.variants[0].env.modalities.len(), 3);
    let aux = load_study(&dir.join("aux-ablation.toml")).unwrap();
    let no_aux = aux.variant("no-aux").unwrap();
    let a = &no_aux.config.sac.aux;
    assert!(!a.transition_global && !a.transition_local && !a.reward);
    let no_reward = &aux.variant("no-reward").unwrap().config.sac.aux;
    assert!(no_reward.transition_global && no_reward.transition_local && !no_reward.reward);
    let cars = load_study(&dir.join("more-cars.toml")).unwrap();
    assert!(cars.variants[0].to_toml().contains("density = 27.0"), "{}", cars.variants[0].to_toml());
}

#[test]
fn a_runs_config_names_the_traffic_the_default_chose() {
    // The quickstart leaves `[env.traffic]` unset; its runs' config.toml still names the density,
    // window and desired speeds, so that runs made under an earlier default read as another config.
    let quickstart = load_study(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/quickstart.toml")).unwrap();
    let toml = quickstart.variants[0].to_toml();
    let table: toml::Table = toml::from_str(&toml).unwrap();
    let traffic = &table["env"]["traffic"];
    assert_eq!(traffic["density"].as_float(), Some(18.0), "{toml}");
    assert_eq!(traffic["ahead"].as_float(), Some(600.0), "{toml}");
    assert_eq!(traffic["desired_speed"].as_array().map(Vec::len), Some(2), "{toml}");
}
