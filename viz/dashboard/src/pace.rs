//! `--rate`: each robot's planner status and robot state are drawn at most this
//! often. What arrives in between replaces what waits, so the newest is always drawn,
//! at most one period late; events (nodes coming and going, refusals, notes) are never
//! thinned, and the statuses' own changes (θ*, swaps, hints) are read from the newest.
//! A viewer in a browser ingests as fast as it draws, and drawing in software is slow:
//! at the nodes' full rates it falls ever further behind.

use convey_viz::Event;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// The two streams that come at a rate; everything else passes at once.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Stream {
    Status,
    State,
}

struct Slot {
    drawn: Option<Instant>,
    waiting: Option<Event>,
}

/// Per robot and stream: when it was last drawn, and the newest frame not yet drawn.
pub struct Pace {
    period: Duration,
    slots: BTreeMap<(String, Stream), Slot>,
}

impl Pace {
    /// At most `rate_hz` frames per robot and stream.
    pub fn new(rate_hz: f64) -> Pace {
        Pace {
            period: Duration::from_secs_f64(1.0 / rate_hz),
            slots: BTreeMap::new(),
        }
    }

    /// The longest a frame waits.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// `event` of `robot_id`, arrived at `now`: returned if it is to be drawn now,
    /// else kept (replacing an older frame that waited).
    pub fn offer(&mut self, robot_id: &str, event: Event, now: Instant) -> Option<Event> {
        let stream = match &event {
            Event::Status(_) => Stream::Status,
            Event::Robot(_) => Stream::State,
            Event::Goals(_) | Event::Objects(_) | Event::Message { .. } => return Some(event),
        };
        let period = self.period;
        let slot = match self.slots.get_mut(&(robot_id.to_string(), stream)) {
            Some(slot) => slot,
            None => self
                .slots
                .entry((robot_id.to_string(), stream))
                .or_insert(Slot {
                    drawn: None,
                    waiting: None,
                }),
        };
        if slot.drawn.is_none_or(|t| now.duration_since(t) >= period) {
            slot.drawn = Some(now);
            slot.waiting = None;
            Some(event)
        } else {
            slot.waiting = Some(event);
            None
        }
    }

    /// The frames whose period has passed by `now`, to draw now.
    pub fn due(&mut self, now: Instant, mut draw: impl FnMut(&str, Event)) {
        for ((robot_id, _), slot) in &mut self.slots {
            if slot
                .drawn
                .is_none_or(|t| now.duration_since(t) >= self.period)
                && let Some(event) = slot.waiting.take()
            {
                slot.drawn = Some(now);
                draw(robot_id, event);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use convey_protocol::status::PlannerStatus;

    fn status(seq: u64) -> Event {
        Event::Status(Box::new(PlannerStatus {
            seq,
            ..PlannerStatus::default()
        }))
    }

    fn seq(event: &Event) -> u64 {
        match event {
            Event::Status(s) => s.seq,
            _ => panic!("not a status"),
        }
    }

    #[test]
    fn frames_in_between_are_replaced_and_the_newest_is_drawn_late() {
        let mut pace = Pace::new(10.0);
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        assert_eq!(pace.offer("a", status(1), ms(0)).map(|e| seq(&e)), Some(1));
        assert!(pace.offer("a", status(2), ms(30)).is_none());
        assert!(pace.offer("a", status(3), ms(60)).is_none());
        // Another robot has a period of its own.
        assert_eq!(pace.offer("b", status(9), ms(60)).map(|e| seq(&e)), Some(9));
        let mut drawn = Vec::new();
        pace.due(ms(90), |id, e| drawn.push((id.to_string(), seq(&e))));
        assert!(drawn.is_empty(), "drawn before the period: {drawn:?}");
        pace.due(ms(100), |id, e| drawn.push((id.to_string(), seq(&e))));
        assert_eq!(drawn, [("a".to_string(), 3)]);
        // Drawn late counts as drawn: the next one waits a period from then.
        assert!(pace.offer("a", status(4), ms(150)).is_none());
        assert_eq!(
            pace.offer("a", status(5), ms(200)).map(|e| seq(&e)),
            Some(5)
        );
    }

    #[test]
    fn events_are_never_thinned() {
        let mut pace = Pace::new(1.0);
        let now = Instant::now();
        for _ in 0..3 {
            let message = Event::Message {
                warning: false,
                text: "planner up".into(),
            };
            assert!(pace.offer("a", message, now).is_some());
        }
    }
}
