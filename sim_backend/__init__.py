"""The Stage-like simulator backend: pymunk bodies and contacts, numpy sensors."""
