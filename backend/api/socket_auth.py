"""The token check that opens a WebSocket (the live feed, a mower's camera): who it is, or a closed socket.

A socket that fails is accepted first and then closed with 4401, so that a browser sees the code (a
refused handshake is only "1006"); a database that does not answer closes it with 1013 (try again).
"""

from __future__ import annotations

import asyncio

from fastapi import HTTPException, WebSocket
from sqlalchemy.exc import SQLAlchemyError

from backend.api.deps import CurrentUser, token_claims, user_of
from backend.api.live_auth import CLOSE_UNAUTHORIZED, accepted_protocol, token_of
from backend.auth import TokenClaims


async def authenticate(ws: WebSocket) -> tuple[TokenClaims, CurrentUser] | None:
    """The socket's token and user, or None once the socket has been closed saying why."""
    app = ws.app
    token = token_of(ws)

    def check() -> tuple[TokenClaims, CurrentUser]:
        claims = token_claims(app.state.secret_key, token)
        with app.state.session_factory() as db:
            return claims, user_of(db, claims)

    try:
        return await asyncio.to_thread(check)  # off the event loop: the database may be slow or gone
    except HTTPException as exc:
        await ws.accept(subprotocol=accepted_protocol(ws))
        await ws.close(code=CLOSE_UNAUTHORIZED, reason=str(exc.detail)[:120])
    except SQLAlchemyError:
        await ws.close(code=1013, reason="database unavailable; try again shortly")
    return None
