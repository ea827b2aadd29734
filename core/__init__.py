"""What every other package shares and nothing else owns: the config models' base (``core.config``) and the names of
the robot's frames (``core.frames``). It imports no other package of the project."""
