//! Pickling and copying: an environment as bytes.
//!
//! A step is a pure function of the world and the accelerations it is
//! given, and a reset a pure function of the environment stream's position.
//! So an episode is stored as that position before its reset and every
//! step's accelerations since ([`EpisodeLog`]); restoring resets a fresh
//! environment from that position and replays the accelerations. That gives
//! back everything a step reads or writes, private or not: the world, a
//! random-velocity target's driver, the formation, the contact counters,
//! the step count and the stream, bit for bit. The stream's position after
//! the replay is checked against the one saved beside the log, so bytes
//! that do not replay to the same state are refused instead of giving an
//! environment that silently differs.

use encircle::codec::{DecodeError, Reader, Writer};
use encircle::env::{Env, EnvError, StepOutcome};
use encircle::math::Vec2;
use encircle::spec::{parse_str, to_ron_string};
use pyo3::exceptions::PyValueError;
use pyo3::PyErr;

use crate::raw_env::Task;

/// The format of this module's bytes; a snapshot of another format is
/// refused by name.
pub const FORMAT: u64 = 1;

/// The current episode of one environment: where its reset started and the
/// accelerations of every step since (robots, then the target: `robots +
/// 1` per step).
#[derive(Clone, Default)]
pub struct EpisodeLog {
    /// The environment stream's word position before the reset; `None`
    /// before the first reset.
    start: Option<u128>,
    pub commands: Vec<Vec2>,
}

impl EpisodeLog {
    /// Resets `env` and starts a new log.
    pub fn reset(&mut self, env: &mut Env<'static>) -> Result<(), EnvError> {
        self.start = Some(env.world().env_stream().get_word_pos());
        self.commands.clear();
        env.reset()
    }

    pub fn write(&self, w: &mut Writer, env: &Env<'static>) {
        w.tag(b"EPIS");
        w.stream(env.world().env_stream());
        match self.start {
            None => w.u64(0),
            Some(p) => {
                w.u64(1);
                w.u128(p);
            }
        }
        w.usize(self.commands.len());
        for c in &self.commands {
            w.f64(c.x);
            w.f64(c.y);
        }
    }

    /// Reads a log written by [`write`](Self::write) for `env` (fresh from
    /// the same task and seed) and replays it on `env`, calling `seen`
    /// after the reset (with `None`) and after every step that succeeded
    /// (with its outcome), as the original's own calls went.
    pub fn restore(r: &mut Reader<'_>, env: &mut Env<'static>, mut seen: impl FnMut(&Env<'static>, Option<StepOutcome>)) -> Result<Self, DecodeError> {
        r.tag(b"EPIS")?;
        let id = r.u64("the environment stream")?;
        if id != env.world().env_stream().get_stream() {
            return r.fail(format!("environment stream {id:#x}, expected {:#x}", env.world().env_stream().get_stream()));
        }
        let now = r.u128("the environment stream's position")?;
        let start = match r.u64("whether an episode started")? {
            0 => None,
            1 => Some(r.u128("the episode's start")?),
            x => return r.fail(format!("episode flag {x}, expected 0 or 1")),
        };
        let k = r.usize("the command count")?;
        let per = env.spec().world.robots + 1;
        if k % per != 0 {
            return r.fail(format!("{k} commands, not a multiple of {per} per step"));
        }
        let mut commands = Vec::new();
        for _ in 0..k {
            commands.push(Vec2::new(r.f64("a command")?, r.f64("a command")?));
        }
        if let Some(p) = start {
            env.world_mut().env_stream_mut().set_word_pos(p);
            // A reset or step that failed in the original fails here the
            // same way and moves nothing further.
            if env.reset().is_ok() {
                seen(env, None);
            }
            for step in commands.chunks(per) {
                if let Ok(outcome) = env.step(&step[..per - 1], step[per - 1]) {
                    seen(env, Some(outcome));
                }
            }
        } else {
            env.world_mut().env_stream_mut().set_word_pos(now);
        }
        let got = env.world().env_stream().get_word_pos();
        if got != now {
            return r.fail(format!("the episode replays to stream position {got}, not the saved {now}"));
        }
        Ok(EpisodeLog { start, commands })
    }
}

/// The header of every snapshot: a tag naming the class, the format, and
/// the task (its resolved spec and target path).
pub fn write_task(w: &mut Writer, tag: &[u8; 4], task: &Task) {
    w.tag(tag);
    w.u64(FORMAT);
    w.raw(to_ron_string(&task.spec).as_bytes());
    w.raw(task.label.as_bytes());
}

/// Reads [`write_task`]'s header.
pub fn read_task(r: &mut Reader<'_>, tag: &[u8; 4]) -> Result<Task, PyErr> {
    let (spec, label) = (|| -> Result<(String, String), DecodeError> {
        r.tag(tag)?;
        let format = r.u64("the format")?;
        if format != FORMAT {
            return r.fail(format!("format {format}; this encircle reads format {FORMAT}"));
        }
        let spec = String::from_utf8_lossy(r.raw("the spec", 1 << 24)?).into_owned();
        let label = String::from_utf8_lossy(r.raw("the target path", 1 << 16)?).into_owned();
        Ok((spec, label))
    })()
    .map_err(decode_error)?;
    let spec = parse_str(&spec, "the pickled spec").map_err(|e| PyValueError::new_err(e.to_string()))?;
    Task::with_path(spec, Some(&label), "the pickled spec")
}

/// A snapshot that cannot be read, as the `ValueError` naming where.
pub fn decode_error(e: DecodeError) -> PyErr {
    PyValueError::new_err(format!("cannot restore the environment from these bytes: {e}"))
}

/// Refuses bytes left over after a snapshot.
pub fn finish(r: &Reader<'_>) -> Result<(), PyErr> {
    if !r.finished() {
        return Err(decode_error(DecodeError { offset: r.offset(), what: "bytes after the end of the snapshot".into() }));
    }
    Ok(())
}
