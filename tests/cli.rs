//! The command line: list, example, validate on the shipped examples, device errors.

use mmrl::plugin::registry::plugins;
use std::process::Command;

fn mmrl(args: &[&str]) -> (bool, String, String) {
    let out =
        Command::new(env!("CARGO_BIN_EXE_mmrl")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn list_shows_every_plugin_with_its_summary_grouped_by_kind() {
    let (ok, out, _) = mmrl(&["list"]);
    assert!(ok);
    for p in plugins() {
        let line = out.lines().find(|l| l.trim_start().starts_with(&format!("{} ", p.name)) && l.contains(p.summary));
        assert!(line.is_some(), "{} missing from:\n{out}", p.name);
    }
    let headers: Vec<&str> = out.lines().filter(|l| !l.starts_with(' ')).collect();
    assert_eq!(headers, ["env", "modality", "encoder", "fusion", "value"]);
}

#[test]
fn example_prints_a_plugins_toml_and_unknown_names_list_the_registered_ones() {
    let (ok, out, _) = mmrl(&["example", "gve"]);
    assert!(ok);
    assert!(out.contains("kind = \"gve\""));
    let (ok, _, err) = mmrl(&["example", "nope"]);
    assert!(!ok);
    assert!(err.contains("no plugin named `nope`") && err.contains("conv4 (encoder)"), "{err}");
}

#[test]
fn shipped_examples_validate() {
    for file in ["examples/pendulum.toml", "examples/synthetic.toml"] {
        let (ok, out, err) = mmrl(&["validate", file]);
        assert!(ok, "{file}: {err}");
        assert!(out.contains("runs (variant / condition / seed):"), "{out}");
    }
}

#[test]
fn the_matrix_lists_variant_condition_seed() {
    let (_, out, _) = mmrl(&["validate", "examples/synthetic.toml"]);
    assert!(out.contains("3 variant(s), 2 seed(s) from 0"), "{out}");
    assert!(out.contains("#5   GVE-rgb-only / default / 1"), "{out}");
}

#[cfg(not(feature = "cuda"))]
#[test]
fn validate_names_the_schedule_and_the_aux_losses_it_skips() {
    let (ok, out, err) = mmrl(&["validate", "examples/have-start.toml"]);
    assert!(ok, "{err}");
    let section = |name: &str| {
        let start = out.find(&format!("variant {name}\n")).unwrap_or_else(|| panic!("{out}"));
        let rest = &out[start + 1..];
        rest[..rest.find("\nvariant ").unwrap_or(rest.len())].to_string()
    };
    let (have, gve, before) = (section("HAVE"), section("GVE"), section("HAVE-before"));
    assert!(have.contains("update schedule paper") && before.contains("update schedule fused"), "{out}");
    assert!(have.contains("aux losses: global transition, per-modality transitions, reward"), "{have}");
    assert!(gve.contains("aux losses: global transition, reward"), "{gve}");
    assert!(gve.contains("per-modality transitions skipped: fusion fc-concat and value gve"), "{gve}");
    assert!(!have.contains("skipped"), "{have}");
}

#[test]
fn cuda_without_the_feature_is_a_clear_error() {
    let (ok, _, err) = mmrl(&["validate", "examples/pendulum.toml", "--device", "cuda"]);
    assert!(!ok);
    assert!(err.contains("built without CUDA support") && err.contains("--features cuda"), "{err}");
    let (ok, _, err) = mmrl(&["validate", "examples/pendulum.toml", "--device", "tpu"]);
    assert!(!ok && err.contains("expected one of `cpu`, `wgpu`, `cuda`"), "{err}");
}

#[cfg(not(feature = "wgpu"))]
#[test]
fn wgpu_without_the_feature_is_a_clear_error() {
    let (ok, _, err) = mmrl(&["train", "examples/pendulum-tiny.toml", "--device", "wgpu", "--steps", "10"]);
    assert!(!ok);
    assert!(err.contains("built without the wgpu backend") && err.contains("--features wgpu"), "{err}");
}

#[test]
fn a_diverging_run_stops_with_an_error_naming_the_loss_and_step() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pendulum-tiny.toml"))
        .unwrap()
        .replace("batch_size = 64", "batch_size = 64\ncritic_lr = 1e30\nencoder_lr = 1e30");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("nan.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("runs");
    let (ok, _, err) = mmrl(&["train", file.to_str().unwrap(), "--steps", "600", "--out", out.to_str().unwrap()]);
    assert!(!ok);
    assert!(err.contains("loss `losses/") && err.contains("at step 2"), "{err}");
}

#[test]
fn train_and_eval_round_trip_through_the_run_directory() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let (ok, stdout, err) = mmrl(&["train", "examples/pendulum-tiny.toml", "--steps", "300", "--out", out]);
    assert!(ok, "{err}");
    assert!(stdout.contains("final eval return"), "{stdout}");
    let run = dir.path().join("pendulum-tiny/base/default/seed-0");
    let trace = dir.path().join("trace.csv");
    let (ok, stdout, err) =
        mmrl(&["eval", run.to_str().unwrap(), "--episodes", "2", "--trace", trace.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(stdout.contains("over 2 episodes"), "{stdout}");
    // --trace: a header, then one row per step of both episodes, numbered within each.
    let text = std::fs::read_to_string(&trace).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert!(rows[0].starts_with("episode,step,reward,terminated,truncated"), "{}", rows[0]);
    assert!(rows[0].ends_with(",critic_q,critic_q_global"), "the GVE critic's view comes last: {}", rows[0]);
    assert!(rows[1].starts_with("0,1,") && rows.last().unwrap().starts_with("1,"), "{text}");
    let first_of_second = rows.iter().position(|r| r.starts_with("1,")).unwrap();
    assert!(rows[first_of_second].starts_with("1,1,") && first_of_second > 2, "{text}");
    let (ok, _, err) = mmrl(&["eval", run.to_str().unwrap(), "--condition", "Foggy"]);
    assert!(!ok && err.contains("`Foggy`"), "{err}");
    // --batch: episodes side by side; not with --trace / --gif, and bounded.
    let (ok, stdout, err) = mmrl(&["eval", run.to_str().unwrap(), "--episodes", "5", "--batch", "4"]);
    assert!(ok && stdout.contains("over 5 episodes (4 side by side"), "{stdout}{err}");
    let (ok, _, err) = mmrl(&["eval", run.to_str().unwrap(), "--batch", "2", "--trace", trace.to_str().unwrap()]);
    assert!(!ok && err.contains("--batch runs episodes side by side"), "{err}");
    let (ok, _, err) = mmrl(&["eval", run.to_str().unwrap(), "--batch", "0"]);
    assert!(!ok && err.contains("--batch must be 1..=256"), "{err}");
}

#[test]
fn render_writes_each_cameras_png_and_a_contact_sheet_and_names_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().display().to_string();
    let args = "render --env highway --size 32 --steps 3 --sheet --every-step --condition ClearNoon,WetNight --out";
    let mut args: Vec<&str> = args.split(' ').collect();
    args.push(&out);
    let (ok, stdout, err) = mmrl(&args);
    assert!(ok, "{err}");
    assert!(stdout.contains("contact sheet"), "{stdout}");
    for condition in ["ClearNoon", "WetNight"] {
        for step in 0..=3 {
            for camera in ["rgb", "events", "depth"] {
                let png = dir.path().join(format!("{condition}/step_{step:04}_{camera}.png"));
                let bytes = std::fs::read(&png).unwrap_or_else(|_| panic!("{} missing", png.display()));
                assert_eq!(&bytes[1..4], b"PNG");
            }
        }
    }
    assert!(std::fs::metadata(dir.path().join("sheet.png")).unwrap().len() > 1000);
    let (ok, _, err) = mmrl(&["render", "--env", "highway", "--condition", "Foggy", "--out", &out]);
    assert!(!ok && err.contains("unknown weather `Foggy`") && err.contains("DazzlingSunlight"), "{err}");
    assert_eq!(err.matches("unknown weather").count(), 1, "said once: {err}");
    let (ok, _, err) = mmrl(&["render", "--env", "nope", "--out", &out]);
    assert!(!ok && err.contains("`highway`") && err.contains("mmrl list"), "{err}");
}

#[test]
fn render_gif_holds_one_frame_per_step_with_the_cameras_side_by_side() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().display().to_string();
    let (ok, _, err) = mmrl(&["render", "--env", "highway", "--size", "32", "--steps", "4", "--gif", "--out", &out]);
    assert!(ok, "{err}");
    let bytes = std::fs::read(dir.path().join("ClearNoon/episode.gif")).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    // Logical screen: 3 cameras x 32 px wide, 32 px high (little-endian u16s).
    assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]), 96);
    assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 32);
    // One image descriptor (0x2C after a graphic control extension 0x21 0xF9) per step 0..=4.
    let frames = bytes.windows(3).filter(|w| w[0] == 0x21 && w[1] == 0xF9 && w[2] == 0x04).count();
    assert_eq!(frames, 5);
}

#[test]
fn eval_gif_records_the_trained_policys_episode_with_every_camera() {
    let dir = tempfile::tempdir().unwrap();
    let study = dir.path().join("gif.toml");
    std::fs::write(
        &study,
        "[study]\nname = \"gif\"\nseeds = 1\nsteps = 60\neval_every = 60\neval_episodes = 1\nfinal_eval_episodes = 1\n\
         [env]\nkind = \"highway\"\nepisode_length = 30\n\
         [[modality]]\nkind = \"rgb\"\nheight = 32\nwidth = 32\nstack = 1\n\
         [[modality]]\nkind = \"events\"\nheight = 32\nwidth = 32\nstack = 1\n\
         [encoder]\nkind = \"sac-ae\"\n[sac]\nbatch_size = 8\ninit_steps = 50\nreplay_capacity = 1000\n",
    )
    .unwrap();
    let out = dir.path().join("runs");
    let (ok, _, err) = mmrl(&["train", study.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    let run = out.join("gif/base/ClearNoon/seed-0");
    let gif_path = dir.path().join("agent.gif");
    let (ok, stdout, err) = mmrl(&[
        "eval",
        run.to_str().unwrap(),
        "--episodes",
        "1",
        "--gif",
        gif_path.to_str().unwrap(),
        "--gif-steps",
        "20",
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("21 frames"), "{stdout}");
    let mut decoder = gif::DecodeOptions::new();
    decoder.set_color_output(gif::ColorOutput::RGBA);
    let mut frames = decoder.read_info(std::fs::File::open(&gif_path).unwrap()).unwrap();
    // Two 32 px cameras side by side, enlarged 3x to 96 px, with an 11-row caption strip below.
    let (frames_width, frames_height) = (frames.width(), frames.height());
    assert_eq!((frames_width, frames_height), (192, 96 + mmrl::experiment::caption::CAPTION_HEIGHT as u16));
    let mut count = 0;
    while let Some(f) = frames.read_next_frame().unwrap() {
        // The caption (black text on white) is drawn on every frame.
        assert_eq!((f.width, f.height), (frames_width, frames_height), "whole frames");
        let caption_dark = f.buffer.chunks(4).skip(192 * 96).filter(|p| p[0] < 64).count();
        assert!(caption_dark > 20, "frame {count} has no caption");
        count += 1;
    }
    // The reset frame, then one per step, cut at --gif-steps (the episode is 30 steps).
    assert_eq!(count, 21);
    // A run with no camera has nothing to record.
    let (ok, _, err) =
        mmrl(&["train", "examples/pendulum-tiny.toml", "--steps", "250", "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    let pendulum = out.join("pendulum-tiny/base/default/seed-0");
    let (ok, _, err) = mmrl(&["eval", pendulum.to_str().unwrap(), "--gif", gif_path.to_str().unwrap()]);
    assert!(!ok && err.contains("no camera"), "{err}");
}
