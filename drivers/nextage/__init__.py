"""The real Kawada NEXTAGE OPEN behind the driver interface.

The rosbridge link, hrpsys goals and the camera.
"""
