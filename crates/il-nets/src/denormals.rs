//! The CPU's floating-point state while a net computes: flush-to-zero, as TensorFlow does on CPU
//! (the original code's framework), and clean AVX registers after faer's matrix kernels.
//!
//! Adam's first moment of a parameter whose gradient is exactly zero (a bias behind a dead ReLU)
//! decays by 0.9 per step and becomes subnormal after about 800 steps; x86 arithmetic on subnormal
//! floats takes microcode assists, which slowed FetchReach training several-fold after a few
//! hundred updates (the crate README gives the measurement).
//! The guard sets the SSE control register's flush-to-zero and denormals-are-zero bits for the
//! current thread and restores the previous value when dropped. Results stay deterministic: the
//! same inputs give the same outputs, now with subnormals read and written as zero.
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
