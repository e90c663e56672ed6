//! The MuJoCo side of a DMControl task (feature `mujoco`): loads dm_control's model, resets it the
//! way the suite does, steps it with dm_control's legacy stepping (so positions, velocities and
//! sensors are current after every control step) and reads what the rewards, observations and
//! the ray caster need.

use super::geometry::{Geom, Shape};
use super::raycast::{Camera, Scene, SpotLight};
use super::task::{RewardInputs, Task};
use mmrl_env::InvalidConfig;
use mujoco_rs::prelude::*;
use rand::Rng;
use std::path::Path;
use std::sync::{Arc, Once};

/// A loaded task model and its state.
pub struct Physics {
    model: Arc<MjModel>,
    data: MjData<Arc<MjModel>>,
    task: Task,
    torso: usize,
    /// First value of the `torso_subtreelinvel` sensor in `sensordata`.
    velocity_sensor: usize,
    camera: usize,
}

static QUIET: Once = Once::new();

fn f(v: f64) -> f32 {
    v as f32
}

impl Physics {
    /// Load `task`'s model from `suite_dir` (the directory holding `cheetah.xml`, `walker.xml`
    /// and `common/`), rendering from camera `camera`.
    pub fn load(suite_dir: &Path, task: Task, camera: usize) -> Result<Self, InvalidConfig> {
        // MuJoCo's own console messages (a deprecation warning about cheetah's `settotalmass`)
        // go to the `log` crate instead of stdout.
        // SAFETY: called once, before this process uses MuJoCo from any thread.
        QUIET.call_once(|| unsafe { install_logging_hook() });
        let path = suite_dir.join(task.model_file());
        let model = MjModel::from_xml(&path)
            .map_err(|e| InvalidConfig::new("model_dir", format!("MuJoCo cannot load {}: {e}", path.display())))?;
        let model = Arc::new(model);
        let timestep = model.ffi().opt.timestep;
        if (timestep - task.physics_timestep()).abs() > 1e-12 {
            return Err(InvalidConfig::new(
                "model_dir",
                format!(
                    "{} has timestep {timestep}, {} expects {}; is it dm_control's model?",
                    path.display(),
                    task.name(),
                    task.physics_timestep()
                ),
            ));
        }
        let ncam = model.ffi().ncam as usize;
        if camera >= ncam {
            return Err(InvalidConfig::new(
                "camera",
                format!("{} has cameras 0..{ncam}, got {camera}", path.display()),
            ));
        }
        let missing = |what: &str| InvalidConfig::new("model_dir", format!("{} has no {what}", path.display()));
        let torso = model.name_to_id(MjtObjBase::mjOBJ_BODY, "torso").ok_or_else(|| missing("body `torso`"))?;
        let sensor = model
            .name_to_id(MjtObjBase::mjOBJ_SENSOR, "torso_subtreelinvel")
            .ok_or_else(|| missing("sensor `torso_subtreelinvel`"))?;
        let velocity_sensor = model.sensor_adr()[sensor] as usize;
        for (g, ty) in model.geom_type().iter().enumerate() {
            if !matches!(
                ty,
                MjtGeomBase::mjGEOM_PLANE
                    | MjtGeomBase::mjGEOM_SPHERE
                    | MjtGeomBase::mjGEOM_CAPSULE
                    | MjtGeomBase::mjGEOM_BOX
            ) {
                return Err(InvalidConfig::new(
                    "model_dir",
                    format!(
                        "geom {g} of {} is {ty:?}; the ray caster draws planes, spheres, capsules and boxes",
                        path.display()
                    ),
                ));
            }
        }
        let data = MjData::new(model.clone());
        Ok(Self { model, data, task, torso, velocity_sensor, camera })
    }

    /// The suite's episode initialisation with randomness from `rng`: cheetah draws each limited
    /// joint uniformly in its range, then settles 200 physics steps and resets the clock; walker
    /// draws limited joints in range and unlimited hinges in [-pi, pi).
    pub fn reset(&mut self, rng: &mut impl Rng) {
        self.data.reset();
        let njnt = self.model.ffi().njnt as usize;
        let limited = self.model.jnt_limited().to_vec();
        let range = self.model.jnt_range().to_vec();
        let kinds = self.model.jnt_type().to_vec();
        let adr = self.model.jnt_qposadr().to_vec();
        for j in 0..njnt {
            let q = adr[j] as usize;
            let single_dof = matches!(kinds[j], MjtJoint::mjJNT_HINGE | MjtJoint::mjJNT_SLIDE);
            if limited[j] && single_dof {
                self.data.qpos_mut()[q] = rng.gen_range(range[j][0]..range[j][1]);
            } else if self.task == Task::WalkerWalk && !limited[j] && kinds[j] == MjtJoint::mjJNT_HINGE {
                self.data.qpos_mut()[q] = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
            }
        }
        self.data.forward();
        if self.task == Task::CheetahRun {
            self.physics_steps(200);
            // SAFETY: writing a plain number field of mjData owned by this struct.
            unsafe {
                self.data.ffi_mut().time = 0.0;
            }
        }
        self.data.forward();
    }

    /// dm_control's legacy `Physics.step(n)`: `mj_step2`, `n - 1` full steps, then `mj_step1`, so
    /// that kinematics and position / velocity sensors describe the new state.
    fn physics_steps(&mut self, n: usize) {
        self.data.step2();
        for _ in 1..n {
            self.data.step();
        }
        self.data.step1();
    }

    /// One control step of `action` (clipped to [-1, 1]).
    pub fn control_step(&mut self, action: &[f32]) {
        for (c, &a) in self.data.ctrl_mut().iter_mut().zip(action) {
            *c = f64::from(a.clamp(-1.0, 1.0));
        }
        self.physics_steps(self.task.physics_steps_per_control_step());
    }

    /// Whether positions and velocities are finite.
    pub fn is_finite(&self) -> bool {
        self.data.qpos().iter().chain(self.data.qvel()).all(|v| v.is_finite())
    }

    /// Number of actuators.
    pub fn action_dim(&self) -> usize {
        self.model.ffi().nu as usize
    }

    /// What the reward reads.
    pub fn reward_inputs(&self) -> RewardInputs {
        let xmat = self.data.xmat()[self.torso];
        RewardInputs {
            forward_velocity: self.data.sensordata()[self.velocity_sensor],
            torso_height: self.data.xpos()[self.torso][2],
            torso_zz: xmat[8],
        }
    }

    /// The task's reward for the current state.
    pub fn task_reward(&self) -> f64 {
        self.task.reward(&self.reward_inputs())
    }

    /// dm_control's proprioceptive observation, flattened in its order: cheetah
    /// `position = qpos[1:]`, `velocity = qvel` (17); walker `orientations = xmat[1:, (xx, xz)]`,
    /// `height`, `velocity = qvel` (24).
    pub fn state(&self) -> Vec<f32> {
        let mut out = Vec::new();
        match self.task {
            Task::CheetahRun => out.extend(self.data.qpos()[1..].iter().map(|&v| f(v))),
            Task::WalkerWalk => {
                for m in &self.data.xmat()[1..] {
                    out.extend([f(m[0]), f(m[2])]);
                }
                out.push(f(self.data.xpos()[self.torso][2]));
            }
        }
        out.extend(self.data.qvel().iter().map(|&v| f(v)));
        out
    }

    /// The scene at the current state, seen from the configured camera.
    pub fn scene(&self) -> Scene {
        let m = &self.model;
        let sizes = m.geom_size();
        let mats = m.geom_matid();
        let mat_rgba = m.mat_rgba();
        let geom_rgba = m.geom_rgba();
        let mat_texid = m.mat_texid();
        let mut geoms = Vec::with_capacity(sizes.len());
        for (g, ty) in m.geom_type().iter().enumerate() {
            let s = sizes[g];
            let shape = match ty {
                MjtGeomBase::mjGEOM_PLANE => Shape::Plane { half_x: f(s[0]), half_y: f(s[1]) },
                MjtGeomBase::mjGEOM_SPHERE => Shape::Sphere { radius: f(s[0]) },
                MjtGeomBase::mjGEOM_CAPSULE => Shape::Capsule { radius: f(s[0]), half_length: f(s[1]) },
                _ => Shape::Box { half: [f(s[0]), f(s[1]), f(s[2])] },
            };
            let (rgba, textured) = match usize::try_from(mats[g]) {
                Ok(mat) => (mat_rgba[mat], mat_texid[mat].iter().any(|&t| t >= 0)),
                Err(_) => (geom_rgba[g], false),
            };
            let pos = self.data.geom_xpos()[g];
            let rot = self.data.geom_xmat()[g];
            geoms.push(Geom {
                shape,
                pos: [f(pos[0]), f(pos[1]), f(pos[2])],
                rot: rot.map(f),
                rgb: [rgba[0], rgba[1], rgba[2]],
                checker: textured && matches!(shape, Shape::Plane { .. }),
            });
        }
        let lights = self
            .data
            .light_xpos()
            .iter()
            .zip(self.data.light_xdir())
            .map(|(p, d)| SpotLight { pos: p.map(f), dir: d.map(f) })
            .collect();
        let cam_pos = self.data.cam_xpos()[self.camera];
        let camera = Camera {
            pos: cam_pos.map(f),
            rot: self.data.cam_xmat()[self.camera].map(f),
            fovy_degrees: f(m.cam_fovy()[self.camera]),
        };
        Scene { geoms, camera, lights, far: f(50.0 * m.ffi().stat.extent) }
    }

    /// Simulated time since the episode began, s.
    pub fn time(&self) -> f64 {
        self.data.ffi().time
    }
}
