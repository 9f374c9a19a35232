"""Mock autopilots and target emitters that speak real MAVLink 2 over UDP (SITL stand-ins).

Independent of mtsp_mav's link and mission code: only mtsp_mav.core.scenario and
mtsp_mav.core.geodesy are used. Entry points: ``MockFleet`` (in-process, see fleet.py) and
``python -m sitl_mocks`` (see __main__.py). Clock API: clock.py.
"""
from .clock import SimClock, Timer
from .config import SimConfig, sim_config, target_sysid_of
from .faults import LinkFaults
from .fleet import Endpoint, MockFleet, parse_udp_address
from .mission_server import Item, MissionServer
from .vehicle import VehicleParams, VehicleSim, VehicleSnapshot

__all__ = ["SimClock", "Timer", "SimConfig", "sim_config", "target_sysid_of", "LinkFaults", "Endpoint", "MockFleet",
           "parse_udp_address", "Item", "MissionServer", "VehicleParams", "VehicleSim", "VehicleSnapshot"]
