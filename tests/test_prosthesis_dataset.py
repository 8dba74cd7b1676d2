import numpy as np
import pytest

from intentsim.diagrams.commands import cli
from intentsim.diagrams.prosthesis import dataset as pd
from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.models import model_path
from intentsim.systems.prosthesis.reach_dataset import load_reach_dataset, validate


@pytest.fixture(scope="module")
def small():
    return pd.generate_prosthesis_dataset(num_subjects=2, reaches_per_subject=4, seed=0)


def test_balanced_latin_square_properties():
    square = pd.balanced_latin_square(4)
    for row in square:
        assert sorted(row) == [0, 1, 2, 3]
    for col in square.T:
        assert sorted(col) == [0, 1, 2, 3]
    pairs = [(a, b) for row in square for a, b in zip(row[:-1], row[1:], strict=True)]
    assert len(set(pairs)) == len(pairs) == 12  # every ordered pair adjacent exactly once


def test_protocol_labels_are_balanced():
    labels = pd.protocol_labels(10, 16, 4)
    for row in labels:
        assert np.bincount(row, minlength=4).tolist() == [4, 4, 4, 4]
    assert not np.array_equal(labels[0], labels[1])


def test_generated_dataset_shapes_and_truth(small, scene):
    assert small.num_reaches == 8
    assert small.offsets[-1] == small.t.size == small.z.shape[0]
    for r in range(small.num_reaches):
        t, z = small.reach(r)
        assert t[0] == 0.0 and t[-1] <= small.t_arrive[r] + 1e-9
        np.testing.assert_allclose(np.diff(t), 1 / 30, rtol=1e-6)
        end = small.true_position[small.rows(r)][-1]
        assert scene.region_of(end) == small.label[r]  # arrives at the intended item


def test_same_seed_identical_other_seed_different():
    a = pd.generate_prosthesis_dataset(num_subjects=1, reaches_per_subject=2, seed=3)
    b = pd.generate_prosthesis_dataset(num_subjects=1, reaches_per_subject=2, seed=3)
    c = pd.generate_prosthesis_dataset(num_subjects=1, reaches_per_subject=2, seed=4)
    np.testing.assert_array_equal(a.z, b.z)
    assert a.z.shape != c.z.shape or not np.array_equal(a.z, c.z, equal_nan=True)


def test_describe_mentions_the_statistics(small):
    text = pd.describe(small)
    assert "reach duration" in text and "path length" in text and "item spacing" in text


# --- The surround world (issue 12) --------------------------------------------------

@pytest.fixture(scope="module")
def surround_small():
    return pd.generate_prosthesis_dataset(world="surround", num_subjects=2,
                                          reaches_per_subject=6, seed=0)


def test_surround_protocol_is_balanced():
    square = pd.balanced_latin_square(6)
    pairs = [(a, b) for row in square for a, b in zip(row[:-1], row[1:], strict=True)]
    assert len(set(pairs)) == len(pairs) == 30  # every ordered pair adjacent exactly once
    world = pd.WORLDS["surround"]
    labels = pd.protocol_labels(world.num_subjects, world.reaches_per_subject, 6)
    assert labels.shape == (10, 18)
    for row in labels:
        assert np.bincount(row, minlength=6).tolist() == [3] * 6
    for r in range(6):  # position r of a subject's first square row: every item once
        assert sorted(labels[:6, r]) == list(range(6))


def test_surround_dataset_follows_the_protocol(surround_small, tmp_path):
    d = surround_small
    assert d.num_reaches == 12
    np.testing.assert_array_equal(d.label, pd.protocol_labels(2, 6, 6).ravel())
    assert not d.scene.has_plane
    assert d.scene_yaml == ps.resolve_scene("surround").to_yaml()
    for r in range(d.num_reaches):
        t, _ = d.reach(r)
        np.testing.assert_allclose(np.diff(t), 1 / 30, rtol=1e-6)
        assert 0.8 - 1e-9 <= d.t_arrive[r] <= 2.0 + 1e-9
        end = d.true_position[d.rows(r)][-1]
        assert d.scene.region_of(end) == d.label[r]
    d.save(tmp_path / "s.npz")  # the plane-free scene round-trips through the file
    again = load_reach_dataset(tmp_path / "s.npz")
    assert not again.scene.has_plane
    np.testing.assert_array_equal(again.scene.item_positions, d.scene.item_positions)
    np.testing.assert_array_equal(again.z, d.z)


def test_surround_dataset_is_deterministic_per_seed(surround_small):
    again = pd.generate_prosthesis_dataset(world="surround", num_subjects=2,
                                           reaches_per_subject=6, seed=0)
    other = pd.generate_prosthesis_dataset(world="surround", num_subjects=2,
                                           reaches_per_subject=6, seed=1)
    for key in ("t", "z", "true_position", "t_arrive", "label", "offsets"):
        np.testing.assert_array_equal(getattr(again, key), getattr(surround_small, key))
    assert other.z.shape != surround_small.z.shape or not np.array_equal(
        other.z, surround_small.z, equal_nan=True)


def test_worlds_by_scene_name():
    assert pd.world_of_scene("surround").name == "surround"
    assert pd.world_of_scene("surround_scene.yaml").name == "surround"
    assert pd.world_of_scene(str(model_path("surround_scene.yaml"))).name == "surround"
    assert pd.world_of_scene("prosthesis_scene.yaml").name == "paper"
    assert pd.world_of_scene("my_kitchen.yaml") is None
    with pytest.raises(ValueError, match="unknown world"):
        pd.generate_prosthesis_dataset(world="moon")


def test_dataset_command_picks_the_surround_world(tmp_path, capsys):
    out = tmp_path / "s.npz"
    assert cli.main(["dataset", "prosthesis", "--scene", "surround", "--subjects", "1",
                     "--reaches-per-subject", "6", "--out", str(out)]) == 0
    assert "surround world" in capsys.readouterr().out
    d = load_reach_dataset(out)
    assert not d.scene.has_plane and sorted(d.label.tolist()) == list(range(6))
    assert cli.main(["dataset", "prosthesis", "--scene", "surround", "--subjects", "0",
                     "--out", str(out)]) == 2


# --- The kinematics report on a hand-made two-reach dataset ------------------------

def _hand_made():
    """Reach 0: a straight 0.3 m minimum-jerk reach in 1.2 s (37 frames at 30 Hz).
    Reach 1: an L-shaped path at constant speed, 0.1 m along x then 0.1 m along z in
    1.0 s; its measured copy loses frame 5."""
    scene_yaml = ps.resolve_scene("surround").to_yaml()
    t0 = np.arange(37) / 30
    tau = t0 / 1.2
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    p0 = np.column_stack([0.3 * s, np.full_like(s, 0.04), np.zeros_like(s)])
    t1 = np.arange(31) / 30
    u = t1 / 1.0 * 0.2  # arc length
    p1 = np.column_stack([np.minimum(u, 0.1), np.full_like(u, 0.04),
                          -np.clip(u - 0.1, 0.0, None)])
    z1 = p1.copy()
    z1[5] = np.nan
    arrays = {"t": np.concatenate([t0, t1]), "z": np.vstack([p0, z1]),
              "offsets": np.array([0, 37, 68]), "label": np.array([0, 1]),
              "subject": np.array([0, 0]), "t_arrive": np.array([1.2, 1.0]),
              "scene": np.array(scene_yaml), "true_position": np.vstack([p0, p1])}
    return validate(arrays, "<hand-made>")


def test_kinematics_table_hand_values():
    table = pd.kinematics_table(_hand_made())
    true, measured = table["true"], table["measured"]
    np.testing.assert_allclose(true["straightness"], [1.0, 0.2 / np.hypot(0.1, 0.1)],
                               rtol=1e-9)
    np.testing.assert_allclose(true["distance"], [0.3, np.hypot(0.1, 0.1)], rtol=1e-9)
    np.testing.assert_allclose(true["duration"], [1.2, 1.0])
    # Minimum jerk: peak speed 1.875 L / T half way (the 5-frame average lowers it a bit).
    assert true["peak_speed"][0] == pytest.approx(1.875 * 0.3 / 1.2, rel=0.02)
    assert true["peak_time_fraction"][0] == pytest.approx(0.5, abs=0.03)
    assert true["peak_over_mean"][0] == pytest.approx(1.875, rel=0.03)
    assert true["peak_over_distance"][0] == pytest.approx(1.875 / 1.2, rel=0.02)
    # Constant speed 0.2 m/s (the corner's smoothing only lowers it there).
    assert true["peak_speed"][1] == pytest.approx(0.2, rel=1e-6)
    # A lost frame on a straight stretch changes neither length nor speeds.
    for key in ("straightness", "distance", "peak_speed"):
        np.testing.assert_allclose(measured[key], true[key], rtol=1e-9)


def test_describe_prints_the_kinematics_table():
    text = pd.describe(_hand_made())
    assert "true path" in text and "measured path" in text
    line = next(row for row in text.splitlines() if row.startswith("straightness"))
    assert "1.207 [1.000, 1.414]" in line  # mean [min, max] of 1 and sqrt(2)
    assert "duration (s)" in text and "time to peak (fraction)" in text
