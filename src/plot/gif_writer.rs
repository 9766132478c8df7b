//! Animated GIF output with one fixed global palette.
//!
//! Frames are drawn by plotters into an RGB buffer and every pixel is mapped
//! to its nearest palette colour in integer arithmetic, so the indices do not
//! depend on the CPU (no colour quantiser, no floating point). Each frame
//! after the first stores only the bounding box of the pixels that changed,
//! with unchanged pixels transparent: a 300-frame episode costs little more
//! than its moving parts.

use super::error::{PlotError, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A fixed palette of at most 255 colours; the index after the last colour
/// is the transparent one, which no drawn pixel maps to.
pub(crate) struct Palette {
    colours: Vec<[u8; 3]>,
    /// Cache of nearest-colour lookups (an ordered map: never iterated, but
    /// the project keeps hash maps out of every output path).
    nearest: BTreeMap<[u8; 3], u8>,
}

impl Palette {
    pub fn new(colours: Vec<[u8; 3]>) -> Self {
        assert!(!colours.is_empty() && colours.len() < 256, "a GIF palette holds at most 255 colours and the transparent index");
        Palette { colours, nearest: BTreeMap::new() }
    }

    /// The index no drawn pixel uses.
    pub fn transparent(&self) -> u8 {
        self.colours.len() as u8
    }

    /// The palette as GIF colour-table bytes, transparent entry included.
    fn table(&self) -> Vec<u8> {
        let mut t: Vec<u8> = self.colours.iter().flatten().copied().collect();
        t.extend([255, 0, 255]);
        t
    }

    /// The nearest colour by squared RGB distance, the lowest index on ties:
    /// exact integer arithmetic, the same on every machine.
    fn index_of(&mut self, c: [u8; 3]) -> u8 {
        let colours = &self.colours;
        *self.nearest.entry(c).or_insert_with(|| {
            let d = |p: &[u8; 3]| (0..3).map(|k| (p[k] as i32 - c[k] as i32).pow(2)).sum::<i32>();
            (0..colours.len()).min_by_key(|&i| (d(&colours[i]), i)).expect("non-empty palette") as u8
        })
    }

    /// Maps an RGB buffer to palette indices.
    fn indices(&mut self, rgb: &[u8], out: &mut Vec<u8>) {
        out.clear();
        let mut last: Option<([u8; 3], u8)> = None;
        for px in rgb.chunks_exact(3) {
            let c = [px[0], px[1], px[2]];
            let i = match last {
                Some((lc, li)) if lc == c => li,
                _ => self.index_of(c),
            };
            last = Some((c, i));
            out.push(i);
        }
    }
}

/// The smallest rectangle `(left, top, width, height)` holding every pixel
/// where `a` and `b` differ, or `None` when they are equal.
fn changed_box(a: &[u8], b: &[u8], width: usize) -> Option<(usize, usize, usize, usize)> {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for (y, (ra, rb)) in a.chunks_exact(width).zip(b.chunks_exact(width)).enumerate() {
        if ra == rb {
            continue;
        }
        let first = ra.iter().zip(rb).position(|(p, q)| p != q).expect("rows differ");
        let last = width - 1 - ra.iter().rev().zip(rb.iter().rev()).position(|(p, q)| p != q).expect("rows differ");
        (x0, x1) = (x0.min(first), x1.max(last));
        (y0, y1) = (y0.min(y), y);
    }
    (x0 != usize::MAX).then(|| (x0, y0, x1 - x0 + 1, y1 - y0 + 1))
}

/// Writes an animation frame by frame to `<out>.partial.gif`, renamed to
/// `out` by [`GifWriter::finish`]: an interrupted replay leaves no truncated GIF.
pub(crate) struct GifWriter {
    enc: gif::Encoder<BufWriter<File>>,
    palette: Palette,
    size: (u16, u16),
    prev: Vec<u8>,
    cur: Vec<u8>,
    tmp: PathBuf,
    out: PathBuf,
    frames: usize,
}

impl GifWriter {
    pub fn create(out: &Path, size: (u32, u32), palette: Palette) -> Result<Self> {
        let w = u16::try_from(size.0).map_err(|_| PlotError::GifSize("width"))?;
        let h = u16::try_from(size.1).map_err(|_| PlotError::GifSize("height"))?;
        let tmp = out.with_extension("partial.gif");
        let file = File::create(&tmp).map_err(PlotError::io("write", &tmp))?;
        let mut enc = gif::Encoder::new(BufWriter::new(file), w, h, &palette.table()).map_err(|e| gif_err(&tmp, e))?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(|e| gif_err(&tmp, e))?;
        Ok(GifWriter { enc, palette, size: (w, h), prev: Vec::new(), cur: Vec::new(), tmp, out: out.to_path_buf(), frames: 0 })
    }

    /// Appends one RGB frame shown for `delay` hundredths of a second.
    pub fn frame(&mut self, rgb: &[u8], delay: u16) -> Result<()> {
        let (w, h) = (self.size.0 as usize, self.size.1 as usize);
        assert_eq!(rgb.len(), 3 * w * h, "frame buffer size");
        self.palette.indices(rgb, &mut self.cur);
        let t = self.palette.transparent();
        let mut frame = if self.frames == 0 {
            gif::Frame::from_indexed_pixels(self.size.0, self.size.1, self.cur.clone(), None)
        } else {
            // Nothing changed: one transparent pixel keeps the frame's time.
            let (x, y, bw, bh) = changed_box(&self.prev, &self.cur, w).unwrap_or((0, 0, 1, 1));
            let mut px = Vec::with_capacity(bw * bh);
            for row in y..y + bh {
                let (a, b) = (&self.prev[row * w + x..row * w + x + bw], &self.cur[row * w + x..row * w + x + bw]);
                px.extend(a.iter().zip(b).map(|(p, q)| if p == q { t } else { *q }));
            }
            let mut f = gif::Frame::from_indexed_pixels(bw as u16, bh as u16, px, Some(t));
            (f.left, f.top) = (x as u16, y as u16);
            f
        };
        frame.delay = delay;
        frame.dispose = gif::DisposalMethod::Keep;
        self.enc.write_frame(&frame).map_err(|e| gif_err(&self.tmp, e))?;
        std::mem::swap(&mut self.prev, &mut self.cur);
        self.frames += 1;
        Ok(())
    }

    /// Completes the file and moves it into place; returns its size in bytes.
    pub fn finish(self) -> Result<u64> {
        let (tmp, out) = (self.tmp.clone(), self.out.clone());
        let w = self.enc.into_inner().map_err(|e| gif_err(&tmp, e))?;
        let f = w.into_inner().map_err(|e| PlotError::io("flush", &tmp)(e.into_error()))?;
        f.sync_all().map_err(PlotError::io("sync", &tmp))?;
        let bytes = f.metadata().map_err(PlotError::io("sync", &tmp))?.len();
        std::fs::rename(&tmp, &out).map_err(|source| PlotError::Move { from: tmp, to: out, source })?;
        Ok(bytes)
    }
}

fn gif_err(path: &Path, source: gif::EncodingError) -> PlotError {
    PlotError::Gif { path: path.to_path_buf(), source }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_colour_is_exact_for_palette_colours_and_ties_go_low() {
        let mut p = Palette::new(vec![[255, 255, 255], [0, 0, 0], [200, 0, 0], [2, 2, 2]]);
        assert_eq!(p.index_of([200, 0, 0]), 2);
        assert_eq!(p.index_of([140, 140, 140]), 0);
        assert_eq!(p.index_of([130, 130, 130]), 2, "squared distance 38700 to red, 46875 to white");
        assert_eq!(p.index_of([1, 1, 1]), 1, "equally near 1 and 3: the lower index");
        assert_eq!(p.transparent(), 4);
        assert_eq!(p.table().len(), 15);
    }

    #[test]
    fn changed_box_bounds_exactly_the_differing_pixels() {
        let a = vec![0u8; 20];
        let mut b = a.clone();
        assert_eq!(changed_box(&a, &b, 5), None);
        b[5 + 1] = 1; // row 1, column 1
        b[3 * 5 + 3] = 1; // row 3, column 3
        assert_eq!(changed_box(&a, &b, 5), Some((1, 1, 3, 3)));
    }
}
