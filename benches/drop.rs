//! Wall time of the high-fidelity drop per simulated second, on one core, and what dominates it.
//!
//! `cargo bench --bench drop` runs each support for `TOUCHDOWN_BENCH_DROP_S` simulated seconds
//! (default 1.0 for the damper case, 0.2 for the others) and prints the figures.

use std::cell::Cell;
use std::rc::Rc;
use std::time::Instant;

use touchdown::config::{MachineConfig, SupportKind};
use touchdown::model::sfd::{FilmCoefficients, SfdError};
use touchdown::sim::drop::{DropSystem, SqueezeFilm, simulate};
use touchdown::sim::drop_film::fe_film;

/// Times every call of the film model it wraps.
struct Timed {
    inner: Box<dyn SqueezeFilm>,
    seconds: Rc<Cell<f64>>,
    calls: Rc<Cell<u64>>,
}

impl SqueezeFilm for Timed {
    fn coefficients(
        &mut self,
        position_m: [f64; 2],
        velocity_m_s: [f64; 2],
    ) -> Result<FilmCoefficients, SfdError> {
        let t = Instant::now();
        let c = self.inner.coefficients(position_m, velocity_m_s);
        self.seconds
            .set(self.seconds.get() + t.elapsed().as_secs_f64());
        self.calls.set(self.calls.get() + 1);
        c
    }
}

fn main() {
    let config = MachineConfig::paper().expect("built-in config");
    let drop = config.drop.clone().expect("[drop]");
    // `cargo bench` passes --bench; under `cargo test` the bench only checks that it runs.
    let measuring = std::env::args().any(|a| a == "--bench");
    let scale = if measuring { 1.0 } else { 0.01 };
    let sfd_seconds: f64 = std::env::var("TOUCHDOWN_BENCH_DROP_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0)
        * scale;
    println!(
        "high-fidelity drop, paper machine, RK4 dt = {:.1e} s, film refresh {:.1e} s",
        drop.time_step_s, drop.sfd_update_interval_s
    );
    for (support, duration) in [
        (SupportKind::Fixed, 0.2 * scale),
        (SupportKind::Soft, 0.2 * scale),
        (SupportKind::Sfd, sfd_seconds),
    ] {
        let mut options = drop.clone();
        options.support = support;
        options.duration_s = duration;
        let seconds = Rc::new(Cell::new(0.0));
        let calls = Rc::new(Cell::new(0));
        let film: Option<Box<dyn SqueezeFilm>> = match support {
            SupportKind::Sfd => {
                let inner = fe_film(config.sfd.as_ref().expect("[sfd]"), true).expect("film");
                Some(Box::new(Timed {
                    inner,
                    seconds: seconds.clone(),
                    calls: calls.clone(),
                }))
            }
            _ => None,
        };
        let mut system = DropSystem::new(&config, &options, film).expect("drop system");
        let start = Instant::now();
        let (summary, _) = simulate(&mut system, &options, |_, _| true).expect("drop runs");
        let wall = start.elapsed().as_secs_f64();
        let per_step_us = wall / summary.steps as f64 * 1e6;
        println!(
            "{support:?}: {duration:.2} s simulated in {wall:.2} s = {:.1} s per simulated second ({per_step_us:.2} us per RK4 step); film: {} solves, {:.2} s ({:.0}% of the run, {:.1} us each)",
            wall / duration,
            calls.get(),
            seconds.get(),
            100.0 * seconds.get() / wall,
            if calls.get() > 0 {
                seconds.get() / calls.get() as f64 * 1e6
            } else {
                0.0
            },
        );
    }
}
