//! The scenario's faults on the bus ([`crate::scenario::BusFault`]), as the bridge applies them
//! at the emulator's side of the link, by simulated time: to each frame it sends and each it
//! receives, before anything else sees it. Deterministic: every fault draws from its own
//! seeded generator.

use serde::Serialize;

use crate::can::Frame;
use crate::can::map::Direction;
use crate::can::wire::Wire;
use crate::rng::SplitMix64;
use crate::scenario::{BusFault, BusFaultKind};

/// What the faults did, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct BusFaultFigures {
    /// Frames dropped (either way).
    pub dropped: u64,
    /// Frames delayed.
    pub delayed: u64,
    /// Frames sent or taken twice.
    pub duplicated: u64,
    /// Frames with a bit flipped.
    pub corrupted: u64,
    /// Frames sent with a frozen counter.
    pub frozen: u64,
    /// Frames not sent because the emulator was off the bus.
    pub bus_off: u64,
}

/// What becomes of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fate {
    /// It never reaches the other side.
    Lost,
    /// It goes on, `copies` times (1 or 2), `delay_s` late.
    Pass {
        /// How many times.
        copies: u8,
        /// How late.
        delay_s: f64,
    },
}

/// One fault, resolved against the protocol.
#[derive(Debug, Clone, PartialEq)]
struct Active {
    spec: BusFault,
    /// Its message's index in the wire (`None` for bus-off).
    message: Option<usize>,
    rng: SplitMix64,
    frozen_counter: Option<u64>,
    /// The window has opened, and closed.
    opened: bool,
    closed: bool,
}

/// A held frame: when it is due, whether the emulator sends it (else it receives it), its
/// message and the frame.
type Held = (f64, bool, Option<usize>, Frame);

/// A scenario's faults on the bus, with the frames they hold back.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BusFaults {
    faults: Vec<Active>,
    held: Vec<Held>,
    /// What they did.
    pub figures: BusFaultFigures,
}

/// A fault that does not fit the protocol, naming its key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("scenario bus_faults[{index}].message: {reason}")]
pub struct BusFaultError {
    /// Its index in the scenario.
    pub index: usize,
    /// What is wrong.
    pub reason: String,
}

/// Most frames held back at once (a delay of a 1 kHz message by up to a second, and more).
const HELD_MAX: usize = 4096;

impl BusFaults {
    /// The faults of a scenario on `wire`'s messages.
    pub fn new(faults: &[BusFault], wire: &Wire) -> Result<Self, BusFaultError> {
        let mut active = Vec::with_capacity(faults.len());
        for (index, spec) in faults.iter().enumerate() {
            let bad = |reason: String| BusFaultError { index, reason };
            let message = match &spec.message {
                None => None,
                Some(name) => {
                    let i = wire.message_named(name).ok_or_else(|| {
                        let known: Vec<&str> = wire
                            .messages()
                            .iter()
                            .map(|m| m.layout.name.as_str())
                            .collect();
                        bad(format!(
                            "the protocol has no message {name}; it has {}",
                            known.join(", ")
                        ))
                    })?;
                    let m = &wire.messages()[i];
                    if spec.fault == BusFaultKind::FreezeCounter
                        && (m.direction != Direction::Send || !m.has_counter())
                    {
                        return Err(bad(format!(
                            "freeze_counter needs a message the emulator sends with a rolling counter; {name} is not one"
                        )));
                    }
                    Some(i)
                }
            };
            active.push(Active {
                message,
                rng: SplitMix64::new(
                    spec.seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                ),
                frozen_counter: None,
                opened: false,
                closed: false,
                spec: spec.clone(),
            });
        }
        Ok(Self {
            faults: active,
            // Grows with the first delays, to HELD_MAX at most (the bridge's task, not the solver).
            held: Vec::new(),
            figures: BusFaultFigures::default(),
        })
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// Calls `on` with each window that opened (`true`) or closed (`false`) by `now_s`, and
    /// the id of its message (none for bus-off).
    pub fn windows(&mut self, wire: &Wire, now_s: f64, mut on: impl FnMut(bool, Option<u32>)) {
        for f in &mut self.faults {
            let id = f.message.map(|i| wire.messages()[i].layout.id);
            if !f.opened && now_s >= f.spec.at_s {
                f.opened = true;
                on(true, id);
            }
            if f.opened && !f.closed && now_s >= f.spec.until_s() {
                f.closed = true;
                f.frozen_counter = None;
                on(false, id);
            }
        }
    }

    /// What becomes of a frame of message `message` that the emulator sends (`sends`) or
    /// receives at `now_s`; the frame is changed in place by a corruption or a frozen counter.
    pub fn apply(
        &mut self,
        wire: &Wire,
        sends: bool,
        message: Option<usize>,
        frame: &mut Frame,
        now_s: f64,
    ) -> Fate {
        let mut copies = 1u8;
        let mut delay_s = 0.0;
        for f in &mut self.faults {
            if now_s < f.spec.at_s || now_s >= f.spec.until_s() {
                continue;
            }
            if f.spec.fault == BusFaultKind::BusOff {
                if sends {
                    self.figures.bus_off += 1;
                    return Fate::Lost;
                }
                continue;
            }
            if f.message.is_none() || f.message != message {
                continue;
            }
            let fraction = f.spec.fraction.unwrap_or(1.0);
            let hit = fraction >= 1.0 || f.rng.next_unit() < fraction;
            match f.spec.fault {
                BusFaultKind::Drop if hit => {
                    self.figures.dropped += 1;
                    return Fate::Lost;
                }
                BusFaultKind::Duplicate if hit => {
                    self.figures.duplicated += 1;
                    copies = 2;
                }
                BusFaultKind::Corrupt if hit => {
                    let bits = 8 * u64::from(frame.len.min(frame.max_len()));
                    if bits > 0 {
                        let bit = f.rng.next_u64() % bits;
                        frame.data[(bit / 8) as usize] ^= 1 << (bit % 8);
                        self.figures.corrupted += 1;
                    }
                }
                BusFaultKind::FreezeCounter if sends => {
                    if let Some(i) = message {
                        let counter = *f
                            .frozen_counter
                            .get_or_insert_with(|| wire.counter_of(i, frame).unwrap_or(0));
                        wire.recount(i, frame, counter);
                        self.figures.frozen += 1;
                    }
                }
                BusFaultKind::Delay => {
                    let jitter_s = f.spec.jitter_ms.unwrap_or(0.0) * 1e-3 * f.rng.next_unit();
                    delay_s += f.spec.delay_ms.unwrap_or(0.0) * 1e-3 + jitter_s;
                    self.figures.delayed += 1;
                }
                _ => {}
            }
        }
        Fate::Pass { copies, delay_s }
    }

    /// Holds a frame until `due_s`; a frame past the most held at once is lost (and counted).
    pub fn hold(&mut self, due_s: f64, sends: bool, message: Option<usize>, frame: Frame) {
        if self.held.len() >= HELD_MAX {
            self.figures.dropped += 1;
            return;
        }
        self.held.push((due_s, sends, message, frame));
    }

    /// Takes out the held frames due by `now_s`, in the order they were held.
    pub fn release(&mut self, now_s: f64, mut on: impl FnMut(bool, Option<usize>, Frame)) {
        let mut k = 0;
        while k < self.held.len() {
            if self.held[k].0 <= now_s {
                let (_, sends, message, frame) = self.held.remove(k);
                on(sends, message, frame);
            } else {
                k += 1;
            }
        }
    }
}
