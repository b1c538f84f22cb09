//! UDP endpoints with the mavlink crate's connection-string syntax (`udpin:H:P`,
//! `udpout:H:P`, `udp:H:P` = `udpin`) and per-endpoint fault injection.
//!
//! Each endpoint is a non-blocking `std::net::UdpSocket` polled by the simulation loop, so
//! every datagram is handled at a definite simulated time. `udpin` binds the address and
//! replies to the last sender; `udpout` binds an ephemeral port and sends to the address.
//!
//! # Faults (both directions, seeded, deterministic for a given traffic sequence)
//! `loss` drops a datagram, `duplicate` delivers it twice, `corrupt` XORs one random byte
//! with a random non-zero value, `latency_ms` delays it by that many *simulated* ms.

use dynsoar::config::scenario::LinkFaultFile;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{HashSet, VecDeque};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

/// Direction of an endpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Bind and listen; reply to the last sender.
    In,
    /// Send to a fixed address.
    Out,
}

/// Traffic and fault counters of one endpoint.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct LinkStats {
    /// Datagrams received from the socket.
    pub rx_datagrams: u64,
    /// Datagrams written to the socket.
    pub tx_datagrams: u64,
    /// Incoming datagrams dropped by the loss fault.
    pub rx_dropped: u64,
    /// Outgoing datagrams dropped by the loss fault.
    pub tx_dropped: u64,
    /// Incoming datagrams corrupted by the fault injector.
    pub rx_corrupted: u64,
    /// Outgoing datagrams corrupted by the fault injector.
    pub tx_corrupted: u64,
    /// Datagrams duplicated (both directions).
    pub duplicated: u64,
    /// Outgoing datagrams that could not be sent (no peer yet, or a socket error).
    pub tx_unsent: u64,
}

/// Fault settings of one endpoint.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Faults {
    /// Loss fraction.
    pub loss: f64,
    /// Added latency, simulated s.
    pub latency_s: f64,
    /// Duplicate fraction.
    pub duplicate: f64,
    /// Corrupt fraction.
    pub corrupt: f64,
}

impl Faults {
    /// From a scenario `[[link]]` entry.
    pub fn from_file(f: &LinkFaultFile) -> Faults {
        Faults {
            loss: f.loss,
            latency_s: f.latency_ms * 1e-3,
            duplicate: f.duplicate,
            corrupt: f.corrupt,
        }
    }

    /// Any fault active.
    pub fn any(&self) -> bool {
        self.loss > 0.0 || self.latency_s > 0.0 || self.duplicate > 0.0 || self.corrupt > 0.0
    }
}

/// Parse a fault spec `INDEX:loss=0.2,latency_ms=50,duplicate=0.01,corrupt=0.05,seed=3`.
pub fn parse_fault_spec(s: &str) -> Result<LinkFaultFile, String> {
    let (idx, rest) = s
        .split_once(':')
        .ok_or_else(|| format!("fault `{s}`: expected ENDPOINT_INDEX:key=value,..."))?;
    let mut f = LinkFaultFile {
        endpoint: idx
            .trim()
            .parse()
            .map_err(|_| format!("fault `{s}`: `{idx}` is not an endpoint index"))?,
        ..LinkFaultFile::default()
    };
    for kv in rest.split(',').filter(|p| !p.trim().is_empty()) {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| format!("fault `{s}`: `{kv}` is not key=value"))?;
        let num: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("fault `{s}`: `{v}` is not a number"))?;
        let frac = |x: f64| -> Result<f64, String> {
            if (0.0..=1.0).contains(&x) {
                Ok(x)
            } else {
                Err(format!("fault `{s}`: {k} = {x} is out of range 0 ..= 1"))
            }
        };
        match k.trim() {
            "loss" => f.loss = frac(num)?,
            "duplicate" => f.duplicate = frac(num)?,
            "corrupt" => f.corrupt = frac(num)?,
            "latency_ms" => {
                if !(0.0..=10000.0).contains(&num) {
                    return Err(format!(
                        "fault `{s}`: latency_ms = {num} is out of range 0 ..= 10000"
                    ));
                }
                f.latency_ms = num;
            }
            "seed" => f.seed = num as u64,
            other => {
                return Err(format!(
                "fault `{s}`: unknown key `{other}` (loss, latency_ms, duplicate, corrupt, seed)"
            ))
            }
        }
    }
    Ok(f)
}

/// One endpoint.
pub struct Endpoint {
    /// The connection string it was opened with.
    pub spec: String,
    /// Direction.
    pub mode: Mode,
    socket: UdpSocket,
    peer: Option<SocketAddr>,
    /// Faults.
    pub faults: Faults,
    rng: ChaCha8Rng,
    rx_delay: VecDeque<(f64, Vec<u8>)>,
    tx_delay: VecDeque<(f64, Vec<u8>)>,
    /// Counters.
    pub stats: LinkStats,
    /// `(sysid, compid)` seen on this link (the routing table).
    pub seen: HashSet<(u8, u8)>,
}

impl Endpoint {
    /// Open `spec` (`udpin:H:P`, `udpout:H:P`, `udp:H:P`).
    pub fn open(spec: &str) -> Result<Endpoint, String> {
        let (kind, addr) = spec.split_once(':').ok_or_else(|| {
            format!("endpoint `{spec}`: expected udpin:HOST:PORT or udpout:HOST:PORT")
        })?;
        let mode = match kind {
            "udpin" | "udp" => Mode::In,
            "udpout" => Mode::Out,
            other => {
                return Err(format!(
                    "endpoint `{spec}`: transport `{other}` is not supported by the SITL (use udpin or udpout)"
                ))
            }
        };
        let sa: SocketAddr = addr
            .to_socket_addrs()
            .map_err(|e| format!("endpoint `{spec}`: bad address `{addr}`: {e}"))?
            .next()
            .ok_or_else(|| format!("endpoint `{spec}`: `{addr}` resolves to nothing"))?;
        let (socket, peer) = match mode {
            Mode::In => (
                UdpSocket::bind(sa).map_err(|e| format!("endpoint `{spec}`: bind {sa}: {e}"))?,
                None,
            ),
            Mode::Out => {
                let local: SocketAddr = if sa.is_ipv4() {
                    ([0, 0, 0, 0], 0).into()
                } else {
                    ([0u16; 8], 0).into()
                };
                (
                    UdpSocket::bind(local)
                        .map_err(|e| format!("endpoint `{spec}`: bind {local}: {e}"))?,
                    Some(sa),
                )
            }
        };
        socket
            .set_nonblocking(true)
            .map_err(|e| format!("endpoint `{spec}`: {e}"))?;
        Ok(Endpoint {
            spec: spec.to_string(),
            mode,
            socket,
            peer,
            faults: Faults::default(),
            rng: ChaCha8Rng::seed_from_u64(0),
            rx_delay: VecDeque::new(),
            tx_delay: VecDeque::new(),
            stats: LinkStats::default(),
            seen: HashSet::new(),
        })
    }

    /// Set the faults and their seed.
    pub fn set_faults(&mut self, f: Faults, seed: u64) {
        self.faults = f;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    /// The locally bound address.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// Apply loss/corrupt/duplicate; returns 0, 1 or 2 copies and counts.
    fn inject(&mut self, bytes: Vec<u8>, incoming: bool) -> Vec<Vec<u8>> {
        let f = self.faults;
        if !f.any() {
            return vec![bytes];
        }
        if f.loss > 0.0 && self.rng.gen::<f64>() < f.loss {
            if incoming {
                self.stats.rx_dropped += 1;
            } else {
                self.stats.tx_dropped += 1;
            }
            return Vec::new();
        }
        let mut b = bytes;
        if f.corrupt > 0.0 && !b.is_empty() && self.rng.gen::<f64>() < f.corrupt {
            let i = self.rng.gen_range(0..b.len());
            let x: u8 = self.rng.gen_range(1..=255);
            b[i] ^= x;
            if incoming {
                self.stats.rx_corrupted += 1;
            } else {
                self.stats.tx_corrupted += 1;
            }
        }
        if f.duplicate > 0.0 && self.rng.gen::<f64>() < f.duplicate {
            self.stats.duplicated += 1;
            return vec![b.clone(), b];
        }
        vec![b]
    }

    /// Read every pending datagram; returns those due at simulated time `t_s` (after faults
    /// and latency).
    pub fn poll(&mut self, t_s: f64) -> Vec<Vec<u8>> {
        let mut buf = [0u8; 2048];
        loop {
            match self.socket.recv_from(&mut buf) {
                Ok((n, from)) => {
                    self.stats.rx_datagrams += 1;
                    if self.mode == Mode::In {
                        self.peer = Some(from);
                    }
                    let copies = self.inject(buf[..n].to_vec(), true);
                    for c in copies {
                        self.rx_delay.push_back((t_s + self.faults.latency_s, c));
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // ICMP port unreachable and similar: nothing to read now.
                Err(_) => break,
            }
        }
        let mut out = Vec::new();
        while let Some((due, _)) = self.rx_delay.front() {
            if *due > t_s {
                break;
            }
            if let Some((_, b)) = self.rx_delay.pop_front() {
                out.push(b);
            }
        }
        out
    }

    /// Queue a datagram for sending (after faults and latency); sends what is due.
    pub fn send(&mut self, t_s: f64, bytes: &[u8]) {
        let copies = self.inject(bytes.to_vec(), false);
        for c in copies {
            if self.faults.latency_s > 0.0 {
                self.tx_delay.push_back((t_s + self.faults.latency_s, c));
            } else {
                self.write(&c);
            }
        }
    }

    /// Send the delayed datagrams that are due at `t_s`.
    pub fn flush(&mut self, t_s: f64) {
        while let Some((due, _)) = self.tx_delay.front() {
            if *due > t_s {
                break;
            }
            if let Some((_, b)) = self.tx_delay.pop_front() {
                self.write(&b);
            }
        }
    }

    fn write(&mut self, b: &[u8]) {
        match self.peer {
            Some(p) => match self.socket.send_to(b, p) {
                Ok(_) => self.stats.tx_datagrams += 1,
                Err(_) => self.stats.tx_unsent += 1,
            },
            None => self.stats.tx_unsent += 1,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn fault_spec_parses_and_refuses_bad_values() {
        let f = parse_fault_spec("1:loss=0.2,latency_ms=30,corrupt=0.1,seed=4").unwrap();
        assert_eq!(f.endpoint, 1);
        assert_eq!(f.loss, 0.2);
        assert_eq!(f.latency_ms, 30.0);
        assert_eq!(f.seed, 4);
        assert!(parse_fault_spec("1:loss=2").is_err());
        assert!(parse_fault_spec("1:bogus=1").is_err());
        assert!(parse_fault_spec("x:loss=0.1").is_err());
    }

    #[test]
    fn loss_fraction_is_close_to_the_setting_and_seeded() {
        let mut a = Endpoint::open("udpout:127.0.0.1:9").unwrap();
        a.set_faults(
            Faults {
                loss: 0.2,
                ..Faults::default()
            },
            7,
        );
        let mut kept = 0;
        for _ in 0..5000 {
            kept += a.inject(vec![1, 2, 3], true).len();
        }
        let frac = 1.0 - kept as f64 / 5000.0;
        assert!((frac - 0.2).abs() < 0.03, "{frac}");
    }
}
