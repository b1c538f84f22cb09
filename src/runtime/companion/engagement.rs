//! The engagement state machine: one enum holds whether the companion steers and every value
//! that only exists in that state (the tracked phase while engaged, the start of a recovery),
//! and [`Wait`] says what a companion that does not steer is waiting for.

use super::PLANE_MODE_GUIDED;

/// The state while steering the cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// Flight time engaged, s.
    pub since_s: f64,
    /// Phase along the plan (None until the first setpoint after joining or a new plan).
    pub phase_s: Option<f64>,
    /// Flight time of the last phase update, s.
    pub last_phase_flight_s: f64,
    /// Phase carried over to a new plan (scaled by the periods), for the re-join.
    pub join_hint_s: Option<f64>,
    /// A re-join that stepped back across the cycle's end: the next wrap is the one already
    /// counted, not a new cycle.
    pub skip_wrap: bool,
    /// Height the reference is raised above the plan while a join from above descends onto
    /// it, m (0: on the plan; [`super::height::join_offset_m`]).
    pub h_offset_m: f64,
}

impl Tracking {
    /// Engaged at flight time `t_s`, phase from the next setpoint.
    pub fn new(t_s: f64) -> Tracking {
        Tracking {
            since_s: t_s,
            phase_s: None,
            last_phase_flight_s: t_s,
            join_hint_s: None,
            skip_wrap: false,
            h_offset_m: 0.0,
        }
    }
}

/// A recovery after a disengagement in GUIDED: the companion streams the wings-level pull-out
/// and climb until the aircraft is clear of the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    /// Flight time it started, s.
    pub since_s: f64,
}

/// A profile survey flight in GUIDED (descend and climb through the cycle's height band so
/// the wind fit sees a height spread). The companion steers; the height guard and the
/// recovery apply as when engaged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Survey {
    /// Flight time it started, s.
    pub since_s: f64,
    /// Height the survey is heading for, m.
    pub target_h_m: f64,
}

/// What a companion that does not steer waits for.
#[derive(Debug, Clone, PartialEq)]
pub enum Wait {
    /// Nothing decided yet.
    Start,
    /// The autopilot is not in GUIDED (its mode, when known).
    Guided(Option<u32>),
    /// `DS_ENABLE` is 0 (and `--engage` was not given).
    Enable,
    /// No plan yet (a solve may be running).
    Plan,
    /// The plan says dynamic soaring gains nothing here.
    NoGain(String),
    /// A required input is missing or its stream is too slow.
    Input(String),
    /// The wind is outside `DS_WMIN`..`wind_max_mps`.
    Wind(String),
    /// The aircraft or its predicted pull-out is too low, or the airspeed out of range.
    Envelope(String),
    /// Approaching the join point (height or airspeed far from the plan's).
    Join(String),
}

impl std::fmt::Display for Wait {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Wait::Start => write!(f, "starting"),
            Wait::Guided(m) => match m {
                Some(m) => write!(f, "waiting for GUIDED (now {})", super::plane_mode_name(*m)),
                None => write!(f, "waiting for GUIDED (no mode yet)"),
            },
            Wait::Enable => write!(f, "waiting for DS_ENABLE = 1"),
            Wait::Plan => write!(f, "waiting for a plan"),
            Wait::NoGain(why) => write!(f, "DS gains nothing: {why}"),
            Wait::Input(why) => write!(f, "waiting for {why}"),
            Wait::Wind(why) => write!(f, "waiting for wind: {why}"),
            Wait::Envelope(why) => write!(f, "waiting for the envelope: {why}"),
            Wait::Join(why) => write!(f, "approaching the join point: {why}"),
        }
    }
}

/// The companion's engagement.
#[derive(Debug, Clone, PartialEq)]
pub enum Engagement {
    /// No autopilot heartbeat (yet, or lost).
    NoLink,
    /// Link up, not steering; the reason.
    Standby(Wait),
    /// Flying a profile survey.
    Survey(Survey),
    /// Steering the cycle.
    Engaged(Tracking),
    /// Recovering to wings level and a climb after a disengagement in GUIDED.
    Recovering(Recovery),
}

/// The state as `DS_STATE` reports it (NAMED_VALUE_FLOAT).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DsState {
    /// No autopilot heartbeat (yet, or lost).
    NoLink = 0,
    /// Link up, not allowed to steer (not GUIDED or DS disabled) and no plan.
    Idle = 1,
    /// Waiting for a valid plan.
    Planning = 2,
    /// The plan says dynamic soaring gains nothing here.
    NoGain = 3,
    /// Plan ready, waiting for GUIDED, the envelope or the join point.
    Ready = 4,
    /// Streaming setpoints.
    Engaged = 5,
    /// Streaming the recovery after a disengagement in GUIDED.
    Recovering = 6,
    /// Flying a profile survey.
    Survey = 7,
}

impl DsState {
    /// Lower-case name for the console.
    pub fn label(self) -> &'static str {
        match self {
            DsState::NoLink => "no link",
            DsState::Idle => "idle",
            DsState::Planning => "planning",
            DsState::NoGain => "no gain",
            DsState::Ready => "ready",
            DsState::Engaged => "engaged",
            DsState::Recovering => "recovering",
            DsState::Survey => "survey",
        }
    }
}

impl Engagement {
    /// The `DS_STATE` code; `have_plan` tells `Idle` from `Ready` while waiting for the mode.
    pub fn code(&self, have_plan: bool) -> DsState {
        match self {
            Engagement::NoLink => DsState::NoLink,
            Engagement::Standby(w) => match w {
                Wait::NoGain(_) => DsState::NoGain,
                Wait::Plan => DsState::Planning,
                Wait::Start | Wait::Guided(_) | Wait::Enable if !have_plan => DsState::Idle,
                _ => DsState::Ready,
            },
            Engagement::Survey(_) => DsState::Survey,
            Engagement::Engaged(_) => DsState::Engaged,
            Engagement::Recovering(_) => DsState::Recovering,
        }
    }

    /// Steering the cycle?
    pub fn engaged(&self) -> bool {
        matches!(self, Engagement::Engaged(_))
    }

    /// Sending attitude targets of any kind (cycle, survey or recovery)?
    pub fn steering(&self) -> bool {
        matches!(
            self,
            Engagement::Engaged(_) | Engagement::Survey(_) | Engagement::Recovering(_)
        )
    }

    /// A line naming the state and what it waits for, e.g. `ready: waiting for GUIDED (now
    /// LOITER)`.
    pub fn describe(&self, have_plan: bool) -> String {
        let label = self.code(have_plan).label();
        match self {
            Engagement::NoLink => format!("{label}: waiting for an autopilot heartbeat"),
            Engagement::Standby(Wait::NoGain(why)) => format!("{label}: {why}"),
            Engagement::Standby(w) => format!("{label}: {w}"),
            Engagement::Survey(s) => format!("{label}: flying to {:.1} m", s.target_h_m),
            Engagement::Engaged(t) => match t.phase_s {
                Some(p) => format!("{label}: phase {p:.1} s"),
                None => format!("{label}: joining"),
            },
            Engagement::Recovering(_) => format!("{label}: wings level and climb"),
        }
    }
}

/// Why steering may not start or must stop because of the mode or `DS_ENABLE`: `None` when
/// allowed.
pub fn permission(link_up: bool, mode: Option<u32>, enabled: bool) -> Option<Wait> {
    if !link_up {
        Some(Wait::Start)
    } else if mode != Some(PLANE_MODE_GUIDED) {
        Some(Wait::Guided(mode))
    } else if !enabled {
        Some(Wait::Enable)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_console_line_names_the_state_and_what_it_waits_for() {
        let e = Engagement::Standby(Wait::Guided(Some(super::super::PLANE_MODE_LOITER)));
        assert_eq!(e.describe(true), "ready: waiting for GUIDED (now LOITER)");
        assert_eq!(e.describe(false), "idle: waiting for GUIDED (now LOITER)");
        assert_eq!(e.code(true) as u8, 4);
        let n = Engagement::Standby(Wait::NoGain("gain -1.0 W".into()));
        assert_eq!(n.code(true), DsState::NoGain);
        assert!(n.describe(false).starts_with("no gain: "));
        assert_eq!(Engagement::NoLink.code(true), DsState::NoLink);
    }
}
