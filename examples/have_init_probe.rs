//! HAVE at initialisation: how large each branch value and H's output are, how much of Q_HAVE the
//! state-dependent term carries, and how much gradient H passes to each branch and to the actor,
//! for the mixers' and H's two initialisations (`pytorch`, the released code's, and
//! `orthogonal`), without and with `monotonic`. Prints a markdown table (means over seeds and a batch of inputs).
//!
//!   cargo run --release --example have_init_probe [-- SEEDS]
//!
//! Inputs stand in for a fresh agent's: f^g and each f^{M_i} are tanh(N(0, 1)) vectors of width
//! 50 (the heads end in LayerNorm -> tanh), actions uniform in [-1, 1]^2, batch 256, all drawn
//! from seeded generators (the same table on every run on a machine).

use burn::tensor::{Tensor, TensorData};
use mmrl::engine::LinearInit;
use mmrl::plugin::{BuildContext, ValueInput, ValueModule, ValueSpec};
use mmrl::plugins::value::have::HaveConfig;
use mmrl::plugins::value::mixer_config::MixerConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const BATCH: usize = 256;
const LATENT: usize = 50;

/// Mean of |x| over every element.
fn mean_abs(x: Tensor<2>) -> f64 {
    f64::from(x.abs().mean().into_data().try_to_vec::<f32>().expect("f32")[0])
}

/// Standard deviation over every element.
fn std(x: Tensor<2>) -> f64 {
    let v: Vec<f32> = x.into_data().try_to_vec::<f32>().expect("f32");
    let m = v.iter().map(|&a| f64::from(a)).sum::<f64>() / v.len() as f64;
    (v.iter().map(|&a| (f64::from(a) - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Row-wise L2 norm, averaged over the batch.
fn mean_row_norm(x: Tensor<2>) -> f64 {
    f64::from(x.powi_scalar(2).sum_dim(1).sqrt().mean().into_data().try_to_vec::<f32>().expect("f32")[0])
}

#[derive(Default)]
struct Probe {
    q_global: f64,
    q_lve: f64,
    q_have: f64,
    state_part: f64,
    dq_dglobal: f64,
    dq_dlve: f64,
    negative_dglobal: f64,
    grad_a_have: f64,
    grad_a_global: f64,
}

/// Share of elements below zero.
fn negative_share(x: Tensor<2>) -> f64 {
    let v: Vec<f32> = x.into_data().try_to_vec::<f32>().expect("f32");
    v.iter().filter(|&&a| a < 0.0).count() as f64 / v.len() as f64
}

fn probe(init: LinearInit, monotonic: bool, seed: u64) -> Probe {
    let ctx = BuildContext::cpu(seed);
    let mixer = MixerConfig { init, ..MixerConfig::default() };
    let cfg = HaveConfig { mixer, hyper: mixer, monotonic, ..HaveConfig::default() };
    let spec = ValueSpec { global: LATENT, locals: vec![("rgb".into(), LATENT), ("events".into(), LATENT)], action: 2 };
    let have = cfg.module(&spec, &ctx).expect("valid sizes");
    let dev = &ctx.device;
    // Inputs from their own seeded generator, so the table is the same on every run.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x0070_726f_6265);
    let mut latent = || {
        let v: Vec<f32> = (0..BATCH * LATENT).map(|_| rng.sample::<f32, _>(StandardNormal).tanh()).collect();
        Tensor::<2>::from_data(TensorData::new(v, [BATCH, LATENT]), dev)
    };
    let global = latent();
    let locals = vec![latent(), latent()];
    let a: Vec<f32> = (0..BATCH * 2).map(|_| rng.gen_range(-1.0..1.0)).collect();
    let action = Tensor::<2>::from_data(TensorData::new(a, [BATCH, 2]), dev).require_grad();
    let input = ValueInput { global: global.clone(), locals, action: action.clone() };
    let out = have.estimate(&input);
    let branch = |name: &str| out.branches.iter().find(|b| b.name == name).expect("branch").q1.clone();
    let (q_global, q_lve) = (branch("global"), branch("lve"));
    let mut p = Probe {
        q_global: std(q_global.clone()),
        q_lve: std(q_lve.clone()),
        q_have: std(out.q1.clone()),
        ..Probe::default()
    };
    // The state-dependent term: H with both branch values at 0.
    let zero = Tensor::<2>::zeros([BATCH, 1], dev);
    p.state_part = mean_abs(have.refuse(global.clone(), zero.clone(), zero)) / mean_abs(out.q1.clone()).max(1e-12);
    // dQ_HAVE / dQ_g and dQ_HAVE / dQ_LVE at the current branch values.
    let qg = q_global.clone().detach().require_grad();
    let ql = q_lve.clone().detach().require_grad();
    let grads = have.refuse(global.clone().detach(), qg.clone(), ql.clone()).sum().backward();
    let dglobal = qg.grad(&grads).expect("grad");
    p.negative_dglobal = negative_share(dglobal.clone());
    p.dq_dglobal = mean_abs(dglobal);
    p.dq_dlve = mean_abs(ql.grad(&grads).expect("grad"));
    // What the actor receives: dQ_HAVE / da, against the global branch's own dQ_g / da (GVE's).
    let grads = out.q1.clone().sum().backward();
    p.grad_a_have = mean_row_norm(action.grad(&grads).expect("grad"));
    let action_g = action.clone().detach().require_grad();
    let out_g = have.estimate(&ValueInput { action: action_g.clone(), ..input });
    let qg_only = out_g.branches.into_iter().find(|b| b.name == "global").expect("branch").q1;
    let grads = qg_only.sum().backward();
    p.grad_a_global = mean_row_norm(action_g.grad(&grads).expect("grad"));
    p
}

fn main() {
    let seeds: u64 = std::env::args().nth(1).map(|s| s.parse().expect("SEEDS is a number")).unwrap_or(20);
    println!("HAVE at initialisation: means over {seeds} seeds, batch {BATCH}, |f^g| = |f^M| = {LATENT}, |A| = 2\n");
    println!(
        "Columns: standard deviations of the branch values and of Q_HAVE over the batch; mean abs of\n\
         H's state-only output H(0, 0; s) over mean abs Q_HAVE; mean abs of H's derivative in each\n\
         branch value and the share of states where the one in Q_g is negative; mean L2 norm over the\n\
         batch of the action gradient the actor gets from Q_HAVE and from the global branch alone.\n"
    );
    println!(
        "| mixers and H | std Q_g | std Q_LVE | std Q_HAVE | H(0, 0; s) / Q_HAVE | dQ_HAVE/dQ_g | share dQ_HAVE/dQ_g < 0 | dQ_HAVE/dQ_LVE | dQ_HAVE/da | dQ_g/da |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (name, init, monotonic) in [
        ("pytorch (default)", LinearInit::Pytorch, false),
        ("orthogonal", LinearInit::Orthogonal, false),
        ("pytorch, monotonic", LinearInit::Pytorch, true),
        ("orthogonal, monotonic", LinearInit::Orthogonal, true),
    ] {
        let mut sum = Probe::default();
        for seed in 0..seeds {
            let p = probe(init, monotonic, seed);
            sum.q_global += p.q_global;
            sum.q_lve += p.q_lve;
            sum.q_have += p.q_have;
            sum.state_part += p.state_part;
            sum.dq_dglobal += p.dq_dglobal;
            sum.dq_dlve += p.dq_dlve;
            sum.negative_dglobal += p.negative_dglobal;
            sum.grad_a_have += p.grad_a_have;
            sum.grad_a_global += p.grad_a_global;
        }
        let n = seeds as f64;
        println!(
            "| {name} | {:.4} | {:.4} | {:.4} | {:.2} | {:.4} | {:.2} | {:.4} | {:.5} | {:.5} |",
            sum.q_global / n,
            sum.q_lve / n,
            sum.q_have / n,
            sum.state_part / n,
            sum.dq_dglobal / n,
            sum.negative_dglobal / n,
            sum.dq_dlve / n,
            sum.grad_a_have / n,
            sum.grad_a_global / n
        );
    }
}
