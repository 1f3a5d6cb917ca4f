"""axe-core (pinned in frontend/package.json) injected into a page: the accessibility violations it finds."""

from __future__ import annotations

import pytest

from tests.e2e.browser_env import REPO

AXE = REPO / "frontend" / "node_modules" / "axe-core" / "axe.min.js"

RUN = """async () => {
  const r = await axe.run(document, { resultTypes: ["violations"] });
  return r.violations.map((v) => ({
    id: v.id, impact: v.impact, help: v.help, nodes: v.nodes.slice(0, 4).map((n) => n.target.join(" ")),
  }));
}"""


def violations(page) -> list[dict]:
    """Every rule axe finds broken on the page as it is now, with up to four of the elements."""
    if not AXE.exists():
        pytest.fail(f"no axe-core at {AXE}: run `make frontend` (npm ci installs it)")
    if not page.evaluate("() => typeof window.axe !== 'undefined'"):
        page.add_script_tag(path=str(AXE))
    return page.evaluate(RUN)
