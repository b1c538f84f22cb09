//! Commands and parameters as ArduPlane answers them: SET_MESSAGE_INTERVAL, REQUEST_MESSAGE,
//! DO_SET_MODE and legacy SET_MODE, arm/disarm, DO_REPOSITION, unsupported commands, and the
//! parameter protocol changing the wind in flight.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, deprecated)]

mod common;

use common::*;
use dynsoar::runtime::mav::{param_id, param_id_to_string, Msg};
use mavlink::dialects::ardupilotmega::*;
use std::time::{Duration, Instant};

fn long(cmd: MavCmd, p: [f32; 7]) -> Msg {
    Msg::COMMAND_LONG(COMMAND_LONG_DATA {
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
    })
}

/// Send and wait for the COMMAND_ACK of `cmd` (retrying a few times).
fn ack_of(c: &mut Client, msg: &Msg, cmd: MavCmd) -> MavResult {
    for _ in 0..5 {
        c.send(msg);
        let r = c.recv_until(
            Instant::now() + Duration::from_millis(500),
            |m| matches!(m, Msg::COMMAND_ACK(a) if a.command == cmd),
        );
        if let Some(Msg::COMMAND_ACK(a)) = r {
            return a.result;
        }
    }
    panic!("no COMMAND_ACK for {cmd:?}");
}

/// Count messages of each kind over `wall` of wall time; returns (count, first, last) sim ms.
fn count(c: &Client, wall: Duration, pick: impl Fn(&Msg) -> bool) -> usize {
    let end = Instant::now() + wall;
    let mut n = 0;
    while Instant::now() < end {
        if c.recv_until(end, |m| pick(m)).is_some() {
            n += 1;
        }
    }
    n
}

/// Throw away what is queued in the socket (stale telemetry).
fn drain(c: &Client) {
    let mut buf = [0u8; 2048];
    c.sock.set_nonblocking(true).unwrap();
    while c.sock.recv_from(&mut buf).is_ok() {}
    c.sock.set_nonblocking(false).unwrap();
    c.sock
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
}

#[test]
fn commands_streams_and_parameters() {
    let dir = scratch("commands");
    let comp = free_udp_port();
    let mut sitl = Sitl::spawn(
        &dir,
        &[
            "--scenario".into(),
            repo_dir()
                .join("params/sitl/paper_dusk.toml")
                .display()
                .to_string(),
            "--speedup".into(),
            "10".into(),
            "--endpoint".into(),
            format!("udpin:127.0.0.1:{comp}"),
            "--duration".into(),
            "100000".into(),
        ],
    );
    let mut c = Client::new(comp);
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut hb = None;
    while hb.is_none() && Instant::now() < deadline {
        c.heartbeat();
        hb = c.recv_until(Instant::now() + Duration::from_millis(100), |m| {
            matches!(m, Msg::HEARTBEAT(_))
        });
    }
    assert!(hb.is_some());

    // Streams: WIND to 10 Hz, ATTITUDE off; 1 wall s at 10x = 10 simulated s.
    let r = ack_of(
        &mut c,
        &long(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [168.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let r = ack_of(
        &mut c,
        &long(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [30.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let r = ack_of(
        &mut c,
        &long(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [12345.0, 1000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
    );
    assert_eq!(r, MavResult::MAV_RESULT_UNSUPPORTED);
    let mut winds = 0;
    let mut atts = 0;
    let mut hbs = 0;
    let end = Instant::now() + Duration::from_millis(1000);
    while Instant::now() < end {
        match c.recv_until(end, |m| {
            matches!(m, Msg::WIND(_) | Msg::ATTITUDE(_) | Msg::HEARTBEAT(_))
        }) {
            Some(Msg::WIND(_)) => winds += 1,
            Some(Msg::ATTITUDE(_)) => atts += 1,
            Some(Msg::HEARTBEAT(_)) => hbs += 1,
            _ => {}
        }
    }
    assert_eq!(atts, 0, "ATTITUDE disabled");
    assert!(hbs >= 5, "{hbs} heartbeats in ~10 simulated s");
    let ratio = winds as f64 / hbs as f64;
    assert_close(10.0, ratio, 0.0, 2.0, "WIND at 10x the heartbeat rate");
    // Back to the default rate.
    let r = ack_of(
        &mut c,
        &long(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [30.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
    );
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    assert!(
        count(&c, Duration::from_millis(300), |m| matches!(
            m,
            Msg::ATTITUDE(_)
        )) > 5
    );

    // Legacy REQUEST_DATA_STREAM (MAVProxy): EXTRA1 (ATTITUDE) at 1 Hz.
    c.send(&Msg::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
        req_message_rate: 1,
        target_system: 1,
        target_component: 1,
        req_stream_id: MavDataStream::MAV_DATA_STREAM_EXTRA1,
        start_stop: 1,
    }));
    let (mut atts, mut hbs) = (0i32, 0i32);
    let end = Instant::now() + Duration::from_millis(1000);
    while Instant::now() < end {
        match c.recv_until(end, |m| matches!(m, Msg::ATTITUDE(_) | Msg::HEARTBEAT(_))) {
            Some(Msg::ATTITUDE(_)) => atts += 1,
            Some(Msg::HEARTBEAT(_)) => hbs += 1,
            _ => {}
        }
    }
    assert!(
        (atts - hbs).abs() <= 2,
        "ATTITUDE at 1 Hz: {atts} vs {hbs} heartbeats"
    );
    // An empty mission, answered with the requested mission type.
    c.send(&Msg::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    match c.recv_until(Instant::now() + Duration::from_secs(2), |m| {
        matches!(m, Msg::MISSION_COUNT(_))
    }) {
        Some(Msg::MISSION_COUNT(m)) => {
            assert_eq!(m.count, 0);
            assert_eq!((m.target_system, m.target_component), (1, 191));
        }
        _ => panic!("no MISSION_COUNT"),
    }

    // REQUEST_MESSAGE: ACK then the message.
    c.send(&long(
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    let v = c.recv_until(Instant::now() + Duration::from_secs(2), |m| {
        matches!(m, Msg::AUTOPILOT_VERSION(_))
    });
    match v {
        Some(Msg::AUTOPILOT_VERSION(d)) => assert!(d
            .capabilities
            .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET)),
        _ => panic!("no AUTOPILOT_VERSION"),
    }
    c.send(&long(
        MavCmd::MAV_CMD_REQUEST_MESSAGE,
        [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    match c.recv_until(Instant::now() + Duration::from_secs(2), |m| {
        matches!(m, Msg::HOME_POSITION(_))
    }) {
        Some(Msg::HOME_POSITION(h)) => assert_eq!(h.latitude, 450_000_000),
        _ => panic!("no HOME_POSITION"),
    }
    assert_eq!(
        ack_of(
            &mut c,
            &long(
                MavCmd::MAV_CMD_REQUEST_MESSAGE,
                [9999.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MavCmd::MAV_CMD_REQUEST_MESSAGE
        ),
        MavResult::MAV_RESULT_UNSUPPORTED
    );

    // Modes: unknown number FAILED, no custom flag UNSUPPORTED, RTL accepted; legacy SET_MODE
    // acknowledged with command 11 (checked as a raw frame: 11 is not a MAV_CMD).
    assert_eq!(
        ack_of(
            &mut c,
            &long(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, 99.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MavCmd::MAV_CMD_DO_SET_MODE
        ),
        MavResult::MAV_RESULT_FAILED
    );
    assert_eq!(
        ack_of(
            &mut c,
            &long(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [0.0, 11.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MavCmd::MAV_CMD_DO_SET_MODE
        ),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    assert_eq!(
        ack_of(
            &mut c,
            &long(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, 11.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MavCmd::MAV_CMD_DO_SET_MODE
        ),
        MavResult::MAV_RESULT_ACCEPTED
    );
    c.send(&Msg::SET_MODE(SET_MODE_DATA {
        custom_mode: 12,
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    }));
    let mut buf = [0u8; 2048];
    let end = Instant::now() + Duration::from_secs(2);
    let mut legacy_ack = None;
    while legacy_ack.is_none() && Instant::now() < end {
        if let Ok((n, _)) = c.sock.recv_from(&mut buf) {
            let f = &buf[..n];
            // COMMAND_ACK id 77, payload [command lo, command hi, result].
            if f[0] == 0xFD && f[7] == 77 && f[8] == 0 && f[9] == 0 {
                // MAVLink 2 truncates trailing zero bytes of the payload.
                let mut p = [0u8; 3];
                let len = (f[1] as usize).min(3);
                p[..len].copy_from_slice(&f[10..10 + len]);
                legacy_ack = Some((u16::from_le_bytes([p[0], p[1]]), p[2]));
            }
        }
    }
    assert_eq!(
        legacy_ack,
        Some((11, 0)),
        "SET_MODE acknowledged with command 11, ACCEPTED"
    );
    let hb = c.recv_until(Instant::now() + Duration::from_secs(2), |m| {
        matches!(m, Msg::HEARTBEAT(_))
    });
    match hb {
        Some(Msg::HEARTBEAT(h)) => assert_eq!(h.custom_mode, 12, "LOITER"),
        _ => panic!(),
    }

    // Disarm in flight is refused unless forced; arm accepted; unknown command UNSUPPORTED.
    assert_eq!(
        ack_of(
            &mut c,
            &long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]),
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
        ),
        MavResult::MAV_RESULT_DENIED
    );
    assert_eq!(
        ack_of(
            &mut c,
            &long(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
        ),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ack_of(
            &mut c,
            &long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 7]),
            MavCmd::MAV_CMD_NAV_TAKEOFF
        ),
        MavResult::MAV_RESULT_UNSUPPORTED
    );

    // DO_CHANGE_SPEED: inside V_min..60 m/s accepted, below the stall margin denied.
    assert_eq!(
        ack_of(
            &mut c,
            &long(
                MavCmd::MAV_CMD_DO_CHANGE_SPEED,
                [0.0, 15.0, -1.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MavCmd::MAV_CMD_DO_CHANGE_SPEED
        ),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ack_of(
            &mut c,
            &long(
                MavCmd::MAV_CMD_DO_CHANGE_SPEED,
                [0.0, 3.0, -1.0, 0.0, 0.0, 0.0, 0.0]
            ),
            MavCmd::MAV_CMD_DO_CHANGE_SPEED
        ),
        MavResult::MAV_RESULT_DENIED
    );

    // DO_REPOSITION without the change-mode flag outside GUIDED: FAILED. With it: GUIDED, and
    // the aircraft heads for the new loiter point 300 m east of home.
    let target_lat = 45.0f64;
    let target_lon = (300.0f64 / (6_371_000.0 * 45f64.to_radians().cos())).to_degrees();
    let repo = |flags: f32| {
        Msg::COMMAND_INT(COMMAND_INT_DATA {
            param1: -1.0,
            param2: flags,
            param3: 80.0,
            param4: 0.0,
            x: (target_lat * 1e7).round() as i32,
            y: (target_lon * 1e7).round() as i32,
            z: 50.0,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            current: 0,
            autocontinue: 0,
        })
    };
    assert_eq!(
        ack_of(&mut c, &repo(0.0), MavCmd::MAV_CMD_DO_REPOSITION),
        MavResult::MAV_RESULT_FAILED
    );
    assert_eq!(
        ack_of(&mut c, &repo(1.0), MavCmd::MAV_CMD_DO_REPOSITION),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let dist = |c: &Client| -> f64 {
        drain(c);
        match c.recv_until(Instant::now() + Duration::from_secs(2), |m| {
            matches!(m, Msg::GLOBAL_POSITION_INT(_))
        }) {
            Some(Msg::GLOBAL_POSITION_INT(g)) => {
                let n = (f64::from(g.lat) * 1e-7 - target_lat).to_radians() * 6_371_000.0;
                let e = (f64::from(g.lon) * 1e-7 - target_lon).to_radians()
                    * 6_371_000.0
                    * 45f64.to_radians().cos();
                (n * n + e * e).sqrt()
            }
            _ => panic!("no position"),
        }
    };
    let d0 = dist(&c);
    std::thread::sleep(Duration::from_millis(4000));
    let d1 = dist(&c);
    assert!(
        d0 > 200.0 && d1 < d0 - 150.0,
        "heading for the reposition point: {d0} m -> {d1} m"
    );

    // Parameters: change the wind in flight; out of range refused (PARAM_VALUE keeps the value).
    let set = |c: &mut Client, name: &str, v: f32| -> f32 {
        c.send(&Msg::PARAM_SET(PARAM_SET_DATA {
            param_value: v,
            target_system: 1,
            target_component: 1,
            param_id: param_id(name),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
        let n = name.to_string();
        match c.recv_until(
            Instant::now() + Duration::from_secs(2),
            move |m| matches!(m, Msg::PARAM_VALUE(p) if param_id_to_string(&p.param_id) == n),
        ) {
            Some(Msg::PARAM_VALUE(p)) => p.param_value,
            _ => panic!("no PARAM_VALUE for {name}"),
        }
    };
    assert_eq!(set(&mut c, "SIM_WIND_SPD", 4.0), 4.0);
    assert_eq!(set(&mut c, "SIM_WIND_DIR", 90.0), 90.0);
    assert_eq!(
        set(&mut c, "SIM_WIND_SPD", 99.0),
        4.0,
        "out of range: refused"
    );
    let mut w = None;
    let mut h = 0.0;
    let end = Instant::now() + Duration::from_secs(3);
    while w.is_none() && Instant::now() < end {
        match c.recv_until(end, |m| {
            matches!(m, Msg::WIND(_) | Msg::GLOBAL_POSITION_INT(_))
        }) {
            Some(Msg::GLOBAL_POSITION_INT(g)) => h = f64::from(g.relative_alt) / 1000.0,
            Some(Msg::WIND(d)) if h > 0.0 => w = Some(d),
            _ => {}
        }
    }
    let w = w.unwrap();
    assert_close(
        90.0,
        f64::from(w.direction),
        0.0,
        1e-3,
        "WIND FROM after SIM_WIND_DIR",
    );
    let expected = 4.0 * (h / 20.0).powf(0.25);
    assert_close(
        expected,
        f64::from(w.speed),
        0.02,
        0.05,
        "WIND speed after SIM_WIND_SPD",
    );
    // Full list.
    c.send(&Msg::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    let mut names = Vec::new();
    let end = Instant::now() + Duration::from_secs(2);
    while names.len() < 12 && Instant::now() < end {
        if let Some(Msg::PARAM_VALUE(p)) = c.recv_until(end, |m| matches!(m, Msg::PARAM_VALUE(_))) {
            assert_eq!(p.param_count, 12);
            names.push(param_id_to_string(&p.param_id));
        }
    }
    for n in [
        "GUID_TIMEOUT",
        "SIM_WIND_SPD",
        "SIM_WIND_DIR",
        "SIM_WIND_EXP",
        "SIM_WIND_TURB",
        "SIM_WIND_HREF",
        "ROLL_LIMIT_DEG",
        "PTCH_LIM_MAX_DEG",
        "PTCH_LIM_MIN_DEG",
        "AIRSPEED_MIN",
        "AIRSPEED_CRUISE",
        "THR_MAX",
    ] {
        assert!(names.iter().any(|x| x == n), "{n} missing from {names:?}");
    }
    let summary = sitl.stop();
    assert_eq!(summary["input"]["bad_param_values"], 1);
    assert_eq!(summary["mode"], "GUIDED");
}
