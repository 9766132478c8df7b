//! Figures in the paper's form, drawn from CSV files alone, and animated
//! replays of evaluation episodes (GIF, fixed palette). plotters with the
//! `ab_glyph` route and the DejaVu Sans font embedded in the binary, so the
//! PNG and GIF bytes are the same on every machine.

mod gif_writer;
mod replay;
mod scene;
mod series;
mod training;

pub use replay::{check_run_dir, render_frame, replay, BadArgument, ReplayOptions, ReplayReport};
pub use scene::{plot_paths, plot_snapshots, read_trajectory_csv, SceneGeometry, Track};
pub use series::{moving_average, read_training_csv, TrainingSeries};
pub use training::{plot_comparison, plot_training};
pub(crate) use training::{episode_panel, range};

/// The embedded font (DejaVu Sans, see assets/fonts/DejaVu-LICENSE).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded font as "sans-serif" (idempotent).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT).is_err() {
            panic!("the embedded DejaVu Sans font failed to load");
        }
    });
}

/// A plotters error as an anyhow error.
pub(crate) fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plotting failed: {e}")
}

/// A white `size` canvas to draw on.
pub(crate) type Canvas<'a> = plotters::drawing::DrawingArea<plotters::prelude::BitMapBackend<'a>, plotters::coord::Shift>;

/// Renders a `size` PNG with `draw` under a temporary name, then renames it
/// to `out`: an interrupted plot never leaves a half-written figure.
pub(crate) fn render_png(out: &std::path::Path, size: (u32, u32), draw: impl FnOnce(&Canvas<'_>) -> anyhow::Result<()>) -> anyhow::Result<()> {
    use plotters::prelude::*;
    register_font();
    let tmp = out.with_extension("partial.png");
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)?;
    }
    std::fs::rename(&tmp, out).map_err(|e| anyhow::anyhow!("cannot move {} to {}: {e}", tmp.display(), out.display()))
}
