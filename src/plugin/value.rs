//! ValueEstimator (value level): (f^g, {f^{M_i}}, a) -> twin Q values, plus the branch values and
//! weights it used.

use super::{BuildContext, InvalidConfig, ValueSpec};
use crate::engine::{Net, Trainable};
use burn::module::Module;
use burn::tensor::Tensor;
use std::collections::BTreeMap;
use std::fmt::Debug;

/// A value estimator's TOML table (`[value]` with `kind = "gve"`, ...).
#[typetag::serde(tag = "kind")]
pub trait ValueConfig: Debug + Send + Sync {
    /// Reject impossible settings for these inputs.
    fn validate(&self, spec: &ValueSpec) -> Result<(), InvalidConfig>;
    /// The runtime estimator.
    fn build(&self, spec: &ValueSpec, ctx: &BuildContext) -> Result<Box<dyn ValueEstimator>, InvalidConfig>;
    /// Whether `estimate` reads the per-modality latents `locals` (true) or only f^g (false).
    /// With neither this nor the fusion reading them, the agent skips the per-modality
    /// transition losses (nothing the critic uses would be trained by them).
    fn reads_locals(&self) -> bool {
        true
    }
    /// The parameters of one estimator `build` makes for `spec` (one copy; see
    /// [`super::parameters`]), for the memory estimate. `None` (the default): not known, and the
    /// estimate says it left the value estimator out.
    fn parameter_count(&self, _spec: &ValueSpec) -> Option<u64> {
        None
    }
}

/// The inputs of one evaluation.
#[derive(Clone, Debug)]
pub struct ValueInput {
    /// f^g `[B, G]`.
    pub global: Tensor<2>,
    /// f^{M_i} `[B, L_i]`, in modality order.
    pub locals: Vec<Tensor<2>>,
    /// Actions `[B, |A|]`.
    pub action: Tensor<2>,
}

/// One named branch's twin values (`global`, or a modality's name).
#[derive(Clone, Debug)]
pub struct BranchValue {
    /// Branch name.
    pub name: String,
    /// First twin `[B, 1]`.
    pub q1: Tensor<2>,
    /// Second twin `[B, 1]`.
    pub q2: Tensor<2>,
}

/// What an estimator returns.
#[derive(Clone, Debug)]
pub struct ValueOutput {
    /// Final first-twin value `[B, 1]`.
    pub q1: Tensor<2>,
    /// Final second-twin value `[B, 1]`.
    pub q2: Tensor<2>,
    /// The branch values that were combined (for logging and tests).
    pub branches: Vec<BranchValue>,
    /// Named mixing weights `[B, 1]` each (e.g. one per modality); empty when there are none.
    pub weights: Vec<(String, Tensor<2>)>,
}

/// Per-branch TD targets `[B, 1]` by branch name (`global`, each modality's name).
pub type BranchTargets = BTreeMap<String, Tensor<2>>;

/// What a value estimator's parameter is part of, for the update rules that treat the parts
/// apart (the released code's: `[sac] train_refusion`, `update_local_targets`,
/// `value_mixer_tau`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ValueRole {
    /// A Q head on f^g (GVE's twin critic; every parameter of an estimator that names no roles).
    GlobalHead,
    /// A Q head on one modality's latent.
    LocalHead,
    /// A mixer of values: LVE's attention weights and state bias, uni-level's attention.
    Mixer,
    /// The re-fusion of the global and local values: HAVE's hypernetwork H, direct-mean's weight.
    Refusion,
}

/// A value estimator at run time.
pub trait ValueEstimator: Trainable {
    /// Evaluate; see [`ValueInput`] and [`ValueOutput`] for shapes.
    fn estimate(&self, input: &ValueInput) -> ValueOutput;
    /// The part of the estimator the parameter at `path` (inside it: `hyper.w1.layers.0.weight`)
    /// belongs to.
    fn role(&self, path: &str) -> ValueRole;
    /// The released code's "mixed targets": combine per-branch TD targets with this estimator's
    /// own mixers, conditioned on `input` (the next state, on the target network) -> `[B, 1]`.
    fn mix_targets(&self, input: &ValueInput, targets: &BranchTargets) -> Tensor<2>;
    /// A target copy.
    fn boxed_target(&self) -> Box<dyn ValueEstimator>;
}

/// The forward pass of a value estimator's burn module; [`Net`] makes it a [`ValueEstimator`].
pub trait ValueModule: Module + 'static {
    /// See [`ValueEstimator::estimate`].
    fn estimate(&self, input: &ValueInput) -> ValueOutput;
    /// See [`ValueEstimator::mix_targets`].
    fn mix_targets(&self, input: &ValueInput, targets: &BranchTargets) -> Tensor<2>;
    /// See [`ValueEstimator::role`]; by default every parameter is a [`ValueRole::GlobalHead`]
    /// (a plain critic: trained, its target following `critic_tau`).
    fn role(_path: &str) -> ValueRole
    where
        Self: Sized,
    {
        ValueRole::GlobalHead
    }
}

/// The target of branch `name`; panics (a programming error) when the agent did not supply it.
pub fn branch_target(targets: &BranchTargets, name: &str) -> Tensor<2> {
    targets.get(name).unwrap_or_else(|| panic!("no TD target for branch `{name}`")).clone()
}

impl<M: ValueModule> ValueEstimator for Net<M> {
    fn estimate(&self, input: &ValueInput) -> ValueOutput {
        self.module().estimate(input)
    }
    fn mix_targets(&self, input: &ValueInput, targets: &BranchTargets) -> Tensor<2> {
        self.module().mix_targets(input, targets)
    }
    fn role(&self, path: &str) -> ValueRole {
        M::role(path)
    }
    fn boxed_target(&self) -> Box<dyn ValueEstimator> {
        Box::new(self.target_copy())
    }
}
