"""The one MP4 writer: frames to H.264 through mediapy, with imageio-ffmpeg's ffmpeg binary.

The binary comes with the ``imageio-ffmpeg`` wheel, so videos work on a bare machine without a
system ffmpeg. Both are imported only when a video is written.
"""

from __future__ import annotations

from pathlib import Path

VIDEO_SUFFIXES = (".mp4", ".m4v", ".mov")
"""File endings ffmpeg writes as H.264 in an MP4 container."""


def check_mp4_path(path: str | Path, hint: str = "") -> Path:
    """``path`` as a :class:`~pathlib.Path` if it ends in one of :data:`VIDEO_SUFFIXES`, else a
    ``ValueError`` that names it (and adds ``hint``, e.g. what to do instead).

    Callers that render for a long time check their path with this before they start.
    """
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(
            f"video file {path} must end in .mp4 (H.264 through ffmpeg)"
            + (f"; {hint}" if hint else "")
        )
    return path


def write_mp4(path: str | Path, frames, fps: float) -> Path:
    """Write ``frames`` ((T, H, W, 3) uint8, or a list of (H, W, 3) frames) as an MP4.

    Args:
        path: output file (.mp4, .m4v or .mov); parent folders are created.
        frames: the images, in order; H and W must be even (H.264).
        fps: frames per second of the video.

    Returns:
        The path written.
    """
    path = check_mp4_path(path)
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    path.parent.mkdir(parents=True, exist_ok=True)
    mediapy.write_video(path, frames, fps=fps)
    return path
