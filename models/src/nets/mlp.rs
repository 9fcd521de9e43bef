//! A plain ReLU multilayer perceptron, the body of every network here.

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

#[derive(Module, Debug)]
pub struct Mlp {
    pub layers: Vec<Linear>,
}

impl Mlp {
    /// `input -> hidden x depth -> output`, ReLU between layers, none after the last.
    pub fn new(input: usize, hidden: usize, depth: usize, output: usize, device: &Device) -> Mlp {
        let mut sizes = vec![input];
        sizes.extend(std::iter::repeat_n(hidden, depth));
        sizes.push(output);
        Mlp { layers: sizes.windows(2).map(|w| LinearConfig::new(w[0], w[1]).init(device)).collect() }
    }

    /// Sets the last layer's weights to zero and its bias to `bias`, so that the network
    /// starts as a known constant.
    pub fn with_constant_output(mut self, bias: f32) -> Mlp {
        let last = self.layers.last_mut().expect("an MLP has layers");
        last.weight = Param::from_tensor(last.weight.val().zeros_like());
        last.bias = last.bias.take().map(|b| Param::from_tensor(b.val().zeros_like() + bias));
        self
    }

    /// The width of the output, the last layer's.
    pub fn output_width(&self) -> usize {
        self.layers.last().expect("an MLP has layers").weight.dims()[1]
    }

    pub fn forward<const D: usize>(&self, mut x: Tensor<D>) -> Tensor<D> {
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i < last {
                x = relu(x);
            }
        }
        x
    }
}
