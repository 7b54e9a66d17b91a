"""Thin click commands, one module per command group.

Convention: each module defines its click commands and lists them in `COMMANDS`; it parses
options, calls a plain function in the stage package, prints (or emits --json) and maps
errors to a non-zero exit code with `fail()`.
"""
