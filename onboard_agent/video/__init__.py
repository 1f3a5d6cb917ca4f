"""The mower's camera: sources (a V4L2 device, or a generated picture in simulation) and the streamer that
publishes their JPEG frames over the fleet link while someone watches (see streamer.py)."""
