//! Checks on the pointers and sizes callers pass, and the raw reads and writes of their memory.
//!
//! Caller memory is read and written element by element with unaligned accesses: no reference
//! or slice is ever formed over it, so buffers may be uninitialised and need no particular
//! alignment, and a stride may place elements anywhere in the caller's structs.

use super::error::{fail, FfiResult};
use super::status::BpmStatus;

/// `BPM_ERROR_NULL_POINTER` when `p` is NULL.
pub(crate) fn require<T>(p: *const T, name: &str) -> FfiResult<()> {
    if p.is_null() {
        Err(fail(
            BpmStatus::BPM_ERROR_NULL_POINTER,
            format!("`{name}` is NULL"),
        ))
    } else {
        Ok(())
    }
}

/// `BPM_ERROR_NULL_POINTER` when `p` is NULL although `count > 0` elements are to be accessed.
pub(crate) fn require_for<T>(p: *const T, count: usize, name: &str) -> FfiResult<()> {
    if p.is_null() && count > 0 {
        Err(fail(
            BpmStatus::BPM_ERROR_NULL_POINTER,
            format!("`{name}` is NULL but {count} elements are to be accessed"),
        ))
    } else {
        Ok(())
    }
}

/// `BPM_ERROR_COUNT_OVERFLOW` unless `count` elements of `size` bytes fit in one allocation
/// (at most `isize::MAX` bytes).
pub(crate) fn check_extent(count: usize, size: usize, name: &str) -> FfiResult<()> {
    match count.checked_mul(size) {
        Some(bytes) if bytes <= isize::MAX as usize => Ok(()),
        _ => Err(fail(
            BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
            format!("`{name}`: {count} elements of {size} bytes exceed the address space"),
        )),
    }
}

/// Checks a strided input array of `count` elements of `size` bytes: the stride must be a
/// multiple of 4 and at least `size` (or exactly 0 when `zero_ok`, every element being the first
/// one), and the array must fit in the address space.
pub(crate) fn check_strided(
    count: usize,
    stride: usize,
    size: usize,
    zero_ok: bool,
    name: &str,
) -> FfiResult<()> {
    let valid = (stride == 0 && zero_ok) || (stride >= size && stride % 4 == 0);
    if !valid {
        let rule = if zero_ok {
            format!("0 or a multiple of 4 that is at least {size}")
        } else {
            format!("a multiple of 4 that is at least {size}")
        };
        return Err(fail(
            BpmStatus::BPM_ERROR_INVALID_STRIDE,
            format!("the stride of `{name}` is {stride} bytes; it must be {rule}"),
        ));
    }
    if stride > 0 {
        check_extent(count, stride, name)?;
    }
    Ok(())
}

/// Reads a `T` at `base + offset` bytes.
///
/// # Safety
/// `base + offset .. base + offset + size_of::<T>()` must be readable memory of one allocation,
/// holding a valid `T`.
#[inline]
pub(crate) unsafe fn read_at<T: Copy>(base: *const u8, offset: usize) -> T {
    // SAFETY: the caller guarantees the bytes are in one readable allocation and form a valid
    // `T`; the read is unaligned, so no alignment is needed.
    unsafe { base.add(offset).cast::<T>().read_unaligned() }
}

/// Reads element `index` of a strided array.
///
/// # Safety
/// As [`read_at`] with `offset = index * stride`, which the caller has checked with
/// [`check_strided`].
#[inline]
pub(crate) unsafe fn read_strided<T: Copy>(base: *const u8, index: usize, stride: usize) -> T {
    // SAFETY: forwarded to the caller; `index * stride` does not overflow by `check_strided`.
    unsafe { read_at(base, index * stride) }
}

/// Writes `value` to element `index` of the array at `base`.
///
/// # Safety
/// `base` must point to writable memory for at least `index + 1` elements of `T`.
#[inline]
pub(crate) unsafe fn write_at<T>(base: *mut T, index: usize, value: T) {
    // SAFETY: the caller guarantees element `index` is writable; unaligned, so no alignment
    // requirement, and `write` never reads (or drops) the old, possibly uninitialised, value.
    unsafe { base.add(index).write_unaligned(value) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strides() {
        assert!(check_strided(10, 12, 12, false, "c").is_ok());
        assert!(check_strided(10, 32, 12, false, "c").is_ok());
        assert!(check_strided(0, 12, 12, false, "c").is_ok());
        for bad in [0, 4, 8, 13, 14, 15, 18] {
            let e = check_strided(10, bad, 12, false, "c").unwrap_err();
            assert_eq!(e.status, BpmStatus::BPM_ERROR_INVALID_STRIDE, "{bad}");
        }
        assert!(check_strided(10, 0, 4, true, "r").is_ok());
        assert_eq!(
            check_strided(10, 2, 4, true, "r").unwrap_err().status,
            BpmStatus::BPM_ERROR_INVALID_STRIDE
        );
        assert_eq!(
            check_strided(usize::MAX, 12, 12, false, "c")
                .unwrap_err()
                .status,
            BpmStatus::BPM_ERROR_COUNT_OVERFLOW
        );
        assert_eq!(
            check_strided(isize::MAX as usize / 4 + 1, 4, 4, true, "r")
                .unwrap_err()
                .status,
            BpmStatus::BPM_ERROR_COUNT_OVERFLOW
        );
        assert!(check_strided(isize::MAX as usize / 4, 4, 4, true, "r").is_ok());
    }

    #[test]
    fn unaligned_access() {
        let mut bytes = [0u8; 16];
        let value = 1.5f32;
        // SAFETY: bytes 1..5 lie inside `bytes`.
        unsafe { write_at(bytes.as_mut_ptr().add(1).cast::<f32>(), 0, value) };
        // SAFETY: bytes 1..5 lie inside `bytes` and hold an f32.
        let back: f32 = unsafe { read_at(bytes.as_ptr(), 1) };
        assert_eq!(back, value);
    }
}
