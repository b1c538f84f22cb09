//! MAVLink telemetry logs (`.tlog`): each record is an 8-byte big-endian `u64` of
//! microseconds since the Unix epoch (UTC), then one raw MAVLink frame, as pymavlink writes
//! and reads them (`mavutil.mavlogfile`). pymavlink reads the low 2 bits of the timestamp as a
//! link id, so they are cleared.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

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
}
