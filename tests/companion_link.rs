//! The companion against the real `dynsoar-sitl` over loopback UDP: identity, message-rate
//! requests, the parameter protocol through the autopilot's routing (pymavlink as a
//! ground station), robustness to NaN and garbage input, link loss, the no-wind case, and
//! pymavlink reading the companion's tlog.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
mod companion_common;

use companion_common::*;
use dynsoar::runtime::companion::tap::encode;
use mavlink::dialects::ardupilotmega::{self as apm, MavMessage as M};
use std::time::Duration;

const PARAMS_PY: &str = r#"
import sys, time
from pymavlink import mavutil
port = int(sys.argv[1])
m = mavutil.mavlink_connection('udpin:127.0.0.1:%d' % port, source_system=255, source_component=190)
# The companion's heartbeat, routed by the autopilot (pymavlink's wait_heartbeat skips it).
t0 = time.time(); hb = None
while time.time() - t0 < 20:
    x = m.recv_match(type='HEARTBEAT', blocking=True, timeout=1)
    if x is not None and x.get_srcComponent() == 191:
        hb = x; break
assert hb is not None, 'no companion heartbeat'
assert hb.type == 18 and hb.autopilot == 8, hb
sysid = hb.get_srcSystem()
print('HB', sysid, hb.type, hb.autopilot)
# MAVProxy's `param fetch` for the companion component.
m.mav.param_request_list_send(sysid, 191)
names = {}
t0 = time.time()
while time.time() - t0 < 10:
    x = m.recv_match(type='PARAM_VALUE', blocking=True, timeout=1)
    if x is None: continue
    if x.get_srcComponent() != 191: continue
    names[x.param_id] = x.param_value
    if len(names) == x.param_count: break
print('COUNT', len(names), sorted(names))
assert 'DS_ENABLE' in names and 'DS_HMIN' in names, names
def set_and_read(name, value):
    m.mav.param_set_send(sysid, 191, name.encode(), value, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
    t0 = time.time()
    while time.time() - t0 < 5:
        x = m.recv_match(type='PARAM_VALUE', blocking=True, timeout=1)
        if x is not None and x.get_srcComponent() == 191 and x.param_id == name:
            return x.param_value
    return None
v = set_and_read('DS_HMIN', 2.5)
print('SET', v)
assert abs(v - 2.5) < 1e-6, v
bad = set_and_read('DS_HMIN', 1e6)
print('BAD', bad)
assert abs(bad - 2.5) < 1e-6, bad
m.mav.param_request_read_send(sysid, 191, b'DS_HMIN', -1)
t0 = time.time(); got = None
while time.time() - t0 < 5:
    x = m.recv_match(type='PARAM_VALUE', blocking=True, timeout=1)
    if x is not None and x.get_srcComponent() == 191 and x.param_id == 'DS_HMIN':
        got = x.param_value; break
print('READ', got)
assert got is not None and abs(got - 2.5) < 1e-6
# Named values arrive at the ground station too.
t0 = time.time(); seen = set()
while time.time() - t0 < 10 and len(seen) < 3:
    x = m.recv_match(type='NAMED_VALUE_FLOAT', blocking=True, timeout=1)
    if x is not None: seen.add(x.name)
print('NVF', sorted(seen))
assert 'DS_STATE' in seen
print('OK')
"#;

#[test]
fn identity_rates_and_parameters_over_the_link_and_tlog_in_pymavlink() {
    let _g = serial();
    let py = common::python_with_pymavlink();
    let mut s = Session::start(SessionOpts {
        scenario: "paper_dusk",
        speedup: 5.0,
        wall_s: 60.0,
        companion_args: vec![],
        tag: "params",
    });
    let out = std::process::Command::new(&py)
        .arg("-c")
        .arg(PARAMS_PY)
        .arg(s.gcs_port.to_string())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "pymavlink session failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("COUNT 13"), "{stdout}");
    // The value persisted to the parameter file.
    let text = std::fs::read_to_string(s.dir.join("params.toml")).unwrap();
    assert!(text.contains("DS_HMIN = 2.5"), "{text}");
    // Message-rate requests were sent to the autopilot and accepted; ATTITUDE then comes at
    // the requested 25 Hz (at least 20 Hz) in flight time.
    std::thread::sleep(Duration::from_secs(2));
    let ev = s.tap.events();
    let req: Vec<u32> = ev
        .iter()
        .filter_map(|e| match &e.msg {
            Some(M::COMMAND_LONG(c))
                if e.from_companion && c.command == apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL =>
            {
                Some(c.param1 as u32)
            }
            _ => None,
        })
        .collect();
    for id in [30, 33, 74, 168, 147, 2] {
        assert!(
            req.contains(&id),
            "no SET_MESSAGE_INTERVAL for {id}: {req:?}"
        );
    }
    let att: Vec<u32> = ev
        .iter()
        .filter_map(|e| match &e.msg {
            Some(M::ATTITUDE(a)) if !e.from_companion => Some(a.time_boot_ms),
            _ => None,
        })
        .collect();
    let span_s = (att[att.len() - 1] - att[att.len() / 2]) as f64 * 1e-3;
    let rate = (att.len() - att.len() / 2 - 1) as f64 / span_s;
    assert!(rate >= 20.0, "ATTITUDE at {rate:.1} Hz");
    // Heartbeats of the companion at 1 Hz of flight time, with its identity.
    let hbs: Vec<&dynsoar::runtime::companion::tap::TapEvent> = ev
        .iter()
        .filter(|e| e.from_companion && matches!(e.msg, Some(M::HEARTBEAT(_))))
        .collect();
    assert!(hbs.iter().all(|e| e.sysid == 1 && e.compid == 191));
    let wall = hbs[hbs.len() - 1]
        .at
        .duration_since(hbs[0].at)
        .as_secs_f64();
    let hz = (hbs.len() - 1) as f64 / (wall * s.speedup);
    assert!(
        (0.7..1.4).contains(&hz),
        "heartbeat at {hz:.2} Hz of flight time"
    );
    s.companion.interrupt();
    let _ = s.companion.wait_output(20.0);
    s.sitl.kill();
    let tlog = s.companion_tlog();
    let out = std::process::Command::new(&py)
        .arg("-c")
        .arg(TLOG_COUNT_PY)
        .arg(&tlog)
        .arg("HEARTBEAT,NAMED_VALUE_FLOAT,STATUSTEXT,PARAM_VALUE,COMMAND_LONG")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn nan_wind_and_garbage_frames_change_nothing_and_link_loss_is_reported_within_3_s() {
    let _g = serial();
    let speedup = 5.0;
    let mut s = Session::start(SessionOpts {
        scenario: "paper_dusk",
        speedup,
        wall_s: 60.0,
        companion_args: vec![],
        tag: "robust",
    });
    // Let the estimate settle on the SITL's WIND stream.
    assert!(wait_for(&s.tap, 15.0, |ev| ev
        .iter()
        .filter(|e| !e.from_companion && matches!(e.msg, Some(M::WIND(_))))
        .count()
        > 40));
    std::thread::sleep(Duration::from_secs(2));
    // Inject, as if from the autopilot: NaN wind, absurd wind, NaN position, and garbage.
    for _ in 0..20 {
        let nan = M::WIND(apm::WIND_DATA {
            direction: f32::NAN,
            speed: f32::NAN,
            speed_z: 0.0,
        });
        s.tap.inject_to_companion(&encode(1, 1, &nan));
        let huge = M::WIND(apm::WIND_DATA {
            direction: 90.0,
            speed: 1e9,
            speed_z: 0.0,
        });
        s.tap.inject_to_companion(&encode(1, 1, &huge));
        let mut garbage = encode(1, 1, &nan);
        garbage[12] ^= 0x5a; // CRC no longer matches
        s.tap.inject_to_companion(&garbage);
        s.tap
            .inject_to_companion(&[0xFD, 0xFF, 0, 1, 2, 3, 4, 5, 6]);
        s.tap.inject_to_companion(b"definitely not mavlink");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_secs(2));
    // Kill the autopilot: the companion must say the link is lost within 3 s of flight time.
    s.sitl.kill();
    std::thread::sleep(Duration::from_secs_f64(3.0 / speedup + 1.0));
    s.companion.interrupt();
    let _ = s.companion.wait_output(20.0);
    let msgs = tlog_messages(&s.companion_tlog());
    let vr = nvf(&msgs, "DS_VR");
    assert!(vr.len() > 10, "too few DS_VR");
    // V_R stayed on the scenario's 8 m/s (fitted with the configured p at one height), and
    // no value jumped when the junk came in.
    for w in vr.windows(2) {
        assert!((w[1].1 - w[0].1).abs() < 0.3, "DS_VR jumped: {:?}", w);
    }
    let last = vr[vr.len() - 1].1;
    assert!((last - 8.0).abs() < 0.5, "DS_VR {last}");
    // The link-lost event, measured from the last frame received from the autopilot.
    let last_in = msgs
        .iter()
        .filter(|(_, sy, c, _)| *sy == 1 && *c == 1)
        .map(|(t, ..)| *t)
        .max()
        .unwrap();
    let lost = statustexts(&msgs)
        .into_iter()
        .find(|(_, t)| t.contains("link lost"))
        .expect("no link-lost STATUSTEXT");
    let flight_s = (lost.0.saturating_sub(last_in)) as f64 * 1e-6 * speedup;
    assert!(
        flight_s <= 3.0 + 0.3 * speedup * 0.1 + 0.5,
        "link loss reported after {flight_s:.2} s of flight time"
    );
    assert!(
        flight_s >= 2.5,
        "link loss reported too early ({flight_s:.2} s)"
    );
}

#[test]
fn no_wind_scenario_reports_that_ds_gains_nothing_and_never_steers() {
    let _g = serial();
    let mut s = Session::start(SessionOpts {
        scenario: "no_wind",
        speedup: 10.0,
        wall_s: 12.0,
        companion_args: vec!["--engage".into()],
        tag: "nowind",
    });
    // As a ground station: GUIDED, so only the wind can keep DS off.
    assert!(wait_for(&s.tap, 10.0, |ev| ev
        .iter()
        .any(|e| !e.from_companion)));
    s.tap
        .set_mode(1, dynsoar::runtime::companion::PLANE_MODE_GUIDED);
    let _ = s.companion.wait_output(40.0);
    s.sitl.kill();
    let msgs = tlog_messages(&s.companion_tlog());
    let texts = statustexts(&msgs);
    assert!(
        texts.iter().any(|(_, t)| t.contains("DS gains nothing")),
        "{texts:?}"
    );
    let sat = msgs
        .iter()
        .filter(|(_, _, c, m)| *c == 191 && matches!(m, M::SET_ATTITUDE_TARGET(_)))
        .count();
    assert_eq!(sat, 0, "steered in still air");
    let guided = msgs.iter().any(|(_, sy, c, m)| {
        *sy == 1 && *c == 1 && matches!(m, M::HEARTBEAT(h) if h.custom_mode == 15)
    });
    assert!(guided, "the autopilot never reached GUIDED");
    let state = nvf(&msgs, "DS_STATE");
    assert_eq!(
        state.last().map(|s| s.1),
        Some(3.0),
        "DS_STATE should be NoGain"
    );
}

#[test]
fn signing_key_signs_every_outgoing_frame_and_the_session_still_works() {
    let _g = serial();
    let key = std::env::temp_dir().join(format!("dynsoar-key-{}", std::process::id()));
    std::fs::write(
        &key,
        "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff",
    )
    .unwrap();
    let mut s = Session::start(SessionOpts {
        scenario: "paper_dusk",
        speedup: 10.0,
        wall_s: 30.0,
        companion_args: vec![
            "--signing-key".into(),
            key.display().to_string(),
            "--allow-unsigned".into(),
        ],
        tag: "signing",
    });
    // The companion hears the (unsigned) autopilot and answers: its rate requests arrive.
    assert!(wait_for(&s.tap, 15.0, |ev| {
        ev.iter().any(|e| !e.from_companion
        && matches!(&e.msg, Some(M::COMMAND_ACK(a)) if a.command == apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL))
    }));
    std::thread::sleep(Duration::from_secs(1));
    s.companion.interrupt();
    let _ = s.companion.wait_output(20.0);
    s.sitl.kill();
    let bytes = std::fs::read(s.dir.join("sitl.tlog")).unwrap();
    let ours: Vec<Vec<u8>> = dynsoar::runtime::tlog::read_records(&bytes)
        .into_iter()
        .map(|(_, f)| f)
        .filter(|f| f.len() > 7 && f[0] == 0xFD && f[5] == 1 && f[6] == 191)
        .collect();
    assert!(ours.len() > 5, "no companion frames reached the autopilot");
    assert!(
        ours.iter().all(|f| f[2] & 1 == 1),
        "unsigned frame from the companion"
    );
    let _ = std::fs::remove_file(key);
}
