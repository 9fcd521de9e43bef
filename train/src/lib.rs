//! Training pipeline of VINECS: character preparation (Sec. 3.1) and the figures that show it.

pub mod figures;
pub mod prepare;
