//! The bulk words of `chacha.rs` against the seeded stream's own `fill`: the same words, and the
//! stream left where its own fill leaves it, from every kind of position.

use il_core::SeededRng;
use rand::{Rng, RngExt, SeedableRng};

use crate::chacha::fill_words;
use crate::cpu::{Width, capped, widest};

/// A stream of seed `seed` and stream id `stream`, moved to word `position`.
fn stream_at(seed: u64, stream: u64, position: u128) -> SeededRng {
    let mut rng = SeededRng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng.set_word_pos(position);
    rng
}

/// `count` words by `fill_words` and by the stream's own `fill`, each from a stream `make` gives,
/// then the next 40 words each stream gives by its own calls (a `u32`, a `u64`, floats), which
/// shows where it was left.
fn both(make: impl Fn() -> SeededRng, count: usize) -> [(Vec<u32>, Vec<u64>); 2] {
    let (mut ours, mut theirs) = (make(), make());
    let mut a = vec![0u32; count];
    fill_words(&mut ours, &mut a);
    let mut b = vec![0u32; count];
    theirs.fill(&mut b[..]);
    let next = |rng: &mut SeededRng| {
        let mut v = vec![rng.next_u32() as u64, rng.next_u64()];
        v.extend((0..38).map(|_| u64::from(rng.random::<f32>().to_bits())));
        v
    };
    [(a, next(&mut ours)), (b, next(&mut theirs))]
}

#[test]
fn the_words_and_the_stream_after_them_are_the_generators_own() {
    let counts = [0, 1, 3, 15, 16, 17, 63, 64, 65, 255, 256, 257, 1000, 33_664];
    // Block boundaries, a word inside a block, inside the generator's 4-block buffer, just below
    // the 32-bit half of the block counter (the carry into its upper word) and its 64-bit end.
    let positions: [u128; 8] = [0, 5, 16, 37, 64 * 3 + 9, (1 << 36) - 40, (1 << 36) + 7, (1 << 68) - 100];
    for (seed, stream) in [(0, 0), (7, 0), (123_456_789, 3), (u64::MAX, u64::MAX)] {
        for &position in &positions {
            for &count in &counts {
                let [ours, theirs] = both(|| stream_at(seed, stream, position), count);
                assert!(
                    ours == theirs,
                    "seed {seed}, stream {stream}, word {position}, {count} words"
                );
            }
        }
    }
}

#[test]
fn a_stream_part_drawn_by_single_calls_is_continued_in_order() {
    // The generator's buffer half used by single draws, then a bulk fill, then single draws.
    for used in [1, 2, 7, 16, 33, 64, 100] {
        let drawn = || {
            let mut rng = SeededRng::seed_from_u64(11);
            for _ in 0..used {
                rng.next_u32();
            }
            rng
        };
        let [ours, theirs] = both(drawn, 500);
        assert!(ours == theirs, "after {used} single draws");
    }
}

#[test]
fn every_simd_width_gives_the_same_words() {
    let words = |width: Width| {
        capped(width, || {
            let mut rng = stream_at(5, 2, 21);
            let mut out = vec![0u32; 5_000];
            fill_words(&mut rng, &mut out);
            out
        })
    };
    let baseline = words(Width::Baseline);
    for width in [Width::Avx2, Width::Avx512].into_iter().filter(|w| *w <= widest()) {
        assert!(words(width) == baseline, "{width:?}");
    }
}
