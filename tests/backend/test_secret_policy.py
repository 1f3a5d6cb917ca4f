"""`mowfleet serve` does not start with a signing key or password that anyone could know."""

from __future__ import annotations

import os
import re
import secrets
import subprocess
import sys
from pathlib import Path

import pytest

from backend.config import REPO_ROOT, Settings
from backend.secret_policy import committed, problems

BIN = Path(sys.executable).parent


def serve(tmp_path: Path, **env: str) -> subprocess.CompletedProcess:
    full = {
        **os.environ,
        "MOWFLEET_DATA_DIR": str(tmp_path),
        "MOWFLEET_DATABASE_URL": f"sqlite:///{tmp_path / 'm.db'}",
        "MOWFLEET_SIM_MOWERS": "0",
        **env,
    }
    return subprocess.run(
        [BIN / "mowfleet", "serve", "--port", "9"], env=full, capture_output=True, text=True, timeout=60
    )


@pytest.mark.parametrize(
    ("env", "says"),
    [
        ({"MOWFLEET_SECRET_KEY": "short-key"}, "MOWFLEET_SECRET_KEY is 9 bytes"),
        (
            {"MOWFLEET_SECRET_KEY": "change-me-to-a-long-random-string"},
            "MOWFLEET_SECRET_KEY is a value written",
        ),
        # the key the test suite signs with: committed, so public
        (
            {"MOWFLEET_SECRET_KEY": "test-secret-key-that-is-long-enough-for-hs256"},
            "MOWFLEET_SECRET_KEY is a value",
        ),
        ({"MOWFLEET_ADMIN_PASSWORD": "admin-pass-1"}, "MOWFLEET_ADMIN_PASSWORD is a value written"),
        ({"MOWFLEET_ADMIN_PASSWORD": "Xq7-short"}, "MOWFLEET_ADMIN_PASSWORD needs at least 12 characters"),
    ],
)
def test_serve_refuses_guessable_secrets_with_one_line_and_exit_2(tmp_path, env, says):
    done = serve(tmp_path, **env)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mowfleet serve: ") and says in lines[0], done.stderr
    assert not (tmp_path / "m.db").exists()  # nothing was started or written


def test_random_secrets_are_accepted():
    s = Settings(secret_key=secrets.token_urlsafe(48), admin_password=secrets.token_urlsafe(18))
    assert problems(s) == []
    assert problems(Settings()) == []  # unset: the server makes its own


def test_every_long_string_written_in_the_repository_counts_as_public():
    """Whatever a file of the repository spells out (examples, tests, documentation) is refused."""
    tracked = subprocess.run(
        ["git", "-C", str(REPO_ROOT), "ls-files"], capture_output=True, text=True, check=True
    ).stdout.split()
    literals: set[str] = set()
    for name in tracked:
        if name.endswith((".py", ".yml", ".md", ".json5", ".sh", ".ts")):
            text = (REPO_ROOT / name).read_text(errors="replace")
            literals |= set(re.findall(r"""["']([\w.~+/=-]{32,200})["']""", text))
    assert len(literals) > 10
    assert committed(literals) == literals
    assert committed([secrets.token_urlsafe(48)]) == set()


def test_a_copy_without_git_is_checked_by_reading_its_files(tmp_path):
    """In an installed tree (a container image) there is no git: the files themselves are read."""
    (tmp_path / "backend").mkdir()
    (tmp_path / "backend" / "example.py").write_text('KEY = "an-example-key-of-more-than-32-bytes"\n')
    (tmp_path / ".env").write_text("MOWFLEET_SECRET_KEY=the-deployment-s-own-generated-key-0123\n")
    found = committed(
        ["an-example-key-of-more-than-32-bytes", "the-deployment-s-own-generated-key-0123"], tmp_path
    )
    assert found == {"an-example-key-of-more-than-32-bytes"}  # the generated .env is not part of the code


def test_serve_names_a_tls_fleet_link_set_up_by_halves(tmp_path):
    done = serve(tmp_path, MOWFLEET_ZENOH_MODE="client", MOWFLEET_ZENOH_CONNECT="tls/127.0.0.1:7447")
    assert done.returncode == 2 and "MOWFLEET_ZENOH_TLS_ROOT_CA" in done.stderr
    # a mesh's routers: TLS to any of them needs the CA as well
    routers = "tcp/127.0.0.1:7447,tls/127.0.0.1:7448"
    done = serve(tmp_path, MOWFLEET_ZENOH_MODE="client", MOWFLEET_ZENOH_CONNECT=routers)
    assert done.returncode == 2 and "MOWFLEET_ZENOH_TLS_ROOT_CA" in done.stderr
    done = serve(tmp_path, MOWFLEET_ZENOH_TLS_ROOT_CA=str(tmp_path / "missing-ca.pem"))
    assert done.returncode == 2 and "is not a readable file" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
