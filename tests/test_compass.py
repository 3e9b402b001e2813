"""The site's compass on the real IPIN walks: each walk's rotation between the levelled magnetometer heading
and the site frame, against the other walks' (scripts/compass_heading_error.py, leave one walk out).

Until 2026-12-21 the survey read "where the field points" against the heading of the device's forward axis
while its steps carried the attitude's integrated rotation about the vertical. On the IPIN phones, held tilted
and swaying, the two part over a walk, and every walk learned another rotation (level 0: median error 40.8 deg,
p95 142 deg; level -2: median 150 deg), so the engine gave up the compass there. Read against the steps' own
raw heading, the walks agree (docs/algorithms/cold-start.md, "The site's compass").
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))

import compass_heading_error as ce  # noqa: E402


@pytest.mark.parametrize(
    "floor, walks, p50_deg, p95_deg, max_deg",
    [
        ("ipin2023-floor0", 9, 4.453, 12.875, 15.504),
        ("ipin2023-floor-2-and-multifloor", 8, 3.901, 8.644, 9.387),
    ],
)
def test_ipin_walks_agree_on_the_compass(shared_data, floor, walks, p50_deg, p95_deg, max_deg):
    rot = ce.per_walk_rotations(shared_data / floor)
    err = np.abs(ce.loo_errors_deg(rot))
    assert len(rot) == walks
    assert np.percentile(err, 50) == pytest.approx(p50_deg, abs=0.05)
    assert np.percentile(err, 95) == pytest.approx(p95_deg, abs=0.05)
    assert err.max() == pytest.approx(max_deg, abs=0.05)
    # The engine trusts a compass whose walks agree within a radian (fusion/engine/wifi.rs): far inside it.
    assert err.max() < 20.0
