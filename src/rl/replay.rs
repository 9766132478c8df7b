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
    /// The other learners' next observations `o'_j`, side by side in
    /// learner order (`others_obs_dim`, empty for an independent critic):
    /// at update time their target actors give the next actions
    /// `a'_j = mu'_j(o'_j)` of the TD target (MADDPG).
    pub others_next_obs: &'a [f32],
    /// Episode ended by a terminal state (TD target not bootstrapped).
    pub terminated: bool,
    /// Episode cut by a time limit (TD target still bootstrapped).
    pub truncated: bool,
}

/// Fixed-capacity ring of transitions; the oldest is overwritten when full.
///
/// Each slot is one record of two critic-input rows and the other
/// learners' next observations, so a minibatch gathers with three copies
/// per transition and touches few cache lines (the 100,000-slot buffers of
/// training live in main memory):
/// `[obs | action | others | next_obs | (act_dim + others_act_dim unused) | others_next_obs]`.
/// The unused gap is where the learner writes the next actions: its own
/// target actor's and, for a centralised critic, its peers' target actors'
/// on `others_next_obs`.
#[derive(Clone, Debug)]
pub struct ReplayBuffer {
    capacity: usize,
    len: usize,
    pos: usize,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub others_act_dim: usize,
    pub others_obs_dim: usize,
    records: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

/// A field of a record: offset within the record and length.
type Field = (usize, usize);

impl ReplayBuffer {
    /// A buffer of `capacity` slots for a learner of `dims`.
    pub fn new(capacity: usize, dims: crate::rl::AgentDims) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        let crate::rl::AgentDims { obs_dim, act_dim, others_act_dim, others_obs_dim } = dims;
        let row = obs_dim + act_dim + others_act_dim;
        ReplayBuffer {
            capacity,
            len: 0,
            pos: 0,
            obs_dim,
            act_dim,
            others_act_dim,
            others_obs_dim,
            records: vec![0.0; capacity * (2 * row + others_obs_dim)],
            reward: vec![0.0; capacity],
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

    /// Length of one critic-input row: `obs_dim + act_dim + others_act_dim`.
    pub fn row_len(&self) -> usize {
        self.obs_dim + self.act_dim + self.others_act_dim
    }

    /// The record fields in checkpoint order: obs, action, others, next_obs,
    /// others_next_obs.
    fn fields(&self) -> [Field; 5] {
        let (o, a, k) = (self.obs_dim, self.act_dim, self.others_act_dim);
        let row = o + a + k;
        [(0, o), (o, a), (o + a, k), (row, o), (2 * row, self.others_obs_dim)]
    }

    /// Floats per slot: two critic-input rows and the others' next
    /// observations.
    fn record_len(&self) -> usize {
        2 * self.row_len() + self.others_obs_dim
    }

    fn record(&self, i: usize) -> &[f32] {
        let n = self.record_len();
        &self.records[i * n..(i + 1) * n]
    }

    /// Stores `t`, overwriting the oldest transition when full.
    pub fn push(&mut self, t: &Transition<'_>) {
        let (o, a, k) = (self.obs_dim, self.act_dim, self.others_act_dim);
        assert_eq!(t.obs.len(), o, "obs length");
        assert_eq!(t.next_obs.len(), o, "next_obs length");
        assert_eq!(t.action.len(), a, "action length");
        assert_eq!(t.others_action.len(), k, "others_action length");
        assert_eq!(t.others_next_obs.len(), self.others_obs_dim, "others_next_obs length");
        let i = self.pos;
        let fields = self.fields();
        let n = self.record_len();
        let rec = &mut self.records[i * n..(i + 1) * n];
        for ((off, len), src) in fields.into_iter().zip([t.obs, t.action, t.others_action, t.next_obs, t.others_next_obs]) {
            rec[off..off + len].copy_from_slice(src);
        }
        self.reward[i] = t.reward;
        self.terminated[i] = t.terminated;
        self.truncated[i] = t.truncated;
        self.pos = (i + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Appends the fill level, write position and the filled slots, field
    /// by field (the same bytes as when each field had its own array). The
    /// sixth array is the others' next observations; for an independent
    /// learner it is empty, the same bytes as the (empty) next other
    /// actions that checkpoint format 2 held there.
    pub fn write_state(&self, w: &mut crate::codec::Writer) {
        let n = self.len;
        w.tag(b"RPLY");
        w.usize(self.capacity);
        w.usize(n);
        w.usize(self.pos);
        let [obs, action, others, next_obs, others_next_obs] = self.fields();
        w.f32s(&self.field_values(obs));
        w.f32s(&self.field_values(action));
        w.f32s(&self.field_values(others));
        w.f32s(&self.reward[..n]);
        w.f32s(&self.field_values(next_obs));
        w.f32s(&self.field_values(others_next_obs));
        w.bools(&self.terminated[..n]);
        w.bools(&self.truncated[..n]);
    }

    /// One field of every filled slot, in slot order.
    fn field_values(&self, (off, len): Field) -> Vec<f32> {
        (0..self.len).flat_map(|i| self.record(i)[off..off + len].iter().copied()).collect()
    }

    /// Reads one field of the first `n` slots (see [`write_state`](Self::write_state)).
    fn read_field(&mut self, r: &mut crate::codec::Reader<'_>, what: &str, n: usize, (off, len): Field) -> Result<(), crate::codec::DecodeError> {
        let mut values = vec![0.0; n * len];
        r.f32s_into(what, &mut values)?;
        let rec = self.record_len();
        if len > 0 {
            for (i, v) in values.chunks_exact(len).enumerate() {
                self.records[i * rec + off..i * rec + off + len].copy_from_slice(v);
            }
        }
        Ok(())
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
        let [obs, action, others, next_obs, others_next_obs] = self.fields();
        self.read_field(r, "replay observations", n, obs)?;
        self.read_field(r, "replay actions", n, action)?;
        self.read_field(r, "replay other actions", n, others)?;
        r.f32s_into("replay rewards", &mut self.reward[..n])?;
        self.read_field(r, "replay next observations", n, next_obs)?;
        self.read_field(r, "replay other learners' next observations", n, others_next_obs)?;
        r.bools_into("replay terminated flags", &mut self.terminated[..n])?;
        r.bools_into("replay truncated flags", &mut self.truncated[..n])?;
        self.len = n;
        self.pos = pos;
        Ok(())
    }

    /// Slot `i` (0 = oldest stored slot index in storage order, not age).
    pub fn get(&self, i: usize) -> Transition<'_> {
        assert!(i < self.len);
        let rec = self.record(i);
        let [obs, action, others, next_obs, others_next_obs] = self.fields().map(|(off, len)| &rec[off..off + len]);
        Transition {
            obs,
            action,
            others_action: others,
            reward: self.reward[i],
            next_obs,
            others_next_obs,
            terminated: self.terminated[i],
            truncated: self.truncated[i],
        }
    }

    /// Asks the CPU to start loading slot `i` into cache (a hint: no effect
    /// on any value). A minibatch's slots are scattered over a buffer far
    /// larger than the caches, so the gather issues every slot's loads
    /// first and copies afterwards, instead of waiting on one miss at a time.
    pub fn prefetch(&self, i: usize) {
        if i >= self.len {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            let rec = self.record(i);
            // Every 64-byte line the record touches, from the line its
            // first float is on.
            let first = rec.as_ptr().cast::<i8>();
            let skew = first as usize % 64;
            let bytes = skew + 4 * rec.len();
            for offset in (0..bytes).step_by(64) {
                // SAFETY: a prefetch never faults and reads nothing visible;
                // the address is only formed (wrapping), never dereferenced.
                // `_mm_prefetch` needs SSE, part of the x86-64 baseline.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(first.wrapping_sub(skew).wrapping_add(offset)) };
            }
            // SAFETY: `i < self.len <= capacity` (returned above otherwise),
            // and `reward` and `terminated` hold `capacity` elements, so both
            // `add(i)` stay inside their allocations; the prefetch itself
            // reads nothing visible and needs only baseline SSE.
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(self.reward.as_ptr().add(i) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(self.terminated.as_ptr().add(i) as *const i8);
            }
        }
    }

    /// Reward and termination flag of slot `i` (what the TD target needs
    /// besides the rows).
    pub fn reward_terminated(&self, i: usize) -> (f32, bool) {
        assert!(i < self.len);
        (self.reward[i], self.terminated[i])
    }

    /// Slot `i` as two critic-input rows, `[obs | action | others]` and
    /// `[next_obs | (stale) | (stale)]`, each [`row_len`](Self::row_len)
    /// long, and the others' next observations (`others_obs_dim`).
    pub fn critic_rows(&self, i: usize) -> (&[f32], &[f32], &[f32]) {
        assert!(i < self.len);
        let row = self.row_len();
        let (cur, rest) = self.record(i).split_at(row);
        let (next, others_next_obs) = rest.split_at(row);
        (cur, next, others_next_obs)
    }

    /// The slots of the `k` most recently stored transitions, newest first.
    pub fn recent(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let cap = self.capacity();
        (1..=k.min(self.len)).map(move |back| (self.pos + cap - back) % cap)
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
        let mut b = ReplayBuffer::new(3, crate::rl::AgentDims::independent(1, 1));
        for i in 0..5 {
            let v = [i as f32];
            b.push(&Transition {
                obs: &v,
                action: &v,
                others_action: &[],
                reward: i as f32,
                next_obs: &v,
                others_next_obs: &[],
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

    /// Obs 3, action 2, two peers' actions (4) and observations (6).
    const DIMS: crate::rl::AgentDims = crate::rl::AgentDims { obs_dim: 3, act_dim: 2, others_act_dim: 4, others_obs_dim: 6 };

    fn filled(cap: usize, n: usize) -> ReplayBuffer {
        let mut b = ReplayBuffer::new(cap, DIMS);
        for i in 0..n {
            let f = |base: f32, len: usize| (0..len).map(|q| base + i as f32 + q as f32 * 0.1).collect::<Vec<f32>>();
            b.push(&Transition {
                obs: &f(100.0, 3),
                action: &f(200.0, 2),
                others_action: &f(300.0, 4),
                reward: i as f32,
                next_obs: &f(400.0, 3),
                others_next_obs: &f(500.0, 6),
                terminated: i % 2 == 0,
                truncated: i % 3 == 0,
            });
        }
        b
    }

    #[test]
    fn critic_rows_are_the_transition_fields_side_by_side() {
        let b = filled(4, 6);
        for i in 0..4 {
            let t = b.get(i);
            let (cur, next, others_next_obs) = b.critic_rows(i);
            assert_eq!(cur, [t.obs, t.action, t.others_action].concat());
            assert_eq!(next.len(), cur.len());
            assert_eq!(&next[..3], t.next_obs);
            assert_eq!(others_next_obs, t.others_next_obs);
            assert_eq!(others_next_obs[0], 500.0 + if i < 2 { 4.0 + i as f32 } else { i as f32 });
        }
    }

    #[test]
    fn state_round_trips_field_by_field() {
        let b = filled(5, 3);
        let mut w = crate::codec::Writer::default();
        b.write_state(&mut w);
        let bytes = w.bytes;
        let mut back = ReplayBuffer::new(5, DIMS);
        back.read_state(&mut crate::codec::Reader::new(&bytes)).unwrap();
        assert_eq!(back.len(), 3);
        for i in 0..3 {
            let (x, y) = (b.get(i), back.get(i));
            assert_eq!((x.obs, x.action, x.others_action), (y.obs, y.action, y.others_action));
            assert_eq!((x.next_obs, x.others_next_obs, x.reward), (y.next_obs, y.others_next_obs, y.reward));
            assert_eq!((x.terminated, x.truncated), (y.terminated, y.truncated));
        }
        // The first field is every slot's obs in slot order, as when each
        // field had its own array (checkpoints written before stay readable).
        let mut r = crate::codec::Reader::new(&bytes);
        r.tag(b"RPLY").unwrap();
        for what in ["capacity", "length", "position"] {
            r.usize(what).unwrap();
        }
        let mut obs = vec![0.0; 9];
        r.f32s_into("obs", &mut obs).unwrap();
        assert_eq!(obs, [b.get(0).obs, b.get(1).obs, b.get(2).obs].concat());
    }
}
