"""Pictures of the fleet.

* ``log``: LCM logs read (with what is wrong with a bad one) and written;
* ``model``: the fleet model, LCM events in, JSON-able pictures out (pure);
* ``scene``: the map and zones a run is drawn on;
* ``render``: ``dirac render`` (PNG, GIF, MP4 with matplotlib);
* ``server`` and ``static/``: ``dirac viz``, the page and its WebSocket;
* ``paths``, ``run``: pictures of planned and launched runs.
"""
