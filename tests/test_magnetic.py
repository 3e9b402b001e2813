"""Magnetic matching through the Python API on seeded synthetic sites built here in numpy (independently of
the engine's own synthetic module): a walk is located where it was, in both directions; a flat field is
refused by level 1; a profile from elsewhere is refused by level 2; a constant device offset cancels with
differencing; bad input has defined outcomes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from indoornav import Config, InputError
from indoornav.magnetic import (
    OUTCOMES,
    MagConsistency,
    MagneticMap,
    MeasuredProfile,
    dr_search_radius_m,
    level1_check,
    level2_threshold_rule,
    mag_features,
    mag_features_from_attitude,
    walk_profiles,
)

EARTH_NED_UT = np.array([20.0, 0.0, 45.0])


class Field:
    """Earth's field plus 32 plane waves per NED component, wavelengths 2-20 m, anomaly std `std_ut`."""

    def __init__(self, seed: int, std_ut: float = 6.0):
        rng = np.random.default_rng(seed)
        n = 32
        lam = np.exp(rng.uniform(np.log(2.0), np.log(20.0), size=(3, n)))
        ang = rng.uniform(0, 2 * np.pi, size=(3, n))
        self.kx = 2 * np.pi / lam * np.cos(ang)
        self.ky = 2 * np.pi / lam * np.sin(ang)
        self.phase = rng.uniform(0, 2 * np.pi, size=(3, n))
        self.amp = std_ut * np.sqrt(2.0 / n)

    def ned(self, xy: np.ndarray) -> np.ndarray:
        x, y = xy[:, 0:1, None], xy[:, 1:2, None]
        waves = self.amp * np.cos(self.kx[None] * x + self.ky[None] * y + self.phase[None])
        return EARTH_NED_UT[None, :] + waves.sum(axis=2).reshape(len(xy), 3)

    def features(self, xy: np.ndarray) -> np.ndarray:
        v = self.ned(xy)
        return np.stack([np.linalg.norm(v, axis=1), v[:, 2], np.hypot(v[:, 0], v[:, 1])], axis=1)


class Flat(Field):
    def __init__(self):
        super().__init__(0, std_ut=0.0)


def polyline(points: list[tuple[float, float]], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every `spacing` along a polyline, and their distance from its start."""
    p = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(0.0, cum[-1] + 1e-9, spacing)
    return np.stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])], axis=1), s


# Survey routes over a 60 m x 60 m floor with corridors every 20 m; some corridors covered twice.
ROUTES = [
    [(0, 0), (60, 0), (60, 20), (0, 20), (0, 40), (60, 40)],
    [(0, 60), (60, 60), (60, 40)],
    [(0, 0), (0, 60)],
    [(20, 60), (20, 0), (40, 0), (40, 60)],
    [(60, 60), (60, 0)],
]


def survey(field: Field, rng: np.random.Generator, noise_ut: float = 0.3) -> list[np.ndarray]:
    paths = []
    for r in ROUTES:
        xy, s = polyline(r, 0.1)
        f = field.features(xy) + noise_ut * rng.normal(size=(len(xy), 3))
        paths.append(np.column_stack([xy, s, f]))
    return paths


def walk(field: Field, route: list, s_from: float, s_to: float, rng: np.random.Generator, dr_scale: float = 1.05,
         offset=(0.0, 0.0, 0.0), noise_ut: float = 0.5, config: Config | None = None):
    """A walker along `route` from distance s_from to s_to (backwards when s_to < s_from): magnetometer
    features every 0.026 m, steps of 0.7 m, dead-reckoned distance off by `dr_scale`. Returns the profile at
    the last step and the true end position."""
    xy_all, s_all = polyline(route, 0.01)
    total = abs(s_to - s_from)
    n_steps = int(total / 0.7)
    end_t = n_steps * 0.7
    t = np.arange(0.0, end_t + 1e-9, 0.026)
    s = s_from + np.sign(s_to - s_from) * t
    xy = np.stack([np.interp(s, s_all, xy_all[:, 0]), np.interp(s, s_all, xy_all[:, 1])], axis=1)
    f = field.features(xy) + np.asarray(offset) + noise_ut * rng.normal(size=(len(xy), 3))
    steps = np.arange(n_steps + 1) * 0.7 * dr_scale
    profile = MeasuredProfile.from_samples(t * dr_scale, f, steps, config)
    s_end = s_from + np.sign(s_to - s_from) * end_t
    end = np.array([np.interp(s_end, s_all, xy_all[:, 0]), np.interp(s_end, s_all, xy_all[:, 1])])
    return profile, end


# The refusing checks (cost, ambiguity, shape) are off in the location tests: the matching itself is measured.
NO_CHECKS = "max_match_rms_ut = 1000.0\nmax_ambiguity_ratio = 1.0\nmax_turn_difference_deg = 180.0\n"


def no_level1() -> Config:
    """Level 1 is tested on its own; the location tests match every profile."""
    return Config.from_toml("[magnetic]\nuse_level1 = false\n" + NO_CHECKS)


def random_walks(field: Field, count: int, seed: int, config: Config | None = None, **kw):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        route = ROUTES[int(rng.integers(len(ROUTES)))]
        length = polyline(route, 0.1)[1][-1]
        a = float(rng.uniform(0.0, length - 10.0))
        s_from, s_to = (a, a + 10.0) if i % 2 == 0 else (a + 10.0, a)
        out.append(walk(field, route, s_from, s_to, rng, config=config, **kw))
    return out


def test_a_walk_is_located_where_it_was_in_both_directions():
    field = Field(1)
    cfg = no_level1()
    m = MagneticMap(survey(field, np.random.default_rng(2)), config=cfg)
    assert m.point_count > 2000
    errors = []
    for i, (profile, end) in enumerate(random_walks(field, 16, seed=3, config=cfg)):
        assert profile.fault is None
        assert profile.steps == 10
        r = m.match(profile)
        assert r.matched, r.outcome
        assert len(r.candidates) == 3
        errors.append((float(np.hypot(*(np.asarray(r.position_m) - end))), i % 2 == 1))
    within = [e < 2.0 for e, _ in errors]
    assert sum(within) >= 15, errors
    assert sum(ok for ok, (_, rev) in zip(within, errors) if rev) >= 7, "walks against the survey direction"
    assert float(np.median([e for e, _ in errors])) < 1.0


def test_a_circle_limits_the_search():
    field = Field(4)
    cfg = no_level1()
    m = MagneticMap(survey(field, np.random.default_rng(5)), config=cfg)
    (profile, end), = random_walks(field, 1, seed=6, config=cfg)
    whole = m.match(profile)
    near = m.match(profile, circle=(end[0] + 5.0, end[1], 15.0))
    assert near.matched and np.hypot(*(np.asarray(near.position_m) - end)) < 2.0
    assert near.stats["points_in_area"] < whole.stats["points_in_area"] / 3
    far = m.match(profile, circle=(500.0, 500.0, 15.0))
    assert far.outcome == "no_rps_in_search_area" and far.position_m is None
    assert m.match(profile, floor=2).outcome == "no_rps_in_search_area"


def test_a_flat_field_is_rejected_by_level1():
    field = Flat()
    m = MagneticMap(survey(field, np.random.default_rng(7)))
    for profile, _ in random_walks(field, 4, seed=8):
        assert profile.fault is None, "noise only: not stuck"
        r = m.match(profile)
        assert r.outcome == "level1_flat_profile"
        assert r.position_m is None and not r.candidates
        assert 0.0 < r.b_std_ut < 2.0
        assert level1_check(r.b_range_ut, r.b_std_ut) == "level1_flat_profile"
    assert level1_check(30.0, 8.0) is None


def test_a_profile_from_elsewhere_is_rejected_by_level2():
    field, other = Field(9), Field(10)
    cfg = no_level1()
    m = MagneticMap(survey(field, np.random.default_rng(11)), config=cfg)
    here = random_walks(field, 8, seed=12, config=cfg)
    elsewhere = random_walks(other, 8, seed=13, config=cfg)
    rejected = 0
    for (p_here, end), (p_other, _) in zip(here, elsewhere):
        good = m.match(p_here)
        assert level2_threshold_rule(float(np.hypot(*(np.asarray(good.position_m) - end)))).used
        # The walker is at `end`, but the magnetic profile came from another building.
        bad = m.match(p_other)
        assert bad.best_rms_ut > good.best_rms_ut
        l2 = level2_threshold_rule(float(np.hypot(*(np.asarray(bad.position_m) - end))))
        rejected += not l2.used
    assert rejected >= 6


def test_a_constant_device_offset_cancels_with_differencing():
    field = Field(14)
    diff = no_level1()
    raw = Config.from_toml("[magnetic]\nuse_level1 = false\nprofile_mode = \"raw\"\n" + NO_CHECKS)
    paths = survey(field, np.random.default_rng(15))
    m_diff, m_raw = MagneticMap(paths, config=diff), MagneticMap(paths, config=raw)
    for seed in (16, 17, 18):
        (p, end), = random_walks(field, 1, seed, config=diff)
        (p_off, _), = random_walks(field, 1, seed, config=diff, offset=(8.0, -6.0, 5.0))
        a, b = m_diff.match(p), m_diff.match(p_off)
        assert [c.x_m for c in a.candidates] == [c.x_m for c in b.candidates]
        assert a.best_cost_ut2 == pytest.approx(b.best_cost_ut2, rel=1e-6)
        (q, _), = random_walks(field, 1, seed, config=raw)
        (q_off, _), = random_walks(field, 1, seed, config=raw, offset=(8.0, -6.0, 5.0))
        r, r_off = m_raw.match(q), m_raw.match(q_off)
        assert np.hypot(*(np.asarray(r.position_m) - end)) < 2.0
        assert r_off.best_rms_ut > 3 * r.best_rms_ut


def test_pruning_does_not_change_the_result():
    field = Field(19)
    cfg = no_level1()
    paths = survey(field, np.random.default_rng(20))
    fast, plain = MagneticMap(paths, config=cfg), MagneticMap(paths, config=cfg)
    plain.set_pruning(lower_bounds=False, early_abandoning=False)
    for profile, _ in random_walks(field, 3, seed=21, config=cfg):
        a, b = fast.match(profile), plain.match(profile)
        assert a.candidates == b.candidates and a.position_m == b.position_m
        assert b.stats["dtw_completed"] == b.stats["profiles_considered"]
        assert a.stats["dtw_completed"] < a.stats["profiles_considered"] / 10


def test_bad_input_has_defined_outcomes():
    field = Field(22)
    cfg = no_level1()
    paths = survey(field, np.random.default_rng(23))
    m = MagneticMap(paths, config=cfg)
    (profile, _), = random_walks(field, 1, seed=24, config=cfg)
    assert MagneticMap([], config=cfg).match(profile).outcome == "no_magnetic_rps"
    # Longer than every survey path.
    xy, _ = polyline([(0, 0), (300, 0)], 0.1)
    long = MeasuredProfile.from_resampled(field.features(xy), config=cfg)
    assert m.match(long).outcome == "profile_longer_than_paths"
    # A stuck sensor, a saturated one, a missing one, too few steps.
    stuck = MeasuredProfile.from_samples(np.arange(300) * 0.026, np.tile([45.0, 40.0, 20.0], (300, 1)), np.arange(11) * 0.7)
    assert stuck.fault == "stuck_magnetometer" and m.match(stuck).outcome == "stuck_magnetometer"
    sat = np.tile([45.0, 40.0, 20.0], (300, 1)) + np.random.default_rng(0).normal(size=(300, 3))
    sat[100] = [4900.0, 100.0, 4898.0]
    saturated = MeasuredProfile.from_samples(np.arange(300) * 0.026, sat, np.arange(11) * 0.7)
    assert m.match(saturated).outcome == "saturated_magnetometer"
    missing = MeasuredProfile.from_samples(np.zeros(0), np.zeros((0, 3)), np.arange(11) * 0.7)
    assert m.match(missing).outcome == "magnetometer_gap"
    early = MeasuredProfile.from_samples(np.arange(100) * 0.026, sat[:100], np.arange(4) * 0.7)
    assert early.fault == "not_enough_steps"
    assert set(OUTCOMES) >= {"matched", "stuck_magnetometer", "level1_flat_profile", "no_candidate_fits"}
    # Invalid arrays are typed errors naming what is wrong.
    bad = [p.copy() for p in paths]
    bad[1][5, 3] = np.nan
    with pytest.raises(InputError, match="magnetic path 1"):
        MagneticMap(bad)
    with pytest.raises(InputError, match=r"\(n, 6\)"):
        MagneticMap([np.zeros((10, 5))])
    with pytest.raises(InputError, match="goes back"):
        MeasuredProfile.from_samples(np.array([0.0, 1.0, 0.5]), np.ones((3, 3)) * 40, np.arange(11) * 0.7)
    with pytest.raises(InputError):
        m.match(profile, circle=(math.nan, 0.0, 10.0))


def test_level2_rule_and_search_radius_follow_the_thesis():
    assert level2_threshold_rule(4.0) == (True, 5.0, "level2_near")
    used, sigma, reason = level2_threshold_rule(15.0)
    assert used and sigma == pytest.approx(15.0) and reason == "level2_scaled"
    assert level2_threshold_rule(25.0).reason == "level2_far"
    assert dr_search_radius_m(np.eye(2) * 4.0) == 10.0
    cov_cfg = Config.from_toml("[magnetic]\ndr_search_radius_mode = \"covariance\"\n")
    assert dr_search_radius_m(np.diag([16.0, 1.0]), cov_cfg) == pytest.approx(12.0)


def random_rotation(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1),
       st.lists(st.floats(-60, 60), min_size=3, max_size=3))
def test_features_do_not_depend_on_how_the_phone_is_held(q, b_enu):
    q = np.asarray(q)
    b_enu = np.asarray(b_enu)
    r = random_rotation(q)  # device -> ENU
    m_dev = r.T @ b_enu
    up_dev = r.T @ np.array([0.0, 0.0, 9.81])
    want = [np.linalg.norm(b_enu), -b_enu[2], np.hypot(b_enu[0], b_enu[1])]
    for f in (mag_features(m_dev[None], up_dev[None])[0], mag_features_from_attitude(m_dev[None], q[None])[0]):
        np.testing.assert_allclose(f, want, atol=1e-9)


def test_feature_input_errors():
    with pytest.raises(InputError, match="sample 1"):
        mag_features(np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 1.0]]), np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]))
    with pytest.raises(InputError, match=r"\(n, 4\)"):
        mag_features_from_attitude(np.zeros((2, 3)), np.zeros((2, 3)))


def test_the_consistency_check_confirms_a_walk_and_refuses_a_jump():
    cfg = Config.from_toml("[magnetic]\nconsistency_radius_m = 3.0\nconsistency_min_gap_m = 4.0\n"
                           "consistency_max_gap_m = 15.0\n")
    c = MagConsistency(cfg)
    assert c.enabled
    # A walker going east at 0.7 m per step; dead reckoning starts at an arbitrary origin, fixes in the site
    # frame 100 m away: only displacements matter.
    outcomes = []
    for k in range(20):
        d = 0.7 * k
        outcomes.append(c.check(d, d, 0.0, 100.0 + d + 0.5 * (-1) ** k, 50.0))
    assert outcomes[0][0] is False and outcomes[0][3] == "no_earlier_fix"
    # From 4 m of walking on, every fix is confirmed by one carried forward from 4-15 m back.
    assert all(o[0] and o[3] == "consistent" and o[2] <= 3.0 for o in outcomes[6:])
    # A fix 30 m off the walk is not confirmed.
    jump = c.check(0.7 * 20, 0.7 * 20, 0.0, 100.0 + 14.0, 80.0)
    assert jump[0] is False and jump[3] == "inconsistent" and jump[2] > 20.0
    c.reset()
    assert c.check(20.0, 20.0, 0.0, 120.0, 50.0)[3] == "no_earlier_fix"
    off = Config.from_toml("[magnetic]\nconsistency_radius_m = 0.0\n")
    assert MagConsistency(off).check(0.0, 0.0, 0.0, 1.0, 1.0)[3] == "consistency_off"


def test_walk_profiles_replays_the_streaming_buffer():
    field = Field(7)
    cfg = no_level1()
    rng = np.random.default_rng(3)
    xy_all, s_all = polyline(ROUTES[0], 0.01)
    t = np.arange(0.0, 30.0, 0.02)  # 1 m/s along the route
    xy = np.stack([np.interp(t, s_all, xy_all[:, 0]), np.interp(t, s_all, xy_all[:, 1])], axis=1)
    f = field.features(xy) + 0.3 * rng.normal(size=(len(xy), 3))
    step_t = np.arange(0.0, 30.0, 0.7)
    dist = step_t * 1.0
    heading = np.full(len(step_t), math.pi / 2)  # east, the first 60 m of the route
    profiles = walk_profiles(t, f, step_t, dist, heading, cfg)
    assert len(profiles) == len(step_t)
    # Ten steps are needed before the first profile.
    assert all(p.fault == "not_enough_steps" for p in profiles[:10])
    ok = [p for p in profiles[10:] if p.fault is None]
    assert len(ok) == len(profiles) - 10
    for p in ok:
        assert abs(p.length_m - 7.0) < 0.15
        assert p.turn_rad is not None and abs(p.turn_rad) < 1e-9
        assert abs(p.end_heading_rad - math.pi / 2) < 1e-9
    # The last profile, matched against the survey, ends where the walker was.
    m = MagneticMap(survey(field, rng), config=cfg)
    r = m.match(ok[-1])
    assert r.matched
    end = np.array([np.interp(step_t[-1], s_all, xy_all[:, 0]), np.interp(step_t[-1], s_all, xy_all[:, 1])])
    assert np.hypot(*(np.asarray(r.position_m) - end)) < 2.0
    with pytest.raises(InputError):
        walk_profiles(t, f[:-1], step_t, dist, None, cfg)
