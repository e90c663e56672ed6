//! `[grid]`: axes expand to the Cartesian product of variants, with readable, stable, unique
//! names, alongside written `[[variant]]`s; generated variants resolve, hash and resume exactly
//! as the same variants written out.

use mmrl::config::parse_study;
use mmrl::experiment::resolved_config;
use std::path::Path;
use std::process::Command;

fn synthetic_base() -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/synthetic.toml")).unwrap();
    text[..text.find("[[variant]]").unwrap()].to_string()
}

#[test]
fn a_two_by_three_grid_expands_to_six_merged_variants() {
    let text = format!(
        "{}[grid]\nfusion = [{{ kind = \"concat\" }}, {{ kind = \"transfuser\", name = \"TF\", heads = 1 }}]\n\
         value = [{{ kind = \"gve\", hidden = [32] }}, {{ kind = \"lve\" }}, {{ kind = \"have\", name = \"HAVE\" }}]\n",
        synthetic_base()
    );
    let study = parse_study(Path::new("grid.toml"), &text).unwrap();
    let names: Vec<&str> = study.variants.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["concat_gve-hidden-32", "concat_lve", "concat_HAVE", "TF_gve-hidden-32", "TF_lve", "TF_HAVE"]);
    for v in &study.variants {
        let fusion = if v.name.starts_with("TF") { "transfuser" } else { "concat" };
        assert_eq!(v.config.fusion.typetag_name(), fusion, "{}", v.name);
        let value = if v.name.ends_with("HAVE") { "have" } else { &v.name[v.name.find('_').unwrap() + 1..][..3] };
        assert_eq!(v.config.value.typetag_name(), value, "{}", v.name);
        // The rest of the study is the base's, and no `grid` / `name` leaks into the config.
        let toml = v.to_toml();
        assert!(
            toml.contains("batch_size = 32") && !toml.contains("[grid]") && !toml.contains("name = \"TF\""),
            "{toml}"
        );
    }
    assert!(study.variants[3].to_toml().contains("heads = 1"));
    assert!(study.variants[0].to_toml().contains("hidden = [32]"));
    assert_eq!(study.matrix().len(), 6 * 2);
}

#[test]
fn grid_variants_follow_the_written_ones_and_names_must_not_collide() {
    let base = synthetic_base();
    let text = format!(
        "{base}[[variant]]\nname = \"GVE-rgb-only\"\nmodality = [{{ kind = \"rgb\", height = 64, width = 64 }}]\n\
         [grid]\nsac.batch_size = [16, 32]\n"
    );
    let study = parse_study(Path::new("grid.toml"), &text).unwrap();
    let names: Vec<&str> = study.variants.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["GVE-rgb-only", "batch-size-16", "batch-size-32"]);
    assert_eq!(study.variants[1].config.sac.batch_size, 16);
    let clash = format!("{base}[[variant]]\nname = \"batch-size-16\"\n[grid]\nsac.batch_size = [16, 32]\n");
    let err = parse_study(Path::new("grid.toml"), &clash).unwrap_err().to_string();
    assert!(err.contains("grid variant \"batch-size-16\"") && err.contains("variant[0] \"batch-size-16\""), "{err}");
    // A grid entry's error names the grid variant and the field.
    let bad = format!("{base}[grid]\nvalue = [{{ kind = \"gve\", hidden = [0] }}]\n");
    let err = parse_study(Path::new("grid.toml"), &bad).unwrap_err().to_string();
    assert!(err.contains("grid variant \"gve-hidden-0\"") && err.contains("value.hidden"), "{err}");
    let unknown = format!("{base}[grid]\nfusoin = [{{ kind = \"concat\" }}]\n");
    let err = parse_study(Path::new("grid.toml"), &unknown).unwrap_err().to_string();
    assert!(err.contains("grid.fusoin") && err.contains("`fusion`"), "{err}");
}

#[test]
fn a_generated_variant_resolves_to_the_written_variants_config() {
    let base = synthetic_base();
    let written = format!(
        "{base}[[variant]]\nname = \"transfuser_have\"\nfusion = {{ kind = \"transfuser\" }}\nvalue = {{ kind = \"have\" }}\n"
    );
    let grid = format!("{base}[grid]\nfusion = [{{ kind = \"transfuser\" }}]\nvalue = [{{ kind = \"have\" }}]\n");
    let (a, b) =
        (parse_study(Path::new("a.toml"), &written).unwrap(), parse_study(Path::new("b.toml"), &grid).unwrap());
    assert_eq!(b.variants[0].name, "transfuser_have");
    assert_eq!(
        resolved_config(&a.variants[0], "default", 0, 2000),
        resolved_config(&b.variants[0], "default", 0, 2000),
        "same config.toml, so the same hash"
    );
}

fn mmrl(args: &[&str]) -> (bool, String) {
    let out =
        Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn runs_of_written_and_generated_variants_are_the_same_runs() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml")).unwrap();
    let written = dir.path().join("written.toml");
    std::fs::write(&written, format!("{base}\n[[variant]]\nname = \"batch-size-16\"\nsac = {{ batch_size = 16 }}\n"))
        .unwrap();
    let grid = dir.path().join("grid.toml");
    std::fs::write(&grid, format!("{base}\n[grid]\nsac.batch_size = [16, 32]\n")).unwrap();
    let out = dir.path().join("runs").display().to_string();
    let run = |file: &Path| mmrl(&["run", &file.display().to_string(), "--steps", "250", "--out", &out, "--no-report"]);
    let (ok, err) = run(&written);
    assert!(ok && err.contains("1 run(s), 0 already done, 1 to run"), "{err}");
    // The grid's `batch-size-16` is the written run: skipped; `batch-size-32` is new.
    let (ok, err) = run(&grid);
    assert!(ok && err.contains("2 run(s), 1 already done, 1 to run"), "{err}");
    let (ok, err) = run(&grid);
    assert!(ok && err.contains("2 run(s), 2 already done, 0 to run"), "{err}");
    // Another value under the same generated name is another config: refused like a written one.
    std::fs::write(&grid, format!("{base}\n[grid]\nsac = [{{ name = \"batch-size-16\", batch_size = 8 }}]\n")).unwrap();
    let (ok, err) = run(&grid);
    assert!(!ok && err.contains("different config") && err.contains("batch-size-16/default/seed-0"), "{err}");
}
