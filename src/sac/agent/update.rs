//! [`Agent::update`]: one SAC update in the `paper` or `fused` schedule, built from shared pieces
//! (TD target, encoder pass, critic loss, auxiliary losses, actor and temperature), and the
//! test / diagnostic entry points into those pieces.

use super::{Agent, TdTerms, UpdateMetrics, scalar};
use crate::config::{CriticTarget, UpdateSchedule};
use crate::engine::{OptimizerSlot, Trainable};
use crate::plugin::{BranchTargets, ValueInput, ValueRole};
use crate::replay::Batch;
use burn::tensor::{Gradients, Tensor, TensorData};

fn mse(a: Tensor<2>, b: Tensor<2>) -> Tensor<1> {
    (a - b).powi_scalar(2).mean()
}

/// The transition losses' 0.5 * mean((prediction - target)^2).
fn half_mse(prediction: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    mse(prediction, target).mul_scalar(0.5)
}

/// One update's batch as tensors: actions `[B, |A|]`, rewards and not-terminated masks `[B, 1]`,
/// preprocessed observations and next observations `[B, C * k, H, W]` per modality.
struct StepInputs {
    action: Tensor<2>,
    reward: Tensor<2>,
    not_terminated: Tensor<2>,
    obs: Vec<Tensor<4>>,
    next_obs: Vec<Tensor<4>>,
}

/// The TD target y `[B, 1]` (detached) with the online maps of s' it computed, and under the
/// standard target its parts `[B, 1]`.
struct TdTarget {
    y: Tensor<2>,
    next_maps: Vec<Tensor<4>>,
    next_min_q: Option<Tensor<2>>,
    next_log_prob: Tensor<2>,
}

/// One pass of the online encoders and fusion: maps `[B, C', h, w]` and latents `[B, L]` per
/// modality, f^g `[B, G]`.
pub(super) struct Encoded {
    maps: Vec<Tensor<4>>,
    pub(super) latents: Vec<Tensor<2>>,
    pub(super) global: Tensor<2>,
}

impl Encoded {
    /// The same values cut from the graph.
    fn detach(&self) -> Self {
        Self {
            maps: self.maps.iter().map(|m| m.clone().detach()).collect(),
            latents: self.latents.iter().map(|z| z.clone().detach()).collect(),
            global: self.global.clone().detach(),
        }
    }
}

impl Agent {
    /// One SAC update on `batch` (first augmented per `[sac.augment]`, drawing from the
    /// policy-noise generator), in the order of `[sac] schedule`:
    ///
    /// - `paper`: critic loss -> the critic Adam steps encoders (`critic_lr`), fusion and value
    ///   estimator; auxiliary losses on a fresh encoder pass -> the encoder Adam steps encoders
    ///   and fusion (`encoder_lr`) and the aux models theirs; then, every `actor_update_every`,
    ///   actor and temperature on features re-encoded by the updated encoders (detached).
    /// - `fused`: critic + auxiliary losses in one backward, one encoder step (`encoder_lr`); the
    ///   actor reads the maps computed before that step.
    ///
    /// Every `target_update_every` the soft target updates follow. Both periods count updates
    /// here (no env step is known); the training loop calls [`Agent::update_at_step`].
    /// The batch is consumed: its observation stacks move into tensors without a copy. Runs on
    /// a thread of rayon's pool (`engine::pool::on_pool`; in place when called there).
    pub fn update(&mut self, batch: Batch) -> UpdateMetrics {
        crate::engine::pool::on_pool(|| self.update_here(batch, None))
    }

    /// [`Agent::update`] done at env step `step` (1-based): with `periods_in = "env-steps"` the
    /// actor and target periods count env steps, as the released code's.
    pub fn update_at_step(&mut self, batch: Batch, step: usize) -> UpdateMetrics {
        crate::engine::pool::on_pool(|| self.update_here(batch, Some(step)))
    }

    /// [`Agent::update`] on the calling thread.
    fn update_here(&mut self, mut batch: Batch, env_step: Option<usize>) -> UpdateMetrics {
        crate::replay::augment::augment(&mut batch, &self.specs, &self.cfg.augment, &mut self.noise);
        let mut metrics = UpdateMetrics::new();
        let step = self.step_inputs(batch);
        let TdTarget { y, next_maps, .. } = self.td_target(&step);
        let alpha = self.alpha();
        let actor_due = self.cfg.on_period(self.cfg.actor_update_every, self.updates, env_step);
        match self.cfg.schedule {
            UpdateSchedule::Fused => {
                let critic = self.encode(&step.obs);
                let mut loss = self.critic_loss(&critic, &step, &y, &mut metrics);
                if self.has_aux() {
                    let next = self.encode_next(&next_maps);
                    if let Some(aux) = self.aux_loss(&critic, &next, &step, &mut metrics) {
                        loss = loss + aux;
                    }
                }
                let mut grads = loss.backward();
                let lr = self.cfg.encoder_lr;
                self.step_critic(&mut grads, lr);
                self.step_aux_models(&mut grads);
                if actor_due {
                    self.actor_and_temperature(&critic.detach(), &alpha, &mut metrics);
                }
            }
            UpdateSchedule::Paper => {
                let critic = self.encode(&step.obs);
                let loss = self.critic_loss(&critic, &step, &y, &mut metrics);
                let mut grads = loss.backward();
                self.step_critic(&mut grads, self.cfg.critic_lr);
                if self.has_aux() {
                    let fresh = self.encode(&step.obs);
                    let next = self.encode_next(&self.next_maps(&step.next_obs));
                    if let Some(aux) = self.aux_loss(&fresh, &next, &step, &mut metrics) {
                        let mut grads = aux.backward();
                        let lr = self.cfg.encoder_lr;
                        for e in &mut self.encoders {
                            e.step_in(OptimizerSlot::Encoder, &mut grads, lr);
                        }
                        self.fusion.step_in(OptimizerSlot::Encoder, &mut grads, lr);
                        self.step_aux_models(&mut grads);
                    }
                }
                if actor_due {
                    let encoded = self.encode(&step.obs).detach();
                    self.actor_and_temperature(&encoded, &alpha, &mut metrics);
                }
            }
        }
        metrics.insert("losses/alpha".into(), scalar(self.alpha()));

        if self.cfg.on_period(self.cfg.target_update_every, self.updates, env_step) {
            self.soft_update_targets();
        }
        self.updates += 1;
        metrics
    }

    fn step_inputs(&self, batch: Batch) -> StepInputs {
        let b = batch.size;
        let dev = &self.device;
        let col = |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [b, 1]), dev);
        StepInputs {
            action: Tensor::<2>::from_data(TensorData::new(batch.actions, [b, self.action.dim()]), dev),
            reward: col(&batch.rewards),
            not_terminated: col(&batch.not_terminated),
            obs: self.observations(batch.obs, b),
            next_obs: self.observations(batch.next_obs, b),
        }
    }

    /// The TD target of `batch` and its parts, as [`Agent::update`] would form it first (no
    /// augmentation; draws the next actions' noise). For tests and diagnostics.
    pub fn td_terms(&mut self, batch: Batch) -> TdTerms {
        let step = self.step_inputs(batch);
        let t = self.td_target(&step);
        let host = |x: Tensor<2>| x.into_data().try_to_vec::<f32>().expect("f32");
        TdTerms {
            target: host(t.y),
            next_min_q: t.next_min_q.map(host),
            next_log_prob: host(t.next_log_prob),
            alpha: scalar(self.alpha()),
        }
    }

    /// Only the actor-and-temperature half of an update, on the batch's observations encoded by
    /// the current encoders (detached). For tests and diagnostics.
    pub fn actor_step(&mut self, batch: Batch) -> UpdateMetrics {
        let mut metrics = UpdateMetrics::new();
        let step = self.step_inputs(batch);
        let encoded = self.encode(&step.obs).detach();
        let alpha = self.alpha();
        self.actor_and_temperature(&encoded, &alpha, &mut metrics);
        metrics.insert("losses/alpha".into(), scalar(self.alpha()));
        metrics
    }

    /// The online encoders' feature maps of the batch's observations, `[B * C' * h * w]` per
    /// modality (no augmentation). For tests and diagnostics.
    pub fn feature_maps(&self, batch: &Batch) -> Vec<Vec<f32>> {
        let obs = self.observations(batch.obs.clone(), batch.size);
        self.encoders
            .iter()
            .zip(obs)
            .map(|(e, o)| e.features(o).into_data().try_to_vec::<f32>().expect("f32"))
            .collect()
    }

    /// Keep (or stop keeping) the feature maps the actor step of each update read, for
    /// [`Agent::last_actor_inputs`]. For tests.
    pub fn trace_actor_inputs(&mut self, on: bool) {
        self.trace_actor = on;
        self.actor_trace = None;
    }

    /// The feature maps the last traced actor step read, as [`Agent::feature_maps`] lays them out.
    pub fn last_actor_inputs(&self) -> Option<&[Vec<f32>]> {
        self.actor_trace.as_deref()
    }

    /// Online feature maps of s' `[B, C', h, w]` per modality, detached.
    fn next_maps(&self, next_obs: &[Tensor<4>]) -> Vec<Tensor<4>> {
        self.encoders.iter().zip(next_obs).map(|(e, o)| e.features(o.clone()).detach()).collect()
    }

    /// The TD target y `[B, 1]` (no gradient): a' ~ pi(s') from the online encoders, Q' from the
    /// targets. Also returns the online maps of s' (detached), which the fused schedule reuses.
    fn td_target(&mut self, step: &StepInputs) -> TdTarget {
        let b = step.action.dims()[0];
        let next_maps = self.next_maps(&step.next_obs);
        let noise = self.normal([b, self.action.dim()]);
        let next_pi = self.policy.module().sample(self.actor_state(&next_maps), noise);
        let target_maps: Vec<Tensor<4>> =
            self.target_encoders.iter().zip(&step.next_obs).map(|(e, o)| e.features(o.clone())).collect();
        let target_latents: Vec<Tensor<2>> =
            self.target_encoders.iter().zip(&target_maps).map(|(e, m)| e.project(m.clone())).collect();
        let target_global = self.target_fusion.fuse(&target_maps, &target_latents);
        let next_input = ValueInput { global: target_global, locals: target_latents, action: next_pi.action.detach() };
        let next_q = self.target_value.estimate(&next_input);
        let next_log_prob = next_pi.log_prob.detach();
        let entropy_term = next_log_prob.clone() * self.alpha().unsqueeze();
        let discount = self.cfg.discount;
        let td = |min_q: Tensor<2>| {
            step.reward.clone() + step.not_terminated.clone() * (min_q - entropy_term.clone()).mul_scalar(discount)
        };
        let (y, next_min_q) = match self.cfg.critic_target {
            CriticTarget::Standard => {
                let min_q = next_q.q1.min_pair(next_q.q2);
                (td(min_q.clone()), Some(min_q))
            }
            CriticTarget::MixedTargets => {
                // One TD target per branch (same a' and log pi), mixed by the target mixers.
                let targets: BranchTargets =
                    next_q.branches.into_iter().map(|b| (b.name, td(b.q1.min_pair(b.q2)))).collect();
                (self.target_value.mix_targets(&next_input, &targets), None)
            }
        };
        TdTarget { y: y.detach(), next_maps, next_min_q, next_log_prob }
    }

    /// The online encoders and fusion on preprocessed observations (with gradients).
    pub(super) fn encode(&self, obs: &[Tensor<4>]) -> Encoded {
        let maps: Vec<Tensor<4>> = self.encoders.iter().zip(obs).map(|(e, o)| e.features(o.clone())).collect();
        self.fuse_maps(maps)
    }

    fn fuse_maps(&self, maps: Vec<Tensor<4>>) -> Encoded {
        let latents: Vec<Tensor<2>> = self.encoders.iter().zip(&maps).map(|(e, m)| e.project(m.clone())).collect();
        let global = self.fusion.fuse(&maps, &latents);
        Encoded { maps, latents, global }
    }

    /// The aux losses' targets from detached maps of s': latents and f^g, detached.
    fn encode_next(&self, next_maps: &[Tensor<4>]) -> Encoded {
        self.fuse_maps(next_maps.to_vec()).detach()
    }

    /// MSE(Q1, y) + MSE(Q2, y) on `critic`'s encoding; logs the loss, branch values and weights
    /// (batch mean `fusion/weight_<m>` and batch std `fusion_spread/weight_<m>`).
    fn critic_loss(
        &self,
        critic: &Encoded,
        step: &StepInputs,
        y: &Tensor<2>,
        metrics: &mut UpdateMetrics,
    ) -> Tensor<1> {
        let out = self.value.estimate(&ValueInput {
            global: critic.global.clone(),
            locals: critic.latents.clone(),
            action: step.action.clone(),
        });
        let qf_loss = mse(out.q1, y.clone()) + mse(out.q2, y.clone());
        metrics.insert("losses/qf_loss".into(), scalar(qf_loss.clone()));
        for br in &out.branches {
            metrics.insert(format!("values/q_{}", br.name), scalar(br.q1.clone().mean()));
        }
        for (name, w) in &out.weights {
            metrics.insert(format!("fusion/weight_{name}"), scalar(w.clone().mean()));
            // The batch's spread: a mean of 0.5 may be every state weighted evenly (spread 0) or
            // states switching between modalities (up to 0.5).
            metrics.insert(format!("fusion_spread/weight_{name}"), scalar(w.clone().var_bias(0).sqrt()));
        }
        qf_loss
    }

    fn has_aux(&self) -> bool {
        !self.aux_local.is_empty() || self.aux_global.is_some() || self.aux_reward.is_some()
    }

    /// The sum of the enabled auxiliary losses on `current` (targets from `next`), or `None`
    /// when none is enabled; logs each term.
    fn aux_loss(
        &self,
        current: &Encoded,
        next: &Encoded,
        step: &StepInputs,
        metrics: &mut UpdateMetrics,
    ) -> Option<Tensor<1>> {
        let mut terms = Vec::new();
        for ((model, z), (z_next, spec)) in
            self.aux_local.iter().zip(&current.latents).zip(next.latents.iter().zip(&self.specs))
        {
            let l = half_mse(model.module().forward(z.clone(), step.action.clone()), z_next.clone());
            metrics.insert(format!("losses/aux_transition_{}", spec.name), scalar(l.clone()));
            terms.push(l);
        }
        if let Some(model) = &self.aux_global {
            let l = half_mse(model.module().forward(current.global.clone(), step.action.clone()), next.global.clone());
            metrics.insert("losses/aux_transition_global".into(), scalar(l.clone()));
            terms.push(l);
        }
        if let Some(model) = &self.aux_reward {
            let l = mse(model.module().forward(current.global.clone(), step.action.clone()), step.reward.clone());
            metrics.insert("losses/aux_reward".into(), scalar(l.clone()));
            terms.push(l);
        }
        terms.into_iter().reduce(|a, b| a + b)
    }

    /// The critic's optimiser step: encoders (main Adam) at `encoder_lr`, fusion and value
    /// estimator at `critic_lr` (without its re-fusion unless `train_refusion`).
    fn step_critic(&mut self, grads: &mut Gradients, encoder_lr: f64) {
        for e in &mut self.encoders {
            e.step(grads, encoder_lr);
        }
        self.fusion.step(grads, self.cfg.critic_lr);
        if self.cfg.train_refusion {
            self.value.step(grads, self.cfg.critic_lr);
        } else {
            let roles = &self.value_roles;
            let trained = |path: &str| roles[path] != ValueRole::Refusion;
            self.value.step_only(OptimizerSlot::Main, grads, self.cfg.critic_lr, &trained);
        }
    }

    fn step_aux_models(&mut self, grads: &mut Gradients) {
        let lr = self.cfg.aux_lr;
        for m in self.aux_local.iter_mut().chain(self.aux_global.as_mut()).chain(self.aux_reward.as_mut()) {
            m.step(grads, lr);
        }
    }

    /// Actor loss mean(alpha log pi - min Q) on detached features (only the actor's heads, fusion
    /// and policy step), then the temperature loss -mean(alpha (log pi + target entropy)).
    fn actor_and_temperature(&mut self, encoded: &Encoded, alpha: &Tensor<1>, metrics: &mut UpdateMetrics) {
        let b = encoded.global.dims()[0];
        if self.trace_actor {
            let host = |m: &Tensor<4>| m.clone().into_data().try_to_vec::<f32>().expect("f32");
            self.actor_trace = Some(encoded.maps.iter().map(host).collect());
        }
        let state = self.actor_state(&encoded.maps);
        let noise = self.normal([b, self.action.dim()]);
        let pi = self.policy.module().sample(state, noise);
        let q = self.value.estimate(&ValueInput {
            global: encoded.global.clone(),
            locals: encoded.latents.clone(),
            action: pi.action.clone(),
        });
        let actor_loss = (pi.log_prob.clone() * alpha.clone().unsqueeze() - q.q1.min_pair(q.q2)).mean();
        metrics.insert("losses/actor_loss".into(), scalar(actor_loss.clone()));
        let mut grads = actor_loss.backward();
        let lr = self.cfg.actor_lr;
        for h in &mut self.actor_heads {
            h.step(&mut grads, lr);
        }
        self.actor_fusion.step(&mut grads, lr);
        self.policy.step(&mut grads, lr);

        let target_entropy = -(self.action.dim() as f64);
        let entropy_gap = pi.log_prob.detach().add_scalar(target_entropy);
        let alpha_loss = (self.log_alpha.module().value().exp().unsqueeze::<2>() * entropy_gap).mean().neg();
        metrics.insert("losses/alpha_loss".into(), scalar(alpha_loss.clone()));
        let mut grads = alpha_loss.backward();
        self.log_alpha.step(&mut grads, self.cfg.alpha_lr);
    }
}
