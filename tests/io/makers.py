"""Writers of small fixtures in each supported third-party layout (tests only)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

from dovsg.io import NativeScanWriter
from dovsg.types import RGBDFrame


def _png16(path: Path, depth_m: np.ndarray, scale: float) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.round(depth_m * scale).astype(np.uint16)).save(path)


def _rgb(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(rgb).save(path, quality=95)


def write_7scenes(root: Path, frames: list[RGBDFrame]) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    np.savetxt(root / "camera-intrinsics.txt", frames[0].intrinsics.matrix)
    for k, f in enumerate(frames):
        _rgb(root / f"frame-{k:06d}.color.png", f.rgb)
        _png16(root / f"frame-{k:06d}.depth.png", f.depth, 1000.0)
        np.savetxt(root / f"frame-{k:06d}.pose.txt", f.pose)
    return root


def write_tum(root: Path, frames: list[RGBDFrame], with_intrinsics: bool = True) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    rgb_lines, depth_lines, gt_lines = ["# color images"], ["# depth maps"], ["# ground truth"]
    for k, f in enumerate(frames):
        t = 1305031102.0 + k / 30.0
        _rgb(root / "rgb" / f"{t:.6f}.png", f.rgb)
        _png16(root / "depth" / f"{t + 0.004:.6f}.png", f.depth, 5000.0)
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        depth_lines.append(f"{t + 0.004:.6f} depth/{t + 0.004:.6f}.png")
        q = Rotation.from_matrix(f.pose[:3, :3]).as_quat()
        tx, ty, tz = f.pose[:3, 3]
        gt_lines.append(f"{t + 0.001:.6f} {tx} {ty} {tz} {q[0]} {q[1]} {q[2]} {q[3]}")
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    (root / "groundtruth.txt").write_text("\n".join(gt_lines) + "\n")
    if with_intrinsics:
        np.savetxt(root / "camera-intrinsics.txt", frames[0].intrinsics.matrix)
    return root


def write_replica(root: Path, frames: list[RGBDFrame]) -> Path:
    res = root / "results"
    res.mkdir(parents=True, exist_ok=True)
    for k, f in enumerate(frames):
        _rgb(res / f"frame{k:06d}.jpg", f.rgb)
        _png16(res / f"depth{k:06d}.png", f.depth, 6553.5)
    np.savetxt(root / "traj.txt", np.stack([f.pose.reshape(-1) for f in frames]))
    i = frames[0].intrinsics
    cam = {"w": i.width, "h": i.height, "fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy}
    (root / "cam_params.json").write_text(json.dumps({"camera": {**cam, "scale": 6553.5}}))
    return root


def write_scannet(root: Path, frames: list[RGBDFrame]) -> Path:
    for sub in ("color", "depth", "pose", "intrinsic"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    k4 = np.eye(4)
    k4[:3, :3] = frames[0].intrinsics.matrix
    np.savetxt(root / "intrinsic" / "intrinsic_depth.txt", k4)
    for k, f in enumerate(frames):
        big = np.repeat(np.repeat(f.rgb, 2, axis=0), 2, axis=1)  # colour at twice the size
        _rgb(root / "color" / f"{k}.jpg", big)
        _png16(root / "depth" / f"{k}.png", f.depth, 1000.0)
        np.savetxt(root / "pose" / f"{k}.txt", f.pose)
    return root


def write_release(root: Path, frames: list[RGBDFrame]) -> Path:
    for sub in ("rgb", "depth", "poses"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    i = frames[0].intrinsics
    meta = {"w": i.width, "h": i.height, "K": i.matrix.reshape(-1).tolist(), "length": len(frames)}
    (root / "metadata.json").write_text(json.dumps(meta))
    for k, f in enumerate(frames):
        _rgb(root / "rgb" / f"{k:06d}.jpg", f.rgb)
        np.save(root / "depth" / f"{k:06d}.npy", np.round(f.depth * 1000).astype(np.uint16))
        np.savetxt(root / "poses" / f"{k:06d}.txt", f.pose)
    return root


def write_native(root: Path, frames: list[RGBDFrame], masks=None) -> Path:
    with NativeScanWriter(root) as w:
        for k, f in enumerate(frames):
            w.add(f, gt_mask=None if masks is None else masks[k])
        if masks is not None:
            w.set_gt_instances({1: {"label": "floor"}, 3: {"label": "table"}})
    return root


WRITERS = {
    "7scenes": write_7scenes,
    "tum": write_tum,
    "replica": write_replica,
    "scannet": write_scannet,
    "dovsg-release": write_release,
    "native": write_native,
}
# depth quantisation of each layout (metres)
DEPTH_TOL = {
    "7scenes": 6e-4,
    "tum": 2e-4,
    "replica": 2e-4,
    "scannet": 6e-4,
    "dovsg-release": 6e-4,
    "native": 6e-4,
}
LOSSY_COLOUR = {"replica", "scannet", "dovsg-release"}
