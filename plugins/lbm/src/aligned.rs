//! A fixed-length array whose first element lies on a 64-byte boundary (a cache line),
//! for the population arrays.
//!
//! The system allocator hands out large blocks 16 bytes past a page boundary, so in a
//! plain `Vec<f64>` every row that starts at a multiple of eight sites from the array's
//! start begins 16 bytes into a cache line: each 64-byte vector load and store of the
//! AVX-512 kernel then touches two lines, and half of the AVX2 kernel's 32-byte ones.
//! Started on a line, the rows of a block whose x extent is a multiple of eight (f64)
//! or sixteen (f32) sites load and store whole lines on the even step of the in-place
//! pattern and on the writes of the two-array one (docs/lbm.md has the figures).
//!
//! The array is a `Vec` eight (f64) or sixteen (f32) elements longer than asked, and
//! the elements used start where its buffer meets a line. The buffer never grows, so it
//! never moves, and a pointer to the first element used is kept beside it: the slice is
//! made from that pointer and the length, as a `Vec`'s own is. (Through safe
//! sub-slicing each access paid two more bounds checks, and through the buffer's pointer
//! plus the offset one more load, which the mass book's scattered reads of single slots
//! cannot hoist: callgrind counted its fine links at 28.1, 48.6 and 33.5 million
//! instructions over twelve fine steps of the seed's lattice with a plain `Vec`, the
//! sub-slice and the offset.)

use std::ops::{Deref, DerefMut};

/// The alignment of the first element, in bytes.
pub(crate) const LINE: usize = 64;

/// `len` elements of `T` starting on a [`LINE`] boundary (where `T`'s own alignment
/// allows it), read and written as a slice.
pub(crate) struct Aligned<T> {
    buf: Vec<T>,
    /// The first element used, in `buf` (whose heap block never moves).
    ptr: *mut T,
    len: usize,
}

// SAFETY: `ptr` points into `buf`'s heap block, owned by the value and reached only
// through `&self` / `&mut self`, as the `Vec`'s own pointer is
#[allow(unsafe_code)]
unsafe impl<T: Send> Send for Aligned<T> {}
// SAFETY: as for `Send`
#[allow(unsafe_code)]
unsafe impl<T: Sync> Sync for Aligned<T> {}

impl<T: Copy> Aligned<T> {
    /// `len` copies of `value`.
    pub(crate) fn new(value: T, len: usize) -> Self {
        let pad = LINE / std::mem::size_of::<T>().max(1);
        let mut buf = vec![value; len + pad];
        // elements of an alignment that divides the line's: the offset is below `pad`;
        // were it not (an odd element type), the array just starts unaligned
        let off = match buf.as_ptr().align_offset(LINE) {
            off if off < pad => off,
            _ => 0,
        };
        let ptr = buf[off..off + len].as_mut_ptr();
        Self { buf, ptr, len }
    }
}

impl<T> Deref for Aligned<T> {
    type Target = [T];
    #[inline(always)]
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` and `len` are those of a sub-slice of `buf` (set in `new`, never
        // changed; the buffer never grows, so its block never moves), initialised and
        // borrowed with `self`
        #[allow(unsafe_code)]
        unsafe {
            std::slice::from_raw_parts(self.ptr, self.len)
        }
    }
}

impl<T> DerefMut for Aligned<T> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [T] {
        // SAFETY: as for `deref`, borrowed mutably with `self`
        #[allow(unsafe_code)]
        unsafe {
            std::slice::from_raw_parts_mut(self.ptr, self.len)
        }
    }
}

impl<T: Copy> Clone for Aligned<T> {
    fn clone(&self) -> Self {
        // (the buffer is never empty: it holds the padding)
        let mut out = Self::new(self.buf[0], self.len);
        out.copy_from_slice(self);
        out
    }
}

impl<T: PartialEq> PartialEq for Aligned<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<'a, T> IntoIterator for &'a Aligned<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

impl<T: std::fmt::Debug> std::fmt::Debug for Aligned<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every length starts on a line, for f64 and f32, and reads back what was put in:
    /// nothing of the padding shows, and a clone is aligned on its own buffer.
    #[test]
    fn starts_on_a_line_and_holds_its_values() {
        fn check<T: Copy + PartialEq + std::fmt::Debug>(v: T, w: T) {
            for len in [0, 1, 7, 8, 9, 1000, 1 << 20] {
                let mut a = Aligned::new(v, len);
                assert_eq!(a.len(), len);
                assert_eq!(a.as_ptr() as usize % LINE, 0, "len {len}");
                assert!(a.iter().all(|x| *x == v));
                if len > 0 {
                    a[len - 1] = w;
                }
                let b = a.clone();
                assert_eq!(b.as_ptr() as usize % LINE, 0, "clone, len {len}");
                assert_eq!(&*b, &*a);
            }
        }
        check(0.0f64, 2.5);
        check(1.0f32, -3.0);
    }
}
