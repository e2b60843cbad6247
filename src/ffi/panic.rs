//! The panic boundary: no panic unwinds into C.
//!
//! Every export wraps its whole body in [`ffi_guard!`]. A panic is caught there, its message is
//! stored as the thread's last error, and the export returns its `on_panic` value (for status
//! functions `BPM_ERROR_INTERNAL`). This relies on `panic = "unwind"`, the default; a build with
//! `panic = "abort"` aborts the process instead.

use super::error::set_last_error;
use std::any::Any;
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Runs `$body` (a block); if it panics, records the panic as the last error and evaluates to
/// `$on_panic` instead.
///
/// The body is asserted unwind-safe: after a panic, nothing it touched is used again, except the
/// thread-local scratch vectors, which every query clears before use.
macro_rules! ffi_guard {
    ($on_panic:expr, $body:block) => {
        match ::std::panic::catch_unwind(::std::panic::AssertUnwindSafe(move || $body)) {
            Ok(value) => value,
            Err(payload) => {
                $crate::ffi::panic::record_panic(payload);
                $on_panic
            }
        }
    };
}
pub(crate) use ffi_guard;

/// The message of a panic payload (`panic!` gives a `&str` or a `String`).
fn payload_message(payload: &(dyn Any + Send)) -> &str {
    if let Some(s) = payload.downcast_ref::<&'static str>() {
        s
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.as_str()
    } else {
        "a panic with a payload that is not a string"
    }
}

/// Records a caught panic as the last error and disposes of its payload.
pub(crate) fn record_panic(payload: Box<dyn Any + Send>) {
    set_last_error(&format!(
        "internal error (a panic was caught at the C boundary; please report it): {}",
        payload_message(payload.as_ref())
    ));
    // Dropping a payload may itself panic; such a second payload is leaked rather than dropped.
    if let Err(second) = catch_unwind(AssertUnwindSafe(move || drop(payload))) {
        std::mem::forget(second);
    }
}

#[cfg(test)]
mod tests {
    use super::super::error::last_error;
    use super::super::status::BpmStatus;

    fn guarded(what: u32) -> BpmStatus {
        ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
            match what {
                0 => BpmStatus::BPM_OK,
                1 => panic!("static message"),
                2 => panic!("formatted message {}", 42),
                3 => std::panic::panic_any(7_u8),
                _ => {
                    let v: Vec<u32> = Vec::new();
                    BpmStatus::from_code(v[what as usize].into()).unwrap()
                }
            }
        })
    }

    #[test]
    fn panics_become_internal_errors() {
        assert_eq!(guarded(0), BpmStatus::BPM_OK);
        assert_eq!(guarded(1), BpmStatus::BPM_ERROR_INTERNAL);
        assert!(last_error().contains("static message"), "{}", last_error());
        assert!(last_error().starts_with("internal error"));
        assert_eq!(guarded(2), BpmStatus::BPM_ERROR_INTERNAL);
        assert!(
            last_error().contains("formatted message 42"),
            "{}",
            last_error()
        );
        assert_eq!(guarded(3), BpmStatus::BPM_ERROR_INTERNAL);
        assert!(last_error().contains("not a string"), "{}", last_error());
        assert_eq!(guarded(9), BpmStatus::BPM_ERROR_INTERNAL);
        assert!(
            last_error().contains("index out of bounds"),
            "{}",
            last_error()
        );
    }

    #[test]
    fn other_return_types() {
        ffi_guard!((), {
            panic!("in a unit function");
        });
        assert!(last_error().contains("in a unit function"));
        let v: u32 = ffi_guard!(0, { 5 });
        assert_eq!(v, 5);
        let v: u32 = ffi_guard!(0, {
            if v == 5 {
                panic!("in a u32 function");
            }
            v
        });
        assert_eq!(v, 0);
    }

    #[test]
    fn payload_whose_drop_panics_is_contained() {
        struct Bomb;
        impl Drop for Bomb {
            fn drop(&mut self) {
                panic!("dropping the payload");
            }
        }
        let st = ffi_guard!(BpmStatus::BPM_ERROR_INTERNAL, {
            std::panic::panic_any(Bomb);
        });
        assert_eq!(st, BpmStatus::BPM_ERROR_INTERNAL);
        assert!(last_error().contains("not a string"));
    }
}
