//! SIGTERM to the own process sets the stop flag instead of killing it. In a test binary of its
//! own, so that a broken handler cannot take other tests down.

use std::time::{Duration, Instant};

use touchdown::rt::signal::StopFlag;

#[test]
fn sigterm_sets_the_stop_flag() {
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
