//! The optimiser of every stage: Adam with PyTorch's epsilon, and one step of a module with
//! its gradient norm and relative update (logged in `losses.csv`).

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use vinecs_models::burn;

use crate::update_stats::{ParameterSnapshot, UpdateStats, gradient_norm};

/// Adam's epsilon: PyTorch's default, as in the paper. burn's default of 1e-5 is larger than
/// many of the gradients that occur here and turns Adam into plain, tiny gradient steps.
pub const ADAM_EPSILON: f32 = 1e-8;

pub fn new_optimizer() -> ModuleOptimizer {
    AdamConfig::new().with_epsilon(ADAM_EPSILON).init()
}

/// One Adam step of `module` with its gradient norm and relative update.
pub fn step_module<M: Module>(
    optimizer: &mut ModuleOptimizer,
    rate: f64,
    module: M,
    grads: &mut burn::tensor::Gradients,
) -> (M, UpdateStats) {
    let g = GradientsParams::from_module(grads, &module);
    let gradient_norm = gradient_norm(&module, &g);
    let before = ParameterSnapshot::of(&module);
    let module = optimizer.step(rate, module, g);
    let update_ratio = before.relative_change(&ParameterSnapshot::of(&module));
    (module, UpdateStats { gradient_norm, update_ratio })
}

/// One step of a network the model may not have (`None`: nothing to step).
pub fn step_present<M: Module>(
    optimizer: &mut ModuleOptimizer,
    rate: f64,
    slot: &mut Option<M>,
    grads: &mut burn::tensor::Gradients,
) -> UpdateStats {
    let Some(module) = slot.take() else { return UpdateStats::default() };
    let (module, stats) = step_module(optimizer, rate, module, grads);
    *slot = Some(module);
    stats
}
