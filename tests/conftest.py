"""Test session set-up: MAVLink 2 before anything imports pymavlink (see mtsp_mav/__init__.py)."""
import os

os.environ["MAVLINK20"] = "1"
os.environ.setdefault("MPLBACKEND", "Agg")
