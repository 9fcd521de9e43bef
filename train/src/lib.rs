//! Training pipeline of VINECS: character preparation (Sec. 3.1), the networks' training
//! (Sec. 3.2-3.4) and the run directory that evaluation reads.

pub mod batch_losses;
pub mod batch_sampler;
pub mod canonical_pixels;
pub mod character;
pub mod character_dir;
pub mod character_tensors;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod figures;
pub mod loaded_run;
pub mod loss_log;
pub mod losses;
pub mod model;
pub mod objective;
pub mod optimizer;
pub mod pose_refinement;
pub mod prepare;
pub mod probe;
pub mod run;
pub mod run_dir;
pub mod sampling;
pub mod scans;
pub mod stage;
pub mod still_joints;
pub mod template_refinement;
pub mod test_pose_fitting;
pub mod trainer;
pub mod update_stats;
