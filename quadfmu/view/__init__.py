"""The 3D view: a local web page that shows the quadcopter flying, live or from a result file.

    geometry.py  the vehicle as drawn: arm length, frame, rotor positions and spin (from its parameters)
    feed.py      the latest state of each vehicle, stored by a flight loop, read by the server
    replay.py    result files (scenario runs, mavbridge records, campaign trajectories) as replay data
    server.py    the HTTP server: the page, its scene, the live stream (server-sent events), the replay
    commands.py  `quadfmu view RESULT` and `quadfmu run SCENARIO --view`
    static/      the page (index.html, view.js, view.css) and three.js, shipped inside the package

Nothing is fetched from the network when the page loads (docs/view.md).
"""
