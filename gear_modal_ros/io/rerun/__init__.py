"""The monitor's Rerun recording (.rrd, rerun-sdk 0.41): what it holds and how it is written.

Submodules:

- ``logger``: :class:`RerunLogger`, the monitor's interface to the recording; it delegates
  to the collaborators below.
- ``blueprint``: :func:`blueprint`, the default layout of the viewer.
- ``campbell``: the Campbell diagram: :class:`CampbellAxes` (scene geometry), the mesh-order
  lines (:data:`MESH_ORDERS`), the zone bands, the legend and the operating point.
- ``shapes``: the mode shapes over the DOFs.
- ``tables``: the markdown zone tables.
- ``series``: the NF series (per mode, harmonic, stage, cross-stage pair), thresholds, speed.
- ``events``: the level lanes and the text logs (level changes, zone and session events).
- ``parts``: the recording's .rrd parts: opening, log time, flushes, rotation, finishing
  (:func:`finish_part`) and the ``rerun`` CLI (:func:`rerun_cli`).
- ``style``: the colours and mode labels every view shares.

Nothing here imports the rerun SDK at import time: it is imported when a recording opens
(after the SDK's log filter is set, :func:`.parts.quiet_footer_warning`).
"""
from .blueprint import blueprint
from .campbell import MESH_ORDERS, CampbellAxes
from .logger import RerunLogger
from .parts import finish_part, rerun_cli

__all__ = ['RerunLogger', 'blueprint', 'CampbellAxes', 'MESH_ORDERS', 'finish_part',
           'rerun_cli']
