"""Path tracking: one short file per tracker, a common interface, and the plan follower.

- ``base``: ``Controller.steer(state, ref, dt) -> (steering_angle, speed)``, ``VehicleState``, ``PathRef``
- ``zhou``: the seed paper's piecewise law, eqs. (7)-(12), with a correct reverse
- ``pure_pursuit``: speed-scheduled look-ahead, forward and reverse
- ``stanley``: front-axle Stanley, forward only
- ``lqr``: delay-aware LQR (steering-lag state, latency-compensating predictor)
- ``path``: a leg as a polyline with windowed projection; ``follower``: legs, cusps, pre-steer, progress
- ``speed``: speed profile of a leg from the rate at which its curvature changes
- ``estimator``: dead reckoning between fixes; ``stack``: NMEA in, command out; ``registry``: names
"""
