//! The thread-local last error: a human-readable reason for the last failure on each thread.
//!
//! Exports report failures as a [`Failure`] (a status and a message); [`status_of`] turns it into
//! the returned status and stores the message, prefixed with the function's name, for
//! `bpm_last_error_message()`. Successful calls leave the message alone, like `errno`.

use super::status::BpmStatus;
use std::cell::RefCell;
use std::ffi::{c_char, CString};

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

/// Why an export failed.
#[derive(Debug)]
pub(crate) struct Failure {
    pub status: BpmStatus,
    pub message: String,
}

/// The result of an export's body.
pub(crate) type FfiResult<T> = Result<T, Failure>;

/// A failure with its status and message.
pub(crate) fn fail(status: BpmStatus, message: impl Into<String>) -> Failure {
    Failure {
        status,
        message: message.into(),
    }
}

/// Stores `message` as this thread's last error. NUL bytes, which a C string cannot hold, are
/// replaced.
pub(crate) fn set_last_error(message: &str) {
    let bytes: Vec<u8> = message
        .bytes()
        .map(|b| if b == 0 { b'?' } else { b })
        .collect();
    let text = CString::new(bytes).unwrap_or_default();
    // During thread teardown the slot may be gone; there is nobody left to read it then.
    let _ = LAST_ERROR.try_with(|e| *e.borrow_mut() = text);
}

/// This thread's last error, as an owned string (for Rust callers and tests).
pub fn last_error() -> String {
    LAST_ERROR
        .try_with(|e| e.borrow().to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The status of `result`; on failure, also records `"{function}: {message}"` as the last error.
pub(crate) fn report(function: &str, result: FfiResult<()>) -> BpmStatus {
    match result {
        Ok(()) => BpmStatus::BPM_OK,
        Err(f) => {
            set_last_error(&format!("{function}: {}", f.message));
            f.status
        }
    }
}

/// Runs an export's body and returns its status, recording the message on failure.
pub(crate) fn status_of(function: &str, body: impl FnOnce() -> FfiResult<()>) -> BpmStatus {
    report(function, body())
}

/// A human-readable reason for the last failure of a bpm call on the calling thread, or `""` if
/// no call has failed on this thread since it started or since `bpm_clear_error()`.
///
/// The string belongs to bpm: never free it. It stays valid until the next bpm call on the same
/// thread; copy it to keep it longer. Never returns NULL.
///
/// Thread safety: may be called from any thread; each thread has its own last error, so a
/// failure on one thread never changes the message another thread reads.
#[no_mangle]
pub extern "C" fn bpm_last_error_message() -> *const c_char {
    super::panic::ffi_guard!(c"".as_ptr(), {
        // The pointer stays valid while the CString in this thread's slot is not replaced,
        // which only `set_last_error` and `bpm_clear_error` do, from bpm calls on this thread.
        LAST_ERROR
            .try_with(|e| e.borrow().as_ptr())
            .unwrap_or(c"".as_ptr())
    })
}

/// Resets the calling thread's last error to `""`.
///
/// Thread safety: may be called from any thread; affects the calling thread only.
#[no_mangle]
pub extern "C" fn bpm_clear_error() {
    super::panic::ffi_guard!((), {
        let _ = LAST_ERROR.try_with(|e| *e.borrow_mut() = CString::default());
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::CStr;

    fn message() -> String {
        // SAFETY: the pointer is non-null, NUL-terminated and valid until the next bpm call on
        // this thread; it is copied at once.
        unsafe { CStr::from_ptr(bpm_last_error_message()) }
            .to_str()
            .unwrap()
            .to_owned()
    }

    #[test]
    fn per_thread_and_clearable() {
        bpm_clear_error();
        assert_eq!(message(), "");
        let st = report(
            "bpm_test",
            Err(fail(BpmStatus::BPM_ERROR_INVALID_STRIDE, "stride 5")),
        );
        assert_eq!(st, BpmStatus::BPM_ERROR_INVALID_STRIDE);
        assert_eq!(message(), "bpm_test: stride 5");
        // Success leaves the message.
        assert_eq!(report("bpm_test", Ok(())), BpmStatus::BPM_OK);
        assert_eq!(message(), "bpm_test: stride 5");
        // Another thread sees its own, empty, message.
        assert_eq!(std::thread::spawn(message).join().unwrap(), "");
        bpm_clear_error();
        assert_eq!(message(), "");
        assert_eq!(last_error(), "");
    }

    #[test]
    fn interior_nul_is_replaced() {
        set_last_error("a\0b");
        assert_eq!(message(), "a?b");
    }
}
