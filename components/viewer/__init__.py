"""The viewer: ``convert`` and ``core`` are the pure part (bus messages to Foxglove
well-known messages), ``recorder`` the raw half of an MCAP recording, ``node`` the process
(``python -m components.viewer``: a Foxglove WebSocket server and an MCAP recorder),
``layout`` the Foxglove layout shipped as ``layout.json``."""
