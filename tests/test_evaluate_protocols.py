"""Dataset discovery and protocol splits: on synthetic folders and on the real folder names of the shared data."""

from __future__ import annotations

from pathlib import Path

import pytest

import eval_doubles as D
from indoornav import IndoornavError
from indoornav import strategies as S
from indoornav.datasets import DatasetError, Walk, discover
from indoornav.evaluate import Fold, ProtocolError, check_no_leak, evaluate, make_folds, to_json

IPIN_LOGS = "ipin2023-floor0"
ILC = "ilc2020-site2-F2"


def walks(*specs) -> list[Walk]:
    return [Walk(i, Path(f"/x/{i}.txt"), "ipin", dev, trial, rep) for i, dev, trial, rep in specs]


# --- discovery ---------------------------------------------------------------------------------------------


def test_empty_folder_is_a_clear_error(tmp_path):
    (tmp_path / "notes.txt").write_text("just a note\n")
    with pytest.raises(DatasetError, match="no logs found"):
        discover(tmp_path)
    with pytest.raises(DatasetError, match="does not exist"):
        discover(tmp_path / "missing")
    assert issubclass(DatasetError, IndoornavError)


def test_synthetic_layouts_are_detected_from_file_contents(tmp_path):
    D.write_ilc_log(tmp_path / "mall" / "F1" / "path_data_files" / "a.txt", ("Brand", "M1"))
    D.write_ipin_log(tmp_path / "museum" / "Trial02_repetition03.txt", model="SM-G930F")
    D.write_ipin_log(tmp_path / "museum" / "Trial02_repetition01.txt.gz.not")  # wrong suffix: ignored
    ds = discover(tmp_path)
    assert [w.id for w in ds.walks] == ["Trial02_repetition03", "a"]
    ipin, ilc = ds.walks
    assert (ipin.format, ipin.device, ipin.trial, ipin.repetition) == ("ipin", "samsung SM-G930F", "02", 3)
    assert (ilc.format, ilc.device, ilc.repetition) == ("ilc2020", "Brand M1", None)
    assert ilc.floor_plan is None  # no floor_info.json next to it
    assert ds.layout == "ilc2020+ipin"


def test_gzip_logs_are_discovered(tmp_path):
    import gzip

    src = D.write_ipin_log(tmp_path / "plain" / "X_Trial01_repetition02.txt")
    gz = tmp_path / "gz" / "X_Trial01_repetition02.txt.gz"
    gz.parent.mkdir()
    gz.write_bytes(gzip.compress(src.read_bytes()))
    ds = discover(tmp_path / "gz")
    assert [(w.id, w.repetition, w.device) for w in ds.walks] == [("X_Trial01_repetition02", 2, "samsung SM-A520F")]


def test_duplicate_stems_fall_back_to_relative_paths(tmp_path):
    D.write_ilc_log(tmp_path / "s1" / "F1" / "path_data_files" / "w.txt")
    D.write_ilc_log(tmp_path / "s2" / "F1" / "path_data_files" / "w.txt")
    ids = [w.id for w in discover(tmp_path).walks]
    assert ids == ["s1/F1/path_data_files/w.txt", "s2/F1/path_data_files/w.txt"]


@pytest.mark.shared_data
def test_real_datasets_are_discovered(shared_data):
    ilc = discover(shared_data / ILC)
    assert len(ilc.walks) == 43 and ilc.layout == "ilc2020"
    assert ilc.devices == ["OPPO PBCM10"]
    plan = ilc.walks[0].floor_plan
    assert plan is not None and plan.image_path.name == "floor_image.png"
    assert plan.width_m == pytest.approx(236.71181213998395) and plan.height_m == pytest.approx(219.74676479990106)
    assert "Provenance" in ilc.provenance

    ipin = discover(shared_data / IPIN_LOGS)
    assert len(ipin.walks) == 20 and ipin.layout == "ipin"
    assert ipin.devices == ["samsung SM-A520F", "samsung SM-G930F"]
    assert sorted({w.trial for w in ipin.walks}) == ["01", "02", "03", "04", "05"]
    for w in ipin.walks:
        # PROVENANCE.md: repetitions 01-02 on the SM-A520F, 03-04 on the SM-G930F.
        assert w.device == ("samsung SM-A520F" if w.repetition in (1, 2) else "samsung SM-G930F"), w.id
        assert w.id == f"IPIN2023_T3_TrainingTrial{w.trial}_repetition{w.repetition:02d}"


# --- protocols on synthetic walks --------------------------------------------------------------------------


def test_loo_leaves_exactly_one_walk_out():
    ws = walks(("a", "p", "1", 1), ("b", "p", "1", 2), ("c", "q", "2", 1))
    folds = make_folds("loo", ws)
    assert [f.name for f in folds] == ["loo:a", "loo:b", "loo:c"]
    for f, w in zip(folds, ws):
        assert [t.id for t in f.test] == [w.id]
        assert sorted(t.id for t in f.train) == sorted(o.id for o in ws if o.id != w.id)


def test_folds_need_repetitions_and_cross_device_needs_two_devices():
    with pytest.raises(ProtocolError, match="repetition"):
        make_folds("folds", walks(("a", "p", "1", None), ("b", "p", "1", 1)))
    with pytest.raises(ProtocolError, match="at least 2 devices"):
        make_folds("cross-device", walks(("a", "p", "1", 1), ("b", "p", "1", 2)))
    with pytest.raises(ProtocolError, match="at least 2 walks"):
        make_folds("loo", walks(("a", "p", "1", 1)))
    with pytest.raises(ProtocolError, match="unknown protocol"):
        make_folds("kfold", walks(("a", "p", "1", 1)))
    with pytest.raises(ProtocolError, match="not unique"):
        make_folds("loo", walks(("a", "p", "1", 1), ("a", "p", "1", 2)))


def test_cross_device_with_three_devices_makes_every_ordered_pair():
    ws = walks(("a", "A", "1", 1), ("b", "B", "1", 1), ("c", "C", "1", 1))
    folds = make_folds("cross-device", ws)
    assert [(f.train_device, f.test_device) for f in folds] == [
        ("A", "B"), ("A", "C"), ("B", "A"), ("B", "C"), ("C", "A"), ("C", "B")
    ]  # fmt: skip


def test_leak_check_catches_a_test_walk_in_its_own_training_set():
    ws = walks(("a", "p", "1", 1), ("b", "p", "1", 2))
    with pytest.raises(ProtocolError, match="training set"):
        check_no_leak([Fold("bad", tuple(ws), (ws[0],))])


# --- protocols on the real folder names (DESIGN.md's evaluation protocol) -----------------------------------


@pytest.mark.shared_data
def test_ipin_folds_match_design(shared_data):
    ws = discover(shared_data / IPIN_LOGS).walks
    folds = make_folds("folds", ws)
    assert [f.name for f in folds] == ["rep01", "rep02", "rep03", "rep04"]
    for r, f in enumerate(folds, start=1):
        # Map from three repetitions of all five paths, test on the fourth.
        assert sorted(w.id for w in f.test) == [f"IPIN2023_T3_TrainingTrial0{t}_repetition0{r}" for t in range(1, 6)]
        assert len(f.train) == 15
        assert {w.repetition for w in f.train} == {1, 2, 3, 4} - {r}
        assert {w.trial for w in f.train} == {"01", "02", "03", "04", "05"}


@pytest.mark.shared_data
def test_ipin_cross_device_matches_design(shared_data):
    ws = discover(shared_data / IPIN_LOGS).walks
    folds = make_folds("cross-device", ws)
    assert len(folds) == 2
    by_train = {frozenset(w.repetition for w in f.train): f for f in folds}
    # Map from repetitions 01-02, test on 03-04, and the reverse.
    a_to_b = by_train[frozenset({1, 2})]
    b_to_a = by_train[frozenset({3, 4})]
    assert {w.repetition for w in a_to_b.test} == {3, 4} and len(a_to_b.test) == 10
    assert {w.repetition for w in b_to_a.test} == {1, 2} and len(b_to_a.test) == 10
    assert (a_to_b.train_device, a_to_b.test_device) == ("samsung SM-A520F", "samsung SM-G930F")


@pytest.mark.shared_data
def test_ilc_loo_and_inapplicable_protocols(shared_data):
    ws = discover(shared_data / ILC).walks
    folds = make_folds("loo", ws)
    assert len(folds) == 43 and all(len(f.train) == 42 and len(f.test) == 1 for f in folds)
    with pytest.raises(ProtocolError, match="repetition"):
        make_folds("folds", ws)
    with pytest.raises(ProtocolError, match="OPPO PBCM10"):
        make_folds("cross-device", ws)


# --- end to end: a test walk never enters its own map ----------------------------------------------------


@pytest.fixture
def map_strategy():
    S.register("test-map-user", D.map_user, description="uses an identity map", needs_map=True)
    yield "test-map-user"
    S.unregister("test-map-user")


@pytest.mark.shared_data
@pytest.mark.parametrize("protocol, jobs", [("loo", 2), ("folds", 1), ("cross-device", 2)])
def test_no_test_walk_enters_its_own_map(shared_data, map_strategy, protocol, jobs):
    ds = discover(shared_data / IPIN_LOGS)
    ev = evaluate(
        ds,
        protocol,
        [map_strategy],
        map_builder=D.recording_map_builder,
        jobs=jobs,
        progress=False,
    )
    result = to_json(ev)
    folds = {f["name"]: f for f in result["folds"]}
    tested = []
    for w in result["strategies"][map_strategy]["per_walk"]:
        assert w["error"] is None
        map_ids = set(next(n for n in w["notes"] if n.startswith("map:"))[4:].split(","))
        assert w["walk"] not in map_ids
        assert map_ids == set(folds[w["fold"]]["train"])  # the map is exactly the fold's training walks
        tested.append(w["walk"])
    assert sorted(tested) == sorted(w.id for w in ds.walks)  # every walk tested once


def test_canonical_recording_directories_are_walks(tmp_path):
    # The canonical format's meta.toml (docs/formats/canonical.md) carries the device and the floor plan.
    for name, device in (("walk_Trial01_repetition01", "phone A"), ("walk_Trial01_repetition02", "phone B")):
        d = tmp_path / "canon" / name
        d.mkdir(parents=True)
        (d / "plan.png").write_bytes(b"\x89PNG")
        (d / "meta.toml").write_text(
            f'format = "indoornav-canonical"\nversion = 1\ndevice = "{device}"\n'
            '[floor_plan]\nimage_path = "plan.png"\nx_min_m = 0.0\ny_min_m = 0.0\nwidth_m = 10.0\nheight_m = 8.0\n'
        )
        (d / "accel.csv").write_text("t_s,x_mps2,y_mps2,z_mps2\n")
    ds = discover(tmp_path)
    assert ds.layout == "canonical"
    assert [(w.id, w.device, w.trial, w.repetition) for w in ds.walks] == [
        ("walk_Trial01_repetition01", "phone A", "01", 1),
        ("walk_Trial01_repetition02", "phone B", "01", 2),
    ]
    assert ds.walks[0].floor_plan.extent_m == (0.0, 10.0, 0.0, 8.0)
    assert [f.name for f in make_folds("cross-device", ds.walks)] == ["phone A -> phone B", "phone B -> phone A"]
