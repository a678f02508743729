"""The colours of the two designs that every comparison figure shows.

The starting (paper) design and the tuned one keep one colour each in the step, effort, Bode
and Nyquist figures of an FO-PID run, the robot's error-norm and voltage comparisons (the
first two colours of the tab10 cycle), the certification CDFs and the tuning history.
"""

from __future__ import annotations

__all__ = ["STARTING_COLOR", "TUNED_COLOR", "design_color"]

#: The colour of the starting (paper) design in every comparison figure (step, effort, Bode,
#: Nyquist, error norms, voltages, certification, history).
STARTING_COLOR = "tab:blue"
#: The colour of the tuned design in the same figures.
TUNED_COLOR = "tab:orange"


def design_color(name: str) -> str | None:
    """:data:`STARTING_COLOR` for a starting/paper design's label, :data:`TUNED_COLOR` for a
    tuned one's, None for another run (the figure's own cycle)."""
    low = name.lower()
    if low.startswith(("paper", "starting")):
        return STARTING_COLOR
    if low.startswith("tuned"):
        return TUNED_COLOR
    return None
