"""Shared Meshcat display core: SDF visuals into Meshcat, display maths."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from meshcat_decoder import read_transform, unpack_msgpack
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform, RollPitchYaw

from intentsim.models import model_path
from intentsim.systems.shared import meshcat_display as md


@pytest.fixture(scope="module")
def meshcat():
    return Meshcat(MeshcatParams(host="localhost", port=0))


# -- SDF models ------------------------------------------------------------------------


def test_table_sdf_is_parsed_with_shapes_poses_and_colours():
    links = md.load_sdf_links(model_path("table.sdf"))
    assert set(links) == {"top"}
    visuals = {v.name: v for v in links["top"].visuals}
    assert set(visuals) == {"board", "edge", "leg_front_left", "leg_front_right",
                            "leg_back_left", "leg_back_right"}
    board = visuals["board"]
    assert isinstance(board.shape, Box)
    assert (board.shape.width(), board.shape.depth(), board.shape.height()) == (1.0, 0.6, 0.03)
    np.testing.assert_allclose(board.X_LinkVisual.translation(), [0, 0, -0.015])
    assert board.rgba.r() == pytest.approx(0.72, abs=1e-6)
    # the board's top face is the model origin; legs (0.72 m, centred at -0.39) reach -0.75
    lo, hi = md.link_bounds(links["top"])
    np.testing.assert_allclose(hi, [0.5, 0.3, 0.0], atol=1e-9)
    np.testing.assert_allclose(lo, [-0.5, -0.312, -0.75], atol=1e-9)


@pytest.mark.parametrize("name, links", [
    ("prosthesis_item.sdf", {"item"}),
    ("gamma_plane.sdf", {"patch", "normal"}),
    ("palm_marker.sdf", {"true_palm", "measured_palm"}),
    ("teleop_rail.sdf", {"rail", "knob", "surface", "object", "start_mark", "target_mark"}),
])
def test_every_model_file_has_its_links(name, links):
    parsed = md.load_sdf_links(model_path(name))
    assert set(parsed) == links
    assert all(link.visuals for link in parsed.values())


def test_link_poses_come_from_the_sdf():
    links = md.load_sdf_links(model_path("teleop_rail.sdf"))
    np.testing.assert_allclose(links["object"].X_ModelLink.translation(), [0, 0.25, 0])
    np.testing.assert_allclose(links["rail"].X_ModelLink.translation(), [0, 0, 0])


def test_item_bounds_are_the_cylinder():
    lo, hi = md.link_bounds(md.load_sdf_links(model_path("prosthesis_item.sdf"))["item"])
    np.testing.assert_allclose(lo, [-0.042, -0.042, -0.06], atol=1e-9)
    np.testing.assert_allclose(hi, [0.042, 0.042, 0.061], atol=1e-9)


def test_bounds_of_a_rotated_box_are_conservative():
    X = RigidTransform(RollPitchYaw(0, 0, math.pi / 4), [1, 0, 0])
    link = md.SdfLink("l", RigidTransform(), (md.SdfVisual("b", Box(2, 2, 2), X, Rgba(1, 1, 1)),))
    lo, hi = md.link_bounds(link)
    np.testing.assert_allclose(hi, [1 + math.sqrt(2), math.sqrt(2), 1])
    np.testing.assert_allclose(lo, [1 - math.sqrt(2), -math.sqrt(2), -1])


def test_bounds_need_a_primitive():
    with pytest.raises(ValueError, match="no primitive"):
        md.link_bounds(md.SdfLink("empty", RigidTransform(), ()))


def test_missing_links_are_named():
    links = md.load_sdf_links(model_path("palm_marker.sdf"))
    with pytest.raises(ValueError, match=r"palm_marker.sdf.*\['elbow'\]"):
        md.require_links(links, ["true_palm", "elbow"], "palm_marker.sdf")


def test_a_malformed_model_file_raises(tmp_path):
    bad = tmp_path / "bad.sdf"
    bad.write_text("<sdf version='1.9'><model name='m'><link name='l'>")
    with pytest.raises(Exception, match="bad.sdf"):
        md.load_sdf_links(bad)


def test_add_link_creates_each_visual_at_its_pose(meshcat):
    link = md.load_sdf_links(model_path("gamma_plane.sdf"))["normal"]
    md.add_link(meshcat, "/test/normal", link)
    assert meshcat.HasPath("/test/normal/shaft") and meshcat.HasPath("/test/normal/tip")
    np.testing.assert_allclose(read_transform(meshcat, "/test/normal/tip")[:3, 3],
                               [0, 0, 0.053])
    red = Rgba(1, 0, 0, 1)
    md.add_link(meshcat, "/test/red", link, red)
    packed = unpack_msgpack(meshcat._GetPackedObject("/test/red/tip"))
    assert packed["object"]["materials"][0]["color"] == 0xFF0000


def test_add_shape_places_by_translation_or_transform(meshcat):
    md.add_shape(meshcat, "/test/s", Sphere(0.1), Rgba(0, 1, 0, 1), [1, 2, 3])
    np.testing.assert_allclose(read_transform(meshcat, "/test/s")[:3, 3], [1, 2, 3])
    X = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0, 0, 1])
    md.add_shape(meshcat, "/test/c", Cylinder(0.1, 0.2), Rgba(0, 1, 0, 1), X)
    np.testing.assert_allclose(read_transform(meshcat, "/test/c"), X.GetAsMatrix4())


def test_stretched_scales_the_columns():
    X = RigidTransform(RollPitchYaw(0, 0, math.pi / 2), [1, 2, 3])
    m = md.stretched(X, [2, 1, 1])
    np.testing.assert_allclose(m[:3, 3], [1, 2, 3])
    np.testing.assert_allclose(m[:3, :3] @ [1, 0, 0], [0, 2, 0], atol=1e-12)
    np.testing.assert_allclose(m[:3, :3] @ [0, 1, 0], [-1, 0, 0], atol=1e-12)


# -- display maths ---------------------------------------------------------------------


@pytest.mark.parametrize("value, count, expected", [
    ([2.0], 4, 2), ([0.0], 4, 0), ([3.0000001], 4, 3), ([-1.0], 4, -1), ([4.0], 4, -1),
    ([float("nan")], 4, -1), ([1.5], 4, -1), ([float("inf")], 4, -1), ([], 4, -1), (1.0, 2, 1),
])
def test_decode_index(value, count, expected):
    assert md.decode_index(value, count) == expected


@pytest.mark.parametrize("value, shown, fraction", [
    ([1.5], True, 0.5), ([0.0], True, md.MIN_SCALE), ([4.0], True, 1.0), ([-1.0], False, None),
    ([float("nan")], False, None), ([-0.01], False, None),
])
def test_bar_fraction(value, shown, fraction):
    got_shown, got_fraction = md.bar_fraction(value, 3.0)
    assert got_shown is shown
    if fraction is not None:
        assert got_fraction == pytest.approx(fraction)
    assert got_fraction >= md.MIN_SCALE


def test_bar_fraction_needs_a_positive_scale():
    with pytest.raises(ValueError, match="full_scale"):
        md.bar_fraction([1.0], 0.0)


def test_sanitized_probabilities():
    p = md.sanitized_probabilities([0.2, float("nan"), 1.5, -0.1], 4)
    np.testing.assert_array_equal(p, [0.2, 0.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="expected 3"):
        md.sanitized_probabilities([0.5, 0.5], 3)


def test_normalized_weights_defined_behaviour():
    np.testing.assert_allclose(md.normalized_weights([1, 3]), [0.25, 0.75])
    np.testing.assert_allclose(md.normalized_weights([2, float("nan"), -1, 2]),
                               [0.5, 0, 0, 0.5])
    np.testing.assert_allclose(md.normalized_weights([0, 0, 0, 0]), [0.25] * 4)
    np.testing.assert_allclose(md.normalized_weights([float("inf"), 1.0]), [0.0, 1.0])
    assert md.normalized_weights([]).shape == (0,)
    # Weights whose sum overflows keep their proportions (they fell back to uniform).
    np.testing.assert_allclose(md.normalized_weights([1.5e308, 1.5e308, 0.0]), [0.5, 0.5, 0.0])


@settings(max_examples=50, deadline=None)
@given(arrays(np.float64, st.integers(1, 30)))
def test_normalized_weights_are_a_distribution(w):
    p = md.normalized_weights(w)
    assert p.shape == w.shape
    assert np.all(np.isfinite(p)) and np.all(p >= 0)
    assert p.sum() == pytest.approx(1.0)


def test_local_posterior_mass_by_hand():
    # three particles on a line, 0.03 apart; radius 0.04 links neighbours only
    points = np.array([[0.0, 0.0], [0.03, 0.0], [0.06, 0.0]])
    weights = np.array([0.5, 0.3, 0.2])
    np.testing.assert_allclose(md.local_posterior_mass(points, weights, 0.04), [0.8, 1.0, 0.5])
    # coincident particles (after resampling) count each other
    np.testing.assert_allclose(md.local_posterior_mass(np.zeros((4, 2)), np.full(4, 0.25), 0.01),
                               [1.0] * 4)


def test_local_posterior_mass_skips_non_finite_particles():
    points = np.array([[0.0, 0.0], [np.nan, 0.0], [0.01, 0.0]])
    mass = md.local_posterior_mass(points, np.array([0.25, 0.5, 0.25]), 0.05)
    np.testing.assert_allclose(mass, [0.5, 0.0, 0.5])


def test_local_posterior_mass_blocks_agree():
    rng = np.random.default_rng(3)
    points, w = rng.normal(size=(37, 2)), md.normalized_weights(rng.uniform(size=37))
    np.testing.assert_allclose(md.local_posterior_mass(points, w, 0.7, block=5),
                               md.local_posterior_mass(points, w, 0.7))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 25), st.floats(1e-3, 2.0), st.integers(0, 2**31 - 1))
def test_local_posterior_mass_bounds(m, radius, seed):
    rng = np.random.default_rng(seed)
    points, w = rng.normal(size=(m, 2)), md.normalized_weights(rng.uniform(size=m))
    mass = md.local_posterior_mass(points, w, radius)
    assert np.all(mass >= w - 1e-12) and np.all(mass <= 1 + 1e-12)


def test_local_posterior_mass_bad_arguments():
    with pytest.raises(ValueError, match="points must be"):
        md.local_posterior_mass(np.zeros((3, 2)), np.ones(2), 0.1)
    with pytest.raises(ValueError, match="radius"):
        md.local_posterior_mass(np.zeros((3, 2)), np.ones(3), 0.0)


def test_bin_index():
    np.testing.assert_array_equal(md.bin_index([0.0, 0.1, 0.2, 0.8, 1.0], [0.1, 0.25, 0.5, 0.75]),
                                  [0, 1, 1, 4, 4])
    with pytest.raises(ValueError, match="increasing"):
        md.bin_index([0.5], [0.5, 0.2])

