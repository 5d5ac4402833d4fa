//! Run-time dispatch to the widest vectors the CPU has.
//!
//! Code written as loops over fixed-size lanes vectorises by itself; built
//! for the baseline x86-64 it gets SSE2 only. `widest(f)` runs `f` from a
//! copy compiled for AVX-512 or AVX2 when the CPU has them: `f` (or a `Kernel`), and
//! what it inlines, then use the wider registers. No FMA is enabled: Rust does
//! not contract a·b + c, so every copy gives the same bits. `widest_fma`
//! also enables FMA, for code that asks for fused multiply-adds.

/// Work for the wide copies. A closure's body is not always inlined into
/// them (a large one is compiled on its own, for SSE2): a kernel whose
/// `run` is `#[inline(always)]` always is.
pub trait Kernel {
    type Output;
    fn run(self) -> Self::Output;
}

impl<R, F: FnOnce() -> R> Kernel for F {
    type Output = R;
    #[inline(always)]
    fn run(self) -> R {
        self()
    }
}

/// `k.run()` (or `f()`), from its AVX-512 or AVX2 copy where the CPU has
/// the feature.
#[inline(always)]
pub fn widest<K: Kernel>(k: K) -> K::Output {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the feature the copy was compiled for is present.
            return unsafe { avx512(k) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { avx2(k) };
        }
    }
    k.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn avx512<K: Kernel>(k: K) -> K::Output {
    k.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2<K: Kernel>(k: K) -> K::Output {
    k.run()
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
