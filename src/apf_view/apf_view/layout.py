"""The Foxglove layout shipped with the bridge (``share/apf_view/foxglove/apf_view_layout.json``).

Built with the SDK's own layout types (``foxglove.layouts``), so the file has the format the
Foxglove app imports: camera with the detector's drawing, 3D view of the planner's markers and the
odometry in ``odom``, plots of the three forces and the distance, the planner's state over time,
its status message, the e-stop and the diagnostics. Regenerate after a change::

    python -m apf_view.layout > src/apf_view/foxglove/apf_view_layout.json
"""
from __future__ import annotations

import errno
import json
import sys
from collections.abc import Sequence

import foxglove.layouts as fl

from apf_common import cli

PROG = 'python -m apf_view.layout'


def build_layout() -> fl.Layout:
    """The layout; topic names as the bridge serves them in the root namespace."""
    camera = fl.ImagePanel(title='Camera with detections', config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic='/apf/debug_image')))
    three_d = fl.ThreeDeePanel(title='Markers, path and odometry (odom)', config=fl.ThreeDeeConfig(
        fixed_frame='odom', follow_tf='odom', layers={'grid': fl.BaseRendererGridLayerSettings()},
        topics={
            '/apf/markers': fl.BaseRendererRosMarkerTopicSettings(visible=True),
            '/odom': fl.BaseRendererPoseTopicSettings(visible=True, type='arrow'),
        }))
    forces = fl.PlotPanel(title='Forces (odom)', config=fl.PlotConfig(show_legend=True, paths=[
        fl.PlotSeries(value=f'/apf/status.{force}.{axis}', label=f'{force} {axis}')
        for force in ('attractive', 'repulsive', 'total') for axis in ('x', 'y')]))
    distance = fl.PlotPanel(title='Distance to the target [m]', config=fl.PlotConfig(paths=[
        fl.PlotSeries(value='/apf/status.distance_to_goal', label='distance')]))
    states = fl.StateTransitionsPanel(title='Planner state', config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value='/apf/status.state', label='state')]))
    status = fl.RawMessagesPanel(title='Planner status', config=fl.RawMessagesConfig(
        topic_path='/apf/status'))
    estop = fl.IndicatorPanel(title='E-stop', config=fl.IndicatorConfig(
        path='/base/state.estop', style='background', fallback_label='no e-stop',
        fallback_color='#1a9e3a', rules=[fl.IndicatorRule(raw_value='true', operator='=',
                                                           color='#b42318',
                                                           label='E-STOP latched')]))
    diagnostics = fl.DiagnosticsSummaryPanel(config=fl.DiagnosticsSummaryConfig(
        topic_to_render='/diagnostics'))

    def split(direction: str, *items: tuple[float, fl.BasePanel | fl.SplitContainer]
              ) -> fl.SplitContainer:
        return fl.SplitContainer(direction=direction,  # type: ignore[arg-type]
                                 items=[fl.SplitItem(proportion=p, content=c) for p, c in items])

    return fl.Layout(content=split(
        'row',
        (1.0, split('column', (1.2, camera), (1.0, forces), (0.6, distance))),
        (1.2, three_d),
        (0.9, split('column', (0.7, states), (1.2, status), (0.3, estop), (0.8, diagnostics)))))


def layout_json() -> str:
    """The layout as the shipped, indented JSON text."""
    return json.dumps(json.loads(build_layout().to_json()), indent=2) + '\n'


@cli.guard_main(PROG)
def main(argv: Sequence[str] | None = None) -> int:
    """Print the layout JSON (no options; an unwritable stdout is a one-line error, status 2)."""
    cli.Parser(prog=PROG, description=__doc__.split('\n')[0]).parse_args(argv)
    if sys.stdout is None:
        raise OSError(errno.EBADF, 'standard output is closed: redirect it to the layout file')
    sys.stdout.write(layout_json())
    return 0


if __name__ == '__main__':
    sys.exit(main())
