//! Which controller drives the robots of an evaluation episode: the rows
//! of `encircle eval` and the panels of `encircle replay`.

/// Which controller drives the robots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Driver {
    Learned,
    Baseline,
    DoNothing,
}

impl Driver {
    /// The name in CSV rows (`controller`) and file names.
    pub fn name(self) -> &'static str {
        match self {
            Driver::Learned => "learned",
            Driver::Baseline => "baseline",
            Driver::DoNothing => "do_nothing",
        }
    }
}
