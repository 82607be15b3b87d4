"""The real Kawada NEXTAGE OPEN behind the driver interface: rosbridge link, hrpsys goals, camera."""
