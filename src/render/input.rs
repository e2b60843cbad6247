//! Why an input was refused: the kind of fault (which the C ABI turns into a status) and one
//! clear line.

use glam::Vec3;
use std::fmt;

/// What is wrong with a refused input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputFault {
    /// A NaN or infinite value.
    NonFinite,
    /// A value outside its documented range (a negative colour, a degenerate camera, ...).
    OutOfRange,
    /// A count or size too large to represent or allocate.
    TooLarge,
    /// More memory than the renderer's memory limit, or than an allocation could get.
    OutOfMemory,
}

/// Why a scene or its render parameters were refused: the kind of fault and one clear line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputError {
    pub fault: InputFault,
    pub message: String,
}

impl InputError {
    pub fn new(fault: InputFault, message: impl Into<String>) -> InputError {
        InputError {
            fault,
            message: message.into(),
        }
    }

    pub(crate) fn non_finite(message: impl Into<String>) -> InputError {
        InputError::new(InputFault::NonFinite, message)
    }

    pub(crate) fn out_of_range(message: impl Into<String>) -> InputError {
        InputError::new(InputFault::OutOfRange, message)
    }

    pub(crate) fn too_large(message: impl Into<String>) -> InputError {
        InputError::new(InputFault::TooLarge, message)
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for InputError {}

/// `what` if it is a finite, non-negative colour.
pub(crate) fn check_colour(v: Vec3, what: &str) -> Result<Vec3, InputError> {
    if !v.is_finite() {
        return Err(InputError::non_finite(format!(
            "{what} {:?} is NaN or infinite",
            v.to_array()
        )));
    }
    if v.min_element() < 0.0 {
        return Err(InputError::out_of_range(format!(
            "{what} {:?} is negative",
            v.to_array()
        )));
    }
    Ok(v)
}

/// `what` if it is a finite, non-negative colour with no channel above `max` (`limit` names
/// the bound in the message).
pub(crate) fn check_colour_at_most(
    v: Vec3,
    what: &str,
    max: f32,
    limit: &str,
) -> Result<Vec3, InputError> {
    check_colour(v, what)?;
    if v.max_element() > max {
        return Err(InputError::out_of_range(format!(
            "{what} {:?} exceeds {limit}",
            v.to_array()
        )));
    }
    Ok(v)
}
