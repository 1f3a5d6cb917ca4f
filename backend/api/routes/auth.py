"""POST /auth/token (OAuth2 password flow), GET /auth/me, POST /auth/logout."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Request, status
from fastapi.security import OAuth2PasswordRequestForm
from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend import audit
from backend.api.deps import DB, CurrentUser, forget_tokens, get_current_user, in_session
from backend.api.schemas import Token, UserOut
from backend.auth import Role, create_token, decode_token, verify_password, verify_unknown_user
from backend.db.models import RevokedToken, User

router = APIRouter(prefix="/auth", tags=["auth"])


@router.post("/token", response_model=Token)
def login(request: Request, db: DB, form: Annotated[OAuth2PasswordRequestForm, Depends()]) -> Token:
    client = request.client.host if request.client else "unknown"
    limiter = request.app.state.login_limiter
    if not limiter.allow(db, form.username, client):
        raise HTTPException(
            status.HTTP_429_TOO_MANY_REQUESTS,
            "too many login attempts; wait a minute and try again",
            headers={"Retry-After": "60"},
        )
    user = db.scalar(select(User).where(User.username == form.username))
    if user is None:
        verify_unknown_user(form.password)
    if user is None or not verify_password(form.password, user.password_hash):
        limiter.failed(db, form.username, client)
        audit.record(db, form.username[:64], "login", "auth", "refused", f"from {client}")
        db.commit()
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED, "wrong username or password", headers={"WWW-Authenticate": "Bearer"}
        )
    settings = request.app.state.settings
    token, expires = create_token(
        request.app.state.secret_key,
        user.uid,
        user.username,
        Role(user.role),
        user.token_generation,
        settings.token_expire_minutes,
    )
    audit.record(db, user.username, "login", "auth", "ok", f"from {client}")
    db.commit()
    return Token(access_token=token, expires_at=expires, username=user.username, role=Role(user.role))


@router.get("/me", response_model=UserOut)
async def me(request: Request, user: Annotated[CurrentUser, Depends(get_current_user)]) -> UserOut:
    def read(db: Session) -> UserOut:
        row = db.scalars(select(User).where(User.username == user.username)).one()
        return UserOut(username=row.username, role=Role(row.role), created_at=row.created_at)

    return await in_session(request, read)


@router.post("/logout", status_code=204)
def logout(request: Request, db: DB, user: Annotated[CurrentUser, Depends(get_current_user)]) -> None:
    """Revokes the token this request carries."""
    token = request.headers.get("authorization", "").removeprefix("Bearer ").strip()
    claims = decode_token(request.app.state.secret_key, token)
    if db.get(RevokedToken, claims.jti) is None:
        db.add(RevokedToken(jti=claims.jti, expires_at=claims.expires_at))
    # a revoked token past its expiry is refused for its expiry alone: its row is no longer needed
    db.execute(delete(RevokedToken).where(RevokedToken.expires_at < datetime.now(UTC)))
    audit.record(db, user.username, "logout", "auth")
    db.commit()
    forget_tokens(request, user.username)
