"""The graph launcher: one run of the node graph, every node its own process (scripts/rig.sh).

options (validate the command line) -> nodes (the command lines) -> processes (start, stop by
PID) -> run (watch, hot standby, verdict); progress follows the plant on /diagnostics.
"""
