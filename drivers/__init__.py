"""Drivers for real devices (P2OS, SICK LMS200, ACTS), the laser-beacon fiducial, log replay,
and the fake devices that speak the same bytes."""
