//! A bounded buffer that puts sensor events back in time order.
//!
//! Phones deliver streams with their own latencies (the Microsoft logs have lines out of order by up to a
//! second). Every event waits until the newest time seen is more than the window past it, then leaves in
//! the order (time, kind, arrival). An event that arrives more than the window late can no longer be put in
//! its place: it is dropped and counted. Since the release test is strict, any arrival order whose delays
//! stay within the window releases the same sequence, which is what makes streaming equal batch.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// The payload of one event.
#[derive(Clone, Debug, PartialEq)]
pub enum Payload {
    /// Gyroscope, rad/s, device frame.
    Gyro([f64; 3]),
    /// Accelerometer, m/s^2, device frame.
    Accel([f64; 3]),
    /// Magnetometer, uT, device frame.
    Mag([f64; 3]),
    /// One WiFi scan: (AP index in the prepared map, RSS dBm).
    Wifi(Vec<(u32, f64)>),
    /// Barometric pressure, hPa.
    Pressure(f64),
    /// One BLE advertisement: (beacon index of the caller's own numbering, RSS dBm).
    Ble(u32, f64),
}

impl Payload {
    /// Order on equal times: the gyro first (the attitude is then already at that time, as in the attitude
    /// replay), then the accelerometer (which confirms steps), the magnetometer, WiFi.
    fn rank(&self) -> u8 {
        match self {
            Payload::Gyro(_) => 0,
            Payload::Accel(_) => 1,
            Payload::Mag(_) => 2,
            Payload::Wifi(_) => 3,
            Payload::Pressure(_) => 4,
            Payload::Ble(..) => 5,
        }
    }
}

/// One timed event.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Seconds from the recording start.
    pub t_s: f64,
    /// What happened.
    pub payload: Payload,
}

struct Pending {
    t_s: f64,
    rank: u8,
    seq: u64,
    payload: Payload,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    // Reversed: the heap's top is the earliest event.
    fn cmp(&self, other: &Self) -> Ordering {
        other.t_s.total_cmp(&self.t_s).then(other.rank.cmp(&self.rank)).then(other.seq.cmp(&self.seq))
    }
}

/// Counters of the buffer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReorderStats {
    /// Events that arrived with a time earlier than an event already received (put back in order).
    pub reordered: u64,
    /// Events that arrived too late to be put in order (older than the window allows), dropped.
    pub dropped_late: u64,
}

/// The buffer.
pub struct Reorder {
    window_s: f64,
    heap: BinaryHeap<Pending>,
    seq: u64,
    newest_s: f64,
    released_s: f64,
    stats: ReorderStats,
}

impl Reorder {
    /// A buffer holding events `window_s` seconds (0: events leave at once; late ones are dropped).
    pub fn new(window_s: f64) -> Self {
        Reorder {
            window_s,
            heap: BinaryHeap::with_capacity(512),
            seq: 0,
            newest_s: f64::NEG_INFINITY,
            released_s: f64::NEG_INFINITY,
            stats: ReorderStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> ReorderStats {
        self.stats
    }

    /// Events waiting.
    pub fn len(&self) -> usize {
        self.heap.len()
    }

    /// Takes an event with a finite time. Returns false when it was dropped as too late.
    pub fn push(&mut self, t_s: f64, payload: Payload) -> bool {
        if t_s < self.released_s {
            self.stats.dropped_late += 1;
            return false;
        }
        if t_s < self.newest_s {
            self.stats.reordered += 1;
        } else {
            self.newest_s = t_s;
        }
        let rank = payload.rank();
        self.heap.push(Pending { t_s, rank, seq: self.seq, payload });
        self.seq += 1;
        true
    }

    /// The next event whose time is more than the window before the newest time seen.
    pub fn pop_ready(&mut self) -> Option<Event> {
        let ready = self.heap.peek().is_some_and(|p| p.t_s < self.newest_s - self.window_s);
        if ready {
            self.pop()
        } else {
            None
        }
    }

    /// The earliest waiting event, ready or not (for flushing at the end of a stream).
    pub fn pop(&mut self) -> Option<Event> {
        let p = self.heap.pop()?;
        self.released_s = self.released_s.max(p.t_s);
        Some(Event { t_s: p.t_s, payload: p.payload })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drain(r: &mut Reorder, out: &mut Vec<(f64, u8)>) {
        while let Some(e) = r.pop_ready() {
            out.push((e.t_s, e.payload.rank()));
        }
    }

    #[test]
    fn late_events_within_the_window_come_out_in_order() {
        let mut r = Reorder::new(1.0);
        let mut out = Vec::new();
        for t in [0.0, 0.2, 0.1, 0.5, 1.4, 0.45, 2.0, 1.9, 3.0] {
            r.push(t, Payload::Accel([0.0; 3]));
            drain(&mut r, &mut out);
        }
        while let Some(e) = r.pop() {
            out.push((e.t_s, e.payload.rank()));
        }
        let times: Vec<f64> = out.iter().map(|e| e.0).collect();
        assert_eq!(times, vec![0.0, 0.1, 0.2, 0.45, 0.5, 1.4, 1.9, 2.0, 3.0]);
        assert_eq!(r.stats(), ReorderStats { reordered: 3, dropped_late: 0 });
    }

    #[test]
    fn too_late_is_dropped_and_ties_follow_the_kind_order() {
        let mut r = Reorder::new(0.5);
        let mut out = Vec::new();
        r.push(1.0, Payload::Mag([0.0; 3]));
        r.push(1.0, Payload::Gyro([0.0; 3]));
        r.push(1.0, Payload::Wifi(vec![]));
        r.push(1.0, Payload::Accel([0.0; 3]));
        r.push(2.0, Payload::Accel([0.0; 3]));
        drain(&mut r, &mut out);
        assert_eq!(out, vec![(1.0, 0), (1.0, 1), (1.0, 2), (1.0, 3)]);
        // 0.9 s is behind what was already released: it cannot be put in its place.
        assert!(!r.push(0.9, Payload::Gyro([0.0; 3])));
        assert_eq!(r.stats().dropped_late, 1);
        assert_eq!(r.len(), 1);
    }

    #[test]
    fn zero_window_releases_at_once() {
        let mut r = Reorder::new(0.0);
        r.push(1.0, Payload::Gyro([0.0; 3]));
        assert!(r.pop_ready().is_none(), "an event is ready once a later one was seen");
        r.push(1.1, Payload::Gyro([0.0; 3]));
        assert_eq!(r.pop_ready().map(|e| e.t_s), Some(1.0));
    }
}
