//! [`FusedAdam`]: burn's Adam computed in one pass over each parameter tensor, bit for bit.
//!
//! burn-optim 0.22.1's Adam makes a dozen element-wise passes per parameter tensor and step
//! (scale and add the first moment, square, scale and add the second, bias corrections, square
//! root, divide, scale by the learning rate, subtract), each reading and writing whole tensors.
//! On the CPU (burn flex, f32) this optimiser does the same arithmetic in one loop: for every
//! element the same IEEE operations in the same order, so every parameter and moment comes out
//! bit-identical to burn's. Nothing is fused into FMAs (Rust never contracts `a * b + c`), and
//! the scalar factors are computed exactly as burn computes them (f32, `powi`, `sqrt`).
//!
//! Its state is burn's own [`AdamState`], so optimiser records (the checkpoints' burnpack
//! bytes) are the same bytes and old checkpoints load unchanged. Where the tensors are not flex
//! `f32` (a GPU backend) or [`with_burn_ops`](super::kernel_choice::with_burn_ops) is in force,
//! the step is burn's Adam itself.

use super::flex::{all_f32, writable};
use super::kernel_choice::burn_ops_forced;
use burn::backend::Flex;
use burn::backend::flex::FlexTensor;
use burn::optim::{Adam, AdamConfig, AdamState, AdaptiveMomentumState, LearningRate, Optimizer};
use burn::tensor::{Device, Tensor, TensorData};

/// Adam (no weight decay, no AMSGrad) whose CPU step is one fused loop; see the module docs.
#[derive(Clone)]
pub struct FusedAdam {
    /// First-moment decay.
    beta_1: f32,
    /// Second-moment decay.
    beta_2: f32,
    /// Denominator epsilon.
    epsilon: f32,
    /// burn's Adam with the same settings, for tensors the fused loop does not take.
    burn: Adam,
}

impl FusedAdam {
    /// The optimiser burn's `AdamConfig` with these settings (and no weight decay, AMSGrad or
    /// gradient clipping) would build.
    pub fn new(beta_1: f32, beta_2: f32, epsilon: f32) -> Self {
        let burn = AdamConfig::new().with_beta_1(beta_1).with_beta_2(beta_2).with_epsilon(epsilon).build();
        Self { beta_1, beta_2, epsilon, burn }
    }

    /// The step's scalars, computed as burn-optim 0.22.1's `AdaptiveMomentum::transform` does.
    fn factors(&self, time: usize, lr: LearningRate) -> StepFactors {
        let time = time as i32;
        let bias_correction2_sqrt = (1.0 - self.beta_2.powi(time)).sqrt();
        StepFactors {
            beta_1: self.beta_1,
            one_minus_beta_1: 1.0 - self.beta_1,
            beta_2: self.beta_2,
            one_minus_beta_2: 1.0 - self.beta_2,
            combined: bias_correction2_sqrt / (1.0 - self.beta_1.powi(time)),
            epsilon: self.epsilon * bias_correction2_sqrt,
            lr: lr as f32,
        }
    }
}

/// The scalars of one step, all `f32` as burn applies them to `f32` tensors.
#[derive(Clone, Copy, Debug)]
struct StepFactors {
    beta_1: f32,
    one_minus_beta_1: f32,
    beta_2: f32,
    one_minus_beta_2: f32,
    /// `sqrt(1 - beta_2^t) / (1 - beta_1^t)`.
    combined: f32,
    /// `epsilon * sqrt(1 - beta_2^t)`.
    epsilon: f32,
    /// The learning rate as the `f32` scalar burn multiplies by.
    lr: f32,
}

impl Optimizer for FusedAdam {
    type State<const D: usize> = AdamState<D>;

    fn step<const D: usize>(
        &self,
        lr: LearningRate,
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<Self::State<D>>,
    ) -> (Tensor<D>, Option<Self::State<D>>) {
        if burn_ops_forced() {
            return self.burn.step(lr, tensor, grad, state);
        }
        match FlexStep::take(tensor, grad, state) {
            Ok(step) => {
                let time = step.moments.as_ref().map_or(1, |m| m.time + 1);
                let (tensor, momentum) = step.run(self.factors(time, lr), time);
                (tensor, Some(AdamState::new(momentum)))
            }
            Err(untaken) => {
                let (tensor, grad, state) = *untaken;
                self.burn.step(lr, tensor, grad, state)
            }
        }
    }

    fn to_device<const D: usize>(state: Self::State<D>, device: &Device) -> Self::State<D> {
        <Adam as Optimizer>::to_device(state, device)
    }
}

/// A step's tensors as flex `f32` buffers: the parameter, its gradient and (after the first
/// step) the two moments with their step count.
struct FlexStep {
    param: FlexTensor,
    grad: FlexTensor,
    moments: Option<FlexMoments>,
}

/// The moments of an [`AdaptiveMomentumState`] as flex tensors.
struct FlexMoments {
    time: usize,
    first: FlexTensor,
    second: FlexTensor,
}

/// What [`FlexStep::take`] hands back when the fused loop cannot take the step.
type Untaken<const D: usize> = Box<(Tensor<D>, Tensor<D>, Option<AdamState<D>>)>;

impl FlexStep {
    /// The flex tensors behind `tensor`, `grad` and `state`, or the inputs back unchanged when
    /// any of them is not a contiguous flex `f32` tensor of the parameter's size (or the state
    /// is AMSGrad's).
    fn take<const D: usize>(
        tensor: Tensor<D>,
        grad: Tensor<D>,
        state: Option<AdamState<D>>,
    ) -> Result<Self, Untaken<D>> {
        let n = tensor.shape().num_elements();
        let usable = |t: &FlexTensor| all_f32(&[t]) && t.as_slice::<f32>().is_some_and(|s| s.len() == n);
        let flex = |t: &Tensor<D>| t.clone().try_into_primitive::<Flex>().ok().filter(usable);
        let (Some(param), Some(g)) = (flex(&tensor), flex(&grad)) else {
            return Err(Box::new((tensor, grad, state)));
        };
        let moments = match &state {
            None => None,
            Some(s) if s.momentum.max_moment_2.is_some() => return Err(Box::new((tensor, grad, state))),
            Some(s) => match (flex(&s.momentum.moment_1), flex(&s.momentum.moment_2)) {
                (Some(first), Some(second)) => Some(FlexMoments { time: s.momentum.time, first, second }),
                _ => return Err(Box::new((tensor, grad, state))),
            },
        };
        // Drop the high-level handles so the buffers are uniquely held and can be updated in place.
        drop((tensor, grad, state));
        Ok(Self { param, grad: g, moments })
    }

    /// The step: the updated parameter and momentum state (step count `time`).
    fn run<const D: usize>(self, f: StepFactors, time: usize) -> (Tensor<D>, AdaptiveMomentumState<D>) {
        let shape = self.param.layout().shape().clone();
        let grad = self.grad.as_slice::<f32>().expect("checked in take");
        let mut param = writable(self.param);
        let (mut first, mut second) = match self.moments {
            Some(m) => (writable(m.first), writable(m.second)),
            None => {
                let first: Vec<f32> = grad.iter().map(|&g| g * f.one_minus_beta_1).collect();
                let second: Vec<f32> = grad.iter().map(|&g| (g * g) * f.one_minus_beta_2).collect();
                let shaped = |v: Vec<f32>| FlexTensor::from_data(TensorData::new(v, shape.clone()));
                (shaped(first), shaped(second))
            }
        };
        let first_step = time == 1;
        let n = grad.len();
        let buffers = AdamBuffers {
            param: &mut param.storage_mut::<f32>()[..n],
            grad,
            first: &mut first.storage_mut::<f32>()[..n],
            second: &mut second.storage_mut::<f32>()[..n],
        };
        fused_update(buffers, f, first_step);
        let tensor = |t: FlexTensor| Tensor::<D>::from_primitive::<Flex>(t);
        (tensor(param), AdaptiveMomentumState::new(time, tensor(first), tensor(second)))
    }
}

/// One step's buffers: the parameter, its gradient and the two moments, all of one length.
struct AdamBuffers<'a> {
    param: &'a mut [f32],
    grad: &'a [f32],
    first: &'a mut [f32],
    second: &'a mut [f32],
}

/// One Adam step over every element, in burn-optim 0.22.1's operation order:
/// `m = m * b1 + g * (1 - b1)`, `v = v * b2 + (g * g) * (1 - b2)` (skipped on the first step,
/// whose moments the caller has set to `g * (1 - b1)` and `(g * g) * (1 - b2)`), then
/// `p = p - ((m * combined) / (sqrt(v) + epsilon)) * lr`. Every operation is a correctly
/// rounded IEEE one, so the vector width (AVX where the CPU has it) does not change a bit.
fn fused_update(b: AdamBuffers, f: StepFactors, first_step: bool) {
    let n = b.param.len();
    assert!(b.grad.len() == n && b.first.len() == n && b.second.len() == n, "Adam buffers of one size");
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: AVX was detected just above.
        unsafe { fused_update_avx(b, f, first_step) };
        return;
    }
    fused_update_portable(b, f, first_step);
}

/// [`fused_update`] compiled for AVX (8 lanes for the square roots and divisions).
///
/// # Safety
/// The CPU must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn fused_update_avx(b: AdamBuffers, f: StepFactors, first_step: bool) {
    fused_update_portable(b, f, first_step);
}

/// The loop of [`fused_update`], inlined into each caller so that it is compiled for the
/// caller's target features.
#[inline(always)]
fn fused_update_portable(b: AdamBuffers, f: StepFactors, first_step: bool) {
    let AdamBuffers { param, grad, first, second } = b;
    let n = param.len();
    let (grad, first, second) = (&grad[..n], &mut first[..n], &mut second[..n]);
    if !first_step {
        for i in 0..n {
            let g = grad[i];
            let m = first[i] * f.beta_1 + g * f.one_minus_beta_1;
            let v = second[i] * f.beta_2 + (g * g) * f.one_minus_beta_2;
            first[i] = m;
            second[i] = v;
            param[i] -= ((m * f.combined) / (v.sqrt() + f.epsilon)) * f.lr;
        }
    } else {
        for i in 0..n {
            param[i] -= ((first[i] * f.combined) / (second[i].sqrt() + f.epsilon)) * f.lr;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    fn values<const D: usize>(t: &Tensor<D>) -> Vec<u32> {
        t.to_data().try_to_vec::<f32>().unwrap().into_iter().map(f32::to_bits).collect()
    }

    /// Gradients with the awkward values: signed zeros, tiny and huge magnitudes, subnormals.
    fn awkward_grad(step: usize) -> Tensor<2> {
        let device = Device::default();
        let base = Tensor::<2>::random([7, 13], Distribution::Normal(0.0, 1.0), &device);
        let mut v = base.to_data().try_to_vec::<f32>().unwrap();
        let specials = [0.0, -0.0, 1e-30, -3e-39, 1e20, -7.5e-8, f32::MIN_POSITIVE];
        for (i, s) in specials.iter().enumerate() {
            let at = (i * 11 + step) % v.len();
            v[at] = *s;
        }
        Tensor::from_data(TensorData::new(v, [7, 13]), &device)
    }

    #[test]
    fn five_steps_are_bit_identical_to_burns_adam() {
        let device = Device::default();
        let fused = FusedAdam::new(0.9, 0.999, 1e-8);
        let burn = AdamConfig::new().with_epsilon(1e-8).build();
        let start = Tensor::<2>::random([7, 13], Distribution::Normal(0.0, 0.5), &device);
        let (mut p_fused, mut p_burn) = (start.clone(), start.clone());
        let (mut s_fused, mut s_burn) = (None, None);
        for step in 0..5 {
            let g = awkward_grad(step);
            let lr = [1e-3, 3e-4, 1e-3, 0.1, 1e-4][step];
            (p_fused, s_fused) = fused.step(lr, p_fused, g.clone(), s_fused);
            (p_burn, s_burn) = burn.step(lr, p_burn, g, s_burn);
            assert_eq!(values(&p_fused), values(&p_burn), "parameters after step {step}");
            let (a, b) = (&s_fused.as_ref().unwrap().momentum, &s_burn.as_ref().unwrap().momentum);
            assert_eq!(a.time, b.time);
            assert_eq!(values(&a.moment_1), values(&b.moment_1), "first moment after step {step}");
            assert_eq!(values(&a.moment_2), values(&b.moment_2), "second moment after step {step}");
        }
    }

    #[test]
    fn the_avx_loop_and_the_portable_loop_agree_bit_for_bit() {
        let n = 1003;
        let wave = |k: f32| (0..n).map(|i| ((i as f32 * k).sin() * 3.0).powi(3)).collect::<Vec<f32>>();
        let (p0, g, m0, v0) =
            (wave(0.37), wave(1.3), wave(0.11), wave(0.53).iter().map(|v| v.abs()).collect::<Vec<_>>());
        let f = FusedAdam::new(0.9, 0.999, 1e-8).factors(4, 3e-4);
        for first_step in [false, true] {
            let (mut pa, mut ma, mut va) = (p0.clone(), m0.clone(), v0.clone());
            let (mut pb, mut mb, mut vb) = (p0.clone(), m0.clone(), v0.clone());
            fused_update(AdamBuffers { param: &mut pa, grad: &g, first: &mut ma, second: &mut va }, f, first_step);
            let portable = AdamBuffers { param: &mut pb, grad: &g, first: &mut mb, second: &mut vb };
            fused_update_portable(portable, f, first_step);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&pa), bits(&pb), "parameters (first step: {first_step})");
            assert_eq!((bits(&ma), bits(&va)), (bits(&mb), bits(&vb)), "moments (first step: {first_step})");
            assert_ne!(bits(&pa), bits(&p0), "the step moved the parameters");
        }
    }

    #[test]
    fn shared_buffers_are_not_written_in_place() {
        let device = Device::default();
        let fused = FusedAdam::new(0.9, 0.999, 1e-8);
        let p = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, -2.0, 3.0], [3]), &device);
        let kept = p.clone();
        let g = Tensor::<1>::from_data(TensorData::new(vec![0.5f32, 0.25, -1.0], [3]), &device);
        let (p1, s) = fused.step(0.1, p, g.clone(), None);
        let kept_state = s.clone();
        let (p2, _) = fused.step(0.1, p1.clone(), g, s);
        assert_eq!(
            kept.to_data().try_to_vec::<f32>().unwrap(),
            vec![1.0, -2.0, 3.0],
            "a shared parameter keeps its values"
        );
        let m = &kept_state.unwrap().momentum;
        assert_eq!(m.time, 1, "a shared state keeps its step count");
        let first: Vec<f32> = [0.5f32, 0.25, -1.0].iter().map(|g| g * (1.0 - 0.9f32)).collect();
        assert_eq!(m.moment_1.to_data().try_to_vec::<f32>().unwrap(), first, "a shared state keeps its first moment");
        assert_ne!(values(&p1), values(&kept), "the first step moved the parameter");
        assert_ne!(values(&p2), values(&p1), "the second step moved it again");
    }

    #[test]
    fn a_strided_gradient_takes_burns_step_with_the_same_values() {
        let device = Device::default();
        let fused = FusedAdam::new(0.9, 0.999, 1e-8);
        let burn = AdamConfig::new().with_epsilon(1e-8).build();
        let p = Tensor::<2>::random([13, 7], Distribution::Normal(0.0, 1.0), &device);
        let g = awkward_grad(0).transpose();
        let (a, sa) = fused.step(1e-3, p.clone(), g.clone(), None);
        let (b, sb) = burn.step(1e-3, p, g.clone(), None);
        assert_eq!(values(&a), values(&b));
        let (a, _) = fused.step(1e-3, a, g.clone(), sa);
        let (b, _) = burn.step(1e-3, b, g, sb);
        assert_eq!(values(&a), values(&b));
    }

    /// A two-layer module: what `ModuleOptimizer` walks in a `Net`.
    #[derive(burn::module::Module, Debug)]
    struct Two {
        a: burn::nn::Linear,
        b: burn::nn::Linear,
    }

    fn two(device: &Device) -> Two {
        let mut rng = crate::engine::InitRng::new(7);
        Two { a: crate::engine::linear(5, 6, &mut rng, device), b: crate::engine::linear(6, 2, &mut rng, device) }
    }

    fn grads(module: &Two, scale: f32) -> burn::optim::GradientsParams {
        let device = module.a.weight.val().device();
        let x: Vec<f32> = (0..15).map(|i| ((i * 7 % 11) as f32 - 5.0) * 0.3 * scale).collect();
        let x = Tensor::<2>::from_data(TensorData::new(x, [3, 5]), &device);
        let y = module.b.forward(module.a.forward(x).tanh()).mul_scalar(scale).sum();
        burn::optim::GradientsParams::from_grads(y.backward(), module)
    }

    #[test]
    fn records_load_both_ways_between_burns_adam_and_this_one() {
        use burn::optim::ModuleOptimizer;
        let device = Device::default().autodiff();
        let ours = || ModuleOptimizer::from(FusedAdam::new(0.9, 0.999, 1e-8));
        let theirs = || AdamConfig::new().with_epsilon(1e-8).init();
        let (mut o, mut t) = (ours(), theirs());
        let mut m_ours = two(&device);
        let mut m_theirs = m_ours.clone();
        for step in 0..3 {
            let scale = 1.0 + step as f32;
            let g = grads(&m_ours, scale);
            m_ours = o.step(1e-3, m_ours, g);
            let g = grads(&m_theirs, scale);
            m_theirs = t.step(1e-3, m_theirs, g);
        }
        let flat = |m: &Two| {
            [m.a.weight.val(), m.b.weight.val()]
                .iter()
                .flat_map(values)
                .chain([m.a.bias.as_ref().unwrap().val(), m.b.bias.as_ref().unwrap().val()].iter().flat_map(values))
                .collect::<Vec<_>>()
        };
        assert_eq!(flat(&m_ours), flat(&m_theirs), "parameters after three steps");
        // Each optimiser's record, loaded into the other kind, takes the step its own would.
        let mut burn_resumed = theirs().from_bytes(o.into_bytes().unwrap()).unwrap();
        let mut ours_resumed = ours().from_bytes(t.into_bytes().unwrap()).unwrap();
        let step = |opt: &mut ModuleOptimizer, m: &Two| {
            let g = grads(m, 4.0);
            flat(&opt.step(1e-3, m.clone(), g))
        };
        let expected = step(&mut o, &m_ours);
        assert_eq!(step(&mut t, &m_theirs), expected, "the fourth step, each on its own state");
        assert_eq!(step(&mut burn_resumed, &m_ours), expected, "burn's Adam resumed from this one's record");
        assert_eq!(step(&mut ours_resumed, &m_theirs), expected, "this Adam resumed from burn's record");
        let fresh = step(&mut ours(), &m_ours);
        assert_ne!(fresh, expected, "a step without the record differs (the check can fail)");
    }
}
