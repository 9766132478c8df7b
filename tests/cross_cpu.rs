//! Byte-identical output across CPU feature sets and thread counts: the same
//! release binary trains, evaluates, plots and replays a smoke spec natively
//! (2 threads and 1 thread) and under `qemu-x86_64 -cpu Nehalem` (no AVX, no
//! FMA) and `-cpu Haswell` (AVX2 + FMA); every output file, figures and the
//! replay GIF included, must match byte for byte. Only `manifest.json` may differ (wall
//! times and the kernel path), and the test uses it to prove that different
//! kernel paths ran (`sse2` under Nehalem, `avx2` under Haswell, the widest
//! the host has natively).
//!
//! `.ci/run` installs Debian's `qemu-user`; without it this test fails rather
//! than passing silently, unless ENCIRCLE_SKIP_QEMU=1 is set.

use std::path::{Path, PathBuf};
use std::process::Command;

fn tiny_spec(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/sim3_escaping.ron")).unwrap();
    let text = text
        .replace(
            "episode: (episodes: 60000, steps: 60)",
            "episode: (episodes: 3, steps: 30), learner: (warmup: Some(64), batch_size: 32, critic_input: AllActions), eval: (episodes: 1, steps: Some(20))",
        );
    assert!(text.contains("episodes: 3") && text.contains("episodes: 1, steps: Some(20)"), "test setup: spec text changed");
    let p = dir.join("tiny.ron");
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs `encircle ARGS` under `prefix` (e.g. qemu with a CPU model).
fn encircle(prefix: &[&str], args: &[&std::ffi::OsStr]) {
    let bin = env!("CARGO_BIN_EXE_encircle");
    let mut cmd = if prefix.is_empty() { Command::new(bin) } else { Command::new(prefix[0]) };
    if !prefix.is_empty() {
        cmd.args(&prefix[1..]).arg(bin);
    }
    let o = cmd.args(args).output().expect("run encircle");
    assert!(o.status.success(), "{prefix:?} encircle {args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
}

/// Train, eval, plot and replay (learned and baseline side by side) into `out`.
fn pipeline(prefix: &[&str], spec: &Path, out: &Path, threads: &str) {
    encircle(prefix, &["train".as_ref(), spec.as_os_str(), "--out".as_ref(), out.as_os_str(), "--threads".as_ref(), threads.as_ref()]);
    encircle(prefix, &["eval".as_ref(), out.as_os_str()]);
    encircle(prefix, &["plot".as_ref(), out.as_os_str()]);
    encircle(prefix, &["replay".as_ref(), out.as_os_str(), "--with-baseline".as_ref()]);
}

/// The kernel path recorded by the training stage of a run's manifest.
fn kernels(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest.json");
    let key = "\"kernels\": \"";
    let at = text.find(key).expect("kernels field") + key.len();
    text[at..].split('"').next().unwrap().to_string()
}

/// Every file of a run but its manifest, relative and sorted.
fn outputs(dir: &Path) -> Vec<String> {
    fn walk(root: &Path, d: &Path, out: &mut Vec<String>) {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                if rel != "manifest.json" {
                    out.push(rel);
                }
            }
        }
    }
    let mut v = Vec::new();
    walk(dir, dir, &mut v);
    v.sort();
    v
}

/// Fails naming the first file (and, for text, the first line) that differs.
fn assert_identical(reference: &Path, other: &Path, what: &str) {
    let files = outputs(reference);
    assert_eq!(files, outputs(other), "{what}: different sets of output files");
    for f in &files {
        let (a, b) = (std::fs::read(reference.join(f)).unwrap(), std::fs::read(other.join(f)).unwrap());
        if a == b {
            continue;
        }
        if let (Ok(ta), Ok(tb)) = (std::str::from_utf8(&a), std::str::from_utf8(&b)) {
            let (n, (la, lb)) = ta.lines().zip(tb.lines()).enumerate().find(|(_, (x, y))| x != y).unwrap_or((ta.lines().count().min(tb.lines().count()), ("<end>", "<end>")));
            panic!("{what}: {f} differs first at line {}:\n  reference: {la}\n  {what}: {lb}", n + 1);
        }
        let at = a.iter().zip(&b).position(|(x, y)| x != y).unwrap_or(a.len().min(b.len()));
        panic!("{what}: {f} differs first at byte {at}");
    }
}

#[test]
fn outputs_are_identical_across_cpu_models_and_thread_counts() {
    if std::env::var("ENCIRCLE_SKIP_QEMU").as_deref() == Ok("1") {
        eprintln!("skipped: ENCIRCLE_SKIP_QEMU=1");
        return;
    }
    let have_qemu = Command::new("qemu-x86_64").arg("--version").output().map(|o| o.status.success()).unwrap_or(false);
    assert!(have_qemu, "qemu-x86_64 not found: install Debian's qemu-user (the CI script does), or set ENCIRCLE_SKIP_QEMU=1");
    let dir = std::env::temp_dir().join("encircle-cross-cpu");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = tiny_spec(&dir);
    let native = dir.join("native-2-threads");
    pipeline(&[], &spec, &native, "2");
    assert_eq!(outputs(&native).len(), 14, "spec, episodes, 5 policies, eval csv + md, trajectory, 3 figures, replay GIF: {:?}", outputs(&native));
    let one = dir.join("native-1-thread");
    pipeline(&[], &spec, &one, "1");
    assert_identical(&native, &one, "1 thread");
    for (cpu, path, threads) in [("Nehalem", "sse2", "1"), ("Haswell", "avx2", "2")] {
        let out = dir.join(cpu);
        pipeline(&["qemu-x86_64", "-cpu", cpu], &spec, &out, threads);
        assert_eq!(kernels(&out), path, "qemu -cpu {cpu} should take the {path} kernels");
        assert_identical(&native, &out, &format!("qemu -cpu {cpu} ({path} kernels, {threads} threads; native: {})", kernels(&native)));
    }
}
