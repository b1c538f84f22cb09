//! Harness for the companion's end-to-end tests: the real `dynsoar-sitl` and the real
//! `dynsoar companion` process on loopback UDP, with a tap on the companion link.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar::runtime::companion::tap::{decode_frames, Tap};
use dynsoar::runtime::tlog::read_records;
use mavlink::dialects::ardupilotmega::MavMessage as M;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// pymavlink (the real package) opens a tlog (`argv[1]`) and counts the messages of
/// component 191 by type; `argv[2]` lists `TYPE` or `TYPE:MIN` entries that must appear at
/// least once, or at least `MIN` times.
pub const TLOG_COUNT_PY: &str = r#"
import sys
from pymavlink import mavutil
m = mavutil.mavlink_connection(sys.argv[1])
found = {}
while True:
    x = m.recv_match()
    if x is None: break
    if x.get_srcComponent() == 191:
        found[x.get_type()] = found.get(x.get_type(), 0) + 1
print(found)
for item in sys.argv[2].split(','):
    name, _, least = item.partition(':')
    assert found.get(name, 0) >= int(least or 1), (name, found.get(name, 0))
print('OK')
"#;

/// One session at a time: the machine has 2 cores and timing matters.
pub fn serial() -> MutexGuard<'static, ()> {
    static M: Mutex<()> = Mutex::new(());
    M.lock().unwrap_or_else(|e| e.into_inner())
}

/// A child killed on drop.
pub struct Proc(pub Option<Child>);
impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
impl Proc {
    pub fn kill(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
    /// Ask for a clean stop (SIGINT, as Ctrl-C: the companion flushes its tlog and exits).
    pub fn interrupt(&mut self) {
        if let Some(c) = self.0.as_ref() {
            let _ = Command::new("kill")
                .args(["-INT", &c.id().to_string()])
                .status();
        }
    }
    /// Wait for a normal exit (up to `secs`), returning stdout.
    pub fn wait_output(&mut self, secs: f64) -> String {
        let Some(mut c) = self.0.take() else {
            return String::new();
        };
        let t0 = Instant::now();
        loop {
            if let Ok(Some(_)) = c.try_wait() {
                break;
            }
            if t0.elapsed().as_secs_f64() > secs {
                let _ = c.kill();
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let out = c.wait_with_output().unwrap();
        String::from_utf8_lossy(&out.stdout).to_string()
    }
}

pub fn dynsoar_exe() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_dynsoar"))
}

/// `dynsoar-sitl` beside `dynsoar`, built with the same profile if missing.
pub fn sitl_exe() -> PathBuf {
    let p = dynsoar_exe().parent().unwrap().join("dynsoar-sitl");
    if !p.exists() {
        let release = p.to_string_lossy().contains("/release/");
        let mut c = Command::new(env!("CARGO"));
        c.args(["build", "-p", "dynsoar-sitl"]);
        if release {
            c.arg("--release");
        }
        let st = c.status().expect("cargo build -p dynsoar-sitl");
        assert!(st.success(), "cannot build dynsoar-sitl");
    }
    assert!(
        p.exists(),
        "{} missing: run `cargo build -p dynsoar-sitl`",
        p.display()
    );
    p
}

pub fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A scenario: a name in `params/sitl/`, or a `.toml` path relative to the repository.
pub fn scenario(name: &str) -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    if name.ends_with(".toml") {
        root.join(name)
    } else {
        root.join(format!("params/sitl/{name}.toml"))
    }
}

/// A running SITL + companion.
pub struct Session {
    pub dir: PathBuf,
    pub sitl: Proc,
    pub companion: Proc,
    pub tap: Tap,
    pub gcs_port: u16,
    pub speedup: f64,
}

pub struct SessionOpts<'a> {
    pub scenario: &'a str,
    pub speedup: f64,
    pub wall_s: f64,
    pub companion_args: Vec<String>,
    pub tag: &'a str,
}

impl Session {
    pub fn start(o: SessionOpts) -> Session {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!(
            "companion-{}-{}",
            o.tag,
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let port = free_port();
        let gcs_port = free_port();
        let sitl = Command::new(sitl_exe())
            .arg("--scenario")
            .arg(scenario(o.scenario))
            .args(["--speedup", &format!("{}", o.speedup)])
            .args(["--endpoint", &format!("udpin:127.0.0.1:{port}")])
            .args(["--endpoint", &format!("udpout:127.0.0.1:{gcs_port}")])
            .arg("--tlog")
            .arg(dir.join("sitl.tlog"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start dynsoar-sitl");
        let sitl = Proc(Some(sitl));
        let tap = Tap::start(format!("127.0.0.1:{port}").parse().unwrap()).unwrap();
        let companion = Command::new(dynsoar_exe())
            .arg("companion")
            .args([
                "--connect",
                &format!("udpout:127.0.0.1:{}", tap.companion_port()),
            ])
            .arg("--tlog")
            .arg(&dir)
            .arg("--params-file")
            .arg(dir.join("params.toml"))
            .args(["--status-every", "0"])
            .args(["--duration", &format!("{}", o.wall_s)])
            .args(&o.companion_args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start dynsoar companion");
        Session {
            dir,
            sitl,
            companion: Proc(Some(companion)),
            tap,
            gcs_port,
            speedup: o.speedup,
        }
    }

    /// The paper's dusk scenario with the companion told to engage, from a copy of the shipped
    /// warm cache; once the vehicle speaks, the tap (as a ground station) selects GUIDED.
    pub fn dusk_engaged(tag: &str, speedup: f64, wall_s: f64) -> Session {
        Session::engaged_in("paper_dusk", tag, speedup, wall_s)
    }

    /// [`Session::dusk_engaged`] in another scenario with the paper's dusk wind and sun (the
    /// shipped warm cache fits it).
    pub fn engaged_in(scenario: &str, tag: &str, speedup: f64, wall_s: f64) -> Session {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
        let cache = dir.join(format!("warm-{tag}-{}.json", std::process::id()));
        std::fs::copy(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("params/companion/warm_paper_dusk.json"),
            &cache,
        )
        .unwrap();
        let s = Session::start(SessionOpts {
            scenario,
            speedup,
            wall_s,
            companion_args: vec![
                "--engage".into(),
                "--plan-cache".into(),
                cache.display().to_string(),
            ],
            tag,
        });
        s.tap.set_record(true);
        assert!(wait_for(&s.tap, 10.0, |ev| ev
            .iter()
            .any(|e| !e.from_companion)));
        s.tap
            .set_mode(1, dynsoar::runtime::companion::PLANE_MODE_GUIDED);
        s
    }

    /// The companion's tlog (after it exited).
    pub fn companion_tlog(&self) -> PathBuf {
        std::fs::read_dir(&self.dir)
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .find(|p| {
                p.file_name()
                    .map(|n| n.to_string_lossy().starts_with("companion-"))
                    .unwrap_or(false)
            })
            .expect("companion tlog")
    }
}

/// Decoded records of a tlog: (timestamp us, sysid, compid, message).
pub fn tlog_messages(path: &Path) -> Vec<(u64, u8, u8, M)> {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    for (t, f) in read_records(&bytes) {
        for (s, c, m) in decode_frames(&f) {
            if let Some(m) = m {
                out.push((t, s, c, m));
            }
        }
    }
    out
}

pub fn nvf(msgs: &[(u64, u8, u8, M)], name: &str) -> Vec<(u64, f64)> {
    msgs.iter()
        .filter_map(|(t, _, _, m)| match m {
            M::NAMED_VALUE_FLOAT(n) if n.name.to_str().unwrap_or("") == name => {
                Some((*t, n.value as f64))
            }
            _ => None,
        })
        .collect()
}

pub fn statustexts(msgs: &[(u64, u8, u8, M)]) -> Vec<(u64, String)> {
    msgs.iter()
        .filter_map(|(t, _, c, m)| match m {
            M::STATUSTEXT(s) if *c == 191 => Some((*t, s.text.to_str().unwrap_or("").to_string())),
            _ => None,
        })
        .collect()
}

/// Wait until `f` holds on the tap's events (checked every 100 ms) or `secs` pass. Only the
/// events new since the last check are copied from the tap, so a long recording costs the
/// relay nothing.
pub fn wait_for(
    tap: &Tap,
    secs: f64,
    mut f: impl FnMut(&[dynsoar::runtime::companion::tap::TapEvent]) -> bool,
) -> bool {
    let t0 = Instant::now();
    let mut seen = Vec::new();
    while t0.elapsed().as_secs_f64() < secs {
        if tap.len() < seen.len() {
            seen.clear(); // the tap was cleared
        }
        seen.extend(tap.events_from(seen.len()));
        if f(&seen) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    false
}

/// Cycles the companion says it completed: its largest `DS_CYCLE` among the tap's events.
pub fn cycles_flown(ev: &[dynsoar::runtime::companion::tap::TapEvent]) -> f64 {
    ev.iter()
        .filter_map(|e| match &e.msg {
            Some(M::NAMED_VALUE_FLOAT(n))
                if e.from_companion && n.name.to_str().unwrap_or("") == "DS_CYCLE" =>
            {
                Some(n.value as f64)
            }
            _ => None,
        })
        .fold(0.0, f64::max)
}

/// The STATUSTEXTs among the tap's events, each prefixed by its sender (`companion:` or
/// `autopilot:`), for failure messages.
pub fn tap_texts(ev: &[dynsoar::runtime::companion::tap::TapEvent]) -> Vec<String> {
    ev.iter()
        .filter_map(|e| match &e.msg {
            Some(M::STATUSTEXT(s)) => Some(format!(
                "{}: {}",
                if e.from_companion {
                    "companion"
                } else {
                    "autopilot"
                },
                s.text.to_str().unwrap_or("")
            )),
            _ => None,
        })
        .collect()
}
