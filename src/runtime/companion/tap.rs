//! A loopback UDP tap between the companion and an autopilot's UDP endpoint, for the demo,
//! the benchmark and the end-to-end tests: it forwards every datagram both ways, records
//! what passed with wall-clock times (to measure reaction times at the link), can inject
//! frames in either direction (a ground station's commands, a NaN wind sample, garbage) and
//! can cut the link or drop chosen message types from the autopilot (a missing input).
//!
//! The two relay threads never wait for a reader: a received datagram is forwarded first and
//! then handed, raw and time-stamped, to an unbounded channel. Frames are decoded into the
//! log only when a reader asks ([`Tap::events`], [`Tap::events_from`], [`Tap::take`]). A test
//! that copied the whole recording every 100 ms once held the log's lock for 8 ms per copy
//! (33 000 frames), delaying relayed frames by up to about 0.16 s of flight at 10x speed-up.
//!
//! The companion connects with `udpout:127.0.0.1:<tap port>`; the tap sends to the
//! autopilot's `udpin` address.

use crate::runtime::mav::FrameResult;
use mavlink::dialects::ardupilotmega as apm;
use mavlink::Message;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// One frame that passed the tap.
#[derive(Debug, Clone)]
pub struct TapEvent {
    /// Wall time it passed.
    pub at: Instant,
    /// True for companion -> autopilot.
    pub from_companion: bool,
    /// Sender's system id.
    pub sysid: u8,
    /// Sender's component id.
    pub compid: u8,
    /// Decoded message (None if the id is unknown or the payload is malformed).
    pub msg: Option<apm::MavMessage>,
}

/// A datagram as it passed: wall time, direction (true: from the companion), bytes.
type Raw = (Instant, bool, Vec<u8>);

struct Inner {
    sock_c: UdpSocket,
    sock_a: UdpSocket,
    companion: Mutex<Option<SocketAddr>>,
    /// Where the relay threads drop what passed (never blocks them).
    raw_tx: mpsc::Sender<Raw>,
    /// Read (and decoded into `log`) only by readers, under `log`'s lock.
    raw_rx: Mutex<mpsc::Receiver<Raw>>,
    log: Mutex<Vec<TapEvent>>,
    cut: AtomicBool,
    stop: AtomicBool,
    record: AtomicBool,
    /// Message ids from the autopilot that are not forwarded.
    drop_ids: Mutex<Vec<u32>>,
}

/// The tap; dropping it stops its threads.
pub struct Tap {
    inner: Arc<Inner>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

/// Split a datagram into MAVLink frames and decode those with a valid CRC
/// ([`crate::runtime::mav::parse_datagram`]): `(sysid, compid, message)`.
pub fn decode_frames(buf: &[u8]) -> Vec<(u8, u8, Option<apm::MavMessage>)> {
    crate::runtime::mav::parse_datagram(buf)
        .into_iter()
        .filter_map(|f| match f {
            FrameResult::Message { header, msg, .. } => {
                Some((header.system_id as u8, header.component_id, Some(*msg)))
            }
            _ => None,
        })
        .collect()
}

/// Encode one MAVLink 2 frame ([`crate::runtime::mav::encode_v2`]).
pub fn encode(sysid: u8, compid: u8, msg: &apm::MavMessage) -> Vec<u8> {
    crate::runtime::mav::encode_v2(crate::runtime::mav::header(sysid, compid, 0), msg)
}

impl Tap {
    /// Start a tap toward the autopilot's UDP address `autopilot` (its `udpin` endpoint).
    pub fn start(autopilot: SocketAddr) -> std::io::Result<Tap> {
        let sock_c = UdpSocket::bind("127.0.0.1:0")?;
        let sock_a = UdpSocket::bind("127.0.0.1:0")?;
        sock_a.connect(autopilot)?;
        sock_c.set_read_timeout(Some(Duration::from_millis(50)))?;
        sock_a.set_read_timeout(Some(Duration::from_millis(50)))?;
        let (raw_tx, raw_rx) = mpsc::channel();
        let inner = Arc::new(Inner {
            sock_c,
            sock_a,
            companion: Mutex::new(None),
            raw_tx,
            raw_rx: Mutex::new(raw_rx),
            log: Mutex::new(Vec::new()),
            cut: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            record: AtomicBool::new(true),
            drop_ids: Mutex::new(Vec::new()),
        });
        let a = inner.clone();
        let t1 = std::thread::spawn(move || {
            let mut buf = [0u8; 65536];
            while !a.stop.load(Ordering::Relaxed) {
                if let Ok((n, from)) = a.sock_c.recv_from(&mut buf) {
                    let at = Instant::now();
                    if let Ok(mut c) = a.companion.lock() {
                        *c = Some(from);
                    }
                    if !a.cut.load(Ordering::Relaxed) {
                        let _ = a.sock_a.send(&buf[..n]);
                    }
                    a.note(at, &buf[..n], true);
                }
            }
        });
        let b = inner.clone();
        let t2 = std::thread::spawn(move || {
            let mut buf = [0u8; 65536];
            while !b.stop.load(Ordering::Relaxed) {
                if let Ok(n) = b.sock_a.recv(&mut buf) {
                    if b.cut.load(Ordering::Relaxed) {
                        continue;
                    }
                    let at = Instant::now();
                    match b.filtered(&buf[..n]) {
                        Some(kept) if kept.is_empty() => {}
                        Some(kept) => {
                            b.to_companion(&kept);
                            b.note(at, &kept, false);
                        }
                        None => {
                            b.to_companion(&buf[..n]);
                            b.note(at, &buf[..n], false);
                        }
                    }
                }
            }
        });
        Ok(Tap {
            inner,
            threads: vec![t1, t2],
        })
    }

    /// Stop forwarding these message ids from the autopilot to the companion (empty: forward
    /// everything again).
    pub fn set_drop(&self, ids: &[u32]) {
        if let Ok(mut d) = self.inner.drop_ids.lock() {
            *d = ids.to_vec();
        }
    }

    /// The port the companion should `udpout` to.
    pub fn companion_port(&self) -> u16 {
        self.inner
            .sock_c
            .local_addr()
            .map(|a| a.port())
            .unwrap_or(0)
    }

    /// Send raw bytes to the companion (as if from the autopilot link).
    pub fn inject_to_companion(&self, bytes: &[u8]) {
        self.inner.to_companion(bytes);
    }

    /// Send raw bytes to the autopilot (as if from the companion link).
    pub fn inject_to_autopilot(&self, bytes: &[u8]) {
        let _ = self.inner.sock_a.send(bytes);
    }

    /// Cut (true) or restore (false) the link both ways.
    pub fn set_cut(&self, cut: bool) {
        self.inner.cut.store(cut, Ordering::Relaxed);
    }

    /// Record frames (default on); off saves memory on long runs.
    pub fn set_record(&self, on: bool) {
        self.inner.record.store(on, Ordering::Relaxed);
    }

    /// A copy of everything recorded so far.
    pub fn events(&self) -> Vec<TapEvent> {
        self.events_from(0)
    }

    /// A copy of what was recorded from the `start`-th event on (empty if there are no more):
    /// a reader that keeps its own copy polls with `events_from(copy.len())`.
    pub fn events_from(&self, start: usize) -> Vec<TapEvent> {
        self.inner
            .synced()
            .map(|l| l.get(start..).map(<[TapEvent]>::to_vec).unwrap_or_default())
            .unwrap_or_default()
    }

    /// How many events were recorded so far.
    pub fn len(&self) -> usize {
        self.inner.synced().map(|l| l.len()).unwrap_or(0)
    }

    /// True if nothing was recorded (yet, or since the last [`Tap::clear`] or [`Tap::take`]).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Everything recorded so far, and forget it (one step: nothing falls between the two).
    pub fn take(&self) -> Vec<TapEvent> {
        self.inner
            .synced()
            .map(|mut l| std::mem::take(&mut *l))
            .unwrap_or_default()
    }

    /// Forget what was recorded.
    pub fn clear(&self) {
        if let Some(mut l) = self.inner.synced() {
            l.clear();
        }
    }

    /// Ask the autopilot for a flight mode (COMMAND_LONG DO_SET_MODE, as a ground station
    /// with sysid 255 would).
    pub fn set_mode(&self, target_sysid: u8, custom_mode: u32) {
        let m = apm::MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: 1.0,
            param2: custom_mode as f32,
            command: apm::MavCmd::MAV_CMD_DO_SET_MODE,
            target_system: target_sysid,
            target_component: 1,
            ..apm::COMMAND_LONG_DATA::DEFAULT
        });
        self.inject_to_autopilot(&encode(255, 190, &m));
    }

    /// Set a float parameter on a component (PARAM_SET as a ground station).
    pub fn param_set(&self, target_sysid: u8, target_compid: u8, name: &str, value: f32) {
        let m = apm::MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            param_value: value,
            target_system: target_sysid,
            target_component: target_compid,
            param_id: name.into(),
            param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        let bytes = encode(255, 190, &m);
        if target_compid == 191 {
            self.inject_to_companion(&bytes);
        } else {
            self.inject_to_autopilot(&bytes);
        }
    }
}

impl Inner {
    /// The datagram without the frames of dropped message ids (None: nothing to drop).
    fn filtered(&self, buf: &[u8]) -> Option<Vec<u8>> {
        let ids = self.drop_ids.lock().ok()?.clone();
        if ids.is_empty() {
            return None;
        }
        let mut out = Vec::with_capacity(buf.len());
        for f in crate::runtime::mav::parse_datagram(buf) {
            if let FrameResult::Message { msg, bytes, .. } = f {
                if !ids.contains(&msg.message_id()) {
                    out.extend_from_slice(&bytes);
                }
            }
        }
        Some(out)
    }

    /// Hand a datagram that passed to the readers (a channel send: never waits for them).
    fn note(&self, at: Instant, buf: &[u8], from_companion: bool) {
        if !self.record.load(Ordering::Relaxed) {
            return;
        }
        let _ = self.raw_tx.send((at, from_companion, buf.to_vec()));
    }

    /// The log with every datagram handed over so far decoded into it.
    fn synced(&self) -> Option<MutexGuard<'_, Vec<TapEvent>>> {
        let mut log = self.log.lock().ok()?;
        if let Ok(rx) = self.raw_rx.lock() {
            while let Ok((at, from_companion, bytes)) = rx.try_recv() {
                for (sysid, compid, msg) in decode_frames(&bytes) {
                    log.push(TapEvent {
                        at,
                        from_companion,
                        sysid,
                        compid,
                        msg,
                    });
                }
            }
        }
        Some(log)
    }

    fn to_companion(&self, bytes: &[u8]) {
        let to = self.companion.lock().ok().and_then(|c| *c);
        if let Some(to) = to {
            let _ = self.sock_c.send_to(bytes, to);
        }
    }
}

impl Drop for Tap {
    fn drop(&mut self) {
        self.inner.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// The message name of a decoded event (for logs).
pub fn name(e: &TapEvent) -> &'static str {
    e.msg.as_ref().map(|m| m.message_name()).unwrap_or("?")
}
