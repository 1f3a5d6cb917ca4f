// The logged-in session: bearer token, user name and role, kept in sessionStorage (gone when the tab closes).

import type { Role, Token } from "./types";

const KEY = "mowfleet.session";
const RANK: Record<Role, number> = { viewer: 0, operator: 1, admin: 2 };

export interface Session {
  token: string;
  username: string;
  role: Role;
  expiresAt: string;
}

export function loadSession(): Session | null {
  const raw = sessionStorage.getItem(KEY);
  if (!raw) return null;
  try {
    const s = JSON.parse(raw) as Session;
    if (!s.token || !(s.role in RANK) || Date.parse(s.expiresAt) <= Date.now()) {
      sessionStorage.removeItem(KEY);
      return null;
    }
    return s;
  } catch {
    sessionStorage.removeItem(KEY);
    return null;
  }
}

export function storeSession(token: Token): Session {
  const s: Session = {
    token: token.access_token,
    username: token.username,
    role: token.role,
    expiresAt: token.expires_at,
  };
  sessionStorage.setItem(KEY, JSON.stringify(s));
  return s;
}

export function clearSession(): void {
  sessionStorage.removeItem(KEY);
}

/** Whether `role` may do what needs `needed` (viewer < operator < admin). */
export function allows(role: Role, needed: Role): boolean {
  return RANK[role] >= RANK[needed];
}
