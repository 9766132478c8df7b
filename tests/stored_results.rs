//! The full-scale results committed in `results/` are what this code
//! produces from them: every file a run's manifest lists is present with the
//! recorded sha256, every figure regenerated from the run's CSV files alone
//! is byte-identical to the stored one (the Sim I comparison figure
//! included), and every stored replay GIF is remade byte for byte by the
//! command its manifest records. Re-running the training itself takes
//! hours; see README.

use encircle::experiment::digest::sha256_hex;
use encircle::experiment::manifest::Manifest;
use std::path::{Path, PathBuf};
use std::process::Command;

fn results() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("results")
}

/// The four full-scale runs, one per reproduction spec.
const FULL_SCALE: [&str; 4] = ["sim1_no_priority", "sim1_priority", "sim2_moving", "sim3_escaping"];

/// The full-scale run directories under results/. Fails unless all four
/// are there, each trained at the scale of its reproduction spec (the same
/// resolved spec, so the same episode count), so no test below can pass on
/// a partial or reduced `results/`.
fn stored_runs() -> Vec<PathBuf> {
    FULL_SCALE
        .iter()
        .map(|name| {
            let run = results().join(name);
            assert!(run.join("manifest.json").is_file(), "{}: missing (no manifest.json); results/ must hold all four full-scale runs", run.display());
            let stored = encircle::spec::load_file(&run.join("spec.ron")).unwrap();
            let repro = encircle::spec::load_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("reproductions/{name}.ron"))).unwrap();
            assert_eq!(stored, repro, "{}: its spec.ron is not reproductions/{name}.ron resolved (a reduced or edited run?)", run.display());
            run
        })
        .collect()
}

fn plot(args: &[&std::ffi::OsStr]) {
    let o = Command::new(env!("CARGO_BIN_EXE_encircle")).arg("plot").args(args).output().unwrap();
    assert!(o.status.success(), "encircle plot {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// Copies a run's spec and CSV files (no figures, no policies) to `to`.
fn copy_inputs(run: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(run).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name == "spec.ron" || name.ends_with(".csv") {
            std::fs::copy(e.path(), to.join(&name)).unwrap();
        }
    }
}

#[test]
fn stored_files_match_their_manifests() {
    for run in stored_runs() {
        let m: Manifest = serde_json::from_slice(&std::fs::read(run.join("manifest.json")).unwrap()).unwrap();
        assert!(m.stages.contains_key("train"), "{}: no train stage", run.display());
        for (f, sha) in &m.files {
            let bytes = std::fs::read(run.join(f)).unwrap_or_else(|e| panic!("{}: {f}: {e}", run.display()));
            assert_eq!(&sha256_hex(&bytes), sha, "{}: {f} does not match its manifest", run.display());
        }
    }
}

#[test]
fn stored_figures_regenerate_byte_for_byte() {
    let tmp = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-stored-results");
    let _ = std::fs::remove_dir_all(&tmp);
    for run in stored_runs() {
        let name = run.file_name().unwrap().to_owned();
        let copy = tmp.join(&name);
        copy_inputs(&run, &copy);
        plot(&[copy.as_os_str()]);
        for e in std::fs::read_dir(&run).unwrap().flatten() {
            let f = e.file_name().to_string_lossy().into_owned();
            if f.ends_with(".png") {
                let again = std::fs::read(copy.join(&f)).unwrap_or_else(|err| panic!("{}: {f} was not regenerated: {err}", run.display()));
                assert!(std::fs::read(e.path()).unwrap() == again, "{}: {f} differs when regenerated from the stored CSV files", run.display());
            }
        }
    }
    let cmp = results().join("sim1_comparison.png");
    assert!(cmp.is_file(), "results/sim1_comparison.png is missing");
    let (a, b) = (tmp.join("sim1_no_priority"), tmp.join("sim1_priority"));
    let out = tmp.join("sim1_comparison.png");
    plot(&[a.as_os_str(), b.as_os_str(), "--compare".as_ref(), out.as_os_str()]);
    assert!(std::fs::read(&cmp).unwrap() == std::fs::read(&out).unwrap(), "results/sim1_comparison.png differs when regenerated");
}

/// The options of a recorded `encircle replay RUN ...` command line, without
/// the program, the subcommand, RUN and any `--out FILE`.
fn replay_options(command: &[String]) -> Vec<String> {
    assert_eq!(command.get(1).map(String::as_str), Some("replay"), "a .gif stage is a replay: {command:?}");
    let mut opts = Vec::new();
    let mut args = command[3..].iter();
    while let Some(a) = args.next() {
        if a == "--out" {
            args.next();
        } else {
            opts.push(a.clone());
        }
    }
    opts
}

#[test]
fn stored_replays_regenerate_byte_for_byte() {
    let tmp = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("encircle-stored-replays");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    for run in stored_runs() {
        let m: Manifest = serde_json::from_slice(&std::fs::read(run.join("manifest.json")).unwrap()).unwrap();
        for (name, stage) in m.stages.iter().filter(|(n, _)| n.ends_with(".gif")) {
            let out = tmp.join(format!("{}_{name}", run.file_name().unwrap().to_string_lossy()));
            let o = Command::new(env!("CARGO_BIN_EXE_encircle")).arg("replay").arg(&run).args(replay_options(&stage.command)).arg("--out").arg(&out).output().unwrap();
            assert!(o.status.success(), "{}: {name}: {}", run.display(), String::from_utf8_lossy(&o.stderr));
            assert!(std::fs::read(run.join(name)).unwrap() == std::fs::read(&out).unwrap(), "{}: {name} differs when made again by {:?}", run.display(), stage.command);
        }
    }
}
