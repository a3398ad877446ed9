"""Off-screen rendering: headless frames are real images with the vehicle in them, coloured by
utilisation, and videos have the slow-motion frame count."""

from __future__ import annotations

import numpy as np
import pytest

from tensegrity_mj.analytic.solver import simulate
from tensegrity_mj.frames import parse_attitude
from tensegrity_mj.network import build_tensegrity
from tensegrity_mj.scenario import drop_scenario, wall_scenario
from tensegrity_mj.spec import load_spec
from tensegrity_mj.viz import render

W, H = 160, 120


@pytest.fixture(scope="module")
def wall_traj():
    spec = load_spec("reference_wall")
    return simulate(
        build_tensegrity(spec), wall_scenario(spec, attitude=parse_attitude("yaw=-90,roll=45"))
    )


def _uniform_utilisation(traj, ratio: float) -> dict:
    """Every member and joint at the same utilisation: the whole vehicle has one colour."""
    return {
        "member": np.full(traj.member_tension.shape, ratio),
        "joint": np.full(traj.joint_moment.shape, ratio),
    }


def _centre(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    return img[h // 4 : 3 * h // 4, w // 4 : 3 * w // 4].astype(int)


def test_ratio_colour_scale():
    rgb = render.ratio_colour(np.array([0.0, 0.5, 1.0, 1.5]))
    assert rgb[0, 1] > 2 * rgb[0, 0]  # green
    assert rgb[1, 0] > 0.8 and rgb[1, 1] > 0.8  # yellow
    assert rgb[2, 0] > 4 * rgb[2, 1]  # red
    assert rgb[3, 2] > 0.5 and rgb[3, 1] < 0.3  # magenta beyond the limit
    # Monotone from green to red on [0, 1]: red rises, green never rises past yellow.
    r = render.ratio_colour(np.linspace(0, 1, 21))
    assert np.all(np.diff(r[:, 0]) >= -1e-12)
    assert np.all(np.diff(r[10:, 1]) <= 1e-12)


def test_frame_is_real_image_with_vehicle_in_the_middle(wall_traj):
    t = 0.5 * wall_traj.t[-1]
    green = render.render_frame(
        wall_traj, t, width=W, height=H, utilisation=_uniform_utilisation(wall_traj, 0.0)
    )
    empty = render.render_frame(wall_traj, t, width=W, height=H, show_vehicle=False)
    assert green.shape == (H, W, 3) and green.dtype == np.uint8
    assert green.std() > 10.0 and empty.std() > 5.0  # not blank: floor, wall and shading
    diff = np.abs(_centre(green) - _centre(empty)).sum(axis=2)
    changed = (diff > 30).mean()
    assert 0.02 < changed < 0.9  # the vehicle covers part of the centre
    c = _centre(green)
    is_green = (c[..., 1] > c[..., 0] + 40) & (c[..., 1] > c[..., 2] + 40)
    assert is_green.mean() > 0.01  # rods and strings drawn in the zero-load colour
    e = _centre(empty)
    assert ((e[..., 1] > e[..., 0] + 40) & (e[..., 1] > e[..., 2] + 40)).mean() < 1e-3


def test_colour_follows_utilisation(wall_traj):
    t = 0.5 * wall_traj.t[-1]
    red = _centre(
        render.render_frame(
            wall_traj, t, width=W, height=H, utilisation=_uniform_utilisation(wall_traj, 1.0)
        )
    )
    is_red = (red[..., 0] > red[..., 1] + 60) & (red[..., 0] > red[..., 2] + 60)
    is_green = (red[..., 1] > red[..., 0] + 40) & (red[..., 1] > red[..., 2] + 40)
    assert is_red.mean() > 0.01 and is_green.mean() < 1e-3


def test_drop_frame_has_ground_and_camera_follows():
    spec = load_spec("experimental_vehicle")
    traj = simulate(build_tensegrity(spec), drop_scenario(spec, height_m=1.0))
    util = _uniform_utilisation(traj, 0.0)
    with render.TrajectoryRenderer(traj, W, H, util) as r:
        first = r.frame(traj.t[0], overlay="")
        # Move the whole trajectory 0.3 m sideways: a following camera sees the same picture of the
        # vehicle (the ground checker may shift below it).
        r.sampler.traj.x = traj.x + np.array([0.3, 0.0, 0.0])
        r.traj.dense = None
        moved = r.frame(traj.t[0], overlay="")
    g1 = first[..., 1].astype(int) > first[..., 0] + 40
    g2 = moved[..., 1].astype(int) > moved[..., 0] + 40
    assert g1.mean() > 0.01
    assert (g1 & g2).sum() > 0.8 * g1.sum()


def test_video_has_slow_motion_frame_count(wall_traj, tmp_path):
    imageio = pytest.importorskip("imageio.v3")
    slowmo, fps = 20.0, 30
    out = render.render_trajectory(
        wall_traj,
        tmp_path / "clip.mp4",
        slowmo=slowmo,
        fps=fps,
        width=W,
        height=H,
        utilisation=_uniform_utilisation(wall_traj, 0.2),
    )
    frames = imageio.imread(out, plugin="pyav") if _has_pyav() else imageio.imread(out)
    expected = int(np.floor((wall_traj.t[-1] - wall_traj.t[0]) * slowmo * fps)) + 1
    assert frames.shape[0] == expected
    assert frames.shape[1:] == (H, W, 3)
    assert frames[-1].std() > 10.0
    assert render.last_render_stats["frames"] == expected


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def test_bad_video_options_name_the_field(wall_traj, tmp_path):
    with pytest.raises(ValueError, match="slowmo"):
        render.render_trajectory(wall_traj, tmp_path / "x.mp4", slowmo=-1.0)
    with pytest.raises(ValueError, match="even"):
        render.render_trajectory(wall_traj, tmp_path / "x.mp4", width=161, height=120)


def test_mujoco_and_analytic_drops_render_alike():
    """Both backends' trajectories of the same drop draw the vehicle in the same place."""
    from tensegrity_mj.sim import simulate as simulate_mujoco

    spec = load_spec("experimental_vehicle")
    net = build_tensegrity(spec)
    scen = drop_scenario(spec, height_m=1.0)
    frames = []
    for traj in (simulate(net, scen), simulate_mujoco(net, scen)):
        t = 0.5 * min(traj.t[-1], 2e-3)
        img = render.render_frame(
            traj, t, width=W, height=H, utilisation=_uniform_utilisation(traj, 0.0)
        )
        frames.append(
            (img[..., 1].astype(int) > img[..., 0] + 40)
            & (img[..., 1].astype(int) > img[..., 2] + 40)
        )
    a, b = frames
    assert a.mean() > 0.01
    assert (a & b).sum() > 0.8 * max(a.sum(), b.sum())
