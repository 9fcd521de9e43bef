//! Training's own PNG figures: the losses over the stages and the pose corrections per joint
//! (the figures of meshes are `vinecs_figures`').

use vinecs_figures::labels;

/// `losses.png`: each loss term, the stepped network's gradient norm and its relative update
/// against the iteration (log scale), one panel per series that was ever non-zero, the four
/// stages one after another on the x axis.
pub fn plot_losses(records: &[crate::loss_log::LossRecord], path: &std::path::Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    labels::ensure_font();
    type Series = Box<dyn Fn(&crate::loss_log::LossRecord) -> f32>;
    let mut terms: Vec<(String, Series)> = crate::config::LossTerm::ALL
        .into_iter()
        .map(|term| {
            (term.name().replace('_', " "), Box::new(move |r: &crate::loss_log::LossRecord| r.term(term)) as Series)
        })
        .collect();
    terms.push(("total".into(), Box::new(|r| r.total)));
    terms.push(("gradient norm of the stepped network".into(), Box::new(|r| r.gradient_norm)));
    terms.push(("update / parameter norm".into(), Box::new(|r| r.update_ratio)));
    terms.push(("mean pose correction (degrees)".into(), Box::new(|r| r.pose_correction)));
    let shown: Vec<_> = terms.iter().filter(|(_, f)| records.iter().any(|r| f(r) > 0.0)).collect();
    let (width, height) = (900u32, 220 * shown.len().max(1) as u32);
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((shown.len().max(1), 1));
    let stages: Vec<(crate::stage::Stage, usize, usize)> = {
        let mut spans: Vec<(crate::stage::Stage, usize, usize)> = Vec::new();
        for (i, r) in records.iter().enumerate() {
            match spans.last_mut() {
                Some(last) if last.0 == r.stage => last.2 = i,
                _ => spans.push((r.stage, i, i)),
            }
        }
        spans
    };
    for ((name, term), panel) in shown.iter().zip(panels.iter()) {
        let values: Vec<(usize, f32)> =
            records.iter().enumerate().map(|(i, r)| (i, term(r))).filter(|(_, v)| *v > 0.0 && v.is_finite()).collect();
        let (lo, hi) = values.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), (_, v)| (lo.min(*v), hi.max(*v)));
        let (lo, hi) = if lo < hi { (lo * 0.8, hi * 1.25) } else { (lo.max(1e-12) * 0.5, lo.max(1e-12) * 2.0) };
        let (first_value, last_value) = (values.first().map_or(0.0, |v| v.1), values.last().map_or(0.0, |v| v.1));
        let mut chart = ChartBuilder::on(panel)
            .caption(format!("{name}: first {first_value:.3e}, last {last_value:.3e}"), (labels::FONT_FAMILY, 16))
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(70)
            .build_cartesian_2d(0usize..records.len().max(1), (lo..hi).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("iteration (all stages)")
            .y_label_formatter(&|v| format!("{v:.1e}"))
            .label_style((labels::FONT_FAMILY, 12))
            .draw()?;
        for (k, (stage, first, last)) in stages.iter().enumerate() {
            let shade = if k % 2 == 0 { RGBColor(240, 240, 250) } else { RGBColor(250, 245, 235) };
            chart.draw_series(std::iter::once(Rectangle::new([(*first, lo), (*last + 1, hi)], shade.filled())))?;
            chart.draw_series(std::iter::once(Text::new(
                stage.name(),
                (*first, hi / 1.15),
                (labels::FONT_FAMILY, 12),
            )))?;
        }
        // One line per stage, so that stages without the term leave a gap.
        for (stage, _, _) in &stages {
            let points: Vec<(usize, f32)> =
                values.iter().copied().filter(|(i, _)| records[*i].stage == *stage).collect();
            chart.draw_series(LineSeries::new(points, &BLUE))?;
        }
    }
    root.present()?;
    Ok(())
}

/// A bar chart of one angle per joint (degrees), one bar a joint, under `caption`: the mean
/// pose correction of each joint (training), how far the test poses go beyond the training
/// poses (eval).
pub fn plot_joint_degrees(
    joints: &[&str],
    degrees: &[f32],
    caption: &str,
    path: &std::path::Path,
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    labels::ensure_font();
    let height = (90 + 16 * joints.len()) as u32;
    let root = BitMapBackend::new(path, (760, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let top = degrees.iter().copied().fold(0.0f32, f32::max).max(1e-3) * 1.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, (labels::FONT_FAMILY, 16))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(170)
        .build_cartesian_2d(0f32..top, (0..joints.len()).into_segmented())?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        // One light line between labelled ones: more turn the plot's background into a grid.
        .max_light_lines(1)
        .y_labels(joints.len())
        .y_label_formatter(&|y| match y {
            SegmentValue::CenterOf(i) => joints.get(*i).map_or(String::new(), |n| n.to_string()),
            _ => String::new(),
        })
        .label_style((labels::FONT_FAMILY, 12))
        .draw()?;
    chart.draw_series(degrees.iter().enumerate().map(|(i, &d)| {
        let mut bar =
            Rectangle::new([(0.0, SegmentValue::Exact(i)), (d, SegmentValue::Exact(i + 1))], BLUE.mix(0.6).filled());
        // A gap between neighbouring bars, so that each reads against its own label.
        bar.set_margin(3, 3, 0, 0);
        bar
    }))?;
    root.present()?;
    Ok(())
}
