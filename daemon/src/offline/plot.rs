//! SVG line charts (plotters' SVG backend: text as SVG text elements, no system fonts).

use std::path::Path;

use super::OfflineError;

/// An SVG line chart of `series` (name, points) at `path`: 900 × 480, a legend, a thick black
/// line for a series whose name starts with "d_s" (a threshold). At most ~800 points a line.
///
/// # Errors
/// Writing or drawing failures.
pub fn lines(
    path: &Path,
    title: &str,
    xl: &str,
    yl: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<(), OfflineError> {
    use plotters::prelude::*;
    let fail = |e: String| OfflineError::Io { file: path.display().to_string(), reason: e };
    let pts = series.iter().flat_map(|(_, s)| s.iter());
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !(x0 < x1) {
        (x0, x1) = (0.0, 1.0);
    }
    if !(y0 < y1) {
        (y0, y1) = (y0.min(0.0) - 1.0, y1.max(0.0) + 1.0);
    }
    let pad = 0.05 * (y1 - y0);
    let root = SVGBackend::new(path, (900, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| fail(e.to_string()))?;
    chart.configure_mesh().x_desc(xl).y_desc(yl).draw().map_err(|e| fail(e.to_string()))?;
    for (k, (name, s)) in series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let style =
            if name.starts_with("d_s") { BLACK.stroke_width(2) } else { color.stroke_width(1) };
        // At most ~800 points a line (the SVG stays small; the CSV has every step).
        let every = s.len().div_ceil(800).max(1);
        chart
            .draw_series(LineSeries::new(
                s.iter().copied().step_by(every).filter(|(x, y)| x.is_finite() && y.is_finite()),
                style,
            ))
            .map_err(|e| fail(e.to_string()))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], style));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| fail(e.to_string()))?;
    root.present().map_err(|e| fail(e.to_string()))?;
    Ok(())
}
