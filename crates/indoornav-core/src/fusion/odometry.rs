//! The dead-reckoned track of the last steps, in the site frame, and what WiFi needs of it: the
//! displacement since each recent scan (the profile links of 5.2.3 and the locator's DR-aligned averaging).

use std::collections::VecDeque;

use crate::pdr::StepEvent;
use crate::wifi::ProfileLink;

/// Share of a step's duration `[t - period, t]` that lies inside `[a_s, b_s]` (a step that began before the
/// start counts only with its part after it).
pub fn time_share(e: &StepEvent, a_s: f64, b_s: f64) -> f64 {
    if e.period_s <= 0.0 {
        return if e.t_s > a_s && e.t_s <= b_s { 1.0 } else { 0.0 };
    }
    let overlap = e.t_s.min(b_s) - (e.t_s - e.period_s).max(a_s);
    (overlap / e.period_s).clamp(0.0, 1.0)
}

/// The recent dead-reckoned track and scan times.
#[derive(Clone, Debug, Default)]
pub(crate) struct Odometry {
    /// (time, east, north) after each of the last steps.
    track: VecDeque<(f64, f64, f64)>,
    /// The dead-reckoned position now, metres.
    xy_m: [f64; 2],
    /// Times of the recent WiFi scans.
    scan_times: VecDeque<f64>,
}

impl Odometry {
    /// One step of `length_m` along `heading_rad` ending at `t_s`; keeps the last `keep_steps` + 1 points.
    pub fn step(&mut self, t_s: f64, length_m: f64, heading_rad: f64, keep_steps: usize) {
        let (sn, cs) = heading_rad.sin_cos();
        self.xy_m[0] += length_m * sn;
        self.xy_m[1] += length_m * cs;
        self.track.push_back((t_s, self.xy_m[0], self.xy_m[1]));
        while self.track.len() > keep_steps + 1 {
            self.track.pop_front();
        }
    }

    /// Remembers a scan at `t_s`; keeps the last `keep_scans` + 1.
    pub fn scan(&mut self, t_s: f64, keep_scans: usize) {
        self.scan_times.push_back(t_s);
        while self.scan_times.len() > keep_scans + 1 {
            self.scan_times.pop_front();
        }
    }

    /// Links from the scan at `t_s` to every remembered earlier scan inside the track's span: the
    /// dead-reckoned displacement from that scan to now. Empty when the track has fewer than two points.
    pub fn links(&self, t_s: f64, out: &mut Vec<ProfileLink>) {
        out.clear();
        if self.track.len() < 2 {
            return;
        }
        let first_t = self.track.front().map_or(f64::INFINITY, |o| o.0);
        let now = self.xy_m;
        for &ts in &self.scan_times {
            if ts < first_t || ts >= t_s {
                continue;
            }
            // The track at the scan time, interpolated between the steps around it.
            let k = self.track.partition_point(|o| o.0 <= ts);
            let (x, y) = if k == 0 {
                (self.track[0].1, self.track[0].2)
            } else if k >= self.track.len() {
                let o = self.track[self.track.len() - 1];
                (o.1, o.2)
            } else {
                let (a, b) = (self.track[k - 1], self.track[k]);
                let w = if b.0 > a.0 { (ts - a.0) / (b.0 - a.0) } else { 1.0 };
                (a.1 + w * (b.1 - a.1), a.2 + w * (b.2 - a.2))
            };
            out.push(ProfileLink { t_s: ts, dx_m: now[0] - x, dy_m: now[1] - y });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(t_s: f64, period_s: f64) -> StepEvent {
        StepEvent { t_s, period_s, f_hz: 2.0, accel_var_m2s4: 1.0, swing_mps2: 3.0, first_of_bout: false }
    }

    #[test]
    fn a_step_counts_by_the_share_of_its_duration_inside_the_span() {
        assert_eq!(time_share(&event(10.0, 0.5), 9.0, f64::INFINITY), 1.0);
        assert!((time_share(&event(10.0, 0.5), 9.75, f64::INFINITY) - 0.5).abs() < 1e-12);
        assert_eq!(time_share(&event(10.0, 0.5), 10.0, f64::INFINITY), 0.0);
        assert!((time_share(&event(10.0, 0.5), 9.0, 9.6) - 0.2).abs() < 1e-12);
        assert_eq!(time_share(&event(10.0, 0.0), 9.0, 10.0), 1.0);
        assert_eq!(time_share(&event(10.0, 0.0), 10.0, 11.0), 0.0);
    }

    #[test]
    fn links_give_the_displacement_since_each_scan() {
        let mut o = Odometry::default();
        let mut links = Vec::new();
        o.scan(0.2, 8);
        o.links(0.2, &mut links);
        assert!(links.is_empty(), "no track yet");
        // North 1 m per step, one step per second; a scan half-way through the second step.
        for k in 1..=4 {
            o.step(k as f64, 1.0, 0.0, 10);
            if k == 1 {
                o.scan(1.5, 8);
            }
        }
        o.links(4.0, &mut links);
        assert_eq!(links.len(), 1, "{links:?}");
        assert_eq!(links[0].t_s, 1.5);
        assert!(links[0].dx_m.abs() < 1e-12 && (links[0].dy_m - 2.5).abs() < 1e-12, "{links:?}");
    }
}
