//! Bulk words of the learner's seeded stream, sixteen ChaCha8 blocks at a time in AVX-512
//! registers: the same words, at the same positions, as `rng.fill` on the stream (rand's
//! `ChaCha8Rng`), for the dropout noise's draws.
//!
//! `ChaCha8Rng` refills its buffer four blocks at a time in AVX2 registers (its AVX-512 code
//! serves the cipher, not the generator): 52 µs for the 33,664 words of one Fetch training step on
//! the 2-core AMD EPYC of 2026-12-25 (crate README, "Benchmarks"), about a tenth of the step.
//! Where the CPU has AVX-512, `cpu::chacha8_blocks16` computes sixteen blocks at once, one per
//! lane. The stream is the generator's: its key (the seed), stream id and position are read from
//! it, the words computed as D. J. Bernstein's ChaCha with 8 rounds defines them (the original
//! layout of a 64-bit block counter and a 64-bit nonce, which rand's generator uses), and the
//! generator is moved past them. Elsewhere the generator fills the words itself.
//! `chacha_tests.rs` checks the words, and the generator's next words, against its own fill at
//! many positions.

use il_core::SeededRng;
use rand::RngExt;

/// Blocks computed together, and the words of a block.
const LANES: usize = 16;
const WORDS: usize = 16;

/// "expand 32-byte k", the first row of every ChaCha state.
const SIGMA: [u32; 4] = [0x6170_7865, 0x3320_646e, 0x7962_2d32, 0x6b20_6574];

/// Fills `out` with the next `out.len()` words of `rng`, as `rng.fill(out)` does, and moves `rng`
/// past them.
#[cfg(test)]
pub(crate) fn fill_words(rng: &mut SeededRng, out: &mut [u32]) {
    let mut filled = 0;
    for_each_word_run(rng, out.len(), |run| {
        out[filled..filled + run.len()].copy_from_slice(run);
        filled += run.len();
    });
}

/// Hands the next `count` words of `rng` to `take` in consecutive runs, in order, as `rng.fill`
/// would write them, and moves `rng` past them; the caller keeps only what it makes of them (no
/// buffer of all the words is filled first).
pub(crate) fn for_each_word_run(rng: &mut SeededRng, count: usize, mut take: impl FnMut(&[u32])) {
    let start = rng.get_word_pos();
    let mut state = [0u32; WORDS];
    state[..4].copy_from_slice(&SIGMA);
    for (word, bytes) in state[4..12].iter_mut().zip(rng.get_seed().chunks_exact(4)) {
        *word = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
    }
    let stream = rng.get_stream();
    state[14] = stream as u32;
    state[15] = (stream >> 32) as u32;
    // The block counter is 64 bits: the generator cycles after 2^64 blocks.
    let mut block = (start / WORDS as u128) as u64;
    let mut skip = (start % WORDS as u128) as usize;
    let mut left = count;
    let mut words = [0u32; LANES * WORDS];
    while left > 0 {
        if crate::cpu::chacha8_blocks16(&state, block, &mut words).is_none() {
            let mut all = vec![0u32; count];
            rng.fill(&mut all[..]);
            take(&all);
            return;
        }
        let n = (LANES * WORDS - skip).min(left);
        take(&words[skip..skip + n]);
        left -= n;
        skip = 0;
        block = block.wrapping_add(LANES as u64);
    }
    rng.set_word_pos(start + count as u128);
}
