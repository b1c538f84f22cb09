//! The tokio shell: opens the link and the tlog, runs the reader task, feeds the core with
//! messages, ticks and plan outcomes (each with the wall time), runs solves on blocking
//! workers, and sends what the core queued.

use super::core::{Check, Companion};
use super::limits::Envelope;
use super::planner::{self, PlanOutcome};
use super::{Options, Snapshot, Summary};
use mavlink::dialects::ardupilotmega as apm;
use mavlink::{AsyncMavConnection, MAVLinkMessageRaw, MavHeader, Message};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A decoded incoming frame.
struct Incoming {
    header: MavHeader,
    msg: apm::MavMessage,
    raw: Vec<u8>,
}

fn raw_bytes(raw: &MAVLinkMessageRaw) -> Vec<u8> {
    match raw {
        MAVLinkMessageRaw::V1(m) => m.raw_bytes().to_vec(),
        MAVLinkMessageRaw::V2(m) => m.raw_bytes().to_vec(),
    }
}

/// Send (and log) everything the core queued.
async fn send_outbox(
    core: &mut Companion,
    conn: &Conn,
    tlog: &mut Option<(crate::runtime::tlog::RotatingTlog, PathBuf)>,
) {
    let header = core.header();
    for msg in core.take_outbox() {
        if let Some((w, _)) = tlog.as_mut() {
            let mut raw = mavlink::MAVLinkV2MessageRaw::new();
            raw.serialize_message(header, &msg);
            let _ = w.write_frame_now(raw.raw_bytes());
        }
        if let Err(e) = conn.send(&header, &msg).await {
            tracing::debug!("send {}: {e}", msg.message_name());
        }
    }
}

type Conn =
    mavlink::AsyncDialectConnection<mavlink::static_dialect::StaticDialect<apm::MavMessage>>;

/// Open the link (with signing when configured).
async fn connect(opts: &Options) -> anyhow::Result<Arc<Conn>> {
    use anyhow::Context;
    let mut conn = mavlink::connect_async::<apm::MavMessage>(&opts.connect)
        .await
        .with_context(|| format!("cannot open MAVLink connection `{}`", opts.connect))?;
    if let Some((key, allow_unsigned)) = opts.signing {
        conn.setup_signing(Some(mavlink::SigningConfig::new(
            key,
            0,
            true,
            allow_unsigned,
        )));
    }
    Ok(Arc::new(conn))
}

/// The reader task: decoded frames into a channel, and the wall time (us since `t_start`,
/// +1 so 0 means never) of the last frame received.
fn spawn_reader(
    conn: Arc<Conn>,
    t_start: Instant,
) -> (
    tokio::task::JoinHandle<()>,
    tokio::sync::mpsc::Receiver<Incoming>,
    Arc<std::sync::atomic::AtomicU64>,
) {
    let (tx, rx) = tokio::sync::mpsc::channel::<Incoming>(4096);
    let last_rx_us = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let last_rx = last_rx_us.clone();
    let reader = tokio::spawn(async move {
        loop {
            match conn.recv_raw().await {
                Ok(raw) => {
                    last_rx.store(
                        t_start.elapsed().as_micros() as u64 + 1,
                        std::sync::atomic::Ordering::Relaxed,
                    );
                    let bytes = raw_bytes(&raw);
                    let header = MavHeader {
                        system_id: raw.system_id() as _,
                        component_id: raw.component_id(),
                        sequence: raw.sequence(),
                    };
                    // Unknown ids and malformed payloads are dropped here.
                    let Ok(msg) =
                        apm::MavMessage::parse(raw.version(), raw.message_id(), raw.payload())
                    else {
                        continue;
                    };
                    if tx
                        .send(Incoming {
                            header,
                            msg,
                            raw: bytes,
                        })
                        .await
                        .is_err()
                    {
                        break;
                    }
                }
                Err(mavlink::error::MessageReadError::Io(e))
                    if e.kind() == std::io::ErrorKind::UnexpectedEof =>
                {
                    // TCP peer closed or serial gone: retry slowly; link loss is detected
                    // by the heartbeat timeout.
                    tokio::time::sleep(Duration::from_millis(200)).await;
                }
                Err(_) => tokio::time::sleep(Duration::from_millis(5)).await,
            }
        }
    });
    (reader, rx, last_rx_us)
}

fn last_rx_at(t_start: Instant, us: &std::sync::atomic::AtomicU64) -> Option<Instant> {
    let rx_us = us.load(std::sync::atomic::Ordering::Relaxed);
    (rx_us > 0).then(|| t_start + Duration::from_micros(rx_us - 1))
}

/// The outcome of `dynsoar companion --check`.
#[derive(Debug, Clone)]
pub struct CheckReport {
    /// Every pre-engage check.
    pub checks: Vec<Check>,
    /// The envelope the planner would use.
    pub envelope: Envelope,
    /// Flight time observed, s.
    pub flight_s: f64,
}

impl CheckReport {
    /// Every required check passed.
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.pass || !c.required)
    }

    /// The pass/fail table, the envelope and the verdict.
    pub fn table(&self) -> String {
        let w = self.checks.iter().map(|c| c.name.len()).max().unwrap_or(10);
        let mut out = String::new();
        for c in &self.checks {
            let mark = match (c.pass, c.required) {
                (true, _) => "PASS",
                (false, true) => "FAIL",
                (false, false) => "warn",
            };
            out.push_str(&format!("{mark}  {:<w$}  {}\n", c.name, c.detail));
        }
        out.push_str(&self.envelope.line());
        out.push('\n');
        let failed = self.checks.iter().filter(|c| c.required && !c.pass).count();
        if failed == 0 {
            out.push_str(&format!(
                "preflight PASSED after {:.1} s of flight time",
                self.flight_s
            ));
        } else {
            out.push_str(&format!(
                "preflight FAILED: {failed} required check(s) after {:.1} s of flight time",
                self.flight_s
            ));
        }
        out
    }
}

/// Connect and run every pre-engage check (never plans, never steers): until all required
/// checks pass with the stream rates measured, or `wait_s` of wall time.
pub async fn check(opts: Options, wait_s: f64) -> anyhow::Result<CheckReport> {
    let mut opts = opts;
    opts.engage = false;
    opts.tlog_dir = None;
    let conn = connect(&opts).await?;
    let t_start = Instant::now();
    let (mut core, warns) = Companion::new(opts, t_start);
    core.set_preflight();
    for w in warns {
        eprintln!("warning: {w}");
    }
    let (reader, mut rx, last_rx_us) = spawn_reader(conn.clone(), t_start);
    let mut tick = tokio::time::interval(Duration::from_millis(5));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let stop_at = t_start + Duration::from_secs_f64(wait_s.max(0.0));
    let mut no_tlog = None;
    loop {
        tokio::select! {
            inc = rx.recv() => {
                let Some(inc) = inc else { break };
                core.on_message(&inc.header, &inc.msg, Instant::now());
            }
            _ = tick.tick() => {
                let now = Instant::now();
                let _ = core.on_tick(now, last_rx_at(t_start, &last_rx_us));
                if core.preflight_settled(now) || now >= stop_at {
                    break;
                }
            }
        }
        send_outbox(&mut core, &conn, &mut no_tlog).await;
    }
    reader.abort();
    let now = Instant::now();
    Ok(CheckReport {
        checks: core.checks(now),
        envelope: *core.envelope(),
        flight_s: core.flight_now(now),
    })
}

/// Run one companion session until Ctrl-C, `max_wall_s`, or an unrecoverable link error.
pub async fn run(
    opts: Options,
    progress: Option<tokio::sync::watch::Sender<Snapshot>>,
) -> anyhow::Result<Summary> {
    use anyhow::Context;
    let conn = connect(&opts).await?;
    let mut tlog = match &opts.tlog_dir {
        Some(dir) => {
            let t = &opts.config.tlog;
            let rotation =
                crate::runtime::tlog::Rotation::from_mb(t.max_file_mb, t.keep_files as usize)
                    .map_err(anyhow::Error::msg)?;
            let w = crate::runtime::tlog::RotatingTlog::create(dir, "companion", rotation)
                .with_context(|| format!("cannot create a tlog in {}", dir.display()))?;
            let p = w.path().to_path_buf();
            Some((w, p))
        }
        None => None,
    };
    let t_start = Instant::now();
    let (mut core, warns) = Companion::new(opts.clone(), t_start);
    let (reader, mut rx, last_rx_us) = spawn_reader(conn.clone(), t_start);
    for w in warns {
        tracing::warn!("{w}");
        eprintln!("warning: {w}");
    }
    let (plan_tx, mut plan_rx) = tokio::sync::mpsc::channel::<PlanOutcome>(4);
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(5));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut next_status = start;
    let stop_at = opts.max_wall_s.map(|s| start + Duration::from_secs_f64(s));
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    loop {
        let mut plan_req = None;
        tokio::select! {
            inc = rx.recv() => {
                let Some(inc) = inc else { break };
                if let Some((w, _)) = tlog.as_mut() {
                    let _ = w.write_frame_now(&inc.raw);
                }
                core.on_message(&inc.header, &inc.msg, Instant::now());
            }
            out = plan_rx.recv() => {
                if let Some(out) = out {
                    core.on_plan(out, Instant::now());
                }
            }
            _ = tick.tick() => {
                let now = Instant::now();
                plan_req = core.on_tick(now, last_rx_at(t_start, &last_rx_us));
                if let Some(p) = &progress {
                    let _ = p.send(core.snapshot(now));
                }
                if let Some(every) = opts.status_every_s {
                    if now >= next_status {
                        next_status = now + Duration::from_secs_f64(every);
                        let s = core.snapshot(now);
                        eprintln!(
                            "[{:7.1} s] {}; h {:.1} m, cycles {}, consumed {:.0} J",
                            s.flight_s, core.describe(), s.h_m, s.cycles, s.consumed_j
                        );
                    }
                }
                let flight_done = core.flight_done(now);
                if flight_done || stop_at.map(|s| now >= s).unwrap_or(false) {
                    break;
                }
            }
            _ = &mut ctrl_c => break,
        }
        if let Some(req) = plan_req {
            let tx = plan_tx.clone();
            tokio::task::spawn_blocking(move || {
                let out = planner::solve(req);
                let _ = tx.blocking_send(out);
            });
        }
        send_outbox(&mut core, &conn, &mut tlog).await;
    }
    // Stopping while engaged in GUIDED: the autopilot would hold the last cycle target for
    // its GUID_TIMEOUT, so leave it a wings-level climb instead.
    if core.engaged() {
        let now = Instant::now();
        let t = core.flight_now(now);
        core.disengage("companion stopping", t);
        core.step_recovery(now);
        send_outbox(&mut core, &conn, &mut tlog).await;
    }
    reader.abort();
    let mut summary = core.finish(Instant::now());
    if let Some((mut w, _)) = tlog {
        let _ = w.flush();
        // The file written last (earlier ones of a long session rotated out beside it).
        summary.tlog = Some(w.path().to_path_buf());
    }
    Ok(summary)
}
