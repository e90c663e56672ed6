use rayon::prelude::*;
use std::time::Instant;
const CHUNK: usize = 1 << 14;
#[inline(always)]
fn passes(v: f32) -> bool { v.is_nan() || v > 0.0 }
fn branchy(y: &mut [f32]) { y.par_chunks_mut(CHUNK).for_each(|c| for v in c { if !passes(*v) { *v = 0.0 } }); }
fn select(y: &mut [f32]) { y.par_chunks_mut(CHUNK).for_each(|c| for v in c { *v = if passes(*v) { *v } else { 0.0 } }); }
fn main() {
    let n = 8_000_000;
    let mut s = 12345u64;
    let base: Vec<f32> = (0..n).map(|_| { s = s.wrapping_mul(6364136223846793005).wrapping_add(1); ((s >> 40) as f32 / 16777216.0) - 0.5 }).collect();
    for round in 0..3 {
        for (name, f) in [("branchy", branchy as fn(&mut [f32])), ("select", select)] {
            let mut best = f64::MAX;
            for _ in 0..5 { let mut y = base.clone(); let t = Instant::now(); f(&mut y); best = best.min(t.elapsed().as_secs_f64()); std::hint::black_box(&y); }
            println!("round {round} {name}: {:.2} ms per 8M values (min of 5)", best * 1e3);
        }
    }
}
