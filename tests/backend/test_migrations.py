"""The Alembic migrations build exactly the schema the models describe, and can be undone: on SQLite and
on PostgreSQL, from an empty database."""

from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import create_engine, inspect

from backend.db.migrate import alembic_config, upgrade
from backend.db.models import Base


def test_migrated_schema_matches_the_models(empty_database_url):
    url = empty_database_url
    upgrade(url)
    engine = create_engine(url)
    with engine.connect() as conn:
        diff = compare_metadata(MigrationContext.configure(conn), Base.metadata)
    engine.dispose()
    assert diff == []


def test_downgrade_to_base_and_up_again(empty_database_url):
    url = empty_database_url
    upgrade(url)
    cfg = alembic_config(url)
    command.downgrade(cfg, "base")
    engine = create_engine(url)
    assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
    engine.dispose()
    upgrade(url)
    engine = create_engine(url)
    assert {"users", "fields", "plans", "missions", "track_points"} <= set(inspect(engine).get_table_names())
    engine.dispose()
