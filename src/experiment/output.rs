//! Output files are written to a temporary name and renamed into place, so an
//! interrupted run never leaves a truncated file where a good one was.

use super::error::{ExperimentError, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: temporary file, fsync, rename, and
/// fsync of the directory, so after a crash `path` holds either the old or
/// the new contents, never a mix. On an error (a full disk) the temporary
/// file is removed, so it keeps no space.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_via_tmp(path, |f, tmp| f.write_all(bytes).map_err(ExperimentError::io("write", tmp)))
}

/// Like [`write_atomic`], but writes `bytes` in two halves and calls
/// `between` in the middle (the crash tests kill the process or fail the
/// write there).
#[cfg(feature = "fault-injection")]
pub fn write_atomic_split(path: &Path, bytes: &[u8], between: impl FnOnce() -> Result<()>) -> Result<()> {
    write_via_tmp(path, |f, tmp| {
        let half = bytes.len() / 2;
        f.write_all(&bytes[..half]).and_then(|_| f.flush()).map_err(ExperimentError::io("write", tmp))?;
        between()?;
        f.write_all(&bytes[half..]).map_err(ExperimentError::io("write", tmp))
    })
}

/// Creates `path`'s temporary file, lets `fill` write it, and moves it into
/// place; removes the temporary file if any of that fails.
fn write_via_tmp(path: &Path, fill: impl FnOnce(&mut File, &Path) -> Result<()>) -> Result<()> {
    let tmp = tmp_path(path);
    let result = File::create(&tmp)
        .map_err(ExperimentError::io("write", &tmp))
        .and_then(|mut f| {
            fill(&mut f, &tmp)?;
            move_into_place(f, &tmp, path)
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// fsync of the complete temporary file, rename onto `path`, fsync of the
/// directory.
fn move_into_place(f: File, tmp: &Path, path: &Path) -> Result<()> {
    f.sync_all().map_err(ExperimentError::io("sync", tmp))?;
    drop(f);
    std::fs::rename(tmp, path).map_err(ExperimentError::moving(tmp, path, ""))?;
    sync_dir(path);
    Ok(())
}

/// Best-effort fsync of `path`'s directory (makes a rename durable).
pub(super) fn sync_dir(path: &Path) {
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        sync_folder(d);
    }
}

/// Best-effort fsync of the directory `dir` itself.
pub(super) fn sync_folder(dir: &Path) {
    if let Ok(f) = File::open(dir) {
        let _ = f.sync_all();
    }
}

/// `<path>.partial`, where every output is written before it is complete.
pub(super) fn tmp_path(path: &Path) -> PathBuf {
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
        let f = File::create(&tmp).map_err(ExperimentError::io("create", &tmp))?;
        let w = csv::WriterBuilder::new().has_headers(true).from_writer(BufWriter::new(f));
        Ok(CsvSink { path: path.to_path_buf(), tmp, w })
    }

    /// A CSV file with a header made at run time (tables whose columns
    /// depend on the robot count), filled with [`CsvSink::row`].
    pub fn create(path: &Path, header: &[&str]) -> Result<Self> {
        let tmp = tmp_path(path);
        let f = File::create(&tmp).map_err(ExperimentError::io("create", &tmp))?;
        let mut w = csv::Writer::from_writer(BufWriter::new(f));
        w.write_record(header).map_err(ExperimentError::csv("write", &tmp))?;
        Ok(CsvSink { path: path.to_path_buf(), tmp, w })
    }

    /// Reopens the `.partial` file of an interrupted run, cut back to the
    /// first `len` bytes (what its last checkpoint had seen), for appending.
    pub fn resume(path: &Path, len: u64) -> Result<Self> {
        let tmp = tmp_path(path);
        let f = std::fs::OpenOptions::new().read(true).write(true).open(&tmp).map_err(reopen(&tmp))?;
        let have = f.metadata().map_err(reopen(&tmp))?.len();
        if have < len {
            return Err(ExperimentError::LogCutShort { path: tmp, have, len });
        }
        let mut f = f;
        f.set_len(len).and_then(|_| std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0))).map_err(reopen(&tmp))?;
        // A typed file whose checkpoint saw no row yet has no header either:
        // the csv crate then writes it with the first row, as for a fresh file.
        let w = csv::WriterBuilder::new().has_headers(len == 0).from_writer(BufWriter::new(f));
        Ok(CsvSink { path: path.to_path_buf(), tmp, w })
    }

    /// Flushes every row to disk (fsync) and returns the file's length.
    pub fn sync(&mut self) -> Result<u64> {
        self.w.flush().map_err(ExperimentError::io("flush", &self.tmp))?;
        let f = self.w.get_ref().get_ref();
        f.sync_data().map_err(ExperimentError::io("sync", &self.tmp))?;
        Ok(f.metadata().map_err(ExperimentError::io("sync", &self.tmp))?.len())
    }

    /// Appends one typed row (see [`CsvSink::for_rows`]).
    pub fn record<R: serde::Serialize>(&mut self, row: &R) -> Result<()> {
        self.w.serialize(row).map_err(ExperimentError::csv("write", &self.tmp))
    }

    pub fn row<I, S>(&mut self, fields: I) -> Result<()>
    where
        I: IntoIterator<Item = S>,
        S: AsRef<[u8]>,
    {
        self.w.write_record(fields).map_err(ExperimentError::csv("write", &self.tmp))
    }

    /// Flushes and syncs the complete file under its `.partial` name, for a
    /// [`super::staging::Staging`] to rename with the rest of its stage.
    pub fn close(self) -> Result<()> {
        let flush = ExperimentError::io("flush", &self.tmp);
        let mut inner = self.w.into_inner().map_err(|e| flush(std::io::Error::new(e.error().kind(), e.error().to_string())))?;
        inner.flush().map_err(ExperimentError::io("flush", &self.tmp))?;
        inner.get_ref().sync_data().map_err(ExperimentError::io("sync", &self.tmp))
    }

    /// [`CsvSink::close`], then the rename onto the final name (a file that
    /// is a stage of its own).
    pub fn finish(self) -> Result<()> {
        let (tmp, path) = (self.tmp.clone(), self.path.clone());
        self.close()?;
        std::fs::rename(&tmp, &path).map_err(ExperimentError::moving(&tmp, &path, ""))?;
        sync_dir(&path);
        Ok(())
    }
}

/// A failure to reopen `tmp` of an interrupted run for appending.
fn reopen(tmp: &Path) -> impl FnOnce(std::io::Error) -> ExperimentError {
    let path = tmp.to_path_buf();
    move |source| ExperimentError::Reopen { path, source }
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
