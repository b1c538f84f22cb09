//! Outgoing messages: attitude setpoints, STATUSTEXT, NAMED_VALUE_FLOAT telemetry, the
//! heartbeat, message-rate and parameter requests. Pure builders; the core queues them.

use mavlink::dialects::ardupilotmega as apm;

/// Target of messages to the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    /// System id.
    pub system: u8,
    /// Component id.
    pub component: u8,
}

/// SET_ATTITUDE_TARGET with a quaternion and thrust (body rates ignored).
pub fn attitude_target(
    t: Target,
    time_boot_ms: u32,
    roll_rad: f64,
    pitch_rad: f64,
    thrust: f64,
    yaw_rad: f64,
) -> apm::MavMessage {
    let q = super::tracker::quaternion(roll_rad, pitch_rad, yaw_rad);
    apm::MavMessage::SET_ATTITUDE_TARGET(apm::SET_ATTITUDE_TARGET_DATA {
        time_boot_ms,
        q,
        body_roll_rate: 0.0,
        body_pitch_rate: 0.0,
        body_yaw_rate: 0.0,
        thrust: thrust as f32,
        target_system: t.system,
        target_component: t.component,
        type_mask: apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            | apm::AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
    })
}

/// STATUSTEXT: ASCII, at most 50 characters.
pub fn statustext(severity: apm::MavSeverity, text: &str) -> apm::MavMessage {
    let mut t: String = text.chars().filter(|c| c.is_ascii()).collect();
    t.truncate(50);
    apm::MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
        severity,
        text: t.as_str().into(),
    })
}

/// NAMED_VALUE_FLOAT.
pub fn named_value(time_boot_ms: u32, name: &str, value: f64) -> apm::MavMessage {
    apm::MavMessage::NAMED_VALUE_FLOAT(apm::NAMED_VALUE_FLOAT_DATA {
        time_boot_ms,
        value: value as f32,
        name: name.into(),
    })
}

/// Our heartbeat (an onboard controller).
pub fn heartbeat() -> apm::MavMessage {
    apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: apm::MavModeFlag::empty(),
        system_status: apm::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// MAV_CMD_SET_MESSAGE_INTERVAL for message `id` at `hz`.
pub fn message_interval(t: Target, id: u32, hz: f64) -> apm::MavMessage {
    apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        param1: id as f32,
        param2: (1e6 / hz) as f32,
        command: apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system: t.system,
        target_component: t.component,
        ..apm::COMMAND_LONG_DATA::DEFAULT
    })
}

/// PARAM_REQUEST_READ of an autopilot parameter by name.
pub fn param_request_read(t: Target, name: &str) -> apm::MavMessage {
    apm::MavMessage::PARAM_REQUEST_READ(apm::PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: t.system,
        target_component: t.component,
        param_id: name.into(),
    })
}

/// PARAM_VALUE of one of our parameters.
pub fn param_value(name: &str, value: f64, index: usize, count: usize) -> apm::MavMessage {
    apm::MavMessage::PARAM_VALUE(apm::PARAM_VALUE_DATA {
        param_value: value as f32,
        param_count: count as u16,
        param_index: index as u16,
        param_id: name.into(),
        param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

/// MAV_CMD_DO_REPOSITION: the guided loiter at `lat, lon`, `h_m` above home, `radius_m`,
/// counter-clockwise when `ccw`.
pub fn reposition(
    t: Target,
    lat_deg: f64,
    lon_deg: f64,
    h_m: f64,
    radius_m: f64,
    ccw: bool,
) -> apm::MavMessage {
    apm::MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
        param1: -1.0,
        param2: 0.0,
        param3: radius_m as f32,
        param4: if ccw { 1.0 } else { 0.0 },
        x: (lat_deg * 1e7) as i32,
        y: (lon_deg * 1e7) as i32,
        z: h_m as f32,
        command: apm::MavCmd::MAV_CMD_DO_REPOSITION,
        target_system: t.system,
        target_component: t.component,
        frame: apm::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        current: 0,
        autocontinue: 0,
    })
}
