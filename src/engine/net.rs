//! [`Net`]: the one design that lets every plugin be a `Box<dyn ...>` and still be trained,
//! soft-updated and saved.
//!
//! burn's `Module` trait has generic methods, so `dyn Module` does not exist. Each plugin's
//! network is an ordinary `#[derive(Module)]` struct; [`Net<M>`] owns it together with its own
//! Adam state and implements the object-safe [`Trainable`] trait for any `M`. Each plugin kind
//! then has a small "module" trait (e.g. `ValueModule`) with the forward pass, and a blanket
//! `impl<M: ValueModule> ValueEstimator for Net<M>` turns it into the runtime trait object.
//! Out-of-tree plugins use the same route: implement the module trait for their own struct and
//! return `Box::new(Net::new(module, adam))` from `build`.

use super::checkpoint::{CheckpointError, NamedTensor};
use super::fused_adam::FusedAdam;
use super::soft_mix::soft_mix;
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::{Gradients, Tensor, TensorData};
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::collections::HashMap;

/// Adam hyper-parameters (PyTorch's defaults, which the paper's code uses).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamSettings {
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator epsilon.
    pub epsilon: f32,
}

impl Default for AdamSettings {
    fn default() -> Self {
        Self { beta1: 0.9, beta2: 0.999, epsilon: 1e-8 }
    }
}

impl AdamSettings {
    /// burn's Adam with these settings, its CPU step fused into one loop per parameter tensor
    /// (same bits, same records: `engine::fused_adam`).
    fn optimizer(&self) -> ModuleOptimizer {
        ModuleOptimizer::from(FusedAdam::new(self.beta1, self.beta2, self.epsilon))
    }
}

/// Which of a network's two Adam states a step uses. Every online network has both; only the
/// `paper` update schedule uses `Encoder`, for the encoders' and fusion's auxiliary-loss step
/// (the released code's separate encoder optimiser, next to the critic's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OptimizerSlot {
    /// The network's own optimiser (the critic's for encoders and fusion).
    Main,
    /// The second, encoder optimiser.
    Encoder,
}

/// The object-safe face of a trainable network: what the training loop, the target-network
/// bookkeeping and checkpoints need, whatever the plugin.
pub trait Trainable: Send {
    /// Upcast for [`Trainable::soft_update_toward`]'s same-type check.
    fn as_any(&self) -> &dyn Any;

    /// Host copies of every float parameter, named `prefix` + the module path
    /// (`q1.layers.0.weight`), in a stable order.
    fn named_params(&self, prefix: &str) -> Vec<NamedTensor>;

    /// Replace every parameter by the one named `prefix` + its path in `store`; returns how many
    /// were loaded. A missing name or a shape mismatch is an error and leaves `self` unchanged.
    fn load_params(&mut self, prefix: &str, store: &HashMap<String, NamedTensor>) -> Result<usize, CheckpointError>;

    /// One step of the `slot` Adam with learning rate `lr` on the gradients of this network's
    /// parameters, which are removed from `grads`. Parameters without a gradient are left alone.
    fn step_in(&mut self, slot: OptimizerSlot, grads: &mut Gradients, lr: f64);

    /// Steps the `slot` optimiser has taken since this network was built in this process (not
    /// saved in checkpoints; for tests and diagnostics).
    fn optimizer_steps(&self, slot: OptimizerSlot) -> u64;

    /// [`Trainable::step_in`] with the main optimiser.
    fn step(&mut self, grads: &mut Gradients, lr: f64) {
        self.step_in(OptimizerSlot::Main, grads, lr);
    }

    /// [`Trainable::step_in`] on only the parameters whose path inside the network
    /// (`q1.layers.0.weight`) `train` accepts; the others keep their values and get no optimiser
    /// state, as parameters that are in no optimiser.
    fn step_only(&mut self, slot: OptimizerSlot, grads: &mut Gradients, lr: f64, train: &dyn Fn(&str) -> bool);

    /// Move every parameter `tau` of the way toward the same parameter of `online`:
    /// `p <- (1 - tau) p + tau p_online`. Panics if `online` is a different network type.
    fn soft_update_toward(&mut self, online: &dyn Trainable, tau: f64);

    /// [`Trainable::soft_update_toward`] with a rate per parameter path inside the network
    /// (`q1.layers.0.weight`): `None` leaves that parameter where it is. Panics if `online` is a
    /// different network type.
    fn soft_update_each(&mut self, online: &dyn Trainable, tau: &dyn Fn(&str) -> Option<f64>);

    /// Number of scalar parameters.
    fn num_params(&self) -> usize;

    /// Give every parameter an id derived from its full name (`prefix` + path), so that
    /// optimiser states saved by one process match the parameters of the next. Call once,
    /// right after building, before any step.
    fn assign_stable_ids(&mut self, prefix: &str);

    /// The `slot` optimiser's state (burnpack bytes), or `None` for a target network.
    fn optimizer_state_in(&self, slot: OptimizerSlot) -> Option<Vec<u8>>;

    /// Restore the `slot` optimiser's state from [`Trainable::optimizer_state_in`] bytes.
    fn load_optimizer_state_in(&mut self, slot: OptimizerSlot, bytes: &[u8]) -> Result<(), CheckpointError>;

    /// The main optimiser's state, or `None` for a target network.
    fn optimizer_state(&self) -> Option<Vec<u8>> {
        self.optimizer_state_in(OptimizerSlot::Main)
    }

    /// Restore the main optimiser's state.
    fn load_optimizer_state(&mut self, bytes: &[u8]) -> Result<(), CheckpointError> {
        self.load_optimizer_state_in(OptimizerSlot::Main, bytes)
    }

    /// Names (with `prefix`) of the parameters that have no gradient in `grads`: after a loss's
    /// backward, every trainable parameter the loss depends on must be absent from this list.
    fn params_without_grad(&self, prefix: &str, grads: &Gradients) -> Vec<String>;
}

/// A burn module with its own Adam state. See the module docs.
#[derive(Debug)]
pub struct Net<M: Module> {
    module: Option<M>,
    /// The main optimiser (`None` on a target network).
    optimizer: Option<OptimState>,
    /// The encoder optimiser (`None` on a target network).
    encoder_optimizer: Option<OptimState>,
    /// Steps taken by the main and the encoder optimiser.
    steps: [u64; 2],
}

struct OptimState(ModuleOptimizer);

impl std::fmt::Debug for OptimState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Adam")
    }
}

impl<M: Module> Net<M> {
    /// Wrap a freshly built module with a new Adam.
    pub fn new(module: M, adam: AdamSettings) -> Self {
        // Lazily initialised parameters (burn's own layer constructors make some) share state
        // between clones; materialise them so a target copy can never touch the online net.
        Self {
            module: Some(module.materialize()),
            optimizer: Some(OptimState(adam.optimizer())),
            encoder_optimizer: Some(OptimState(adam.optimizer())),
            steps: [0; 2],
        }
    }

    /// The wrapped module, for forward passes.
    pub fn module(&self) -> &M {
        self.module.as_ref().expect("Net always holds its module between calls")
    }

    /// A target copy: same parameter values in fresh, untracked tensors (so nothing done to it
    /// reaches the online net's autodiff state), no optimiser.
    pub fn target_copy(&self) -> Self {
        Self {
            module: Some(self.module().clone().map(&mut FreshUntracked)),
            optimizer: None,
            encoder_optimizer: None,
            steps: [0; 2],
        }
    }

    fn slot(&self, slot: OptimizerSlot) -> &Option<OptimState> {
        match slot {
            OptimizerSlot::Main => &self.optimizer,
            OptimizerSlot::Encoder => &self.encoder_optimizer,
        }
    }

    fn slot_mut(&mut self, slot: OptimizerSlot) -> &mut Option<OptimState> {
        match slot {
            OptimizerSlot::Main => &mut self.optimizer,
            OptimizerSlot::Encoder => &mut self.encoder_optimizer,
        }
    }
}

impl<M: Module + 'static> Net<M> {
    /// Move every parameter toward `online`'s at `rate`.
    fn soft_update_at(&mut self, online: &dyn Trainable, rate: Rate<'_>) {
        let online =
            online.as_any().downcast_ref::<Net<M>>().expect("soft update toward a network of a different type");
        let mut collect = CollectFlat(Vec::new());
        online.module().visit(&mut collect);
        let module = self.module.take().expect("module present");
        let mut mapper = SoftUpdate { online: collect.0.into_iter(), rate, path: Vec::new() };
        self.module = Some(module.map(&mut mapper));
    }
}

impl<M: Module + 'static> Trainable for Net<M> {
    fn as_any(&self) -> &dyn Any {
        self
    }

    fn named_params(&self, prefix: &str) -> Vec<NamedTensor> {
        let mut v = CollectNamed { path: Vec::new(), prefix, out: Vec::new() };
        self.module().visit(&mut v);
        v.out
    }

    fn load_params(&mut self, prefix: &str, store: &HashMap<String, NamedTensor>) -> Result<usize, CheckpointError> {
        // Check every name and shape first so that a failure changes nothing.
        for p in self.named_params(prefix) {
            match store.get(&p.name) {
                None => return Err(CheckpointError::Missing(p.name)),
                Some(t) if t.shape != p.shape => {
                    return Err(CheckpointError::ShapeMismatch {
                        name: p.name,
                        expected: p.shape,
                        found: t.shape.clone(),
                    });
                }
                Some(_) => {}
            }
        }
        let module = self.module.take().expect("module present");
        let mut mapper = LoadNamed { path: Vec::new(), prefix, store, loaded: 0 };
        let module = module.map(&mut mapper);
        let loaded = mapper.loaded;
        self.module = Some(module);
        Ok(loaded)
    }

    fn step_in(&mut self, slot: OptimizerSlot, grads: &mut Gradients, lr: f64) {
        let state = match slot {
            OptimizerSlot::Main => &mut self.optimizer,
            OptimizerSlot::Encoder => &mut self.encoder_optimizer,
        };
        let Some(OptimState(optim)) = state.as_mut() else {
            panic!("step() on a target network, which has no optimiser");
        };
        let module = self.module.take().expect("module present");
        let params = GradientsParams::from_module(grads, &module);
        self.module = Some(optim.step(lr, module, params));
        self.steps[slot as usize] += 1;
    }

    fn step_only(&mut self, slot: OptimizerSlot, grads: &mut Gradients, lr: f64, train: &dyn Fn(&str) -> bool) {
        let mut ids = AcceptedIds { path: Vec::new(), accept: train, out: Vec::new() };
        self.module().visit(&mut ids);
        let state = match slot {
            OptimizerSlot::Main => &mut self.optimizer,
            OptimizerSlot::Encoder => &mut self.encoder_optimizer,
        };
        let Some(OptimState(optim)) = state.as_mut() else {
            panic!("step() on a target network, which has no optimiser");
        };
        let module = self.module.take().expect("module present");
        let params = GradientsParams::from_params(grads, &module, &ids.out);
        self.module = Some(optim.step(lr, module, params));
        self.steps[slot as usize] += 1;
    }

    fn optimizer_steps(&self, slot: OptimizerSlot) -> u64 {
        self.steps[slot as usize]
    }

    fn soft_update_toward(&mut self, online: &dyn Trainable, tau: f64) {
        self.soft_update_at(online, Rate::Uniform(tau));
    }

    fn soft_update_each(&mut self, online: &dyn Trainable, tau: &dyn Fn(&str) -> Option<f64>) {
        self.soft_update_at(online, Rate::ByPath(tau));
    }

    fn num_params(&self) -> usize {
        self.module().num_params()
    }

    fn assign_stable_ids(&mut self, prefix: &str) {
        let module = self.module.take().expect("module present");
        self.module = Some(module.map(&mut StableIds { path: Vec::new(), prefix }));
    }

    fn optimizer_state_in(&self, slot: OptimizerSlot) -> Option<Vec<u8>> {
        let OptimState(optim) = self.slot(slot).as_ref()?;
        Some(optim.into_bytes().expect("optimiser state serialises").to_vec())
    }

    fn load_optimizer_state_in(&mut self, slot: OptimizerSlot, bytes: &[u8]) -> Result<(), CheckpointError> {
        let Some(OptimState(optim)) = self.slot_mut(slot).take() else {
            return Err(CheckpointError::Corrupt {
                path: "optimizer".into(),
                reason: "target networks have no optimiser".into(),
            });
        };
        match optim.from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes.to_vec())) {
            Ok(o) => {
                *self.slot_mut(slot) = Some(OptimState(o));
                Ok(())
            }
            Err(e) => Err(CheckpointError::Corrupt { path: "optimizer state".into(), reason: format!("{e:?}") }),
        }
    }

    fn params_without_grad(&self, prefix: &str, grads: &Gradients) -> Vec<String> {
        let mut v = MissingGrads { path: Vec::new(), prefix, grads, out: Vec::new() };
        self.module().visit(&mut v);
        v.out
    }
}

struct MissingGrads<'a> {
    path: Vec<String>,
    prefix: &'a str,
    grads: &'a Gradients,
    out: Vec<String>,
}

impl ModuleVisitor for MissingGrads<'_> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if param.val().grad(self.grads).is_none() {
            self.out.push(join(self.prefix, &self.path));
        }
    }
}

fn flat<const D: usize>(t: Tensor<D>) -> Tensor<1> {
    let n = t.shape().num_elements();
    t.reshape([n])
}

struct CollectNamed<'a> {
    path: Vec<String>,
    prefix: &'a str,
    out: Vec<NamedTensor>,
}

impl ModuleVisitor for CollectNamed<'_> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val();
        let shape = t.dims().to_vec();
        let values = flat(t).into_data().try_to_vec::<f32>().expect("float parameters are f32");
        self.out.push(NamedTensor { name: join(self.prefix, &self.path), shape, values });
    }
}

fn join(prefix: &str, path: &[String]) -> String {
    let tail = path.join(".");
    if prefix.is_empty() { tail } else { format!("{prefix}.{tail}") }
}

struct LoadNamed<'a> {
    path: Vec<String>,
    prefix: &'a str,
    store: &'a HashMap<String, NamedTensor>,
    loaded: usize,
}

impl ModuleMapper for LoadNamed<'_> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let name = join(self.prefix, &self.path);
        let src = &self.store[&name]; // presence and shape checked before mapping
        self.loaded += 1;
        param.map(|t| {
            let tracked = t.is_require_grad();
            let device = t.device();
            let shape = t.shape();
            let new =
                Tensor::<1>::from_data(TensorData::new(src.values.clone(), [src.values.len()]), &device).reshape(shape);
            if tracked { new.require_grad() } else { new }
        })
    }
}

/// 64-bit FNV-1a of a name: a stable parameter id.
pub fn stable_id(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

struct StableIds<'a> {
    path: Vec<String>,
    prefix: &'a str,
}

impl ModuleMapper for StableIds<'_> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (_, value, mapper) = param.consume();
        Param::from_mapped_value(ParamId::from(stable_id(&join(self.prefix, &self.path))), value, mapper)
    }
}

/// Replaces every float parameter by a new leaf tensor with the same values and no tracking.
struct FreshUntracked;

impl ModuleMapper for FreshUntracked {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        param.map(|t| Tensor::from_inner(t.inner()))
    }
}

/// The ids of the parameters whose path `accept` takes.
struct AcceptedIds<'a> {
    path: Vec<String>,
    accept: &'a dyn Fn(&str) -> bool,
    out: Vec<ParamId>,
}

impl ModuleVisitor for AcceptedIds<'_> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if (self.accept)(&join("", &self.path)) {
            self.out.push(param.id);
        }
    }
}

struct CollectFlat(Vec<Tensor<1>>);

impl ModuleVisitor for CollectFlat {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(flat(param.val().detach()));
    }
}

/// A soft update's rate: one for every parameter, or one per parameter path (`None`: left).
enum Rate<'a> {
    Uniform(f64),
    ByPath(&'a dyn Fn(&str) -> Option<f64>),
}

struct SoftUpdate<'a, I: Iterator<Item = Tensor<1>>> {
    online: I,
    rate: Rate<'a>,
    /// The module path, tracked only for [`Rate::ByPath`].
    path: Vec<String>,
}

impl<I: Iterator<Item = Tensor<1>>> ModuleMapper for SoftUpdate<'_, I> {
    fn enter_module(&mut self, name: &str, _container: &str) {
        if matches!(self.rate, Rate::ByPath(_)) {
            self.path.push(name.to_string());
        }
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let online = self.online.next().expect("online and target have the same parameters");
        let tau = match self.rate {
            Rate::Uniform(tau) => tau,
            Rate::ByPath(rate) => match rate(&join("", &self.path)) {
                Some(tau) => tau,
                None => return param,
            },
        };
        param.map(|t| {
            let tracked = t.is_require_grad();
            // On the inner backend, so the result is a fresh leaf outside any autodiff graph.
            let mixed = soft_mix(t.inner(), online.inner(), tau);
            let new = Tensor::from_inner(mixed);
            if tracked { new.require_grad() } else { new }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::device::cpu;
    use crate::engine::init::InitRng;
    use crate::engine::layers::{Mlp, MlpConfig};

    fn mlp(seed: u64) -> Net<Mlp> {
        Net::new(MlpConfig::new(3, &[8], 2).init(&mut InitRng::new(seed), &cpu()), AdamSettings::default())
    }

    #[test]
    fn named_params_follow_the_module_path() {
        let names: Vec<String> = mlp(0).named_params("critic").into_iter().map(|p| p.name).collect();
        assert_eq!(
            names,
            ["critic.layers.0.weight", "critic.layers.0.bias", "critic.layers.1.weight", "critic.layers.1.bias"]
        );
    }

    #[test]
    fn optimizer_state_round_trips_into_a_rebuilt_network() {
        let device = cpu();
        let x = Tensor::<2>::ones([4, 3], &device);
        let train = |net: &mut Net<Mlp>| {
            let loss = net.module().forward(x.clone()).powi_scalar(2).mean();
            let mut grads = loss.backward();
            net.step(&mut grads, 1e-2);
        };
        let mut a = mlp(8);
        a.assign_stable_ids("net");
        train(&mut a);
        // A second process: same init, params and Adam moments restored by name.
        let mut b = mlp(8);
        b.assign_stable_ids("net");
        let store: HashMap<String, NamedTensor> = a.named_params("").into_iter().map(|p| (p.name.clone(), p)).collect();
        b.load_params("", &store).unwrap();
        b.load_optimizer_state(&a.optimizer_state().unwrap()).unwrap();
        train(&mut a);
        train(&mut b);
        assert_eq!(a.named_params(""), b.named_params(""), "the next step is identical");
        assert!(b.load_optimizer_state(b"garbage").is_err());
    }

    #[test]
    fn soft_update_moves_each_parameter_exactly_tau_of_the_way() {
        let online = mlp(1);
        let mut target = mlp(2);
        let before = target.named_params("");
        let goal = online.named_params("");
        let tau = 0.25;
        target.soft_update_toward(&online, tau);
        let after = target.named_params("");
        for ((b, g), a) in before.iter().zip(&goal).zip(&after) {
            for ((&b, &g), &a) in b.values.iter().zip(&g.values).zip(&a.values) {
                let expect = (1.0 - tau) * f64::from(b) + tau * f64::from(g);
                assert!((f64::from(a) - expect).abs() < 1e-6, "{}: {a} vs {expect}", b);
            }
        }
        // tau = 1 copies.
        target.soft_update_toward(&online, 1.0);
        assert_eq!(target.named_params(""), goal);
    }

    #[test]
    fn step_changes_parameters_that_received_gradients() {
        let device = cpu();
        let mut net = mlp(3);
        let before = net.named_params("");
        let x = Tensor::<2>::ones([4, 3], &device);
        let loss = net.module().forward(x).powi_scalar(2).mean();
        let mut grads = loss.backward();
        net.step(&mut grads, 1e-2);
        for (b, a) in before.iter().zip(net.named_params("")) {
            assert_ne!(b.values, a.values, "{} did not move", b.name);
        }
    }

    #[test]
    fn a_filtered_step_moves_only_the_accepted_parameters_as_a_plain_step_would() {
        let device = cpu();
        let x = Tensor::<2>::ones([4, 3], &device);
        let loss = |net: &Net<Mlp>| net.module().forward(x.clone()).powi_scalar(2).mean();
        let mut plain = mlp(4);
        let mut filtered = mlp(4);
        let before = filtered.named_params("");
        net_step(&mut plain, &loss, None);
        net_step(&mut filtered, &loss, Some(&|path: &str| path.starts_with("layers.1.")));
        for ((b, p), f) in before.iter().zip(plain.named_params("")).zip(filtered.named_params("")) {
            if b.name.starts_with("layers.1.") {
                assert_eq!(p.values, f.values, "{}: the accepted parameter steps as in a plain step", b.name);
            } else {
                assert_eq!(b.values, f.values, "{}: a parameter the filter refuses keeps its value", b.name);
            }
        }
    }

    fn net_step(net: &mut Net<Mlp>, loss: &dyn Fn(&Net<Mlp>) -> Tensor<1>, train: Option<&dyn Fn(&str) -> bool>) {
        let mut grads = loss(net).backward();
        match train {
            None => net.step(&mut grads, 1e-2),
            Some(train) => net.step_only(OptimizerSlot::Main, &mut grads, 1e-2, train),
        }
    }

    #[test]
    fn a_soft_update_per_path_uses_each_rate_and_leaves_the_rest() {
        let online = mlp(5);
        let mut target = mlp(6);
        let before = target.named_params("");
        let goal = online.named_params("");
        target.soft_update_each(&online, &|path| if path.ends_with("weight") { Some(1.0) } else { None });
        for ((b, g), a) in before.iter().zip(&goal).zip(target.named_params("")) {
            let expect = if b.name.ends_with("weight") { &g.values } else { &b.values };
            assert_eq!(&a.values, expect, "{}", b.name);
        }
    }

    #[test]
    fn a_target_copy_leaves_the_online_net_trainable() {
        let device = cpu();
        let ln = crate::engine::layers::layer_norm(4, &device);
        let net = Net::new(ln, AdamSettings::default());
        let _target = net.target_copy();
        let x = Tensor::<2>::ones([2, 4], &device).mul_scalar(3.0)
            + Tensor::<2>::from_data(TensorData::new(vec![0.0f32, 1.0, 2.0, 3.0, 1.0, 0.0, 2.0, 5.0], [2, 4]), &device);
        let grads = (net.module().forward(x).mul_scalar(2.0)).powi_scalar(3).sum().backward();
        assert!(net.params_without_grad("", &grads).is_empty());
    }

    #[test]
    fn target_copy_has_the_same_values_and_tracks_no_gradient() {
        let net = mlp(4);
        let target = net.target_copy();
        assert_eq!(net.named_params(""), target.named_params(""));
        let y = target.module().forward(Tensor::ones([1, 3], &cpu()));
        assert!(!y.is_require_grad());
    }

    #[test]
    fn load_rejects_missing_and_misshapen_parameters_without_change() {
        let mut net = mlp(5);
        let before = net.named_params("");
        let mut store: HashMap<String, NamedTensor> =
            mlp(6).named_params("").into_iter().map(|p| (p.name.clone(), p)).collect();
        store.get_mut("layers.1.bias").unwrap().shape = vec![3];
        let err = net.load_params("", &store).unwrap_err();
        assert!(err.to_string().contains("layers.1.bias"), "{err}");
        store.remove("layers.1.bias");
        assert!(matches!(net.load_params("", &store), Err(CheckpointError::Missing(_))));
        assert_eq!(net.named_params(""), before);
    }
}
