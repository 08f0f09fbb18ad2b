//! Helpers shared by the bench tests.
pub mod defmt_frames;
