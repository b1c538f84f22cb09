//! The companion on a virtual clock, stepped in lock-step with a simulator in one thread.
//!
//! A flight at speed-up is only as good as the companion's worst stall times the speed-up
//! (a 165 ms stall at 10x is 1.65 s of flight without a setpoint). In lock-step there is no
//! such stall: the simulator advances the clock, and [`Lockstep::advance`] then does
//! everything the tokio shell would have done by that flight time, on the same core:
//! - the MAVLink frames received on a UDP socket (the simulator's endpoint on loopback) are
//!   parsed with [`crate::runtime::mav::parse_datagram`], logged to the rotating tlog with
//!   their flight-time stamp, and handed to the core;
//! - the core is ticked every [`TICK`] of flight time, as the shell ticks it every 5 ms of
//!   wall time;
//! - a plan request is solved at once, and its outcome handed to the core only after the
//!   solve's measured wall time (times [`Lockstep::latency_scale`]) of flight: a plan arrives
//!   as late as it would in real time on this machine, whatever the speed of the clock;
//! - what the core queued is serialised as MAVLink 2, logged, and sent.
//!
//! The virtual clock is an [`Instant`] base plus the flight time, so the core's rules run
//! unchanged (its time is always passed in). Solver deadlines are wall-clock deadlines: a
//! request's deadline is re-based onto the real clock before solving.

use super::core::Companion;
use super::planner::{self, PlanOutcome, PlanRequest};
use super::{Options, Summary};
use crate::runtime::mav::{parse_datagram, FrameResult};
use crate::runtime::tlog::{now_unix_us, RotatingTlog, Rotation};
use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// Tick interval of the core, flight time (the shell ticks every 5 ms of wall time).
pub const TICK: Duration = Duration::from_millis(5);

/// Planner statistics of a lock-step flight.
#[derive(Debug, Clone, Copy, Default)]
pub struct SolveStats {
    /// Solves run.
    pub solves: u64,
    /// Wall time spent solving, s.
    pub wall_s: f64,
    /// Longest solve, wall s.
    pub max_wall_s: f64,
}

/// The companion core driven on a virtual clock (see the module doc).
pub struct Lockstep {
    core: Companion,
    socket: UdpSocket,
    peer: SocketAddr,
    tlog: Option<RotatingTlog>,
    /// The virtual clock at flight time 0.
    base: Instant,
    /// Unix time (us) stamped on the tlog at flight time 0.
    epoch_us: u64,
    last_rx: Option<Instant>,
    next_tick: Instant,
    pending: VecDeque<(Instant, PlanOutcome)>,
    /// Flight seconds of delay per wall second of solving.
    pub latency_scale: f64,
    /// Planner statistics.
    pub solves: SolveStats,
    /// Datagrams that could not be sent.
    pub send_errors: u64,
}

impl Lockstep {
    /// A core from `opts` (its `connect` string is not used), talking to the simulator's
    /// UDP endpoint at `peer`, with the tlog of `opts.tlog_dir` rotated by the config's
    /// `[tlog]` settings. Returns the parameter file's warnings too.
    pub fn new(opts: Options, peer: SocketAddr) -> anyhow::Result<(Lockstep, Vec<String>)> {
        use anyhow::Context;
        let bind: SocketAddr = if peer.is_ipv4() {
            ([127, 0, 0, 1], 0).into()
        } else {
            ([0u16, 0, 0, 0, 0, 0, 0, 1], 0).into()
        };
        let socket = UdpSocket::bind(bind).with_context(|| format!("binding {bind}"))?;
        socket
            .set_nonblocking(true)
            .context("setting the socket non-blocking")?;
        let tlog = match &opts.tlog_dir {
            Some(dir) => {
                let t = &opts.config.tlog;
                let rotation = Rotation::from_mb(t.max_file_mb, t.keep_files as usize)
                    .map_err(anyhow::Error::msg)?;
                Some(
                    RotatingTlog::create(dir, "companion", rotation)
                        .with_context(|| format!("cannot create a tlog in {}", dir.display()))?,
                )
            }
            None => None,
        };
        let base = Instant::now();
        let (core, warns) = Companion::new(opts, base);
        Ok((
            Lockstep {
                core,
                socket,
                peer,
                tlog,
                base,
                epoch_us: now_unix_us(),
                last_rx: None,
                next_tick: base,
                pending: VecDeque::new(),
                latency_scale: 1.0,
                solves: SolveStats::default(),
                send_errors: 0,
            },
            warns,
        ))
    }

    /// The virtual clock at flight time `t_s` (negative or non-finite times clamp to 0).
    pub fn clock(&self, t_s: f64) -> Instant {
        let t = if t_s.is_finite() { t_s.max(0.0) } else { 0.0 };
        self.base + Duration::from_secs_f64(t)
    }

    /// The core (read-only: state, snapshot, engagement).
    pub fn core(&self) -> &Companion {
        &self.core
    }

    /// Steering the cycle?
    pub fn engaged(&self) -> bool {
        self.core.engaged()
    }

    /// Has the session's flight-time limit been reached?
    pub fn done(&self, t_s: f64) -> bool {
        self.core.flight_done(self.clock(t_s))
    }

    /// The tlog being written.
    pub fn tlog_path(&self) -> Option<&std::path::Path> {
        self.tlog.as_ref().map(|w| w.path())
    }

    /// tlog files started so far (1 + rotations).
    pub fn tlog_files_started(&self) -> Option<u64> {
        self.tlog.as_ref().map(|w| w.files_started())
    }

    fn stamp_us(&self, now: Instant) -> u64 {
        self.epoch_us
            .saturating_add(now.saturating_duration_since(self.base).as_micros() as u64)
    }

    /// Everything the shell would have done by flight time `t_s`: receive, deliver due
    /// plans, tick, solve, send.
    pub fn advance(&mut self, t_s: f64) {
        let now = self.clock(t_s);
        self.receive(now);
        while self.pending.front().is_some_and(|(due, _)| *due <= now) {
            if let Some((_, out)) = self.pending.pop_front() {
                self.core.on_plan(out, now);
            }
        }
        while self.next_tick <= now {
            let tick_at = self.next_tick;
            self.next_tick += TICK;
            if let Some(req) = self.core.on_tick(tick_at, self.last_rx) {
                self.solve(req, tick_at);
            }
        }
        self.send_outbox(now);
    }

    fn receive(&mut self, now: Instant) {
        let mut buf = [0u8; 2048];
        loop {
            match self.socket.recv_from(&mut buf) {
                Ok((n, _)) => {
                    self.last_rx = Some(now);
                    let stamp = self.stamp_us(now);
                    for f in parse_datagram(&buf[..n]) {
                        if let FrameResult::Message {
                            header, msg, bytes, ..
                        } = f
                        {
                            if let Some(w) = self.tlog.as_mut() {
                                let _ = w.write_frame(stamp, &bytes);
                            }
                            self.core.on_message(&header, &msg, now);
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // ICMP port unreachable and similar: nothing to read now.
                Err(_) => break,
            }
        }
    }

    fn solve(&mut self, mut req: PlanRequest, now: Instant) {
        let budget = req.deadline.saturating_duration_since(now);
        let t0 = Instant::now();
        req.deadline = t0 + budget;
        let out = planner::solve(req);
        let wall = t0.elapsed();
        self.solves.solves += 1;
        self.solves.wall_s += wall.as_secs_f64();
        self.solves.max_wall_s = self.solves.max_wall_s.max(wall.as_secs_f64());
        let scale = if self.latency_scale.is_finite() {
            self.latency_scale.max(0.0)
        } else {
            1.0
        };
        let due = now + wall.mul_f64(scale);
        // Outcomes are handed over in the order their solves finished.
        let due = self.pending.back().map_or(due, |(d, _)| due.max(*d));
        self.pending.push_back((due, out));
    }

    fn send_outbox(&mut self, now: Instant) {
        let header = self.core.header();
        let stamp = self.stamp_us(now);
        for msg in self.core.take_outbox() {
            let mut raw = mavlink::MAVLinkV2MessageRaw::new();
            raw.serialize_message(header, &msg);
            let bytes = raw.raw_bytes();
            if let Some(w) = self.tlog.as_mut() {
                let _ = w.write_frame(stamp, bytes);
            }
            if self.socket.send_to(bytes, self.peer).is_err() {
                self.send_errors += 1;
            }
        }
    }

    /// End the session at flight time `t_s`: leave a wings-level climb when engaged (as the
    /// shell does), flush the tlog, and return the summary.
    pub fn finish(mut self, t_s: f64) -> Summary {
        let now = self.clock(t_s);
        if self.core.engaged() {
            let t = self.core.flight_now(now);
            self.core.disengage("companion stopping", t);
            self.core.step_recovery(now);
            self.send_outbox(now);
        }
        let path = self.tlog.as_ref().map(|w| w.path().to_path_buf());
        if let Some(w) = self.tlog.as_mut() {
            let _ = w.flush();
        }
        let mut s = self.core.finish(now);
        s.tlog = path;
        s
    }
}
