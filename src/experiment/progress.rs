//! What a training run shows while it runs: a progress bar on a terminal,
//! else (a batch job's log) a plain line every 5 % of the episodes. It has
//! no effect on any output file.

use std::io::{IsTerminal, Write};
use std::time::Instant;

/// The progress display of one training command, from `done` of
/// `episodes` episodes on.
pub struct ProgressDisplay {
    bar: Option<indicatif::ProgressBar>,
    log: Option<ProgressLog>,
    episodes: usize,
    start: Instant,
    steps_at_start: u64,
    avg_reward: MovingAverage,
}

impl ProgressDisplay {
    /// Nothing is shown unless `enabled`; the bar only on a terminal.
    pub fn new(enabled: bool, done: usize, episodes: usize, env_steps: u64) -> Self {
        let bar = progress_bar(enabled, episodes as u64);
        if let Some(b) = &bar {
            b.set_position(done as u64);
        }
        let log = (enabled && bar.is_none()).then(|| ProgressLog::new(done, episodes));
        ProgressDisplay { bar, log, episodes, start: Instant::now(), steps_at_start: env_steps, avg_reward: MovingAverage::new(100) }
    }

    /// Episode `ep` ended with robot 0's `reward`, `env_steps` steps in all.
    pub fn episode_done(&mut self, ep: usize, env_steps: u64, reward: f64) {
        if self.bar.is_none() && self.log.is_none() {
            return;
        }
        self.avg_reward.push(reward);
        let seconds = self.start.elapsed().as_secs_f64();
        let rate = (env_steps - self.steps_at_start) as f64 / seconds.max(1e-9);
        let episodes = self.episodes;
        if let Some(b) = &self.bar {
            b.set_position(ep as u64 + 1);
            if ep % 10 == 0 || ep + 1 == episodes {
                b.set_message(format!("{rate:.0} env-steps/s, robot 0 reward (100-ep avg) {:.1}", self.avg_reward.mean()));
            }
        }
        if let Some(l) = &mut self.log {
            l.report(ep + 1, episodes, rate, seconds);
        }
    }

    /// The run stopped before its end (a signal): the bar stays as it is.
    pub fn abandon(&self) {
        if let Some(b) = &self.bar {
            b.abandon();
        }
    }

    /// The run finished.
    pub fn finish(self) {
        if let Some(b) = self.bar {
            b.finish();
        }
    }
}

/// Progress for logs (stderr not a terminal, e.g. a batch job): a plain line
/// each time another 5 % of the episodes is done, so a long job's log is
/// never silent.
struct ProgressLog {
    next: usize,
    first: usize,
}

impl ProgressLog {
    fn new(done: usize, episodes: usize) -> Self {
        ProgressLog { next: next_report(done, episodes), first: done }
    }

    fn report(&mut self, done: usize, episodes: usize, rate: f64, seconds: f64) {
        if done < self.next {
            return;
        }
        self.next = next_report(done, episodes);
        let per_episode = seconds / (done - self.first).max(1) as f64;
        let eta = per_episode * (episodes - done) as f64;
        // A closed or full stderr loses the line, not the run.
        let _ = writeln!(
            std::io::stderr(),
            "episode {done}/{episodes} ({:.0} %), {rate:.0} env-steps/s, elapsed {}, ETA {}",
            100.0 * done as f64 / episodes as f64,
            clock(seconds),
            clock(eta)
        );
    }
}

/// The episode count at which the next progress line is due (every 5 %).
fn next_report(done: usize, episodes: usize) -> usize {
    let step = episodes.div_ceil(20).max(1);
    ((done / step + 1) * step).min(episodes)
}

/// Seconds as `1h02m03s`, `4m05s` or `6s`.
pub fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, sec) => format!("{h}h{m:02}m{sec:02}s"),
    }
}

fn progress_bar(enabled: bool, len: u64) -> Option<indicatif::ProgressBar> {
    if !enabled || !std::io::stderr().is_terminal() {
        return None;
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] episode {pos}/{len} ETA {eta} | {msg}")
            .expect("static template")
            .progress_chars("=> "),
    );
    Some(b)
}

/// Mean of the last `n` values.
struct MovingAverage {
    buf: Vec<f64>,
    next: usize,
    full: bool,
}

impl MovingAverage {
    pub fn new(n: usize) -> Self {
        MovingAverage { buf: vec![0.0; n.max(1)], next: 0, full: false }
    }
    pub fn push(&mut self, x: f64) {
        self.buf[self.next] = x;
        self.next = (self.next + 1) % self.buf.len();
        self.full |= self.next == 0;
    }
    pub fn mean(&self) -> f64 {
        let k = if self.full { self.buf.len() } else { self.next };
        if k == 0 { 0.0 } else { self.buf[..k].iter().sum::<f64>() / k as f64 }
    }
}

