//! Real-time set-up of the solver thread: SCHED_FIFO priority, locked memory and CPU pinning.
//! Each is best effort: what the OS refuses (EPERM without root or CAP_SYS_NICE) is reported
//! with a warning and the run goes on without it.

use std::io;
use std::sync::OnceLock;

/// The real-time set-up the run asks for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RealtimeRequest {
    /// SCHED_FIFO priority (1..=99 on Linux) of the calling thread; `None` keeps its scheduler.
    pub fifo_priority: Option<i32>,
    /// Lock all current and future memory of the process (`mlockall`) and prefault the
    /// calling thread's stack.
    pub lock_memory: bool,
    /// Pin the calling thread to this CPU.
    pub cpu: Option<usize>,
}

/// What became of one part of a [`RealtimeRequest`].
#[derive(Debug)]
pub enum Outcome {
    /// Not asked for.
    NotRequested,
    /// Done.
    Applied,
    /// Refused: the OS error (or the rejected argument).
    Failed(io::Error),
}

/// What [`apply`] did.
#[derive(Debug)]
pub struct RealtimeReport {
    /// The request.
    pub request: RealtimeRequest,
    /// SCHED_FIFO priority.
    pub fifo: Outcome,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
    pub mlock: Outcome,
    /// CPU affinity.
    pub affinity: Outcome,
}

/// Stack the solver thread may use, touched once by [`prefault_stack`].
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

impl RealtimeReport {
    /// One warning per refused part, saying what the run does instead.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let (Outcome::Failed(e), Some(p)) = (&self.fifo, self.request.fifo_priority) {
            out.push(format!(
                "warning: SCHED_FIFO priority {p} not applied: {e}; the solver thread keeps the \
                 default scheduler and its timing will suffer (run as root, or grant CAP_SYS_NICE \
                 or an rtprio limit)"
            ));
        }
        if let Outcome::Failed(e) = &self.mlock {
            out.push(format!(
                "warning: memory not locked (mlockall): {e}; page faults may delay steps (run as \
                 root, or raise the memlock limit)"
            ));
        }
        if let (Outcome::Failed(e), Some(cpu)) = (&self.affinity, self.request.cpu) {
            out.push(format!(
                "warning: solver thread not pinned to CPU {cpu}: {e}; it may run on any CPU"
            ));
        }
        out
    }
}

/// Applies `request` to the calling thread (memory locking is process-wide): locks memory and
/// prefaults the stack, pins the thread, then raises its priority. Never fails: each part's
/// outcome is in the report.
pub fn apply(request: &RealtimeRequest) -> RealtimeReport {
    let mlock = if request.lock_memory {
        let outcome = lock_memory();
        if matches!(outcome, Outcome::Applied) {
            prefault_stack();
        }
        outcome
    } else {
        Outcome::NotRequested
    };
    RealtimeReport {
        request: *request,
        mlock,
        affinity: request.cpu.map_or(Outcome::NotRequested, pin_to_cpu),
        fifo: request
            .fifo_priority
            .map_or(Outcome::NotRequested, set_fifo_priority),
    }
}

/// Allocations from this size up get their own mapping, returned to the system when freed.
pub const MMAP_THRESHOLD_BYTES: i32 = 256 * 1024;

/// Fixes glibc's mmap threshold at [`MMAP_THRESHOLD_BYTES`] for the whole process. By default
/// glibc raises the threshold the first time a large block is freed, after which blocks of that
/// size come from the heap, which grows by them once and stays grown: a step in resident memory
/// in the middle of a long run. A fixed threshold keeps large buffers mapped and unmapped. In
/// the soak's 8-cycle run in the vcan guest this cut the one step seen mid-run from +2.6 MiB to
/// +1.0 MiB (2.2 % of the resident size); what remains was not traced. Returns whether glibc
/// accepted it.
pub fn fix_malloc_thresholds() -> bool {
    // SAFETY: mallopt only sets an allocator parameter.
    unsafe { libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1 }
}

/// Opts the process out of transparent huge pages (`prctl(PR_SET_THP_DISABLE)`, Linux 3.15).
/// Where the kernel's THP mode is `always` (the vcan guest's), khugepaged later collapses a
/// partly used 2 MiB range of a large buffer into one huge page: resident memory steps by
/// 2 MiB at a time over the first drop cycles of a run, and the collapse takes the page-table
/// lock the solver's page walks need (THP is a known source of latency spikes for real-time
/// processes). Returns whether the kernel accepted it.
pub fn disable_transparent_huge_pages() -> bool {
    // SAFETY: prctl with PR_SET_THP_DISABLE takes integers only.
    unsafe { libc::prctl(libc::PR_SET_THP_DISABLE, 1, 0, 0, 0) == 0 }
}

/// Moves the calling thread to `SCHED_BATCH`: the scheduler treats it as CPU-bound and does not
/// let its wake-ups preempt other threads, while it keeps its fair share of the CPU. For work
/// that may lag behind without harm (the fatigue count, which turns CPU-bound at the first
/// contact), so that it does not delay the threads whose timing a run judges (the CAN bridge
/// and the controller) where they run without `SCHED_FIFO`. Allowed without privileges;
/// returns whether the kernel accepted it.
pub fn run_in_background() -> bool {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` outlives the call; the thread is the caller's own.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_BATCH, &param) == 0 }
}

/// Touches [`PREFAULT_STACK_BYTES`] of the calling thread's stack, so that its pages are mapped
/// (and, after `mlockall`, locked) before the loop starts instead of faulting in it.
#[inline(never)]
pub fn prefault_stack() {
    let mut stack = [0u8; PREFAULT_STACK_BYTES];
    std::hint::black_box(&mut stack);
}

/// An error code returned by a pthread function (they return it instead of setting errno).
fn from_code(code: libc::c_int) -> Outcome {
    if code == 0 {
        Outcome::Applied
    } else {
        Outcome::Failed(io::Error::from_raw_os_error(code))
    }
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`, once per process: later mappings are locked by
/// `MCL_FUTURE` anyway, and each call walks and faults in every mapping with the address-space
/// lock held, which stalls the other threads of the process that fault meanwhile (24 ms for a
/// thread allocating beside a first call, 12 ms for a repeated one, on this 2-core VM). Runs in
/// one process (the integration tests run several at once) would stall each other's solvers.
fn lock_memory() -> Outcome {
    static LOCKED: OnceLock<Result<(), i32>> = OnceLock::new();
    let result = LOCKED.get_or_init(|| {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            Ok(())
        } else {
            Err(io::Error::last_os_error().raw_os_error().unwrap_or(0))
        }
    });
    match *result {
        Ok(()) => Outcome::Applied,
        Err(code) => Outcome::Failed(io::Error::from_raw_os_error(code)),
    }
}

fn pin_to_cpu(cpu: usize) -> Outcome {
    let limit = libc::CPU_SETSIZE as usize;
    if cpu >= limit {
        return Outcome::Failed(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("CPU {cpu} is beyond the {limit} CPUs a cpu_set_t holds"),
        ));
    }
    // SAFETY: a zeroed cpu_set_t is the empty set; `cpu` is within it; the set outlives the call.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        from_code(libc::pthread_setaffinity_np(
            libc::pthread_self(),
            std::mem::size_of::<libc::cpu_set_t>(),
            &set,
        ))
    }
}

fn set_fifo_priority(priority: i32) -> Outcome {
    // SAFETY: these take and return plain integers.
    let (min, max) = unsafe {
        (
            libc::sched_get_priority_min(libc::SCHED_FIFO),
            libc::sched_get_priority_max(libc::SCHED_FIFO),
        )
    };
    if !(min..=max).contains(&priority) {
        return Outcome::Failed(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("priority {priority} is outside SCHED_FIFO's {min}..={max}"),
        ));
    }
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` outlives the call; the thread is the caller.
    from_code(unsafe {
        libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_requested_is_not_requested() {
        let report = apply(&RealtimeRequest::default());
        assert!(matches!(report.fifo, Outcome::NotRequested));
        assert!(matches!(report.mlock, Outcome::NotRequested));
        assert!(matches!(report.affinity, Outcome::NotRequested));
        assert!(report.warnings().is_empty());
    }

    /// A background thread runs SCHED_BATCH, with or without privileges.
    #[test]
    fn background_threads_are_batch() {
        let (accepted, policy) = std::thread::spawn(|| {
            let accepted = run_in_background();
            let mut param = libc::sched_param { sched_priority: 0 };
            let mut policy = 0;
            // SAFETY: both out-pointers outlive the call.
            let code = unsafe {
                libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param)
            };
            assert_eq!(code, 0);
            (accepted, policy)
        })
        .join()
        .expect("the thread runs");
        assert!(accepted);
        assert_eq!(policy, libc::SCHED_BATCH);
    }

    /// As root SCHED_FIFO is granted; otherwise the OS refuses with EPERM and the report says so.
    #[test]
    fn fifo_priority_applied_as_root_refused_otherwise() {
        let request = RealtimeRequest {
            fifo_priority: Some(10),
            ..RealtimeRequest::default()
        };
        let (report, policy, priority) = std::thread::spawn(move || {
            let report = apply(&request);
            let mut param = libc::sched_param { sched_priority: 0 };
            let mut policy = 0;
            // SAFETY: both out-pointers outlive the call.
            let code = unsafe {
                libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param)
            };
            assert_eq!(code, 0);
            (report, policy, param.sched_priority)
        })
        .join()
        .expect("the thread runs");
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } == 0 {
            assert!(matches!(report.fifo, Outcome::Applied), "{report:?}");
            assert_eq!((policy, priority), (libc::SCHED_FIFO, 10));
            assert!(report.warnings().is_empty());
        } else {
            match &report.fifo {
                Outcome::Failed(e) => assert_eq!(e.raw_os_error(), Some(libc::EPERM), "{e}"),
                other => panic!("expected EPERM, got {other:?}"),
            }
            assert_eq!(policy, libc::SCHED_OTHER);
            let warnings = report.warnings();
            assert!(
                warnings[0].contains("SCHED_FIFO priority 10 not applied"),
                "{warnings:?}"
            );
        }
    }

    /// Memory is locked for the process: a second request, from another thread, reports the
    /// first's outcome, and as root the process's locked size (VmLck) is then non-zero.
    #[test]
    fn a_second_lock_request_reports_the_first_outcome() {
        let request = RealtimeRequest {
            lock_memory: true,
            ..RealtimeRequest::default()
        };
        let first = apply(&request).mlock;
        let second = std::thread::spawn(move || apply(&request).mlock)
            .join()
            .expect("the thread runs");
        let status = std::fs::read_to_string("/proc/self/status").expect("/proc/self/status");
        let locked_kib: u64 = status
            .lines()
            .find_map(|l| l.strip_prefix("VmLck:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
            .expect("a VmLck line");
        match (&first, &second) {
            (Outcome::Applied, Outcome::Applied) => assert!(locked_kib > 0, "{status}"),
            (Outcome::Failed(a), Outcome::Failed(b)) => {
                assert_eq!(a.raw_os_error(), b.raw_os_error());
                // SAFETY: geteuid has no preconditions.
                assert_ne!(unsafe { libc::geteuid() }, 0, "refused as root: {a}");
            }
            other => panic!("two outcomes for one process: {other:?}"),
        }
    }

    /// Any thread may pin itself to a CPU it is allowed to run on.
    #[test]
    fn pinning_to_an_allowed_cpu_applies() {
        let (outcome, allowed) = std::thread::spawn(|| {
            // SAFETY: a zeroed cpu_set_t is valid; the out-pointer outlives the calls.
            let cpu = unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                let size = std::mem::size_of::<libc::cpu_set_t>();
                assert_eq!(libc::sched_getaffinity(0, size, &mut set), 0);
                (0..libc::CPU_SETSIZE as usize)
                    .find(|&c| libc::CPU_ISSET(c, &set))
                    .expect("some CPU is allowed")
            };
            let outcome = pin_to_cpu(cpu);
            // SAFETY: as above.
            let allowed = unsafe {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                let size = std::mem::size_of::<libc::cpu_set_t>();
                assert_eq!(libc::sched_getaffinity(0, size, &mut set), 0);
                libc::CPU_COUNT(&set)
            };
            (outcome, allowed)
        })
        .join()
        .expect("the thread runs");
        assert!(matches!(outcome, Outcome::Applied), "{outcome:?}");
        assert_eq!(allowed, 1);
    }

    #[test]
    fn out_of_range_priority_and_cpu_are_rejected_before_the_os() {
        let report = apply(&RealtimeRequest {
            fifo_priority: Some(1000),
            cpu: Some(1 << 20),
            lock_memory: false,
        });
        for outcome in [&report.fifo, &report.affinity] {
            match outcome {
                Outcome::Failed(e) => assert_eq!(e.kind(), io::ErrorKind::InvalidInput),
                other => panic!("expected a rejection, got {other:?}"),
            }
        }
        let warnings = report.warnings();
        assert_eq!(warnings.len(), 2, "{warnings:?}");
        assert!(
            warnings[0].contains("priority 1000 is outside"),
            "{warnings:?}"
        );
        assert!(warnings[1].contains("CPU 1048576"), "{warnings:?}");
    }

    #[test]
    fn prefaulting_the_stack_returns() {
        std::thread::spawn(prefault_stack)
            .join()
            .expect("256 KiB fit a 2 MiB thread stack");
    }
}
