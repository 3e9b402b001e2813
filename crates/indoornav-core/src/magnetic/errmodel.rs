//! How wrong magnetic fixes are on this site, learned from its own survey (issue 16).
//!
//! Structure 2 gives every magnetic fix the same sigma (`fusion.mm_sigma_m`, 5 m). On a floor where the
//! users' walks follow the surveyed corridors the fixes are 1-3 m off and that sigma is cautious; on a floor
//! whose walks leave the surveyed magnetic paths (Microsoft site2/F4) the best match lies on the nearest
//! surveyed corridor, about 9 m away, and a 5 m sigma lets it pull a good filter off (docs/algorithms/
//! magnetic-matching.md, "Structure 2's magnetic fixes"). Nothing in one match tells the two apart, but the
//! survey does: a survey walk is one more walk through the building, so matching its own profiles against
//! the *other* walks' paths (leave one walk out inside the survey), with the search circle of structure 2
//! around where it was, gives the errors a user's fixes will have on this map.
//!
//! The model is the per-axis RMS of those errors (each capped at the search radius, which bounds what the
//! filter can be offered). The fusion takes the larger of it and its nominal sigma, as it does with the
//! WiFi error model: the survey can make magnetic fixes less trusted, never more.

use serde::{Deserialize, Serialize};

use super::index::{MagIndex, SearchArea};
use super::matcher::MagMatcher;
use super::profile::{MeasuredProfile, PathShape, ProfileBuffer};
use super::{MagFeatures, MagneticConfig};
use crate::error::{Error, Result};
use crate::qc::Reason;
use crate::sitemap::{MagPath, MagRp, SiteMap};

/// Profiles matched at most when learning the model (spread evenly over the survey's steps): a bounded cost
/// when a map is prepared. Level 1 and the cost check refuse most of them (8-20 % match on the shared
/// floors), so the model rests on 35-200 matches there.
pub const MAX_PROFILES: usize = 1000;

/// Held-out walks at most (the index of the other walks is built once per held-out walk).
pub const MAX_HELD_OUT_WALKS: usize = 40;

/// Fewest matched profiles for a model: with fewer the median says too little to act on. With 10, a map
/// whose fixes are mostly good shows a median above chance only if half of its matches are bad by accident.
pub const MIN_MATCHED: usize = 10;

/// The survey's own magnetic fixes, summarised.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MagErrorModel {
    /// The floor it describes.
    pub floor: i32,
    /// Per-axis standard deviation of a fix, metres: sqrt(mean(min(e, radius)^2) / 2) over the matched
    /// profiles' errors e.
    pub sigma_m: f64,
    /// Median error of the matched profiles, metres.
    pub median_error_m: f64,
    /// Share of the matched profiles more than 10 m off.
    pub over_10m_ratio: f64,
    /// Profiles matched (outcome `matched`).
    pub matched: usize,
    /// Profiles tried.
    pub tried: usize,
    /// Survey walks held out.
    pub walks: usize,
    /// Radius of the search circle around the labelled position, metres.
    pub search_radius_m: f64,
}

impl MagErrorModel {
    /// Median error of a point drawn uniformly at random in the search circle around the truth, metres
    /// (R / sqrt 2: half the disc's area lies within it): what a fix that knows nothing would score.
    pub fn chance_median_error_m(&self) -> f64 {
        self.search_radius_m / std::f64::consts::SQRT_2
    }

    /// The survey's fixes beat chance: their median error is below [`Self::chance_median_error_m`]. A map
    /// whose walks leave each other's magnetic paths fails it: the best match then lies on some other
    /// corridor in the circle, wherever the walker is.
    pub fn beats_chance(&self) -> bool {
        self.median_error_m < self.chance_median_error_m()
    }

    /// Every field finite and in range.
    pub fn validate(&self) -> Result<()> {
        let ok = self.sigma_m.is_finite()
            && self.sigma_m >= 0.0
            && self.median_error_m.is_finite()
            && self.median_error_m >= 0.0
            && (0.0..=1.0).contains(&self.over_10m_ratio)
            && self.matched <= self.tried
            && self.search_radius_m.is_finite()
            && self.search_radius_m > 0.0;
        if ok {
            Ok(())
        } else {
            Err(Error::invalid("magnetic error model", format!("fields out of range: {self:?}")))
        }
    }
}

/// One profile of a survey path: where it ends and what it is.
struct HeldOutProfile {
    end_xy_m: [f64; 2],
    profile: MeasuredProfile,
}

/// The position at distance `s_m` along `rps` (linear between RPs; clamped to the ends).
fn xy_at(rps: &[MagRp], s_m: f64) -> [f64; 2] {
    let k = rps.partition_point(|r| r.s_m < s_m);
    if k == 0 {
        return [rps[0].x_m, rps[0].y_m];
    }
    if k >= rps.len() {
        let r = rps[rps.len() - 1];
        return [r.x_m, r.y_m];
    }
    let (a, b) = (rps[k - 1], rps[k]);
    let u = if b.s_m > a.s_m { (s_m - a.s_m) / (b.s_m - a.s_m) } else { 0.0 };
    [a.x_m + u * (b.x_m - a.x_m), a.y_m + u * (b.y_m - a.y_m)]
}

/// The measured profile a walker on `path` would have at its RP `end`, over the last
/// `profile_length_steps` steps (the path's RPs at steps are the step boundaries), with its shape from the
/// labelled positions (the engine takes it from the gyro's headings, which are good over 10 steps).
fn profile_ending_at(path: &MagPath, steps: &[usize], j: usize, cfg: &MagneticConfig) -> Result<HeldOutProfile> {
    let first = steps[j - cfg.profile_length_steps];
    let end = steps[j];
    let rps = &path.rps[first..=end];
    let s0 = rps[0].s_m;
    let distance: Vec<f64> = rps.iter().map(|r| r.s_m - s0).collect();
    let features: Vec<MagFeatures> =
        rps.iter().map(|r| MagFeatures { b_ut: r.b_ut, b_d_ut: r.b_d_ut, b_h_ut: r.b_h_ut }).collect();
    let step_distance: Vec<f64> = rps.iter().filter(|r| r.at_step).map(|r| r.s_m - s0).collect();
    let mut profile = ProfileBuffer::profile_of_samples(cfg, &distance, &features, &step_distance)?;
    let s_end = rps[rps.len() - 1].s_m;
    let s_start = s_end - profile.length_m();
    let at = |share: f64| xy_at(rps, s_start + share * (s_end - s_start));
    if let Some(shape) = PathShape::of_points(at(0.0), at(PathShape::END_FRACTION), at(0.5), at(1.0)) {
        profile.turn_rad = Some(shape.turn_rad);
        profile.end_heading_rad = Some(shape.end_heading_rad);
    }
    let last = rps[rps.len() - 1];
    Ok(HeldOutProfile { end_xy_m: [last.x_m, last.y_m], profile })
}

/// Learns the model of each floor of `site` from its magnetic paths: profiles of each held-out walk
/// matched inside a circle of `search_radius_m` around their labelled end against the index of the other
/// walks' paths on that floor. A floor gets no model when fewer than two walks have paths on it or fewer
/// than [`MIN_MATCHED`] profiles matched. Sorted by floor; deterministic. Errors: a `[magnetic]` section out
/// of range, a radius that is not a positive distance.
pub fn learn_mag_error_models(
    site: &SiteMap,
    cfg: &MagneticConfig,
    search_radius_m: f64,
) -> Result<Vec<MagErrorModel>> {
    cfg.validate()?;
    if !(search_radius_m.is_finite() && search_radius_m > 0.0) {
        return Err(Error::invalid("magnetic error model", format!("search radius {search_radius_m} m")));
    }
    let mut floors: Vec<i32> = site.mag_paths.iter().map(|p| p.floor).collect();
    floors.sort_unstable();
    floors.dedup();
    let mut matcher = MagMatcher::new(cfg)?;
    let mut out = Vec::new();
    for floor in floors {
        if let Some(m) = learn_floor(site, floor, cfg, search_radius_m, &mut matcher)? {
            out.push(m);
        }
    }
    Ok(out)
}

/// [`learn_mag_error_models`] for a map of one floor (or the first floor with a model).
pub fn learn_mag_error_model(
    site: &SiteMap,
    cfg: &MagneticConfig,
    search_radius_m: f64,
) -> Result<Option<MagErrorModel>> {
    Ok(learn_mag_error_models(site, cfg, search_radius_m)?.into_iter().next())
}

fn learn_floor(
    site: &SiteMap,
    floor: i32,
    cfg: &MagneticConfig,
    search_radius_m: f64,
    matcher: &mut MagMatcher,
) -> Result<Option<MagErrorModel>> {
    let paths: Vec<&MagPath> = site.mag_paths.iter().filter(|p| p.floor == floor && !p.rps.is_empty()).collect();
    let mut walks: Vec<u32> = paths.iter().map(|p| p.walk).collect();
    walks.sort_unstable();
    walks.dedup();
    if walks.len() < 2 {
        return Ok(None);
    }
    // Held-out walks spread evenly over the survey when there are many.
    let held_out: Vec<u32> = if walks.len() <= MAX_HELD_OUT_WALKS {
        walks.clone()
    } else {
        (0..MAX_HELD_OUT_WALKS).map(|i| walks[i * walks.len() / MAX_HELD_OUT_WALKS]).collect()
    };
    // The RPs at steps of each path (the step boundaries), once.
    let steps: Vec<Vec<usize>> =
        paths.iter().map(|p| (0..p.rps.len()).filter(|&i| p.rps[i].at_step).collect()).collect();
    // Every step with a full profile behind it, in map order; then every stride-th of them.
    let mut ends: Vec<(usize, usize)> = Vec::new();
    for (pi, path) in paths.iter().enumerate() {
        if held_out.binary_search(&path.walk).is_ok() {
            ends.extend((cfg.profile_length_steps..steps[pi].len()).map(|j| (pi, j)));
        }
    }
    if ends.is_empty() {
        return Ok(None);
    }
    let stride = ends.len().div_ceil(MAX_PROFILES);
    let chosen: Vec<(usize, usize)> = ends.into_iter().step_by(stride).collect();
    let mut errors: Vec<f64> = Vec::new();
    let mut tried = 0;
    for &walk in &held_out {
        let mine: Vec<&(usize, usize)> = chosen.iter().filter(|(pi, _)| paths[*pi].walk == walk).collect();
        if mine.is_empty() {
            continue;
        }
        // The other walks' paths on this floor: what a user's walk here is matched against.
        let others: Vec<MagPath> = paths.iter().filter(|p| p.walk != walk).map(|p| (*p).clone()).collect();
        let index = MagIndex::from_paths_with(&others, cfg)?;
        for &&(pi, j) in &mine {
            let held = profile_ending_at(paths[pi], &steps[pi], j, cfg)?;
            tried += 1;
            let area = SearchArea::circle(held.end_xy_m[0], held.end_xy_m[1], search_radius_m);
            let m = matcher.match_profile(&index, &held.profile, &area)?;
            if let (Reason::Matched, Some([x, y])) = (m.outcome, m.position_m) {
                errors.push((x - held.end_xy_m[0]).hypot(y - held.end_xy_m[1]));
            }
        }
    }
    if errors.len() < MIN_MATCHED {
        return Ok(None);
    }
    let n = errors.len() as f64;
    let mean_sq = errors.iter().map(|e| e.min(search_radius_m).powi(2)).sum::<f64>() / n;
    let over_10m = errors.iter().filter(|&&e| e > 10.0).count() as f64 / n;
    errors.sort_by(f64::total_cmp);
    let model = MagErrorModel {
        floor,
        sigma_m: (mean_sq / 2.0).sqrt(),
        median_error_m: errors[errors.len() / 2],
        over_10m_ratio: over_10m,
        matched: errors.len(),
        tried,
        walks: held_out.len(),
        search_radius_m,
    };
    model.validate()?;
    Ok(Some(model))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::magnetic::synthetic::SyntheticField;

    /// A path along y = `y_m` from x = 0 to `len_m`, RPs every 0.1 m, a step every 0.7 m, features from
    /// `field` along y = `field_y_m`.
    fn path_with_field_of(walk: u32, y_m: f64, field_y_m: f64, len_m: f64, field: &SyntheticField) -> MagPath {
        let n = (len_m / 0.1).round() as usize + 1;
        let rps = (0..n)
            .map(|i| {
                let x = i as f64 * 0.1;
                let f = field.features(x, field_y_m);
                MagRp { x_m: x, y_m, s_m: x, b_ut: f.b_ut, b_d_ut: f.b_d_ut, b_h_ut: f.b_h_ut, at_step: i % 7 == 0 }
            })
            .collect();
        MagPath { walk, floor: 0, rps }
    }

    fn path(walk: u32, y_m: f64, len_m: f64, field: &SyntheticField) -> MagPath {
        path_with_field_of(walk, y_m, y_m, len_m, field)
    }

    fn field(seed: u64) -> SyntheticField {
        SyntheticField::random(seed, 6.0, 2.0, 20.0)
    }

    fn site(paths: Vec<MagPath>) -> SiteMap {
        SiteMap { floors: vec![0], mag_paths: paths, ..SiteMap::default() }
    }

    #[test]
    fn walks_along_the_same_corridor_give_a_small_sigma() {
        let mag = field(7);
        let s = site((0..4).map(|w| path(w, 0.2 * w as f64, 60.0, &mag)).collect());
        let m = learn_mag_error_model(&s, &MagneticConfig::default(), 10.0).unwrap().expect("a model");
        assert!(m.matched >= MIN_MATCHED, "{m:?}");
        assert!(m.sigma_m < 1.5, "{m:?}");
        assert_eq!(m.walks, 4);
        m.validate().unwrap();
    }

    #[test]
    fn walks_that_never_share_a_corridor_give_a_sigma_near_the_distance_between_them() {
        // Each walk has a corridor of its own, 7 m from the next, and the corridors look alike to the
        // magnetometer (the same field along each): a held-out walk can only match another corridor,
        // never its own place, so the survey learns that fixes here are about 7 m off.
        let mag = field(11);
        let s = site((0..4).map(|w| path_with_field_of(w, 7.0 * w as f64, 0.0, 60.0, &mag)).collect());
        let m = learn_mag_error_model(&s, &MagneticConfig::default(), 10.0).unwrap().expect("a model");
        assert!(m.median_error_m > 6.5, "{m:?}");
        assert!(m.sigma_m > 4.5, "{m:?}");
    }

    #[test]
    fn chance_is_the_median_distance_of_a_random_point_in_the_circle() {
        let m = MagErrorModel {
            floor: 0,
            sigma_m: 5.0,
            median_error_m: 7.0,
            over_10m_ratio: 0.0,
            matched: 30,
            tried: 100,
            walks: 5,
            search_radius_m: 10.0,
        };
        // Half of a disc of radius R lies within R / sqrt 2 of its centre.
        assert!((m.chance_median_error_m() - 7.0711).abs() < 1e-4);
        assert!(m.beats_chance());
        assert!(!MagErrorModel { median_error_m: 7.1, ..m }.beats_chance());
        assert!(MagErrorModel { over_10m_ratio: 1.5, ..m }.validate().is_err());
    }

    #[test]
    fn one_walk_or_a_bad_radius_gives_no_model() {
        let mag = field(3);
        let one = site(vec![path(0, 0.0, 60.0, &mag)]);
        assert_eq!(learn_mag_error_model(&one, &MagneticConfig::default(), 10.0).unwrap(), None);
        assert!(learn_mag_error_model(&one, &MagneticConfig::default(), f64::NAN).is_err());
    }

    #[test]
    fn each_floor_gets_its_own_model() {
        // Floor 0: walks along one corridor (good fixes); floor 1: corridors of their own that look alike.
        let mag = field(13);
        let mut paths: Vec<MagPath> = (0..4).map(|w| path(w, 0.2 * w as f64, 60.0, &mag)).collect();
        for w in 4..8 {
            let mut p = path_with_field_of(w, 7.0 * (w - 4) as f64, 0.0, 60.0, &mag);
            p.floor = 1;
            paths.push(p);
        }
        let s = SiteMap { floors: vec![0, 1], mag_paths: paths, ..SiteMap::default() };
        let models = learn_mag_error_models(&s, &MagneticConfig::default(), 10.0).unwrap();
        assert_eq!(models.iter().map(|m| m.floor).collect::<Vec<_>>(), vec![0, 1]);
        assert!(models[0].sigma_m < 1.5 && models[0].walks == 4, "{:?}", models[0]);
        assert!(models[1].median_error_m > 6.5 && models[1].walks == 4, "{:?}", models[1]);
    }

    #[test]
    fn the_model_is_deterministic() {
        let mag = field(5);
        let s = site((0..3).map(|w| path(w, 0.3 * w as f64, 50.0, &mag)).collect());
        let a = learn_mag_error_model(&s, &MagneticConfig::default(), 10.0).unwrap();
        let b = learn_mag_error_model(&s, &MagneticConfig::default(), 10.0).unwrap();
        assert_eq!(a, b);
    }
}
