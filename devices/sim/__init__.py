"""Simulated twins of the devices: the same driver code above an emulated transport."""
