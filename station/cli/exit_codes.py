"""Exit statuses of the `station` command (documented in the README)."""

OK = 0
INTERNAL = 1  # a bug: reported with a traceback
BAD_INPUT = 2  # bad arguments, configuration, tree id, damaged session or file
DEVICE = 3  # a device is missing, busy or failed
SCAN_INCOMPLETE = 4  # the scan ended without all its views (failed checks or a fault)
QUALITY = 5  # processing ran but a quality check failed
INTERRUPTED = 130  # Ctrl-C; every stop signal gives 128 + its number (SIGTERM 143, SIGHUP 129)
