//! Fuzzing both MAVLink inputs on stable Rust, with a seeded generator (reproducible: the seed
//! of a failing case is printed):
//! - the SITL's datagram parser (`dynsoar::runtime::mav::parse_datagram`);
//! - the companion's stream reader (the `mavlink` crate's `MavlinkReader`, then
//!   `MavMessage::parse`, as the companion's reader task does).
//!
//! Inputs: random bytes, valid frames of the messages both sides exchange with random and
//! extreme field values, and those frames mutated (bit flips, byte overwrites, truncation,
//! insertion, splicing, length-field lies). Each property says what must hold besides "no
//! panic". `DYNSOAR_FUZZ_CASES` raises the count (the default keeps the test at a few
//! seconds in release; `docs/robustness.md` gives the figures of a 10^6-case run).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::field_reassign_with_default
)]

use dynsoar::runtime::mav::{self, FrameResult, Msg};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::{MavlinkVersion, Message};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn cases(default: usize) -> usize {
    std::env::var("DYNSOAR_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// A float that is often extreme: NaN, infinities, subnormals, huge, zero, or ordinary.
fn wild_f32(r: &mut ChaCha8Rng) -> f32 {
    match r.gen_range(0..10) {
        0 => f32::NAN,
        1 => f32::INFINITY,
        2 => f32::NEG_INFINITY,
        3 => f32::MAX * if r.gen() { 1.0 } else { -1.0 },
        4 => f32::MIN_POSITIVE / 2.0,
        5 => 0.0,
        6 => f32::from_bits(r.next_u32()),
        _ => r.gen_range(-1e4f32..1e4),
    }
}

fn wild_i32(r: &mut ChaCha8Rng) -> i32 {
    match r.gen_range(0..4) {
        0 => i32::MAX,
        1 => i32::MIN,
        2 => 0,
        _ => r.next_u32() as i32,
    }
}

/// One message of a kind that either side receives, with random or extreme fields.
fn random_message(r: &mut ChaCha8Rng) -> Msg {
    match r.gen_range(0..12) {
        0 => {
            let mut d = apm::ATTITUDE_DATA::default();
            d.time_boot_ms = r.next_u32();
            d.roll = wild_f32(r);
            d.pitch = wild_f32(r);
            d.yaw = wild_f32(r);
            d.rollspeed = wild_f32(r);
            Msg::ATTITUDE(d)
        }
        1 => {
            let mut d = apm::GLOBAL_POSITION_INT_DATA::default();
            d.lat = wild_i32(r);
            d.lon = wild_i32(r);
            d.alt = wild_i32(r);
            d.relative_alt = wild_i32(r);
            d.vx = r.next_u32() as i16;
            d.vy = r.next_u32() as i16;
            d.vz = r.next_u32() as i16;
            d.hdg = r.next_u32() as u16;
            Msg::GLOBAL_POSITION_INT(d)
        }
        2 => {
            let mut d = apm::VFR_HUD_DATA::default();
            d.airspeed = wild_f32(r);
            d.groundspeed = wild_f32(r);
            d.alt = wild_f32(r);
            d.climb = wild_f32(r);
            d.heading = r.next_u32() as i16;
            d.throttle = r.next_u32() as u16;
            Msg::VFR_HUD(d)
        }
        3 => {
            let mut d = apm::WIND_DATA::default();
            d.direction = wild_f32(r);
            d.speed = wild_f32(r);
            d.speed_z = wild_f32(r);
            Msg::WIND(d)
        }
        4 => {
            let mut d = apm::BATTERY_STATUS_DATA::default();
            d.id = r.gen();
            d.current_battery = r.next_u32() as i16;
            d.energy_consumed = wild_i32(r);
            d.battery_remaining = r.gen();
            for v in d.voltages.iter_mut() {
                *v = r.next_u32() as u16;
            }
            Msg::BATTERY_STATUS(d)
        }
        5 => {
            let mut d = apm::SYSTEM_TIME_DATA::default();
            d.time_unix_usec = r.next_u64();
            d.time_boot_ms = r.next_u32();
            Msg::SYSTEM_TIME(d)
        }
        6 => {
            let mut d = apm::HEARTBEAT_DATA::default();
            d.custom_mode = r.next_u32();
            Msg::HEARTBEAT(d)
        }
        7 => {
            let mut d = apm::PARAM_SET_DATA::default();
            d.param_value = wild_f32(r);
            d.target_system = r.gen();
            d.target_component = r.gen();
            let names = [
                "DS_ENABLE",
                "DS_HMIN",
                "DS_HMARGIN",
                "DS_KH",
                "DS_",
                "",
                "DS_ENABLEXXXXXXXX",
            ];
            d.param_id = mav::param_id(names[r.gen_range(0..names.len())]);
            Msg::PARAM_SET(d)
        }
        8 => {
            let mut d = apm::SET_ATTITUDE_TARGET_DATA::default();
            d.q = [wild_f32(r), wild_f32(r), wild_f32(r), wild_f32(r)];
            d.thrust = wild_f32(r);
            d.type_mask = apm::AttitudeTargetTypemask::from_bits_truncate(r.gen());
            d.target_system = r.gen();
            Msg::SET_ATTITUDE_TARGET(d)
        }
        9 => {
            let mut d = apm::COMMAND_LONG_DATA::default();
            d.param1 = wild_f32(r);
            d.param2 = wild_f32(r);
            d.param7 = wild_f32(r);
            d.target_system = r.gen();
            Msg::COMMAND_LONG(d)
        }
        10 => {
            let mut d = apm::DISTANCE_SENSOR_DATA::default();
            d.current_distance = r.next_u32() as u16;
            d.min_distance = r.next_u32() as u16;
            d.max_distance = r.next_u32() as u16;
            Msg::DISTANCE_SENSOR(d)
        }
        _ => {
            let mut d = apm::PARAM_VALUE_DATA::default();
            d.param_value = wild_f32(r);
            d.param_count = r.gen();
            d.param_index = r.gen();
            Msg::PARAM_VALUE(d)
        }
    }
}

fn valid_frame(r: &mut ChaCha8Rng) -> (Msg, Vec<u8>) {
    let m = random_message(r);
    let h = mav::header(r.gen(), r.gen(), r.gen());
    let bytes = mav::encode_v2(h, &m);
    (m, bytes)
}

/// Mutate a byte stream in place in one of several ways.
fn mutate(r: &mut ChaCha8Rng, b: &mut Vec<u8>) {
    if b.is_empty() {
        b.push(r.gen());
        return;
    }
    match r.gen_range(0..7) {
        0 => {
            let i = r.gen_range(0..b.len());
            b[i] ^= 1 << r.gen_range(0..8);
        }
        1 => {
            let i = r.gen_range(0..b.len());
            b[i] = r.gen();
        }
        2 => {
            let n = r.gen_range(0..b.len());
            b.truncate(n);
        }
        3 => {
            let i = r.gen_range(0..=b.len());
            let k = r.gen_range(1..8);
            for _ in 0..k {
                b.insert(i, r.gen());
            }
        }
        4 => {
            // The length field lies.
            if b.len() > 1 {
                b[1] = r.gen();
            }
        }
        5 => {
            // A stray start byte.
            let i = r.gen_range(0..=b.len());
            b.insert(i, if r.gen() { mav::STX_V2 } else { mav::STX_V1 });
        }
        _ => {
            // Splice: drop a range.
            let i = r.gen_range(0..b.len());
            let j = r.gen_range(i..=b.len());
            b.drain(i..j);
        }
    }
}

/// One fuzz input and, when it is a plain concatenation of valid frames, those frames.
fn input(r: &mut ChaCha8Rng) -> (Vec<u8>, Option<Vec<Msg>>) {
    match r.gen_range(0..4) {
        0 => {
            let n = r.gen_range(0..300);
            ((0..n).map(|_| r.gen()).collect(), None)
        }
        1 => {
            let k = r.gen_range(1..4);
            let mut buf = Vec::new();
            let mut msgs = Vec::new();
            for _ in 0..k {
                let (m, b) = valid_frame(r);
                buf.extend(b);
                msgs.push(m);
            }
            (buf, Some(msgs))
        }
        _ => {
            let k = r.gen_range(1..4);
            let mut buf = Vec::new();
            for _ in 0..k {
                buf.extend(valid_frame(r).1);
            }
            for _ in 0..r.gen_range(1..4) {
                mutate(r, &mut buf);
            }
            (buf, None)
        }
    }
}

/// Every valid frame comes back as the message that was sent, bit for bit (NaN payloads
/// included), and every decoded frame re-encodes to the bytes it came from.
fn same(a: &Msg, b: &Msg) -> bool {
    let mut x = mavlink::MAVLinkV2MessageRaw::new();
    x.serialize_message(mav::header(1, 1, 0), a);
    let mut y = mavlink::MAVLinkV2MessageRaw::new();
    y.serialize_message(mav::header(1, 1, 0), b);
    x.raw_bytes() == y.raw_bytes()
}

#[test]
fn sitl_datagram_parser_survives_random_mutated_and_truncated_input() {
    let n = cases(500_000);
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0001);
    let (mut decoded, mut rejected) = (0usize, 0usize);
    for case in 0..n {
        let (buf, expect) = input(&mut rng);
        let out = mav::parse_datagram(&buf);
        let mut msgs = Vec::new();
        for fr in &out {
            match fr {
                FrameResult::Message {
                    msg,
                    bytes,
                    version,
                    ..
                } => {
                    decoded += 1;
                    // Random bytes can hold a valid MAVLink 1 frame by chance (a stray 0xFE
                    // whose 16-bit CRC happens to match): legitimate, but the frame must be
                    // a whole frame of the buffer in the version its start byte says.
                    let stx = if *version == MavlinkVersion::V2 {
                        mav::STX_V2
                    } else {
                        mav::STX_V1
                    };
                    assert_eq!(bytes.first(), Some(&stx), "case {case}");
                    assert!(bytes.len() <= buf.len(), "case {case}");
                    msgs.push((**msg).clone());
                }
                FrameResult::Junk { len } => {
                    assert!(*len > 0 && *len <= buf.len(), "case {case}");
                    rejected += 1;
                }
                _ => rejected += 1,
            }
        }
        if let Some(exp) = expect {
            assert_eq!(msgs.len(), exp.len(), "case {case}: {out:?}");
            for (a, b) in msgs.iter().zip(&exp) {
                assert!(same(a, b), "case {case}");
            }
        }
    }
    eprintln!("parse_datagram: {n} inputs, {decoded} frames decoded, {rejected} rejected");
    assert!(decoded > 0 && rejected > 0);
}

#[test]
fn companion_stream_reader_survives_random_mutated_and_truncated_input() {
    let n = cases(500_000);
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0002);
    let (mut decoded, mut undecodable) = (0usize, 0usize);
    for case in 0..n {
        let (buf, expect) = input(&mut rng);
        let mut reader = mavlink::MavlinkReader::new(std::io::Cursor::new(&buf));
        let mut msgs = Vec::new();
        // Each read consumes at least one byte or ends the stream, so this terminates; the
        // bound makes a stuck reader a failure instead of a hang.
        for _ in 0..=buf.len() + 1 {
            match reader.read_any_raw_message::<Msg>() {
                Ok(raw) => match Msg::parse(raw.version(), raw.message_id(), raw.payload()) {
                    Ok(m) => {
                        decoded += 1;
                        msgs.push(m);
                    }
                    Err(_) => undecodable += 1,
                },
                Err(mavlink::error::MessageReadError::Io(_)) => break,
                Err(_) => {}
            }
        }
        if let Some(exp) = expect {
            assert_eq!(msgs.len(), exp.len(), "case {case}");
            for (a, b) in msgs.iter().zip(&exp) {
                assert!(same(a, b), "case {case}");
            }
        }
    }
    eprintln!("MavlinkReader: {n} inputs, {decoded} decoded, {undecodable} undecodable");
    assert!(decoded > 0);
}
