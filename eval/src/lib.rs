//! Evaluation of VINECS characters (Sec. 4): surface metrics of posed meshes against
//! ground-truth surfaces on held-out frames, the paper's tables and figures.

pub mod correspondence;
pub mod edge_stretch;
pub mod evaluate;
pub mod figures;
pub mod metrics;
pub mod pose_coverage;
pub mod pose_dependence;
pub mod pose_error;
pub mod report;
pub mod resolution;
