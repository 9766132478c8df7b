//! Resumable training checkpoints.
//!
//! A checkpoint is taken between episodes, where the world holds nothing but
//! its environment stream (every episode starts with a reset), so it stores:
//! the episode and env-step counters, the training wall time so far, the
//! length of `episodes.csv.partial` at that moment, the environment stream's
//! position, and each learner's networks, Adam moments, replay buffer,
//! noise state and stream positions. Restoring it and running on gives the
//! same bytes as never stopping.
//!
//! File layout (little-endian, see [`crate::codec`]): magic `ENCCKPT1`,
//! format version, sha256 of the run's `spec.ron`, the counters, tagged
//! sections `WRLD`, `LRNS` (one `AGNT` per DDPG learner, one `TD3A`
//! around an `AGNT` and its second critic per TD3 learner), `END!`, and finally
//! the sha256 of everything before it, so truncation or corruption is
//! caught before anything is restored.
//!
//! Format 3 stores, in each replay buffer's sixth array, the other robots'
//! next observations of a centralised critic (`critic_input: AllActions`,
//! MADDPG); format 2 stored their next actions there. For independent
//! learners (`OwnAction`) that array is empty in both, so a format-2
//! checkpoint of such a run is the same bytes after the version and still
//! resumes; a format-2 checkpoint of an `AllActions` run is refused, naming
//! the file.

use super::learners::Learners;
use super::digest::sha256_hex;
use super::faults::Faults;
use crate::codec::{Reader, Writer};
use crate::sim::World;
use super::ExperimentError;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

pub const CHECKPOINT_DIR: &str = "checkpoints";
const MAGIC: &[u8; 8] = b"ENCCKPT1";
pub const FORMAT_VERSION: u64 = 3;
/// The last format without the other robots' next observations.
const FORMAT_WITHOUT_PEER_OBS: u64 = 2;

/// `run/checkpoints/latest.ckpt`.
pub fn latest_path(run: &Path) -> PathBuf {
    run.join(CHECKPOINT_DIR).join("latest.ckpt")
}

/// Where a training run stood when the checkpoint was taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    pub episodes_done: usize,
    pub env_steps: u64,
    /// Training wall time before this point, summed over every session.
    pub seconds: f64,
    /// Bytes of `episodes.csv.partial` that belong to `episodes_done`.
    pub csv_len: u64,
    /// Bytes of `learner_diagnostics.csv.partial` that belong to it.
    pub diagnostics_len: u64,
}

pub fn encode(spec_sha256: &str, p: &Progress, world: &World, learners: &Learners) -> Vec<u8> {
    let mut w = Writer::default();
    w.bytes.extend_from_slice(MAGIC);
    w.u64(FORMAT_VERSION);
    w.raw(spec_sha256.as_bytes());
    w.usize(p.episodes_done);
    w.u64(p.env_steps);
    w.f64(p.seconds);
    w.u64(p.csv_len);
    w.u64(p.diagnostics_len);
    w.tag(b"WRLD");
    w.stream(world.env_stream());
    w.tag(b"LRNS");
    learners.write_state(&mut w);
    w.tag(b"END!");
    let digest = Sha256::digest(&w.bytes);
    w.bytes.extend_from_slice(&digest);
    w.bytes
}

/// Writes `bytes` as the run's latest checkpoint (atomically: the previous
/// one stays in place until the new one is complete on disk) after
/// `episodes_done` episodes.
pub fn write(run: &Path, bytes: &[u8], faults: &Faults, episodes_done: usize) -> Result<(), ExperimentError> {
    let path = latest_path(run);
    std::fs::create_dir_all(path.parent().expect("has a parent")).map_err(ExperimentError::io("create", &path))?;
    #[cfg(feature = "fault-injection")]
    return super::output::write_atomic_split(&path, bytes, || faults.in_checkpoint(episodes_done));
    #[cfg(not(feature = "fault-injection"))]
    {
        let _ = (faults, episodes_done);
        super::output::write_atomic(&path, bytes)
    }
}

/// Restores the checkpoint at `path` into a world and learners freshly
/// built from the run's spec, whose `spec.ron` hashes to `spec_sha256`.
pub fn restore(path: &Path, spec_sha256: &str, world: &mut World, learners: &mut Learners) -> Result<Progress, ExperimentError> {
    let bytes = std::fs::read(path).map_err(ExperimentError::io("read checkpoint", path))?;
    let bad = |reason: String| ExperimentError::BadCheckpoint { path: path.to_path_buf(), reason };
    if bytes.len() < MAGIC.len() + 32 || &bytes[..MAGIC.len()] != MAGIC {
        if bytes.len() >= MAGIC.len() && bytes.starts_with(b"ENCCKPT") {
            return Err(bad(format!("format {:?}, this encircle reads {:?}", String::from_utf8_lossy(&bytes[..8]), String::from_utf8_lossy(MAGIC))));
        }
        return Err(bad("not an encircle checkpoint (bad magic bytes, or empty)".into()));
    }
    let (body, digest) = bytes.split_at(bytes.len() - 32);
    if Sha256::digest(body).as_slice() != digest {
        return Err(bad("checksum mismatch: the file is truncated or corrupted; delete it to restart the run".into()));
    }
    let mut r = Reader::new(body);
    r.tag_raw(MAGIC.len()).map_err(|e| bad(e.to_string()))?;
    let decode = |r: &mut Reader<'_>, world: &mut World, learners: &mut Learners| -> Result<Progress, crate::codec::DecodeError> {
        let version = r.u64("format version")?;
        if version == FORMAT_WITHOUT_PEER_OBS && learners.centralised() {
            return r.fail(format!(
                "format version {version} keeps no other robots' next observations, which the centralised critic (critic_input: AllActions) now needs; this encircle cannot resume it: restart the run with --force"
            ));
        }
        if version != FORMAT_VERSION && version != FORMAT_WITHOUT_PEER_OBS {
            return r.fail(format!("format version {version}, this encircle reads versions {FORMAT_WITHOUT_PEER_OBS} and {FORMAT_VERSION}"));
        }
        let sha = r.raw("spec hash", 64)?;
        if sha != spec_sha256.as_bytes() {
            return r.fail(format!(
                "written for another spec (its spec.ron sha256 {}, this run's {spec_sha256})",
                String::from_utf8_lossy(sha)
            ));
        }
        let p = Progress {
            episodes_done: r.usize("episodes done")?,
            env_steps: r.u64("env steps")?,
            seconds: r.f64("wall time")?,
            csv_len: r.u64("episodes.csv length")?,
            diagnostics_len: r.u64("learner_diagnostics.csv length")?,
        };
        r.tag(b"WRLD")?;
        r.stream_into("environment stream", world.env_stream_mut())?;
        r.tag(b"LRNS")?;
        learners.read_state(r)?;
        r.tag(b"END!")?;
        if !r.finished() {
            return r.fail("trailing bytes after the end marker");
        }
        Ok(p)
    };
    decode(&mut r, world, learners).map_err(|e| bad(e.to_string()))
}

/// Notes the matrix kernel path this process trains on in
/// `run/checkpoints/kernels` (one per line, each once) and returns every
/// path noted so far, joined by `+`: a resumed run may have moved to
/// another machine, and its train stage records all of them.
pub fn note_kernels(run: &Path) -> Result<String, ExperimentError> {
    let path = run.join(CHECKPOINT_DIR).join("kernels");
    let mut names: Vec<String> = std::fs::read_to_string(&path).unwrap_or_default().lines().map(str::to_string).collect();
    let now = crate::nn::KernelPath::current().name();
    if !names.iter().any(|n| n == now) {
        names.push(now.to_string());
        std::fs::create_dir_all(run.join(CHECKPOINT_DIR)).map_err(ExperimentError::io("create", run.join(CHECKPOINT_DIR)))?;
        super::output::write_atomic(&path, format!("{}\n", names.join("\n")).as_bytes())?;
    }
    Ok(names.join("+"))
}

/// sha256 of a run's `spec.ron`, the identity a checkpoint is tied to.
pub fn spec_hash(run: &Path) -> Result<String, ExperimentError> {
    let p = run.join("spec.ron");
    let bytes = std::fs::read(&p).map_err(ExperimentError::io("read", &p))?;
    Ok(sha256_hex(&bytes))
}

/// Refuses to resume a run that has nothing to resume.
pub fn ensure_resumable(run: &Path) -> Result<(), ExperimentError> {
    if latest_path(run).exists() {
        return Ok(());
    }
    if run.join("episodes.csv").exists() {
        return Err(ExperimentError::Finished { run: run.to_path_buf() });
    }
    Err(ExperimentError::NoCheckpoint { run: run.to_path_buf(), checkpoint: latest_path(run) })
}
