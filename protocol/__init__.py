"""The wire contract shared by the backend and the onboard agent.

Only what both sides must agree on lives here: the Zenoh key expressions, the message models and the
local metric frame in which plans and poses are exchanged. Nothing else is shared between the two sides.
"""
