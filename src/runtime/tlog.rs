//! MAVLink telemetry logs (`.tlog`): each record is an 8-byte big-endian `u64` of
//! microseconds since the Unix epoch (UTC), then one raw MAVLink frame, as pymavlink writes
//! and reads them (`mavutil.mavlogfile`). pymavlink reads the low 2 bits of the timestamp as a
//! link id, so they are cleared.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Appends frames to a tlog file, with timestamps that never go backwards.
pub struct TlogWriter {
    out: BufWriter<File>,
    last_us: u64,
    records: u64,
}

impl TlogWriter {
    /// Create (truncate) `path`, making its parent directory if needed.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        if let Some(dir) = path.parent() {
            if !dir.as_os_str().is_empty() {
                std::fs::create_dir_all(dir)?;
            }
        }
        Ok(TlogWriter {
            out: BufWriter::new(File::create(path)?),
            last_us: 0,
            records: 0,
        })
    }

    /// Write one raw frame stamped `unix_us` (clamped to be monotonic, low 2 bits cleared).
    pub fn write_frame(&mut self, unix_us: u64, frame: &[u8]) -> std::io::Result<()> {
        let ts = unix_us.max(self.last_us) & !3;
        self.last_us = ts;
        self.out.write_all(&ts.to_be_bytes())?;
        self.out.write_all(frame)?;
        self.records += 1;
        Ok(())
    }

    /// Write one frame stamped with the system clock.
    pub fn write_frame_now(&mut self, frame: &[u8]) -> std::io::Result<()> {
        self.write_frame(now_unix_us(), frame)
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Flush buffered records to disk.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

impl Drop for TlogWriter {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}

/// Size and count limits of a rotating tlog directory, so an SD card never fills.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotation {
    /// A file is closed and a new one started once it holds this many bytes (0: no limit).
    pub max_file_bytes: u64,
    /// At most this many tlog files of this prefix are kept in the directory; the oldest are
    /// deleted when a new one starts (0: keep all).
    pub keep_files: usize,
}

impl Rotation {
    /// No rotation: one file, however large.
    pub const NONE: Rotation = Rotation {
        max_file_bytes: 0,
        keep_files: 0,
    };

    /// From the command line's `--tlog-max-mb` (MiB per file) and `--tlog-keep` (files).
    pub fn from_mb(max_mb: f64, keep: usize) -> Result<Rotation, String> {
        if !max_mb.is_finite() || max_mb < 0.0 {
            return Err(format!(
                "tlog size limit {max_mb} MB: must be a finite number >= 0 (0: no limit)"
            ));
        }
        Ok(Rotation {
            max_file_bytes: (max_mb * 1024.0 * 1024.0) as u64,
            keep_files: keep,
        })
    }
}

/// A tlog directory whose files rotate by size and count: `PREFIX-<UTC>.tlog`, the newest
/// being written. Rotation happens between frames, so every file is a valid tlog on its own.
pub struct RotatingTlog {
    dir: PathBuf,
    prefix: String,
    rotation: Rotation,
    current: TlogWriter,
    path: PathBuf,
    bytes: u64,
    files_started: u64,
}

impl RotatingTlog {
    /// Start the first file in `dir` (created if needed) and prune old files beyond the count.
    pub fn create(dir: &Path, prefix: &str, rotation: Rotation) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let path = Self::new_path(dir, prefix, 0);
        let current = TlogWriter::create(&path)?;
        let r = RotatingTlog {
            dir: dir.to_path_buf(),
            prefix: prefix.to_string(),
            rotation,
            current,
            path,
            bytes: 0,
            files_started: 1,
        };
        r.prune()?;
        Ok(r)
    }

    fn new_path(dir: &Path, prefix: &str, n: u64) -> PathBuf {
        // The UTC stamp sorts in time order; the counter keeps names unique within one
        // millisecond.
        dir.join(format!(
            "{prefix}-{}-{n:04}.tlog",
            chrono::Utc::now().format("%Y%m%dT%H%M%S%.3fZ")
        ))
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How many files this writer has started (1 + rotations).
    pub fn files_started(&self) -> u64 {
        self.files_started
    }

    /// Write one frame (see [`TlogWriter::write_frame`]); starts a new file first when the
    /// current one has reached the size limit.
    pub fn write_frame(&mut self, unix_us: u64, frame: &[u8]) -> std::io::Result<()> {
        let rec = 8 + frame.len() as u64;
        if self.rotation.max_file_bytes > 0
            && self.bytes > 0
            && self.bytes + rec > self.rotation.max_file_bytes
        {
            self.rotate()?;
        }
        self.current.write_frame(unix_us, frame)?;
        self.bytes += rec;
        Ok(())
    }

    /// Write one frame stamped with the system clock.
    pub fn write_frame_now(&mut self, frame: &[u8]) -> std::io::Result<()> {
        self.write_frame(now_unix_us(), frame)
    }

    /// Flush buffered records to disk.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.current.flush()
    }

    fn rotate(&mut self) -> std::io::Result<()> {
        self.current.flush()?;
        let last_us = self.current.last_us;
        let path = Self::new_path(&self.dir, &self.prefix, self.files_started);
        let mut next = TlogWriter::create(&path)?;
        // Timestamps stay monotonic across files.
        next.last_us = last_us;
        self.current = next;
        self.path = path;
        self.bytes = 0;
        self.files_started += 1;
        self.prune()
    }

    /// Delete the oldest `PREFIX-*.tlog` files beyond `keep_files` (the current one is never
    /// deleted).
    fn prune(&self) -> std::io::Result<()> {
        if self.rotation.keep_files == 0 {
            return Ok(());
        }
        let mut files = tlog_files(&self.dir, &self.prefix)?;
        files.retain(|p| p != &self.path);
        let keep_old = self.rotation.keep_files.saturating_sub(1);
        if files.len() > keep_old {
            let excess = files.len() - keep_old;
            for p in files.into_iter().take(excess) {
                std::fs::remove_file(&p)?;
            }
        }
        Ok(())
    }
}

/// The `PREFIX-*.tlog` files in `dir`, oldest first (names carry a sortable UTC stamp).
pub fn tlog_files(dir: &Path, prefix: &str) -> std::io::Result<Vec<PathBuf>> {
    let head = format!("{prefix}-");
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&head) && n.ends_with(".tlog"))
        })
        .collect();
    files.sort();
    Ok(files)
}

/// Microseconds since the Unix epoch from the system clock (0 if the clock is before 1970).
pub fn now_unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

/// Read a tlog back: `(timestamp_us, frame bytes)` records. Frames are split by the MAVLink
/// length fields (v1 `0xFE`, v2 `0xFD` with optional 13-byte signature); stops at the first
/// record it cannot parse.
pub fn read_records(bytes: &[u8]) -> Vec<(u64, Vec<u8>)> {
    let mut out = Vec::new();
    let mut i = 0usize;
    while i + 8 + 2 <= bytes.len() {
        let mut ts = [0u8; 8];
        ts.copy_from_slice(&bytes[i..i + 8]);
        let t = u64::from_be_bytes(ts);
        let stx = bytes[i + 8];
        let len = bytes[i + 9] as usize;
        let frame_len = match stx {
            0xFE => 6 + len + 2,
            0xFD => {
                let signed = bytes.get(i + 10).map(|f| f & 1 == 1).unwrap_or(false);
                10 + len + 2 + if signed { 13 } else { 0 }
            }
            _ => break,
        };
        let start = i + 8;
        let end = start + frame_len;
        if end > bytes.len() {
            break;
        }
        out.push((t, bytes[start..end].to_vec()));
        i = end;
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn timestamps_are_monotonic_and_frames_round_trip() {
        let dir = std::env::temp_dir().join(format!("dynsoar-tlog-{}", std::process::id()));
        let p = dir.join("t.tlog");
        let mut w = TlogWriter::create(&p).unwrap();
        let f1 = [0xFDu8, 1, 0, 0, 0, 1, 1, 0, 0, 0, 7, 0xAA, 0xBB];
        w.write_frame(1_000_000, &f1).unwrap();
        w.write_frame(999_000, &f1).unwrap();
        drop(w);
        let bytes = std::fs::read(&p).unwrap();
        let r = read_records(&bytes);
        assert_eq!(r.len(), 2);
        assert!(r[1].0 >= r[0].0);
        assert_eq!(r[0].1, f1.to_vec());
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn rotation_bounds_file_size_and_count_and_every_file_reads_back() {
        let dir = std::env::temp_dir().join(format!("dynsoar-tlog-rot-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // A file the writer must not touch.
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("other.tlog"), b"x").unwrap();
        let rot = Rotation {
            max_file_bytes: 1000,
            keep_files: 3,
        };
        let mut w = RotatingTlog::create(&dir, "companion", rot).unwrap();
        let frame = [0xFDu8, 1, 0, 0, 0, 1, 1, 0, 0, 0, 7, 0xAA, 0xBB];
        let n = 500u64;
        for k in 0..n {
            w.write_frame(1_000_000 + 1000 * k, &frame).unwrap();
        }
        w.flush().unwrap();
        assert!(w.files_started() > 3, "{} files", w.files_started());
        let files = tlog_files(&dir, "companion").unwrap();
        assert_eq!(files.len(), 3, "{files:?}");
        assert!(dir.join("other.tlog").exists());
        let mut last_ts = 0;
        let mut total = 0;
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            assert!(
                bytes.len() as u64 <= rot.max_file_bytes,
                "{} bytes",
                bytes.len()
            );
            let recs = read_records(&bytes);
            // Every byte belongs to a whole record.
            assert_eq!(recs.len() * (8 + frame.len()), bytes.len());
            for (ts, fr) in recs {
                assert!(ts >= last_ts);
                last_ts = ts;
                assert_eq!(fr, frame.to_vec());
                total += 1;
            }
        }
        // The newest records are the ones kept.
        assert!(total < n as usize);
        assert_eq!(last_ts, (1_000_000 + 1000 * (n - 1)) & !3);
        drop(w);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn rotation_limits_are_validated() {
        assert!(Rotation::from_mb(f64::NAN, 3).is_err());
        assert!(Rotation::from_mb(-1.0, 3).is_err());
        assert_eq!(Rotation::from_mb(0.0, 0).unwrap(), Rotation::NONE);
        assert_eq!(
            Rotation::from_mb(2.0, 5).unwrap().max_file_bytes,
            2 * 1024 * 1024
        );
    }
}
