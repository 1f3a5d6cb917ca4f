"""All settings of the backend, from environment variables `MOWFLEET_*` (one place)."""

from __future__ import annotations

import ipaddress
from functools import lru_cache
from pathlib import Path

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from protocol.zenoh_config import TlsFiles, tls_files

REPO_ROOT = Path(__file__).resolve().parent.parent


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="MOWFLEET_", extra="ignore")

    # storage
    data_dir: Path = REPO_ROOT / "data"
    database_url: str = ""  # default: SQLite under data_dir

    # web
    host: str = "127.0.0.1"
    port: int = 8000
    cors_origins: list[str] = Field(default_factory=list)
    static_dir: Path = REPO_ROOT / "frontend" / "dist"
    tile_url: str = ""  # e.g. https://tile.openstreetmap.org/{z}/{x}/{y}.png; empty: metric grid only
    max_body_bytes: int = 5 * 1024 * 1024
    api_threads: int = Field(default=8, ge=1, le=200)  # worker threads for the sync endpoints

    # security
    admin_password: str = ""  # first admin's password; generated and printed once when empty
    secret_key: str = ""  # token signing key; generated and kept under data_dir when empty
    token_expire_minutes: int = 12 * 60
    login_attempts_per_minute: int = 10
    # the reverse proxies in front of this backend whose X-Forwarded-For header names the client
    # (comma-separated addresses or networks, e.g. "172.30.0.10" or "10.0.0.0/8"); empty: none, and the
    # connection's own address is the client (a header sent by anyone else is ignored)
    forwarded_allow_ips: str = ""
    argon2_time_cost: int = Field(default=3, ge=1, le=10)
    argon2_memory_kib: int = Field(default=65536, ge=1024, le=1048576)

    # fleet link (Zenoh)
    fleet_link: bool = True  # open the Zenoh session at start
    # "peer": an embedded endpoint listening on zenoh_listen; "client": connect to a router at zenoh_connect
    zenoh_mode: str = "peer"
    zenoh_listen: str = "tcp/127.0.0.1:7447"
    # router endpoint in client mode, e.g. tcp/zenoh:7447; a mesh's routers separated by commas
    zenoh_connect: str = ""
    zenoh_user: str = ""
    zenoh_password: str = ""
    # TLS on the fleet link (tls/ endpoints): the CA that signed the router's certificate, and for mutual
    # TLS (or to listen on tls/ in peer mode) this backend's own certificate and key; PEM files
    zenoh_tls_root_ca: str = ""
    zenoh_tls_cert: str = ""
    zenoh_tls_key: str = ""

    # several backends on one PostgreSQL database (docs/ARCHITECTURE.md, "Scaling out"): this one's name
    # among them (unique; empty: a single backend that owns every mower), and the mower leases' timing
    replica_id: str = ""
    lease_ttl_s: float = Field(default=1.5, gt=0, le=60)
    lease_renew_s: float = Field(default=0.25, gt=0, le=30)

    # missions and telemetry
    dispatch_attempts: int = 3
    dispatch_timeout_s: float = 2.0  # per attempt
    command_timeout_s: float = 2.0
    mower_stale_s: float = 5.0  # online needs the liveliness token and telemetry newer than this
    track_resolution_m: float = 0.1  # a track point is kept when the mower moved this far (0: every sample)
    track_max_interval_s: float = 5.0  # ... or when this long passed since the last kept point
    ingest_flush_s: float = 0.5
    mower_snapshot_s: float = 5.0  # how often each mower's latest telemetry is written to the database

    # schedules
    schedule_check_s: float = Field(default=15.0, gt=0, le=600)  # how often due schedules are looked for

    # simulated mowers started by `mowfleet serve`
    sim_mowers: int = Field(default=3, ge=0, le=50)
    sim_time_scale: float = Field(default=1.0, gt=0, le=100)
    sim_home: tuple[float, float] = (8.5400, 47.3700)  # lon, lat where simulated mowers are parked
    sim_battery_pct: float | None = Field(default=None, ge=0, le=100)  # their battery at start (default 80)

    @field_validator("forwarded_allow_ips")
    @classmethod
    def _proxy_addresses(cls, value: str) -> str:
        for item in filter(None, (v.strip() for v in value.split(","))):
            try:
                ipaddress.ip_network(item, strict=False)
            except ValueError:
                raise ValueError(
                    f"{item!r} is not an IP address or network (MOWFLEET_FORWARDED_ALLOW_IPS lists the "
                    "reverse proxies' addresses, comma-separated)"
                ) from None
        return value

    def zenoh_tls(self) -> TlsFiles | None:
        return tls_files(self.zenoh_tls_root_ca, self.zenoh_tls_cert, self.zenoh_tls_key)

    def resolved_database_url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'mowfleet.db').as_posix()}"


@lru_cache
def get_settings() -> Settings:
    return Settings()
