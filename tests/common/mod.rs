pub mod datasets;
pub mod ffi;
pub mod scenes;
