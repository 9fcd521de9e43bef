//! Names and determinism for the exporter's ONNX files. burn-onnx names every value after its
//! capture-time tensor id (`tensor_123`), which changes from one process (or one export) to the
//! next and tells a reader nothing. This pass renames graph inputs and outputs to the given
//! names, every other value and node to a name by order of appearance, sorts the initializers,
//! and records the producer, so one run exported twice gives byte-identical files.

use std::collections::HashMap;

use onnx_ir::{Message, ModelProto};
use vinecs_runtime::manifest::TensorSpec;

/// Input and output names (and descriptions) of one graph, in the order the forward pass
/// takes and returns them.
pub struct GraphNames {
    pub inputs: Vec<(String, String)>,
    pub outputs: Vec<(String, String)>,
    pub doc: String,
}

impl GraphNames {
    /// Names and descriptions from the manifest's tensor specs.
    pub fn from_specs(inputs: &[TensorSpec], outputs: &[TensorSpec], doc: &str) -> GraphNames {
        let pairs = |specs: &[TensorSpec]| specs.iter().map(|s| (s.name.clone(), s.description.clone())).collect();
        GraphNames { inputs: pairs(inputs), outputs: pairs(outputs), doc: doc.into() }
    }
}

pub fn name_graph(bytes: &[u8], names: &GraphNames) -> anyhow::Result<Vec<u8>> {
    let mut model = ModelProto::parse_from_bytes(bytes)?;
    model.producer_name = "vinecs".into();
    model.producer_version = env!("CARGO_PKG_VERSION").into();
    model.doc_string = names.doc.clone();
    let graph = model.graph.as_mut().ok_or_else(|| anyhow::anyhow!("the exporter wrote no graph"))?;
    anyhow::ensure!(
        graph.input.len() == names.inputs.len() && graph.output.len() == names.outputs.len(),
        "the graph has {} inputs and {} outputs, expected {} and {}",
        graph.input.len(),
        graph.output.len(),
        names.inputs.len(),
        names.outputs.len()
    );
    let initializers: std::collections::HashSet<String> = graph.initializer.iter().map(|t| t.name.clone()).collect();
    let mut renamed: HashMap<String, String> = HashMap::new();
    for (value, (name, doc)) in
        graph.input.iter_mut().zip(&names.inputs).chain(graph.output.iter_mut().zip(&names.outputs))
    {
        renamed.insert(value.name.clone(), name.clone());
        value.name = name.clone();
        value.doc_string = doc.clone();
    }
    let mut next = 0usize;
    let mut rename = |name: &mut String, renamed: &mut HashMap<String, String>| {
        if name.is_empty() || (initializers.contains(name.as_str()) && !name.starts_with("tensor_")) {
            return;
        }
        let new = renamed
            .entry(name.clone())
            .or_insert_with(|| {
                next += 1;
                format!("value_{next}")
            })
            .clone();
        *name = new;
    };
    for (k, node) in graph.node.iter_mut().enumerate() {
        node.name = format!("{}_{k}", node.op_type);
        for name in node.input.iter_mut().chain(node.output.iter_mut()) {
            rename(name, &mut renamed);
        }
    }
    for initializer in graph.initializer.iter_mut() {
        rename(&mut initializer.name, &mut renamed);
    }
    for value in graph.value_info.iter_mut() {
        rename(&mut value.name, &mut renamed);
    }
    graph.initializer.sort_by(|a, b| a.name.cmp(&b.name));
    graph.name = "vinecs".into();
    Ok(model.write_to_bytes()?)
}
