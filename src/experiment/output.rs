//! Output files are written to a temporary name and renamed into place, so an
//! interrupted run never leaves a truncated file where a good one was.

use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically (temporary file + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = tmp_path(path);
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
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
    pub fn create(path: &Path, header: &[&str]) -> Result<Self> {
        let tmp = tmp_path(path);
        let f = File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        let mut w = csv::Writer::from_writer(BufWriter::new(f));
        w.write_record(header)?;
        Ok(CsvSink { path: path.to_path_buf(), tmp, w })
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
        drop(inner);
        std::fs::rename(&self.tmp, &self.path).with_context(|| format!("cannot move {} to {}", self.tmp.display(), self.path.display()))
    }
}

/// Fixed-precision formatting for CSV fields (stable across platforms).
pub fn f6(x: f64) -> String {
    format!("{x:.6}")
}
