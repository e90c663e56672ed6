//! The whole training loop, end to end: `mmrl::experiment::train` on the highway env with RGB +
//! events (act, env step with rendering, frame stacking, replay, sample, update, the final
//! one-episode evaluation and the run directory's files), timed per call and reported as
//! environment steps per second. Each scale runs twice in the same process: as built, and with the
//! conv layer's direct kernels off (`with_im2col_convs`, the route before them), so the ratio
//! between the two comes from one run.
//!
//! - 32 px: `sac-ae`, batch 32, 150 steps of which 100 with an update (`init_steps = 50`), the
//!   scale of the mini studies; run it with `RAYON_NUM_THREADS=1` for one core.
//! - 64 px: `conv4`, batch 128, 48 steps of which 16 with an update.
//!
//! Episodes are 50 ticks, so the final evaluation costs one 50-tick episode.
//!   cargo bench --bench train_loop -- "32px"

use criterion::{Criterion, Throughput, criterion_group};
use mmrl::config::{Study, parse_study};
use mmrl::engine::kernel_choice::with_im2col_convs;
use mmrl::experiment::train::{TrainOptions, train};
use std::path::Path;
use std::time::{Duration, Instant};

/// (name, side, encoder, batch, steps, init_steps).
const SCALES: [(&str, usize, &str, usize, usize, usize); 2] =
    [("32px sac-ae batch 32", 32, "sac-ae", 32, 150, 50), ("64px conv4 batch 128", 64, "conv4", 128, 48, 32)];

fn study(side: usize, encoder: &str, batch: usize, steps: usize, init_steps: usize) -> Study {
    // The replay must hold a batch (the config check refuses less), also where a run is shorter.
    let capacity = steps.max(batch);
    let text = format!(
        "[study]\nname = \"train-loop\"\nseeds = 1\nsteps = {steps}\neval_every = {steps}\n\
         eval_episodes = 1\nfinal_eval_episodes = 1\ncheckpoint_every = {steps}\n\
         [env]\nkind = \"highway\"\nepisode_length = 50\n\
         [[modality]]\nkind = \"rgb\"\nheight = {side}\nwidth = {side}\n\
         [[modality]]\nkind = \"events\"\nheight = {side}\nwidth = {side}\n\
         [encoder]\nkind = \"{encoder}\"\n[fusion]\nkind = \"fc-concat\"\n[value]\nkind = \"have\"\n\
         [sac]\nbatch_size = {batch}\ninit_steps = {init_steps}\nreplay_capacity = {capacity}\n"
    );
    parse_study(Path::new("train_loop.toml"), &text).expect("the bench's study parses")
}

fn benches(c: &mut Criterion) {
    for (name, side, encoder, batch, steps, init_steps) in SCALES {
        let s = study(side, encoder, batch, steps, init_steps);
        let mut group = c.benchmark_group(format!("train loop {name}"));
        group.throughput(Throughput::Elements(steps as u64));
        for im2col in [false, true] {
            let label = if im2col { "im2col convs" } else { "as built" };
            group.bench_function(label, |bench| {
                bench.iter_custom(|iterations| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iterations {
                        let out = tempfile::tempdir().expect("a temporary directory");
                        let opts = TrainOptions::quiet(out.path());
                        let run = || train(&s, &s.variants[0], "ClearNoon", 0, &opts).expect("the run trains");
                        let start = Instant::now();
                        let summary = if im2col { with_im2col_convs(run) } else { run() };
                        total += start.elapsed();
                        assert_eq!(summary.steps, steps);
                    }
                    total
                })
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = train_loop;
    config = Criterion::default().sample_size(10).warm_up_time(Duration::from_millis(1)).measurement_time(Duration::from_secs(1));
    targets = benches
}

/// criterion's `criterion_main!`, after the heap setting `mmrl`'s own `main` makes
/// ([`mmrl::engine::heap::keep_freed_memory`]), so the bench times what a run does.
fn main() {
    mmrl::engine::heap::keep_freed_memory();
    train_loop();
    Criterion::default().configure_from_args().final_summary();
}
