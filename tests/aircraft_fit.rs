//! `dynsoar aircraft fit`: the paper glider is recovered from a `dynsoar-sitl` flight (an
//! ordinary flight flown by a ground station: loiter, airspeed steps, attitude manoeuvres,
//! a glide), and logs that lack what the fit needs are refused with an error naming it.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod companion_common;

use companion_common::{free_port, scenario, serial, sitl_exe, Proc};
use dynsoar::runtime::companion::tap::{decode_frames, encode};
use dynsoar::runtime::tlog::{read_records, TlogWriter};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::dialects::ardupilotmega::MavMessage as M;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// A ground station on a `dynsoar-sitl` `udpin` endpoint.
struct Gcs {
    sock: UdpSocket,
    boot_ms: u32,
}

impl Gcs {
    fn send(&self, m: &M) {
        let _ = self.sock.send(&encode(255, 190, m));
    }
    /// Read what arrived; returns the autopilot's clock, s.
    fn pump(&mut self) -> f64 {
        let mut buf = [0u8; 65536];
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_millis(10) {
            let Ok(n) = self.sock.recv(&mut buf) else {
                break;
            };
            for (_, c, m) in decode_frames(&buf[..n]) {
                if let (1, Some(M::ATTITUDE(a))) = (c, m) {
                    self.boot_ms = self.boot_ms.max(a.time_boot_ms);
                }
            }
        }
        self.boot_ms as f64 * 1e-3
    }
    fn command(&self, cmd: apm::MavCmd, p: [f32; 7]) {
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
    /// Fly `secs` of flight time, calling `each` every 20 ms of wall time.
    fn fly(&mut self, secs: f64, mut each: impl FnMut(&Gcs)) {
        let t_end = self.pump() + secs;
        let wall = Instant::now();
        while self.pump() < t_end {
            each(self);
            std::thread::sleep(Duration::from_millis(20));
            assert!(wall.elapsed().as_secs_f64() < 120.0, "the SITL stalled");
        }
    }
    fn attitude_target(&self, roll_deg: f32, pitch_deg: f32, thr: f32) {
        let (sr, cr) = (0.5 * roll_deg.to_radians()).sin_cos();
        let (sp, cp) = (0.5 * pitch_deg.to_radians()).sin_cos();
        self.send(&M::SET_ATTITUDE_TARGET(apm::SET_ATTITUDE_TARGET_DATA {
            time_boot_ms: 0,
            q: [cr * cp, sr * cp, cr * sp, -sr * sp],
            body_roll_rate: 0.0,
            body_pitch_rate: 0.0,
            body_yaw_rate: 0.0,
            thrust: thr,
            target_system: 1,
            target_component: 1,
            type_mask: apm::AttitudeTargetTypemask::from_bits_truncate(0x07),
        }));
    }
}

/// An ordinary flight of the paper glider in still air (`no_wind`), logged by the SITL.
fn paper_glider_flight(dir: &Path) -> PathBuf {
    let tlog = dir.join("sitl.tlog");
    let port = free_port();
    let mut sitl = Proc(Some(
        Command::new(sitl_exe())
            .arg("--scenario")
            .arg(scenario("no_wind"))
            .args(["--speedup", "25"])
            .args(["--endpoint", &format!("udpin:127.0.0.1:{port}")])
            .arg("--tlog")
            .arg(&tlog)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    ));
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.connect(("127.0.0.1", port)).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(5)))
        .unwrap();
    let mut g = Gcs { sock, boot_ms: 0 };
    let hb = M::HEARTBEAT(apm::HEARTBEAT_DATA {
        mavtype: apm::MavType::MAV_TYPE_GCS,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..apm::HEARTBEAT_DATA::DEFAULT
    });
    let t0 = Instant::now();
    while g.pump() == 0.0 {
        g.send(&hb);
        std::thread::sleep(Duration::from_millis(50));
        assert!(
            t0.elapsed().as_secs_f64() < 20.0,
            "no ATTITUDE from dynsoar-sitl"
        );
    }
    for (id, hz) in [(30u32, 10.0f32), (33, 10.0), (74, 10.0)] {
        g.command(
            apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [id as f32, 1e6 / hz, 0.0, 0.0, 0.0, 0.0, 0.0],
        );
    }
    // Loiter, then GUIDED with airspeed steps, manoeuvres and a glide.
    g.fly(40.0, |_| {});
    g.command(
        apm::MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    for v in [11.0f32, 18.0, 14.0] {
        g.command(
            apm::MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            [0.0, v, -1.0, 0.0, 0.0, 0.0, 0.0],
        );
        g.fly(30.0, |_| {});
    }
    for (roll, pitch, thr) in [
        (45.0f32, 6.0f32, 1.0f32),
        (-45.0, 6.0, 0.5),
        (0.0, 10.0, 0.2),
        (0.0, -6.0, 0.0),
        (55.0, 4.0, 1.0),
        (-35.0, 8.0, 0.3),
        (0.0, 12.0, 1.0),
        (30.0, -4.0, 0.0),
    ] {
        g.fly(6.0, |g| g.attitude_target(roll, pitch, thr));
        g.fly(12.0, |_| {});
    }
    g.fly(20.0, |g| g.attitude_target(20.0, -3.0, 0.0));
    g.fly(20.0, |_| {});
    sitl.interrupt();
    let _ = sitl.wait_output(20.0);
    tlog
}

fn fit(tlog: &Path) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args(["aircraft", "fit"])
        .arg(tlog)
        .arg("--json")
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// Rewrite a tlog, dropping or changing messages.
fn rewrite(from: &Path, to: &Path, mut f: impl FnMut(u64, M) -> Option<M>) {
    let bytes = std::fs::read(from).unwrap();
    let mut w = TlogWriter::create(to).unwrap();
    for (t, frame) in read_records(&bytes) {
        for (s, c, m) in decode_frames(&frame) {
            if let Some(m) = m.and_then(|m| f(t, m)) {
                w.write_frame(t, &encode(s, c, &m)).unwrap();
            }
        }
    }
    w.flush().unwrap();
}

#[test]
fn fit_recovers_the_paper_glider_and_refuses_logs_that_lack_what_it_needs() {
    let _g = serial();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("aircraft-fit-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let tlog = paper_glider_flight(&dir);

    let (ok, out, err) = fit(&tlog);
    println!("{out}\n{err}");
    assert!(ok, "fit failed: {err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let est = |k: &str| {
        (
            j[k]["value"].as_f64().unwrap(),
            j[k]["se"].as_f64().unwrap(),
        )
    };
    // The paper glider (params/aircraft/paper_glider.toml), which dynsoar-sitl flies.
    for (key, truth, tol) in [
        ("cd0", 0.017, 0.10),
        ("k_d", 0.0192, 0.15),
        ("thrust_per_throttle_n", 30.0, 0.10),
        ("lift_slope_per_rad", 5.5, 0.10),
        ("alpha_zero_lift_rad", (-2.0f64).to_radians(), 0.15),
    ] {
        let (v, se) = est(key);
        assert!(
            (v - truth).abs() <= tol * truth.abs(),
            "{key}: {v} +- {se}, the paper glider has {truth} (tolerance {:.0} %)",
            100.0 * tol
        );
        assert!(
            se > 0.0 && se < 0.2 * truth.abs(),
            "{key}: standard error {se}"
        );
    }

    // No airspeed: VFR_HUD removed.
    let t = dir.join("no_airspeed.tlog");
    rewrite(&tlog, &t, |_, m| (!matches!(m, M::VFR_HUD(_))).then_some(m));
    let (ok, _, err) = fit(&t);
    assert!(!ok && err.contains("airspeed"), "{err}");
    // No velocity: GLOBAL_POSITION_INT's vx, vy, vz zero.
    let t = dir.join("no_velocity.tlog");
    rewrite(&tlog, &t, |_, m| match m {
        M::GLOBAL_POSITION_INT(mut g) => {
            (g.vx, g.vy, g.vz) = (0, 0, 0);
            Some(M::GLOBAL_POSITION_INT(g))
        }
        m => Some(m),
    });
    let (ok, _, err) = fit(&t);
    assert!(!ok && err.contains("velocity"), "{err}");
    // No throttle variation: the throttle held at 50 %.
    let t = dir.join("no_throttle.tlog");
    rewrite(&tlog, &t, |_, m| match m {
        M::VFR_HUD(mut v) => {
            v.throttle = 50;
            Some(M::VFR_HUD(v))
        }
        m => Some(m),
    });
    let (ok, _, err) = fit(&t);
    assert!(!ok && err.contains("throttle variation"), "{err}");
    // Too few turns: wings level throughout.
    let t = dir.join("no_turns.tlog");
    rewrite(&tlog, &t, |_, m| match m {
        M::ATTITUDE(mut a) => {
            a.roll = 0.0;
            Some(M::ATTITUDE(a))
        }
        m => Some(m),
    });
    let (ok, _, err) = fit(&t);
    assert!(!ok && err.contains("turns"), "{err}");
    // Too short: the first 60 s of flight.
    let t = dir.join("short.tlog");
    let mut t_first = None;
    rewrite(&tlog, &t, |ts, m| {
        let t0 = *t_first.get_or_insert(ts);
        (ts - t0 < 60_000_000).then_some(m)
    });
    let (ok, _, err) = fit(&t);
    assert!(!ok && err.contains("too short"), "{err}");
}
