"""mocap: low-budget performance capture, from raw device streams to skeletal animation."""

__version__ = "0.1.0"
