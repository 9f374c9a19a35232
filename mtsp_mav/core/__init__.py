"""The pure core: values, geometry, timing, planners, mission translation and the loop's decisions.
No event loop, sockets, processes, files or printing (tests/test_import_rules.py keeps it so)."""
