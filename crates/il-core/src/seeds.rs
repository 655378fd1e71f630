//! Seed streams: every random draw of a run comes from the run's seed, through a separate
//! stream per purpose, so that changing one (more eval episodes, say) does not shift the others.

use rand::SeedableRng;

/// The seeded RNG used everywhere: ChaCha8, whose output is specified and portable.
pub type SeededRng = rand::rngs::ChaCha8Rng;

/// What a random draw is for. Each purpose has its own stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stream {
    /// Seeds of the training rollouts' `env.reset`.
    Rollout,
    /// The beta mixing coin of each training step.
    Mixing,
    /// The selector's randomness (uniform sampling, committee masks).
    Selection,
    /// The learner's training (shuffles, dropout masks).
    Training,
    /// Seeds of the held-out evaluation episodes' `env.reset`.
    Evaluation,
    /// Free for users and for initialising learners.
    User(u32),
}

impl Stream {
    fn id(self) -> u64 {
        match self {
            Stream::Rollout => 1,
            Stream::Mixing => 2,
            Stream::Selection => 3,
            Stream::Training => 4,
            Stream::Evaluation => 5,
            Stream::User(k) => 0x1000_0000 + u64::from(k),
        }
    }
}

/// SplitMix64's finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed streams of one run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeedStreams {
    base: u64,
}

impl SeedStreams {
    /// The streams of the run with this seed.
    pub fn new(base: u64) -> Self {
        SeedStreams { base }
    }

    /// The run's seed.
    pub fn base(&self) -> u64 {
        self.base
    }

    /// A 64-bit seed for `(stream, iteration, index)`, e.g. the env seed of episode `index` of
    /// iteration `iteration`. Distinct inputs give unrelated seeds.
    pub fn seed(&self, stream: Stream, iteration: u64, index: u64) -> u64 {
        mix(mix(mix(mix(self.base) ^ stream.id()) ^ iteration) ^ index)
    }

    /// An RNG for `(stream, iteration, index)`.
    pub fn rng(&self, stream: Stream, iteration: u64, index: u64) -> SeededRng {
        SeededRng::seed_from_u64(self.seed(stream, iteration, index))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_deterministic_and_distinct() {
        let s = SeedStreams::new(7);
        assert_eq!(
            s.seed(Stream::Rollout, 3, 0),
            SeedStreams::new(7).seed(Stream::Rollout, 3, 0)
        );
        let seeds = [
            s.seed(Stream::Rollout, 3, 0),
            s.seed(Stream::Evaluation, 3, 0),
            s.seed(Stream::Rollout, 4, 0),
            s.seed(Stream::Rollout, 3, 1),
            SeedStreams::new(8).seed(Stream::Rollout, 3, 0),
        ];
        for i in 0..seeds.len() {
            for j in i + 1..seeds.len() {
                assert_ne!(seeds[i], seeds[j], "seeds {i} and {j} collide");
            }
        }
        assert_eq!(
            s.rng(Stream::Training, 1, 2).next_u64(),
            s.rng(Stream::Training, 1, 2).next_u64()
        );
    }
}
