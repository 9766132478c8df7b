//! Figures in the paper's form, drawn from CSV files alone, and animated
//! replays of evaluation episodes (GIF, fixed palette). plotters with the
//! `ab_glyph` route and the DejaVu Sans font embedded in the binary, so the
//! PNG and GIF bytes are the same on every machine.

pub(crate) mod axis;
mod error;
mod gif_writer;
pub(crate) mod legend;
mod replay;
mod scene;
mod series;
mod training;

pub use error::PlotError;
use error::Result;
pub(crate) use replay::bad;
pub use replay::{frame_delay, render_frame, write_replay_gif, BadArgument};
pub use scene::{plot_paths, plot_snapshots, read_trajectory_csv, SceneGeometry, Track};
pub use series::{moving_average, read_training_csv, TrainingSeries};
pub use training::{plot_comparison, plot_training};
pub(crate) use training::{darker, episode_panel, range};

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

/// A plotters error as a [`PlotError`].
pub(crate) fn err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// A CSV file opened for reading, with its header.
pub(crate) fn open_csv(path: &std::path::Path) -> Result<(csv::Reader<std::fs::File>, csv::StringRecord)> {
    let csv_err = |source| PlotError::Csv { path: path.to_path_buf(), source };
    let mut r = csv::Reader::from_path(path).map_err(csv_err)?;
    let h = r.headers().map_err(csv_err)?.clone();
    Ok((r, h))
}

/// The index of column `name` of the header `h` of `path`.
pub(crate) fn column(path: &std::path::Path, h: &csv::StringRecord, name: &str) -> Result<usize> {
    h.iter().position(|c| c == name).ok_or_else(|| PlotError::malformed(path, format!("no column {name:?}")))
}

/// The number in column `name` of row `line` (from 0, after the header) of `path`.
pub(crate) fn number(path: &std::path::Path, line: usize, name: &str, v: &str) -> Result<f64> {
    v.parse::<f64>().map_err(|e| PlotError::malformed(path, format!("row {}: column {name:?} is not a number: {v:?}: {e}", line + 2)))
}

/// A white `size` canvas to draw on.
pub(crate) type Canvas<'a> = plotters::drawing::DrawingArea<plotters::prelude::BitMapBackend<'a>, plotters::coord::Shift>;

/// Renders a `size` PNG with `draw` under a temporary name, then renames it
/// to `out`: an interrupted plot never leaves a half-written figure, and a
/// failed one (a full disk) leaves none and names `out` in its error, which
/// plotters' own errors do not.
pub(crate) fn render_png(out: &std::path::Path, size: (u32, u32), draw: impl FnOnce(&Canvas<'_>) -> Result<()>) -> Result<()> {
    use plotters::prelude::*;
    register_font();
    let tmp = out.with_extension("partial.png");
    let drawn = (|| {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)
    })();
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(match e {
            PlotError::Draw(reason) => PlotError::Render { path: out.to_path_buf(), reason },
            e => e,
        });
    }
    std::fs::rename(&tmp, out).map_err(|source| PlotError::Move { from: tmp.clone(), to: out.to_path_buf(), source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_figure_that_cannot_be_written_names_its_file_and_leaves_nothing() {
        let dir = std::env::temp_dir().join(format!("encircle-render-{}", std::process::id()));
        let out = dir.join("no such directory").join("training.png");
        let e = render_png(&out, (64, 48), |_| Ok(())).unwrap_err();
        assert!(matches!(e, PlotError::Render { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.starts_with(&format!("cannot draw {}: ", out.display())), "{msg}");
        assert!(!out.with_extension("partial.png").exists() && !out.exists());
        // A drawing error of the figure's own (not plotters') passes unchanged.
        let e = render_png(&out, (64, 48), |_| Err(PlotError::malformed(std::path::Path::new("x.csv"), "no column"))).unwrap_err();
        assert!(matches!(e, PlotError::Malformed { .. }), "{e:?}");
    }
}
