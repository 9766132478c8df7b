//! How the report writes numbers, fractions and verdicts in its text, one
//! rule for every table.

use super::row::RowResult;
use crate::stats::Verdict;

/// A fraction of training as a percentage, e.g. `5`, `2.5`.
pub fn percent(fraction: f64) -> String {
    let p = format!("{:.2}", fraction * 100.0);
    p.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A number with as many digits as its size needs.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

/// A row's verdict in one word: holds, fails, inconclusive, or why there
/// is none (too few seeds, undecided, pending).
pub fn verdict_word(r: &RowResult) -> String {
    match r.verdict {
        Some(Verdict::Holds) => "holds".into(),
        Some(Verdict::Fails) => "fails".into(),
        Some(Verdict::Inconclusive) => "inconclusive".into(),
        None if r.too_few_seeds() => "too few seeds".into(),
        None if r.note.as_deref().is_some_and(|n| !n.starts_with("pending")) => "undecided".into(),
        None => "pending".into(),
    }
}

/// `s` in a markdown table cell (its pipes escaped).
pub fn md_escape(s: &str) -> String {
    s.replace('|', "\\|")
}
