"""The project's own error type. Every failure that the library detects in its input (a file, a setting, a capture)
is a subclass of SmplxliteError, whose message names the file, camera, frame or key and what was expected; any other
exception escaping a reader or a stage is a bug of the project (the fuzzed readers of tests/test_fuzz_readers.py hold
the readers to that). It is a ValueError, so that callers that caught ValueError keep working."""

from __future__ import annotations


class SmplxliteError(ValueError):
    """A problem of the input or the settings, detected and explained; the message names where and what."""
