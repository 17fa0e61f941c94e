"""Playback in the browser (meshcat) and the PNG plots.

The scene is rebuilt from the run folder alone (:mod:`ffplanner.viz.run_model`): the
URDF the run names is loaded again with Pinocchio and every node's joint placements come
from forward kinematics of ``result.q`` (minimal coordinates) or from the bodies' planar
poses (absolute coordinates). :mod:`ffplanner.viz.scene` draws the robot (its URDF
visuals, or link geometry between the joint frames), each output's desired and achieved
markers, loop closures and the animation over the whole horizon. :mod:`ffplanner.viz.page`
writes the self-contained ``playback.html`` (no network, no server);
:mod:`ffplanner.viz.server` serves the same scene to meshcat's live viewer
(``ffplanner view``). :mod:`ffplanner.viz.plots` writes the PNG figures.

meshcat, tornado and Pinocchio are imported lazily.
"""
