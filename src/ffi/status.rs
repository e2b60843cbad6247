//! The status code every fallible export returns.

use std::ffi::{c_char, c_int, CStr};
use std::fmt;

/// What a call did: `BPM_OK` (0) on success, otherwise why it failed.
///
/// The numbers are stable: a value keeps its meaning in every later version, and new reasons get
/// new numbers (13 and up are kept for later). `bpm_last_error_message()` gives the
/// details of the last failure on the calling thread.
///
/// The variants carry their C names, so that the Rust and the C spelling of a status are the same
/// string.
#[repr(C)]
#[allow(non_camel_case_types)]
#[must_use]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BpmStatus {
    /// Success.
    BPM_OK = 0,
    /// A required pointer argument was NULL.
    BPM_ERROR_NULL_POINTER = 1,
    /// An argument is outside its documented range (for example a segment with `tmin > tmax`,
    /// or store parameters out of range).
    BPM_ERROR_INVALID_ARGUMENT = 2,
    /// A coordinate is NaN or infinite, or (for photon centres) beyond `BPM_MAX_COORD`.
    BPM_ERROR_NON_FINITE = 3,
    /// A photon radius is NaN, zero, negative or beyond `BPM_MAX_COORD`.
    BPM_ERROR_INVALID_RADIUS = 4,
    /// A count is too large: more than `BPM_MAX_PHOTONS` photons, or an array whose size in
    /// bytes does not fit the address space.
    BPM_ERROR_COUNT_OVERFLOW = 5,
    /// The output buffer is too small; the count out-parameter holds the size needed.
    BPM_ERROR_BUFFER_TOO_SMALL = 6,
    /// The store kind is not one of the `BPM_STORE_*` constants.
    BPM_ERROR_UNKNOWN_KIND = 7,
    /// A byte stride is too small or not a multiple of 4.
    BPM_ERROR_INVALID_STRIDE = 8,
    /// A callback returned nonzero and the walk stopped.
    BPM_ERROR_CANCELLED = 9,
    /// An internal error (a bug in bpm) was caught at the boundary; the message has details.
    BPM_ERROR_INTERNAL = 10,
    /// An allocation sized by the caller's input failed.
    BPM_ERROR_OUT_OF_MEMORY = 11,
    /// A host callback (the tracer's `intersect` or `occluded`) returned a nonzero status; the
    /// phase was abandoned and the message has the status.
    BPM_ERROR_CALLBACK_FAILED = 12,
    /// A file could not be written; the message has the path and the reason.
    BPM_ERROR_IO = 13,
}

impl BpmStatus {
    /// Every status, in numeric order.
    pub const ALL: [BpmStatus; 14] = [
        BpmStatus::BPM_OK,
        BpmStatus::BPM_ERROR_NULL_POINTER,
        BpmStatus::BPM_ERROR_INVALID_ARGUMENT,
        BpmStatus::BPM_ERROR_NON_FINITE,
        BpmStatus::BPM_ERROR_INVALID_RADIUS,
        BpmStatus::BPM_ERROR_COUNT_OVERFLOW,
        BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL,
        BpmStatus::BPM_ERROR_UNKNOWN_KIND,
        BpmStatus::BPM_ERROR_INVALID_STRIDE,
        BpmStatus::BPM_ERROR_CANCELLED,
        BpmStatus::BPM_ERROR_INTERNAL,
        BpmStatus::BPM_ERROR_OUT_OF_MEMORY,
        BpmStatus::BPM_ERROR_CALLBACK_FAILED,
        BpmStatus::BPM_ERROR_IO,
    ];

    /// The C name of the status, as a NUL-terminated string.
    pub fn c_name(self) -> &'static CStr {
        match self {
            BpmStatus::BPM_OK => c"BPM_OK",
            BpmStatus::BPM_ERROR_NULL_POINTER => c"BPM_ERROR_NULL_POINTER",
            BpmStatus::BPM_ERROR_INVALID_ARGUMENT => c"BPM_ERROR_INVALID_ARGUMENT",
            BpmStatus::BPM_ERROR_NON_FINITE => c"BPM_ERROR_NON_FINITE",
            BpmStatus::BPM_ERROR_INVALID_RADIUS => c"BPM_ERROR_INVALID_RADIUS",
            BpmStatus::BPM_ERROR_COUNT_OVERFLOW => c"BPM_ERROR_COUNT_OVERFLOW",
            BpmStatus::BPM_ERROR_BUFFER_TOO_SMALL => c"BPM_ERROR_BUFFER_TOO_SMALL",
            BpmStatus::BPM_ERROR_UNKNOWN_KIND => c"BPM_ERROR_UNKNOWN_KIND",
            BpmStatus::BPM_ERROR_INVALID_STRIDE => c"BPM_ERROR_INVALID_STRIDE",
            BpmStatus::BPM_ERROR_CANCELLED => c"BPM_ERROR_CANCELLED",
            BpmStatus::BPM_ERROR_INTERNAL => c"BPM_ERROR_INTERNAL",
            BpmStatus::BPM_ERROR_OUT_OF_MEMORY => c"BPM_ERROR_OUT_OF_MEMORY",
            BpmStatus::BPM_ERROR_CALLBACK_FAILED => c"BPM_ERROR_CALLBACK_FAILED",
            BpmStatus::BPM_ERROR_IO => c"BPM_ERROR_IO",
        }
    }

    /// The C name of the status.
    pub fn name(self) -> &'static str {
        // The names are ASCII literals.
        self.c_name().to_str().unwrap_or("BPM_ERROR_INTERNAL")
    }

    /// The status with this number, if there is one.
    pub fn from_code(code: i64) -> Option<BpmStatus> {
        BpmStatus::ALL.into_iter().find(|s| *s as i64 == code)
    }

    /// True for `BPM_OK`.
    pub fn is_ok(self) -> bool {
        self == BpmStatus::BPM_OK
    }
}

impl fmt::Display for BpmStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The name of a status code as a static string, such as `"BPM_ERROR_NULL_POINTER"`;
/// `"BPM_UNKNOWN_STATUS"` for a number that is not a status. The status is taken as an `int`,
/// so any value may be passed. The string is static: never free it.
///
/// Thread safety: may be called from any thread at any time.
#[no_mangle]
pub extern "C" fn bpm_status_name(status: c_int) -> *const c_char {
    crate::ffi::panic::ffi_guard!(c"BPM_UNKNOWN_STATUS".as_ptr(), {
        match BpmStatus::from_code(status.into()) {
            Some(s) => s.c_name().as_ptr(),
            None => c"BPM_UNKNOWN_STATUS".as_ptr(),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_stable() {
        for (k, s) in BpmStatus::ALL.into_iter().enumerate() {
            assert_eq!(s as usize, k, "{s}");
            assert_eq!(BpmStatus::from_code(k as i64), Some(s));
        }
        assert_eq!(BpmStatus::from_code(14), None);
        assert_eq!(BpmStatus::from_code(-1), None);
        assert_eq!(
            std::mem::size_of::<BpmStatus>(),
            std::mem::size_of::<c_int>()
        );
    }

    #[test]
    fn names() {
        let name = |v: c_int| {
            // SAFETY: `bpm_status_name` returns a pointer to a static NUL-terminated string.
            unsafe { CStr::from_ptr(bpm_status_name(v)) }
                .to_str()
                .unwrap()
                .to_owned()
        };
        assert_eq!(name(0), "BPM_OK");
        assert_eq!(name(6), "BPM_ERROR_BUFFER_TOO_SMALL");
        assert_eq!(name(11), "BPM_ERROR_OUT_OF_MEMORY");
        assert_eq!(name(12), "BPM_ERROR_CALLBACK_FAILED");
        assert_eq!(name(13), "BPM_ERROR_IO");
        assert_eq!(name(14), "BPM_UNKNOWN_STATUS");
        assert_eq!(name(-3), "BPM_UNKNOWN_STATUS");
        assert_eq!(
            BpmStatus::BPM_ERROR_CANCELLED.to_string(),
            "BPM_ERROR_CANCELLED"
        );
    }
}
