"""Write rendered frames as a GIF or an MP4 (chosen by the file's suffix)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

VIDEO_SUFFIXES = (".gif", ".mp4")


def write_video(path: Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Write ``frames`` ((H, W, 3) uint8) to ``path`` at ``fps``; returns the path.

    MP4 needs the ``render`` extra (imageio-ffmpeg); frames are padded to even
    sizes, as H.264 requires.
    """
    path = Path(path)
    if path.suffix not in VIDEO_SUFFIXES:
        raise ValueError(f"video file must end in one of {VIDEO_SUFFIXES} (got {path.name!r})")
    if not frames:
        raise ValueError("no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gif":
        import imageio.v3 as iio

        iio.imwrite(path, list(frames), duration=1000.0 / fps, loop=0)
        return path
    import imageio.v2 as iio2

    h, w = frames[0].shape[:2]
    pad = ((0, h % 2), (0, w % 2), (0, 0))
    with iio2.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=1,
                         ffmpeg_log_level="error") as writer:
        for frame in frames:
            writer.append_data(np.pad(frame, pad, mode="edge") if any(p[1] for p in pad)
                               else frame)
    return path
