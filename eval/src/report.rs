//! `RUN/eval/`: `metrics.json`, `per_frame.csv` and `table.md` (laid out like the paper's
//! Tab. 1 / Tab. 2: one row per method, Chamfer = M2S + S2M and the Hausdorff distances, cm;
//! and the vertex error where the ground truth has the template's vertices).

use anyhow::Context;
use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::edge_stretch::EdgeStretch;
use crate::evaluate::{Evaluation, INITIAL};
use crate::metrics::{SAMPLES_PER_SQUARE_METRE, SurfaceMetrics};
use crate::resolution::ResolutionResult;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MetricsFile {
    pub units: String,
    pub frames: usize,
    pub samples_per_square_metre: f32,
    /// Methods in table order.
    pub order: Vec<String>,
    pub methods: BTreeMap<String, SurfaceMetrics>,
    /// Mean vertex error (cm) per method, where the ground truth has the template's vertices
    /// (`correspondence.rs`); empty otherwise.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub vertex_error: BTreeMap<String, f64>,
    /// The same over the vertices labelled `clothing`, where the character has any.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub clothing_vertex_error: BTreeMap<String, f64>,
    /// Per run, the mean fraction of a vertex's weight that moves over the test frames
    /// (`pose_dependence.rs`): 0 for static weights.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub pose_dependence: BTreeMap<String, f64>,
    /// Per method, the 99th percentile and maximum of the posed / canonical edge-length ratio
    /// over every edge of every test frame (`edge_stretch.rs`): a torn garment shows here.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub edge_stretch: BTreeMap<String, EdgeStretch>,
    /// The same over the edges within the `clothing` label, where the character has one.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub clothing_edge_stretch: BTreeMap<String, EdgeStretch>,
    /// The same of the ground truth against the capture's template, where it has its vertices.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_truth_edge_stretch: Option<EdgeStretch>,
}

pub fn metrics_file(evaluation: &Evaluation) -> MetricsFile {
    MetricsFile {
        units: "cm".to_string(),
        frames: evaluation.frames.len(),
        samples_per_square_metre: SAMPLES_PER_SQUARE_METRE,
        order: evaluation.methods.clone(),
        methods: evaluation.methods.iter().map(|m| (m.clone(), evaluation.mean(m))).collect(),
        vertex_error: evaluation
            .methods
            .iter()
            .filter_map(|m| Some((m.clone(), evaluation.mean_vertex_error(m)?)))
            .collect(),
        clothing_vertex_error: evaluation
            .methods
            .iter()
            .filter_map(|m| Some((m.clone(), evaluation.mean_clothing_vertex_error(m)?)))
            .collect(),
        pose_dependence: evaluation.pose_dependence.clone(),
        edge_stretch: evaluation.edge_stretch.clone(),
        clothing_edge_stretch: evaluation.clothing_edge_stretch.clone(),
        ground_truth_edge_stretch: evaluation.ground_truth_edge_stretch,
    }
}

/// `field` as one CSV field (RFC 4180): quoted, its quotes doubled, when it holds a comma, a
/// quote or a line break (method names such as `LBS, given weights` do). Written here: it is
/// the only field that needs it, not worth a CSV crate.
pub(crate) fn csv_field(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

pub fn per_frame_csv(evaluation: &Evaluation) -> String {
    let mut text =
        String::from("frame,method,chamfer,m2s,s2m,hausdorff_m2s,hausdorff_s2m,vertex_error,clothing_vertex_error\n");
    for r in &evaluation.per_frame {
        let m = r.metrics;
        let vertex_error = r.vertex_error.map(|e| format!("{e:.5}")).unwrap_or_default();
        let clothing = r.clothing_vertex_error.map(|e| format!("{e:.5}")).unwrap_or_default();
        text.push_str(&format!(
            "{},{},{:.5},{:.5},{:.5},{:.5},{:.5},{vertex_error},{clothing}\n",
            r.frame,
            csv_field(&r.method),
            m.chamfer,
            m.m2s,
            m.s2m,
            m.hausdorff_m2s,
            m.hausdorff_s2m
        ));
    }
    text
}

/// A markdown table of `rows` (method, metrics), with a column for each of `vertex_errors`'
/// maps (column title, error per method; the best in bold) that has every row's, then one for
/// each of `edge_stretch`'s.
pub fn table(
    title: &str,
    rows: &[(String, SurfaceMetrics)],
    vertex_errors: &[(&str, &BTreeMap<String, f64>)],
    edge_stretch: &[(&str, &BTreeMap<String, EdgeStretch>)],
) -> String {
    let vertex_columns: Vec<_> =
        vertex_errors.iter().filter(|(_, errors)| rows.iter().all(|(name, _)| errors.contains_key(name))).collect();
    let vertex_header: String = vertex_columns.iter().map(|(title, _)| format!(" {title} (cm) |")).collect();
    let vertex_rule = "---:|".repeat(vertex_columns.len());
    let stretch_columns: Vec<_> =
        edge_stretch.iter().filter(|(_, stretch)| rows.iter().all(|(name, _)| stretch.contains_key(name))).collect();
    let stretch_header: String = stretch_columns.iter().map(|(title, _)| format!(" {title} p99 / max |")).collect();
    let stretch_rule = "---:|".repeat(stretch_columns.len());
    let mut text = format!(
        "{title}\n\n| Method | Chamfer (cm) | M2S (cm) | S2M (cm) | Hausdorff M2S (cm) | Hausdorff S2M (cm) |{vertex_header}{stretch_header}\n|---|---:|---:|---:|---:|---:|{vertex_rule}{stretch_rule}\n"
    );
    let bold_if = |value: f64, best: f64| if value == best { format!("**{value:.3}**") } else { format!("{value:.3}") };
    let best = rows.iter().map(|(_, m)| m.chamfer).fold(f64::INFINITY, f64::min);
    let vertex_best: Vec<f64> =
        vertex_columns.iter().map(|(_, errors)| errors.values().copied().fold(f64::INFINITY, f64::min)).collect();
    for (name, m) in rows {
        let vertex: String = vertex_columns
            .iter()
            .zip(&vertex_best)
            .map(|((_, errors), &best)| format!(" {} |", bold_if(errors[name], best)))
            .collect();
        let stretch: String = stretch_columns
            .iter()
            .map(|(_, stretch)| {
                let EdgeStretch { p99, max } = stretch[name];
                format!(" {p99:.2} / {max:.2} |")
            })
            .collect();
        text.push_str(&format!(
            "| {name} | {} | {:.3} | {:.3} | {:.3} | {:.3} |{vertex}{stretch}\n",
            bold_if(m.chamfer, best),
            m.m2s,
            m.s2m,
            m.hausdorff_m2s,
            m.hausdorff_s2m
        ));
    }
    text
}

/// One line under the table: what the edge stretch column means, with the ground truth's own.
pub fn edge_stretch_line(metrics: &MetricsFile) -> String {
    if metrics.edge_stretch.is_empty() {
        return String::new();
    }
    let truth = match metrics.ground_truth_edge_stretch {
        Some(EdgeStretch { p99, max }) => {
            format!("; the ground truth's own against the capture's template: {p99:.2} / {max:.2}")
        }
        None => String::new(),
    };
    format!(
        "\nEdge stretch: the posed / canonical edge-length ratio over every edge and test frame, 99th percentile / maximum (1 = unstretched; a torn garment shows as several), over the whole mesh and, where the character has the parsing label `clothing`, over the edges within it{truth}\n"
    )
}

/// One line under the table: how much each run's weights move over the test frames.
pub fn pose_dependence_line(metrics: &MetricsFile) -> String {
    let runs: Vec<String> =
        metrics.order.iter().filter_map(|m| Some(format!("{m} {:.4}", metrics.pose_dependence.get(m)?))).collect();
    if runs.is_empty() {
        return String::new();
    }
    format!(
        "\nPose dependence of the weights (mean over vertices and test frames of the total-variation distance of a vertex's weights from their mean over the frames; 0 = static): {}\n",
        runs.join(", ")
    )
}

/// The first run at other template resolutions beside its trained one (`trained_vertices`).
pub fn resolution_table(
    metrics: &MetricsFile,
    first_run: &str,
    trained_vertices: usize,
    rows: &[ResolutionResult],
) -> String {
    let mut table = String::from(
        "The same run at other template resolutions (weights queried at the new vertices, no retraining):\n\n| Vertices | Initial Chamfer (cm) | Run Chamfer (cm) |\n|---:|---:|---:|\n",
    );
    table.push_str(&format!(
        "| {trained_vertices} (trained) | {:.3} | {:.3} |\n",
        metrics.methods[INITIAL].chamfer, metrics.methods[first_run].chamfer
    ));
    for r in rows {
        table.push_str(&format!(
            "| {} ({}x) | {:.3} | {:.3} |\n",
            r.vertices, r.factor, r.initial.chamfer, r.run.chamfer
        ));
    }
    table
}

/// `RUN/eval/`: metrics.json, per_frame.csv, table.md (with the resolution table when
/// `resolutions` has rows) and resolutions.json.
pub fn write_report(
    evaluation: &Evaluation,
    dir: &Path,
    capture_name: &str,
    resolutions: &[ResolutionResult],
    trained_vertices: usize,
) -> anyhow::Result<MetricsFile> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    let metrics = metrics_file(evaluation);
    std::fs::write(dir.join("metrics.json"), serde_json::to_string_pretty(&metrics)?)?;
    std::fs::write(dir.join("per_frame.csv"), per_frame_csv(evaluation))?;
    let rows: Vec<(String, SurfaceMetrics)> = metrics.order.iter().map(|m| (m.clone(), metrics.methods[m])).collect();
    let title = format!(
        "Surface error on the {} test frames of {capture_name} (mean over frames; lower is better)",
        evaluation.frames.len()
    );
    let stretch = [("Edge stretch", &metrics.edge_stretch), ("Clothing edge stretch", &metrics.clothing_edge_stretch)];
    let vertex_errors =
        [("Vertex error", &metrics.vertex_error), ("Clothing vertex error", &metrics.clothing_vertex_error)];
    let mut text = table(&title, &rows, &vertex_errors, &stretch);
    text.push_str(&edge_stretch_line(&metrics));
    text.push_str(&pose_dependence_line(&metrics));
    if !resolutions.is_empty() {
        std::fs::write(dir.join("resolutions.json"), serde_json::to_string_pretty(resolutions)?)?;
        text.push_str("\n\n");
        text.push_str(&resolution_table(&metrics, &evaluation.first_run, trained_vertices, resolutions));
    } else if let Err(e) = std::fs::remove_file(dir.join("resolutions.json"))
        && e.kind() != std::io::ErrorKind::NotFound
    {
        anyhow::bail!("{}: cannot remove the last evaluation's file: {e}", dir.join("resolutions.json").display());
    }
    std::fs::write(dir.join("table.md"), text)?;
    Ok(metrics)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluate::FrameResult;

    #[test]
    fn a_method_name_with_a_comma_stays_one_field_of_per_frame_csv() {
        let metrics = SurfaceMetrics { chamfer: 0.1, m2s: 0.05, s2m: 0.05, hausdorff_m2s: 1.0, hausdorff_s2m: 1.0 };
        let row = |method: &str| FrameResult {
            frame: 7,
            method: method.to_string(),
            metrics,
            vertex_error: Some(0.2),
            clothing_vertex_error: None,
        };
        let evaluation = Evaluation {
            frames: vec![7],
            methods: vec!["initial".into(), "LBS, given weights".into(), "a \"quoted\" run".into()],
            first_run: "a \"quoted\" run".into(),
            per_frame: vec![row("initial"), row("LBS, given weights"), row("a \"quoted\" run")],
            surface_distances: Vec::new(),
            pose_dependence: BTreeMap::new(),
            edge_stretch: BTreeMap::new(),
            clothing_edge_stretch: BTreeMap::new(),
            ground_truth_edge_stretch: None,
        };
        let text = per_frame_csv(&evaluation);
        let lines: Vec<&str> = text.lines().collect();
        let columns = lines[0].split(',').count();
        assert_eq!(columns, 9);
        assert_eq!(lines[1], "7,initial,0.10000,0.05000,0.05000,1.00000,1.00000,0.20000,");
        assert_eq!(lines[2], "7,\"LBS, given weights\",0.10000,0.05000,0.05000,1.00000,1.00000,0.20000,");
        assert_eq!(lines[3], "7,\"a \"\"quoted\"\" run\",0.10000,0.05000,0.05000,1.00000,1.00000,0.20000,");
    }
}
