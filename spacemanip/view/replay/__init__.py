"""A 3D replay of a run in one self-contained HTML file (three.js, inlined), and its video for slides.

:func:`write_replay` writes the page; :func:`write_video` an MP4 or GIF
drawn with matplotlib.  ``Result.animate`` and ``spacemanip animate`` call
them.
"""

from spacemanip.view.replay.page import write_replay
from spacemanip.view.replay.scene import body_poses, body_shapes, scene_data
from spacemanip.view.replay.video import write_video

__all__ = ["body_poses", "body_shapes", "scene_data", "write_replay", "write_video"]
