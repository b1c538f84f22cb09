//! Faults on the companion link: 20 % packet loss does not break a session (heartbeats keep
//! coming, commands get through with retries, attitude targets keep GUIDED overrides alive);
//! corrupted, unknown and junk frames are counted and ignored.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use dynsoar::runtime::mav::{self, quaternion_from_euler, Msg};
use mavlink::dialects::ardupilotmega::*;
use mavlink::MessageData;
use std::time::{Duration, Instant};

fn spawn(
    dir: &std::path::Path,
    comp: u16,
    gcs: u16,
    fault: &str,
    speedup: &str,
    duration: &str,
) -> Sitl {
    Sitl::spawn(
        dir,
        &[
            "--scenario".into(),
            repo_dir()
                .join("params/sitl/paper_dusk.toml")
                .display()
                .to_string(),
            "--speedup".into(),
            speedup.into(),
            "--endpoint".into(),
            format!("udpout:127.0.0.1:{gcs}"),
            "--endpoint".into(),
            format!("udpin:127.0.0.1:{comp}"),
            "--fault".into(),
            fault.into(),
            "--duration".into(),
            duration.into(),
        ],
    )
}

#[test]
fn twenty_percent_loss_on_the_companion_link_keeps_the_session() {
    let dir = scratch("loss");
    let comp = free_udp_port();
    let gcs = free_udp_port();
    let gcs_sock = std::net::UdpSocket::bind(("127.0.0.1", gcs)).unwrap();
    gcs_sock.set_nonblocking(true).unwrap();
    let mut sitl = spawn(&dir, comp, gcs, "1:loss=0.2,seed=11", "20", "100000");
    let mut c = Client::new(comp);
    let deadline = Instant::now() + Duration::from_secs(30);
    // Contact (retry: our datagrams are lost too).
    let mut hb = None;
    while hb.is_none() && Instant::now() < deadline {
        c.heartbeat();
        hb = c.recv_until(Instant::now() + Duration::from_millis(50), |m| {
            matches!(m, Msg::HEARTBEAT(_))
        });
    }
    assert!(hb.is_some(), "no heartbeat through 20 % loss");
    // Switch to GUIDED with retries until the ACK arrives.
    let mut acked = false;
    for _ in 0..20 {
        c.send(&Msg::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: 1.0,
            param2: 15.0,
            command: MavCmd::MAV_CMD_DO_SET_MODE,
            target_system: 1,
            target_component: 1,
            ..COMMAND_LONG_DATA::DEFAULT
        }));
        if let Some(Msg::COMMAND_ACK(a)) = c
            .recv_until(Instant::now() + Duration::from_millis(60), |m| {
                matches!(m, Msg::COMMAND_ACK(_))
            })
        {
            assert_eq!(a.command, MavCmd::MAV_CMD_DO_SET_MODE);
            assert_eq!(a.result, MavResult::MAV_RESULT_ACCEPTED);
            acked = true;
            break;
        }
    }
    assert!(acked, "DO_SET_MODE never acknowledged");
    // Stream attitude targets at each ATTITUDE (10 Hz simulated) for 30 simulated s; count
    // heartbeats and attitudes received. The GCS socket is drained as we go.
    let mut companion_seen_by_gcs = 0;
    let mut buf = [0u8; 2048];
    let mut drain_gcs = |seen: &mut u32| {
        while let Ok((n, _)) = gcs_sock.recv_from(&mut buf) {
            for f in mav::parse_datagram(&buf[..n]) {
                if let mav::FrameResult::Message { header, msg, .. } = f {
                    if header.component_id == 191 && matches!(*msg, Msg::HEARTBEAT(_)) {
                        *seen += 1;
                    }
                }
            }
        }
    };
    let mut t0 = None;
    let (mut hbs, mut atts) = (0u32, 0u32);
    let mut last_roll = Vec::new();
    while Instant::now() < deadline {
        let Some(m) = c.recv_until(deadline, |m| {
            matches!(m, Msg::ATTITUDE(_) | Msg::HEARTBEAT(_))
        }) else {
            break;
        };
        match m {
            Msg::HEARTBEAT(h) => {
                hbs += 1;
                drain_gcs(&mut companion_seen_by_gcs);
                assert_eq!(h.custom_mode, 15, "stays in GUIDED");
                c.heartbeat();
            }
            Msg::ATTITUDE(a) => {
                atts += 1;
                let t = f64::from(a.time_boot_ms) / 1000.0;
                let t_rel = t - *t0.get_or_insert(t);
                if t_rel > 30.0 {
                    break;
                }
                if t_rel > 5.0 {
                    last_roll.push(f64::from(a.roll).to_degrees());
                }
                c.send(&Msg::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
                    q: quaternion_from_euler(25f64.to_radians(), 3f64.to_radians(), 0.0),
                    thrust: 0.5,
                    target_system: 1,
                    target_component: 1,
                    type_mask: AttitudeTargetTypemask::from_bits_truncate(7),
                    ..SET_ATTITUDE_TARGET_DATA::DEFAULT
                }));
            }
            _ => {}
        }
    }
    // The GCS sees the companion's heartbeats (routing), through the lossy link.
    drain_gcs(&mut companion_seen_by_gcs);
    // Leave GUIDED before stopping so no override times out after the stream ends.
    for _ in 0..20 {
        c.send(&Msg::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: 1.0,
            param2: 12.0,
            command: MavCmd::MAV_CMD_DO_SET_MODE,
            target_system: 1,
            target_component: 1,
            ..COMMAND_LONG_DATA::DEFAULT
        }));
        if c.recv_until(Instant::now() + Duration::from_millis(60), |m| {
            matches!(m, Msg::COMMAND_ACK(_))
        })
        .is_some()
        {
            break;
        }
    }
    let summary = sitl.stop();
    // About 30 heartbeats and 300 attitudes in 30 s, each kept with probability 0.8.
    assert!((18..=36).contains(&hbs), "{hbs} heartbeats");
    assert!((200..=330).contains(&atts), "{atts} attitudes");
    for r in &last_roll {
        assert_close(25.0, *r, 0.0, 2.0, "roll follows through the lossy link");
    }
    assert!(
        companion_seen_by_gcs > 5,
        "GCS saw {companion_seen_by_gcs} companion heartbeats"
    );
    let st = &summary["links"][1]["stats"];
    let rx = st["rx_datagrams"].as_f64().unwrap();
    let dropped = st["rx_dropped"].as_f64().unwrap();
    assert_close(0.2, dropped / rx, 0.0, 0.06, "incoming loss fraction");
    let tx_d = st["tx_dropped"].as_f64().unwrap();
    let tx = st["tx_datagrams"].as_f64().unwrap() + st["tx_unsent"].as_f64().unwrap();
    assert_close(0.2, tx_d / (tx + tx_d), 0.0, 0.03, "outgoing loss fraction");
    let ap = &summary["autopilot"];
    assert_eq!(
        ap["guided_timeouts"], 0,
        "a 3 s timeout survives 20 % loss at 10 Hz: {ap}"
    );
}

fn contact(c: &mut Client, hb_msg: &Msg) {
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut got = None;
    while got.is_none() && Instant::now() < deadline {
        c.send(hb_msg);
        got = c.recv_until(Instant::now() + Duration::from_millis(50), |m| {
            matches!(m, Msg::HEARTBEAT(_))
        });
    }
    assert!(got.is_some(), "no contact");
}

fn companion_heartbeat() -> Msg {
    Msg::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..HEARTBEAT_DATA::DEFAULT
    })
}

#[test]
fn frames_corrupted_on_the_link_are_all_caught_and_counted() {
    let dir = scratch("corrupt");
    let comp = free_udp_port();
    let gcs = free_udp_port();
    let mut sitl = spawn(&dir, comp, gcs, "1:corrupt=0.3,seed=5", "20", "100000");
    let mut c = Client::new(comp);
    let hb_msg = companion_heartbeat();
    contact(&mut c, &hb_msg);
    // 300 valid heartbeats; the injector corrupts about 30 % of them on the way in.
    for _ in 0..300 {
        c.send(&hb_msg);
        std::thread::sleep(Duration::from_micros(300));
    }
    std::thread::sleep(Duration::from_millis(200));
    let alive = c.recv_until(Instant::now() + Duration::from_secs(2), |m| {
        matches!(m, Msg::HEARTBEAT(_))
    });
    assert!(alive.is_some(), "vehicle still talking");
    let summary = sitl.stop();
    let input = &summary["input"];
    let st = &summary["links"][1]["stats"];
    let rx = st["rx_datagrams"].as_u64().unwrap();
    let corrupted = st["rx_corrupted"].as_u64().unwrap();
    let ok = input["frames_ok"].as_u64().unwrap();
    let errors = input["bad_crc"].as_u64().unwrap()
        + input["unknown_msg"].as_u64().unwrap()
        + input["undecodable"].as_u64().unwrap();
    assert_close(
        0.3,
        corrupted as f64 / rx as f64,
        0.0,
        0.07,
        "corrupted fraction",
    );
    // Every datagram is one frame: the clean ones decode, no corrupted one gets through.
    assert_eq!(
        ok,
        rx - corrupted,
        "frames_ok {ok}, rx {rx}, corrupted {corrupted}: {input}"
    );
    // Each corrupted frame shows up as a bad CRC, an unknown id, or junk bytes.
    assert!(
        errors <= corrupted && errors > corrupted / 2,
        "{input} vs {corrupted}"
    );
    assert!(
        errors < corrupted || input["junk_bytes"].as_u64().unwrap() == 0 || errors == corrupted
    );
}

#[test]
fn malformed_frames_are_counted_exactly_and_ignored() {
    let dir = scratch("malformed");
    let comp = free_udp_port();
    let gcs = free_udp_port();
    let mut sitl = spawn(&dir, comp, gcs, "1:loss=0", "20", "100000");
    let mut c = Client::new(comp);
    let hb_msg = companion_heartbeat();
    contact(&mut c, &hb_msg);
    let good = mav::encode_v2(mav::header(1, 191, 0), &hb_msg);
    // 7 frames with a flipped header byte (seq, sysid, compid) or payload byte: bad CRC.
    for k in [4usize, 5, 6, 10, 11, 12, 13] {
        let mut b = good.clone();
        b[k] ^= 0x5A;
        c.send_raw(&b);
    }
    // 5 frames with message ids unknown to the dialect.
    for k in 0..5u8 {
        c.send_raw(&mav::frame_v2_from_payload(
            mav::header(1, 191, k),
            0xA0_0000 + u32::from(k),
            7,
            &[1, 2, 3, 4],
        ));
    }
    // 3 datagrams of 18 junk bytes.
    for _ in 0..3 {
        c.send_raw(b"hello, not mavlink");
    }
    // 2 COMMAND_LONGs with a valid CRC but an invalid MAV_CMD number (undecodable).
    for _ in 0..2 {
        let mut payload = vec![0u8; 28];
        payload.extend_from_slice(&0xFFF0u16.to_le_bytes());
        payload.extend_from_slice(&[1, 1, 0]);
        c.send_raw(&mav::frame_v2_from_payload(
            mav::header(1, 191, 9),
            COMMAND_LONG_DATA::ID,
            COMMAND_LONG_DATA::EXTRA_CRC,
            &payload,
        ));
    }
    // 4 SET_ATTITUDE_TARGETs that are not for this mode (the vehicle is in LOITER).
    for _ in 0..4 {
        c.send(&Msg::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
            q: quaternion_from_euler(0.2, 0.0, 0.0),
            target_system: 1,
            target_component: 1,
            ..SET_ATTITUDE_TARGET_DATA::DEFAULT
        }));
    }
    std::thread::sleep(Duration::from_millis(200));
    let alive = c.recv_until(Instant::now() + Duration::from_secs(2), |m| {
        matches!(m, Msg::HEARTBEAT(_))
    });
    assert!(
        alive.is_some(),
        "vehicle still talking after malformed input"
    );
    let summary = sitl.stop();
    let input = &summary["input"];
    assert_eq!(input["bad_crc"], 7, "{input}");
    assert_eq!(input["unknown_msg"], 5, "{input}");
    assert_eq!(input["junk_bytes"], 54, "{input}");
    assert_eq!(input["undecodable"], 2, "{input}");
    assert_eq!(summary["autopilot"]["attitude_targets_not_guided"], 4);
    assert_eq!(summary["autopilot"]["attitude_targets"], 0);
    assert_eq!(summary["mode"], "LOITER");
}

#[test]
fn latency_delays_both_directions_and_duplicates_arrive_twice() {
    let dir = scratch("latency");
    let comp = free_udp_port();
    let gcs = free_udp_port();
    let mut sitl = spawn(
        &dir,
        comp,
        gcs,
        "1:latency_ms=1000,duplicate=1.0,seed=2",
        "10",
        "100000",
    );
    let mut c = Client::new(comp);
    let hb_msg = companion_heartbeat();
    contact(&mut c, &hb_msg);
    // Every datagram arrives twice: consecutive frames with the same sequence number.
    let mut buf = [0u8; 2048];
    let mut seqs = Vec::new();
    let end = Instant::now() + Duration::from_millis(300);
    while Instant::now() < end {
        if let Ok((n, _)) = c.sock.recv_from(&mut buf) {
            if n > 4 && buf[0] == 0xFD {
                seqs.push(buf[4]);
            }
        }
    }
    assert!(seqs.len() > 20);
    let pairs = seqs.windows(2).filter(|w| w[0] == w[1]).count();
    assert!(pairs * 2 >= seqs.len() - 2, "duplicates: {seqs:?}");
    // Round trip: the SYSTEM_TIME produced by a request carries a time about 2 s (1 s each
    // way) after the newest telemetry we had seen when we sent it.
    let mut last_seen_ms = 0u32;
    let t_end = Instant::now() + Duration::from_millis(200);
    while let Some(m) = c.recv_until(t_end, |m| matches!(m, Msg::ATTITUDE(_))) {
        if let Msg::ATTITUDE(a) = m {
            last_seen_ms = a.time_boot_ms;
        }
    }
    assert!(last_seen_ms > 0);
    c.send(&Msg::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 2.0,
        command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
        target_system: 1,
        target_component: 1,
        ..COMMAND_LONG_DATA::DEFAULT
    }));
    // The ACK comes first, then the requested SYSTEM_TIME (sent before the next step's
    // streams).
    let t_end = Instant::now() + Duration::from_secs(3);
    let ack = c.recv_until(t_end, |m| matches!(m, Msg::COMMAND_ACK(_)));
    assert!(ack.is_some(), "no ACK");
    let got = match c.recv_until(t_end, |m| matches!(m, Msg::SYSTEM_TIME(_))) {
        Some(Msg::SYSTEM_TIME(s)) => Some(s.time_boot_ms),
        _ => None,
    };
    let rt_s = f64::from(got.expect("requested SYSTEM_TIME") - last_seen_ms) / 1000.0;
    assert!(
        (1.9..=2.8).contains(&rt_s),
        "round trip {rt_s} s with 1 s latency each way"
    );
    let summary = sitl.stop();
    assert!(summary["links"][1]["stats"]["duplicated"].as_u64().unwrap() > 20);
}
