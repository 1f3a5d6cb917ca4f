"""track points keep the battery's and the tank's level: the energy a mission used

Revision ID: 0006
Revises: 0005
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("track_points", schema=None) as batch_op:
        batch_op.add_column(sa.Column("battery_pct", sa.Float(), nullable=True))
        batch_op.add_column(sa.Column("fuel_pct", sa.Float(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("track_points", schema=None) as batch_op:
        batch_op.drop_column("fuel_pct")
        batch_op.drop_column("battery_pct")
