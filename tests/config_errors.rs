//! Bad study files: `mmrl validate` exits non-zero with a message naming the place and the
//! allowed values.

use std::path::PathBuf;
use std::process::Command;

const BASE: &str = r#"[study]
name = "t"
seeds = 1

[env]
kind = "synthetic"

[[modality]]
kind = "rgb"
height = 64
width = 64
"#;

fn write(name: &str, text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

/// Run `mmrl validate` on `text`; return (success, stdout, stderr).
fn validate(text: &str) -> (bool, String, String) {
    let (_dir, path) = write("study.toml", text);
    let out = Command::new(env!("CARGO_BIN_EXE_mmrl")).arg("validate").arg(&path).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

/// `text` must be refused with a message containing every one of `needles`.
fn refused(text: &str, needles: &[&str]) {
    let (ok, _, err) = validate(text);
    assert!(!ok, "accepted:\n{text}");
    assert!(err.starts_with("error: ") && err.contains("study.toml"), "{err}");
    for n in needles {
        assert!(err.contains(n), "message lacks `{n}`:\n{err}");
    }
}

#[test]
fn the_base_file_is_valid() {
    let (ok, out, err) = validate(BASE);
    assert!(ok, "{err}");
    assert!(out.contains("#0   base / default / 0"), "{out}");
}

#[test]
fn toml_syntax_error_shows_line_and_column() {
    refused(&format!("{BASE}[sac\nbatch_size = 3\n"), &["line 12, column 5", "[sac"]);
}

#[test]
fn unknown_field_lists_the_expected_names() {
    refused(&format!("{BASE}[value]\nkind = \"gve\"\nhiden = [3]\n"), &["unknown field `hiden`", "expected `hidden`"]);
    refused(&format!("{BASE}[sac]\nbatchsize = 3\n"), &["unknown field `batchsize`", "`batch_size`", "`critic_tau`"]);
    refused(&format!("{BASE}[oops]\nx = 1\n"), &["unknown field `oops`", "`study`", "`variant`"]);
}

#[test]
fn unknown_plugin_kind_lists_the_registered_names() {
    refused(&format!("{BASE}[value]\nkind = \"flim\"\n"), &["unknown variant `flim`", "`gve`", "line 13"]);
    refused(
        &format!("{BASE}[encoder]\nkind = \"resnet\"\n"),
        &["unknown variant `resnet`", "`conv4`", "`sac-ae`", "`mlp`"],
    );
}

#[test]
fn wrong_type_is_reported_where_it_is() {
    refused(
        &format!("{BASE}[sac]\nbatch_size = \"big\"\n"),
        &["invalid type: string \"big\", expected usize", "line 13"],
    );
}

#[test]
fn out_of_range_values_are_refused() {
    refused(&format!("{BASE}[sac]\nbatch_size = -5\n"), &["batch_size = -5", "expected usize"]);
    refused(&format!("{BASE}[sac]\nbatch_size = 0\n"), &["sac.batch_size", "at least 1"]);
    refused(&format!("{BASE}[sac]\ncritic_tau = 1.5\n"), &["sac.critic_tau", "(0, 1]", "1.5"]);
    refused(&format!("{BASE}[sac]\nencoder_tau = 0.0\n"), &["sac.encoder_tau", "(0, 1]"]);
    refused(&BASE.replace("seeds = 1", "seeds = 0"), &["study.seeds", "at least 1"]);
}

#[test]
fn vanishing_encoder_maps_are_refused() {
    refused(&BASE.replace("64", "16"), &["encoders.rgb", "conv4", "16x16", "vanishes"]);
}

#[test]
fn variants_overriding_missing_sections_are_refused() {
    refused(
        &format!("{BASE}[[variant]]\nname = \"a\"\n[variant.fusoin]\nkind = \"concat\"\n"),
        &["variant[0] \"a\"", "`fusoin`", "expected one of `env`"],
    );
}

#[test]
fn duplicate_and_unsafe_variant_names_are_refused() {
    refused(
        &format!("{BASE}[[variant]]\nname = \"a\"\n[[variant]]\nname = \"a\"\n"),
        &["variant[1].name", "duplicate variant name `a`"],
    );
    refused(&format!("{BASE}[[variant]]\nname = \"..\"\n"), &["variant[0].name", "`..` is not a safe directory name"]);
    refused(&format!("{BASE}[[variant]]\nname = \"a/b\"\n"), &["`a/b` is not a safe directory name"]);
}

#[test]
fn errors_inside_variants_name_the_variant() {
    refused(
        &format!("{BASE}[[variant]]\nname = \"a\"\nvalue = {{ kind = \"gve\", hidden = [0] }}\n"),
        &["variant[0] \"a\": value.hidden[0]"],
    );
    refused(
        &format!("{BASE}[[variant]]\nname = \"a\"\nvalue = {{ kind = \"nope\" }}\n"),
        &["variant[0] \"a\"", "unknown variant `nope`"],
    );
}

#[test]
fn unknown_conditions_and_encoder_targets_list_the_valid_ones() {
    refused(
        &BASE.replace("seeds = 1", "seeds = 1\nconditions = [\"Foggy\"]"),
        &["study.conditions[0]", "`Foggy`", "`default`"],
    );
    refused(&format!("{BASE}[encoders.lidar]\nkind = \"conv4\"\n"), &["encoders.lidar", "`rgb`"]);
}

#[test]
fn a_missing_file_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_mmrl")).args(["validate", "/nonexistent/study.toml"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/study.toml: cannot read"));
}

#[test]
fn equivalence_margins_are_checked_where_declared() {
    let with = |report: &str| format!("{BASE}\n[report]\n{report}\n");
    let (ok, out, err) = validate(&with("margin = 20.0\nmargin_reason = \"a car length\""));
    assert!(ok, "{out}{err}");
    refused(&with("margin = -1.0"), &["report.margin", "must be a positive finite number, got -1"]);
    refused(&with("margin = 0.1\nmargin_of = \"nope\""), &["report.margin_of", "no variant named `nope`"]);
    refused(&with("margin_of = \"nope\""), &["report.margin_of", "needs report.margin"]);
    refused(&with("margin = 20.0\nmargin_of = \"x\""), &["report.margin", "at most 10"]);
    refused(&with("margin_reason = \"why\""), &["report.margin_reason", "needs report.margin"]);
    refused(&with("margin = \"20 m\""), &["margin"]);
}

#[test]
fn evaluation_batches_are_bounded() {
    let with = |n: &str| BASE.replace("seeds = 1\n", &format!("seeds = 1\neval_batch = {n}\n"));
    let (ok, out, err) = validate(&with("16"));
    assert!(ok, "{out}{err}");
    // 16 side by side (the default 20 final episodes are more): 16 evaluation envs and the training one.
    assert!(out.contains("render buffers (17 envs"), "{out}");
    refused(&with("0"), &["eval_batch", "must be at least 1"]);
    refused(&with("100000"), &["eval_batch", "256"]);
}

#[test]
fn highway_presets_and_camera_tilts_are_checked() {
    let highway = format!(
        "{}\n[encoder]\nkind = \"sac-ae\"\n",
        BASE.replace("kind = \"synthetic\"", "kind = \"highway\"").replace("64", "32")
    );
    let (ok, out, err) =
        validate(&highway.replace("kind = \"highway\"", "kind = \"highway\"\npreset = \"perception\""));
    assert!(ok, "{out}{err}");
    refused(
        &highway.replace("kind = \"highway\"", "kind = \"highway\"\npreset = \"sunny\""),
        &["unknown highway preset \"sunny\"", "`perception`"],
    );
    // 60 deg down plus half the 60 deg field of view would turn the top rays backwards.
    refused(
        &highway.replace("kind = \"highway\"", "kind = \"highway\"\ncamera = { pitch = 60.0 }"),
        &["env.camera.pitch", "half the vertical field of view", "|pitch| < 55.0"],
    );
    refused(
        &highway.replace("kind = \"highway\"", "kind = \"highway\"\ncamera = { pitch = 70.0 }"),
        &["camera.pitch", "70"],
    );
}
