//! Software prefetch: asks the cache for memory a loop is about to read.
//!
//! A batch step walks each environment once, so the raster cells a drone's strip and patch read
//! are cold; walked in order, their misses come one after another. Asking for all of them first
//! lets them overlap. A prefetch never faults and changes no value; off x86_64 it does nothing.

/// Every cache line of `s`.
#[inline]
pub fn slice<T>(s: &[T]) {
    bytes(s.as_ptr() as *const u8, std::mem::size_of_val(s));
}

/// Every cache line of `v`'s allocation, its spare capacity included (a vector a step clears
/// and refills).
#[inline]
pub fn buffer<T>(v: &Vec<T>) {
    bytes(v.as_ptr() as *const u8, v.capacity() * std::mem::size_of::<T>());
}

/// Every cache line of the value `v` (a trait object too).
#[inline]
pub fn object<T: ?Sized>(v: &T) {
    bytes(v as *const T as *const u8, std::mem::size_of_val(v));
}

/// Every cache line of the `len` bytes from `base`.
#[inline]
fn bytes(base: *const u8, len: usize) {
    if len == 0 {
        return;
    }
    let start = base as usize;
    let mut line_start = start & !63;
    while line_start < start + len {
        line(base.wrapping_add(line_start.wrapping_sub(start)));
        line_start += 64;
    }
}

/// The cache line holding the start of `v`.
#[inline]
pub fn at<T>(v: &T) {
    line(v as *const T as *const u8);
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
