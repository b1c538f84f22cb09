//! `dynsoar companion`: the on-board companion, and `dynsoar bench companion`.

use anyhow::{bail, Context};
use dynsoar::config::{aircraft, companion as ccfg};
use dynsoar::runtime::companion::{self, tap::Tap, Options};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Arguments of `dynsoar companion`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Examples:\n  dynsoar companion --connect serial:/dev/ttyAMA0:921600 --tlog logs/\n  dynsoar companion --connect udpout:127.0.0.1:14555 --engage   # against dynsoar-sitl\n\nDynamic soaring is flown only in GUIDED, with DS_ENABLE = 1 (set it from the ground station:\n`param set DS_ENABLE 1` on component 191) or --engage, a converged plan that beats the no-wind\nplan, and the aircraft inside the envelope. Any mode change, 3 s without an autopilot heartbeat,\nlow height or loss of the plan stops steering at once (STATUSTEXT says why)."
)]
pub struct Args {
    /// MAVLink connection: serial:/dev/ttyAMA0:921600, udpout:HOST:PORT, udpin:HOST:PORT,
    /// tcpout:HOST:PORT.
    #[arg(long, default_value = "udpout:127.0.0.1:14555")]
    pub connect: String,
    /// Aircraft file (default: the embedded paper glider).
    #[arg(long)]
    pub aircraft: Option<PathBuf>,
    /// Companion settings file (default: the embedded params/companion/default.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where MAVLink parameter values persist (overrides the settings file's [params].file).
    #[arg(long)]
    pub params_file: Option<PathBuf>,
    /// Warm-start cache of the optimiser (JSON): read at start to seed the first solve, and
    /// rewritten after each converged plan. Its content is never flown without a converged
    /// re-solve for the current conditions.
    #[arg(long)]
    pub plan_cache: Option<PathBuf>,
    /// Write a tlog of the whole session into this directory (companion-<UTC>-NNNN.tlog).
    #[arg(long)]
    pub tlog: Option<PathBuf>,
    /// Start a new tlog file once one holds this many MiB (0: no limit; default: the
    /// settings file's [tlog].max_file_mb, 32).
    #[arg(long)]
    pub tlog_max_mb: Option<f64>,
    /// Keep at most this many tlog files in the directory, deleting the oldest (0: all;
    /// default: the settings file's [tlog].keep_files, 20).
    #[arg(long)]
    pub tlog_keep: Option<u32>,
    /// Engage without waiting for DS_ENABLE (still only in GUIDED and inside the envelope).
    #[arg(long)]
    pub engage: bool,
    /// MAVLink 2 signing: a file holding the 32-byte key (raw, or 64 hex digits).
    #[arg(long)]
    pub signing_key: Option<PathBuf>,
    /// With --signing-key: also accept unsigned incoming frames.
    #[arg(long)]
    pub allow_unsigned: bool,
    /// Stop after this many seconds of wall time.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Print a status line every this many seconds (0: quiet).
    #[arg(long, default_value_t = 5.0)]
    pub status_every: f64,
    /// Preflight: connect, run every check made before engaging (autopilot limits, required
    /// inputs, stream rates), print a pass/fail table and the envelope the planner would use,
    /// and exit non-zero when a required check fails. Never plans or steers.
    #[arg(long)]
    pub check: bool,
    /// With --check: give up after this many seconds of wall time.
    #[arg(long, default_value_t = 20.0)]
    pub check_wait: f64,
}

/// Read a signing key file: 32 raw bytes or 64 hex digits (whitespace ignored).
pub fn read_key(path: &Path) -> anyhow::Result<[u8; 32]> {
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read key {}", path.display()))?;
    if bytes.len() == 32 {
        let mut k = [0u8; 32];
        k.copy_from_slice(&bytes);
        return Ok(k);
    }
    let text: String = String::from_utf8_lossy(&bytes)
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect();
    if text.len() != 64 {
        bail!(
            "{}: a signing key is 32 raw bytes or 64 hex digits",
            path.display()
        );
    }
    let mut k = [0u8; 32];
    for (i, k) in k.iter_mut().enumerate() {
        *k = u8::from_str_radix(&text[2 * i..2 * i + 2], 16)
            .with_context(|| format!("{}: not hex", path.display()))?;
    }
    Ok(k)
}

/// Build the session options from the arguments.
pub fn options(args: &Args) -> anyhow::Result<Options> {
    let ac = aircraft::load_or_default(args.aircraft.as_deref())?;
    let mut cfg = ccfg::load_or_default(args.config.as_deref())?;
    if let Some(p) = &args.params_file {
        cfg.params.file = Some(p.clone());
    }
    if let Some(mb) = args.tlog_max_mb {
        dynsoar::runtime::tlog::Rotation::from_mb(mb, 0)
            .map_err(|e| anyhow::anyhow!("--tlog-max-mb: {e}"))?;
        cfg.tlog.max_file_mb = mb;
    }
    if let Some(k) = args.tlog_keep {
        cfg.tlog.keep_files = k;
    }
    let signing = match &args.signing_key {
        Some(p) => Some((read_key(p)?, args.allow_unsigned)),
        None => None,
    };
    Ok(Options {
        connect: args.connect.clone(),
        aircraft: ac,
        config: cfg,
        tlog_dir: args.tlog.clone(),
        engage: args.engage,
        signing,
        max_wall_s: args.duration,
        max_flight_s: None,
        plan_cache: args.plan_cache.clone(),
        status_every_s: (args.status_every > 0.0).then_some(args.status_every),
    })
}

/// Run.
pub fn run(args: Args) -> anyhow::Result<()> {
    init_tracing();
    let opts = options(&args)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    if args.check {
        let report = rt.block_on(companion::check(opts, args.check_wait))?;
        println!("preflight of {}:", args.connect);
        println!("{}", report.table());
        if !report.passed() {
            bail!("preflight failed");
        }
        return Ok(());
    }
    let summary = rt.block_on(companion::run(opts, None))?;
    println!("{}", companion::format_summary(&summary));
    Ok(())
}

/// Log to stderr, filtered by RUST_LOG (default: warnings).
pub fn init_tracing() {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .try_init();
}

/// Benchmark arguments.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// SITL scenario (default: params/sitl/paper_dusk.toml of the repository).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// SITL speed-up.
    #[arg(long, default_value_t = 20.0)]
    pub speedup: f64,
    /// Seconds of wall time to run.
    #[arg(long, default_value_t = 30.0)]
    pub duration: f64,
}

/// A private copy of the shipped warm-start cache of the paper's dusk case
/// (`params/companion/warm_paper_dusk.json`) in `dir`, so runs never rewrite the shipped one.
pub fn shipped_cache(dir: &Path) -> anyhow::Result<PathBuf> {
    let p = dir.join(format!("dynsoar-warm-{}.json", std::process::id()));
    std::fs::write(&p, WARM_PAPER_DUSK_JSON)?;
    Ok(p)
}

/// The shipped warm-start cache (converged dusk and no-wind cycles of the optimiser).
pub const WARM_PAPER_DUSK_JSON: &str = include_str!("../../params/companion/warm_paper_dusk.json");

/// The SITL binary beside the running executable.
pub fn sitl_binary() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let p = exe
        .parent()
        .map(|d| d.join("dynsoar-sitl"))
        .context("no directory for the executable")?;
    if !p.exists() {
        bail!(
            "{} not found: build it with `cargo build --release -p dynsoar-sitl` (or --workspace)",
            p.display()
        );
    }
    Ok(p)
}

/// A child process killed on drop, with its standard error kept in a file so that a child
/// that exits early (a scenario it refuses, a port in use) can say why.
pub struct Child(pub std::process::Child, Option<PathBuf>);
impl Child {
    /// `Some(why)` once the process has exited: its exit status and the end of its stderr.
    pub fn exited(&mut self) -> Option<String> {
        let status = self.0.try_wait().ok()??;
        let tail = self
            .1
            .as_ref()
            .and_then(|p| std::fs::read_to_string(p).ok())
            .map(|s| {
                let lines: Vec<&str> = s.lines().collect();
                lines[lines.len().saturating_sub(5)..].join("\n")
            })
            .unwrap_or_default();
        Some(format!("{status}: {tail}"))
    }
}
impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
        if let Some(p) = &self.1 {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// A free loopback UDP port.
pub fn free_udp_port() -> anyhow::Result<u16> {
    let s = std::net::UdpSocket::bind("127.0.0.1:0")?;
    Ok(s.local_addr()?.port())
}

/// Start the SITL with its companion endpoint on `port`.
pub fn start_sitl(
    scenario: &Path,
    speedup: f64,
    port: u16,
    tlog: Option<&Path>,
) -> anyhow::Result<Child> {
    start_sitl_with(scenario, speedup, port, tlog, None)
}

/// [`start_sitl`] with fault injection on the companion's endpoint (endpoint 0; the
/// `dynsoar-sitl --fault` syntax without the index, e.g. `loss=0.2,duplicate=0.05`).
pub fn start_sitl_with(
    scenario: &Path,
    speedup: f64,
    port: u16,
    tlog: Option<&Path>,
    fault: Option<&str>,
) -> anyhow::Result<Child> {
    let bin = sitl_binary()?;
    let gcs = free_udp_port()?;
    let mut cmd = std::process::Command::new(&bin);
    cmd.arg("--scenario")
        .arg(scenario)
        .arg("--speedup")
        .arg(format!("{speedup}"))
        .arg("--endpoint")
        .arg(format!("udpin:127.0.0.1:{port}"))
        .arg("--endpoint")
        .arg(format!("udpout:127.0.0.1:{gcs}"))
        .stdout(std::process::Stdio::null());
    let err_path =
        std::env::temp_dir().join(format!("dynsoar-sitl-{}-{port}.stderr", std::process::id()));
    let err_file = std::fs::File::create(&err_path).ok();
    let err_path = match err_file {
        Some(f) => {
            cmd.stderr(f);
            Some(err_path)
        }
        None => {
            cmd.stderr(std::process::Stdio::null());
            None
        }
    };
    if let Some(t) = tlog {
        cmd.arg("--tlog").arg(t);
    }
    if let Some(f) = fault {
        cmd.arg("--fault").arg(format!("0:{f}"));
    }
    let child = cmd
        .spawn()
        .with_context(|| format!("cannot start {}", bin.display()))?;
    Ok(Child(child, err_path))
}

fn cpu_time_s() -> Option<f64> {
    // utime + stime of this process (all threads), clock ticks (100 Hz on Linux).
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = s.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ut: f64 = f.get(11)?.parse().ok()?;
    let st: f64 = f.get(12)?.parse().ok()?;
    Some((ut + st) / 100.0)
}

/// Run the benchmark: the companion in this process against the SITL at speed-up, through a
/// tap that measures the latency from each WIND to the next SET_ATTITUDE_TARGET.
pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let scenario = args
        .scenario
        .clone()
        .unwrap_or_else(|| dynsoar::config::repo_params_dir().join("sitl/paper_dusk.toml"));
    let port = free_udp_port()?;
    let mut sitl = start_sitl(&scenario, args.speedup, port, None)?;
    let tap = Tap::start(format!("127.0.0.1:{port}").parse()?)?;
    let opts = Options {
        connect: format!("udpout:127.0.0.1:{}", tap.companion_port()),
        aircraft: aircraft::load_or_default(None)?,
        config: ccfg::load_or_default(None)?,
        tlog_dir: None,
        engage: true,
        signing: None,
        max_wall_s: Some(args.duration),
        max_flight_s: None,
        plan_cache: Some(shipped_cache(&std::env::temp_dir())?),
        status_every_s: None,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let cpu0 = cpu_time_s().unwrap_or(0.0);
    let t0 = Instant::now();
    let handle = rt.spawn(companion::run(opts, None));
    // Switch to GUIDED once the vehicle speaks. While engaged, every WIND from the
    // autopilot should be followed at once by a setpoint computed with it: the latency is
    // the time from the WIND passing the tap to the next SET_ATTITUDE_TARGET passing it.
    use mavlink::dialects::ardupilotmega::MavMessage as M;
    let mut latencies_ms = Vec::new();
    let mut guided = false;
    while t0.elapsed().as_secs_f64() < args.duration - 0.5 {
        std::thread::sleep(Duration::from_millis(200));
        if let Some(why) = sitl.exited() {
            handle.abort();
            bail!("dynsoar-sitl exited during the flight ({why})");
        }
        let ev = tap.take();
        if !guided && ev.iter().any(|e| !e.from_companion) {
            tap.set_mode(1, companion::PLANE_MODE_GUIDED);
            guided = true;
        }
        for (i, e) in ev.iter().enumerate() {
            if e.from_companion || !matches!(e.msg, Some(M::WIND(_))) {
                continue;
            }
            if let Some(sp) = ev[i..]
                .iter()
                .find(|s| s.from_companion && matches!(s.msg, Some(M::SET_ATTITUDE_TARGET(_))))
            {
                latencies_ms.push(sp.at.duration_since(e.at).as_secs_f64() * 1e3);
            }
        }
    }
    let summary = rt.block_on(handle).context("companion task")??;
    let wall = t0.elapsed().as_secs_f64();
    let cpu = cpu_time_s().unwrap_or(0.0) - cpu0;
    let hwm = dynsoar::runtime::proc_status_kib("VmHWM:").unwrap_or(0);
    println!(
        "companion benchmark: scenario {}, speed-up {}",
        scenario.display(),
        args.speedup
    );
    println!(
        "  flight time {:.1} s in {:.1} s wall; engaged {:.1} s; {} setpoints; {} cycles",
        summary.flight_s, wall, summary.engaged_s, summary.setpoints, summary.cycles
    );
    if summary.flight_s > 0.0 {
        println!(
            "  CPU time per second of flight: {:.2} ms (companion process incl. planner; {:.2} s CPU total)",
            1e3 * cpu / summary.flight_s,
            cpu
        );
    }
    println!("  peak memory (VmHWM): {:.1} MiB", hwm as f64 / 1024.0);
    if latencies_ms.is_empty() {
        println!("  WIND -> setpoint latency: not measured (never engaged)");
    } else {
        latencies_ms.sort_by(|a, b| a.total_cmp(b));
        let med = latencies_ms[latencies_ms.len() / 2];
        let max = latencies_ms[latencies_ms.len() - 1];
        println!(
            "  WIND -> changed setpoint latency (wall, at the link): median {med:.2} ms, max {max:.2} ms over {} samples",
            latencies_ms.len()
        );
    }
    Ok(())
}
