"""With --token: every request shows it, as a bearer header or the cookie that opening a ?token= link sets."""

from __future__ import annotations

import hmac

from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, RedirectResponse, Response

COOKIE = "grm_token"


def _same(given: str | None, token: str) -> bool:
    return given is not None and hmac.compare_digest(given.encode(), token.encode())


def token_middleware(token: str):
    async def require_token(request: Request, call_next) -> Response:
        link = request.query_params.get("token")
        if request.method == "GET" and _same(link, token):
            rest = [(k, v) for k, v in request.query_params.multi_items() if k != "token"]
            url = request.url.replace_query_params(**dict(rest)) if rest else request.url.remove_query_params("token")
            response = RedirectResponse(str(url), status_code=303)
            response.set_cookie(COOKIE, token, httponly=True, samesite="strict")
            return response
        header = request.headers.get("authorization", "")
        if _same(header.removeprefix("Bearer "), token) or _same(request.cookies.get(COOKIE), token):
            return await call_next(request)
        message = "this server needs its token: open the link `grm annotate serve` printed, or send a bearer token"
        if request.url.path.startswith("/api/"):
            return JSONResponse({"detail": message}, status_code=401)
        return HTMLResponse(f"<!doctype html><title>token needed</title><p>{message}</p>", status_code=401)

    return require_token
