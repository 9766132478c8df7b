//! Figures in the paper's form, drawn from CSV files alone. plotters with the
//! `ab_glyph` route and the DejaVu Sans font embedded in the binary, so the
//! PNG bytes are the same on every machine.

mod scene;
mod series;
mod training;

pub use scene::{plot_paths, plot_snapshots, read_trajectory_csv, SceneGeometry, Track};
pub use series::{moving_average, read_training_csv, TrainingSeries};
pub use training::{plot_comparison, plot_training};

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
