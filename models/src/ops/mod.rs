//! Differentiable operators of VINECS as burn backend extensions.

pub mod lbs;

pub use lbs::{lbs, lbs_composite};
