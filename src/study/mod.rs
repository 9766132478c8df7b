//! Studies: many seeds and variants of the reproduction specs from one RON
//! file, expanded into cells (spec x variant x seed), each cell an ordinary
//! run directory; cells run here (`--jobs`) or as a Slurm job array, and
//! their outputs (and so the report and `--aggregate` of them) do not
//! depend on which.

mod cell;
mod error;
mod finished;
mod local;
mod plan;
pub mod provenance;
mod slurm;

pub use cell::{cell_state, cells_under_another_plan, ensure_same_spec, eval_labels, eval_stages, has_snapshots, missing_evaluations, run_cell, same_spec, study_command_line, CellOutcome, CellState, SNAPSHOT_EVAL};
pub use error::{OfStudy, StudyError, StudyFileError};
pub use finished::{finished_cells, FinishedCells};
pub use local::{exit_description, run_all, StudyInterrupted};
pub use plan::{load_study, load_study_at, Cell, EvalPlan, Scale, SpecSet, Study, VariantSpec};
pub use slurm::{emit_slurm, SlurmOptions, DEFAULT_SIGNAL_BEFORE};
