"""File formats at the edge of the package: GIS layers, autopilot missions and field logs.

* :mod:`~usblkit.formats.features`: geographic features built from the local frame.
* :mod:`~usblkit.formats.geojson`, :mod:`~usblkit.formats.kml`: GIS writers (RFC 7946, KML 2.2).
* :mod:`~usblkit.formats.layers`: the layers of a route and of post-processed tracks.
* :mod:`~usblkit.formats.waypoints`: Dubins routes as chord waypoints within a tolerance.
* :mod:`~usblkit.formats.mavlink`: QGroundControl ``.plan`` and ``QGC WPL 110`` missions.
* :mod:`~usblkit.formats.exports`: a route as one of those files, by suffix.
* :mod:`~usblkit.formats.nmea`, :mod:`~usblkit.formats.evologics`: sentences of USBL/GNSS logs
  (pynmea2 with custom ``THS`` and ``$PSIMSSB`` types; EvoLogics S2C ``USBLLONG``/``USBLANGLES``).
* :mod:`~usblkit.formats.fieldlog`: a log read into USBL fixes in the local frame.
* :mod:`~usblkit.formats.logwriter`, :mod:`~usblkit.formats.missionlog`: a simulated mission
  written as such a log (and as GIS layers).
"""
