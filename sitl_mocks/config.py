"""Schema of the scenario's ``sim:`` section, which belongs to the mocks.

``sim_config(scenario, source=..., base_dir=...)`` validates ``scenario.sim`` and returns
a frozen ``SimConfig``; any problem raises ``mtsp_mav.core.scenario.ScenarioError`` with one
line naming the field (``sim.targets.A.track[1].t: ...``). The README's section "Mock
autopilots and targets" has the schema with an example.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Annotated, Literal

from mtsp_mav.core.scenario import (MAX_ALTITUDE_M, MAX_DISTANCE_M, MAX_SPEED_MPS, MAX_TIME_S, Scenario, ScenarioError,
                               describe_error)
from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError, field_validator, model_validator

# Bounded as the scenario's quantities are (mtsp_mav.core.scenario): positions and lengths within
# 1,000 km, times within 1e6 s, rates, speeds and altitudes within 1e4, velocities within
# 300 m/s, so no mock field overflows what it is sent in (ADS-B speed is uint16 cm/s).
Num = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_DISTANCE_M, le=MAX_DISTANCE_M)]
Pos = Annotated[float, Field(allow_inf_nan=False, gt=0, le=MAX_ALTITUDE_M)]
NonNeg = Annotated[float, Field(allow_inf_nan=False, ge=0, le=MAX_TIME_S)]
Prob = Annotated[float, Field(allow_inf_nan=False, ge=0, lt=1)]
Velocity = Annotated[float, Field(allow_inf_nan=False, ge=-MAX_SPEED_MPS, le=MAX_SPEED_MPS)]
Point = tuple[Num, Num]
MIN_PHYSICS_DT_S = 1e-3      # finer steps make the physics loop unable to keep up: it would never end

REJECT_NAMES = {"error": 1, "unsupported_frame": 2, "unsupported": 3, "no_space": 4, "invalid": 5,
                "invalid_sequence": 13, "denied": 14, "operation_cancelled": 15}


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class LinkFaultsCfg(_Model):
    """Per-link datagram faults (both directions); latency and jitter in wall seconds."""

    loss: Prob = 0.0
    duplicate: Prob = 0.0
    reorder: Prob = 0.0
    latency: Annotated[float, Field(allow_inf_nan=False, ge=0, le=10)] = 0.0
    jitter: Annotated[float, Field(allow_inf_nan=False, ge=0, le=10)] = 0.0


class VehicleFaultsCfg(LinkFaultsCfg):
    """Link faults plus the vehicle's own: upload rejection, silence, lost link (sim seconds)."""

    reject_upload: Literal[tuple(REJECT_NAMES)] | Annotated[int, Strict(), Field(ge=1, le=15)] | None = None  # type: ignore[valid-type]
    heartbeat_stop_at: NonNeg | None = None
    link_lost_at: NonNeg | None = None

    @property
    def reject_result(self) -> int | None:
        r = self.reject_upload
        return REJECT_NAMES[r] if isinstance(r, str) else r


class VehicleCfg(_Model):
    max_speed: Pos = 20.0
    climb_rate: Pos = 3.0
    descent_rate: Pos = 1.5
    acceptance_radius: Pos = 2.0
    rtl_altitude: Pos = 15.0
    takeoff_altitude: Pos = 10.0
    max_items: Annotated[int, Strict(), Field(ge=1, le=65535)] = 500
    telemetry_hz: Annotated[float, Field(allow_inf_nan=False, ge=1, le=50)] = 5.0
    boot_s: NonNeg = 0.0
    armable_after: NonNeg = 0.0
    disarm_delay: NonNeg = 10.0
    start_rejections: Annotated[int, Strict(), Field(ge=0, le=1000)] = 0
    signing_key: Annotated[str, Strict()] | None = None
    faults: VehicleFaultsCfg = VehicleFaultsCfg()

    @field_validator("signing_key")
    @classmethod
    def _hex_key(cls, v: str | None) -> str | None:
        if v is not None and not re.fullmatch(r"[0-9a-fA-F]{64}", v):
            raise ValueError("must be 64 hex digits (a 32-byte MAVLink 2 signing key)")
        return v

    @property
    def key_bytes(self) -> bytes | None:
        return bytes.fromhex(self.signing_key) if self.signing_key else None


class TrackPoint(_Model):
    t: NonNeg
    pos: Point


class Leg(_Model):
    t: NonNeg
    velocity: tuple[Velocity, Velocity]


class TargetCfg(_Model):
    """How a target moves and reports. At most one of track, legs, file."""

    track: list[TrackPoint] | None = None
    legs: list[Leg] | None = None
    file: Annotated[str, Strict(), Field(min_length=1)] | None = None
    rate_hz: Annotated[float, Field(allow_inf_nan=False, gt=0, le=50)] = 1.0
    noise_m: NonNeg = 0.0
    reports: list[Literal["adsb", "global_position_int"]] = ["adsb"]
    altitude: Num = 0.0
    heartbeat: bool = True
    silent_at: NonNeg | None = None
    faults: LinkFaultsCfg = LinkFaultsCfg()

    @model_validator(mode="after")
    def _check(self) -> "TargetCfg":
        given = [k for k in ("track", "legs", "file") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give only one of track, legs, file (got {', '.join(given)})")
        for name in ("track", "legs"):
            seq = getattr(self, name)
            if seq is None:
                continue
            if not seq:
                raise ValueError(f"{name}: needs at least one entry")
            for i in range(1, len(seq)):
                if not seq[i].t > seq[i - 1].t:
                    raise ValueError(f"{name}[{i}].t: times must increase ({seq[i].t:g} after {seq[i - 1].t:g})")
                if name == "track":
                    speed = math.dist(seq[i].pos, seq[i - 1].pos) / (seq[i].t - seq[i - 1].t)
                    if speed > MAX_SPEED_MPS:
                        raise ValueError(f"track[{i}]: {speed:.0f} m/s from track[{i - 1}], above the bound of "
                                         f"{MAX_SPEED_MPS:g} m/s")
        if self.legs is not None and self.legs[0].t != 0:
            raise ValueError("legs[0].t: the first leg must start at t = 0")
        if not self.reports:
            raise ValueError("reports: needs at least one of adsb, global_position_int")
        return self


class SimConfig(_Model):
    seed: Annotated[int, Strict()] = 0
    speedup: Annotated[float, Field(allow_inf_nan=False, gt=0, le=1000)] = 1.0
    physics_dt: Annotated[float, Field(allow_inf_nan=False, ge=MIN_PHYSICS_DT_S, le=1)] = 0.05
    vehicles: dict[str, VehicleCfg] = {}
    targets: dict[str, TargetCfg] = {}

    def vehicle(self, vid: str) -> VehicleCfg:
        return self.vehicles.get(vid, VehicleCfg())

    def target(self, tid: str) -> TargetCfg:
        return self.targets.get(tid, TargetCfg())


def sim_config(scenario: Scenario, source: str = "scenario", base_dir: str | Path | None = None) -> SimConfig:
    """Validate scenario.sim; raise ScenarioError with one line naming the field."""
    raw = scenario.sim or {}
    try:
        cfg = SimConfig.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(f"{source}: {describe_error(exc.errors()[0], 'sim')}") from None
    vids = {v.id for v in scenario.vehicles}
    tids = {t.id for t in scenario.targets}
    for vid in cfg.vehicles:
        if vid not in vids:
            raise ScenarioError(f"{source}: sim.vehicles.{vid}: no vehicle with this id in the scenario")
    for tid, tcfg in cfg.targets.items():
        if tid not in tids:
            raise ScenarioError(f"{source}: sim.targets.{tid}: no target with this id in the scenario")
        if tcfg.file is not None:
            path = Path(tcfg.file)
            if not path.is_absolute() and base_dir is not None:
                path = Path(base_dir) / path
            if not path.is_file():
                raise ScenarioError(f"{source}: sim.targets.{tid}.file: no such file {str(path)!r}")
    for tid, tcfg in cfg.targets.items():
        if tcfg.file is not None and not Path(tcfg.file).is_absolute() and base_dir is not None:
            cfg = cfg.model_copy(update={"targets": {**cfg.targets, tid: tcfg.model_copy(
                update={"file": str(Path(base_dir) / tcfg.file)})}})
    for v in scenario.vehicles:
        vc = cfg.vehicle(v.id)
        if not math.isfinite(v.speed_mps) or v.speed_mps > vc.max_speed:
            raise ScenarioError(f"{source}: sim.vehicles.{v.id}.max_speed: {vc.max_speed:g} m/s is below the "
                                f"vehicle's cruise speed {v.speed_mps:g} m/s")
    return cfg


def target_sysid_of(scenario: Scenario) -> dict[str, int]:
    """Targets keep their sysid; the others get free ones counting up from 101."""
    used = {x.sysid for x in (*scenario.vehicles, *scenario.targets) if x.sysid is not None}
    out: dict[str, int] = {}
    n = 101
    for t in scenario.targets:
        if t.sysid is not None:
            out[t.id] = t.sysid
            continue
        while n in used:
            n += 1
        if n > 254:
            raise ScenarioError("targets: no free sysid left for the targets (101..254 are taken)")
        out[t.id] = n
        used.add(n)
    return out
