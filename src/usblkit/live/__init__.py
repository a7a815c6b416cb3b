"""``usblkit live``: streams in, real-time tracks, a recording, a chart and guidance out.

The stages of one live run, in the order a line goes through them (docs/live.md):
:mod:`~usblkit.live.streams` (the input URLs and their reading threads) →
:mod:`~usblkit.live.engine` (``track``'s reader, placement and filter, one line at a time) →
:mod:`~usblkit.live.outputs` (target sentences for a chart plotter, the live GeoJSON) and
:mod:`~usblkit.live.autopilot` (the guidance policies on the live belief, MAVLink to the
autopilot), all run by :mod:`~usblkit.live.session` (the loop and the recording);
:mod:`~usblkit.live.replay` sends a log out as a device would (``usblkit replay``).
"""
