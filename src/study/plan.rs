//! The study file and its expansion into cells.
//!
//! ```ron
//! (
//!     name: "seeds",
//!     specs: ["../sim1_priority.ron", "../sim1_no_priority.ron"], // relative to this file
//!     seeds: [1, 2, 3],
//!     set: ["eval.episodes=20"],                 // overrides for every cell
//!     spec_set: [
//!         (specs: ["sim1_priority"], set: ["eval.steps=Some(60)"]),
//!         // these specs' own seeds and scale instead of the study's
//!         (specs: ["sim1_no_priority"], seeds: [1, 2, 3, 4], scale: Some((episodes: Some(2500)))),
//!     ],
//!     variants: [
//!         (name: "printed", set: []),
//!         // only for the specs named (file stems; default: every spec), and
//!         // its own seeds (default: the spec's)
//!         (name: "episode_gate", set: ["reward.rho_gate_scope=Episode"], specs: ["sim1_priority"], seeds: [1, 2]),
//!     ],
//!     scale: Some((episodes: Some(5000), warmup: None, noise_decay_steps: Some(150000))),
//!     eval: (episodes: None, paths: ["circle"]), // the training motion is always evaluated
//! )
//! ```
//!
//! Cells are numbered spec-major, then variant, then seed, in file order
//! (a variant restricted to other specs is skipped for a spec): cell `k` of
//! a study is the same cell wherever and whenever it runs. A cell's
//! overrides apply in this order: its seed, the scale, the study's `set`,
//! the `spec_set` entries naming its spec, the variant's `set`; the result
//! is validated once, like a spec file, and errors name the cell and the
//! override. Each cell evaluates the training motion and those of the
//! plan's `eval.paths` its spec defines.
//!
//! The scale shortens every learner the spec file has: `learner`, and
//! `target_learner` when the file sets it. A `target_learner` that a later
//! override materialises (`target_learner.actor_preact_l2=0.0`) starts from
//! `learner` as the scale left it, so it is scaled too; one set whole
//! (`target_learner=Some((...))`) is, like `learner` set whole, as written.

use super::error::{StudyError, StudyFileError};
use crate::spec::{parse_unvalidated, parse_with_overrides, Override, Spec};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A study file, one to one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// Name, used in figure titles.
    pub name: String,
    /// Why the study is sized as it is (printed by `encircle report`).
    #[serde(default)]
    pub note: String,
    /// Base spec files, relative to the study file's directory.
    pub specs: Vec<String>,
    /// Seeds; every (spec, variant) runs once per seed.
    pub seeds: Vec<u64>,
    /// Overrides (`PATH=VALUE`, as `--set` takes them) for every cell.
    #[serde(default)]
    pub set: Vec<String>,
    /// Overrides for the cells of some specs only (after `set`).
    #[serde(default)]
    pub spec_set: Vec<SpecSet>,
    /// Named variants, each a list of overrides; at least one.
    pub variants: Vec<VariantSpec>,
    /// Training length for every cell (default: each spec's own).
    #[serde(default)]
    pub scale: Option<Scale>,
    /// What each cell evaluates after training.
    #[serde(default)]
    pub eval: EvalPlan,
}

/// One named list of overrides.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantSpec {
    pub name: String,
    #[serde(default)]
    pub set: Vec<String>,
    /// Spec file stems this variant runs on (empty: every spec).
    #[serde(default)]
    pub specs: Vec<String>,
    /// This variant's seeds (empty: its specs' seeds, see [`Study::seeds_for`]).
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// What trains this variant's cells outside encircle, e.g. a Python
    /// learner through the `encircle` package (`None`: encircle's own
    /// learners). Such a cell holds evaluations only (written by
    /// `encircle.evaluate_cell`): `study` never trains it, it is finished
    /// when every evaluation of the plan is in its manifest, and the report
    /// decides only evaluation measures on its group. Its spec's learner
    /// fields are not what trained it; this text is.
    #[serde(default)]
    pub trained_by: Option<String>,
}

impl VariantSpec {
    /// Whether this variant runs on the spec with file stem `stem`.
    pub fn applies_to(&self, stem: &str) -> bool {
        self.specs.is_empty() || self.specs.iter().any(|s| s == stem)
    }
}

/// Overrides for the cells of the specs named (file stems).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpecSet {
    pub specs: Vec<String>,
    #[serde(default)]
    pub set: Vec<String>,
    /// The training length of these specs' cells instead of the study's
    /// `scale` (dropped with it by `--paper-scale`).
    #[serde(default)]
    pub scale: Option<Scale>,
    /// These specs' seeds instead of the study's (empty: the study's).
    #[serde(default)]
    pub seeds: Vec<u64>,
}

impl Study {
    /// The spec sets naming the spec with file stem `stem`, in file order.
    fn spec_sets_of<'a, 'b>(&'a self, stem: &'b str) -> impl Iterator<Item = &'a SpecSet> + 'b
    where
        'a: 'b,
    {
        self.spec_set.iter().filter(move |s| s.specs.iter().any(|n| n == stem))
    }

    /// The seeds of `variant` on spec `stem`: the variant's own, else the
    /// last spec set naming the spec that gives seeds, else the study's.
    pub fn seeds_for<'a>(&'a self, stem: &str, variant: &'a VariantSpec) -> &'a [u64] {
        if !variant.seeds.is_empty() {
            return &variant.seeds;
        }
        self.spec_sets_of(stem).filter(|s| !s.seeds.is_empty()).last().map(|s| s.seeds.as_slice()).unwrap_or(&self.seeds)
    }

    /// The scale of spec `stem`'s cells: the last spec set naming it that
    /// gives one, else the study's.
    pub fn scale_for(&self, stem: &str) -> Option<&Scale> {
        let own: Option<&Scale> = self.spec_sets_of(stem).filter_map(|s| s.scale.as_ref()).last();
        own.or(self.scale.as_ref())
    }
}

/// The first seed listed twice in `seeds`, by position.
fn repeated_seed(seeds: &[u64]) -> Option<(usize, u64)> {
    seeds.iter().enumerate().find(|(i, s)| seeds[..*i].contains(s)).map(|(i, s)| (i, *s))
}

/// Scale overrides: `episode.episodes`, `learner.warmup` and the
/// exploration noise's `decay_steps` (of `target_learner` too, when the
/// spec file sets it): everything a shorter run shrinks, so that
/// `--paper-scale` (which drops the scale) runs each spec as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scale {
    #[serde(default)]
    pub episodes: Option<usize>,
    #[serde(default)]
    pub warmup: Option<usize>,
    #[serde(default)]
    pub noise_decay_steps: Option<u64>,
}

/// Evaluation of each cell: the training motion, and the named eval paths.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalPlan {
    /// Episodes per controller (default: the spec's `eval.episodes`).
    #[serde(default)]
    pub episodes: Option<usize>,
    /// Eval paths to evaluate besides the training motion, in every cell
    /// whose spec defines them (each must be defined by some spec).
    #[serde(default)]
    pub paths: Vec<String>,
}

/// One (spec, variant, seed) of a study, with its resolved spec.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// Position in the study (stable: see the module doc).
    pub index: usize,
    /// `<spec file stem>-<variant>-s<seed>`: the cell's directory name.
    pub name: String,
    pub spec_file: PathBuf,
    pub variant: String,
    pub seed: u64,
    pub spec: Spec,
    /// The overrides that resolve the spec file to `spec`, in the order
    /// they apply, as `--set PATH=VALUE` takes them (what a learner outside
    /// encircle passes to `encircle.parallel_env` to train on this cell).
    pub overrides: Vec<String>,
    /// The variant's `trained_by`: the cell is trained outside encircle.
    pub trained_by: Option<String>,
}

impl Cell {
    /// The cell's run directory under a study output directory.
    pub fn dir(&self, out: &Path) -> PathBuf {
        out.join("cells").join(&self.name)
    }

    /// The base spec's file stem, e.g. `sim1_priority`.
    pub fn spec_stem(&self) -> String {
        stem(&self.spec_file)
    }

    /// The (spec, variant) group this cell's seed belongs to.
    pub fn group(&self) -> String {
        format!("{}-{}", self.spec_stem(), self.variant)
    }

    /// Whether encircle trains this cell (not a learner outside it).
    pub fn trained_here(&self) -> bool {
        self.trained_by.is_none()
    }
}

fn stem(p: &Path) -> String {
    p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Reads a study file and expands it into its cells, each spec resolved and
/// validated; errors name the study file (and the cell).
pub fn load_study(path: &Path) -> Result<(Study, Vec<Cell>), StudyError> {
    load_study_at(path, false)
}

/// [`load_study`]; with `paper_scale` the study's `scale` is dropped, so
/// every cell trains as long as its spec says (the paper's scale).
pub fn load_study_at(path: &Path, paper_scale: bool) -> Result<(Study, Vec<Cell>), StudyError> {
    let file = path.display().to_string();
    let fail = |field: &str, message: String| StudyError::File(StudyFileError::invalid(field, message).in_file(&file));
    let text = std::fs::read_to_string(path).map_err(|e| fail("", format!("cannot read the study file: {e}")))?;
    let mut study: Study = ron::from_str(&text).map_err(|e| StudyFileError::unparsed(&file, &e))?;
    if paper_scale {
        study.scale = None;
        for s in &mut study.spec_set {
            s.scale = None;
        }
    }
    if study.specs.is_empty() {
        return Err(fail("specs", "names no spec file".into()));
    }
    if study.seeds.is_empty() {
        return Err(fail("seeds", "names no seed".into()));
    }
    if study.variants.is_empty() {
        return Err(fail("variants", "needs at least one variant (e.g. (name: \"printed\", set: []))".into()));
    }
    for (i, v) in study.variants.iter().enumerate() {
        let ok = !v.name.is_empty() && v.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok {
            return Err(fail(&format!("variants[{i}].name"), format!("{:?}: use letters, digits and _ only (it names directories)", v.name)));
        }
        if study.variants[..i].iter().any(|w| w.name == v.name) {
            return Err(fail(&format!("variants[{i}].name"), format!("{:?} is used twice", v.name)));
        }
        if v.trained_by.as_deref().is_some_and(|t| t.trim().is_empty()) {
            return Err(fail(&format!("variants[{i}].trained_by"), "is empty: say what trains the variant's cells (e.g. the script), or leave it out".into()));
        }
    }
    let seed_lists = std::iter::once(("seeds".to_string(), &study.seeds))
        .chain(study.spec_set.iter().enumerate().map(|(i, s)| (format!("spec_set[{i}].seeds"), &s.seeds)))
        .chain(study.variants.iter().enumerate().map(|(i, v)| (format!("variants[{i}].seeds"), &v.seeds)));
    for (field, seeds) in seed_lists {
        if let Some((i, s)) = repeated_seed(seeds) {
            return Err(fail(&format!("{field}[{i}]"), format!("seed {s} is listed twice")));
        }
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let stems: Vec<String> = study.specs.iter().map(|s| stem(Path::new(s))).collect();
    // The stem names the cells (and their directories): two entries with
    // one stem would share every cell.
    for (j, s) in stems.iter().enumerate() {
        if let Some(i) = stems[..j].iter().position(|t| t == s) {
            return Err(fail(
                &format!("specs[{j}]"),
                format!(
                    "{:?} and specs[{i}] {:?} have the same file stem {s:?}, which names their cells and directories: list a spec once, or rename one of the files",
                    study.specs[j], study.specs[i]
                ),
            ));
        }
    }
    let unknown_stem = |field: String, names: &[String]| -> Result<(), StudyError> {
        match names.iter().find(|n| !stems.contains(n)) {
            Some(n) => Err(fail(&field, format!("{n:?} names no spec of this study (its specs' file stems: {})", stems.join(", ")))),
            None => Ok(()),
        }
    };
    for (i, v) in study.variants.iter().enumerate() {
        unknown_stem(format!("variants[{i}].specs"), &v.specs)?;
    }
    for (i, s) in study.spec_set.iter().enumerate() {
        unknown_stem(format!("spec_set[{i}].specs"), &s.specs)?;
    }
    if study.eval.episodes == Some(0) {
        return Err(fail("eval.episodes", "Some(0) evaluates nothing: give Some(N) with N >= 1, or None for each spec's eval.episodes".into()));
    }
    let mut cells = Vec::new();
    for spec_name in &study.specs {
        let spec_file = base.join(spec_name);
        let spec_stem = stem(&spec_file);
        let spec_text = std::fs::read_to_string(&spec_file).map_err(|e| fail("specs", format!("{}: cannot read the spec file: {e}", spec_file.display())))?;
        let learners = learners_of(&parse_unvalidated(&spec_text, &spec_file.display().to_string())?);
        for variant in study.variants.iter().filter(|v| v.applies_to(&spec_stem)) {
            for &seed in study.seeds_for(&spec_stem, variant) {
                let index = cells.len();
                let name = format!("{spec_stem}-{}-s{seed}", variant.name);
                let overrides = cell_overrides(&study, &spec_stem, learners, variant, seed).map_err(|m| fail(&format!("cell {index} ({name})"), m))?;
                let spec = parse_with_overrides(&spec_text, &format!("{} (cell {index}, {name})", spec_file.display()), &overrides)?;
                let overrides = overrides.iter().map(|o| format!("{}={}", o.path, o.value)).collect();
                cells.push(Cell { index, name, spec_file: spec_file.clone(), variant: variant.name.clone(), seed, spec, overrides, trained_by: variant.trained_by.clone() });
            }
        }
    }
    for p in &study.eval.paths {
        if !cells.iter().any(|c| c.spec.eval.paths.iter().any(|q| &q.name == p)) {
            return Err(fail("eval.paths", format!("no cell's spec has an eval path {p:?}")));
        }
    }
    Ok((study, cells))
}

/// The learner fields of a spec file that a scale shortens: `learner`, and
/// `target_learner` if the file sets it.
fn learners_of(file: &Spec) -> &'static [&'static str] {
    if file.target_learner.is_some() { &["learner", "target_learner"] } else { &["learner"] }
}

/// A cell's overrides in the order they apply; the scale's warm-up and
/// noise decay go to each of `learners` (see [`learners_of`]).
fn cell_overrides(study: &Study, spec_stem: &str, learners: &[&str], variant: &VariantSpec, seed: u64) -> Result<Vec<Override>, String> {
    let mut v = vec![Override::flag("seed", "seed", seed.to_string())];
    if let Some(s) = study.scale_for(spec_stem) {
        if let Some(e) = s.episodes {
            v.push(Override::flag("scale.episodes", "episode.episodes", e.to_string()));
        }
        for learner in learners {
            v.extend(scale_learner(s, learner));
        }
    }
    let spec_sets = study.spec_sets_of(spec_stem).flat_map(|s| &s.set);
    for s in study.set.iter().chain(spec_sets).chain(&variant.set) {
        v.push(Override::parse_set(s)?);
    }
    Ok(v)
}

/// The scale's overrides of the learner at field `learner`.
fn scale_learner(s: &Scale, learner: &str) -> Vec<Override> {
    let mut v = Vec::new();
    if let Some(w) = s.warmup {
        let mut o = Override::flag("scale.warmup", &format!("{learner}.warmup"), format!("Some({w})"));
        o.origin = format!("scale.warmup {w}");
        v.push(o);
    }
    if let Some(d) = s.noise_decay_steps {
        v.push(Override::flag("scale.noise_decay_steps", &format!("{learner}.noise.decay_steps"), d.to_string()));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("encircle-study-plan-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        write(&d, "a.ron", "(name: \"a\", world: (robots: 3))");
        write(&d, "b.ron", "(name: \"b\", world: (robots: 4))");
        d
    }

    #[test]
    fn cells_are_spec_major_then_variant_then_seed_with_their_overrides() {
        let d = scratch("order");
        let study = write(&d, "s.ron", r#"(name: "t", specs: ["a.ron", "b.ron"], seeds: [5, 6], set: ["episode.steps=17"],
            variants: [(name: "x", set: []), (name: "y", set: ["learner.batch_size=16"])], scale: Some((episodes: Some(3), warmup: Some(100))))"#);
        let (_, cells) = load_study(&study).unwrap();
        let names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["a-x-s5", "a-x-s6", "a-y-s5", "a-y-s6", "b-x-s5", "b-x-s6", "b-y-s5", "b-y-s6"]);
        assert!(cells.iter().enumerate().all(|(i, c)| c.index == i));
        let c = &cells[3];
        assert_eq!((c.spec.seed, c.spec.episode.episodes, c.spec.learner.warmup, c.spec.episode.steps, c.spec.learner.batch_size), (6, 3, Some(100), 17, 16));
        assert_eq!(cells[0].spec.learner.batch_size, 64, "variant x keeps the spec's batch size");
        assert_eq!(cells[4].spec.world.robots, 4);
        assert_eq!(c.group(), "a-y");
    }

    #[test]
    fn cells_trained_elsewhere_carry_their_trainer_and_overrides_that_resolve_their_spec() {
        let d = scratch("elsewhere");
        let study = write(&d, "s.ron", r#"(name: "t", specs: ["a.ron"], seeds: [3], set: ["episode.steps=17"],
            variants: [(name: "x"), (name: "py", trained_by: Some("a script"), set: ["episode.episodes=9"])], scale: Some((episodes: Some(5), warmup: Some(100))))"#);
        let (_, cells) = load_study(&study).unwrap();
        assert!(cells[0].trained_here() && !cells[1].trained_here());
        assert_eq!(cells[1].trained_by.as_deref(), Some("a script"));
        assert_eq!(cells[1].overrides, ["seed=3", "episode.episodes=5", "learner.warmup=Some(100)", "episode.steps=17", "episode.episodes=9"]);
        // The `--set` list a learner outside encircle is handed resolves
        // the spec file to exactly the cell's spec.
        for c in &cells {
            let sets: Vec<Override> = c.overrides.iter().map(|o| Override::parse_set(o).unwrap()).collect();
            assert_eq!(crate::spec::load_file_with(&c.spec_file, &sets).unwrap(), c.spec, "{}", c.name);
        }
        let empty = write(&d, "e.ron", r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x", trained_by: Some(" "))])"#);
        let Err(StudyError::File(e)) = load_study(&empty) else { panic!("a study-file error") };
        assert_eq!(e.field, "variants[0].trained_by", "{e}");
    }

    #[test]
    fn seeds_and_scale_follow_the_variant_then_the_spec_set_then_the_study() {
        let d = scratch("seeds");
        let study = write(&d, "s.ron", r#"(name: "t", specs: ["a.ron", "b.ron"], seeds: [1, 2],
            spec_set: [(specs: ["a"], seeds: [1, 2, 3], scale: Some((episodes: Some(7), noise_decay_steps: Some(99))))],
            variants: [(name: "x"), (name: "y", specs: ["a"], seeds: [9])],
            scale: Some((episodes: Some(5), warmup: Some(100))))"#);
        let (_, cells) = load_study(&study).unwrap();
        let names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["a-x-s1", "a-x-s2", "a-x-s3", "a-y-s9", "b-x-s1", "b-x-s2"]);
        let (a, b) = (&cells[0].spec, &cells[4].spec);
        assert_eq!((a.episode.episodes, decay(&a.learner.noise)), (7, 99), "the spec set's scale replaces the study's");
        assert_ne!(a.learner.warmup, Some(100), "whole: the study's warm-up does not carry over");
        assert_eq!((b.episode.episodes, b.learner.warmup), (5, Some(100)));
        let (_, paper) = load_study_at(&study, true).unwrap();
        assert!(paper.iter().all(|c| c.spec.episode.episodes != 7 && c.spec.episode.episodes != 5), "--paper-scale drops both scales");
        let twice = write(&d, "t.ron", r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x", seeds: [4, 4])])"#);
        let Err(StudyError::File(e)) = load_study(&twice) else { panic!("a study-file error") };
        assert_eq!(e.field, "variants[0].seeds[1]", "{e}");
    }

    fn decay(n: &crate::spec::NoiseSpec) -> u64 {
        match n {
            crate::spec::NoiseSpec::Gaussian { decay_steps, .. } | crate::spec::NoiseSpec::OrnsteinUhlenbeck { decay_steps, .. } => *decay_steps,
        }
    }

    /// The scale reaches a target learner the spec file sets, and one a
    /// variant materialises after it (a copy of the scaled `learner`); the
    /// cells' override lists still resolve the file to their specs, and
    /// `--paper-scale` leaves the file's target learner as written.
    #[test]
    fn the_scale_shortens_a_target_learner_of_the_file_or_of_a_later_override() {
        let d = scratch("target");
        write(&d, "own.ron", "(name: \"own\", world: (robots: 3, target: ()), target_motion: Learned, target_learner: Some((batch_size: 32)))");
        write(&d, "shared.ron", "(name: \"shared\", world: (robots: 3, target: ()), target_motion: Learned)");
        let study = write(&d, "s.ron", r#"(name: "t", specs: ["own.ron", "shared.ron"], seeds: [1],
            variants: [(name: "x"), (name: "robots", set: ["target_learner.actor_preact_l2=0.0", "learner.actor_preact_l2=0.01"])],
            scale: Some((episodes: Some(30), warmup: Some(200), noise_decay_steps: Some(900))))"#);
        let (_, cells) = load_study(&study).unwrap();
        let names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["own-x-s1", "own-robots-s1", "shared-x-s1", "shared-robots-s1"]);
        for c in &cells {
            for (who, l) in [("robots", &c.spec.learner), ("target", c.spec.learner_of(3))] {
                assert_eq!((l.warmup, decay(&l.noise)), (Some(200), 900), "{}: the {who}' learner is scaled", c.name);
            }
            let sets: Vec<Override> = c.overrides.iter().map(|o| Override::parse_set(o).unwrap()).collect();
            assert_eq!(crate::spec::load_file_with(&c.spec_file, &sets).unwrap(), c.spec, "{}", c.name);
        }
        assert_eq!(cells[0].overrides[4..], ["target_learner.warmup=Some(200)", "target_learner.noise.decay_steps=900"]);
        assert_eq!(cells[0].spec.target_learner.as_ref().map(|t| t.batch_size), Some(32), "the file's target learner, scaled");
        assert_eq!((cells[2].spec.target_learner.as_ref(), cells[2].overrides.len()), (None, 4), "no target learner: none made");
        let copy = cells[3].spec.target_learner.as_ref().expect("materialised by the variant");
        assert_eq!(*copy, crate::spec::LearnerSpec { actor_preact_l2: 0.0, ..cells[3].spec.learner.clone() }, "the scaled learner without the penalty");
        assert_eq!(cells[3].spec.learner.actor_preact_l2, 0.01);
        assert_eq!((cells[1].spec.target_learner.as_ref().map(|t| (t.batch_size, t.actor_preact_l2)), cells[1].spec.learner.actor_preact_l2), (Some((32, 0.0)), 0.01));
        let (_, paper) = load_study_at(&study, true).unwrap();
        assert_eq!(paper[0].spec.target_learner, Some(crate::spec::LearnerSpec { batch_size: 32, ..Default::default() }), "as written");
    }

    #[test]
    fn spec_sets_and_restricted_variants_apply_to_their_specs_only() {
        let d = scratch("restrict");
        let study = write(&d, "s.ron", r#"(name: "t", specs: ["a.ron", "b.ron"], seeds: [1], set: ["episode.steps=17"],
            spec_set: [(specs: ["b"], set: ["episode.steps=23"])],
            variants: [(name: "x"), (name: "y", set: ["learner.batch_size=16"], specs: ["a"])])"#);
        let (_, cells) = load_study(&study).unwrap();
        let names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["a-x-s1", "a-y-s1", "b-x-s1"]);
        let steps: Vec<usize> = cells.iter().map(|c| c.spec.episode.steps).collect();
        assert_eq!(steps, [17, 17, 23], "spec_set overrides the study's set for b only");
        assert_eq!(cells[1].spec.learner.batch_size, 16);
    }

    #[test]
    fn the_scale_shrinks_the_run_and_paper_scale_drops_it() {
        let d = scratch("paper");
        let study = write(&d, "s.ron", r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x")],
            scale: Some((episodes: Some(30), warmup: Some(200), noise_decay_steps: Some(900))))"#);
        let (_, short) = load_study(&study).unwrap();
        let (_, paper) = load_study_at(&study, true).unwrap();
        let s = &short[0].spec;
        assert_eq!((s.episode.episodes, s.learner.warmup), (30, Some(200)));
        assert!(matches!(s.learner.noise, crate::spec::NoiseSpec::Gaussian { decay_steps: 900, .. }), "{:?}", s.learner.noise);
        let base = crate::spec::parse_with_overrides("(name: \"a\", world: (robots: 3))", "a.ron", &[Override::flag("seed", "seed", "1".into())]).unwrap();
        assert_eq!(paper[0].spec, base, "--paper-scale: the spec as written");
        assert_eq!(paper[0].name, short[0].name, "the same cell");
    }

    #[test]
    fn two_specs_with_one_stem_are_refused_naming_both_entries() {
        let d = scratch("stems");
        std::fs::create_dir_all(d.join("other")).unwrap();
        write(&d, "other/a.ron", "(name: \"a2\", world: (robots: 4))");
        for (specs, first, second) in [(r#"["a.ron", "b.ron", "other/a.ron"]"#, "a.ron", "other/a.ron"), (r#"["a.ron", "a.ron"]"#, "a.ron", "a.ron")] {
            let p = write(&d, "dup.ron", &format!(r#"(name: "t", specs: {specs}, seeds: [1], variants: [(name: "x")])"#));
            let e = load_study(&p).unwrap_err().to_string();
            assert!(e.contains("dup.ron") && e.contains("same file stem \"a\""), "{e}");
            assert!(e.contains(&format!("{second:?} and specs[0] {first:?}")), "both entries named: {e}");
        }
    }

    #[test]
    fn bad_studies_are_refused_naming_the_field_or_cell() {
        let d = scratch("bad");
        let cases = [
            (r#"(name: "t", specs: ["a.ron"], seeds: [], variants: [(name: "x")])"#, "seeds"),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1, 1], variants: [(name: "x")])"#, "seeds[1]"),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [])"#, "variants"),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x y")])"#, "variants[0].name"),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x", set: ["learner.bach=1"])])"#, "bach"),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x", set: ["learner.batch_size=0"])])"#, "cell 0, a-x-s1"),
            (r#"(name: "t", specs: ["missing.ron"], seeds: [1], variants: [(name: "x")])"#, "missing.ron"),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x")], eval: (paths: ["circle"]))"#, "eval path \"circle\""),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x", specs: ["c"])])"#, "variants[0].specs"),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x")], spec_set: [(specs: ["b"], set: [])])"#, "spec_set[0].specs"),
            (r#"(name: "t", specs: ["a.ron"], seeds: [1], variants: [(name: "x")], typo: 1)"#, "typo"),
        ];
        for (text, expect) in cases {
            let p = write(&d, "bad.ron", text);
            let e = load_study(&p).unwrap_err().to_string();
            assert!(e.contains("bad.ron") || e.contains("a.ron"), "{e}");
            assert!(e.contains(expect), "expected {expect:?} in: {e}");
        }
    }
}
