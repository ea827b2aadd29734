"""How a mission ends, and the exit status each ending gives the command line (the README's exit-code table)."""

from __future__ import annotations

OUTCOMES = {
    "completed": "every region processed and every planned cut made",
    "completed_with_misses": "the mission ran to its end, but cuts were missed or no pruning region was found",
    "aborted": "the safe stop ended it: an e-stop, an arm fault or a step that failed",
    "stopped": "the operator, SIGINT or SIGTERM stopped it safely",
    "timeout": "robot time ran beyond mission.timeout_s (time paused excluded); stopped safely",
    "failed": "an internal error; stopped safely",
}
FINISHED = ("completed", "completed_with_misses")  # the mission ran to its end
EXIT_OK, EXIT_STOPPED, EXIT_BAD_INPUT, EXIT_MISSES = 0, 1, 2, 3


def exit_code(outcome: str) -> int:
    """0: the vine was pruned (``completed``); 3: it ran to its end with misses; 1: it stopped before its end (2 is
    bad input, refused before the arm moved)."""
    return {"completed": EXIT_OK, "completed_with_misses": EXIT_MISSES}.get(outcome, EXIT_STOPPED)
