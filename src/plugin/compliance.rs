//! The compliance suite: what every registered plugin must do, checked from its example TOML.
//!
//! `tests/compliance.rs` runs [`check`] over the whole registry, so adding a plugin adds it to
//! the suite. Out-of-tree plugin crates can call [`check`] on their own [`PluginInfo`]s.

use super::registry::{PluginInfo, PluginKind, plugins_of};
use super::{
    BuildContext, EncodedSpec, EncoderConfig, EnvConfig, FrameShape, FrameStorage, FusionConfig, ModalityConfig,
    ModalitySpec, ValueConfig, ValueInput, ValueSpec,
};
use crate::engine::Trainable;
use burn::tensor::{Device, Distribution, Gradients, Tensor};

/// The modalities encoders are tried on: an RGB-like image stack and a state vector.
pub fn test_modalities() -> Vec<ModalitySpec> {
    vec![
        ModalitySpec {
            name: "camera".into(),
            kind: "rgb".into(),
            frame: FrameShape::Image { channels: 3, height: 64, width: 64 },
            stack: 3,
            storage: FrameStorage::U8,
            options: Default::default(),
        },
        ModalitySpec {
            name: "state".into(),
            kind: "state".into(),
            frame: FrameShape::Vector { dim: 5 },
            stack: 1,
            storage: FrameStorage::F32,
            options: Default::default(),
        },
    ]
}

/// Encoded inputs for fusion checks: `count` modalities with distinct names, 32 x 6 x 6 maps.
pub fn test_encoded(count: usize) -> Vec<EncodedSpec> {
    (0..count).map(|i| EncodedSpec { name: format!("m{i}"), map: [32, 6, 6], latent: 50 }).collect()
}

fn finite(t: &Tensor<2>) -> bool {
    t.clone().into_data().try_to_vec::<f32>().expect("f32").iter().all(|v| v.is_finite())
}

fn parse<T: ?Sized>(info: &PluginInfo) -> Result<Box<T>, String>
where
    Box<T>: serde::de::DeserializeOwned,
{
    toml::from_str::<Box<T>>(info.example).map_err(|e| format!("example does not parse: {e}"))
}

fn expect_all_grads(net: &dyn Trainable, grads: &Gradients) -> Result<(), String> {
    let missing = net.params_without_grad("", grads);
    if missing.is_empty() { Ok(()) } else { Err(format!("parameters without gradient: {missing:?}")) }
}

/// A count a plugin gives (`parameter_count`) must be what it builds: the memory estimate relies
/// on it. `None` (no count) passes; the estimate then names the plugin as left out.
fn count_matches(what: &str, counted: Option<u64>, built: &[&dyn Trainable]) -> Result<(), String> {
    let Some(counted) = counted else { return Ok(()) };
    let built: u64 = built.iter().flat_map(|n| n.named_params("")).map(|p| p.values.len() as u64).sum();
    if counted == built {
        Ok(())
    } else {
        Err(format!("{what}: parameter_count says {counted} parameters, the built network has {built}"))
    }
}

fn random(dims: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::random(dims, Distribution::Normal(0.0, 1.0), device)
}

/// Check one plugin: its example parses into its kind's config with a matching typetag name,
/// validates, builds, and (for tensor plugins) runs forward and backward with the documented
/// shapes, finite outputs and a gradient for every parameter; a `parameter_count` it gives equals
/// what it builds.
pub fn check(info: &PluginInfo) -> Result<(), String> {
    let ctx = BuildContext::cpu(0);
    let device = ctx.device.clone();
    let batch = 4;
    match info.kind {
        PluginKind::Modality => {
            let cfg = parse::<dyn ModalityConfig>(info)?;
            name_matches(info, cfg.typetag_name())?;
            cfg.validate().map_err(|e| e.to_string())?;
            let mut spec = cfg.spec();
            if spec.frame == (FrameShape::Vector { dim: 0 }) {
                spec.frame = FrameShape::Vector { dim: 4 }; // what an env would resolve
            }
            let m = cfg.build(&spec);
            let [c, h, w] = m.spec().observation_shape();
            let raw = Tensor::<4>::random([batch, c, h, w], Distribution::Uniform(0.0, 255.0), &device);
            let out = m.preprocess(raw);
            if out.dims() != [batch, c, h, w] {
                return Err(format!("preprocess changed the shape to {:?}", out.dims()));
            }
            if !out.into_data().try_to_vec::<f32>().unwrap().iter().all(|v| v.is_finite()) {
                return Err("preprocess gave non-finite values".into());
            }
        }
        PluginKind::Env => {
            let cfg = parse::<dyn EnvConfig>(info)?;
            name_matches(info, cfg.typetag_name())?;
            let accepted: Vec<ModalitySpec> = plugins_of(PluginKind::Modality)
                .into_iter()
                .filter_map(|m| parse::<dyn ModalityConfig>(m).ok())
                .map(|m| m.spec())
                .filter(|s| cfg.validate(std::slice::from_ref(s)).is_ok())
                .collect();
            let Some(first) = accepted.first() else {
                return Err("accepts none of the registered modality examples".into());
            };
            let mods = vec![first.clone()];
            let spec = cfg.spec(&mods);
            let frame_len = spec.modalities[0].frame_len();
            if !spec.conditions.contains(&cfg.default_condition()) {
                return Err("default condition is not among its conditions".into());
            }
            if let Some(why) = cfg.unavailable() {
                // Compiled out: building must fail, saying why, for every condition.
                for condition in cfg.conditions() {
                    match cfg.build(&mods, &condition) {
                        Ok(_) => return Err(format!("says it is unavailable ({why}) but builds")),
                        Err(e) if e.to_string().contains(&why) => {}
                        Err(e) => return Err(format!("unavailable, but the build error does not say why: {e}")),
                    }
                }
                return Ok(());
            }
            for condition in cfg.conditions() {
                let mut env = cfg.build(&mods, &condition).map_err(|e| e.to_string())?;
                let obs = env.reset(1);
                if obs.frames.len() != 1 || obs.frames[0].len() != frame_len {
                    return Err(format!("reset frame has the wrong size under {condition}"));
                }
                let zero = vec![0.0; spec.action.dim()];
                for _ in 0..3 {
                    let t = env.step(&zero);
                    if !t.reward.is_finite() || t.observation.frames[0].len() != frame_len {
                        return Err(format!("step gave a bad reward or frame under {condition}"));
                    }
                }
            }
        }
        PluginKind::Encoder => {
            let cfg = parse::<dyn EncoderConfig>(info)?;
            name_matches(info, cfg.typetag_name())?;
            let mut used = 0;
            for m in test_modalities() {
                let Ok(enc_spec) = cfg.encoded(&m) else { continue };
                used += 1;
                let enc = cfg.build(&m, &ctx).map_err(|e| e.to_string())?;
                let head = cfg.build_projection(&m, &ctx).map_err(|e| e.to_string())?;
                count_matches(&format!("`{}` encoder", m.name), cfg.parameter_count(&m), &[enc.as_ref()])?;
                count_matches(
                    &format!("`{}` projection", m.name),
                    cfg.projection_parameter_count(&m),
                    &[head.as_ref()],
                )?;
                let [c, h, w] = m.observation_shape();
                let obs = Tensor::<4>::random([batch, c, h, w], Distribution::Uniform(0.0, 1.0), &device);
                let map = enc.features(obs);
                let [mc, mh, mw] = enc_spec.map;
                if map.dims() != [batch, mc, mh, mw] {
                    return Err(format!("map {:?}, spec says {:?}", map.dims(), enc_spec.map));
                }
                let z = enc.project(map.clone());
                let za = head.project(map);
                for t in [&z, &za] {
                    if t.dims() != [batch, enc_spec.latent] || !finite(t) {
                        return Err(format!("latent {:?} (or non-finite)", t.dims()));
                    }
                }
                let grads = (z.sum() + za.sum()).backward();
                expect_all_grads(enc.as_ref(), &grads)?;
                expect_all_grads(head.as_ref(), &grads)?;
            }
            if used == 0 {
                return Err("accepts none of the test modalities".into());
            }
        }
        PluginKind::Fusion => {
            let cfg = parse::<dyn FusionConfig>(info)?;
            name_matches(info, cfg.typetag_name())?;
            for count in 1..=3 {
                let specs = test_encoded(count);
                let dim = cfg.output_dim(&specs).map_err(|e| format!("{count} modalities: {e}"))?;
                let fusion = cfg.build(&specs, &ctx).map_err(|e| e.to_string())?;
                count_matches(&format!("{count} modalities"), cfg.parameter_count(&specs), &[fusion.as_ref()])?;
                let maps: Vec<Tensor<4>> = specs
                    .iter()
                    .map(|s| {
                        Tensor::random([batch, s.map[0], s.map[1], s.map[2]], Distribution::Normal(0.0, 1.0), &device)
                            .require_grad()
                    })
                    .collect();
                let latents: Vec<Tensor<2>> =
                    specs.iter().map(|s| random([batch, s.latent], &device).require_grad()).collect();
                let g = fusion.fuse(&maps, &latents);
                if g.dims() != [batch, dim] || !finite(&g) {
                    return Err(format!("f^g {:?}, expected [{batch}, {dim}] finite", g.dims()));
                }
                let grads = g.powi_scalar(2).sum().backward();
                expect_all_grads(fusion.as_ref(), &grads)?;
            }
        }
        PluginKind::Value => {
            let cfg = parse::<dyn ValueConfig>(info)?;
            name_matches(info, cfg.typetag_name())?;
            for count in 1..=3 {
                let spec = ValueSpec {
                    global: 50 * count,
                    locals: (0..count).map(|i| (format!("m{i}"), 50)).collect(),
                    action: 2,
                };
                cfg.validate(&spec).map_err(|e| format!("{count} modalities: {e}"))?;
                let value = cfg.build(&spec, &ctx).map_err(|e| e.to_string())?;
                count_matches(&format!("{count} modalities"), cfg.parameter_count(&spec), &[value.as_ref()])?;
                let input = ValueInput {
                    global: random([batch, spec.global], &device),
                    locals: (0..count).map(|_| random([batch, 50], &device)).collect(),
                    action: random([batch, 2], &device).clamp(-1.0, 1.0),
                };
                let out = value.estimate(&input);
                for q in [&out.q1, &out.q2] {
                    if q.dims() != [batch, 1] || !finite(q) {
                        return Err(format!("Q {:?}, expected [{batch}, 1] finite", q.dims()));
                    }
                }
                let target = random([batch, 1], &device);
                let loss = (out.q1 - target.clone()).powi_scalar(2).mean() + (out.q2 - target).powi_scalar(2).mean();
                let grads = loss.backward();
                expect_all_grads(value.as_ref(), &grads)?;
            }
        }
    }
    Ok(())
}

fn name_matches(info: &PluginInfo, typetag: &str) -> Result<(), String> {
    if typetag == info.name {
        Ok(())
    } else {
        Err(format!("registered as `{}` but its typetag name is `{typetag}`", info.name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::{MlpConfig, Net};

    #[test]
    fn a_parameter_count_that_differs_from_the_build_fails() {
        let ctx = BuildContext::cpu(0);
        let net = Net::new(MlpConfig::new(3, &[4], 1).init(&mut ctx.rng.fork("m"), &ctx.device), ctx.adam);
        let n = super::super::parameters::mlp(3, &[4], 1);
        assert_eq!(n, 21);
        assert!(count_matches("m", Some(n), &[&net]).is_ok());
        assert!(count_matches("m", None, &[&net]).is_ok(), "no count: left to the estimate to name");
        let err = count_matches("m", Some(n + 1), &[&net]).unwrap_err();
        assert!(err.contains("says 22 parameters, the built network has 21"), "{err}");
    }
}
