//! Node implementations.

pub mod fake;
pub mod responder;
pub mod unix;
