"""Colour-to-depth registration: a two-camera sensor becomes one aligned frame."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.fixtures import orbit_poses, render
from dovsg.slam.reloc.registration import (
    SEVEN_SCENES_KINECT,
    ColourCalibration,
    colour_lookup,
    register_colour_to_depth,
)
from dovsg.types import Intrinsics, RGBDFrame

DEPTH_INTR = Intrinsics(176.0, 176.0, 96.0, 72.0, 192, 144)
COLOUR_INTR = Intrinsics(158.0, 158.0, 96.0, 72.0, 192, 144)  # wider, like a Kinect's colour


def offset(tx: float) -> np.ndarray:
    t = np.eye(4)
    t[0, 3] = tx
    return t


def two_camera_frame(calib: ColourCalibration) -> tuple[RGBDFrame, np.ndarray]:
    """Depth from the depth camera, colour from the colour camera; and the aligned truth."""
    depth_pose = orbit_poses(8)[1]
    colour_pose = depth_pose @ np.linalg.inv(calib.depth_to_colour)
    rgb_colour, _, _ = render(colour_pose, calib.colour)
    rgb_truth, depth, _ = render(depth_pose, DEPTH_INTR)
    return RGBDFrame(rgb_colour, depth, DEPTH_INTR, depth_pose, "f", 0), rgb_truth


def test_registered_colour_matches_the_colour_seen_from_the_depth_camera() -> None:
    calib = ColourCalibration(COLOUR_INTR, offset(-0.025))
    frame, truth = two_camera_frame(calib)
    registered = register_colour_to_depth(frame, calib)
    valid = registered.depth > 0
    assert valid.mean() > 0.95  # the colour camera sees everything the depth camera does
    err = np.abs(registered.rgb.astype(int) - truth.astype(int)).max(axis=2)
    naive = np.abs(frame.rgb.astype(int) - truth.astype(int)).max(axis=2)
    # the textured render differs by resampling only (bilinear, at texture edges); read as
    # one aligned frame, the colour camera's image is off nearly everywhere
    assert np.median(err[valid]) <= 5
    assert np.mean(err[valid] > 40) < 0.08
    assert np.median(naive[valid]) >= 4 * max(np.median(err[valid]), 1)
    assert np.mean(naive[valid] > 40) > 4 * np.mean(err[valid] > 40)
    # depth, pose and intrinsics are the depth camera's, untouched
    np.testing.assert_array_equal(registered.depth[valid], frame.depth[valid])
    assert registered.intrinsics == DEPTH_INTR
    assert frame.pose is not None and registered.pose is not None
    np.testing.assert_array_equal(registered.pose, frame.pose)
    assert registered.meta["colour_registered"] is True


def test_identity_calibration_keeps_the_image() -> None:
    calib = ColourCalibration(DEPTH_INTR, np.eye(4))
    frame, _ = two_camera_frame(calib)
    registered = register_colour_to_depth(frame, calib)
    np.testing.assert_array_equal(registered.rgb, frame.rgb)
    np.testing.assert_array_equal(registered.depth, frame.depth)


def test_lookup_follows_depth_parallax_and_drops_pixels_outside_the_colour_image() -> None:
    # colour camera 10 cm to the side: near points shift more than far ones
    calib = ColourCalibration(DEPTH_INTR, offset(-0.1))
    depth = np.full((144, 192), 2.0, np.float32)
    depth[:, :96] = 1.0
    x, _, valid = colour_lookup(depth, DEPTH_INTR, calib)
    assert valid.all()
    shift = x - np.arange(192)[None, :]
    assert shift[0, 10] == pytest.approx(-17.6, abs=1e-3)  # f * tx / z at 1 m
    assert shift[0, 150] == pytest.approx(-8.8, abs=1e-3)  # and at 2 m
    rgb = np.full((144, 192, 3), 100, np.uint8)
    frame = RGBDFrame(rgb, depth, DEPTH_INTR, None, "f", 0)
    registered = register_colour_to_depth(frame, calib)
    assert (registered.depth[:, :17] == 0).all() and (registered.depth[:, 19:] > 0).all()


def test_calibration_must_match_the_colour_image_size() -> None:
    frame, _ = two_camera_frame(ColourCalibration(COLOUR_INTR, np.eye(4)))
    with pytest.raises(ValueError, match="640x480"):
        register_colour_to_depth(frame, SEVEN_SCENES_KINECT)
