//! Byte-identical output across CPU feature sets: the same release binary
//! trains a tiny spec natively and under `qemu-x86_64 -cpu Nehalem` (no AVX,
//! no FMA) and `-cpu Haswell` (AVX2 + FMA); every output file must match.
//! Each run's manifest records the kernel path it took (`sse2` under Nehalem,
//! `avx2` under Haswell, the widest the host has natively), so the test
//! also proves that different code paths ran.
//! `.ci/run` installs Debian's `qemu-user`; without it this test fails rather
//! than passing silently, unless ENCIRCLE_SKIP_QEMU=1 is set.

use std::path::Path;
use std::process::Command;

fn tiny_spec(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("reproductions/sim3_escaping.ron")).unwrap();
    let text = text.replace("episode: (episodes: 60000, steps: 60)", "episode: (episodes: 3, steps: 30), learner: (warmup: Some(64), batch_size: 32, critic_input: AllActions)");
    assert!(text.contains("episodes: 3"), "test setup: spec text changed");
    let p = dir.join("tiny.ron");
    std::fs::write(&p, text).unwrap();
    p
}

fn run(prefix: &[&str], spec: &Path, out: &Path) {
    let bin = env!("CARGO_BIN_EXE_encircle");
    let mut cmd = if prefix.is_empty() { Command::new(bin) } else { Command::new(prefix[0]) };
    if !prefix.is_empty() {
        cmd.args(&prefix[1..]).arg(bin);
    }
    let st = cmd.arg("train").arg(spec).arg("--out").arg(out).arg("--threads").arg("2").output().expect("run encircle");
    assert!(st.status.success(), "{prefix:?} failed: {}", String::from_utf8_lossy(&st.stderr));
}

/// The kernel path recorded by the training stage of a run's manifest.
fn kernels(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest.json");
    let at = text.find("\"kernels\": \"").expect("kernels field") + "\"kernels\": \"".len();
    text[at..].split('"').next().unwrap().to_string()
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for rel in ["spec.ron", "episodes.csv", "policies/robot_0.bin", "policies/robot_3.bin", "policies/target.bin"] {
        v.push((rel.to_string(), std::fs::read(dir.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))));
    }
    v
}

#[test]
fn training_output_is_identical_natively_and_on_other_cpu_models() {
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
    run(&[], &spec, &dir.join("native"));
    let native = files(&dir.join("native"));
    for (cpu, path) in [("Nehalem", "sse2"), ("Haswell", "avx2")] {
        let out = dir.join(cpu);
        run(&["qemu-x86_64", "-cpu", cpu], &spec, &out);
        assert_eq!(kernels(&out), path, "qemu -cpu {cpu} should take the {path} kernels");
        for ((name, a), (_, b)) in native.iter().zip(files(&out)) {
            assert!(*a == b, "{name} differs between the native CPU ({} kernels) and qemu -cpu {cpu}", kernels(&dir.join("native")));
        }
    }
}
