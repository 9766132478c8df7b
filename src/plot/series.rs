use super::error::{PlotError, Result};
use std::path::Path;

/// One learner's per-episode training curves, read from `episodes.csv`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrainingSeries {
    pub episode: Vec<f64>,
    pub e_rho: Vec<f64>,
    pub e_phi: Vec<f64>,
    pub e_omega: Vec<f64>,
    pub collisions: Vec<f64>,
    pub reward: Vec<f64>,
}

/// Reads learner `learner`'s rows (e.g. "0" for robot 1 of the paper).
/// The error curves are the episode means of |e| (Figs. 7, 8, 10, 13 a-c).
pub fn read_training_csv(path: &Path, learner: &str) -> Result<TrainingSeries> {
    let (mut r, h) = super::open_csv(path)?;
    let col = |name: &str| super::column(path, &h, name);
    let (ep, lr, er, ep_, eo, co, re) = (
        col("episode")?,
        col("learner")?,
        col("mean_abs_e_rho")?,
        col("mean_abs_e_phi")?,
        col("mean_abs_e_omega")?,
        col("collisions")?,
        col("reward")?,
    );
    let mut s = TrainingSeries::default();
    for (line, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| PlotError::malformed(path, format!("bad row {}: {e}", line + 2)))?;
        if &rec[lr] != learner {
            continue;
        }
        let num = |i: usize| -> Result<f64> {
            super::number(path, line, &h[i], &rec[i])
        };
        s.episode.push(num(ep)?);
        s.e_rho.push(num(er)?);
        s.e_phi.push(num(ep_)?);
        s.e_omega.push(num(eo)?);
        s.collisions.push(num(co)?);
        s.reward.push(num(re)?);
    }
    if s.episode.is_empty() {
        return Err(PlotError::malformed(path, format!("no rows for learner {learner}")));
    }
    Ok(s)
}

/// Trailing moving average over `window` values (shorter at the start).
pub fn moving_average(xs: &[f64], window: usize) -> Vec<f64> {
    let w = window.max(1);
    let mut out = Vec::with_capacity(xs.len());
    let mut sum = 0.0;
    for i in 0..xs.len() {
        sum += xs[i];
        if i >= w {
            sum -= xs[i - w];
        }
        out.push(sum / (i + 1).min(w) as f64);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_average_by_hand() {
        assert_eq!(moving_average(&[1.0, 3.0, 5.0, 7.0], 2), vec![1.0, 2.0, 4.0, 6.0]);
    }
}
