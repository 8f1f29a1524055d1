"""The ``softgrasp`` command line: parse, call the library, format."""
