"""Users (admin only): create, list, change role, delete, revoke tokens."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, status
from sqlalchemy import func, select

from backend import audit
from backend.api.deps import DB, Admin, forget_tokens
from backend.api.schemas import RoleChange, UserCreate, UserOut
from backend.auth import Role, hash_password
from backend.db.models import User

router = APIRouter(prefix="/users", tags=["users"])


def _out(u: User) -> UserOut:
    return UserOut(username=u.username, role=Role(u.role), created_at=u.created_at)


@router.post("", response_model=UserOut, status_code=201)
def create_user(body: UserCreate, db: DB, admin: Admin) -> UserOut:
    if db.scalar(select(User).where(User.username == body.username)) is not None:
        raise HTTPException(status.HTTP_409_CONFLICT, f"user {body.username!r} already exists")
    user = User(username=body.username, password_hash=hash_password(body.password), role=body.role.value)
    db.add(user)
    audit.record(db, admin.username, "user.create", body.username, detail=f"role {body.role.value}")
    db.commit()
    return _out(user)


@router.get("", response_model=list[UserOut])
def list_users(db: DB, _admin: Admin) -> list[UserOut]:
    return [_out(u) for u in db.scalars(select(User).order_by(User.username))]


def _get(db, username: str) -> User:
    user = db.scalar(select(User).where(User.username == username))
    if user is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no user {username!r}")
    return user


@router.delete("/{username}", status_code=204)
def delete_user(username: str, request: Request, db: DB, admin: Admin) -> None:
    user = _get(db, username)
    if user.role == Role.admin.value:
        admins = db.execute(
            select(func.count()).select_from(User).where(User.role == Role.admin.value)
        ).scalar_one()
        if admins <= 1:
            raise HTTPException(status.HTTP_409_CONFLICT, "cannot delete the last admin")
    db.delete(user)
    audit.record(db, admin.username, "user.delete", username)
    db.commit()
    forget_tokens(request, username)


@router.patch("/{username}", response_model=UserOut)
def change_role(username: str, body: RoleChange, request: Request, db: DB, admin: Admin) -> UserOut:
    """A new role; the user's tokens (and open live feeds) end with the old one: they log in again."""
    user = _get(db, username)
    if user.role == Role.admin.value and body.role != Role.admin:
        admins = db.execute(
            select(func.count()).select_from(User).where(User.role == Role.admin.value)
        ).scalar_one()
        if admins <= 1:
            raise HTTPException(status.HTTP_409_CONFLICT, "cannot take the role of the last admin")
    old = user.role
    user.role = body.role.value
    user.token_generation += 1
    audit.record(db, admin.username, "user.role", username, detail=f"{old} -> {body.role.value}")
    db.commit()
    forget_tokens(request, username)
    return _out(user)


@router.post("/{username}/revoke-tokens", status_code=204)
def revoke_tokens(username: str, request: Request, db: DB, admin: Admin) -> None:
    """Every token issued to this user so far stops working."""
    user = _get(db, username)
    user.token_generation += 1
    audit.record(db, admin.username, "user.revoke_tokens", username)
    db.commit()
    forget_tokens(request, username)
