//! Software prefetch: asks the cache for memory a loop is about to read.
//!
//! A batch step walks each environment once, so the raster cells a drone's strip and patch read
//! are cold; walked in order, their misses come one after another. Asking for all of them first
//! lets them overlap. A prefetch never faults and changes no value; off x86_64 it does nothing.

/// Every cache line of `s`.
#[inline]
pub fn slice<T>(s: &[T]) {
    let (start, bytes) = (s.as_ptr() as *const u8, std::mem::size_of_val(s));
    let mut off = 0;
    while off < bytes {
        line(start.wrapping_add(off));
        off += 64;
    }
    if bytes > 0 {
        line(start.wrapping_add(bytes - 1));
    }
}

#[inline(always)]
fn line(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint: it reads nothing architecturally and cannot fault, whatever
    // the address (here always inside a live slice).
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p as *const i8)
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
