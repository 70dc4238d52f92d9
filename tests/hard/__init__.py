"""The hard-case suite (issue 13): numerically hard inputs and faults, each with the stable behaviour asserted."""
