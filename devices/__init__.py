"""Device drivers and their simulated twins.

Each driver yields ``(host_time_ns, device_time, payload)`` samples and knows
nothing of skeletons; nothing here imports the rest of mocap.
"""
