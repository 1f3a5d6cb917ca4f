"""Alembic, driven from code: `mowfleet db upgrade` and the app's start both call `upgrade`."""

from __future__ import annotations

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from sqlalchemy import Engine

from backend.config import REPO_ROOT, get_settings
from backend.db.session import make_engine


def alembic_config(url: str) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(REPO_ROOT / "migrations"))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def upgrade(url: str | None = None, engine: Engine | None = None) -> None:
    url = url or get_settings().resolved_database_url()
    cfg = alembic_config(url)
    engine = engine or make_engine(url)
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, "head")


def current(url: str | None = None) -> str | None:
    url = url or get_settings().resolved_database_url()
    with make_engine(url).connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()
