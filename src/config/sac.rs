//! The `[sac]` section: the shared Soft Actor-Critic loop's settings. Defaults are the paper's
//! (supplement Table A4; `../shared/reference/have-method.md`).

pub use super::sac_preset::SacPreset;
use crate::engine::AdamSettings;
use crate::engine::layers::LinearInit;
use crate::replay::AugmentConfig;
use serde::{Deserialize, Serialize};

/// How the critic's TD target is formed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CriticTarget {
    /// y = r + gamma * not_terminated * (min twin Q'(s', a') - alpha log pi).
    #[default]
    Standard,
    /// The released code's: a TD target per branch, mixed through the target mixers.
    MixedTargets,
}

/// The order of the optimiser steps inside one update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum UpdateSchedule {
    /// The released code's (SAC-AE lineage): critic loss -> critic Adam steps the critic and the
    /// encoders (`critic_lr`); auxiliary losses on a fresh encoder pass -> a second, separate
    /// encoder Adam (`encoder_lr`) plus the aux models; then actor and temperature on features
    /// re-encoded by the twice-updated encoders (detached). Encoders and fusion step twice.
    #[default]
    Paper,
    /// One encoder pass and one backward for critic + auxiliary losses, one encoder step
    /// (`encoder_lr`); the actor reads the maps computed before that step. Cheaper.
    Fused,
}

/// What `actor_update_every` and `target_update_every` count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PeriodsIn {
    /// Env steps, as the released code's `step % freq` with the env step it passes to every
    /// update: every update of one env step (a start burst's `init_steps` of them included) does
    /// the same. With one update per step and no burst this is the update count shifted by
    /// `init_steps`, so it trains the same numbers whenever both periods divide `init_steps`.
    #[default]
    EnvSteps,
    /// Updates done (mmrl's earlier count; with `start_burst` the burst then steps the actor and
    /// targets by the periods, not at every update).
    Updates,
}

/// Which rate moves the target copies of the value estimator's mixers (LVE's attention, H).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ValueMixerTau {
    /// `critic_tau`, with the Q heads.
    Critic,
    /// `encoder_tau` (the released code's `update`).
    #[default]
    Encoder,
}

/// What acts in the env.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// The SAC actor, trained by the updates.
    #[default]
    Sac,
    /// Uniform random actions in training and evaluation, and no updates: the floor a
    /// calibration study compares against.
    Random,
}

/// Which auxiliary (DeepMDP-style) losses run, and their model width.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AuxConfig {
    /// Transition model on the global latent.
    pub transition_global: bool,
    /// One transition model per modality.
    pub transition_local: bool,
    /// Reward model on (f^g, a).
    pub reward: bool,
    /// Hidden width of each aux model (512).
    pub hidden: usize,
    /// How the aux models' linear layers are initialised: `pytorch` (`nn.Linear`'s default, as
    /// the released code leaves them; the default) or `orthogonal` (as every other layer here;
    /// mmrl's default before, which published studies pin; docs/guides/fidelity.md). Written
    /// into a run's config only when not `orthogonal`, so the configs of runs from before keep
    /// their text.
    #[serde(skip_serializing_if = "is_orthogonal")]
    pub init: LinearInit,
}

fn is_orthogonal(init: &LinearInit) -> bool {
    *init == LinearInit::Orthogonal
}

fn is_env_steps(p: &PeriodsIn) -> bool {
    *p == PeriodsIn::EnvSteps
}

fn is_encoder_tau(t: &ValueMixerTau) -> bool {
    *t == ValueMixerTau::Encoder
}

fn is_true(b: &bool) -> bool {
    *b
}

impl Default for AuxConfig {
    fn default() -> Self {
        Self { transition_global: true, transition_local: true, reward: true, hidden: 512, init: LinearInit::Pytorch }
    }
}

/// SAC settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SacConfig {
    /// The named bundle these values start from (`released`: the authors' released update;
    /// unset: mmrl's defaults). Laid under the table when a study is read (`config::sac_preset`);
    /// keys set beside it win.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preset: Option<SacPreset>,
    /// Transitions per update batch (128).
    pub batch_size: usize,
    /// Discount gamma (0.99).
    pub discount: f64,
    /// Random-action steps before learning starts (1000).
    pub init_steps: usize,
    /// Replay capacity in transitions (100,000).
    pub replay_capacity: usize,
    /// Gradient updates per env step after `init_steps` (1).
    pub updates_per_step: usize,
    /// The released code's start burst (SAC-AE's habit; the default): the first learning step
    /// runs `init_steps` updates at once instead of `updates_per_step` (`false`: one update per
    /// step from the start, mmrl's default before, which published studies pin;
    /// docs/guides/fidelity.md). Written into a run's config only when on, so the configs of
    /// runs from before keep their text.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub start_burst: bool,
    /// What the actor and target periods count: `env-steps` (the released code's; the default)
    /// or `updates`. Written into a run's config only when `updates`.
    #[serde(skip_serializing_if = "is_env_steps")]
    pub periods_in: PeriodsIn,
    /// Critic learning rate (1e-3).
    pub critic_lr: f64,
    /// Actor learning rate (1e-3).
    pub actor_lr: f64,
    /// Encoder learning rate, for the auxiliary losses (1e-3).
    pub encoder_lr: f64,
    /// Temperature learning rate (1e-3).
    pub alpha_lr: f64,
    /// Auxiliary-model learning rate (1e-3).
    pub aux_lr: f64,
    /// Adam moments and epsilon (PyTorch's defaults).
    pub adam: AdamSettings,
    /// Actor (and temperature) update period, in `periods_in` (1 in Table A4; the code used 2).
    pub actor_update_every: usize,
    /// Target-network update period, in `periods_in` (2).
    pub target_update_every: usize,
    /// Soft-update rate of the target Q heads (0.005).
    pub critic_tau: f64,
    /// Soft-update rate of the target encoder (0.005).
    pub encoder_tau: f64,
    /// Soft-update rate of the target fusion module (0.005); the value estimator's heads follow
    /// `critic_tau`, its mixers `value_mixer_tau`.
    pub mixer_tau: f64,
    /// Which rate moves the value estimator's target mixers (LVE's attention, H): `encoder`
    /// (`encoder_tau`, the released code's; the default) or `critic` (`critic_tau`, with the
    /// heads: mmrl's earlier choice, the same numbers while the two rates are equal). Written
    /// into a run's config only when `critic`.
    #[serde(skip_serializing_if = "is_encoder_tau")]
    pub value_mixer_tau: ValueMixerTau,
    /// Whether the re-fusion (HAVE's hypernetwork H, direct-mean's learned weight) is trained
    /// (the default: the fix of the released code's bug 1, where H is in no optimiser; `false`
    /// leaves it, and so its target, at its initial weights). Written into a run's config only
    /// when off.
    #[serde(skip_serializing_if = "is_true")]
    pub train_refusion: bool,
    /// Whether the target copies of the per-modality Q heads follow their online heads (the
    /// default: the fix of the released code's bug 2, where they never move). Written into a
    /// run's config only when off.
    #[serde(skip_serializing_if = "is_true")]
    pub update_local_targets: bool,
    /// Initial temperature alpha (0.01).
    pub init_temperature: f64,
    /// Actor log-std range lower end (-10).
    pub log_std_min: f64,
    /// Actor log-std range upper end (2).
    pub log_std_max: f64,
    /// Actor trunk widths (256-256).
    pub actor_hidden: Vec<usize>,
    /// TD-target mode.
    pub critic_target: CriticTarget,
    /// Order of the optimiser steps in an update (`paper`, the released code's, or `fused`).
    pub schedule: UpdateSchedule,
    /// Auxiliary losses.
    pub aux: AuxConfig,
    /// `sac` (default) or `random` (acts uniformly at random, never updates).
    pub policy: Policy,
    /// Augmentation of update batches (`[sac.augment]`; default none, as the released code).
    #[serde(skip_serializing_if = "AugmentConfig::is_default")]
    pub augment: AugmentConfig,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            preset: None,
            batch_size: 128,
            discount: 0.99,
            init_steps: 1000,
            replay_capacity: 100_000,
            updates_per_step: 1,
            start_burst: true,
            periods_in: PeriodsIn::EnvSteps,
            critic_lr: 1e-3,
            actor_lr: 1e-3,
            encoder_lr: 1e-3,
            alpha_lr: 1e-3,
            aux_lr: 1e-3,
            adam: AdamSettings::default(),
            actor_update_every: 1,
            target_update_every: 2,
            critic_tau: 0.005,
            encoder_tau: 0.005,
            mixer_tau: 0.005,
            value_mixer_tau: ValueMixerTau::Encoder,
            train_refusion: true,
            update_local_targets: true,
            init_temperature: 0.01,
            log_std_min: -10.0,
            log_std_max: 2.0,
            actor_hidden: vec![256, 256],
            critic_target: CriticTarget::Standard,
            schedule: UpdateSchedule::Paper,
            aux: AuxConfig::default(),
            policy: Policy::Sac,
            augment: AugmentConfig::default(),
        }
    }
}

/// The largest step budget a run may have (`study.steps` and `--steps` alike).
pub const MAX_STEPS: usize = 1_000_000_000;

/// Why a step budget cannot train (see [`SacConfig::check_budget`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BudgetError {
    /// Zero steps.
    Zero,
    /// More than [`MAX_STEPS`].
    TooLarge(usize),
    /// The budget ends inside the random warm-up: no update would happen.
    InsideWarmUp {
        /// The budget.
        steps: usize,
        /// The warm-up (`sac.init_steps`).
        init_steps: usize,
    },
}

impl SacConfig {
    /// The one check of a run's step budget, wherever it comes from (the file's `study.steps`,
    /// `--steps`, a library caller): 1..=[`MAX_STEPS`], and past the random warm-up unless the
    /// policy is random. Each caller words the error for its place.
    pub fn check_budget(&self, steps: usize) -> Result<(), BudgetError> {
        if steps == 0 {
            return Err(BudgetError::Zero);
        }
        if steps > MAX_STEPS {
            return Err(BudgetError::TooLarge(steps));
        }
        if !self.is_random() && steps <= self.init_steps {
            return Err(BudgetError::InsideWarmUp { steps, init_steps: self.init_steps });
        }
        Ok(())
    }

    /// Whether the variant acts uniformly at random and never updates (`policy = "random"`).
    pub fn is_random(&self) -> bool {
        self.policy == Policy::Random
    }

    /// Gradient updates at env step `step` (1-based): none before learning starts or for the
    /// random policy; `init_steps` at the first learning step with `start_burst`; else
    /// `updates_per_step`.
    pub fn updates_at(&self, step: usize) -> usize {
        if self.is_random() || step <= self.init_steps {
            0
        } else if self.start_burst && step == self.init_steps + 1 {
            self.init_steps
        } else {
            self.updates_per_step
        }
    }

    /// Whether the update numbered `update` (0-based, counting every update of the run), done at
    /// env step `step` (1-based), is one of every `period` (`actor_update_every`,
    /// `target_update_every`) in `periods_in`: in env steps the released code's
    /// `(step - 1) % period == 0` (it passes its 0-based step), else `update % period == 0`.
    pub fn on_period(&self, period: usize, update: u64, step: Option<usize>) -> bool {
        match (self.periods_in, step) {
            (PeriodsIn::EnvSteps, Some(step)) => (step as u64).saturating_sub(1).is_multiple_of(period as u64),
            _ => update.is_multiple_of(period as u64),
        }
    }

    /// Gradient updates done by the end of env step `step` (the sum of [`SacConfig::updates_at`]).
    pub fn updates_by(&self, step: usize) -> u64 {
        if self.is_random() || step <= self.init_steps {
            return 0;
        }
        let first = self.updates_at(self.init_steps + 1) as u64;
        first + ((step - self.init_steps - 1) * self.updates_per_step) as u64
    }

    /// Check every value; the error names the field (relative to `[sac]`) and the allowed range.
    pub fn validate(&self) -> Result<(), (String, String)> {
        self.augment.validate()?;
        let err = |f: &str, m: String| Err((f.to_string(), m));
        for (f, v) in [
            ("batch_size", self.batch_size),
            ("replay_capacity", self.replay_capacity),
            ("updates_per_step", self.updates_per_step),
            ("actor_update_every", self.actor_update_every),
            ("target_update_every", self.target_update_every),
            ("aux.hidden", self.aux.hidden),
        ] {
            if v == 0 {
                return err(f, "must be at least 1".into());
            }
        }
        if self.aux.hidden > crate::plugin::error::MAX_WIDTH {
            return err(
                "aux.hidden",
                format!("must be in 1..={}, got {}", crate::plugin::error::MAX_WIDTH, self.aux.hidden),
            );
        }
        if self.start_burst && self.init_steps == 0 {
            return err(
                "start_burst",
                "bursts `init_steps` updates at the first learning step; set init_steps >= 1".into(),
            );
        }
        if self.replay_capacity < self.batch_size {
            return err(
                "replay_capacity",
                format!("must hold at least one batch ({}), got {}", self.batch_size, self.replay_capacity),
            );
        }
        if !(0.0..1.0).contains(&self.discount) {
            return err("discount", format!("must be in [0, 1), got {}", self.discount));
        }
        for (f, v) in [
            ("critic_lr", self.critic_lr),
            ("actor_lr", self.actor_lr),
            ("encoder_lr", self.encoder_lr),
            ("alpha_lr", self.alpha_lr),
            ("aux_lr", self.aux_lr),
            ("init_temperature", self.init_temperature),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(f, format!("must be a positive number, got {v}"));
            }
        }
        for (f, v) in
            [("critic_tau", self.critic_tau), ("encoder_tau", self.encoder_tau), ("mixer_tau", self.mixer_tau)]
        {
            if !(v > 0.0 && v <= 1.0) {
                return err(f, format!("must be in (0, 1], got {v}"));
            }
        }
        for (f, v) in [("adam.beta1", self.adam.beta1), ("adam.beta2", self.adam.beta2)] {
            if !(0.0..1.0).contains(&v) {
                return err(f, format!("must be in [0, 1), got {v}"));
            }
        }
        if self.adam.epsilon.is_nan() || self.adam.epsilon <= 0.0 {
            return err("adam.epsilon", format!("must be positive, got {}", self.adam.epsilon));
        }
        if self.log_std_min.is_nan() || self.log_std_max.is_nan() || self.log_std_min >= self.log_std_max {
            return err(
                "log_std_min",
                format!("must be below log_std_max ({}), got {}", self.log_std_max, self.log_std_min),
            );
        }
        for (i, &h) in self.actor_hidden.iter().enumerate() {
            if !(1..=crate::plugin::error::MAX_WIDTH).contains(&h) {
                return err(
                    &format!("actor_hidden[{i}]"),
                    format!("must be in 1..={}, got {h}", crate::plugin::error::MAX_WIDTH),
                );
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_a4_and_valid() {
        let s = SacConfig::default();
        assert_eq!((s.batch_size, s.init_steps, s.replay_capacity), (128, 1000, 100_000));
        assert_eq!((s.discount, s.critic_tau, s.init_temperature), (0.99, 0.005, 0.01));
        assert_eq!(s.target_update_every, 2);
        assert!(s.validate().is_ok());
    }

    #[test]
    fn out_of_range_values_name_their_field() {
        let bad = |f: fn(&mut SacConfig)| {
            let mut s = SacConfig::default();
            f(&mut s);
            s.validate().unwrap_err().0
        };
        assert_eq!(bad(|s| s.batch_size = 0), "batch_size");
        assert_eq!(bad(|s| s.critic_tau = 0.0), "critic_tau");
        assert_eq!(bad(|s| s.encoder_tau = 1.5), "encoder_tau");
        assert_eq!(bad(|s| s.discount = 1.0), "discount");
        assert_eq!(bad(|s| s.actor_lr = f64::NAN), "actor_lr");
        assert_eq!(bad(|s| s.log_std_min = 3.0), "log_std_min");
    }
}
