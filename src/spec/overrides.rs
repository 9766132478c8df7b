//! Overrides of a spec from the command line: `--set PATH=VALUE` (PATH a
//! dotted field path such as `learner.batch_size`, VALUE in RON), and the
//! shorthand flags `--seed`, `--episodes` and `--warmup`, which are
//! overrides of `seed`, `episode.episodes` and `learner.warmup`.
//!
//! An override replaces one field of the *resolved* spec (every default
//! filled in), and the result goes through the same validation as a file, so
//! an override gets the error the file would, naming the override and the
//! field. The replacement works on the canonical RON text of the resolved
//! spec (one field per line, four spaces per level), so every field type,
//! enums included, takes exactly the syntax it takes in a spec file. Fields
//! the resolved text leaves out at their default (`learner.algorithm`) are
//! written back in before the edit, so they can be set like any other.

use super::load::parse_unvalidated;
use super::{to_ron_string, validate, Algorithm, Spec, SpecError};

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

/// `spec` with the field at `o.path` replaced by `o.value` (not validated).
pub fn apply(spec: &Spec, o: &Override) -> Result<Spec, SpecError> {
    let text = editable_text(spec);
    let segments: Vec<&str> = o.path.split('.').collect();
    let edited = replace_field(&text, &segments, &o.value).map_err(|m| SpecError::invalid(&o.path, m))?;
    parse_unvalidated(&edited, "").map_err(|e| {
        let mut e = if e.field.is_empty() { SpecError { field: o.path.clone(), ..e } } else { e };
        // The position is in generated text, which the user never saw.
        e.position = None;
        e.message = format!("value {:?} does not fit: {}", o.value, e.message);
        e
    })
}

/// The resolved spec's canonical text with every field it omits at its
/// default written out (in the struct's order: `algorithm` opens
/// `learner`).
fn editable_text(spec: &Spec) -> String {
    let text = to_ron_string(spec);
    if !spec.learner.algorithm.is_ddpg() {
        return text;
    }
    let default = ron::to_string(&Algorithm::Ddpg).expect("an Algorithm always serialises");
    let opening = "    learner: (";
    let mut out = String::with_capacity(text.len() + 32);
    for line in text.lines() {
        out.push_str(line);
        out.push('\n');
        if line == opening {
            out.push_str(&format!("        algorithm: {default},\n"));
        }
    }
    out
}

/// Replaces the value of the field at `path` in the canonical pretty RON
/// text of a spec; errors name the first segment that does not exist.
fn replace_field(text: &str, path: &[&str], value: &str) -> Result<String, String> {
    let lines: Vec<&str> = text.lines().collect();
    // The root struct's fields lie between its `(` and `)` lines.
    let (mut lo, mut hi) = (1, lines.len().saturating_sub(1));
    for (depth, seg) in path.iter().enumerate() {
        let indent = " ".repeat(4 * (depth + 1));
        let prefix = format!("{indent}{seg}: ");
        let at = (lo..hi).find(|&i| lines[i].starts_with(&prefix));
        let Some(at) = at else {
            let here = if depth == 0 { "the spec".to_string() } else { format!("`{}`", path[..depth].join(".")) };
            return Err(format!("{here} has no field `{seg}`; its fields are: {}", fields_at(&lines[lo..hi], &indent).join(", ")));
        };
        let end = value_end(&lines, at, &indent);
        if depth + 1 == path.len() {
            let mut out: Vec<String> = lines[..at].iter().map(|s| s.to_string()).collect();
            out.push(format!("{prefix}{value},"));
            out.extend(lines[end + 1..].iter().map(|s| s.to_string()));
            let mut s = out.join("\n");
            s.push('\n');
            return Ok(s);
        }
        if end == at || !lines[at].ends_with('(') {
            return Err(format!("`{}` is a single value, not a struct: set it whole, e.g. --set {}=...", path[..=depth].join("."), path[..=depth].join(".")));
        }
        (lo, hi) = (at + 1, end);
    }
    Err("empty field path".into())
}

/// The line that closes the value starting on line `at` (itself when the
/// value fits on one line).
fn value_end(lines: &[&str], at: usize, indent: &str) -> usize {
    let opens = lines[at].ends_with('(') || lines[at].ends_with('[');
    if !opens {
        return at;
    }
    (at + 1..lines.len())
        .find(|&i| lines[i].starts_with(indent) && !lines[i][indent.len()..].starts_with(' ') && (lines[i][indent.len()..].starts_with(')') || lines[i][indent.len()..].starts_with(']')))
        .expect("canonical RON closes every value it opens")
}

/// Field names at one level of the canonical text.
fn fields_at(lines: &[&str], indent: &str) -> Vec<String> {
    lines
        .iter()
        .filter(|l| l.starts_with(indent) && !l[indent.len()..].starts_with(' '))
        .filter_map(|l| l[indent.len()..].split_once(": ").map(|(k, _)| k.to_string()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
