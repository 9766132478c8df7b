//! Byte-identical output across CPU feature sets and thread counts: the same
//! release binary trains, evaluates, plots and replays a smoke spec natively
//! (2 threads and 1 thread) and under `qemu-x86_64 -cpu Nehalem` (no AVX, no
//! FMA) and `-cpu Haswell` (AVX2 + FMA); every output file, figures and the
//! replay GIF included, must match byte for byte. Only `manifest.json` may differ (wall
//! times and the kernel path), and the test uses it to prove that different
//! kernel paths ran (`sse2` under Nehalem, `avx2` under Haswell, the widest
//! the host has natively).
//!
//! Without Debian's `qemu-user` (or with ENCIRCLE_SKIP_QEMU=1) the test is
//! skipped with one loud line naming the package; `.ci/run` installs it, and
//! in CI a missing qemu or a skip request fails the test.

mod common;

use common::{assert_identical, outputs, require_tool};
use std::path::{Path, PathBuf};
use std::process::Command;

fn tiny_spec(dir: &Path) -> PathBuf {
    let edit = (
        "episode: (episodes: 60000, steps: 60)",
        "episode: (episodes: 3, steps: 30), learner: (warmup: Some(64), batch_size: 32, critic_input: AllActions), eval: (episodes: 1, steps: Some(20))",
    );
    common::edited_spec("sim3_escaping.ron", &[edit], dir, "tiny.ron")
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

#[test]
fn outputs_are_identical_across_cpu_models_and_thread_counts() {
    if !require_tool("cross-CPU identity test (tests/cross_cpu.rs)", "qemu-x86_64", "apt-get install qemu-user", "ENCIRCLE_SKIP_QEMU") {
        return;
    }
    let dir = common::tmp("cross-cpu");
    let spec = tiny_spec(&dir);
    let native = dir.join("native-2-threads");
    pipeline(&[], &spec, &native, "2");
    assert_eq!(
        outputs(&native).len(),
        18,
        "spec, episodes, learner diagnostics, 5 policies, eval csv + md + per-episode csv + per-robot csv + contacts csv, trajectory, 3 figures, replay GIF: {:?}",
        outputs(&native)
    );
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
