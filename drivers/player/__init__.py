"""Player on the wire: the XDR codec, the `player` driver (a pshal robot backed by a Player
server) and the server behind `pshal serve` (pshal's robots for unmodified Player clients)."""
