"""One module per ``mocap`` command: it parses, calls the application, reports.

Each module defines ``command`` (a click command); ``mocap_cli.cli`` loads a
module only when its command runs.
"""
