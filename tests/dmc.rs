//! The `dmc` env. Without the `mujoco` feature: the config validates and building says how to
//! enable the physics. With it (CI builds it after scripts/setup-mujoco.sh): reset determinism,
//! the rewards on real physics states, exact floor depth from the real camera, and a tiny
//! training run per task.

use mmrl::config::parse_study;
use mmrl::plugin::{EnvConfig, FrameShape, FrameStorage, ModalitySpec};
use mmrl::plugins::env::dmc::{DmcConfig, Task};
use std::path::Path;

fn image(kind: &str, channels: usize, side: usize) -> ModalitySpec {
    ModalitySpec {
        name: kind.into(),
        kind: kind.into(),
        frame: FrameShape::Image { channels, height: side, width: side },
        stack: 1,
        storage: if kind == "rgb" { FrameStorage::U8 } else { FrameStorage::U16 },
        options: Default::default(),
    }
}

fn cameras(side: usize) -> Vec<ModalitySpec> {
    vec![image("rgb", 3, side), image("depth", 1, side)]
}

#[test]
fn bad_dmc_configs_are_refused_with_the_field_and_the_allowed_values() {
    let cfg = DmcConfig::new(Task::CheetahRun);
    let events = image("events", 5, 32);
    let err = cfg.validate(&[events]).unwrap_err().to_string();
    assert!(err.contains("rgb, depth and state") && err.contains("events"), "{err}");
    let err = cfg.validate(&[image("rgb", 3, 32), image("depth", 1, 16)]).unwrap_err().to_string();
    assert!(err.contains("share one render"), "{err}");
    let err = cfg.build(&cameras(16), "humanoid-run").err().unwrap().to_string();
    assert!(err.contains("cheetah-run, walker-walk"), "{err}");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/dmc-tiny.toml")).unwrap();
    let bad = text.replace("kind = \"dmc\"", "kind = \"dmc\"\ntask = \"hopper-hop\"");
    let err = parse_study(Path::new("dmc.toml"), &bad).unwrap_err().to_string();
    assert!(err.contains("hopper-hop") && err.contains("cheetah-run"), "{err}");
    let state = ModalitySpec { frame: FrameShape::Vector { dim: 5 }, ..image("state", 1, 1) };
    let err = cfg.validate(std::slice::from_ref(&state)).unwrap_err().to_string();
    assert!(err.contains("17 values"), "{err}");
    // A study of both tasks cannot share one state vector length.
    let open = ModalitySpec { frame: FrameShape::Vector { dim: 0 }, ..state.clone() };
    let err = cfg.build(&[open], "walker-walk").err().unwrap().to_string();
    assert!(err.contains("24 values") && err.contains("task = \"walker-walk\""), "{err}");
    let sized = ModalitySpec { frame: FrameShape::Vector { dim: 17 }, ..state };
    let err = cfg.build(&[sized], "walker-walk").err().unwrap().to_string();
    assert!(err.contains("24 values"), "{err}");
}

#[cfg(not(feature = "mujoco"))]
#[test]
fn without_the_feature_building_says_how_to_enable_it() {
    let err = DmcConfig::new(Task::WalkerWalk).build(&cameras(16), "walker-walk").err().unwrap().to_string();
    assert!(err.contains("--features mujoco") && err.contains("setup-mujoco.sh"), "{err}");
}

#[cfg(feature = "mujoco")]
mod with_mujoco {
    use super::*;
    use mmrl::experiment::{TrainOptions, train};
    use mmrl::plugin::Env;
    use mmrl::plugins::env::dmc::env::Dmc;
    use mmrl::plugins::env::dmc::raycast::{Frame, render};
    use mmrl::plugins::env::dmc::task::{cheetah_run_reward, walker_walk_reward};

    fn env(task: Task, repeat: usize, modalities: &[ModalitySpec]) -> Dmc {
        let cfg = DmcConfig { action_repeat: Some(repeat), ..DmcConfig::new(task) };
        cfg.validate(modalities).unwrap();
        Dmc::new(&cfg, modalities).unwrap_or_else(|e| panic!("{e}"))
    }

    fn state() -> ModalitySpec {
        ModalitySpec { frame: FrameShape::Vector { dim: 0 }, storage: FrameStorage::F32, ..image("state", 1, 1) }
    }

    fn actions(n: usize, dim: usize) -> Vec<Vec<f32>> {
        (0..n).map(|i| (0..dim).map(|k| ((i * 7 + k * 3) % 11) as f32 / 5.0 - 1.0).collect()).collect()
    }

    #[test]
    fn reset_and_steps_are_deterministic_by_seed() {
        for task in [Task::CheetahRun, Task::WalkerWalk] {
            let mut specs = cameras(24);
            specs.push(state());
            let spec_dims = DmcConfig::new(task).spec(&specs).modalities;
            let mut a = env(task, 2, &spec_dims);
            let mut b = env(task, 2, &spec_dims);
            let (oa, ob) = (a.reset(11), b.reset(11));
            assert_eq!(oa, ob, "{task:?}: same seed, same first observation");
            assert_eq!(oa.frames[2].len(), task.state_dim());
            let oc = b.reset(12);
            assert_ne!(oa.frames[2], oc.frames[2], "{task:?}: another seed, another initial pose");
            b.reset(11);
            for act in actions(20, 6) {
                let (ta, tb) = (a.step(&act), b.step(&act));
                assert_eq!(ta, tb, "{task:?}: same actions, same transitions");
            }
        }
    }

    #[test]
    fn cheetah_reward_is_clipped_forward_speed_on_physics_states() {
        let mut e = env(Task::CheetahRun, 1, &cameras(8));
        e.reset(3);
        let mut moving = 0;
        for act in actions(300, 6) {
            let t = e.step(&act);
            let speed = e.physics().reward_inputs().forward_velocity;
            assert_eq!(f64::from(t.reward), f64::from(cheetah_run_reward(speed) as f32));
            assert!((f64::from(t.reward) - (speed / 10.0).clamp(0.0, 1.0)).abs() < 1e-6);
            moving += usize::from(speed.abs() > 0.05);
        }
        assert!(moving > 100, "the cheetah moves under these actions ({moving} steps)");
    }

    #[test]
    fn walker_reward_follows_the_formula_on_physics_states_and_repeats_sum() {
        let mut one = env(Task::WalkerWalk, 1, &cameras(8));
        let mut two = env(Task::WalkerWalk, 2, &cameras(8));
        one.reset(5);
        two.reset(5);
        for act in actions(50, 6) {
            let r1 = one.step(&act).reward;
            let s = one.physics().reward_inputs();
            let expected = walker_walk_reward(s.torso_height, s.torso_zz, s.forward_velocity);
            assert!((f64::from(r1) - expected).abs() < 1e-6);
            let r1b = one.step(&act).reward;
            let r2 = two.step(&act).reward;
            assert!((r2 - (r1 + r1b)).abs() < 1e-5, "action repeat 2 sums the two control steps");
        }
    }

    #[test]
    fn an_episode_is_a_thousand_control_steps_ended_by_truncation() {
        let mut e = env(Task::CheetahRun, 4, &cameras(8));
        e.reset(0);
        let mut steps = 0;
        loop {
            let t = e.step(&[0.0; 6]);
            steps += 1;
            assert!(!t.terminated);
            if t.truncated {
                break;
            }
        }
        assert_eq!(steps, 250);
        assert!((e.physics().time() - 10.0).abs() < 1e-9, "10 s of cheetah time");
    }

    #[test]
    fn floor_depth_equals_the_analytic_ray_plane_distance() {
        for task in [Task::CheetahRun, Task::WalkerWalk] {
            let mut e = env(task, 1, &cameras(48));
            e.reset(1);
            for act in actions(10, 6) {
                e.step(&act);
            }
            let full = e.frame().clone();
            let scene = e.physics().scene();
            // The floor alone, from the same camera: every pixel is either the floor at the
            // analytic distance or the far plane.
            let mut floor_only = scene.clone();
            floor_only.geoms.retain(|g| g.checker);
            assert_eq!(floor_only.geoms.len(), 1, "{task:?} has one textured floor plane");
            let plane = floor_only.geoms[0];
            let mut frame = Frame::default();
            render(&floor_only, 48, 48, &mut frame);
            let (cam, fwd) = (scene.camera.pos, scene.camera.forward());
            let (mut on_floor, mut occluded) = (0, 0);
            for row in 0..48 {
                for col in 0..48 {
                    let dir = scene.camera.ray(row, col, 48, 48);
                    let p = row * 48 + col;
                    let t = -(cam[2] - plane.pos[2]) / dir[2];
                    let hit = [cam[0] + t * dir[0], cam[1] + t * dir[1]];
                    let Shape::Plane { half_x, half_y } = plane.shape else { unreachable!() };
                    let inside =
                        t > 0.0 && (hit[0] - plane.pos[0]).abs() <= half_x && (hit[1] - plane.pos[1]).abs() <= half_y;
                    let z = t * (dir[0] * fwd[0] + dir[1] * fwd[1] + dir[2] * fwd[2]);
                    if inside && z < scene.far {
                        assert!((frame.depth[p] - z).abs() < 1e-3 * z.max(1.0), "{task:?} ({row},{col})");
                        on_floor += 1;
                        // With the bodies: the floor or something nearer.
                        assert!(full.depth[p] <= z + 1e-3 * z.max(1.0));
                        occluded += usize::from(full.depth[p] < z - 1e-3);
                    } else {
                        assert_eq!(frame.depth[p], scene.far, "{task:?} ({row},{col}) sees past the floor");
                    }
                }
            }
            assert!(on_floor > 48 * 48 / 10, "{task:?}: the floor fills the lower image ({on_floor} px)");
            assert!(occluded > 0, "{task:?}: the body hides some floor");
        }
    }
    use mmrl::plugins::env::dmc::geometry::Shape;

    #[test]
    fn mmrl_render_draws_both_tasks() {
        let dir = tempfile::tempdir().unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_mmrl"))
            .args(["render", "--env", "dmc", "--sheet", "--steps", "3", "--size", "32", "--out"])
            .arg(dir.path())
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        for task in ["cheetah-run", "walker-walk"] {
            for cam in ["rgb", "depth"] {
                let png = dir.path().join(task).join(format!("step_0003_{cam}.png"));
                assert!(png.is_file(), "{}", png.display());
            }
        }
        assert!(dir.path().join("sheet.png").is_file());
    }

    #[test]
    fn a_tiny_training_run_per_task() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/examples/dmc-tiny.toml")).unwrap();
        let text = text
            .replace("height = 32", "height = 16")
            .replace("width = 32", "width = 16")
            .replace("steps = 400", "steps = 60")
            .replace("init_steps = 200", "init_steps = 30")
            .replace("batch_size = 32", "batch_size = 8")
            .replace("eval_every = 200", "eval_every = 60");
        let study = parse_study(Path::new("dmc-tiny.toml"), &text).unwrap_or_else(|e| panic!("{e}"));
        let dir = tempfile::tempdir().unwrap();
        let opts = TrainOptions::quiet(dir.path());
        for task in ["cheetah-run", "walker-walk"] {
            let summary = train(&study, &study.variants[0], task, 0, &opts).unwrap_or_else(|e| panic!("{task}: {e}"));
            assert_eq!(
                summary.updates,
                study.variants[0].config.sac.updates_by(60),
                "{task}: the burst, then one per step"
            );
            let r = summary.final_eval.mean_return;
            assert!(r.is_finite() && r >= 0.0, "{task}: rewards are in [0, 1] per control step, got {r}");
            assert!(summary.dir.join("checkpoint/params.safetensors").is_file());
        }
    }
}
