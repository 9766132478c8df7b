//! The names of the report's bootstrap streams. Every interval draws from
//! `rng::bootstrap_stream(seed, index)`, its index a key of what the interval
//! is of (a test and reading, a design, a figure's group), never of its
//! place in the report: adding a claim, a row or a group leaves every other
//! interval as it was.

use crate::stats::power::Design;

/// The bootstrap stream of a design's power simulation, named by the
/// design (as the report describes it), not by its place among the
/// report's designs: the same design gets the same figure in every report
/// with the same bootstrap seed and confidence.
pub(crate) fn power_stream(d: Design) -> u32 {
    crate::rng::keyed_index(&format!("power\u{1f}{}", d.describe()))
}

/// The bootstrap stream of a test's row, named by the test's id and the
/// row's reading (and, for the healthy-seeds row beside it, that), not by
/// its position: adding a claim or a row leaves every other interval as it
/// was. The claims file's ids and readings are unique (checked at load).
pub(crate) fn row_stream(test: &str, reading: &str, healthy: bool) -> u32 {
    crate::rng::keyed_index(&format!("row\u{1f}{test}\u{1f}{reading}{}", if healthy { "\u{1f}healthy seeds" } else { "" }))
}

/// The bootstrap stream of a test's row decided again at the paper's scale
/// (see [`super::paper_scale`]): the row's own key, its reading marked.
pub(crate) fn paper_scale_row_stream(test: &str, reading: &str) -> u32 {
    row_stream(test, &format!("{reading}\u{1f}paper scale"), false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::claims::{self, ClaimsFile};
    use crate::report::figure_data;

    /// Every interval of the committed claims reports draws its own stream:
    /// rows and their healthy-seeds rows by test and reading, power
    /// simulations by design, figure bands by figure and group; none shares a
    /// stream.
    #[test]
    fn every_stream_of_the_claims_report_is_its_own() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        for file in ["reproductions/claims.ron", "examples/python/sb3_td3_claims.ron"] {
            streams_are_distinct(&claims::load_claims(&root.join(file)).unwrap().0);
        }
    }

    fn streams_are_distinct(claims: &ClaimsFile) {
        let mut all = Vec::new();
        let mut groups = std::collections::BTreeSet::new();
        for t in claims.claims.iter().flat_map(|c| &c.tests) {
            for r in &t.rows {
                all.push(row_stream(&t.id, &r.reading, false));
                all.push(row_stream(&t.id, &r.reading, true));
                all.push(paper_scale_row_stream(&t.id, &r.reading));
                groups.insert(r.group.as_str());
            }
        }
        all.extend(groups.iter().map(|g| figure_data::band_stream(g)));
        all.extend(groups.iter().map(|g| figure_data::snapshot_band_stream(g)));
        for seeds in 1..=20 {
            all.push(power_stream(Design::Threshold { seeds }));
            all.push(power_stream(Design::Paired { seeds }));
            all.extend((1..=20).map(|other| power_stream(Design::Groups { seeds, other })));
        }
        let n = all.len();
        all.sort_unstable();
        all.dedup();
        assert_eq!(all.len(), n, "two intervals of {:?} would share a stream", claims.title);
    }
}
