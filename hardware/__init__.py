"""Hardware interfaces (Arm, Shears, Camera, Clock) and the real-robot adapters."""
