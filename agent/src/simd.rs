//! Run-time choice of AVX for the belief update's hot loops: a function is
//! compiled twice, once as is and once with AVX enabled, and the CPU decides
//! which runs. Both are the same IEEE operations (AVX only widens the
//! registers), so the posteriors are the same bits either way.

/// Defines `fn $name($args) -> $ret` that runs `$body` (a function with that
/// signature, `#[inline(always)]` so that it is compiled into each variant)
/// with AVX when the CPU has it, detected at run time, and plainly otherwise.
macro_rules! with_avx {
    ($(#[$meta:meta])* fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:ident) => {
        $(#[$meta])*
        fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
            {
                #[target_feature(enable = "avx")]
                unsafe fn avx($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx") {
                    // SAFETY: the CPU has AVX, checked just above.
                    return unsafe { avx($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

pub(crate) use with_avx;
