//! The CPU's floating-point state and features while a net computes: flush-to-zero, as
//! TensorFlow does on CPU (the original code's framework), clean AVX registers after faer's
//! matrix kernels, the hot loops compiled for AVX-512 or AVX2 where the CPU has them, and
//! burn-flex's matrix product on plain buffers.
//!
//! Adam's first moment of a parameter whose gradient is exactly zero (a bias behind a dead ReLU)
//! decays by 0.9 per step and becomes subnormal after about 800 steps; x86 arithmetic on subnormal
//! floats takes microcode assists, which slowed FetchReach training several-fold after a few
//! hundred updates (the crate README gives the measurement).
//! The guard sets the SSE control register's flush-to-zero and denormals-are-zero bits for the
//! current thread and restores the previous value when dropped. Results stay deterministic: the
//! same inputs give the same outputs, now with subnormals read and written as zero.
//!
//! This is the workspace's one module with `unsafe` code.
#![allow(unsafe_code)]

/// Flush-to-zero and denormals-are-zero on this thread until dropped, from clean AVX registers
/// (x86_64; a no-op elsewhere).
pub(crate) struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

#[cfg(target_arch = "x86_64")]
const FTZ_DAZ: u32 = 0x8040;

impl FlushDenormals {
    /// Sets the flags.
    #[allow(deprecated)]
    pub(crate) fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
            // SAFETY: SSE is part of x86_64. Only the two denormal bits change; rounding and
            // exception masks stay as they were, and Drop restores the register.
            let saved = unsafe { _mm_getcsr() };
            unsafe { _mm_setcsr(saved | FTZ_DAZ) };
            // A net's computation starts with clean AVX registers, whatever ran before it on
            // this thread (faer's products in a selector, say).
            clear_upper_avx();
            FlushDenormals { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        FlushDenormals {}
    }
}

impl Drop for FlushDenormals {
    #[allow(deprecated)]
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: restores the value read in `new`.
            unsafe { std::arch::x86_64::_mm_setcsr(self.saved) };
        }
    }
}

/// Clears the upper halves of the AVX registers (`vzeroupper`) where the CPU has AVX.
///
/// faer's x86 matrix kernels return with them in use. Until something clears them, every
/// legacy-SSE instruction that follows (this crate's scalar float code, built for baseline x86_64,
/// and libm's functions) waits on them: glibc's `expf` took 140 ns a call instead of 8 after one
/// product on the 2-core AMD EPYC build machine (crates/il-nets/README.md, "Benchmarks").
pub(crate) fn clear_upper_avx() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX (checked above). `vzeroupper` zeroes only the registers' upper
        // halves, which hold no value of the code around it (built without AVX).
        unsafe { zero_upper() }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn zero_upper() {
    std::arch::x86_64::_mm256_zeroupper();
}

/// A computation for [`with_simd`]. Only code inlined into the wide copies gets the wider
/// registers, so `run` is `#[inline(always)]`, as is every loop it calls; a closure (or a function
/// passed as one, through its `FnOnce` shim) would be compiled apart, for baseline x86_64, and
/// merely called.
pub(crate) trait Kernel {
    type Output;
    fn run(self) -> Self::Output;
}

/// The SIMD registers a [`Kernel`] runs in, narrowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Width {
    /// Baseline x86_64 (SSE2: four floats), or the target's own build elsewhere.
    Baseline,
    /// AVX2: eight floats.
    Avx2,
    /// AVX-512 (F, VL, BW, DQ): sixteen floats.
    Avx512,
}

/// The widest registers this CPU has (x86_64; [`Width::Baseline`] elsewhere), checked once.
pub(crate) fn widest() -> Width {
    #[cfg(target_arch = "x86_64")]
    {
        static WIDEST: std::sync::OnceLock<Width> = std::sync::OnceLock::new();
        *WIDEST.get_or_init(|| {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("avx512vl") && has!("avx512bw") && has!("avx512dq") {
                Width::Avx512
            } else if has!("avx2") {
                Width::Avx2
            } else {
                Width::Baseline
            }
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    Width::Baseline
}

/// `kernel.run()`, compiled for the widest registers the CPU has: AVX-512 or AVX2 (x86_64), else
/// as the crate is built.
///
/// The crate is built for baseline x86_64, whose SIMD registers hold four floats; in the AVX2
/// copy, loops over a layer's values run eight at a time, in the AVX-512 copy sixteen. The results
/// are the same bits at every width: each float operation is the same IEEE operation at any width,
/// the compiler reorders no float arithmetic and fuses no multiply and add into one rounding
/// (Rust never contracts them, with FMA available or not), and this crate's sums keep their lanes
/// explicitly (`fused::sum_of_squares`). `every_simd_width_gives_the_same_bits` (`fused_tests.rs`)
/// checks it.
pub(crate) fn with_simd<K: Kernel>(kernel: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    match usable() {
        // SAFETY: the CPU has AVX-512 F, VL, BW and DQ (`widest`), the features `avx512` is
        // compiled for.
        Width::Avx512 => return unsafe { avx512(kernel) },
        // SAFETY: the CPU has AVX2 (`widest`), the one feature `avx2` is compiled for.
        Width::Avx2 => return unsafe { avx2(kernel) },
        Width::Baseline => {}
    }
    kernel.run()
}

/// The widest registers this thread may use: the CPU's, no wider than a test's [`capped`].
#[cfg(target_arch = "x86_64")]
fn usable() -> Width {
    widest().min(cap())
}

/// `kernel.run()`, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn avx2<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

/// `kernel.run()`, compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq")]
fn avx512<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}

/// ChaCha's block function with 8 rounds on the sixteen blocks of counters `block` to `block + 15`
/// of `state` (its counter words, 12 and 13, are set here), in AVX-512 registers: `out[16 b + w]`
/// is word `w` of block `block + b`, as the stream gives them. `None` where the CPU (or a test's
/// [`capped`]) has no AVX-512: the stream's own generator is then as fast (`chacha.rs`).
pub(crate) fn chacha8_blocks16(state: &[u32; 16], block: u64, out: &mut [u32; 256]) -> Option<()> {
    #[cfg(target_arch = "x86_64")]
    if usable() == Width::Avx512 {
        // SAFETY: the CPU has AVX-512 F (`widest`), the feature `chacha8_avx512` is compiled for.
        unsafe { chacha8_avx512(state, block, out) };
        return Some(());
    }
    let _ = (state, block, out);
    None
}

/// [`chacha8_blocks16`] on a CPU with AVX-512 F: register `x[w]` holds word `w` of the sixteen
/// blocks, one block per lane, then a 16 x 16 transposition puts each block's words together.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn chacha8_avx512(state: &[u32; 16], block: u64, out: &mut [u32; 256]) {
    use std::arch::x86_64::*;
    let mut x = [_mm512_setzero_si512(); 16];
    for (row, &word) in x.iter_mut().zip(state) {
        *row = _mm512_set1_epi32(word as i32);
    }
    let (mut low, mut high) = ([0u32; 16], [0u32; 16]);
    for l in 0..16 {
        let counter = block.wrapping_add(l as u64);
        low[l] = counter as u32;
        high[l] = (counter >> 32) as u32;
    }
    // SAFETY: each array holds the 64 bytes one unaligned load reads.
    unsafe {
        x[12] = _mm512_loadu_si512(low.as_ptr().cast());
        x[13] = _mm512_loadu_si512(high.as_ptr().cast());
    }
    let initial = x;
    let quarter = |x: &mut [__m512i; 16], [a, b, c, d]: [usize; 4]| {
        x[a] = _mm512_add_epi32(x[a], x[b]);
        x[d] = _mm512_rol_epi32::<16>(_mm512_xor_si512(x[d], x[a]));
        x[c] = _mm512_add_epi32(x[c], x[d]);
        x[b] = _mm512_rol_epi32::<12>(_mm512_xor_si512(x[b], x[c]));
        x[a] = _mm512_add_epi32(x[a], x[b]);
        x[d] = _mm512_rol_epi32::<8>(_mm512_xor_si512(x[d], x[a]));
        x[c] = _mm512_add_epi32(x[c], x[d]);
        x[b] = _mm512_rol_epi32::<7>(_mm512_xor_si512(x[b], x[c]));
    };
    for _ in 0..4 {
        quarter(&mut x, [0, 4, 8, 12]);
        quarter(&mut x, [1, 5, 9, 13]);
        quarter(&mut x, [2, 6, 10, 14]);
        quarter(&mut x, [3, 7, 11, 15]);
        quarter(&mut x, [0, 5, 10, 15]);
        quarter(&mut x, [1, 6, 11, 12]);
        quarter(&mut x, [2, 7, 8, 13]);
        quarter(&mut x, [3, 4, 9, 14]);
    }
    for (row, start) in x.iter_mut().zip(&initial) {
        *row = _mm512_add_epi32(*row, *start);
    }
    // Transposition. After the 32-bit and 64-bit unpacks, 128-bit lane q of `b[4m + c]` holds
    // words 4m..4m+3 of block 4q + c; two rounds of 128-bit lane shuffles gather block j's four
    // pieces (m = 0..3) into one register.
    let mut a = [_mm512_setzero_si512(); 16];
    for k in 0..8 {
        a[2 * k] = _mm512_unpacklo_epi32(x[2 * k], x[2 * k + 1]);
        a[2 * k + 1] = _mm512_unpackhi_epi32(x[2 * k], x[2 * k + 1]);
    }
    let mut b = [_mm512_setzero_si512(); 16];
    for m in 0..4 {
        b[4 * m] = _mm512_unpacklo_epi64(a[4 * m], a[4 * m + 2]);
        b[4 * m + 1] = _mm512_unpackhi_epi64(a[4 * m], a[4 * m + 2]);
        b[4 * m + 2] = _mm512_unpacklo_epi64(a[4 * m + 1], a[4 * m + 3]);
        b[4 * m + 3] = _mm512_unpackhi_epi64(a[4 * m + 1], a[4 * m + 3]);
    }
    for c in 0..4 {
        // 0x88 takes 128-bit lanes 0 and 2 of each operand, 0xdd lanes 1 and 3.
        let s0 = _mm512_shuffle_i32x4::<0x88>(b[c], b[4 + c]);
        let s1 = _mm512_shuffle_i32x4::<0xdd>(b[c], b[4 + c]);
        let s2 = _mm512_shuffle_i32x4::<0x88>(b[8 + c], b[12 + c]);
        let s3 = _mm512_shuffle_i32x4::<0xdd>(b[8 + c], b[12 + c]);
        let blocks = [
            (c, _mm512_shuffle_i32x4::<0x88>(s0, s2)),
            (4 + c, _mm512_shuffle_i32x4::<0x88>(s1, s3)),
            (8 + c, _mm512_shuffle_i32x4::<0xdd>(s0, s2)),
            (12 + c, _mm512_shuffle_i32x4::<0xdd>(s1, s3)),
        ];
        for (j, words) in blocks {
            // SAFETY: block j's 16 words are `out[16 j..16 j + 16]`, inside the 256.
            unsafe { _mm512_storeu_si512(out[16 * j..16 * j + 16].as_mut_ptr().cast(), words) };
        }
    }
}

/// Matrix products of burn-flex's size or more run on every core, as burn-flex 0.22.1's
/// `PARALLEL_THRESHOLD` (`m n k`, the same bits either way).
const BURN_FLEX_PARALLEL: usize = 192 * 192 * 192;

/// `dst = lhs rhs` of row-major `lhs` `[m, k]` and `rhs` `[k, n]` into `dst` `[m, n]`, with the
/// one call to `gemm` that burn-flex 0.22.1 makes for a contiguous `[m, k] x [k, n]` `matmul`
/// (`ops/matmul.rs`: the same strides, scalars and parallelism), so the products are burn's bit
/// for bit (`plain_tests.rs`).
pub(crate) fn burn_flex_product(dst: &mut [f32], lhs: &[f32], rhs: &[f32], m: usize, k: usize, n: usize) {
    assert!(
        lhs.len() == m * k && rhs.len() == k * n && dst.len() == m * n,
        "product of [{m}, {k}] x [{k}, {n}] into {} values, from {} and {}",
        dst.len(),
        lhs.len(),
        rhs.len()
    );
    let parallelism = if m.saturating_mul(n).saturating_mul(k) >= BURN_FLEX_PARALLEL {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the three buffers hold the row-major matrices of these sizes (checked above), with
    // unit column strides and row strides of their widths; `dst` is written, not read
    // (`read_dst` false), and borrows nothing the other two do.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            false,
            lhs.as_ptr(),
            1,
            k as isize,
            rhs.as_ptr(),
            1,
            n as isize,
            0.0f32,
            1.0f32,
            false,
            false,
            false,
            parallelism,
        );
    }
    clear_upper_avx();
}

#[cfg(test)]
thread_local! {
    static CAP: std::cell::Cell<Width> = const { std::cell::Cell::new(Width::Avx512) };
}

/// The widest registers [`with_simd`] may use on this thread (tests narrow it).
#[cfg(all(test, target_arch = "x86_64"))]
fn cap() -> Width {
    CAP.with(|c| c.get())
}

#[cfg(all(not(test), target_arch = "x86_64"))]
fn cap() -> Width {
    Width::Avx512
}

/// Runs `f` on this thread with every [`with_simd`] inside it in registers no wider than `width`
/// (for the tests that compare the widths).
#[cfg(test)]
pub(crate) fn capped<R>(width: Width, f: impl FnOnce() -> R) -> R {
    let before = CAP.with(|c| c.replace(width));
    let out = f();
    CAP.with(|c| c.set(before));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn subnormals_flush_to_zero_inside_the_guard_only() {
        let tiny = std::hint::black_box(f32::MIN_POSITIVE);
        let half = std::hint::black_box(0.5f32);
        assert!((tiny * half) > 0.0, "subnormal results exist outside the guard");
        {
            let _guard = FlushDenormals::new();
            assert_eq!(std::hint::black_box(tiny) * std::hint::black_box(half), 0.0);
        }
        assert!((tiny * half) > 0.0, "the guard restored the register");
    }
}
