//! Node implementations.

pub mod burst;
pub mod fake;
pub mod responder;
pub mod unix;
