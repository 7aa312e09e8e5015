"""Watching a run: the live Foxglove server, the Foxglove layout, the browser viewer (``view``)
and the terminal escaping of what a peer sends."""
