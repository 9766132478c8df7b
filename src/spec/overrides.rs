//! Overrides of a spec from the command line: `--set PATH=VALUE` (PATH a
//! dotted field path such as `learner.batch_size`, VALUE in RON), and the
//! shorthand flags `--seed`, `--episodes` and `--warmup`, which are
//! overrides of `seed`, `episode.episodes` and `learner.warmup`.
//!
//! An override replaces one field of the *resolved* spec (every default
//! filled in), and the result goes through the same validation as a file, so
//! an override gets the error the file would, naming the override and the
//! field. The replacement is made on the value, not on text: the resolved
//! spec is deserialised again with the field at PATH read from VALUE by the
//! field's own type (`splice`, which says why that and not `ron::Value`), so
//! every field type, enums and their payloads included, takes exactly the
//! syntax it takes in a spec file, and every other field keeps its value
//! bit for bit. A field the resolved spec leaves out at its default
//! (`learner.algorithm` while `Ddpg`) is set whole like any other (a path
//! into it is refused). A path that ends at a struct replaces it whole, as
//! in a spec file: the fields VALUE leaves out take their defaults, not
//! their current values.
//!
//! A path through an Option is refused (`learner.warmup.x`), with one
//! exception: `target_learner`. A path into it goes into its learner when
//! it is set, and, while it is `None`, into a copy of `learner` as it is at
//! that moment (the learner the target learns with until then), so
//! `target_learner.actor_preact_l2=0.0` changes that one field of the
//! target's learner, and a later override of `learner` reaches the robots
//! alone. The copy carries whatever earlier overrides (a study's seed and
//! scale) put into `learner`. `target_learner=Some((...))` sets it whole.

use super::load::parse_unvalidated;
use super::splice::{splice, Refusal};
use super::{to_ron_string, validate, Spec, SpecError};
use std::borrow::Cow;

/// One field replacement, with the words the user typed for it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Override {
    /// Dotted field path, e.g. `learner.batch_size`.
    pub path: String,
    /// The new value, in RON.
    pub value: String,
    /// How the user asked for it (`--set learner.batch_size=128`,
    /// `--episodes 500`), for error messages.
    pub origin: String,
}

impl Override {
    /// `PATH=VALUE` as given to `--set`.
    pub fn parse_set(arg: &str) -> Result<Override, String> {
        let (path, value) = arg.split_once('=').ok_or_else(|| format!("--set {arg}: expected PATH=VALUE, e.g. learner.batch_size=128"))?;
        let (path, value) = (path.trim(), value.trim());
        if path.is_empty() || value.is_empty() {
            return Err(format!("--set {arg}: expected PATH=VALUE with both parts non-empty, e.g. formation.omega_star=0.6"));
        }
        Ok(Override { path: path.to_string(), value: value.to_string(), origin: format!("--set {path}={value}") })
    }

    /// The override a shorthand flag stands for, e.g. `flag("--episodes",
    /// "episode.episodes", "500")`.
    pub fn flag(flag: &str, path: &str, value: String) -> Override {
        Override { origin: format!("{flag} {value}"), path: path.to_string(), value }
    }
}

/// The spec of `text` (named `file` in errors) with `overrides` applied in
/// order, validated once at the end.
pub fn parse_with_overrides(text: &str, file: &str, overrides: &[Override]) -> Result<Spec, SpecError> {
    let mut spec = parse_unvalidated(text, file)?;
    for o in overrides {
        spec = apply(&spec, o).map_err(|e| e.in_file(&with_origin(file, o)))?;
    }
    let origins: Vec<&str> = overrides.iter().map(|o| o.origin.as_str()).collect();
    let named = if origins.is_empty() { file.to_string() } else { format!("{file} (with {})", origins.join(", ")) };
    validate(&spec).map_err(|e| e.in_file(&named))?;
    Ok(spec)
}

fn with_origin(file: &str, o: &Override) -> String {
    format!("{file} (with {})", o.origin)
}

/// The one Option a path may go through (see the module doc).
const TARGET_LEARNER: &str = "target_learner";

/// `spec` with the field at `o.path` replaced by `o.value` (not validated).
pub fn apply(spec: &Spec, o: &Override) -> Result<Spec, SpecError> {
    let segments: Vec<&str> = o.path.split('.').collect();
    let data = to_ron_string(&as_seen_from(spec, &segments));
    splice(&data, &segments, &[TARGET_LEARNER], &o.value).map_err(|refusal| match refusal {
        Refusal::Path(message) => SpecError::invalid(&o.path, message),
        Refusal::Value { field, message } => SpecError::invalid(&field, format!("value {:?} does not fit: {message}", o.value)),
        Refusal::Data(message) => SpecError::invalid("", message),
    })
}

/// `spec` as an override at `path` finds it: with `target_learner` a copy
/// of `learner` when the path goes into it while it is `None`.
fn as_seen_from<'a>(spec: &'a Spec, path: &[&str]) -> Cow<'a, Spec> {
    if path.len() > 1 && path[0] == TARGET_LEARNER && spec.target_learner.is_none() {
        Cow::Owned(Spec { target_learner: Some(spec.learner.clone()), ..spec.clone() })
    } else {
        Cow::Borrowed(spec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Algorithm;

    fn base() -> String {
        to_ron_string(&Spec { world: super::super::WorldSpec { robots: 3, ..Default::default() }, ..Default::default() })
    }

    fn set(arg: &str) -> Result<Spec, SpecError> {
        parse_with_overrides(&base(), "base.ron", &[Override::parse_set(arg).unwrap()])
    }

    #[test]
    fn sets_numbers_options_enums_and_nested_enum_fields() {
        assert_eq!(set("learner.batch_size=128").unwrap().learner.batch_size, 128);
        assert_eq!(set("formation.omega_star=0.6").unwrap().formation.omega_star, 0.6);
        assert_eq!(set("learner.warmup=Some(500)").unwrap().learner.warmup, Some(500));
        assert_eq!(set("reward.rho_gate_scope=Episode").unwrap().reward.rho_gate_scope, super::super::CollisionGateScope::Episode);
        let s = set("learner.noise.sigma_end=0.2").unwrap();
        assert!(matches!(s.learner.noise, super::super::NoiseSpec::Gaussian { sigma_end, .. } if sigma_end == 0.2));
        let s = set("learner.noise=OrnsteinUhlenbeck(theta: 0.15, sigma_start: 0.3, sigma_end: 0.1, decay_steps: 10)").unwrap();
        assert!(matches!(s.learner.noise, super::super::NoiseSpec::OrnsteinUhlenbeck { theta, .. } if theta == 0.15));
        assert_eq!(set("learner.hidden=[32, 32]").unwrap().learner.hidden, vec![32, 32]);
        // Nothing else moves.
        let mut expect: Spec = parse_with_overrides(&base(), "b", &[]).unwrap();
        expect.learner.batch_size = 128;
        assert_eq!(set("learner.batch_size=128").unwrap(), expect);
    }

    /// `learner.algorithm` is absent from the resolved text while it is
    /// DDPG, yet can be set, whole or (once TD3) field by field.
    #[test]
    fn the_algorithm_is_set_although_the_resolved_spec_omits_its_default() {
        assert!(!base().contains("algorithm"), "DDPG is left out of the resolved spec");
        let td3 = super::super::Td3Spec::default();
        assert_eq!(set("learner.algorithm=Td3(())").unwrap().learner.algorithm, Algorithm::Td3(td3));
        let s = set("learner.algorithm=Td3((policy_delay: 3))").unwrap();
        assert_eq!(s.learner.algorithm, Algorithm::Td3(super::super::Td3Spec { policy_delay: 3, ..td3 }));
        let text = to_ron_string(&s);
        let again = parse_with_overrides(&text, "td3.ron", &[Override::parse_set("learner.algorithm.policy_noise=0.3").unwrap()]).unwrap();
        assert_eq!(again.learner.algorithm, Algorithm::Td3(super::super::Td3Spec { policy_delay: 3, policy_noise: 0.3, ..td3 }));
        assert_eq!(set("learner.algorithm=Ddpg").unwrap(), parse_with_overrides(&base(), "b", &[]).unwrap());
        let e = set("learner.algorithm=Td3((policy_delay: 0))").unwrap_err();
        assert_eq!(e.field, "learner.algorithm.policy_delay", "{e}");
        let e = set("learner.algorithm=Td3((policy_noise: -0.1))").unwrap_err();
        assert_eq!(e.field, "learner.algorithm.policy_noise", "{e}");
        let e = set("learner.algorithm=Td3((noise_clip: inf))").unwrap_err();
        assert_eq!(e.field, "learner.algorithm.noise_clip", "{e}");
        let e = set("learner.algorithm=Td3((delay: 2))").unwrap_err().to_string();
        assert!(e.contains("delay") && e.contains("policy_delay"), "{e}");
    }

    /// A spec with every enum at a variant that has fields.
    fn td3_base() -> String {
        let mut s = parse_with_overrides(&base(), "b", &[]).unwrap();
        s.learner.algorithm = Algorithm::Td3(super::super::Td3Spec::default());
        s.learner.noise = super::super::NoiseSpec::OrnsteinUhlenbeck { theta: 0.15, sigma_start: 0.3, sigma_end: 0.1, decay_steps: 10 };
        s.target_motion = super::super::TargetMotion::Circle { centre: (0.1, -0.2), radius: 0.3, period: 10.0 };
        to_ron_string(&s)
    }

    fn set_on(text: &str, arg: &str) -> Result<Spec, SpecError> {
        parse_with_overrides(text, "td3.ron", &[Override::parse_set(arg).unwrap()])
    }

    /// A field of an enum's payload is named through the enum, and only
    /// that field moves (the variant and its other fields stay).
    #[test]
    fn sets_a_field_inside_an_enum_payload() {
        let text = td3_base();
        let before = parse_with_overrides(&text, "b", &[]).unwrap();
        let s = set_on(&text, "learner.algorithm.policy_delay=5").unwrap();
        let mut expect = before.clone();
        expect.learner.algorithm = Algorithm::Td3(super::super::Td3Spec { policy_delay: 5, ..Default::default() });
        assert_eq!(s, expect);
        let s = set_on(&text, "target_motion.radius=0.4").unwrap();
        let mut expect = before.clone();
        expect.target_motion = super::super::TargetMotion::Circle { centre: (0.1, -0.2), radius: 0.4, period: 10.0 };
        assert_eq!(s, expect);
        let s = set_on(&text, "learner.noise.theta=0.25").unwrap();
        assert!(matches!(s.learner.noise, super::super::NoiseSpec::OrnsteinUhlenbeck { theta, sigma_start, .. } if theta == 0.25 && sigma_start == 0.3));
        let e = set_on(&text, "learner.algorithm.delay=2").unwrap_err().to_string();
        assert!(e.contains("`learner.algorithm` has no field `delay`; its fields are: policy_noise, noise_clip, policy_delay"), "{e}");
        let e = set_on(&text, "target_motion.centre.x=1").unwrap_err().to_string();
        assert!(e.contains("`target_motion.centre` is a single value"), "{e}");
    }

    /// A value that does not fit a payload's field is named as a spec
    /// file's error names it: through the variant.
    #[test]
    fn a_bad_value_in_a_payload_is_named_as_in_a_file() {
        let e = set_on(&td3_base(), "learner.algorithm.policy_noise=abc").unwrap_err();
        assert_eq!(e.field, "learner.algorithm.Td3.policy_noise", "{e}");
        let file = td3_base().replace("policy_noise: 0.2", "policy_noise: abc");
        assert_eq!(parse_with_overrides(&file, "f", &[]).unwrap_err().field, e.field);
        let e = set("learner.hidden=[32, -1]").unwrap_err();
        assert_eq!(e.field, "learner.hidden[1]", "{e}");
    }

    /// TD3 replaces DDPG whole, its fields given or defaulted, and nothing
    /// else moves.
    #[test]
    fn sets_td3_on_a_ddpg_spec() {
        let s = set("learner.algorithm=Td3((policy_noise: 0.1, noise_clip: 0.3, policy_delay: 4))").unwrap();
        let mut expect = parse_with_overrides(&base(), "b", &[]).unwrap();
        expect.learner.algorithm = Algorithm::Td3(super::super::Td3Spec { policy_noise: 0.1, noise_clip: 0.3, policy_delay: 4 });
        assert_eq!(s, expect);
        assert!(to_ron_string(&s).contains("algorithm: Td3("), "the resolved spec now has it");
        let e = set("learner.algorithm.policy_delay=3").unwrap_err().to_string();
        assert!(e.contains("`learner.algorithm` is a single value, not a struct: set it whole"), "{e}");
    }

    /// An f64 set and every f64 kept are the same bits; a non-finite one
    /// the file holds survives another field's override to be refused by
    /// validation, as the file alone would be.
    #[test]
    fn floats_keep_every_bit() {
        for (text, x) in [("0.1", 0.1f64), ("1e-300", 1e-300), ("-0.0", -0.0), ("5e-324", 5e-324), ("0.30000000000000004", 0.1 + 0.2)] {
            let s = set(&format!("reward.k1={text}")).unwrap();
            assert_eq!(s.reward.k1.to_bits(), x.to_bits(), "{text}");
        }
        let mut odd = parse_with_overrides(&base(), "b", &[]).unwrap();
        odd.reward.k3 = 1.0 / 3.0;
        odd.world.dt = 1e-300;
        let s = parse_with_overrides(&to_ron_string(&odd), "b", &[Override::parse_set("seed=7").unwrap()]).unwrap();
        assert_eq!((s.reward.k3.to_bits(), s.world.dt.to_bits(), s.seed), ((1.0f64 / 3.0).to_bits(), 1e-300f64.to_bits(), 7));
        let inf = base().replace("k1: 2000.0", "k1: inf");
        let alone = parse_with_overrides(&inf, "b", &[]).unwrap_err();
        let with = parse_with_overrides(&inf, "b", &[Override::parse_set("seed=7").unwrap()]).unwrap_err();
        assert_eq!((with.field.as_str(), &with.message), ("reward.k1", &alone.message));
    }

    /// A value is one RON value: text after it is refused, naming the field.
    #[test]
    fn text_after_the_value_is_refused() {
        let e = set("world.robot.radius=0.1, mass: 2.0").unwrap_err();
        assert_eq!(e.field, "world.robot.radius", "{e}");
        assert!(e.to_string().contains("--set world.robot.radius=0.1, mass: 2.0") && e.message.contains("trailing"), "{e}");
        assert_eq!(set("learner.batch_size=12 // a comment").unwrap().learner.batch_size, 12);
    }

    #[test]
    fn a_bad_path_names_the_override_and_the_known_fields() {
        let e = set("learner.bach_size=128").unwrap_err().to_string();
        assert!(e.contains("--set learner.bach_size=128") && e.contains("`learner` has no field `bach_size`") && e.contains("batch_size"), "{e}");
        let e = set("nothing=1").unwrap_err().to_string();
        assert!(e.contains("the spec has no field `nothing`") && e.contains("learner"), "{e}");
        let e = set("seed.x=1").unwrap_err().to_string();
        assert!(e.contains("`seed` is a single value"), "{e}");
        assert!(Override::parse_set("learner.batch_size").is_err());
        assert!(Override::parse_set("=3").is_err());
    }

    #[test]
    fn a_path_through_an_option_is_refused_and_the_last_override_of_a_field_wins() {
        let e = set("learner.warmup.x=1").unwrap_err().to_string();
        assert!(e.contains("`learner.warmup` is a single value"), "{e}");
        let twice = [Override::parse_set("learner.batch_size=32").unwrap(), Override::parse_set("learner.batch_size=96").unwrap()];
        assert_eq!(parse_with_overrides(&base(), "base.ron", &twice).unwrap().learner.batch_size, 96);
    }

    #[test]
    fn a_bad_value_names_the_override_and_the_field() {
        let e = set("learner.batch_size=abc").unwrap_err().to_string();
        assert!(e.contains("--set learner.batch_size=abc") && e.contains("learner.batch_size") && e.contains("\"abc\""), "{e}");
        let e = set("reward.rho_gate_scope=Sometimes").unwrap_err().to_string();
        assert!(e.contains("rho_gate_scope"), "{e}");
    }

    #[test]
    fn an_invalid_result_gets_the_validation_error_of_a_file() {
        let e = set("learner.batch_size=0").unwrap_err();
        assert_eq!(e.field, "learner.batch_size");
        assert!(e.file.contains("base.ron (with --set learner.batch_size=0)"), "{e}");
        let e = parse_with_overrides(&base(), "base.ron", &[Override::flag("--episodes", "episode.episodes", "0".into())]).unwrap_err();
        assert_eq!(e.field, "episode.episodes");
        assert!(e.to_string().contains("--episodes 0"), "{e}");
    }

    /// A Sim III spec: the target learns, with the robots' learner.
    fn learned_base() -> String {
        let target = super::super::BodySpec { max_speed: 0.6, ..Default::default() };
        let world = super::super::WorldSpec { robots: 3, target, ..Default::default() };
        to_ron_string(&Spec { world, target_motion: super::super::TargetMotion::Learned, ..Default::default() })
    }

    fn set_all(text: &str, args: &[&str]) -> Result<Spec, SpecError> {
        let overrides: Vec<Override> = args.iter().map(|a| Override::parse_set(a).unwrap()).collect();
        parse_with_overrides(text, "sim3.ron", &overrides)
    }

    /// The one Option a path goes through: into an unset `target_learner`
    /// from a copy of `learner` as the earlier overrides left it, after
    /// which `learner` and the target's learner move apart.
    #[test]
    fn a_path_into_an_unset_target_learner_starts_from_the_robots_learner() {
        let s = set_all(&learned_base(), &["seed=7", "learner.warmup=Some(500)", "target_learner.actor_preact_l2=0.0", "learner.actor_preact_l2=0.01"]).unwrap();
        assert_eq!((s.learner.warmup, s.learner.actor_preact_l2), (Some(500), 0.01));
        let target = s.target_learner.clone().expect("materialised");
        assert_eq!(target, crate::spec::LearnerSpec { warmup: Some(500), ..Default::default() }, "the copy carries the earlier warm-up, not the later penalty");
        assert_eq!((s.learner_of(2).actor_preact_l2, s.learner_of(3).actor_preact_l2), (0.01, 0.0), "robots 0..3, then the target");
        // Once set, a path goes into it and copies nothing again.
        let again = set_all(&to_ron_string(&s), &["learner.batch_size=32", "target_learner.batch_size=16"]).unwrap();
        assert_eq!((again.learner.batch_size, again.target_learner.as_ref().unwrap().batch_size, again.target_learner.as_ref().unwrap().warmup), (32, 16, Some(500)));
        // A copy that changes nothing is the shared learner written out.
        let same = set_all(&learned_base(), &["target_learner.actor_preact_l2=0.0"]).unwrap();
        assert_eq!(same.target_learner.as_ref(), Some(&same.learner));
        assert!(to_ron_string(&same).contains("target_learner: Some(("), "{}", to_ron_string(&same));
    }

    /// Set whole, `target_learner` is a normal override: the fields left out
    /// take their defaults; `None` takes it away again.
    #[test]
    fn target_learner_is_set_whole_like_any_field() {
        let s = set_all(&learned_base(), &["learner.actor_preact_l2=0.01", "target_learner=Some((batch_size: 32))"]).unwrap();
        assert_eq!(s.target_learner, Some(crate::spec::LearnerSpec { batch_size: 32, ..Default::default() }));
        let none = set_all(&to_ron_string(&s), &["target_learner=None"]).unwrap();
        assert_eq!(none.target_learner, None);
        assert_eq!(to_ron_string(&none), to_ron_string(&parse_with_overrides(&learned_base(), "b", &[Override::parse_set("learner.actor_preact_l2=0.01").unwrap()]).unwrap()));
    }

    /// Errors inside the target's learner name it as a spec file would;
    /// every other Option is still a single value, inside it too.
    #[test]
    fn errors_in_the_target_learner_name_the_field_and_other_options_stay_closed() {
        let e = set_all(&learned_base(), &["target_learner.bach_size=1"]).unwrap_err().to_string();
        assert!(e.contains("`target_learner` has no field `bach_size`") && e.contains("batch_size"), "{e}");
        let e = set_all(&learned_base(), &["target_learner.actor_preact_l2=abc"]).unwrap_err();
        assert_eq!(e.field, "target_learner.actor_preact_l2", "{e}");
        let e = set_all(&learned_base(), &["target_learner.batch_size=0"]).unwrap_err();
        assert_eq!(e.field, "target_learner.batch_size", "validated as `learner` is: {e}");
        let e = set_all(&learned_base(), &["target_learner.warmup.x=1"]).unwrap_err().to_string();
        assert!(e.contains("`target_learner.warmup` is a single value"), "{e}");
        let e = set_all(&learned_base(), &["eval.steps.x=1"]).unwrap_err().to_string();
        assert!(e.contains("`eval.steps` is a single value"), "{e}");
        let e = set("target_learner.actor_preact_l2=0.0").unwrap_err();
        assert_eq!(e.field, "target_learner", "a stationary target learns nothing: {e}");
    }
}
