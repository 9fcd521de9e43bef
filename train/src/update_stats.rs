//! How much one optimiser step moved a network: the gradient's norm and the update's size
//! relative to the parameters' (`|theta_after - theta_before| / |theta_before|`). Logged per
//! iteration, so a run whose losses do not move the parameters shows it at a glance.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;
use vinecs_models::burn;

/// Every float parameter of a module, flattened in visiting order (host copy).
#[derive(Clone, Debug, Default)]
pub struct ParameterSnapshot {
    values: Vec<f32>,
}

struct Collect<'a> {
    values: &'a mut Vec<f32>,
}

impl ModuleVisitor for Collect<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let data = param.val().detach().into_data();
        self.values.extend(data.iter::<f32>());
    }
}

struct GradientSquares<'a> {
    grads: &'a GradientsParams,
    sum: f64,
}

impl ModuleVisitor for GradientSquares<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            self.sum += g.into_data().iter::<f32>().map(|x| (x as f64) * (x as f64)).sum::<f64>();
        }
    }
}

impl ParameterSnapshot {
    pub fn of<M: Module>(module: &M) -> ParameterSnapshot {
        let mut values = Vec::new();
        module.visit(&mut Collect { values: &mut values });
        ParameterSnapshot { values }
    }

    /// The first parameter (in visiting order) that is NaN or infinite, if any.
    pub fn first_non_finite(&self) -> Option<(usize, f32)> {
        self.first_beyond(f32::INFINITY)
    }

    /// The first parameter (in visiting order) that is not a finite number of at most
    /// `limit` in magnitude, if any.
    pub fn first_beyond(&self, limit: f32) -> Option<(usize, f32)> {
        self.values.iter().copied().enumerate().find(|(_, v)| v.is_nan() || v.abs() > limit)
    }

    /// `|after - self| / |self|` (the absolute change where the parameters are all zero).
    pub fn relative_change(&self, after: &ParameterSnapshot) -> f32 {
        let (mut change, mut norm) = (0f64, 0f64);
        for (a, b) in self.values.iter().zip(&after.values) {
            change += ((b - a) as f64).powi(2);
            norm += (*a as f64).powi(2);
        }
        let change = change.sqrt();
        if norm > 0.0 { (change / norm.sqrt()) as f32 } else { change as f32 }
    }
}

/// The Euclidean norm of a module's gradients over all its float parameters.
pub fn gradient_norm<M: Module>(module: &M, grads: &GradientsParams) -> f32 {
    let mut visitor = GradientSquares { grads, sum: 0.0 };
    module.visit(&mut visitor);
    visitor.sum.sqrt() as f32
}

/// One optimiser step's statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub gradient_norm: f32,
    pub update_ratio: f32,
}
