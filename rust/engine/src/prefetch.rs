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

/// The cache lines of the first `n` elements of `v`'s allocation (at most its capacity): a
/// vector a step clears and pushes a few elements to, whose capacity grew once.
#[inline]
pub fn buffer_head<T>(v: &Vec<T>, n: usize) {
    bytes(v.as_ptr() as *const u8, n.min(v.capacity()) * std::mem::size_of::<T>());
}

/// Every cache line of the value `v` (a trait object too).
#[inline]
pub fn object<T: ?Sized>(v: &T) {
    bytes(v as *const T as *const u8, std::mem::size_of_val(v));
}

/// Every cache line of a rectangle of the row-major grid `s`: `rows` rows of `width`
/// elements, the first starting at element `first`, each `stride` elements after the one
/// before. The rectangle is checked against `s` once; the rows are then asked for line by line
/// without slicing, `⌈row bytes / 64⌉` lines from each row's start plus its last byte's line
/// (which covers every line the row meets, whatever its alignment; elements that are whole
/// aligned lines, tiles, need no last line).
#[inline]
pub fn rect<T>(s: &[T], first: usize, width: usize, stride: usize, rows: usize) {
    if rows == 0 || width == 0 {
        return;
    }
    let end = first + (rows - 1) * stride + width;
    debug_assert!(end <= s.len(), "rectangle ends at {end} of {}", s.len());
    if end > s.len() {
        return;
    }
    let size = std::mem::size_of::<T>();
    let (base, row_bytes, stride_bytes) = (s.as_ptr() as *const u8, width * size, stride * size);
    let lines = row_bytes.div_ceil(64);
    let mut offset = first * size;
    for _ in 0..rows {
        let row = base.wrapping_add(offset);
        for k in 0..lines {
            line(row.wrapping_add(64 * k));
        }
        if !(size.is_multiple_of(64) && std::mem::align_of::<T>() >= 64) {
            line(row.wrapping_add(row_bytes - 1));
        }
        offset += stride_bytes;
    }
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
