"""fleet plans (one field split among several mowers) and the fleet missions that carry them out

Revision ID: 0007
Revises: 0006
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "fleet_plans",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("field_id", sa.Integer(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("makespan_s", sa.Float(), nullable=False),
        sa.Column("predicted_missed_fraction", sa.Float(), nullable=False),
        sa.Column("created_by", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(["field_id"], ["fields.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("fleet_plans", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_fleet_plans_field_id"), ["field_id"], unique=False)
    op.create_table(
        "fleet_plan_parts",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("fleet_plan_id", sa.Integer(), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("mower_id", sa.String(length=64), nullable=True),
        sa.Column("vehicle_profile_id", sa.Integer(), nullable=True),
        sa.Column("plan_id", sa.Integer(), nullable=False),
        sa.Column("est_duration_s", sa.Float(), nullable=False),
        sa.Column("region_local", sa.JSON(), nullable=False),
        sa.ForeignKeyConstraint(["fleet_plan_id"], ["fleet_plans.id"], ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["plan_id"], ["plans.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("fleet_plan_parts", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_fleet_plan_parts_fleet_plan_id"), ["fleet_plan_id"], unique=False
        )
        batch_op.create_index(batch_op.f("ix_fleet_plan_parts_plan_id"), ["plan_id"], unique=False)
    op.create_table(
        "fleet_missions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("fleet_plan_id", sa.Integer(), nullable=False),
        sa.Column("created_by", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(["fleet_plan_id"], ["fleet_plans.id"], ondelete="RESTRICT"),
        sa.PrimaryKeyConstraint("id"),
    )
    with op.batch_alter_table("fleet_missions", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_fleet_missions_fleet_plan_id"), ["fleet_plan_id"], unique=False)
    op.create_table(
        "fleet_mission_parts",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("fleet_mission_id", sa.Integer(), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("mission_id", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(["fleet_mission_id"], ["fleet_missions.id"], ondelete="CASCADE"),
        sa.ForeignKeyConstraint(["mission_id"], ["missions.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("mission_id"),
    )
    with op.batch_alter_table("fleet_mission_parts", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_fleet_mission_parts_fleet_mission_id"), ["fleet_mission_id"], unique=False
        )


def downgrade() -> None:
    with op.batch_alter_table("fleet_mission_parts", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_fleet_mission_parts_fleet_mission_id"))
    op.drop_table("fleet_mission_parts")
    with op.batch_alter_table("fleet_missions", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_fleet_missions_fleet_plan_id"))
    op.drop_table("fleet_missions")
    with op.batch_alter_table("fleet_plan_parts", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_fleet_plan_parts_plan_id"))
        batch_op.drop_index(batch_op.f("ix_fleet_plan_parts_fleet_plan_id"))
    op.drop_table("fleet_plan_parts")
    with op.batch_alter_table("fleet_plans", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_fleet_plans_field_id"))
    op.drop_table("fleet_plans")
