"""Errors of the device drivers: what went wrong and what the user can do."""


class DeviceError(Exception):
    """A device cannot be found, opened or used; the message says what to do."""


class DeviceGone(DeviceError):
    """The device disappeared mid-take (unplugged, powered off)."""
