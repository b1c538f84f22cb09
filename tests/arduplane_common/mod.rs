//! Harness for the tests against ArduPlane's own SITL (`arduplane --model plane`): it starts
//! the binary named by `DYNSOAR_ARDUPLANE` in a scratch directory (where it writes
//! `eeprom.bin`, `logs/` and `terrain/`), acts as the ground station on its SERIAL0 TCP port
//! (sysid 255, MAVLink 2, every received frame written to a tlog), sets parameters, takes off
//! and switches modes as a ground station does. The companion goes on SERIAL1
//! (`--serial1 udpclient:127.0.0.1:PORT`, the companion listening with `udpin`). Every child
//! process is killed when its handle drops, so a failing test leaves nothing running.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar::runtime::mav::encode_v2;
use dynsoar::runtime::tlog::{now_unix_us, TlogWriter};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::ardupilotmega::MavMessage as M;
use mavlink::{MavConnection, MavHeader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// ArduPlane custom modes (ardupilotmega.xml PLANE_MODE).
pub const MODE_LOITER: u32 = 12;
pub const MODE_RTL: u32 = 11;
pub const MODE_TAKEOFF: u32 = 13;
pub const MODE_GUIDED: u32 = 15;

/// The environment variable naming the ArduPlane SITL binary.
pub const ENV_BINARY: &str = "DYNSOAR_ARDUPLANE";

/// The ArduPlane binary from `DYNSOAR_ARDUPLANE`, or `None` (after printing why the test is
/// skipped) when it is not set. A set variable that names no executable file fails the test:
/// whoever set it meant the test to run.
pub fn arduplane_binary(test: &str) -> Option<PathBuf> {
    match std::env::var_os(ENV_BINARY) {
        Some(p) if !p.is_empty() => {
            let p = PathBuf::from(p);
            assert!(
                p.is_file(),
                "{ENV_BINARY}={} is not a file (build one with tools/build-arduplane-sitl.sh)",
                p.display()
            );
            Some(p)
        }
        _ => {
            println!(
                "SKIPPED {test}: {ENV_BINARY} is not set. Point it to an ArduPlane SITL binary \
                 (tools/build-arduplane-sitl.sh builds one) to run this test."
            );
            None
        }
    }
}

/// One ArduPlane session at a time (2 cores; the SITL runs in lock-step at a speed-up).
pub fn serial() -> MutexGuard<'static, ()> {
    static L: Mutex<()> = Mutex::new(());
    L.lock().unwrap_or_else(|e| e.into_inner())
}

/// `tests/data/arduplane/NAME`.
pub fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/arduplane")
        .join(name)
}

/// A child killed (and reaped) on drop.
pub struct Proc(pub Option<Child>);
impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}
impl Proc {
    pub fn kill(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
    /// SIGINT (Ctrl-C: the companion flushes its tlog), then wait up to `secs`; stdout.
    pub fn interrupt_and_wait(&mut self, secs: f64) -> String {
        let Some(mut c) = self.0.take() else {
            return String::new();
        };
        let _ = Command::new("kill")
            .args(["-INT", &c.id().to_string()])
            .status();
        let t0 = Instant::now();
        while t0.elapsed().as_secs_f64() < secs {
            if let Ok(Some(_)) = c.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = c.kill();
        let out = c.wait_with_output().unwrap();
        String::from_utf8_lossy(&out.stdout).to_string()
    }
}

/// A received message: wall time, header, message.
#[derive(Clone, Debug)]
pub struct Rx {
    pub at: Instant,
    pub header: MavHeader,
    pub msg: M,
}

/// The vehicle's state as the ground station last saw it.
#[derive(Clone, Debug, Default)]
pub struct Seen {
    pub mode: Option<u32>,
    pub armed: bool,
    pub boot_ms: u32,
    pub rel_alt_m: f64,
    pub airspeed_mps: f64,
    pub throttle_pct: f64,
    pub gps_fix: u8,
    pub texts: Vec<String>,
    pub acks: Vec<(u16, u8)>,
    pub params: Vec<(String, f32)>,
}

struct GcsShared {
    seen: Mutex<Seen>,
    log: Mutex<Vec<Rx>>,
    tlog: Mutex<Option<TlogWriter>>,
}

/// The ground station on ArduPlane's SERIAL0 (TCP).
pub struct Gcs {
    conn: Arc<mavlink::Connection<M>>,
    shared: Arc<GcsShared>,
    seq: Mutex<u8>,
}

impl Gcs {
    fn connect(port: u16, tlog: &Path, deadline_s: f64) -> Gcs {
        let t0 = Instant::now();
        let conn = loop {
            match mavlink::connect::<M>(&format!("tcpout:127.0.0.1:{port}")) {
                Ok(c) => break c,
                Err(e) => {
                    assert!(
                        t0.elapsed().as_secs_f64() < deadline_s,
                        "no ArduPlane on TCP {port} after {deadline_s} s: {e}"
                    );
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        };
        let mut conn = conn;
        conn.set_protocol_version(mavlink::MavlinkVersion::V2);
        conn.set_allow_recv_any_version(true);
        let conn = Arc::new(conn);
        let shared = Arc::new(GcsShared {
            seen: Mutex::new(Seen::default()),
            log: Mutex::new(Vec::new()),
            tlog: Mutex::new(Some(TlogWriter::create(tlog).unwrap())),
        });
        let (c, s) = (conn.clone(), shared.clone());
        std::thread::spawn(move || {
            // Ends when ArduPlane closes the socket (EOF) when it stops; a frame
            // that does not parse (a CRC error, a message the dialect lacks) is skipped.
            loop {
                let (h, m) = match c.recv() {
                    Ok(r) => r,
                    Err(mavlink::error::MessageReadError::Io(e))
                        if !matches!(
                            e.kind(),
                            std::io::ErrorKind::Interrupted
                                | std::io::ErrorKind::WouldBlock
                                | std::io::ErrorKind::TimedOut
                        ) =>
                    {
                        break
                    }
                    Err(_) => continue,
                };
                let at = Instant::now();
                if let Ok(mut t) = s.tlog.lock() {
                    if let Some(t) = t.as_mut() {
                        let _ = t.write_frame(now_unix_us(), &encode_v2(h, &m));
                    }
                }
                if h.system_id == 1 && h.component_id == 1 {
                    let mut seen = s.seen.lock().unwrap();
                    note(&mut seen, &m);
                }
                s.log.lock().unwrap().push(Rx {
                    at,
                    header: h,
                    msg: m,
                });
            }
        });
        Gcs {
            conn,
            shared,
            seq: Mutex::new(0),
        }
    }

    /// Send one message as the ground station (sysid 255, compid 190).
    pub fn send(&self, m: &M) {
        let mut seq = self.seq.lock().unwrap();
        let h = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: *seq,
        };
        *seq = seq.wrapping_add(1);
        let _ = self.conn.send(&h, m);
    }

    pub fn seen(&self) -> Seen {
        self.shared.seen.lock().unwrap().clone()
    }

    /// Everything received so far.
    pub fn log(&self) -> Vec<Rx> {
        self.shared.log.lock().unwrap().clone()
    }

    /// Flush and close the tlog.
    pub fn close_tlog(&self) {
        if let Some(mut t) = self.shared.tlog.lock().unwrap().take() {
            let _ = t.flush();
        }
    }

    pub fn command_long(&self, cmd: apm::MavCmd, p: [f32; 7]) {
        self.send(&M::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: cmd,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        }));
    }

    /// One SET_ATTITUDE_TARGET (roll, pitch, zero yaw, throttle 0..1; type mask 0x07: body
    /// rates ignored), as a companion sends it.
    pub fn attitude_target(&self, roll_rad: f32, pitch_rad: f32, throttle: f32) {
        let (sr, cr) = (0.5 * roll_rad).sin_cos();
        let (sp, cp) = (0.5 * pitch_rad).sin_cos();
        let q = [cr * cp, sr * cp, cr * sp, -sr * sp];
        self.send(&M::SET_ATTITUDE_TARGET(apm::SET_ATTITUDE_TARGET_DATA {
            time_boot_ms: 0,
            q,
            body_roll_rate: 0.0,
            body_pitch_rate: 0.0,
            body_yaw_rate: 0.0,
            thrust: throttle,
            target_system: 1,
            target_component: 1,
            type_mask: apm::AttitudeTargetTypemask::from_bits_truncate(0x07),
        }));
    }

    /// Wait (polling every 20 ms, up to `secs` of wall time) until `f` holds.
    pub fn wait(&self, secs: f64, mut f: impl FnMut(&Seen) -> bool) -> bool {
        let t0 = Instant::now();
        while t0.elapsed().as_secs_f64() < secs {
            if f(&self.shared.seen.lock().unwrap()) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }

    /// Set a parameter and wait for its PARAM_VALUE echo (resent every 0.5 s).
    pub fn param_set(&self, name: &str, value: f32) {
        for _ in 0..20 {
            self.send(&M::PARAM_SET(apm::PARAM_SET_DATA {
                param_value: value,
                target_system: 1,
                target_component: 1,
                param_id: dynsoar::runtime::mav::param_id(name),
                param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
            }));
            if self.wait(0.5, |s| {
                s.params
                    .iter()
                    .any(|(n, v)| n == name && (v - value).abs() <= 1e-4 * value.abs().max(1.0))
            }) {
                return;
            }
        }
        panic!(
            "ArduPlane did not confirm {name} = {value}: {:?}",
            self.seen().texts
        );
    }

    /// Read a parameter (PARAM_REQUEST_READ), `None` if ArduPlane does not answer.
    pub fn param_get(&self, name: &str) -> Option<f32> {
        for _ in 0..6 {
            self.send(&M::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 1,
                target_component: 1,
                param_id: dynsoar::runtime::mav::param_id(name),
            }));
            let mut v = None;
            if self.wait(0.5, |s| {
                v = s.params.iter().rev().find(|(n, _)| n == name).map(|p| p.1);
                v.is_some()
            }) {
                return v;
            }
        }
        None
    }

    /// Ask for a message at `hz` on this link (MAV_CMD_SET_MESSAGE_INTERVAL).
    pub fn stream(&self, msg_id: u32, hz: f32) {
        self.command_long(
            apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [msg_id as f32, 1e6 / hz, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }

    /// Switch mode (DO_SET_MODE, as MAVProxy's `mode`) and wait until the HEARTBEAT shows it.
    pub fn set_mode(&self, mode: u32, secs: f64) {
        for _ in 0..((secs / 1.5).ceil() as usize).max(1) {
            self.command_long(
                apm::MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, mode as f32, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
            if self.wait(1.5, |s| s.mode == Some(mode)) {
                return;
            }
        }
        panic!(
            "ArduPlane did not enter mode {mode} (now {:?}): {:?}",
            self.seen().mode,
            self.seen().texts
        );
    }

    /// Arm (COMPONENT_ARM_DISARM), resent every second until the HEARTBEAT shows it.
    pub fn arm(&self, secs: f64) {
        let t0 = Instant::now();
        while t0.elapsed().as_secs_f64() < secs {
            self.command_long(
                apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            );
            if self.wait(1.0, |s| s.armed) {
                return;
            }
        }
        panic!("ArduPlane did not arm: {:?}", self.seen().texts);
    }

    /// Flight time (the autopilot's `time_boot_ms`), s.
    pub fn flight_s(&self) -> f64 {
        self.seen().boot_ms as f64 * 1e-3
    }

    /// Wait `secs` of flight time (with a wall-clock cap of `secs` plus 60 s).
    pub fn fly_for(&self, secs: f64) {
        let t_end = self.flight_s() + secs;
        let ok = self.wait(secs + 60.0, |s| s.boot_ms as f64 * 1e-3 >= t_end);
        assert!(ok, "ArduPlane's clock stalled");
    }
}

fn note(s: &mut Seen, m: &M) {
    match m {
        M::HEARTBEAT(h) => {
            s.mode = Some(h.custom_mode);
            s.armed = h
                .base_mode
                .contains(apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        }
        M::ATTITUDE(a) => s.boot_ms = s.boot_ms.max(a.time_boot_ms),
        M::GLOBAL_POSITION_INT(g) => {
            s.boot_ms = s.boot_ms.max(g.time_boot_ms);
            s.rel_alt_m = g.relative_alt as f64 * 1e-3;
        }
        M::VFR_HUD(v) => {
            s.airspeed_mps = v.airspeed as f64;
            s.throttle_pct = v.throttle as f64;
        }
        M::GPS_RAW_INT(g) => s.gps_fix = g.fix_type as u8,
        M::STATUSTEXT(t) => s
            .texts
            .push(dynsoar::runtime::mav::chars_to_string(&t.text)),
        M::COMMAND_ACK(a) => s.acks.push((a.command as u16, a.result as u8)),
        M::PARAM_VALUE(p) => s.params.push((
            dynsoar::runtime::mav::chars_to_string(&p.param_id),
            p.param_value,
        )),
        _ => {}
    }
}

/// Options of an ArduPlane SITL session.
pub struct SitlOpts<'a> {
    pub tag: &'a str,
    /// Simulated seconds per wall second.
    pub speedup: f64,
}

/// A running ArduPlane SITL with the ground station connected.
pub struct Sitl {
    pub dir: PathBuf,
    pub gcs: Gcs,
    /// The UDP port ArduPlane's SERIAL1 sends to (the companion's `udpin` port).
    pub companion_port: u16,
    pub speedup: f64,
    child: Proc,
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// An `-I` instance whose ports (SERIAL0 TCP 5760 + 10 I, and the next two) are free.
fn free_instance() -> u32 {
    let start = std::process::id() % 40;
    for k in 0..40 {
        let i = (start + k) % 40 + 1;
        let base = 5760 + 10 * i as u16;
        if (base..base + 3).all(|p| std::net::TcpListener::bind(("127.0.0.1", p)).is_ok()) {
            return i;
        }
    }
    panic!("no free ArduPlane SITL instance ports");
}

impl Sitl {
    /// Start `binary` (`--model plane`, ArduPilot's defaults file for it, wiped parameters) in
    /// a fresh scratch directory and connect the ground station.
    pub fn start(binary: &Path, o: SitlOpts) -> Sitl {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!(
            "arduplane-{}-{}",
            o.tag,
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(data("plane.parm"), dir.join("plane.parm")).unwrap();
        let companion_port = free_udp_port();
        let instance = free_instance();
        let out = std::fs::File::create(dir.join("arduplane.out")).unwrap();
        let child = Command::new(binary)
            .current_dir(&dir)
            .args(["--model", "plane"])
            .args(["--speedup", &format!("{}", o.speedup)])
            .args(["--defaults", "plane.parm"])
            .arg(format!("-I{instance}"))
            .arg("-w")
            .args([
                "--serial1",
                &format!("udpclient:127.0.0.1:{companion_port}"),
            ])
            .stdin(Stdio::null())
            .stdout(out.try_clone().unwrap())
            .stderr(out)
            .spawn()
            .expect("start ArduPlane SITL");
        let child = Proc(Some(child));
        let gcs = Gcs::connect(5760 + 10 * instance as u16, &dir.join("gcs.tlog"), 30.0);
        assert!(
            gcs.wait(30.0, |s| s.mode.is_some()),
            "no HEARTBEAT from ArduPlane"
        );
        Sitl {
            dir,
            gcs,
            companion_port,
            speedup: o.speedup,
            child,
        }
    }

    /// Path of the ground station's tlog.
    pub fn gcs_tlog(&self) -> PathBuf {
        self.dir.join("gcs.tlog")
    }

    /// ArduPlane's console output so far (for failure messages).
    pub fn console_tail(&self) -> String {
        let s = std::fs::read_to_string(self.dir.join("arduplane.out")).unwrap_or_default();
        let lines: Vec<&str> = s.lines().collect();
        lines[lines.len().saturating_sub(20)..].join("\n")
    }

    /// The ground station's usual streams at `hz` (ATTITUDE, GLOBAL_POSITION_INT, VFR_HUD)
    /// plus GPS_RAW_INT, WIND and BATTERY_STATUS at 2 Hz.
    pub fn request_streams(&self, hz: f32) {
        for id in [30u32, 33, 74] {
            self.gcs.stream(id, hz);
        }
        for id in [24u32, 168, 147, 2] {
            self.gcs.stream(id, 2.0);
        }
    }

    /// Take off as a ground station does: ARMING_CHECK 0, TKOFF_ALT, wait for a 3D GPS fix,
    /// mode TAKEOFF, arm; returns once the plane is within 5 m of `alt_m`.
    pub fn take_off(&self, alt_m: f32) {
        self.gcs.param_set("ARMING_CHECK", 0.0);
        self.gcs.param_set("TKOFF_ALT", alt_m);
        assert!(
            self.gcs.wait(120.0, |s| s.gps_fix >= 3),
            "no 3D GPS fix: {:?}",
            self.gcs.seen().texts
        );
        // The EKF takes a few seconds after the fix to use GPS.
        self.gcs.fly_for(10.0);
        self.gcs.set_mode(MODE_TAKEOFF, 10.0);
        self.gcs.arm(30.0);
        let target = alt_m as f64 - 5.0;
        let ok = self
            .gcs
            .wait(120.0, |s| s.rel_alt_m >= target && s.mode.is_some());
        assert!(
            ok,
            "takeoff did not reach {target} m (at {:.1} m): {:?}\n{}",
            self.gcs.seen().rel_alt_m,
            self.gcs.seen().texts,
            self.console_tail()
        );
    }

    /// Stop ArduPlane now (also done on drop).
    pub fn stop(&mut self) {
        self.gcs.close_tlog();
        self.child.kill();
    }
}

impl Drop for Sitl {
    fn drop(&mut self) {
        self.stop();
    }
}

/// `dynsoar` (the binary under test).
pub fn dynsoar_exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_dynsoar"))
}

/// Start the companion on ArduPlane's SERIAL1 (`udpin` on the port ArduPlane sends to).
pub fn start_companion(sitl: &Sitl, extra: &[&str], wall_s: f64) -> Proc {
    let c = Command::new(dynsoar_exe())
        .arg("companion")
        .args([
            "--connect",
            &format!("udpin:127.0.0.1:{}", sitl.companion_port),
        ])
        .arg("--tlog")
        .arg(&sitl.dir)
        .arg("--params-file")
        .arg(sitl.dir.join("companion-params.toml"))
        .args(["--status-every", "0"])
        .args(["--duration", &format!("{wall_s}")])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(sitl.dir.join("companion.err")).unwrap())
        .spawn()
        .expect("start dynsoar companion");
    Proc(Some(c))
}

/// The companion's tlog in the session directory.
pub fn companion_tlog(dir: &Path) -> Option<PathBuf> {
    std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| {
            p.file_name()
                .map(|n| n.to_string_lossy().starts_with("companion-"))
                .unwrap_or(false)
                && p.extension().map(|e| e == "tlog").unwrap_or(false)
        })
}
