//! Helpers shared by the integration test binaries (`physics`, `io`, `system`, `realtime`, and
//! `vcan` with the `vcan-tests` feature), each of which includes this module.
#![allow(dead_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::PathBuf;
use std::process::Command;
use std::sync::{Mutex, MutexGuard, PoisonError};

thread_local! {
    /// Allocations made by this thread so far.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    /// The largest single allocation (or reallocation) this thread has asked for, in bytes.
    static LARGEST_ALLOCATION: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, counting each thread's allocations (so tests running in parallel
/// threads do not disturb each other's counts).
struct CountingAllocator;

fn count_allocation(bytes: usize) {
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    let _ = LARGEST_ALLOCATION.try_with(|m| m.set(m.get().max(bytes)));
}

// SAFETY: every call is forwarded unchanged to the system allocator; only a counter is added.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_allocation(layout.size());
        // SAFETY: the caller's contract for `alloc` is passed on as is.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_allocation(layout.size());
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_allocation(new_size);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// Allocations this thread has made so far.
pub fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// The largest single allocation this thread asked for since the last call, in bytes; resets it.
pub fn take_largest_allocation() -> usize {
    LARGEST_ALLOCATION.with(|m| m.replace(0))
}

/// Holds the test binary to one test at a time while the guard lives: a real-time run (two
/// emulators' SCHED_FIFO solver threads with their spin waits would take both cores of a
/// 2-core machine from the controllers and bridges beside them, and overrun on each other's
/// account), or a test on a shared vcan interface.
pub fn serial() -> MutexGuard<'static, ()> {
    static SERIAL: Mutex<()> = Mutex::new(());
    SERIAL.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Fails the test unless the CAN interface `iface` exists: the `vcan` binary (feature
/// `vcan-tests`) is built to run where vcan is, as on a host with `scripts/vcan-up.sh` or in the
/// QEMU guest of `scripts/test-vcan.sh`.
pub fn require_vcan(iface: &str) {
    assert!(
        std::path::Path::new("/sys/class/net").join(iface).exists(),
        "{iface} is missing: the vcan tests need it (scripts/vcan-up.sh as root, or \
         scripts/test-vcan.sh for a QEMU guest where the kernel has no CAN)"
    );
}

/// What a run of the binary printed and returned.
pub struct Output {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `touchdown ARGS` from the repository root.
pub fn run(args: &[&str]) -> Output {
    let out = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the touchdown binary runs");
    Output {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A file in its own temporary directory, removed on drop.
pub struct TempFile {
    _dir: tempfile::TempDir,
    path: PathBuf,
}

impl TempFile {
    pub fn path_str(&self) -> &str {
        self.path.to_str().expect("utf-8 temp path")
    }
}

/// Writes `text` to a fresh temporary file named `name`.
pub fn write_temp(name: &str, text: &str) -> TempFile {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join(name);
    std::fs::write(&path, text).expect("write temp file");
    TempFile { _dir: dir, path }
}

/// The Python of the test oracles' virtual environment (made by scripts/setup.sh).
pub fn oracle_python() -> PathBuf {
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python");
    assert!(
        venv.exists(),
        "{} is missing: run scripts/setup.sh first",
        venv.display()
    );
    venv
}

/// Runs the oracle `scripts/<script>` with `args`, the JSON `request` on its stdin; its JSON
/// answer.
pub fn stdin_oracle(
    script: &str,
    args: &[&std::path::Path],
    request: &serde_json::Value,
) -> serde_json::Value {
    use std::io::Write;
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scripts")
        .join(script);
    let mut child = Command::new(oracle_python())
        .arg(&path)
        .args(args)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("python runs");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(request.to_string().as_bytes())
        .expect("request written");
    let out = child.wait_with_output().expect("python ends");
    assert!(
        out.status.success(),
        "{script} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the oracle prints JSON")
}

/// Runs `scripts/check_mcap.py FILE` with the independent Python `mcap` reader.
pub fn check_mcap(path: &std::path::Path) -> serde_json::Value {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/check_mcap.py");
    python_json(&[&script.to_string_lossy()], path)
}

/// Options of a real-time run in this process with the reference supervisor (misbehaving as
/// `fault`) on the in-process loopback bus, logged to `log`, not published.
pub fn loopback_run_options(
    config: &touchdown::config::MachineConfig,
    scenario: &touchdown::scenario::Scenario,
    log: &std::path::Path,
    fault: touchdown::rig::controller::Fault,
    command_line: &str,
) -> touchdown::runtime::run::RunOptions {
    use touchdown::log::run_log::RunMeta;
    use touchdown::runtime::run::{CanBus, RunOptions};
    RunOptions {
        virtual_time: false,
        log_path: log.to_path_buf(),
        meta: RunMeta {
            config_toml: toml::to_string(config).expect("config TOML"),
            scenario_toml: toml::to_string(scenario).expect("scenario TOML"),
            attachments: Vec::new(),
            rate_hz: config.rt.rate_hz,
            virtual_time: false,
            command_line: command_line.into(),
            can_bus: Some("loopback".into()),
        },
        publish: false,
        can: Some(CanBus::Loopback {
            controller: Some(fault),
        }),
        protocol: touchdown::can::wire::Wire::builtin().expect("the built-in protocol"),
    }
}

/// A per-checkout, per-test iceoryx2 prefix, so parallel test runs do not share services.
pub fn iox2_prefix(test: &str) -> String {
    let mut h: u32 = 0x811c_9dc5;
    for b in env!("CARGO_MANIFEST_DIR").bytes() {
        h = (h ^ u32::from(b)).wrapping_mul(0x0100_0193);
    }
    format!("td{h:08x}_{test}_")
}

/// `touchdown ARGS` from the repository root with the iceoryx2 `prefix`, its output piped.
pub fn touchdown_command(args: &[&str], prefix: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_touchdown"));
    c.args(args)
        .env("TOUCHDOWN_IOX2_PREFIX", prefix)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    c
}

/// Waits for `child` within a watchdog's limit (killed past it): exit code, stdout, stderr.
pub fn finish(mut child: std::process::Child, limit: std::time::Duration) -> (i32, String, String) {
    use std::io::Read;
    let started = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            let mut out = String::new();
            let mut err = String::new();
            child.stdout.take().map(|mut s| s.read_to_string(&mut out));
            child.stderr.take().map(|mut s| s.read_to_string(&mut err));
            return (status.code().unwrap_or(-1), out, err);
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            panic!("the process did not finish within {limit:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// What a run of `touchdown emulate --json` left: exit code, report, stderr, its log (in a
/// temporary directory that lives as long as this).
pub struct EmulateRun {
    pub code: i32,
    pub report: serde_json::Value,
    pub stderr: String,
    pub log: PathBuf,
    _dir: tempfile::TempDir,
}

/// `touchdown emulate --json --no-publish ARGS` on the paper's machine with `extra` appended
/// to its file.
pub fn emulate_paper_with(extra: &str, args: &[&str]) -> EmulateRun {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = dir.path().join("machine.toml");
    std::fs::write(
        &config,
        format!("{}\n{extra}", touchdown::config::PAPER_TOML),
    )
    .expect("write config");
    let log = dir.path().join("run.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_touchdown"))
        .arg("emulate")
        .args(args)
        .args(["--json", "--no-publish", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&log)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run emulate");
    let stdout = String::from_utf8_lossy(&out.stdout);
    EmulateRun {
        code: out.status.code().unwrap_or(-1),
        report: serde_json::from_str(stdout.trim()).unwrap_or(serde_json::Value::Null),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        log,
        _dir: dir,
    }
}

/// Runs Python `script` with the oracle's interpreter (the `mcap` package) on `path`; its
/// stdout as JSON.
pub fn python_json(script: &[&str], path: &std::path::Path) -> serde_json::Value {
    let out = Command::new(oracle_python())
        .args(script)
        .arg(path)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "Python mcap could not read {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the reader prints JSON")
}
