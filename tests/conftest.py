"""Test session set-up: MAVLink 2 before anything imports pymavlink (see mtsp_mav/__init__.py)."""
import os
import tempfile

os.environ["MAVLINK20"] = "1"
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ["MTSP_MAV_STATE_DIR"] = tempfile.mkdtemp(prefix="mtsp-mav-state-")   # signing timestamps: not ~
