"""What every other package shares and nothing else owns: the config models' base (``core.config``), the names of
the robot's frames (``core.frames``), the one cut type every stage shares (``core.cut``) and the observer points'
registry (``core.observers``). It imports no other package of the project."""
