pub mod datasets;
pub mod scenes;
