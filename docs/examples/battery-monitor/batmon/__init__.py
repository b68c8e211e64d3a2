"""A serial battery monitor for pshal: the protocol, the driver and a fake that speaks it."""
