//! One full SAC update (critic + aux, actor + alpha, target update) per method and update
//! schedule (`paper`, `fused`), at the paper's scale (RGB 9 + events 15 channels, 128 x 128,
//! batch 128, conv4) and at 64 x 64, plus the small scale users train on a CPU (32 x 32,
//! `sac-ae`, batch 32) and a matmul bench of the machine's fp32 peak through burn in the same run.
//! FLOPs per update are counted analytically in `update_gflop` and printed, so GFLOP/s = GFLOP /
//! median time.
//!
//! Filter with criterion's argument, e.g. `cargo bench --bench update_step -- "HAVE paper 64px"`.

use burn::tensor::{Distribution, Tensor};
use criterion::{Criterion, criterion_group};
use mmrl::config::{Study, parse_study};
use mmrl::engine::device::cpu;
use mmrl::engine::kernel_choice::with_im2col_convs;
use mmrl::engine::layers::conv_output_size;
use mmrl::plugins::encoder::conv4::LAYERS;
use mmrl::replay::ReplayBuffer;
use mmrl::sac::Agent;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

const METHODS: [(&str, &str, &str); 5] = [
    ("HAVE", "concat", "have"),
    ("GVE", "concat", "gve"),
    ("LVE", "concat", "lve"),
    ("Transfuser", "transfuser", "gve"),
    ("EFNet", "efnet", "gve"),
];

const SCHEDULES: [&str; 2] = ["paper", "fused"];

/// The bench's study: `encoder` for both modalities, `batch` per update; `fusion` is the body of
/// the `[fusion]` table (`kind = "..."` and any options).
fn study(side: usize, encoder: &str, batch: usize, fusion: &str, value: &str, schedule: &str) -> Study {
    let text = format!(
        "[study]\nname = \"bench\"\nseeds = 1\n[env]\nkind = \"synthetic\"\n\
         [[modality]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n\
         [[modality]]\nkind = \"events\"\nheight = {side}\nwidth = {side}\n\
         [encoder]\nkind = \"{encoder}\"\n\
         [fusion]\n{fusion}\n[value]\nkind = \"{value}\"\n\
         [sac]\nbatch_size = {batch}\nreplay_capacity = 1000\nschedule = \"{schedule}\"\n"
    );
    parse_study(Path::new("bench.toml"), &text).unwrap()
}

/// Conv-stack FLOPs (multiply-adds x 2) of one forward of one modality, batch `b`.
fn conv_gflop(channels_in: usize, side: usize, b: usize) -> f64 {
    let (mut c, mut s, mut flop) = (channels_in, side, 0.0);
    for l in LAYERS {
        s = conv_output_size(s, l.kernel, l.stride).unwrap();
        flop += 2.0 * (c * l.channels * l.kernel * l.kernel * s * s * b) as f64;
        c = l.channels;
    }
    flop += 2.0 * (c * s * s * 50 * b) as f64; // the FC head
    flop / 1e9
}

/// Forward-equivalents per update (a backward counts as about 2 forwards) of each encoder and of
/// the fusion. `fused`: encoders forward 3 times (s with gradient, s' online, s' target) and
/// backward once: 5; the fusion forwards 5 times (actor fusion on s' and s, target fusion on s',
/// critic fusion on s and, for the global transition loss, on s') and backward twice (critic and
/// actor losses): 9. `paper`: encoders forward 6 times (s for the critic, again for the aux
/// losses and again for the actor; s' online for a', again for the aux targets, and target) and
/// backward twice: 10; the fusion forwards 7 times and backward 3 times (critic, aux, actor): 13.
/// Value heads and mixers are < 1 % and not counted.
fn forward_equivalents(schedule: &str) -> (f64, f64) {
    if schedule == "paper" { (10.0, 13.0) } else { (5.0, 9.0) }
}

/// GFLOP of one conv4 update at `side` px, batch 128.
fn update_gflop(side: usize, fusion: &str, schedule: &str) -> f64 {
    let (encoder, fusion_passes) = forward_equivalents(schedule);
    encoder * (conv_gflop(9, side, 128) + conv_gflop(15, side, 128)) + fusion_passes * fusion_gflop(fusion, side, 128)
}

/// Matmul FLOPs of one forward of the attention fusions at their defaults (2 modalities of
/// C = 256 channels), batch `b`; `concat` has none.
///
/// - transfuser: T = 2 x 8^2 = 128 tokens, 2 blocks of q/k/v/out projections (8 T C^2), scores
///   and weighted sum (4 T^2 C) and an MLP of expansion 2 (8 T C^2);
/// - efnet: one EICA block on the N = h x w positions of the last map: projections (8 N C^2),
///   channel attention of 4 heads (4 N C^2 / 4) and an MLP of expansion 4 (16 N C^2).
fn fusion_gflop(fusion: &str, side: usize, b: usize) -> f64 {
    let c = LAYERS[LAYERS.len() - 1].channels as f64;
    let per_sample = match fusion {
        "transfuser" => {
            let t = 2.0 * 64.0;
            2.0 * (16.0 * t * c * c + 4.0 * t * t * c)
        }
        "efnet" => {
            let s = LAYERS.iter().fold(side, |s, l| conv_output_size(s, l.kernel, l.stride).unwrap());
            let n = (s * s) as f64;
            n * c * c * (8.0 + 1.0 + 16.0)
        }
        _ => 0.0,
    };
    per_sample * b as f64 / 1e9
}

fn filled(s: &Study) -> ReplayBuffer {
    let v = &s.variants[0];
    let specs: Vec<_> = v.config.modality.iter().map(|m| m.spec()).collect();
    let mut env = v.config.env.build(&specs, "default").unwrap();
    let spec = env.spec().clone();
    let mut buf = ReplayBuffer::new(&spec.modalities, spec.action.dim(), 1000);
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    buf.start_episode(&env.reset(0));
    for _ in 0..200 {
        let a: Vec<f32> = (0..spec.action.dim()).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let t = env.step(&a);
        buf.push(&a, t.reward, &t.observation, t.terminated, t.truncated);
    }
    buf
}

fn benches(c: &mut Criterion) {
    let device = cpu();
    let n = 2048;
    let a = Tensor::<2>::random([n, n], Distribution::Normal(0.0, 1.0), &device);
    let b = Tensor::<2>::random([n, n], Distribution::Normal(0.0, 1.0), &device);
    println!("matmul {n}^2: {:.1} GFLOP per call", 2.0 * (n as f64).powi(3) / 1e9);
    c.bench_function("matmul 2048x2048 fp32 (peak reference)", |bench| {
        bench.iter(|| a.clone().matmul(b.clone()).into_data())
    });
    // Agents are built inside the bench closure, which criterion calls only for the cases its
    // filter selects.
    // `im2col`: the same update with the conv layer's direct kernels off (the route before them),
    // so both are measured in one run.
    let mut case = |name: String, s: Study, batch: usize| {
        for im2col in [false, true] {
            let name = if im2col { format!("{name} im2col") } else { name.clone() };
            c.bench_function(&name, |bench| {
                let mut agent = Agent::new(&s.variants[0], 0, &device).unwrap();
                let buffer = filled(&s);
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                let mut update = || agent.update(buffer.sample(batch, &mut rng));
                if im2col { bench.iter(|| with_im2col_convs(&mut update)) } else { bench.iter(&mut update) }
            });
        }
    };
    // The mini studies' scale (examples/mini/): the value-level methods on the supplement's
    // fc-concat f^g, the attention fusions at their defaults and at a 4 x 4 token grid.
    for schedule in SCHEDULES {
        for (name, fusion, value) in METHODS {
            let fusion = if fusion == "concat" { "fc-concat" } else { fusion };
            let name = format!("update {name} {schedule} 32px sac-ae batch 32");
            case(name, study(32, "sac-ae", 32, &format!("kind = \"{fusion}\""), value, schedule), 32);
        }
        let name = format!("update Transfuser grid 4 {schedule} 32px sac-ae batch 32");
        case(name, study(32, "sac-ae", 32, "kind = \"transfuser\"\ngrid = 4", "gve", schedule), 32);
    }
    for side in [64, 128] {
        for (name, fusion, value) in METHODS {
            for schedule in SCHEDULES {
                let gflop = update_gflop(side, fusion, schedule);
                println!("update {name} {schedule} at {side}px: {gflop:.0} GFLOP counted");
                case(
                    format!("update {name} {schedule} {side}px batch 128"),
                    study(side, "conv4", 128, &format!("kind = \"{fusion}\""), value, schedule),
                    128,
                );
            }
        }
    }
}

criterion_group! {
    name = update;
    config = Criterion::default().sample_size(10).warm_up_time(std::time::Duration::from_millis(1));
    targets = benches
}

/// criterion's `criterion_main!`, after the heap setting `mmrl`'s own `main` makes
/// ([`mmrl::engine::heap::keep_freed_memory`]), so the bench times what a run does.
fn main() {
    mmrl::engine::heap::keep_freed_memory();
    update();
    Criterion::default().configure_from_args().final_summary();
}
