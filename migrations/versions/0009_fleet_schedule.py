"""fleet plans keep each region's start delay; fleet missions keep when a waiting mission is due and
which mission a hand-over continues; a mission may start at a segment of its plan

Revision ID: 0009
Revises: 0008
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("start_segment", sa.Integer(), server_default="0", nullable=False))
    with op.batch_alter_table("fleet_plan_parts", schema=None) as batch_op:
        batch_op.add_column(sa.Column("start_delay_s", sa.Float(), server_default="0", nullable=False))
    with op.batch_alter_table("fleet_mission_parts", schema=None) as batch_op:
        batch_op.add_column(sa.Column("dispatch_at", sa.DateTime(), nullable=True))
        batch_op.add_column(sa.Column("takes_over_mission_id", sa.Integer(), nullable=True))
        batch_op.create_foreign_key(
            "fk_fleet_mission_parts_takes_over",
            "missions",
            ["takes_over_mission_id"],
            ["id"],
            ondelete="SET NULL",
        )


def downgrade() -> None:
    with op.batch_alter_table("fleet_mission_parts", schema=None) as batch_op:
        batch_op.drop_constraint("fk_fleet_mission_parts_takes_over", type_="foreignkey")
        batch_op.drop_column("takes_over_mission_id")
        batch_op.drop_column("dispatch_at")
    with op.batch_alter_table("fleet_plan_parts", schema=None) as batch_op:
        batch_op.drop_column("start_delay_s")
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_column("start_segment")
