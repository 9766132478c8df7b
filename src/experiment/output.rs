//! Output files are written to a temporary name and renamed into place, so an
//! interrupted run never leaves a truncated file where a good one was.

use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: temporary file, fsync, rename, and
/// fsync of the directory, so after a crash `path` holds either the old or
/// the new contents, never a mix.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = tmp_path(path);
    let mut f = File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    f.write_all(bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    move_into_place(f, &tmp, path)
}

/// Like [`write_atomic`], but writes `bytes` in two halves and calls
/// `between` in the middle (the crash tests kill the process there).
#[cfg(feature = "fault-injection")]
pub fn write_atomic_split(path: &Path, bytes: &[u8], between: impl FnOnce()) -> Result<()> {
    let tmp = tmp_path(path);
    let mut f = File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    let half = bytes.len() / 2;
    f.write_all(&bytes[..half]).with_context(|| format!("cannot write {}", tmp.display()))?;
    f.flush()?;
    between();
    f.write_all(&bytes[half..]).with_context(|| format!("cannot write {}", tmp.display()))?;
    move_into_place(f, &tmp, path)
}

/// fsync of the complete temporary file, rename onto `path`, fsync of the
/// directory.
fn move_into_place(f: File, tmp: &Path, path: &Path) -> Result<()> {
    f.sync_all().with_context(|| format!("cannot sync {}", tmp.display()))?;
    drop(f);
    std::fs::rename(tmp, path).with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))?;
    sync_dir(path);
    Ok(())
}

/// Best-effort fsync of `path`'s directory (makes a rename durable).
fn sync_dir(path: &Path) {
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && let Ok(f) = File::open(d)
    {
        let _ = f.sync_all();
    }
}

fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(".partial");
    path.with_file_name(name)
}

/// A CSV file being written; it appears under its final name on `finish`.
pub struct CsvSink {
    path: PathBuf,
    tmp: PathBuf,
    w: csv::Writer<BufWriter<File>>,
}

impl CsvSink {
    /// A CSV file of typed rows ([`CsvSink::record`]): the header is the row
    /// struct's field names, written by the csv crate with the first row, so
    /// header and rows cannot drift apart.
    pub fn for_rows(path: &Path) -> Result<Self> {
        let tmp = tmp_path(path);
        let f = File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        let w = csv::WriterBuilder::new().has_headers(true).from_writer(BufWriter::new(f));
        Ok(CsvSink { path: path.to_path_buf(), tmp, w })
    }

    /// A CSV file with a header made at run time (tables whose columns
    /// depend on the robot count), filled with [`CsvSink::row`].
    pub fn create(path: &Path, header: &[&str]) -> Result<Self> {
        let tmp = tmp_path(path);
        let f = File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        let mut w = csv::Writer::from_writer(BufWriter::new(f));
        w.write_record(header)?;
        Ok(CsvSink { path: path.to_path_buf(), tmp, w })
    }

    /// Reopens the `.partial` file of an interrupted run, cut back to the
    /// first `len` bytes (what its last checkpoint had seen), for appending.
    pub fn resume(path: &Path, len: u64) -> Result<Self> {
        let tmp = tmp_path(path);
        let f = std::fs::OpenOptions::new().read(true).write(true).open(&tmp).with_context(|| format!("cannot reopen {} to resume", tmp.display()))?;
        let have = f.metadata()?.len();
        if have < len {
            anyhow::bail!("{} has {have} bytes but its checkpoint saw {len}: the log was cut short, the run cannot resume", tmp.display());
        }
        f.set_len(len)?;
        let mut f = f;
        std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0))?;
        // A typed file whose checkpoint saw no row yet has no header either:
        // the csv crate then writes it with the first row, as for a fresh file.
        let w = csv::WriterBuilder::new().has_headers(len == 0).from_writer(BufWriter::new(f));
        Ok(CsvSink { path: path.to_path_buf(), tmp, w })
    }

    /// Flushes every row to disk (fsync) and returns the file's length.
    pub fn sync(&mut self) -> Result<u64> {
        self.w.flush().with_context(|| format!("cannot flush {}", self.tmp.display()))?;
        let f = self.w.get_ref().get_ref();
        f.sync_data().with_context(|| format!("cannot sync {}", self.tmp.display()))?;
        Ok(f.metadata()?.len())
    }

    /// Appends one typed row (see [`CsvSink::for_rows`]).
    pub fn record<R: serde::Serialize>(&mut self, row: &R) -> Result<()> {
        self.w.serialize(row).with_context(|| format!("cannot write {}", self.tmp.display()))
    }

    pub fn row<I, S>(&mut self, fields: I) -> Result<()>
    where
        I: IntoIterator<Item = S>,
        S: AsRef<[u8]>,
    {
        self.w.write_record(fields).with_context(|| format!("cannot write {}", self.tmp.display()))
    }

    pub fn finish(self) -> Result<()> {
        let mut inner = self.w.into_inner().map_err(|e| anyhow::anyhow!("cannot flush {}: {}", self.tmp.display(), e))?;
        inner.flush()?;
        inner.get_ref().sync_data().with_context(|| format!("cannot sync {}", self.tmp.display()))?;
        drop(inner);
        std::fs::rename(&self.tmp, &self.path).with_context(|| format!("cannot move {} to {}", self.tmp.display(), self.path.display()))?;
        sync_dir(&self.path);
        Ok(())
    }
}

/// Fixed-precision formatting for CSV fields (stable across platforms).
pub fn f6(x: f64) -> String {
    format!("{x:.6}")
}

/// A CSV float field with `D` decimals (Rust's exact decimal formatting,
/// the same on every platform).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Fixed<const D: usize>(pub f64);

/// Six decimals, the precision of every per-step and per-episode column.
pub type F6 = Fixed<6>;

impl<const D: usize> serde::Serialize for Fixed<D> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:.*}", D, self.0))
    }
}
