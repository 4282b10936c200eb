//! SIGTERM to the own process sets the stop flag instead of killing it. The signal is raised in
//! a child process of this test binary, so that neither a broken handler nor the signal itself
//! reaches the other tests running beside it (an in-process run's stop flag would see it too).

use std::process::Command;
use std::time::{Duration, Instant};

use touchdown::rt::signal::StopFlag;

#[test]
fn sigterm_sets_the_stop_flag() {
    let out = Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "signal::sigterm_to_self_sets_the_flag",
            "--exact",
            "--ignored",
            "--nocapture",
        ])
        .output()
        .expect("the test binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "the child ended with {:?}:\n{stdout}{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
#[ignore = "helper process, started by sigterm_sets_the_stop_flag"]
fn sigterm_to_self_sets_the_flag() {
    let flag = StopFlag::register().expect("handlers register");
    let poller = flag.clone();
    assert!(!flag.is_set());
    assert_eq!(flag.signal(), None);
    // SAFETY: raise has no preconditions; the handler is installed above.
    assert_eq!(unsafe { libc::raise(libc::SIGTERM) }, 0);
    let start = Instant::now();
    while !poller.is_set() {
        assert!(start.elapsed() < Duration::from_secs(10), "flag never set");
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(poller.signal(), Some(libc::SIGTERM));
    assert!(flag.is_set(), "clones share the flag");
}
