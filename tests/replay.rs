//! The compact replay buffer against a naive reference that stores every transition's full
//! stacks (built with the acting-time FrameStacker), over random episodes.

use mmrl::plugin::{FrameShape, FrameStorage, ModalitySpec, Observation};
use mmrl::replay::{FrameStacker, ReplayBuffer};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

#[derive(Clone, Debug, PartialEq)]
struct Full {
    obs: Vec<Vec<f32>>,
    next: Vec<Vec<f32>>,
    action: Vec<f32>,
    reward: f32,
    terminated: bool,
    truncated: bool,
}

fn specs(stacks: &[usize]) -> Vec<ModalitySpec> {
    let storages = [FrameStorage::U8, FrameStorage::Sparse, FrameStorage::U16, FrameStorage::F32];
    stacks
        .iter()
        .enumerate()
        .map(|(i, &k)| ModalitySpec {
            name: format!("m{i}"),
            kind: "test".into(),
            frame: FrameShape::Image { channels: 1 + i % 2, height: 2, width: 3 },
            stack: k,
            storage: storages[i % 4],
            options: Default::default(),
        })
        .collect()
}

/// A frame whose values each storage keeps exactly.
fn frame(spec: &ModalitySpec, rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..spec.frame_len())
        .map(|_| match spec.storage {
            FrameStorage::U8 => f32::from(rng.r#gen::<u8>()),
            FrameStorage::U16 => f32::from(rng.gen_range(0u16..4000)) / 64.0,
            FrameStorage::Sparse => [0.0, 0.0, 0.0, 1.5, -2.0][rng.gen_range(0..5)],
            FrameStorage::F32 => rng.gen_range(-10.0..10.0),
        })
        .collect()
}

fn observation(specs: &[ModalitySpec], rng: &mut ChaCha8Rng) -> Observation {
    Observation { frames: specs.iter().map(|s| frame(s, rng)).collect() }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn compact_buffer_matches_the_naive_reference(
        stacks in prop::collection::vec(1usize..=4, 1..=4),
        capacity in 1usize..=60,
        episodes in prop::collection::vec(1usize..=40, 1..=8),
        seed in any::<u64>(),
    ) {
        let specs = specs(&stacks);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut buffer = ReplayBuffer::new(&specs, 2, capacity);
        let mut naive: VecDeque<Full> = VecDeque::new();
        let mut stacker = FrameStacker::new(&specs);
        for &len in &episodes {
            let first = observation(&specs, &mut rng);
            buffer.start_episode(&first);
            stacker.reset(&first);
            for t in 0..len {
                let before: Vec<Vec<f32>> = (0..specs.len()).map(|i| stacker.stacked(i)).collect();
                let next = observation(&specs, &mut rng);
                let action = vec![rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)];
                let reward = rng.gen_range(-5.0..5.0);
                let end = t + 1 == len;
                let terminated = end && rng.gen_bool(0.5);
                let truncated = end && !terminated;
                buffer.push(&action, reward, &next, terminated, truncated);
                stacker.push(&next);
                let after = (0..specs.len()).map(|i| stacker.stacked(i)).collect();
                naive.push_back(Full { obs: before, next: after, action, reward, terminated, truncated });
                if naive.len() > capacity {
                    naive.pop_front();
                }
            }
        }
        // The compact buffer holds the newest transitions, all of them unless episodes were
        // shorter than its frame slack allows.
        prop_assert!(buffer.len() <= naive.len());
        let mean_len = episodes.iter().sum::<usize>() as f64 / episodes.len() as f64;
        // Nothing is lost while every frame written still has its slot: one frame per
        // transition plus each episode's first, against the buffer's capacity + capacity / 64
        // + 2 x the largest stack slots. (`naive.len() < capacity` alone is not enough: four
        // short episodes of 42 transitions write 46 frames into 45 slots at capacity 43.)
        let frames = episodes.iter().sum::<usize>() + episodes.len();
        let slots = capacity + capacity / 64 + 2 * stacks.iter().max().copied().unwrap_or(1);
        if mean_len >= 64.0 || frames <= slots {
            prop_assert_eq!(buffer.len(), naive.len());
        }
        let skip = naive.len() - buffer.len();
        for (j, want) in naive.iter().skip(skip).enumerate() {
            let got = buffer.get(j);
            prop_assert_eq!(&got.obs, &want.obs, "obs of transition {}", j);
            prop_assert_eq!(&got.next_obs, &want.next, "next obs of transition {}", j);
            prop_assert_eq!(&got.actions, &want.action);
            prop_assert_eq!(got.rewards[0], want.reward);
            prop_assert_eq!(got.not_terminated[0], if want.terminated { 0.0 } else { 1.0 });
            prop_assert_eq!(got.truncated[0], if want.truncated { 1.0 } else { 0.0 });
        }
    }
}

#[test]
fn stacks_never_cross_an_episode_boundary() {
    let specs = specs(&[3]);
    let mut buffer = ReplayBuffer::new(&specs, 2, 10);
    let obs = |v: f32| Observation { frames: vec![vec![v; 6]] };
    buffer.start_episode(&obs(1.0));
    buffer.push(&[0.0, 0.0], 0.0, &obs(2.0), true, false);
    buffer.start_episode(&obs(7.0));
    buffer.push(&[0.0, 0.0], 0.0, &obs(8.0), false, false);
    let second = buffer.get(1);
    // First transition of episode 2: its stack is [7, 7, 7], never [1, 2, 7].
    assert_eq!(second.obs[0], [vec![7.0; 6], vec![7.0; 6], vec![7.0; 6]].concat());
    assert_eq!(second.next_obs[0], [vec![7.0; 6], vec![7.0; 6], vec![8.0; 6]].concat());
    assert_eq!(buffer.get(0).not_terminated, vec![0.0]);
}

#[test]
fn the_papers_buffer_size() {
    // 100,000 transitions of RGB (u8) + depth (u16) + events (sparse) at 128x128, stacks of 3.
    let img = |kind: &str, channels, storage| ModalitySpec {
        name: kind.into(),
        kind: kind.into(),
        frame: FrameShape::Image { channels, height: 128, width: 128 },
        stack: 3,
        storage,
        options: Default::default(),
    };
    let specs =
        [img("rgb", 3, FrameStorage::U8), img("depth", 1, FrameStorage::U16), img("events", 5, FrameStorage::Sparse)];
    let buffer = ReplayBuffer::new(&specs, 2, 100_000);
    let dense = buffer.bytes_per_transition();
    // RGB 49,152 + depth 32,768 bytes per frame, 1 + 1/64 frames per transition, + the record.
    assert!((dense - (81_920.0 * (1.0 + 1.0 / 64.0) + 46.0)).abs() < 10.0, "{dense}");
    println!("paper buffer: {dense:.0} bytes per transition before events; events add 8 bytes per non-zero");
}
