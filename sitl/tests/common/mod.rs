//! Helpers for the SITL's integration tests: the repository's shared helpers, a guard that
//! kills the SITL process at the end, free ports, tlog reading and a tiny MAVLink client.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../../tests/common/mod.rs"]
mod shared;
pub use shared::*;

use dynsoar::runtime::mav::{self, FrameResult, Msg};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The repository root.
pub fn repo_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("sitl-tests")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A free UDP port on 127.0.0.1 (bound then released).
pub fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Write a scenario derived from a shipped one with text replacements (each must match).
pub fn derived_scenario(dir: &Path, base: &str, edits: &[(&str, &str)]) -> PathBuf {
    let src = repo_dir().join("params/sitl").join(format!("{base}.toml"));
    let mut text = std::fs::read_to_string(&src).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "`{from}` not in {base}.toml");
        text = text.replacen(from, to, 1);
    }
    // Keep the aircraft resolvable from the scratch directory.
    text = text.replacen(
        "aircraft = \"paper_glider\"",
        &format!(
            "aircraft = \"{}\"",
            repo_dir()
                .join("params/aircraft/paper_glider.toml")
                .display()
        ),
        1,
    );
    let p = dir.join(format!("{base}-derived.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

/// A running `dynsoar-sitl`, killed on drop.
pub struct Sitl {
    pub child: Child,
    pub summary: PathBuf,
}

impl Sitl {
    /// Spawn with these arguments plus `--summary-json <dir>/summary.json --quiet`.
    pub fn spawn(dir: &Path, args: &[String]) -> Sitl {
        let summary = dir.join("summary.json");
        let child = Command::new(env!("CARGO_BIN_EXE_dynsoar-sitl"))
            .args(args)
            .arg("--summary-json")
            .arg(&summary)
            .arg("--quiet")
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn dynsoar-sitl");
        Sitl { child, summary }
    }

    /// Wait for a clean exit (the run has a --duration) and read the summary.
    pub fn wait_summary(&mut self, timeout: Duration) -> serde_json::Value {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                assert!(st.success(), "dynsoar-sitl exited with {st}");
                break;
            }
            assert!(
                t0.elapsed() < timeout,
                "dynsoar-sitl did not finish in {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let text = std::fs::read_to_string(&self.summary).unwrap();
        serde_json::from_str(&text).unwrap()
    }

    /// Ask for a clean stop (SIGTERM) and read the summary.
    pub fn stop(&mut self) -> serde_json::Value {
        let _ = Command::new("kill")
            .arg("-TERM")
            .arg(self.child.id().to_string())
            .status();
        self.wait_summary(Duration::from_secs(10))
    }
}

impl Drop for Sitl {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Every decoded message of a tlog with its timestamp (µs).
pub fn read_tlog(p: &Path) -> Vec<(u64, Msg)> {
    let bytes = std::fs::read(p).unwrap();
    let mut out = Vec::new();
    for (t, frame) in dynsoar::runtime::tlog::read_records(&bytes) {
        for f in mav::parse_datagram(&frame) {
            if let FrameResult::Message { msg, header, .. } = f {
                if header.system_id == 1 && header.component_id == 1 {
                    out.push((t, *msg));
                }
            }
        }
    }
    out
}

/// A minimal companion-side MAVLink client over UDP (sysid 1, compid 191).
pub struct Client {
    pub sock: UdpSocket,
    pub to: std::net::SocketAddr,
    seq: u8,
}

impl Client {
    /// A client that sends to `127.0.0.1:port`.
    pub fn new(port: u16) -> Client {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        Client {
            sock,
            to: ([127, 0, 0, 1], port).into(),
            seq: 0,
        }
    }

    /// Send a message.
    pub fn send(&mut self, msg: &Msg) {
        let f = mav::encode_v2(mav::header(1, 191, self.seq), msg);
        self.seq = self.seq.wrapping_add(1);
        let _ = self.sock.send_to(&f, self.to);
    }

    /// Send raw bytes.
    pub fn send_raw(&self, b: &[u8]) {
        let _ = self.sock.send_to(b, self.to);
    }

    /// Receive decoded messages from the vehicle until `deadline` or one matches `f`.
    pub fn recv_until(&self, deadline: Instant, mut f: impl FnMut(&Msg) -> bool) -> Option<Msg> {
        let mut buf = [0u8; 2048];
        while Instant::now() < deadline {
            if let Ok((n, _)) = self.sock.recv_from(&mut buf) {
                for fr in mav::parse_datagram(&buf[..n]) {
                    if let FrameResult::Message { msg, header, .. } = fr {
                        if header.system_id == 1 && header.component_id == 1 && f(&msg) {
                            return Some(*msg);
                        }
                    }
                }
            }
        }
        None
    }

    /// A companion HEARTBEAT.
    pub fn heartbeat(&mut self) {
        use mavlink::dialects::ardupilotmega::*;
        self.send(&Msg::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }));
    }
}

/// Run a Python script from `tests/python/` with pymavlink; returns its stdout (asserts success).
pub fn run_python(script: &str, args: &[String]) -> String {
    let py = python_with_pymavlink();
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python")
        .join(script);
    let out = Command::new(py)
        .arg(&path)
        .args(args)
        .output()
        .expect("run python");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{script} failed:\nstdout:\n{stdout}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}
