"""Direct position sensing: the LCD, the table camera, the OpenCV measurement, the timing.

- :mod:`~twin.sensing.display`        the LCD: pixel grid, anti-aliased target, texture upload
- :mod:`~twin.sensing.camera`         offscreen rendering (EGL / OSMesa) and the camera's optics and noise
- :mod:`~twin.sensing.vision`         OpenCV target detection (moments, fit, template, phase)
- :mod:`~twin.sensing.calibration`    camera pixels -> display millimetres, with the display itself
- :mod:`~twin.sensing.timing`         delay, interval and averaging of the measurements (V(z))
- :mod:`~twin.sensing.sensors`        encoder and emulated sensors on that timing
- :mod:`~twin.sensing.camera_sensor`  the rendered camera sensor: display + camera + detector

Sensing knows nothing of controllers; a plant reaches it only through
``true_position_m()`` / ``encoder_position_m()`` and, for the camera, the MuJoCo model
and data it renders.  Imports only the shared leaves.  Nothing is imported here, so
``import twin.sensing.timing`` does not pull in OpenCV or a GL context.
"""
