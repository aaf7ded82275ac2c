//! Run-time choice of AVX2 for the belief update's hot loops: a function is
//! compiled twice, once as is and once with AVX2 enabled, and the CPU decides
//! which runs. Both are the same IEEE operations (AVX only widens the
//! registers; AVX2 adds the integer ones the finiteness checks use; no fused
//! multiply-add is ever formed), so the posteriors are the same bits either
//! way. AVX-512 is left out on purpose: on this project's EPYC its 16-wide
//! square roots and chains ran slower than two 8-wide ones.

/// Defines `fn $name($args) -> $ret` that runs `$body` (a function with that
/// signature, `#[inline(always)]` so that it is compiled into each variant)
/// with AVX2 when the CPU has it, detected at run time, and plainly otherwise;
/// an optional `<const L: usize>` makes both variants generic.
macro_rules! with_avx {
    ($(#[$meta:meta])* fn $name:ident $(<const $g:ident: usize>)? ($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:ident) => {
        $(#[$meta])*
        fn $name $(<const $g: usize>)? ($($arg: $ty),*) $(-> $ret)? {
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            {
                #[target_feature(enable = "avx2")]
                unsafe fn avx $(<const $g: usize>)? ($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2, checked just above.
                    return unsafe { avx($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

pub(crate) use with_avx;
