//! Property tests of the fusion invariants (random batch 1..8, modality count 1..4, random
//! widths and values). Each test names its invariant; together with the compliance suite they
//! are what a new fusion or value plugin should satisfy (docs/guides/plugins.md).

use burn::tensor::{Tensor, TensorData};
use mmrl::plugin::registry::{PluginKind, plugins_of};
use mmrl::plugin::{BuildContext, EncodedSpec, FusionConfig, ValueConfig, ValueEstimator, ValueInput, ValueSpec};
use mmrl::plugins::value::direct_mean::DirectMeanConfig;
use mmrl::plugins::value::have::HaveConfig;
use mmrl::plugins::value::local_estimator::LocalEstimator;
use mmrl::plugins::value::mixer_config::MixerConfig;
use mmrl::plugins::value::uni_level::UniLevelConfig;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One random problem: sizes and a seed for the values.
#[derive(Clone, Debug)]
struct Case {
    batch: usize,
    modalities: usize,
    latent: usize,
    action: usize,
    seed: u64,
}

fn cases() -> impl Strategy<Value = Case> {
    (1usize..=8, 1usize..=4, 4usize..=16, 1usize..=3, any::<u64>())
        .prop_map(|(batch, modalities, latent, action, seed)| Case { batch, modalities, latent, action, seed })
}

impl Case {
    fn spec(&self) -> ValueSpec {
        ValueSpec {
            global: self.latent * self.modalities,
            locals: (0..self.modalities).map(|i| (format!("m{i}"), self.latent)).collect(),
            action: self.action,
        }
    }
}

struct Gen {
    rng: ChaCha8Rng,
    ctx: BuildContext,
}

impl Gen {
    fn new(seed: u64) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed), ctx: BuildContext::cpu(seed % 1000) }
    }
    fn tensor<const D: usize>(&mut self, dims: [usize; D], scale: f32) -> Tensor<D> {
        let n = dims.iter().product();
        let v: Vec<f32> = (0..n).map(|_| self.rng.gen_range(-1.0f32..1.0) * scale).collect();
        Tensor::from_data(TensorData::new(v, dims), &self.ctx.device)
    }
    fn input(&mut self, c: &Case, scale: f32) -> ValueInput {
        let spec = c.spec();
        ValueInput {
            global: self.tensor([c.batch, spec.global], scale),
            locals: (0..c.modalities).map(|_| self.tensor([c.batch, c.latent], scale)).collect(),
            action: self.tensor([c.batch, c.action], 1.0),
        }
    }
}

fn values(t: &Tensor<2>) -> Vec<f32> {
    t.clone().into_data().try_to_vec::<f32>().unwrap()
}

fn close(a: &[f32], b: &[f32], tol: f32) -> Result<(), TestCaseError> {
    prop_assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        prop_assert!((x - y).abs() <= tol * (1.0 + x.abs().max(y.abs())), "{} vs {}", x, y);
    }
    Ok(())
}

fn registered_values() -> Vec<(&'static str, Box<dyn ValueConfig>)> {
    plugins_of(PluginKind::Value).into_iter().map(|p| (p.name, toml::from_str(p.example).unwrap())).collect()
}

fn registered_fusions() -> Vec<(&'static str, Box<dyn FusionConfig>)> {
    plugins_of(PluginKind::Fusion).into_iter().map(|p| (p.name, toml::from_str(p.example).unwrap())).collect()
}

fn lve(spec: &ValueSpec, ctx: &BuildContext) -> LocalEstimator {
    LocalEstimator::new(spec, &[32, 32], &MixerConfig::default(), ctx)
}

/// A permutation of 0..d from the case's seed.
fn permutation(d: usize, seed: u64) -> Vec<usize> {
    let mut p: Vec<usize> = (0..d).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed);
    for i in (1..d).rev() {
        p.swap(i, rng.gen_range(0..=i));
    }
    p
}

fn permute<T: Clone>(v: &[T], p: &[usize]) -> Vec<T> {
    p.iter().map(|&i| v[i].clone()).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Invariant 1: LVE and uni-level weights form a probability simplex per sample.
    #[test]
    fn invariant_1_weights_are_a_simplex(c in cases()) {
        let mut g = Gen::new(c.seed);
        let spec = c.spec();
        let input = g.input(&c, 3.0);
        let estimators: Vec<Box<dyn ValueEstimator>> = vec![
            toml::from_str::<Box<dyn ValueConfig>>("kind = \"lve\"").unwrap().build(&spec, &g.ctx).unwrap(),
            toml::from_str::<Box<dyn ValueConfig>>("kind = \"uni-level\"").unwrap().build(&spec, &g.ctx).unwrap(),
        ];
        for (est, expected) in estimators.iter().zip([c.modalities, c.modalities + 1]) {
            let out = est.estimate(&input);
            prop_assert_eq!(out.weights.len(), expected);
            let cols: Vec<Vec<f32>> = out.weights.iter().map(|(_, w)| values(w)).collect();
            for b in 0..c.batch {
                let sum: f32 = cols.iter().map(|col| col[b]).sum();
                prop_assert!(cols.iter().all(|col| col[b] >= 0.0));
                prop_assert!((sum - 1.0).abs() < 1e-5, "row {} sums to {}", b, sum);
            }
        }
    }

    /// Invariant 2: permuting the modalities (latents and local Qs together) leaves Q_LVE,
    /// Q_HAVE, direct-mean and uni-level unchanged.
    #[test]
    fn invariant_2_modality_permutation_leaves_values_unchanged(c in cases()) {
        let mut g = Gen::new(c.seed);
        let spec = c.spec();
        let input = g.input(&c, 2.0);
        let qs: Vec<Tensor<2>> = (0..c.modalities).map(|_| g.tensor([c.batch, 1], 5.0)).collect();
        let q_g = g.tensor([c.batch, 1], 5.0);
        let p = permutation(c.modalities, c.seed);
        let (lat_p, qs_p) = (permute(&input.locals, &p), permute(&qs, &p));

        let local = lve(&spec, &g.ctx);
        let m = local.mixer();
        let q_lve = |lat: &[Tensor<2>], q: &[Tensor<2>]| m.mix(input.global.clone(), &m.weights(input.global.clone(), lat), q);
        let (a, b) = (q_lve(&input.locals, &qs), q_lve(&lat_p, &qs_p));
        close(&values(&a), &values(&b), 1e-5)?;

        let have = HaveConfig::default().module(&spec, &g.ctx).unwrap();
        let hm = have.local().mixer();
        let have_q = |lat: &[Tensor<2>], q: &[Tensor<2>]| {
            let l = hm.mix(input.global.clone(), &hm.weights(input.global.clone(), lat), q);
            have.refuse(input.global.clone(), q_g.clone(), l)
        };
        close(&values(&have_q(&input.locals, &qs)), &values(&have_q(&lat_p, &qs_p)), 1e-5)?;

        let dm = DirectMeanConfig { hidden: vec![32], mixer: MixerConfig::default(), learned_weight: true }.module(&spec, &g.ctx).unwrap();
        close(&values(&dm.refuse(q_g.clone(), a).0), &values(&dm.refuse(q_g.clone(), b).0), 1e-5)?;

        let uni = UniLevelConfig { hidden: vec![32], mixer: MixerConfig::default() }.module(&spec, &g.ctx).unwrap();
        let uni_q = |lat: &[Tensor<2>], q: &[Tensor<2>]| {
            let mut all = vec![q_g.clone()];
            all.extend(q.iter().cloned());
            uni.mix(input.global.clone(), &uni.weights(input.global.clone(), lat), &all)
        };
        close(&values(&uni_q(&input.locals, &qs)), &values(&uni_q(&lat_p, &qs_p)), 1e-5)?;
    }

    /// Invariant 3: with one modality the LVE weight is exactly 1 and Q_LVE = Q_1 + c(f^g).
    #[test]
    fn invariant_3_one_modality_lve_is_the_local_plus_bias(c in cases()) {
        let c = Case { modalities: 1, ..c };
        let mut g = Gen::new(c.seed);
        let spec = c.spec();
        let input = g.input(&c, 3.0);
        let local = lve(&spec, &g.ctx);
        let v = local.values(&input);
        prop_assert!(values(&v.weights).iter().all(|&w| w == 1.0));
        let bias = local.mixer().state_bias(input.global.clone());
        close(&values(&v.mixed.0), &values(&(v.locals[0].0.clone() + bias.clone())), 1e-6)?;
        close(&values(&v.mixed.1), &values(&(v.locals[0].1.clone() + bias)), 1e-6)?;
    }

    /// Invariant 4: direct-mean equals (Q_GVE + Q_LVE) / 2 exactly.
    #[test]
    fn invariant_4_direct_mean_is_the_exact_mean(c in cases()) {
        let mut g = Gen::new(c.seed);
        let spec = c.spec();
        let input = g.input(&c, 3.0);
        let est = toml::from_str::<Box<dyn ValueConfig>>("kind = \"direct-mean\"").unwrap().build(&spec, &g.ctx).unwrap();
        let out = est.estimate(&input);
        let branch = |n: &str| out.branches.iter().find(|b| b.name == n).unwrap().clone();
        let (gve, lve) = (branch("global"), branch("lve"));
        prop_assert_eq!(values(&out.q1), values(&(gve.q1 + lve.q1).div_scalar(2.0)));
        prop_assert_eq!(values(&out.q2), values(&(gve.q2 + lve.q2).div_scalar(2.0)));
    }

    /// Invariant 5: `have` with `monotonic = true` is non-decreasing in Q_GVE and in Q_LVE.
    #[test]
    fn invariant_5_monotonic_have_is_non_decreasing(c in cases(), step in 0.01f32..10.0) {
        let mut g = Gen::new(c.seed);
        let spec = c.spec();
        let global = g.tensor([c.batch, spec.global], 3.0);
        let have = HaveConfig { monotonic: true, ..HaveConfig::default() }.module(&spec, &g.ctx).unwrap();
        let (q_g, q_l) = (g.tensor([c.batch, 1], 20.0), g.tensor([c.batch, 1], 20.0));
        let base = values(&have.refuse(global.clone(), q_g.clone(), q_l.clone()));
        let up_g = values(&have.refuse(global.clone(), q_g.clone().add_scalar(step), q_l.clone()));
        let up_l = values(&have.refuse(global, q_g, q_l.add_scalar(step)));
        for i in 0..c.batch {
            let tol = 1e-5 * (1.0 + base[i].abs());
            prop_assert!(up_g[i] >= base[i] - tol, "Q_GVE +{}: {} -> {}", step, base[i], up_g[i]);
            prop_assert!(up_l[i] >= base[i] - tol, "Q_LVE +{}: {} -> {}", step, base[i], up_l[i]);
        }
    }

    /// Invariant 6: batch independence — each sample's outputs equal those computed for it alone
    /// (every registered value and fusion plugin).
    #[test]
    fn invariant_6_batch_independence(c in cases()) {
        let mut g = Gen::new(c.seed);
        let spec = c.spec();
        let input = g.input(&c, 3.0);
        let row = |t: &Tensor<2>, b: usize| t.clone().slice([b..b + 1, 0..t.dims()[1]]);
        for (name, cfg) in registered_values() {
            let est = cfg.build(&spec, &g.ctx).unwrap();
            let all = est.estimate(&input);
            for b in 0..c.batch {
                let one = est.estimate(&ValueInput {
                    global: row(&input.global, b),
                    locals: input.locals.iter().map(|l| row(l, b)).collect(),
                    action: row(&input.action, b),
                });
                close(&values(&one.q1), &values(&row(&all.q1, b)), 1e-4).map_err(|e| TestCaseError::fail(format!("{name}: {e}")))?;
                close(&values(&one.q2), &values(&row(&all.q2, b)), 1e-4)?;
            }
        }
        let encoded: Vec<EncodedSpec> = (0..c.modalities).map(|i| EncodedSpec { name: format!("m{i}"), map: [16, 3, 3], latent: c.latent }).collect();
        let maps: Vec<Tensor<4>> = (0..c.modalities).map(|_| g.tensor([c.batch, 16, 3, 3], 2.0)).collect();
        for (name, cfg) in registered_fusions() {
            let f = cfg.build(&encoded, &g.ctx).unwrap();
            let all = f.fuse(&maps, &input.locals);
            for b in 0..c.batch {
                let one_maps: Vec<Tensor<4>> = maps.iter().map(|m| m.clone().slice([b..b + 1, 0..16, 0..3, 0..3])).collect();
                let one_lat: Vec<Tensor<2>> = input.locals.iter().map(|l| row(l, b)).collect();
                close(&values(&f.fuse(&one_maps, &one_lat)), &values(&row(&all, b)), 1e-4)
                    .map_err(|e| TestCaseError::fail(format!("{name}: {e}")))?;
            }
        }
    }

    /// Invariant 7: if every local Q equals q, Q_LVE = q + c(f^g) whatever the weights.
    #[test]
    fn invariant_7_equal_locals_give_q_plus_bias(c in cases(), q in -100.0f32..100.0) {
        let mut g = Gen::new(c.seed);
        let spec = c.spec();
        let input = g.input(&c, 3.0);
        let local = lve(&spec, &g.ctx);
        let m = local.mixer();
        let weights = m.weights(input.global.clone(), &input.locals);
        let same: Vec<Tensor<2>> = (0..c.modalities).map(|_| Tensor::full([c.batch, 1], q, &g.ctx.device)).collect();
        let mixed = m.mix(input.global.clone(), &weights, &same);
        let expect = m.state_bias(input.global.clone()).add_scalar(q);
        close(&values(&mixed), &values(&expect), 1e-5)?;
    }

    /// Invariant 8: outputs are finite for inputs up to magnitude 1e4 (softmax paths stable).
    #[test]
    fn invariant_8_finite_for_large_inputs(c in cases(), scale in prop::sample::select(vec![1.0f32, 1e2, 1e3, 1e4])) {
        let mut g = Gen::new(c.seed);
        let spec = c.spec();
        let input = g.input(&c, scale);
        let finite = |t: &Tensor<2>| values(t).iter().all(|v| v.is_finite());
        for (name, cfg) in registered_values() {
            let out = cfg.build(&spec, &g.ctx).unwrap().estimate(&input);
            prop_assert!(finite(&out.q1) && finite(&out.q2), "{} at scale {}", name, scale);
            prop_assert!(out.weights.iter().all(|(_, w)| finite(w)), "{} weights at scale {}", name, scale);
        }
        let encoded: Vec<EncodedSpec> = (0..c.modalities).map(|i| EncodedSpec { name: format!("m{i}"), map: [16, 3, 3], latent: c.latent }).collect();
        let maps: Vec<Tensor<4>> = (0..c.modalities).map(|_| g.tensor([c.batch, 16, 3, 3], scale)).collect();
        for (name, cfg) in registered_fusions() {
            prop_assert!(finite(&cfg.build(&encoded, &g.ctx).unwrap().fuse(&maps, &input.locals)), "{} at scale {}", name, scale);
        }
    }
}

proptest! {
    // Every fusion x every value plugin per case: fewer cases keep the suite quick.
    #![proptest_config(ProptestConfig::with_cases(6))]

    /// Invariant 9: a critic-loss backward reaches every parameter of every plugin (each
    /// registered fusion feeding each registered value estimator).
    #[test]
    fn invariant_9_critic_loss_reaches_every_parameter(c in cases()) {
        let mut g = Gen::new(c.seed);
        let encoded: Vec<EncodedSpec> = (0..c.modalities).map(|i| EncodedSpec { name: format!("m{i}"), map: [16, 3, 3], latent: c.latent }).collect();
        let maps: Vec<Tensor<4>> = (0..c.modalities).map(|_| g.tensor([c.batch, 16, 3, 3], 1.0)).collect();
        let latents: Vec<Tensor<2>> = (0..c.modalities).map(|_| g.tensor([c.batch, c.latent], 1.0)).collect();
        let action = g.tensor([c.batch, c.action], 1.0);
        let target = g.tensor([c.batch, 1], 1.0);
        for (fname, fcfg) in registered_fusions() {
            let fusion = fcfg.build(&encoded, &g.ctx).unwrap();
            let width = fcfg.output_dim(&encoded).unwrap();
            let spec = ValueSpec { global: width, locals: encoded.iter().map(|e| (e.name.clone(), e.latent)).collect(), action: c.action };
            for (vname, vcfg) in registered_values() {
                let value = vcfg.build(&spec, &g.ctx).unwrap();
                let global = fusion.fuse(&maps, &latents);
                let out = value.estimate(&ValueInput { global, locals: latents.clone(), action: action.clone() });
                let loss = (out.q1 - target.clone()).powi_scalar(2).mean() + (out.q2 - target.clone()).powi_scalar(2).mean();
                let grads = loss.backward();
                let missing: Vec<String> = fusion.params_without_grad("fusion", &grads).into_iter().chain(value.params_without_grad("value", &grads)).collect();
                prop_assert!(missing.is_empty(), "{} + {}: no gradient for {:?}", fname, vname, missing);
            }
        }
    }
}
