"""SQLAlchemy 2 models: users, fields, plans, audit log, fleet, missions, schedules, fleet plans."""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any, ClassVar

from sqlalchemy import JSON, Float, ForeignKey, Index, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from backend.db.types import UTCDateTime, utcnow


class Base(DeclarativeBase):
    type_annotation_map: ClassVar = {datetime: UTCDateTime(), dict[str, Any]: JSON(), list[Any]: JSON()}


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    # what tokens name the user by: random, never reused, so a user deleted and created again under the
    # same name does not inherit the old account's tokens
    uid: Mapped[str] = mapped_column(String(32), unique=True, default=lambda: uuid.uuid4().hex)
    username: Mapped[str] = mapped_column(String(64), unique=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    role: Mapped[str] = mapped_column(String(16))
    # bumped to revoke every token issued to this user so far
    token_generation: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class RevokedToken(Base):
    __tablename__ = "revoked_tokens"

    jti: Mapped[str] = mapped_column(String(64), primary_key=True)
    expires_at: Mapped[datetime] = mapped_column(index=True)  # purged once past: the token is dead anyway


class FieldRecord(Base):
    """A mowing field: a WGS84 polygon or multipolygon (holes are exclusion zones) and its local frame."""

    __tablename__ = "fields"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    geometry: Mapped[dict[str, Any]] = mapped_column()
    origin_lon: Mapped[float] = mapped_column(Float)
    origin_lat: Mapped[float] = mapped_column(Float)
    area_m2: Mapped[float] = mapped_column(Float)
    created_by: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)

    plans: Mapped[list[PlanRecord]] = relationship(back_populates="field", cascade="all, delete-orphan")


class PlanRecord(Base):
    __tablename__ = "plans"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    field_id: Mapped[int] = mapped_column(ForeignKey("fields.id", ondelete="CASCADE"), index=True)
    params: Mapped[dict[str, Any]] = mapped_column()
    stats: Mapped[dict[str, Any]] = mapped_column()
    # the plan in the field's local frame (metres); WGS84 is derived on output
    geojson_local: Mapped[dict[str, Any]] = mapped_column()
    created_by: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    field: Mapped[FieldRecord] = relationship(back_populates="plans")


class AuditEntry(Base):
    """Who did what, when, and with which result."""

    __tablename__ = "audit_log"
    __table_args__ = (Index("ix_audit_log_at", "at"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[datetime] = mapped_column(default=utcnow)
    username: Mapped[str] = mapped_column(String(64))
    action: Mapped[str] = mapped_column(String(64))
    target: Mapped[str] = mapped_column(String(128))
    result: Mapped[str] = mapped_column(String(32))
    detail: Mapped[str] = mapped_column(Text, default="")


class MowerRecord(Base):
    """A mower known to the fleet; only approved mowers may be given missions."""

    __tablename__ = "mowers"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    approved: Mapped[bool] = mapped_column(default=False)
    first_seen: Mapped[datetime] = mapped_column(default=utcnow)
    last_seen: Mapped[datetime | None] = mapped_column(nullable=True)
    last_telemetry: Mapped[dict[str, Any] | None] = mapped_column(nullable=True)
    # the newest telemetry sequence stored, per agent boot: where gap filling starts after a restart
    boot: Mapped[str | None] = mapped_column(String(64), nullable=True)
    last_seq: Mapped[int] = mapped_column(Integer, default=-1)
    # the vehicle profile the agent announced in its status (protocol.vehicle.VehicleProfile as JSON)
    vehicle: Mapped[dict[str, Any] | None] = mapped_column(nullable=True)


class VehicleProfileRecord(Base):
    """A named vehicle profile kept by an admin: for mowers not yet online, and for planning ahead."""

    __tablename__ = "vehicle_profiles"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    profile: Mapped[dict[str, Any]] = mapped_column()
    created_by: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class MissionRecord(Base):
    __tablename__ = "missions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    plan_id: Mapped[int] = mapped_column(ForeignKey("plans.id", ondelete="RESTRICT"), index=True)
    mower_id: Mapped[str] = mapped_column(ForeignKey("mowers.id", ondelete="RESTRICT"), index=True)
    state: Mapped[str] = mapped_column(String(16), default="pending")
    reason: Mapped[str] = mapped_column(Text, default="")
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    covered_fraction: Mapped[float] = mapped_column(Float, default=0.0)
    segment: Mapped[int] = mapped_column(Integer, default=0)
    #: the plan's segment the mission starts at (a hand-over mows a plan from where another mower stopped)
    start_segment: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    created_by: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(nullable=True)
    ended_at: Mapped[datetime | None] = mapped_column(nullable=True)


class MissionTransition(Base):
    """Every state change of a mission, with who made it and why."""

    __tablename__ = "mission_transitions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    mission_id: Mapped[int] = mapped_column(ForeignKey("missions.id", ondelete="CASCADE"), index=True)
    at: Mapped[datetime] = mapped_column(default=utcnow)
    from_state: Mapped[str] = mapped_column(String(16))
    to_state: Mapped[str] = mapped_column(String(16))
    by: Mapped[str] = mapped_column(String(64))
    reason: Mapped[str] = mapped_column(Text, default="")


class TrackPoint(Base):
    """A telemetry sample kept for a mower's track (at the configured resolution)."""

    __tablename__ = "track_points"
    __table_args__ = (
        Index("ix_track_points_mission_seq", "mission_id", "boot", "seq"),
        # one row per sample: writes are idempotent (a replay, or two backends in a failover, store it once)
        Index("ux_track_points_mower_boot_seq", "mower_id", "boot", "seq", unique=True),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    mower_id: Mapped[str] = mapped_column(String(64))
    mission_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    boot: Mapped[str] = mapped_column(String(64))
    seq: Mapped[int] = mapped_column(Integer)
    t: Mapped[float] = mapped_column(Float)
    lon: Mapped[float] = mapped_column(Float)
    lat: Mapped[float] = mapped_column(Float)
    x: Mapped[float | None] = mapped_column(Float, nullable=True)
    y: Mapped[float | None] = mapped_column(Float, nullable=True)
    heading_deg: Mapped[float] = mapped_column(Float)
    speed_mps: Mapped[float] = mapped_column(Float)
    fix_quality: Mapped[int] = mapped_column(Integer)
    cutting: Mapped[bool] = mapped_column()
    # the power model's state (percent of the pack and of the tank): what a mission's energy is read from
    battery_pct: Mapped[float | None] = mapped_column(Float, nullable=True)
    fuel_pct: Mapped[float | None] = mapped_column(Float, nullable=True)


class MowerLease(Base):
    """Which backend replica owns a mower (ingest and mission control) until when: see docs/ARCHITECTURE.md,
    "Scaling out". Times are seconds since the epoch by the database's clock, never a replica's."""

    __tablename__ = "mower_leases"

    mower_id: Mapped[str] = mapped_column(String(64), primary_key=True)
    owner: Mapped[str] = mapped_column(String(128), index=True)
    expires_at: Mapped[float] = mapped_column(Float)
    epoch: Mapped[int] = mapped_column(Integer, default=1)  # bumped whenever the mower changes hands


class BackendReplica(Base):
    """A running backend replica, renewed with its leases: how many share the fleet."""

    __tablename__ = "backend_replicas"

    id: Mapped[str] = mapped_column(String(128), primary_key=True)
    started_at: Mapped[float] = mapped_column(Float)
    expires_at: Mapped[float] = mapped_column(Float)


class Alert(Base):
    """An alert raised by a mower; operators acknowledge it."""

    __tablename__ = "alerts"
    # the event that raised it, once: a new owner of the mower applying the events it heard while the mower
    # changed hands stores none twice (NULLs, alerts from before, never clash)
    __table_args__ = (Index("ux_alerts_mower_event", "mower_id", "event_boot", "event_seq", unique=True),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    mower_id: Mapped[str] = mapped_column(String(64), index=True)
    mission_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    code: Mapped[str] = mapped_column(String(64))
    message: Mapped[str] = mapped_column(Text, default="")
    at: Mapped[datetime] = mapped_column(default=utcnow)
    acknowledged_by: Mapped[str | None] = mapped_column(String(64), nullable=True)
    acknowledged_at: Mapped[datetime | None] = mapped_column(nullable=True)
    event_boot: Mapped[str | None] = mapped_column(String(64), nullable=True)
    event_seq: Mapped[int | None] = mapped_column(Integer, nullable=True)


class ScheduleRecord(Base):
    """A recurring mission: a field mowed with a stored plan, or planned for a vehicle profile at each run,
    on some days of the week at a local start time, started only inside its allowed window."""

    __tablename__ = "schedules"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    field_id: Mapped[int] = mapped_column(ForeignKey("fields.id", ondelete="CASCADE"), index=True)
    plan_id: Mapped[int | None] = mapped_column(ForeignKey("plans.id", ondelete="CASCADE"), nullable=True)
    vehicle_profile_id: Mapped[int | None] = mapped_column(
        ForeignKey("vehicle_profiles.id", ondelete="CASCADE"), nullable=True
    )
    days: Mapped[list[Any]] = mapped_column()  # ["mon", "wed", ...]
    start_time: Mapped[str] = mapped_column(String(5))  # "HH:MM", local to `timezone`
    not_before: Mapped[str | None] = mapped_column(String(5), nullable=True)
    not_after: Mapped[str | None] = mapped_column(String(5), nullable=True)
    timezone: Mapped[str] = mapped_column(String(64))
    min_battery_pct: Mapped[float] = mapped_column(Float, default=50.0)
    enabled: Mapped[bool] = mapped_column(default=True)
    created_by: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class ScheduleRun(Base):
    """One occurrence of a schedule: claimed once (the unique key), whichever backend gets there first."""

    __tablename__ = "schedule_runs"
    __table_args__ = (UniqueConstraint("schedule_id", "occurrence", name="uq_schedule_runs_occurrence"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    schedule_id: Mapped[int] = mapped_column(ForeignKey("schedules.id", ondelete="CASCADE"), index=True)
    occurrence: Mapped[datetime] = mapped_column()  # the start time it is for, in UTC
    deadline: Mapped[datetime] = mapped_column()  # the last moment it may still start
    # starting (claimed, being started) | waiting (no mower yet, tried again) | started | missed | failed
    status: Mapped[str] = mapped_column(String(16))
    reason: Mapped[str] = mapped_column(Text, default="")
    mission_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    mower_id: Mapped[str | None] = mapped_column(String(64), nullable=True)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class FleetPlanRecord(Base):
    """One field split among several mowers: a region and its plan per mower (:class:`FleetPlanPart`)."""

    __tablename__ = "fleet_plans"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    field_id: Mapped[int] = mapped_column(ForeignKey("fields.id", ondelete="CASCADE"), index=True)
    params: Mapped[dict[str, Any]] = mapped_column()  # what was asked for, and the cut lines' bearing
    makespan_s: Mapped[float] = mapped_column(Float)
    predicted_missed_fraction: Mapped[float] = mapped_column(Float)
    created_by: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)

    parts: Mapped[list[FleetPlanPart]] = relationship(
        back_populates="fleet_plan", cascade="all, delete-orphan", order_by="FleetPlanPart.position"
    )


class FleetPlanPart(Base):
    """One mower's region of a fleet plan (local metres, GeoJSON) and the plan made for it."""

    __tablename__ = "fleet_plan_parts"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    fleet_plan_id: Mapped[int] = mapped_column(ForeignKey("fleet_plans.id", ondelete="CASCADE"), index=True)
    position: Mapped[int] = mapped_column(Integer)  # which slab across the field, 0 first
    mower_id: Mapped[str | None] = mapped_column(String(64), nullable=True)
    vehicle_profile_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    plan_id: Mapped[int] = mapped_column(ForeignKey("plans.id", ondelete="CASCADE"), index=True)
    est_duration_s: Mapped[float] = mapped_column(Float)
    region_local: Mapped[dict[str, Any]] = mapped_column()
    #: plan seconds after the fleet's start at which this region's mower sets off (keeps mowers apart)
    start_delay_s: Mapped[float] = mapped_column(Float, default=0.0, server_default="0")

    fleet_plan: Mapped[FleetPlanRecord] = relationship(back_populates="parts")


class FleetMissionRecord(Base):
    """The missions that carry out one fleet plan, one per mower (:class:`FleetMissionPart`)."""

    __tablename__ = "fleet_missions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    fleet_plan_id: Mapped[int] = mapped_column(ForeignKey("fleet_plans.id", ondelete="RESTRICT"), index=True)
    created_by: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class FleetMissionPart(Base):
    __tablename__ = "fleet_mission_parts"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    fleet_mission_id: Mapped[int] = mapped_column(
        ForeignKey("fleet_missions.id", ondelete="CASCADE"), index=True
    )
    position: Mapped[int] = mapped_column(Integer)
    mission_id: Mapped[int] = mapped_column(ForeignKey("missions.id", ondelete="CASCADE"), unique=True)
    #: a waiting mission (pending, its start delayed) is dispatched at this time; None once sent or never
    dispatch_at: Mapped[datetime | None] = mapped_column(nullable=True)
    #: the mission whose unfinished part this one mows (a hand-over), None for a region's first mission
    takes_over_mission_id: Mapped[int | None] = mapped_column(
        ForeignKey("missions.id", ondelete="SET NULL", name="fk_fleet_mission_parts_takes_over"),
        nullable=True,
    )
