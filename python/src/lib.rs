//! `encircle._encircle`: the Rust half of the Python package. It exposes
//! [`encircle::env::Env`] (one task, stepped on numpy arrays), a trained
//! run's policies, the classical baseline and the recorded evaluation
//! episodes that `encircle eval` scores, so that the Python side
//! (`encircle/*.py`: the PettingZoo and Gymnasium classes) adds names and
//! spaces but never physics. Every number crosses the boundary unchanged:
//! observations and actions as f32, accelerations and metrics as f64.
//!
//! Nothing here panics on bad input: shapes, non-finite values, stepping a
//! finished episode and spec errors all raise `ValueError` or
//! `RuntimeError` naming the problem.

mod evaluate;
mod policy;
mod pool;
mod raw_env;
mod snapshot;
mod state;
mod tasks;
mod vector;

use pyo3::prelude::*;

#[pymodule]
fn _encircle(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<raw_env::RawEnv>()?;
    m.add_class::<policy::Policy>()?;
    m.add_class::<vector::RawVectorEnv>()?;
    m.add_function(wrap_pyfunction!(policy::record_eval_episode, m)?)?;
    m.add_function(wrap_pyfunction!(vector::rust_env_steps_per_sec, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate_cell, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::study_cells, m)?)?;
    m.add_function(wrap_pyfunction!(tasks::packaged_tasks, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
