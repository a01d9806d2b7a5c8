"""twin: a physics-based digital twin of a Direct Position Sensing XY table.

The pieces, from low to high (a low layer never imports a high one):

- :mod:`twin.scenario`      typed scenario, TOML loading and validation
- :mod:`twin.trajectories`  references known a priori
- :mod:`twin.lti`           discrete transfer functions and ARX identification
- :mod:`twin.table`         the MuJoCo XY table with machine errors and encoders
- :mod:`twin.sensors`       encoder / emulated / camera measurement with delay and interval
- :mod:`twin.control`       PI, Smith and modified Smith predictors
- :mod:`twin.loop`          the one simulation loop where they meet
- :mod:`twin.metrics`, :mod:`twin.recording`, :mod:`twin.cli`
"""

__version__ = "0.1.0"
