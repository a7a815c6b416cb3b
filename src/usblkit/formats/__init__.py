"""File formats at the edge of the package: GIS layers, autopilot missions and field logs.

* :mod:`~usblkit.formats.features`: geographic features built from the local frame.
* :mod:`~usblkit.formats.geojson`, :mod:`~usblkit.formats.kml`: GIS writers (RFC 7946, KML 2.2).
* :mod:`~usblkit.formats.waypoints`: Dubins routes as chord waypoints within a tolerance.
* :mod:`~usblkit.formats.mavlink`: QGroundControl ``.plan`` and ``QGC WPL 110`` missions.
"""
