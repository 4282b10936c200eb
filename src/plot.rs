//! PNG line and scatter charts (plotters, bitmap backend).
//!
//! Text is drawn with a TrueType font loaded at run time: `TOUCHDOWN_FONT` if set, else DejaVu
//! Sans from the usual Debian location (package `fonts-dejavu-core`).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

/// Font family name the charts ask for.
const FAMILY: &str = "sans-serif";
const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Errors of chart drawing.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No usable font.
    #[error(
        "no font for plot text: set TOUCHDOWN_FONT to a .ttf file or install fonts-dejavu-core ({0})"
    )]
    Font(String),
    /// Drawing or writing the PNG failed.
    #[error("cannot draw {path}: {reason}")]
    Draw {
        /// Output file.
        path: PathBuf,
        /// What the backend said.
        reason: String,
    },
    /// Nothing to draw.
    #[error("cannot draw {0}: no finite data points")]
    Empty(PathBuf),
}

fn ensure_font() -> Result<(), PlotError> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let candidates: Vec<PathBuf> = match std::env::var_os("TOUCHDOWN_FONT") {
            Some(p) => vec![PathBuf::from(p)],
            None => FONT_CANDIDATES.iter().map(PathBuf::from).collect(),
        };
        let path = candidates.iter().find(|p| p.is_file()).ok_or_else(|| {
            format!(
                "looked for {}",
                candidates
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
        let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
        // The font registry needs 'static bytes; one font is loaded once per process.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font(FAMILY, FontStyle::Normal, bytes)
            .map_err(|_| format!("{} is not a usable TrueType font", path.display()))
    })
    .clone()
    .map_err(PlotError::Font)
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// Joined by lines.
    Line,
    /// Dashed-looking reference line (drawn thin and grey).
    Reference,
    /// Filled circles.
    Dots,
    /// Hollow circles.
    Circles,
}

/// One named series of (x, y) points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label; empty for none.
    pub label: String,
    /// The points.
    pub points: Vec<(f64, f64)>,
    /// How it is drawn.
    pub mark: Mark,
    /// Palette index.
    pub color: usize,
}

/// A chart: title, axis labels and series.
#[derive(Debug, Clone)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis, with unit.
    pub x_label: String,
    /// Label of the y axis, with unit.
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
    /// Fixed x range, or fitted to the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range, or fitted to the data.
    pub y_range: Option<(f64, f64)>,
}

/// Points past which a line series is drawn one pixel wide.
const DENSE_POINTS: usize = 2000;

/// Tick label with no more digits than it needs.
fn tick(v: f64) -> String {
    // A tick at zero that rounding moved off it (-2.8e-17) is zero.
    if v.abs() < 1e-12 {
        "0".to_string()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 0.01 {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
}

fn fitted(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return None;
    }
    let pad = if hi > lo {
        0.04 * (hi - lo)
    } else {
        lo.abs().max(1.0) * 0.1
    };
    Some((lo - pad, hi + pad))
}

impl Chart {
    /// Draws the chart to a PNG of `width` × `height` pixels.
    pub fn draw_png(&self, path: &Path, width: u32, height: u32) -> Result<(), PlotError> {
        ensure_font()?;
        let all = || self.series.iter().flat_map(|s| s.points.iter());
        let x_range = self
            .x_range
            .or_else(|| fitted(all().map(|p| p.0)))
            .ok_or_else(|| PlotError::Empty(path.to_path_buf()))?;
        let y_range = self
            .y_range
            .or_else(|| fitted(all().map(|p| p.1)))
            .ok_or_else(|| PlotError::Empty(path.to_path_buf()))?;
        let draw_err = |e: &dyn std::fmt::Display| PlotError::Draw {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(70)
            .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)
            .map_err(|e| draw_err(&e))?;
        chart
            .configure_mesh()
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style((FAMILY, 15))
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .axis_desc_style((FAMILY, 17))
            .draw()
            .map_err(|e| draw_err(&e))?;
        for s in &self.series {
            let color = Palette99::pick(s.color).to_rgba();
            let pts = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite());
            let drawn = match s.mark {
                // A thick polyline's miter joins overshoot at spikes narrower than a pixel (a
                // force of 0 drawn at -2 kN): a dense series is drawn one pixel wide.
                Mark::Line => chart
                    .draw_series(LineSeries::new(
                        pts,
                        color.stroke_width(if s.points.len() > DENSE_POINTS { 1 } else { 2 }),
                    ))
                    .map_err(|e| draw_err(&e))?,
                Mark::Reference => chart
                    .draw_series(LineSeries::new(pts, BLACK.mix(0.5).stroke_width(1)))
                    .map_err(|e| draw_err(&e))?,
                Mark::Dots => chart
                    .draw_series(pts.map(|p| Circle::new(p, 3, color.filled())))
                    .map_err(|e| draw_err(&e))?,
                Mark::Circles => chart
                    .draw_series(pts.map(|p| Circle::new(p, 6, color.stroke_width(2))))
                    .map_err(|e| draw_err(&e))?,
            };
            if !s.label.is_empty() {
                let legend_color = if s.mark == Mark::Reference {
                    BLACK.mix(0.5)
                } else {
                    color
                };
                drawn.label(s.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], legend_color.stroke_width(2))
                });
            }
        }
        if self.series.iter().any(|s| !s.label.is_empty()) {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font((FAMILY, 15))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(|e| draw_err(&e))?;
        }
        root.present().map_err(|e| draw_err(&e))?;
        Ok(())
    }
}

/// A heat map: one value per cell of a grid of two parameters, coloured from the smallest value
/// (dark blue) to the largest (yellow), each cell labelled with its value; cells without a value
/// are left grey.
#[derive(Debug, Clone)]
pub struct HeatMap {
    /// Title above the map.
    pub title: String,
    /// Label of the x axis (the columns' parameter).
    pub x_label: String,
    /// Label of the y axis (the rows' parameter).
    pub y_label: String,
    /// The columns' values, as tick labels.
    pub columns: Vec<String>,
    /// The rows' values, as tick labels, bottom first.
    pub rows: Vec<String>,
    /// `values[row][column]`; NaN for no value.
    pub values: Vec<Vec<f64>>,
    /// Decimals of the cell labels.
    pub decimals: usize,
}

/// A blue–green–yellow ramp (after matplotlib's viridis), `t` in [0, 1].
fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = STOPS
        .iter()
        .rposition(|s| s.0 <= t)
        .unwrap_or(0)
        .min(STOPS.len() - 2);
    let (t0, a) = STOPS[k];
    let (t1, b) = STOPS[k + 1];
    let f = (t - t0) / (t1 - t0);
    let mix = |i: usize| (a[i] + f * (b[i] - a[i])).round() as u8;
    RGBColor(mix(0), mix(1), mix(2))
}

impl HeatMap {
    /// Draws the map to a PNG of `width` × `height` pixels.
    pub fn draw_png(&self, path: &Path, width: u32, height: u32) -> Result<(), PlotError> {
        ensure_font()?;
        let (lo, hi) = self
            .values
            .iter()
            .flatten()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        if lo > hi || self.columns.is_empty() || self.rows.is_empty() {
            return Err(PlotError::Empty(path.to_path_buf()));
        }
        let draw_err = |e: &dyn std::fmt::Display| PlotError::Draw {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let (nx, ny) = (self.columns.len(), self.rows.len());
        let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, (FAMILY, 20))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)
            .map_err(|e| draw_err(&e))?;
        let label_of = |labels: &[String], v: f64| {
            let k = v - 0.5;
            if (k - k.round()).abs() < 1e-6 && k >= 0.0 {
                labels.get(k.round() as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(2 * nx + 1)
            .y_labels(2 * ny + 1)
            .x_label_formatter(&|v| label_of(&self.columns, *v))
            .y_label_formatter(&|v| label_of(&self.rows, *v))
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 16))
            .draw()
            .map_err(|e| draw_err(&e))?;
        let span = if hi > lo { hi - lo } else { 1.0 };
        for (r, row) in self.values.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                let (x, y) = (c as f64, r as f64);
                let (fill, text) = if v.is_finite() {
                    let t = (v - lo) / span;
                    (ramp(t), if t > 0.6 { BLACK } else { WHITE })
                } else {
                    (RGBColor(200, 200, 200), BLACK)
                };
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x, y), (x + 1.0, y + 1.0)],
                        fill.filled(),
                    )))
                    .map_err(|e| draw_err(&e))?;
                let label = if v.is_finite() {
                    format!("{v:.*}", self.decimals)
                } else {
                    "-".into()
                };
                let style = TextStyle::from((FAMILY, 15).into_font()).color(&text).pos(
                    plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ),
                );
                chart
                    .draw_series(std::iter::once(Text::new(label, (x + 0.5, y + 0.5), style)))
                    .map_err(|e| draw_err(&e))?;
            }
        }
        root.present().map_err(|e| draw_err(&e))?;
        Ok(())
    }
}
