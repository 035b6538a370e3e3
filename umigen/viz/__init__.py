"""Pictures of episodes, headless: point clouds coloured by segment, boxes, camera frustum, a timeline.

``canvas`` projects and splats points with a depth test (numpy + Pillow, no display); ``layers`` holds
what one frame shows; ``render`` draws panels, the timeline and whole figures; ``video`` writes GIF/MP4;
``files`` writes PLY and rerun ``.rrd`` files; ``grid`` is the box-picking view with a coordinate grid;
``heatmap`` draws an evaluation report's success rates; ``generation_view`` asks the generator for a
source's segment labels and what VAO removed (the one module that knows generation internals).
"""

from umigen.viz.layers import FrameLayers, Timeline
from umigen.viz.palette import OBJECT_COLOURS, REMOVED, ROBOT_COLOUR, STATIC_COLOUR, segment_colours
from umigen.viz.render import render_figure, render_panel

__all__ = [
    "OBJECT_COLOURS",
    "REMOVED",
    "ROBOT_COLOUR",
    "STATIC_COLOUR",
    "FrameLayers",
    "Timeline",
    "render_figure",
    "render_panel",
    "segment_colours",
]
