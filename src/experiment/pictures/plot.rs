//! The report's line charts, as PNG and SVG: curves averaged over seeds (mean line with a
//! 95 % stratified-bootstrap band of the mean, `stats::Bootstrap`) and per-seed lines (one thin line per seed, one colour per series), the latter for
//! quantities whose seeds can split into groups that a mean would hide (modality weights).

use crate::stats::Bootstrap;
use crate::stats::bootstrap::pooled_mean;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One named series of a chart.
#[derive(Clone, Debug, PartialEq)]
pub enum Series {
    /// (step, mean, lower, upper) over seeds: drawn as the mean with a band from lower to upper.
    Band(String, Vec<(f64, f64, f64, f64)>),
    /// One (step, value) curve per seed: drawn as thin lines of one colour, no average.
    Seeds(String, Vec<Vec<(f64, f64)>>),
}

impl Series {
    fn name(&self) -> &str {
        match self {
            Series::Band(n, _) | Series::Seeds(n, _) => n,
        }
    }

    /// Every (x, y) the series covers, band edges included.
    fn extent(&self) -> Vec<(f64, f64)> {
        match self {
            Series::Band(_, b) => b.iter().flat_map(|&(x, m, lo, hi)| [(x, m), (x, lo), (x, hi)]).collect(),
            Series::Seeds(_, curves) => curves.iter().flatten().copied().collect(),
        }
    }
}

/// The mean across seeds and its 95 % bootstrap interval ([`Bootstrap::default`], seeded, so
/// the band is the same on every report) at each step present in every seed's curve.
pub fn band(curves: &[&Vec<(f64, f64)>]) -> Vec<(f64, f64, f64, f64)> {
    let Some(first) = curves.first() else { return Vec::new() };
    first
        .iter()
        .filter_map(|&(step, _)| {
            let ys: Option<Vec<f64>> =
                curves.iter().map(|c| c.iter().find(|(s, _)| *s == step).map(|(_, y)| *y)).collect();
            let ys = ys?;
            let ci = Bootstrap { reps: 5_000, ..Bootstrap::default() }.ci(&[&ys], pooled_mean);
            Some((step, ci.point, ci.lo, ci.hi))
        })
        .collect()
}

/// The y range of a chart: `fixed` when given (widened to the data if that leaves it), else the
/// data's range; padded by 5 %.
fn y_range(series: &[Series], fixed: Option<(f64, f64)>) -> Option<(f64, f64, f64, f64)> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in series.iter().flat_map(Series::extent) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if !x0.is_finite() {
        return None;
    }
    if let Some((lo, hi)) = fixed {
        (y0, y1) = (y0.min(lo), y1.max(hi));
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        (y0, y1) = (y0 - 0.5, y1 + 0.5);
    }
    let pad = 0.05 * (y1 - y0);
    Some((x0, x1, y0 - pad, y1 + pad))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    y_label: &str,
    series: &[Series],
    fixed_y: Option<(f64, f64)>,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: &dyn std::fmt::Display| x.to_string();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let Some((x0, x1, y0, y1)) = y_range(series, fixed_y) else { return Ok(()) };
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| e(&x))?;
    chart.configure_mesh().x_desc("environment steps").y_desc(y_label).draw().map_err(|x| e(&x))?;
    for (i, s) in series.iter().enumerate() {
        let colour = Palette99::pick(i).to_rgba();
        let legend = move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2));
        match s {
            Series::Band(name, b) => {
                let mut area: Vec<(f64, f64)> = b.iter().map(|&(x, _, _, hi)| (x, hi)).collect();
                area.extend(b.iter().rev().map(|&(x, _, lo, _)| (x, lo)));
                chart.draw_series(std::iter::once(Polygon::new(area, colour.mix(0.2)))).map_err(|x| e(&x))?;
                chart
                    .draw_series(LineSeries::new(b.iter().map(|&(x, m, _, _)| (x, m)), colour.stroke_width(2)))
                    .map_err(|x| e(&x))?
                    .label(name.as_str())
                    .legend(legend);
            }
            Series::Seeds(_, curves) => {
                for (k, c) in curves.iter().enumerate() {
                    let drawn = chart
                        .draw_series(LineSeries::new(c.iter().copied(), colour.mix(0.8).stroke_width(1)))
                        .map_err(|x| e(&x))?;
                    if k == 0 {
                        let seeds = match curves.len() {
                            1 => "1 seed".to_string(),
                            n => format!("{n} seeds, one line each"),
                        };
                        drawn.label(format!("{} ({seeds})", s.name())).legend(legend);
                    }
                }
            }
        }
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}

/// Draw `series` into `<dir>/<stem>.png` and `.svg` (800 x 500); `fixed_y` keeps a known range
/// (e.g. [0, 1] for weights) in view. Returns the two files.
pub fn plot(
    dir: &Path,
    stem: &str,
    title: &str,
    y_label: &str,
    series: &[Series],
    fixed_y: Option<(f64, f64)>,
) -> Result<Vec<PathBuf>, String> {
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    // plotters' errors do not name the file ("Drawing backend error: No space left on device").
    draw(SVGBackend::new(&svg, (800, 500)).into_drawing_area(), title, y_label, series, fixed_y)
        .map_err(|e| format!("{}: {e}", svg.display()))?;
    draw(BitMapBackend::new(&png, (800, 500)).into_drawing_area(), title, y_label, series, fixed_y)
        .map_err(|e| format!("{}: {e}", png.display()))?;
    Ok(vec![png, svg])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_write_names_the_file() {
        // A "directory" that is a regular file: every write under it fails, as on a full disk.
        let dir = tempfile::tempdir().unwrap();
        let not_a_dir = dir.path().join("plots");
        std::fs::write(&not_a_dir, "a file").unwrap();
        let series = [Series::Band("q".into(), vec![(0.0, 1.0, 0.0, 2.0), (1.0, 2.0, 1.0, 3.0)])];
        let err = plot(&not_a_dir, "curves", "t", "y", &series, None).unwrap_err();
        assert!(err.contains(&not_a_dir.join("curves.").display().to_string()), "{err}");
    }

    #[test]
    fn band_keeps_only_steps_every_seed_has() {
        let a = vec![(1.0, 1.0), (2.0, 3.0)];
        let b = vec![(1.0, 3.0)];
        // Two seeds: the bootstrap interval of their mean spans their values.
        assert_eq!(band(&[&a, &b]), vec![(1.0, 2.0, 1.0, 3.0)]);
    }

    #[test]
    fn a_fixed_range_stays_in_view_and_data_outside_it_widens_it() {
        let s = [Series::Seeds("rgb".into(), vec![vec![(0.0, 0.2), (10.0, 0.4)]])];
        let (_, _, lo, hi) = y_range(&s, Some((0.0, 1.0))).unwrap();
        assert!((lo + 0.05).abs() < 1e-12 && (hi - 1.05).abs() < 1e-12, "{lo} {hi}");
        let wide = [Series::Band("q".into(), vec![(0.0, 1.0, 0.0, 2.0)])];
        let (_, _, lo, hi) = y_range(&wide, Some((0.0, 1.0))).unwrap();
        assert!(lo < 0.0 && hi > 2.0, "{lo} {hi}");
        assert!(y_range(&[], None).is_none());
    }
}
