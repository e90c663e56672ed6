//! The agent: per-modality encoders (conv trunks shared by actor and critic, each with its own
//! projection head), feature fusion, value estimator, policy, temperature, auxiliary models, and
//! the target copies; [`Agent::update`] is one SAC update in the order of the algorithm.

mod critic_view;
mod update;

use super::actor::{LogAlpha, PolicyHead};
use super::aux::AuxModel;
use crate::config::{ResolvedVariant, SacConfig, UpdateSchedule, ValueMixerTau};
use crate::engine::device::cpu;
use crate::engine::kernel_choice::{burn_ops_forced, with_itemwise_convs};
use crate::engine::{CheckpointError, InitRng, NamedTensor, Net, OptimizerSlot, Trainable};
use crate::plugin::{
    ActionSpec, BuildContext, Encoder, Fusion, InvalidConfig, Modality, ModalitySpec, Projection, ValueEstimator,
    ValueRole,
};
use crate::replay::FrameStacker;
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::{BTreeMap, HashMap};

/// The name suffix of an encoder-optimiser state in [`Agent::optimizer_states`].
pub const ENCODER_OPTIMIZER_SUFFIX: &str = "#encoder-optimizer";

/// What one update measured (means over the batch), by CleanRL-style metric name.
pub type UpdateMetrics = BTreeMap<String, f64>;

/// A batch's TD target and its parts (from [`Agent::td_terms`], for tests and diagnostics), each
/// `[B]`: `target = reward + discount * not_terminated * (next_min_q - alpha * next_log_prob)`
/// under the standard target.
#[derive(Clone, Debug)]
pub struct TdTerms {
    /// y.
    pub target: Vec<f32>,
    /// min over the target twins of Q'(s', a'); `None` under `mixed-targets`.
    pub next_min_q: Option<Vec<f32>>,
    /// log pi(a' | s') of the sampled next action.
    pub next_log_prob: Vec<f32>,
    /// The temperature alpha used.
    pub alpha: f64,
}

/// The exact state of a ChaCha8 generator.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RngState {
    seed: [u8; 32],
    stream: u64,
    word_pos: u128,
}

impl RngState {
    /// Capture `rng`.
    pub fn of(rng: &ChaCha8Rng) -> Self {
        Self { seed: rng.get_seed(), stream: rng.get_stream(), word_pos: rng.get_word_pos() }
    }

    /// A generator in exactly the captured state.
    pub fn restore(&self) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::from_seed(self.seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(self.word_pos);
        rng
    }
}

/// The agent's non-parameter state.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct AgentState {
    /// Updates done.
    pub updates: u64,
    /// The policy-noise generator.
    pub noise: RngState,
}

/// The SAC agent of one run.
pub struct Agent {
    cfg: SacConfig,
    action: ActionSpec,
    device: Device,
    specs: Vec<ModalitySpec>,
    modalities: Vec<Box<dyn Modality>>,
    encoders: Vec<Box<dyn Encoder>>,
    target_encoders: Vec<Box<dyn Encoder>>,
    fusion: Box<dyn Fusion>,
    target_fusion: Box<dyn Fusion>,
    value: Box<dyn ValueEstimator>,
    target_value: Box<dyn ValueEstimator>,
    /// The role of each value-estimator parameter, by its path inside the estimator.
    value_roles: HashMap<String, ValueRole>,
    actor_heads: Vec<Box<dyn Projection>>,
    actor_fusion: Box<dyn Fusion>,
    policy: Net<PolicyHead>,
    log_alpha: Net<LogAlpha>,
    aux_local: Vec<Net<AuxModel>>,
    aux_global: Option<Net<AuxModel>>,
    aux_reward: Option<Net<AuxModel>>,
    noise: ChaCha8Rng,
    updates: u64,
    /// Soft target updates done since this agent was built in this process (not saved).
    target_updates: u64,
    /// The actor's last input maps, kept only while tracing (tests).
    actor_trace: Option<Vec<Vec<f32>>>,
    trace_actor: bool,
}

fn scalar<const D: usize>(t: Tensor<D>) -> f64 {
    f64::from(t.into_data().try_to_vec::<f32>().expect("f32")[0])
}

impl Agent {
    /// Build every network of `variant` from `seed` on `device`.
    pub fn new(variant: &ResolvedVariant, seed: u64, device: &Device) -> Result<Self, InvalidConfig> {
        let cfg = variant.config.sac.clone();
        let root = BuildContext { device: device.clone(), rng: InitRng::new(seed), adam: cfg.adam };
        let specs = variant.env.modalities.clone();
        let modalities = variant.config.modality.iter().zip(&specs).map(|(m, s)| m.build(s)).collect();
        let mut encoders = Vec::new();
        let mut actor_heads = Vec::new();
        for (i, (m, e)) in specs.iter().zip(&variant.encoders).enumerate() {
            encoders.push(e.build(m, &root.fork(&format!("encoder.{i}")))?);
            if variant.config.fusion.reads_latents() {
                actor_heads.push(e.build_projection(m, &root.fork(&format!("actor.head.{i}")))?);
            }
        }
        let fusion = variant.config.fusion.build(&variant.encoded, &root.fork("fusion"))?;
        let actor_fusion = variant.config.fusion.build(&variant.encoded, &root.fork("actor.fusion"))?;
        let value = variant.config.value.build(&variant.value, &root.fork("value"))?;
        let action = variant.env.action.clone();
        let a = action.dim();
        let g = variant.global_dim;
        let policy = PolicyHead::new(
            g,
            &cfg.actor_hidden,
            a,
            (cfg.log_std_min, cfg.log_std_max),
            &mut root.rng.fork("actor.policy"),
            device,
        );
        let h = cfg.aux.hidden;
        let aux = |label: &str, input: usize, output: usize| {
            Net::new(AuxModel::new(input, h, output, cfg.aux.init, &mut root.rng.fork(label), device), cfg.adam)
        };
        let aux_local = if variant.runs_local_transitions() {
            variant
                .encoded
                .iter()
                .enumerate()
                .map(|(i, e)| aux(&format!("aux.local.{i}"), e.latent + a, e.latent))
                .collect()
        } else {
            Vec::new()
        };
        let aux_global = cfg.aux.transition_global.then(|| aux("aux.global", g + a, g));
        let aux_reward = cfg.aux.reward.then(|| aux("aux.reward", g + a, 1));
        let value_roles = value.named_params("").into_iter().map(|p| (p.name.clone(), value.role(&p.name))).collect();
        let mut agent = Self {
            value_roles,
            target_encoders: encoders.iter().map(|e| e.boxed_target()).collect(),
            target_fusion: fusion.boxed_target(),
            target_value: value.boxed_target(),
            policy: Net::new(policy, cfg.adam),
            log_alpha: Net::new(LogAlpha::new(cfg.init_temperature, device), cfg.adam),
            noise: ChaCha8Rng::seed_from_u64(seed ^ 0x006e_6f69_7365),
            cfg,
            action,
            device: device.clone(),
            specs,
            modalities,
            encoders,
            fusion,
            value,
            actor_heads,
            actor_fusion,
            aux_local,
            aux_global,
            aux_reward,
            updates: 0,
            target_updates: 0,
            actor_trace: None,
            trace_actor: false,
        };
        for (prefix, net) in agent.networks_mut() {
            net.assign_stable_ids(&prefix);
        }
        Ok(agent)
    }

    /// Optimiser states by network prefix (target networks have none); under the `paper`
    /// schedule also the encoder optimiser of each encoder and the fusion, as
    /// `<prefix>` + [`ENCODER_OPTIMIZER_SUFFIX`].
    pub fn optimizer_states(&self) -> Vec<(String, Vec<u8>)> {
        let mut out: Vec<(String, Vec<u8>)> =
            self.networks().into_iter().filter_map(|(p, n)| n.optimizer_state().map(|s| (p, s))).collect();
        for (p, n) in self.networks() {
            if self.uses_encoder_optimizer(&p) {
                let state = n.optimizer_state_in(OptimizerSlot::Encoder).expect("online networks have both optimisers");
                out.push((format!("{p}{ENCODER_OPTIMIZER_SUFFIX}"), state));
            }
        }
        out
    }

    /// Whether the network at `prefix` takes encoder-optimiser steps (encoders and fusion under
    /// the `paper` schedule).
    fn uses_encoder_optimizer(&self, prefix: &str) -> bool {
        self.cfg.schedule == UpdateSchedule::Paper
            && (prefix.starts_with("critic.encoder.") || prefix == "critic.fusion")
    }

    /// Restore optimiser states saved by [`Agent::optimizer_states`]; a missing one is an error.
    pub fn load_optimizer_states(&mut self, states: &[(String, Vec<u8>)]) -> Result<(), CheckpointError> {
        let find = |name: &str| states.iter().find(|(p, _)| p == name).map(|(_, b)| b);
        let encoder_slots: Vec<String> =
            self.networks().into_iter().map(|(p, _)| p).filter(|p| self.uses_encoder_optimizer(p)).collect();
        for (prefix, net) in self.networks_mut() {
            if let Some(bytes) = find(&prefix) {
                net.load_optimizer_state(bytes)?;
            } else if net.optimizer_state().is_some() {
                return Err(CheckpointError::Missing(format!("optimizer state of `{prefix}`")));
            }
            if encoder_slots.contains(&prefix) {
                let name = format!("{prefix}{ENCODER_OPTIMIZER_SUFFIX}");
                let bytes = find(&name).ok_or_else(|| CheckpointError::Missing(format!("optimizer state `{name}`")))?;
                net.load_optimizer_state_in(OptimizerSlot::Encoder, bytes)?;
            }
        }
        Ok(())
    }

    /// The counters and random state that are not parameters.
    pub fn state(&self) -> AgentState {
        AgentState { updates: self.updates, noise: RngState::of(&self.noise) }
    }

    /// Restore [`Agent::state`].
    pub fn set_state(&mut self, state: &AgentState) {
        self.updates = state.updates;
        self.noise = state.noise.restore();
    }

    /// The env's action bounds.
    pub fn action_spec(&self) -> &ActionSpec {
        &self.action
    }

    /// Updates done so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Soft target updates done since this agent was built in this process (not saved in
    /// checkpoints; for tests and diagnostics).
    pub fn target_updates(&self) -> u64 {
        self.target_updates
    }

    /// Actor (and temperature) steps done since this agent was built in this process (not saved
    /// in checkpoints; for tests and diagnostics).
    pub fn actor_steps(&self) -> u64 {
        self.policy.optimizer_steps(crate::engine::OptimizerSlot::Main)
    }

    fn normal(&mut self, dims: [usize; 2]) -> Tensor<2> {
        let v: Vec<f32> = (0..dims[0] * dims[1]).map(|_| StandardNormal.sample(&mut self.noise)).collect();
        Tensor::from_data(TensorData::new(v, dims), &self.device)
    }

    /// Raw stacks `per modality [B * C * k * H * W]` -> preprocessed `[B, C * k, H, W]` tensors.
    fn observations(&self, raw: Vec<Vec<f32>>, batch: usize) -> Vec<Tensor<4>> {
        self.specs
            .iter()
            .zip(raw)
            .zip(&self.modalities)
            .map(|((s, v), m)| {
                let [c, h, w] = s.observation_shape();
                m.preprocess(Tensor::from_data(TensorData::new(v, [batch, c, h, w]), &self.device))
            })
            .collect()
    }

    /// The actor's f^g from (detached) feature maps, through its own projection heads when the
    /// fusion reads latents.
    fn actor_state(&self, maps: &[Tensor<4>]) -> Tensor<2> {
        let maps: Vec<Tensor<4>> = maps.iter().map(|m| m.clone().detach()).collect();
        let latents: Vec<Tensor<2>> = self.actor_heads.iter().zip(&maps).map(|(h, m)| h.project(m.clone())).collect();
        self.actor_fusion.fuse(&maps, &latents)
    }

    /// Whether this agent acts uniformly at random and never learns (`[sac] policy = "random"`).
    pub fn is_random(&self) -> bool {
        self.cfg.is_random()
    }

    /// An action in `[-1, 1]^|A|` for the current stacks: the mean when `deterministic`, else a
    /// sample. Scale it with the env's [`ActionSpec::scale`].
    pub fn act(&mut self, stacker: &FrameStacker, deterministic: bool) -> Vec<f32> {
        let raw: Vec<Vec<f32>> = (0..self.specs.len()).map(|i| stacker.stacked(i)).collect();
        let obs = self.observations(raw, 1);
        let maps: Vec<Tensor<4>> = self.encoders.iter().zip(obs).map(|(e, o)| e.features(o)).collect();
        self.act_on_maps(&maps, deterministic)
    }

    /// One env's action from its encoders' maps (each `[1, C', h, w]`): the actor's f^g, one
    /// noise draw, the policy.
    fn act_on_maps(&mut self, maps: &[Tensor<4>], deterministic: bool) -> Vec<f32> {
        let state = self.actor_state(maps);
        let noise = self.normal([1, self.action.dim()]);
        let s = self.policy.module().sample(state, noise);
        let a = if deterministic { s.mean_action } else { s.action };
        a.into_data().try_to_vec::<f32>().expect("f32")
    }

    /// [`Agent::act`] for several envs at once, giving each env exactly the action `act` gives
    /// it alone. Each env's observations are preprocessed alone, as `act` preprocesses them (the
    /// events' standardisation takes its statistics over the whole batch). On the CPU, encoders
    /// whose trunk is item by item ([`Encoder::features_itemwise`]) run once over every stacker,
    /// under [`with_itemwise_convs`]; every other trunk, the heads, the fusion and the policy run
    /// one row at a time (a matmul's rounding depends on its row count, so they run at one row,
    /// as `act` runs them). Row i is stacker i's action; the noise is drawn row by row, as one
    /// `act` per stacker draws it.
    pub fn act_batch(&mut self, stackers: &[&FrameStacker], deterministic: bool) -> Vec<Vec<f32>> {
        if stackers.is_empty() {
            return Vec::new();
        }
        // Per stacker, its observations preprocessed alone: `[1, C, H, W]` per modality.
        let per_row: Vec<Vec<Tensor<4>>> = stackers
            .iter()
            .map(|s| self.observations((0..self.specs.len()).map(|i| s.stacked(i)).collect(), 1))
            .collect();
        // Per encoder, its maps row by row. The item-by-item conv route is mmrl's CPU kernels';
        // on any other backend every trunk runs one row at a time.
        let own_kernels = !burn_ops_forced() && self.device == cpu();
        let maps: Vec<Vec<Tensor<4>>> = self
            .encoders
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let rows = per_row.iter().map(|r| r[i].clone());
                if own_kernels && e.features_itemwise() {
                    let all = with_itemwise_convs(|| e.features(Tensor::cat(rows.collect(), 0)));
                    (0..stackers.len()).map(|row| all.clone().narrow(0, row, 1)).collect()
                } else {
                    rows.map(|o| e.features(o)).collect()
                }
            })
            .collect();
        (0..stackers.len())
            .map(|row| {
                let row_maps: Vec<Tensor<4>> = maps.iter().map(|m| m[row].clone()).collect();
                self.act_on_maps(&row_maps, deterministic)
            })
            .collect()
    }

    fn alpha(&self) -> Tensor<1> {
        self.log_alpha.module().value().exp().detach()
    }

    /// Move every target network toward its online twin: encoders by `encoder_tau`, fusion by
    /// `mixer_tau`, the value estimator's heads by `critic_tau` (its per-modality heads only with
    /// `update_local_targets`) and its mixers and re-fusion by `critic_tau` or, with
    /// `value_mixer_tau = "encoder"`, `encoder_tau`.
    pub fn soft_update_targets(&mut self) {
        for (t, o) in self.target_encoders.iter_mut().zip(&self.encoders) {
            t.soft_update_toward(o.as_ref(), self.cfg.encoder_tau);
        }
        self.target_fusion.soft_update_toward(self.fusion.as_ref(), self.cfg.mixer_tau);
        let cfg = &self.cfg;
        let mixers = match cfg.value_mixer_tau {
            ValueMixerTau::Critic => cfg.critic_tau,
            ValueMixerTau::Encoder => cfg.encoder_tau,
        };
        let roles = &self.value_roles;
        self.target_value.soft_update_each(self.value.as_ref(), &|path| match roles[path] {
            ValueRole::GlobalHead => Some(cfg.critic_tau),
            ValueRole::LocalHead => cfg.update_local_targets.then_some(cfg.critic_tau),
            ValueRole::Mixer | ValueRole::Refusion => Some(mixers),
        });
        self.target_updates += 1;
    }

    /// Every network with its checkpoint prefix.
    pub fn networks(&self) -> Vec<(String, &dyn Trainable)> {
        let mut out: Vec<(String, &dyn Trainable)> = Vec::new();
        for (i, s) in self.specs.iter().enumerate() {
            out.push((format!("critic.encoder.{}", s.name), self.encoders[i].as_ref()));
            out.push((format!("target.encoder.{}", s.name), self.target_encoders[i].as_ref()));
        }
        for (s, h) in self.specs.iter().zip(&self.actor_heads) {
            out.push((format!("actor.head.{}", s.name), h.as_ref()));
        }
        out.push(("critic.fusion".into(), self.fusion.as_ref()));
        out.push(("target.fusion".into(), self.target_fusion.as_ref()));
        out.push(("critic.value".into(), self.value.as_ref()));
        out.push(("target.value".into(), self.target_value.as_ref()));
        out.push(("actor.fusion".into(), self.actor_fusion.as_ref()));
        out.push(("actor.policy".into(), &self.policy));
        out.push(("alpha".into(), &self.log_alpha));
        for (i, s) in self.specs.iter().enumerate().take(self.aux_local.len()) {
            out.push((format!("aux.transition.{}", s.name), &self.aux_local[i]));
        }
        if let Some(m) = &self.aux_global {
            out.push(("aux.transition.global".into(), m));
        }
        if let Some(m) = &self.aux_reward {
            out.push(("aux.reward".into(), m));
        }
        out
    }

    fn networks_mut(&mut self) -> Vec<(String, &mut dyn Trainable)> {
        let mut out: Vec<(String, &mut dyn Trainable)> = Vec::new();
        let names: Vec<String> = self.specs.iter().map(|s| s.name.clone()).collect();
        for ((n, e), t) in names.iter().zip(self.encoders.iter_mut()).zip(self.target_encoders.iter_mut()) {
            out.push((format!("critic.encoder.{n}"), e.as_mut()));
            out.push((format!("target.encoder.{n}"), t.as_mut()));
        }
        for (n, h) in names.iter().zip(self.actor_heads.iter_mut()) {
            out.push((format!("actor.head.{n}"), h.as_mut()));
        }
        out.push(("critic.fusion".into(), self.fusion.as_mut()));
        out.push(("target.fusion".into(), self.target_fusion.as_mut()));
        out.push(("critic.value".into(), self.value.as_mut()));
        out.push(("target.value".into(), self.target_value.as_mut()));
        out.push(("actor.fusion".into(), self.actor_fusion.as_mut()));
        out.push(("actor.policy".into(), &mut self.policy));
        out.push(("alpha".into(), &mut self.log_alpha));
        for (n, m) in names.iter().zip(self.aux_local.iter_mut()) {
            out.push((format!("aux.transition.{n}"), m));
        }
        if let Some(m) = &mut self.aux_global {
            out.push(("aux.transition.global".into(), m));
        }
        if let Some(m) = &mut self.aux_reward {
            out.push(("aux.reward".into(), m));
        }
        out
    }

    /// Every parameter, by stable hierarchical name (`critic.value.critic.q1.layers.0.weight`).
    pub fn named_params(&self) -> Vec<NamedTensor> {
        self.networks().into_iter().flat_map(|(p, n)| n.named_params(&p)).collect()
    }

    /// Load every parameter by name; a missing, misshapen or unexpected name is an error.
    pub fn load_params(&mut self, params: Vec<NamedTensor>) -> Result<(), CheckpointError> {
        let total = params.len();
        let store: HashMap<String, NamedTensor> = params.into_iter().map(|t| (t.name.clone(), t)).collect();
        let mut loaded = 0;
        for (prefix, net) in self.networks_mut() {
            loaded += net.load_params(&prefix, &store)?;
        }
        if loaded != total {
            let known: std::collections::HashSet<String> = self.named_params().into_iter().map(|p| p.name).collect();
            let extra: Vec<String> = store.keys().filter(|k| !known.contains(*k)).cloned().collect();
            return Err(CheckpointError::Unexpected(extra));
        }
        Ok(())
    }
}
