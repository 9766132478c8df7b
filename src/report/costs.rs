//! What the remedy costs: each remedied group against the printed group it
//! changes (the claims file's `costs`), on the seeds of both that did not
//! collapse, per measure (the errors, the return, collisions in training,
//! contacts in evaluation), with an exact two-sided permutation test. A
//! remedy that stops the collapse is judged by what it does to the learner
//! that worked without it too.

use super::claims::{Cost, Measure, Per, Reduce};
use super::error::{ReportError, Result};
use super::measure::{measure, CellData};
use super::format::{md_escape, num};
use crate::stats::exact::{permutation_p, Alternative};
use crate::study::Cell;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One measure of one remedied group against its printed group.
#[derive(Clone, Debug, PartialEq)]
pub struct CostRow {
    pub group: String,
    pub of: String,
    pub measure: &'static str,
    /// The printed group's healthy seeds' values, then the remedied group's.
    pub printed: Vec<f64>,
    pub remedied: Vec<f64>,
    /// Exact two-sided permutation test of the difference of means (`None`:
    /// a side has no healthy seed, or too many seeds to enumerate).
    pub p: Option<f64>,
}

/// The measures a cost is shown on, as REPORT.md names them.
fn measures() -> Vec<(&'static str, Measure)> {
    let training = |column: &str| Measure::Training { column: column.into(), from: 0.9, to: 1.0, per: Per::One };
    vec![
        ("final |e_rho|, m (training, last 10 %)", training("final_abs_e_rho")),
        ("final |e_phi|, rad (training, last 10 %)", training("final_abs_e_phi")),
        ("final |e_omega|, rad/s (training, last 10 %)", training("final_abs_e_omega")),
        ("return (training, last 10 %)", training("reward")),
        ("collisions per episode (training, last 10 %)", training("collisions")),
        (
            "contacts per episode (evaluation)",
            Measure::Eval { labels: vec!["train".into()], controller: "learned".into(), column: "contacts".into(), per: Per::One, reduce: Reduce::Mean },
        ),
    ]
}

/// The cost rows of every entry of `costs`, on the healthy cells of each
/// group (`healthy`: by group, the cells with data that did not collapse).
pub fn cost_rows(costs: &[Cost], healthy: &BTreeMap<String, Vec<&Cell>>, data: &mut BTreeMap<String, CellData>) -> Result<Vec<CostRow>> {
    let mut out = Vec::new();
    for cost in costs {
        let cells = |g: &str| healthy.get(g).cloned().ok_or_else(|| ReportError::Data(format!("costs: the study has no group {g:?}")));
        let (printed_cells, remedied_cells) = (cells(&cost.of)?, cells(&cost.group)?);
        for (name, m) in measures() {
            let printed = values(&m, &printed_cells, data)?;
            let remedied = values(&m, &remedied_cells, data)?;
            let p = if printed.is_empty() || remedied.is_empty() { None } else { permutation_p(&remedied, &printed, Alternative::TwoSided).ok() };
            out.push(CostRow { group: cost.group.clone(), of: cost.of.clone(), measure: name, printed, remedied, p });
        }
    }
    Ok(out)
}

/// One value per cell with data.
fn values(m: &Measure, cells: &[&Cell], data: &mut BTreeMap<String, CellData>) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    for c in cells {
        if let Some(d) = data.get_mut(&c.name) {
            out.push(measure(m, d, None).map_err(ReportError::within(format!("costs: cell {}", c.name)))?[0]);
        }
    }
    Ok(out)
}

fn mean(xs: &[f64]) -> Option<f64> {
    crate::stats::mean(xs).ok()
}

/// REPORT.md's "What the remedy costs" section.
pub fn section(rows: &[CostRow]) -> String {
    let mut s = String::from(
        "The remedy stops the collapse; what does it do where the printed learner did not collapse? Each remedied group against the printed group it changes, both on their healthy seeds only (no collapsed robot), by the mean over those seeds; p is an exact two-sided permutation test of the difference of the means (every split of the pooled seeds into the two groups' sizes enumerated; `stats::exact::permutation_p`). The remedied groups of Sim I run on seeds the remedy's screening never saw.\n\n| remedied group | printed group | measure | printed (seeds) | remedied (seeds) | change | p (exact) |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let side = |xs: &[f64]| mean(xs).map(|m| format!("{} ({})", num(m), xs.len())).unwrap_or_else(|| format!("- ({})", xs.len()));
        let change = match (mean(&r.printed), mean(&r.remedied)) {
            (Some(a), Some(b)) => format!("{}{}", if b >= a { "+" } else { "" }, num(b - a)),
            _ => "-".into(),
        };
        let p = r.p.map(|p| format!("{p:.3}")).unwrap_or_else(|| "-".into());
        let _ = writeln!(s, "| `{}` | `{}` | {} | {} | {} | {change} | {p} |", r.group, r.of, md_escape(r.measure), side(&r.printed), side(&r.remedied));
    }
    s
}
