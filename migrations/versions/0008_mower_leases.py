"""mower leases for several backend replicas; one track point per (mower, boot, seq); one alert per event

Revision ID: 0008
Revises: 0006
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "mower_leases",
        sa.Column("mower_id", sa.String(length=64), nullable=False),
        sa.Column("owner", sa.String(length=128), nullable=False),
        sa.Column("expires_at", sa.Float(), nullable=False),
        sa.Column("epoch", sa.Integer(), nullable=False),
        sa.PrimaryKeyConstraint("mower_id"),
    )
    with op.batch_alter_table("mower_leases", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_mower_leases_owner"), ["owner"], unique=False)
    op.create_table(
        "backend_replicas",
        sa.Column("id", sa.String(length=128), nullable=False),
        sa.Column("started_at", sa.Float(), nullable=False),
        sa.Column("expires_at", sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint("id"),
    )
    # a sample stored twice before (a restart between a write and its snapshot) keeps its first row
    op.execute(
        "DELETE FROM track_points WHERE id NOT IN "
        "(SELECT MIN(id) FROM track_points GROUP BY mower_id, boot, seq)"
    )
    with op.batch_alter_table("track_points", schema=None) as batch_op:
        batch_op.drop_index("ix_track_points_mower_seq")
        batch_op.create_index("ux_track_points_mower_boot_seq", ["mower_id", "boot", "seq"], unique=True)
    with op.batch_alter_table("alerts", schema=None) as batch_op:
        batch_op.add_column(sa.Column("event_boot", sa.String(length=64), nullable=True))
        batch_op.add_column(sa.Column("event_seq", sa.Integer(), nullable=True))
        batch_op.create_index("ux_alerts_mower_event", ["mower_id", "event_boot", "event_seq"], unique=True)


def downgrade() -> None:
    with op.batch_alter_table("alerts", schema=None) as batch_op:
        batch_op.drop_index("ux_alerts_mower_event")
        batch_op.drop_column("event_seq")
        batch_op.drop_column("event_boot")
    with op.batch_alter_table("track_points", schema=None) as batch_op:
        batch_op.drop_index("ux_track_points_mower_boot_seq")
        batch_op.create_index("ix_track_points_mower_seq", ["mower_id", "boot", "seq"], unique=False)
    op.drop_table("backend_replicas")
    with op.batch_alter_table("mower_leases", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_mower_leases_owner"))
    op.drop_table("mower_leases")
