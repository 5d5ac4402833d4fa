//! Run-time dispatch to the widest vectors the CPU has.
//!
//! Code written as loops over fixed-size lanes vectorises by itself; built
//! for the baseline x86-64 it gets SSE2 only. `widest(f)` runs `f` from a
//! copy compiled for AVX-512 or AVX2 when the CPU has them: `f`, and what
//! it inlines, then use the wider registers. No FMA is enabled: Rust does
//! not contract a·b + c, so every copy gives the same bits. `widest_fma`
//! also enables FMA, for code that asks for fused multiply-adds.

/// `f()`, from its AVX-512 or AVX2 copy where the CPU has the feature.
#[inline(always)]
pub fn widest<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature the copy was compiled for is present.
            return unsafe { avx512(f) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { avx2(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// `f(true)` from a copy compiled for AVX-512 or AVX2 with FMA where the
/// CPU has them (`f` may then call `mul_add`, fused), else `f(false)`.
#[inline(always)]
pub fn widest_fma<R>(f: impl FnOnce(bool) -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("fma") {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the features the copy was compiled for are present.
                return unsafe { avx512_fma(f) };
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: as above.
                return unsafe { avx2_fma(f) };
            }
        }
    }
    f(false)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,fma")]
unsafe fn avx512_fma<R>(f: impl FnOnce(bool) -> R) -> R {
    f(true)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn avx2_fma<R>(f: impl FnOnce(bool) -> R) -> R {
    f(true)
}
