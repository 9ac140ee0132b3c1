# The simulator as it was before the 2 kHz physics: side-by-side runs (docs/ARCHITECTURE.md)
sim:
  physics_rate_hz: 1000
