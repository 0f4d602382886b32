"""The vectorised slab test agrees with dense sampling along each segment."""

import math

import numpy as np

from uwb_placement.core.geometry import Box, BoxArrays


def sampled_hits(starts, ends, box: Box, samples: int = 4001) -> np.ndarray:
    """Brute force: does any of `samples` points along the segment lie in the box?"""
    t = np.linspace(0.0, 1.0, samples)[None, :, None]
    points = starts[:, None] + t * (ends - starts)[:, None]
    local = points - np.array(box.center_m)
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    x, y = c * local[..., 0] + s * local[..., 1], -s * local[..., 0] + c * local[..., 1]
    inside = ((np.abs(x) <= box.half_extents_m[0]) & (np.abs(y) <= box.half_extents_m[1])
              & (np.abs(local[..., 2]) <= box.half_extents_m[2]))
    return inside.any(axis=1)


def test_slab_test_matches_sampling_for_axis_aligned_and_rotated_boxes():
    rng = np.random.default_rng(3)
    boxes = [Box("aligned", (0.0, 0.0, 1.0), (1.0, 0.5, 1.0), 0.0, "metal"),
             Box("rotated", (0.5, -0.5, 1.5), (1.5, 0.1, 1.5), math.radians(30.0), "concrete_wall")]
    starts, ends = rng.uniform(-3, 3, (1500, 3)), rng.uniform(-3, 3, (1500, 3))
    hits = BoxArrays(boxes).segments_hit(starts, ends)
    for column, box in enumerate(boxes):
        expected = sampled_hits(starts, ends, box)
        # Sampling misses only segments that clip a corner by less than a sample step.
        assert (hits[:, column] >= expected).all()
        assert (hits[:, column] != expected).mean() < 0.003
        assert 0.1 < expected.mean() < 0.9  # both outcomes are exercised


def test_segment_ending_short_of_a_box_misses_it():
    boxes = BoxArrays([Box.from_corners("wall", (2.0, -1.0, 0.0), (2.2, 1.0, 3.0), "concrete_wall")])
    starts = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    hits = boxes.segments_hit(starts, np.array([[1.9, 0.0, 1.0], [3.0, 0.0, 1.0]]))
    assert hits[:, 0].tolist() == [False, True]


def test_axis_parallel_segment_beside_a_box_misses_it():
    boxes = BoxArrays([Box.from_corners("box", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), "metal")])
    assert not boxes.segments_hit(np.array([[-1.0, 1.5, 0.5]]), np.array([[2.0, 1.5, 0.5]]))[0, 0]


def test_contains_grows_boxes_by_the_margin():
    boxes = BoxArrays([Box.from_corners("box", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), "metal")])
    points = np.array([[0.5, 0.5, 0.5], [1.05, 0.5, 0.5], [1.2, 0.5, 0.5]])
    assert boxes.contains(points).tolist() == [True, False, False]
    assert boxes.contains(points, margin_m=0.1).tolist() == [True, True, False]
