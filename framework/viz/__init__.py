"""Pictures of results (layer 6, above batch): top-down frames and videos of runs, figures of traces, an HTML
report of a bench, and a live view in PyBullet's GUI.

- :mod:`.frames`: a top-down frame of a running simulation (Pillow), :mod:`.video`: GIF/MP4 recordings;
- :mod:`.plots`: trajectory, antigen/concentration timeline and network figures of a decision trace;
- :mod:`.report`: one self-contained HTML page of a results database;
- :mod:`.live`: debug lines and real-time pacing in the GUI (``immunav run --gui``, ``render_mode="human"``).

matplotlib and imageio are imported by the functions that need them.
"""

from __future__ import annotations

from .frames import FrameDrawer, door_ends, draw_frame
from .live import LiveView, Pacer, render_human
from .video import VideoError, VideoRecorder, record_video, write_video

__all__ = [
    "FrameDrawer",
    "draw_frame",
    "door_ends",
    "LiveView",
    "Pacer",
    "render_human",
    "VideoError",
    "VideoRecorder",
    "record_video",
    "write_video",
]
