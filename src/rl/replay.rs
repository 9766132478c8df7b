//! Ring replay buffer with flat, preallocated f32 storage.

use crate::rng::{self, Stream};

/// One transition as seen by one learner.
#[derive(Clone, Copy, Debug)]
pub struct Transition<'a> {
    /// Own observation `s` (`obs_dim`).
    pub obs: &'a [f32],
    /// Own action `a` (`act_dim`, in [-1, 1]).
    pub action: &'a [f32],
    /// The other learners' actions at `s` (`others_act_dim`, may be empty).
    pub others_action: &'a [f32],
    pub reward: f32,
    /// Own next observation `s'`.
    pub next_obs: &'a [f32],
    /// The other learners' actions at `s'` (`others_act_dim`).
    pub next_others_action: &'a [f32],
    /// Episode ended by a terminal state (TD target not bootstrapped).
    pub terminated: bool,
    /// Episode cut by a time limit (TD target still bootstrapped).
    pub truncated: bool,
}

/// Fixed-capacity ring of transitions; the oldest is overwritten when full.
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    capacity: usize,
    len: usize,
    pos: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub others_act_dim: usize,
    obs: Vec<f32>,
    action: Vec<f32>,
    others: Vec<f32>,
    reward: Vec<f32>,
    next_obs: Vec<f32>,
    next_others: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

impl ReplayBuffer {
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize, others_act_dim: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        ReplayBuffer {
            capacity,
            len: 0,
            pos: 0,
            obs_dim,
            act_dim,
            others_act_dim,
            obs: vec![0.0; capacity * obs_dim],
            action: vec![0.0; capacity * act_dim],
            others: vec![0.0; capacity * others_act_dim],
            reward: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            next_others: vec![0.0; capacity * others_act_dim],
            terminated: vec![false; capacity],
            truncated: vec![false; capacity],
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Stores `t`, overwriting the oldest transition when full.
    pub fn push(&mut self, t: &Transition<'_>) {
        let (o, a, k) = (self.obs_dim, self.act_dim, self.others_act_dim);
        assert_eq!(t.obs.len(), o, "obs length");
        assert_eq!(t.next_obs.len(), o, "next_obs length");
        assert_eq!(t.action.len(), a, "action length");
        assert_eq!(t.others_action.len(), k, "others_action length");
        assert_eq!(t.next_others_action.len(), k, "next_others_action length");
        let i = self.pos;
        self.obs[i * o..(i + 1) * o].copy_from_slice(t.obs);
        self.next_obs[i * o..(i + 1) * o].copy_from_slice(t.next_obs);
        self.action[i * a..(i + 1) * a].copy_from_slice(t.action);
        self.others[i * k..(i + 1) * k].copy_from_slice(t.others_action);
        self.next_others[i * k..(i + 1) * k].copy_from_slice(t.next_others_action);
        self.reward[i] = t.reward;
        self.terminated[i] = t.terminated;
        self.truncated[i] = t.truncated;
        self.pos = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Appends the fill level, write position and the filled slots.
    pub fn write_state(&self, w: &mut crate::codec::Writer) {
        let n = self.len;
        let (o, a, k) = (self.obs_dim, self.act_dim, self.others_act_dim);
        w.tag(b"RPLY");
        w.usize(self.capacity);
        w.usize(n);
        w.usize(self.pos);
        w.f32s(&self.obs[..n * o]);
        w.f32s(&self.action[..n * a]);
        w.f32s(&self.others[..n * k]);
        w.f32s(&self.reward[..n]);
        w.f32s(&self.next_obs[..n * o]);
        w.f32s(&self.next_others[..n * k]);
        w.bools(&self.terminated[..n]);
        w.bools(&self.truncated[..n]);
    }

    /// Restores what [`write_state`](Self::write_state) wrote; capacity and
    /// dimensions must match this buffer.
    pub fn read_state(&mut self, r: &mut crate::codec::Reader<'_>) -> Result<(), crate::codec::DecodeError> {
        r.tag(b"RPLY")?;
        let cap = r.usize("replay capacity")?;
        if cap != self.capacity {
            return r.fail(format!("replay capacity {cap}, the spec says {}", self.capacity));
        }
        let n = r.usize("replay length")?;
        let pos = r.usize("replay position")?;
        if n > cap || pos >= cap || (n < cap && pos != n) {
            return r.fail(format!("replay length {n} and position {pos} are inconsistent with capacity {cap}"));
        }
        let (o, a, k) = (self.obs_dim, self.act_dim, self.others_act_dim);
        r.f32s_into("replay observations", &mut self.obs[..n * o])?;
        r.f32s_into("replay actions", &mut self.action[..n * a])?;
        r.f32s_into("replay other actions", &mut self.others[..n * k])?;
        r.f32s_into("replay rewards", &mut self.reward[..n])?;
        r.f32s_into("replay next observations", &mut self.next_obs[..n * o])?;
        r.f32s_into("replay next other actions", &mut self.next_others[..n * k])?;
        r.bools_into("replay terminated flags", &mut self.terminated[..n])?;
        r.bools_into("replay truncated flags", &mut self.truncated[..n])?;
        self.len = n;
        self.pos = pos;
        Ok(())
    }

    /// Slot `i` (0 = oldest stored slot index in storage order, not age).
    pub fn get(&self, i: usize) -> Transition<'_> {
        assert!(i < self.len);
        let (o, a, k) = (self.obs_dim, self.act_dim, self.others_act_dim);
        Transition {
            obs: &self.obs[i * o..(i + 1) * o],
            action: &self.action[i * a..(i + 1) * a],
            others_action: &self.others[i * k..(i + 1) * k],
            reward: self.reward[i],
            next_obs: &self.next_obs[i * o..(i + 1) * o],
            next_others_action: &self.next_others[i * k..(i + 1) * k],
            terminated: self.terminated[i],
            truncated: self.truncated[i],
        }
    }

    /// Fills `idx` with uniform slot indices in `0..len` (with replacement),
    /// one `rng::below` draw each, in order.
    pub fn sample_indices(&self, rng: &mut Stream, idx: &mut [usize]) {
        assert!(self.len > 0, "sampling an empty replay buffer");
        for i in idx.iter_mut() {
            *i = rng::below(rng, self.len);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_overwrites_oldest_and_keeps_flags_separate() {
        let mut b = ReplayBuffer::new(3, 1, 1, 0);
        for i in 0..5 {
            let v = [i as f32];
            b.push(&Transition {
                obs: &v,
                action: &v,
                others_action: &[],
                reward: i as f32,
                next_obs: &v,
                next_others_action: &[],
                terminated: i == 3,
                truncated: i == 4,
            });
        }
        assert_eq!(b.len(), 3);
        // slots: 0 <- 3, 1 <- 4, 2 <- 2
        assert_eq!(b.get(0).reward, 3.0);
        assert!(b.get(0).terminated && !b.get(0).truncated);
        assert!(b.get(1).truncated && !b.get(1).terminated);
        assert_eq!(b.get(2).obs, &[2.0]);
    }
}
