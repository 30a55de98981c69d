"""From a raw take to a Motion of the thesis performer: per-device solvers and one timeline."""
