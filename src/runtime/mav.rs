//! Shared MAVLink helpers (dialect `ardupilotmega`, MAVLink 2 on the wire), used by the SITL
//! plant and the companion.
//!
//! - Raw frames to and from bytes: [`encode_v2`], [`encode_v2_extended`] (a message with
//!   extension fields the crate is built without, e.g. `BATTERY_STATUS.charge_state`) and
//!   [`parse_datagram`], which splits a UDP datagram into frames and classifies each one
//!   (decoded, bad CRC, unknown message id, undecodable payload, junk bytes) so a caller can
//!   count malformed input instead of dropping it silently.
//! - Small builders: [`statustext`], [`command_ack`], [`param_value`], and the
//!   `param_id` <-> string conversions.
//! - [`PlaneMode`]: ArduPlane's custom mode numbers (`ardupilotmega.xml` `PLANE_MODE`).
//! - Attitude quaternions <-> Euler angles (MAVLink's `q = [w, x, y, z]`, body FRD to NED,
//!   ZYX roll/pitch/yaw).
//! - [`wind_ned_from_wind_msg`]: the `WIND` (#168) FROM convention as a NED vector.
//!
//! The wire conventions, with their sources: `docs/mavlink.md`.

use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavParamType, MavResult, MavSeverity, COMMAND_ACK_DATA, PARAM_VALUE_DATA,
    STATUSTEXT_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, Message, MessageData};

/// The dialect's message enum.
pub type Msg = MavMessage;

/// MAVLink 1 start byte.
pub const STX_V1: u8 = 0xFE;
/// MAVLink 2 start byte.
pub const STX_V2: u8 = 0xFD;
/// MAVLink 2 incompatibility flag: the frame carries a 13-byte signature.
pub const IFLAG_SIGNED: u8 = 0x01;
/// Length of a MAVLink 2 signature, bytes.
pub const SIGNATURE_LEN: usize = 13;

/// ArduPilot's default vehicle system id.
pub const VEHICLE_SYSID: u8 = 1;
/// The autopilot's component id (`MAV_COMP_ID_AUTOPILOT1`).
pub const AUTOPILOT_COMPID: u8 = 1;
/// A companion computer's component id (`MAV_COMP_ID_ONBOARD_COMPUTER`).
pub const COMPANION_COMPID: u8 = 191;

/// A header with explicit ids (the crate's `MavHeader::default()` is 255/0).
pub fn header(system_id: u8, component_id: u8, sequence: u8) -> MavHeader {
    MavHeader {
        system_id: u32::from(system_id),
        component_id,
        sequence,
    }
}

/// Encode one message as a MAVLink 2 frame (unsigned).
pub fn encode_v2(header: MavHeader, msg: &Msg) -> Vec<u8> {
    let mut raw = mavlink::MAVLinkV2MessageRaw::new();
    raw.serialize_message(header, msg);
    raw.raw_bytes().to_vec()
}

/// Build a MAVLink 2 frame from a message id, its CRC_EXTRA and a payload (trailing zeros are
/// truncated as MAVLink 2 requires).
pub fn frame_v2_from_payload(
    header: MavHeader,
    msg_id: u32,
    extra_crc: u8,
    payload: &[u8],
) -> Vec<u8> {
    let mut len = payload.len().min(255);
    while len > 1 && payload[len - 1] == 0 {
        len -= 1;
    }
    let id = msg_id.to_le_bytes();
    let mut out = Vec::with_capacity(12 + len);
    out.extend_from_slice(&[
        STX_V2,
        len as u8,
        0,
        0,
        header.sequence,
        header.system_id as u8,
        header.component_id,
        id[0],
        id[1],
        id[2],
    ]);
    out.extend_from_slice(&payload[..len]);
    let crc = mavlink::calculate_crc(&out[1..], extra_crc);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// Encode a message whose dialect definition has extension fields that this build of the
/// crate does not carry: the base payload of `data` followed by the raw little-endian bytes
/// `ext` of the extension fields in XML order.
pub fn encode_v2_extended<D: MessageData>(header: MavHeader, data: &D, ext: &[u8]) -> Vec<u8> {
    let mut payload = [0u8; 255];
    let _ = data.ser(MavlinkVersion::V2, &mut payload);
    let base = D::ENCODED_LEN.min(255);
    let end = (base + ext.len()).min(255);
    payload[base..end].copy_from_slice(&ext[..end - base]);
    frame_v2_from_payload(header, D::ID, D::EXTRA_CRC, &payload[..end])
}

/// The `BATTERY_STATUS` extension bytes after the base fields: `time_remaining` (s, 0 =
/// unknown), `charge_state` (`MAV_BATTERY_CHARGE_STATE`), `voltages_ext` (4 x 0), `mode` (0),
/// `fault_bitmask` (0).
pub fn battery_status_extension(time_remaining_s: i32, charge_state: u8) -> [u8; 18] {
    let mut e = [0u8; 18];
    e[0..4].copy_from_slice(&time_remaining_s.to_le_bytes());
    e[4] = charge_state;
    e
}

/// `MAV_BATTERY_CHARGE_STATE` values (common.xml).
pub mod charge_state {
    /// Normal use.
    pub const OK: u8 = 1;
    /// Low.
    pub const LOW: u8 = 2;
    /// Critical.
    pub const CRITICAL: u8 = 3;
    /// Emergency.
    pub const EMERGENCY: u8 = 4;
    /// Failed.
    pub const FAILED: u8 = 5;
    /// Charging.
    pub const CHARGING: u8 = 7;
}

/// What one candidate frame of a datagram turned out to be.
#[derive(Debug, Clone)]
pub enum FrameResult {
    /// A frame with a valid CRC that decoded into a message.
    Message {
        /// Sender and sequence.
        header: MavHeader,
        /// The message.
        msg: Box<Msg>,
        /// Protocol version of the frame.
        version: MavlinkVersion,
        /// The raw frame bytes (for forwarding and logging).
        bytes: Vec<u8>,
    },
    /// A known message id whose checksum does not match.
    BadCrc {
        /// Message id.
        msg_id: u32,
    },
    /// A message id not in the dialect (its CRC cannot be checked).
    UnknownMessage {
        /// Message id.
        msg_id: u32,
    },
    /// Valid CRC but the payload does not decode (e.g. an invalid enum value).
    Undecodable {
        /// Message id.
        msg_id: u32,
        /// The parser's message.
        reason: String,
    },
    /// Bytes that are not the start of a frame, or a truncated frame.
    Junk {
        /// Number of bytes skipped.
        len: usize,
    },
}

/// Split a datagram (or any byte buffer) into MAVLink 1/2 frames and classify each one.
/// A frame with a bad CRC or unknown id is skipped whole (by its length field); bytes that
/// do not start a frame are reported as one [`FrameResult::Junk`] run.
pub fn parse_datagram(buf: &[u8]) -> Vec<FrameResult> {
    let mut out = Vec::new();
    let mut i = 0usize;
    let mut junk = 0usize;
    while i < buf.len() {
        let stx = buf[i];
        let (hdr_len, version) = match stx {
            STX_V2 => (10usize, MavlinkVersion::V2),
            STX_V1 => (6usize, MavlinkVersion::V1),
            _ => {
                junk += 1;
                i += 1;
                continue;
            }
        };
        if i + hdr_len > buf.len() {
            junk += buf.len() - i;
            break;
        }
        let len = buf[i + 1] as usize;
        let (msg_id, sig_len) = match version {
            MavlinkVersion::V2 => {
                let flags = buf[i + 2];
                let id = u32::from_le_bytes([buf[i + 7], buf[i + 8], buf[i + 9], 0]);
                (
                    id,
                    if flags & IFLAG_SIGNED != 0 {
                        SIGNATURE_LEN
                    } else {
                        0
                    },
                )
            }
            MavlinkVersion::V1 => (u32::from(buf[i + 5]), 0),
        };
        let end = i + hdr_len + len + 2 + sig_len;
        if end > buf.len() {
            junk += buf.len() - i;
            break;
        }
        if junk > 0 {
            out.push(FrameResult::Junk { len: junk });
            junk = 0;
        }
        let frame = &buf[i..end];
        i = end;
        if Msg::default_message_from_id(msg_id).is_none() {
            out.push(FrameResult::UnknownMessage { msg_id });
            continue;
        }
        let crc_end = hdr_len + len;
        let crc = u16::from_le_bytes([frame[crc_end], frame[crc_end + 1]]);
        if mavlink::calculate_crc(&frame[1..crc_end], Msg::extra_crc(msg_id)) != crc {
            out.push(FrameResult::BadCrc { msg_id });
            continue;
        }
        let (seq, sys, comp) = match version {
            MavlinkVersion::V2 => (frame[4], frame[5], frame[6]),
            MavlinkVersion::V1 => (frame[2], frame[3], frame[4]),
        };
        match Msg::parse(version, msg_id, &frame[hdr_len..crc_end]) {
            Ok(msg) => out.push(FrameResult::Message {
                header: header(sys, comp, seq),
                msg: Box::new(msg),
                version,
                bytes: frame.to_vec(),
            }),
            Err(e) => out.push(FrameResult::Undecodable {
                msg_id,
                reason: e.to_string(),
            }),
        }
    }
    if junk > 0 {
        out.push(FrameResult::Junk { len: junk });
    }
    out
}

/// A `param_id` (char[16], NUL-padded) as a string (lossy, stops at the first NUL).
pub fn param_id_to_string(id: &[u8; 16]) -> String {
    let end = id.iter().position(|&b| b == 0).unwrap_or(16);
    String::from_utf8_lossy(&id[..end]).into_owned()
}

/// A string as a `param_id` (truncated to 16 bytes).
pub fn param_id(name: &str) -> mavlink::types::CharArray<16> {
    name.into()
}

/// A `char[N]` field (e.g. `NAMED_VALUE_FLOAT.name`) as a string.
pub fn chars_to_string<const N: usize>(c: &mavlink::types::CharArray<N>) -> String {
    let raw: &[u8; N] = c;
    let end = raw.iter().position(|&b| b == 0).unwrap_or(N);
    String::from_utf8_lossy(&raw[..end]).into_owned()
}

/// A `STATUSTEXT` (text truncated to 50 bytes).
pub fn statustext(severity: MavSeverity, text: &str) -> Msg {
    Msg::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: text.into(),
    })
}

/// A `COMMAND_ACK` for `command` with `result`.
pub fn command_ack(command: MavCmd, result: MavResult) -> Msg {
    Msg::COMMAND_ACK(COMMAND_ACK_DATA { command, result })
}

/// A `COMMAND_ACK` frame for a raw command number (ArduPilot acknowledges the legacy
/// `SET_MODE` message with `command = 11`, which is not a `MAV_CMD` value).
pub fn command_ack_frame(header: MavHeader, command: u16, result: MavResult) -> Vec<u8> {
    let c = command.to_le_bytes();
    frame_v2_from_payload(
        header,
        COMMAND_ACK_DATA::ID,
        COMMAND_ACK_DATA::EXTRA_CRC,
        &[c[0], c[1], result as u8],
    )
}

/// A `PARAM_VALUE` of a float parameter.
pub fn param_value(name: &str, value: f32, index: u16, count: u16) -> Msg {
    Msg::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: value,
        param_count: count,
        param_index: index,
        param_id: param_id(name),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

/// ArduPlane flight modes (`custom_mode` numbers of `PLANE_MODE`, ardupilotmega.xml).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlaneMode {
    /// 0.
    Manual,
    /// 1.
    Circle,
    /// 2.
    Stabilize,
    /// 5.
    Fbwa,
    /// 6.
    Fbwb,
    /// 7.
    Cruise,
    /// 10.
    Auto,
    /// 11.
    Rtl,
    /// 12.
    Loiter,
    /// 15.
    Guided,
}

impl PlaneMode {
    /// Every mode this enum knows.
    pub const ALL: [PlaneMode; 10] = [
        PlaneMode::Manual,
        PlaneMode::Circle,
        PlaneMode::Stabilize,
        PlaneMode::Fbwa,
        PlaneMode::Fbwb,
        PlaneMode::Cruise,
        PlaneMode::Auto,
        PlaneMode::Rtl,
        PlaneMode::Loiter,
        PlaneMode::Guided,
    ];

    /// The `custom_mode` number.
    pub fn number(self) -> u32 {
        match self {
            PlaneMode::Manual => 0,
            PlaneMode::Circle => 1,
            PlaneMode::Stabilize => 2,
            PlaneMode::Fbwa => 5,
            PlaneMode::Fbwb => 6,
            PlaneMode::Cruise => 7,
            PlaneMode::Auto => 10,
            PlaneMode::Rtl => 11,
            PlaneMode::Loiter => 12,
            PlaneMode::Guided => 15,
        }
    }

    /// From a `custom_mode` number.
    pub fn from_number(n: u32) -> Option<PlaneMode> {
        PlaneMode::ALL.into_iter().find(|m| m.number() == n)
    }

    /// ArduPilot's name (as pymavlink's `mode_mapping_apm` spells it).
    pub fn name(self) -> &'static str {
        match self {
            PlaneMode::Manual => "MANUAL",
            PlaneMode::Circle => "CIRCLE",
            PlaneMode::Stabilize => "STABILIZE",
            PlaneMode::Fbwa => "FBWA",
            PlaneMode::Fbwb => "FBWB",
            PlaneMode::Cruise => "CRUISE",
            PlaneMode::Auto => "AUTO",
            PlaneMode::Rtl => "RTL",
            PlaneMode::Loiter => "LOITER",
            PlaneMode::Guided => "GUIDED",
        }
    }

    /// From a name (case-insensitive).
    pub fn from_name(s: &str) -> Option<PlaneMode> {
        PlaneMode::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s))
    }
}

/// Roll, pitch, yaw (rad, ZYX, body FRD relative to NED) from a MAVLink quaternion
/// `[w, x, y, z]`. `None` if a component is not finite or the norm is far from 1
/// (outside 0.9..1.1); a norm close to 1 is normalised first.
pub fn euler_from_quaternion(q: [f32; 4]) -> Option<(f64, f64, f64)> {
    let [w, x, y, z] = q.map(f64::from);
    if ![w, x, y, z].iter().all(|c| c.is_finite()) {
        return None;
    }
    let n = (w * w + x * x + y * y + z * z).sqrt();
    if !(0.9..=1.1).contains(&n) {
        return None;
    }
    let (w, x, y, z) = (w / n, x / n, y / n, z / n);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    Some((roll, pitch, yaw))
}

/// MAVLink quaternion `[w, x, y, z]` from roll, pitch, yaw (rad, ZYX).
pub fn quaternion_from_euler(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> [f32; 4] {
    let (sr, cr) = (0.5 * roll_rad).sin_cos();
    let (sp, cp) = (0.5 * pitch_rad).sin_cos();
    let (sy, cy) = (0.5 * yaw_rad).sin_cos();
    [
        (cr * cp * cy + sr * sp * sy) as f32,
        (sr * cp * cy - cr * sp * sy) as f32,
        (cr * sp * cy + sr * cp * sy) as f32,
        (cr * cp * sy - sr * sp * cy) as f32,
    ]
}

/// `WIND` (#168) `direction` (deg the wind comes FROM) and `speed` (m/s) as the horizontal
/// NED velocity of the air `[north, east]`, m/s: `w_N = -speed cos(dir)`, `w_E = -speed sin(dir)`.
pub fn wind_ned_from_wind_msg(direction_deg: f64, speed_mps: f64) -> [f64; 2] {
    let (s, c) = direction_deg.to_radians().sin_cos();
    [-speed_mps * c, -speed_mps * s]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;
    use mavlink::dialects::ardupilotmega::{BATTERY_STATUS_DATA, HEARTBEAT_DATA};

    #[test]
    fn encode_then_parse_round_trip_and_crc_detects_corruption() {
        let msg = Msg::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 15,
            ..HEARTBEAT_DATA::DEFAULT
        });
        let mut bytes = encode_v2(header(1, 1, 7), &msg);
        let mut two = bytes.clone();
        two.extend_from_slice(&bytes);
        let r = parse_datagram(&two);
        assert_eq!(r.len(), 2);
        match &r[0] {
            FrameResult::Message { header, msg, .. } => {
                assert_eq!(header.sequence, 7);
                match msg.as_ref() {
                    Msg::HEARTBEAT(h) => assert_eq!(h.custom_mode, 15),
                    _ => panic!("wrong message"),
                }
            }
            other => panic!("{other:?}"),
        }
        let n = bytes.len();
        bytes[n - 3] ^= 0x55;
        assert!(matches!(
            parse_datagram(&bytes)[0],
            FrameResult::BadCrc { msg_id: 0 }
        ));
        // Unknown id 0xABCDE.
        let f = frame_v2_from_payload(header(1, 1, 0), 0xABCDE, 0, &[1, 2, 3]);
        assert!(matches!(
            parse_datagram(&f)[0],
            FrameResult::UnknownMessage { msg_id: 0xABCDE }
        ));
        assert!(matches!(
            parse_datagram(&[1, 2, 3])[0],
            FrameResult::Junk { len: 3 }
        ));
    }

    #[test]
    fn mavlink1_frames_are_accepted() {
        // pymavlink sends MAVLink 1 until it has seen a MAVLink 2 frame.
        let msg = Msg::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 5,
            ..HEARTBEAT_DATA::DEFAULT
        });
        let mut v1 = Vec::new();
        mavlink::write_v1_msg(&mut v1, header(255, 190, 3), &msg).unwrap();
        assert_eq!(v1[0], STX_V1);
        match &parse_datagram(&v1)[0] {
            FrameResult::Message {
                header, version, ..
            } => {
                assert_eq!(*version, MavlinkVersion::V1);
                assert_eq!((header.system_id, header.component_id), (255, 190));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn extended_battery_status_still_decodes_base_fields() {
        let b = BATTERY_STATUS_DATA {
            current_battery: -250,
            id: 1,
            battery_remaining: 80,
            ..BATTERY_STATUS_DATA::DEFAULT
        };
        let f = encode_v2_extended(
            header(1, 1, 0),
            &b,
            &battery_status_extension(0, charge_state::CHARGING),
        );
        match &parse_datagram(&f)[0] {
            FrameResult::Message { msg, .. } => match msg.as_ref() {
                Msg::BATTERY_STATUS(d) => {
                    assert_eq!(d.current_battery, -250);
                    assert_eq!(d.battery_remaining, 80);
                }
                _ => panic!("wrong message"),
            },
            other => panic!("{other:?}"),
        }
        // The charge state byte sits right after the 36 base bytes and time_remaining.
        assert_eq!(f[10 + 36 + 4], charge_state::CHARGING);
    }

    #[test]
    fn quaternion_euler_round_trip_and_rejects_bad_input() {
        for &(r, p, y) in &[(0.3, -0.2, 1.0), (-1.0, 0.5, -2.5), (0.0, 0.0, 0.0)] {
            let q = quaternion_from_euler(r, p, y);
            let (r2, p2, y2) = euler_from_quaternion(q).unwrap();
            assert!((r - r2).abs() < 1e-6 && (p - p2).abs() < 1e-6 && (y - y2).abs() < 1e-6);
        }
        assert!(euler_from_quaternion([f32::NAN, 0.0, 0.0, 0.0]).is_none());
        assert!(euler_from_quaternion([0.0, 0.0, 0.0, 0.0]).is_none());
    }

    #[test]
    fn modes_and_wind_convention() {
        assert_eq!(PlaneMode::Guided.number(), 15);
        assert_eq!(PlaneMode::from_number(12), Some(PlaneMode::Loiter));
        assert_eq!(PlaneMode::from_name("rtl"), Some(PlaneMode::Rtl));
        // Wind FROM the north blows toward the south: negative north component.
        let w = wind_ned_from_wind_msg(0.0, 5.0);
        assert!((w[0] + 5.0).abs() < 1e-12 && w[1].abs() < 1e-12);
        assert_eq!(
            param_id_to_string(&param_id("SIM_WIND_SPD")),
            "SIM_WIND_SPD"
        );
    }
}
