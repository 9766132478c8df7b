//! Little-endian binary encoding for checkpoints: a growing byte buffer and
//! a reader that reports what it expected when the bytes run out or do not
//! match. Floats are stored as their exact bits.

use crate::rng::Stream;

#[derive(Default)]
pub struct Writer {
    pub bytes: Vec<u8>,
}

impl Writer {
    /// A 4-byte section tag, checked on read so a misaligned or foreign file
    /// fails at the first section that does not line up.
    pub fn tag(&mut self, t: &[u8; 4]) {
        self.bytes.extend_from_slice(t);
    }
    /// Length-prefixed raw bytes.
    pub fn raw(&mut self, v: &[u8]) {
        self.usize(v.len());
        self.bytes.extend_from_slice(v);
    }
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u128(&mut self, v: u128) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    pub fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }
    /// Length-prefixed f32 slice.
    pub fn f32s(&mut self, v: &[f32]) {
        self.usize(v.len());
        for x in v {
            self.bytes.extend_from_slice(&x.to_bits().to_le_bytes());
        }
    }
    /// Length-prefixed f64 slice.
    pub fn f64s(&mut self, v: &[f64]) {
        self.usize(v.len());
        for &x in v {
            self.f64(x);
        }
    }
    /// Length-prefixed bool slice (one byte each).
    pub fn bools(&mut self, v: &[bool]) {
        self.usize(v.len());
        self.bytes.extend(v.iter().map(|&b| b as u8));
    }
    /// A random stream's position (its key and stream number are checked on
    /// read against the stream the reader rebuilt from the spec).
    pub fn stream(&mut self, s: &Stream) {
        self.u64(s.get_stream());
        self.u128(s.get_word_pos());
    }
}

/// Why a read failed: the item expected at a byte offset.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeError {
    pub offset: usize,
    pub what: String,
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "at byte {}: {}", self.offset, self.what)
    }
}

pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, pos: 0 }
    }

    pub fn fail<T>(&self, what: impl Into<String>) -> Result<T, DecodeError> {
        Err(DecodeError { offset: self.pos, what: what.into() })
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        match self.bytes.get(self.pos..self.pos.saturating_add(n)) {
            Some(s) => {
                self.pos += n;
                Ok(s)
            }
            None => self.fail(format!("file ends inside {what}")),
        }
    }

    pub fn tag(&mut self, t: &[u8; 4]) -> Result<(), DecodeError> {
        let at = self.pos;
        let got = self.take(4, "a section tag")?;
        if got != t {
            return Err(DecodeError { offset: at, what: format!("expected section {:?}, found {:?}", String::from_utf8_lossy(t), String::from_utf8_lossy(got)) });
        }
        Ok(())
    }
    /// Length-prefixed raw bytes (at most `max`).
    pub fn raw(&mut self, what: &str, max: usize) -> Result<&'a [u8], DecodeError> {
        let n = self.usize(what)?;
        if n > max {
            return self.fail(format!("{what}: {n} bytes, at most {max} expected"));
        }
        self.take(n, what)
    }
    /// Skips `n` bytes already checked by the caller (a magic number).
    pub fn tag_raw(&mut self, n: usize) -> Result<(), DecodeError> {
        self.take(n, "the magic number").map(|_| ())
    }
    pub fn u64(&mut self, what: &str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.take(8, what)?.try_into().expect("8 bytes")))
    }
    pub fn u128(&mut self, what: &str) -> Result<u128, DecodeError> {
        Ok(u128::from_le_bytes(self.take(16, what)?.try_into().expect("16 bytes")))
    }
    pub fn f64(&mut self, what: &str) -> Result<f64, DecodeError> {
        Ok(f64::from_bits(self.u64(what)?))
    }
    pub fn usize(&mut self, what: &str) -> Result<usize, DecodeError> {
        let v = self.u64(what)?;
        usize::try_from(v).or_else(|_| self.fail(format!("{what}: {v} does not fit")))
    }
    /// Reads a length prefix and checks it against `expected`.
    fn len(&mut self, what: &str, expected: usize) -> Result<(), DecodeError> {
        let n = self.usize(what)?;
        if n != expected {
            return self.fail(format!("{what}: length {n}, expected {expected} (a checkpoint of another shape)"));
        }
        Ok(())
    }
    /// Fills `out` from a length-prefixed f32 slice of exactly `out.len()`.
    pub fn f32s_into(&mut self, what: &str, out: &mut [f32]) -> Result<(), DecodeError> {
        self.len(what, out.len())?;
        let raw = self.take(4 * out.len(), what)?;
        for (o, c) in out.iter_mut().zip(raw.chunks_exact(4)) {
            *o = f32::from_bits(u32::from_le_bytes(c.try_into().expect("4 bytes")));
        }
        Ok(())
    }
    pub fn f64s_into(&mut self, what: &str, out: &mut [f64]) -> Result<(), DecodeError> {
        self.len(what, out.len())?;
        for o in out.iter_mut() {
            *o = self.f64(what)?;
        }
        Ok(())
    }
    pub fn bools_into(&mut self, what: &str, out: &mut [bool]) -> Result<(), DecodeError> {
        self.len(what, out.len())?;
        let raw = self.take(out.len(), what)?;
        for (o, &b) in out.iter_mut().zip(raw) {
            *o = match b {
                0 => false,
                1 => true,
                _ => return self.fail(format!("{what}: byte {b} is not a bool")),
            };
        }
        Ok(())
    }
    /// Restores the position of `s`, which must already be the same stream.
    pub fn stream_into(&mut self, what: &str, s: &mut Stream) -> Result<(), DecodeError> {
        let id = self.u64(what)?;
        if id != s.get_stream() {
            return self.fail(format!("{what}: stream {id:#x}, expected {:#x}", s.get_stream()));
        }
        let pos = self.u128(what)?;
        s.set_word_pos(pos);
        Ok(())
    }
    pub fn finished(&self) -> bool {
        self.pos == self.bytes.len()
    }
    pub fn offset(&self) -> usize {
        self.pos
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::Rng;

    #[test]
    fn round_trips_and_names_what_is_missing() {
        let mut s = crate::rng::stream(9, crate::rng::Purpose::Env, 3);
        s.next_u64();
        let mut w = Writer::default();
        w.tag(b"TEST");
        w.f32s(&[1.5, -0.0, f32::MIN_POSITIVE]);
        w.bools(&[true, false]);
        w.stream(&s);
        let mut r = Reader::new(&w.bytes);
        r.tag(b"TEST").unwrap();
        let mut f = [0.0f32; 3];
        r.f32s_into("f", &mut f).unwrap();
        assert_eq!(f.map(f32::to_bits), [1.5f32, -0.0, f32::MIN_POSITIVE].map(f32::to_bits));
        let mut b = [false; 2];
        r.bools_into("b", &mut b).unwrap();
        assert_eq!(b, [true, false]);
        let mut s2 = crate::rng::stream(9, crate::rng::Purpose::Env, 3);
        r.stream_into("s", &mut s2).unwrap();
        assert_eq!(s.next_u64(), s2.next_u64());
        assert!(r.finished());
        // Truncated, wrong shape, wrong stream.
        let mut r = Reader::new(&w.bytes);
        r.tag(b"TEST").unwrap();
        let mut wrong = [0.0f32; 2];
        assert!(r.f32s_into("f", &mut wrong).unwrap_err().what.contains("expected 2"));
        let mut r = Reader::new(&w.bytes[..8]);
        r.tag(b"TEST").unwrap();
        assert!(r.f32s_into("f", &mut f).unwrap_err().what.contains("ends inside"));
    }
}
