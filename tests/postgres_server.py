"""A throwaway PostgreSQL server for tests: ``initdb`` into a temporary folder, ``pg_ctl start``
on a free port of 127.0.0.1 only, trust authentication, removed at the end.

PostgreSQL refuses to run as root; as root the server runs as the ``postgres`` user that
Debian's ``postgresql`` package creates (through ``runuser``). :func:`why_unavailable` says
why a server cannot be started here (tests skip with that reason).
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["PostgresServer", "postgres_server", "why_unavailable"]


def _bin_dir() -> Path | None:
    """The folder of ``initdb`` and ``pg_ctl`` (PATH first, then Debian's layout)."""
    found = shutil.which("pg_ctl")
    if found and shutil.which("initdb"):
        return Path(os.path.realpath(found)).parent
    candidates = sorted(
        glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"),
        key=lambda p: int(Path(p).parts[-3]) if Path(p).parts[-3].isdigit() else 0,
    )
    for candidate in reversed(candidates):
        folder = Path(candidate).parent
        if (folder / "initdb").is_file():
            return folder
    return None


def _run_as() -> list[str] | None:
    """Command prefix that runs the server as a non-root user (``[]`` when not root)."""
    if os.geteuid() != 0:
        return []
    try:
        pwd.getpwnam("postgres")
    except KeyError:
        return None
    runuser = shutil.which("runuser")
    if runuser:
        return [runuser, "-u", "postgres", "--"]
    return None


def why_unavailable() -> str | None:
    """``None`` when a server can be started, else the reason."""
    if _bin_dir() is None:
        return "PostgreSQL server binaries (initdb, pg_ctl) not found: apt-get install postgresql"
    if _run_as() is None:
        return (
            "running as root without a 'postgres' user and runuser: PostgreSQL refuses to "
            "run as root (apt-get install postgresql creates the user)"
        )
    import importlib.util

    if not any(importlib.util.find_spec(m) for m in ("psycopg", "psycopg2")):
        return "no PostgreSQL driver (psycopg) installed: pip install -e '.[test]'"
    return None


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class PostgresServer:
    """A running server; :attr:`url` is its SQLAlchemy URL."""

    def __init__(self, root: Path, port: int) -> None:
        self.root = root
        self.port = port
        self.url = f"postgresql://postgres@127.0.0.1:{port}/postgres"


@contextmanager
def postgres_server() -> Iterator[PostgresServer]:
    """Start a server, yield it, stop it and delete its files.

    :raises RuntimeError: when the server does not start (with its log).
    """
    reason = why_unavailable()
    if reason is not None:
        raise RuntimeError(reason)
    bin_dir = _bin_dir()
    assert bin_dir is not None
    prefix = _run_as()
    assert prefix is not None
    # /tmp itself, not pytest's root-only tmp folder: the postgres user must reach the files
    root = Path(tempfile.mkdtemp(prefix="sb3sp-pg-", dir="/tmp"))
    if prefix:
        entry = pwd.getpwnam("postgres")
        os.chown(root, entry.pw_uid, entry.pw_gid)
    data = root / "data"
    log = root / "server.log"
    port = _free_port()

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [*prefix, *args], capture_output=True, text=True, timeout=120, cwd=root
        )

    try:
        result = run(
            str(bin_dir / "initdb"),
            "-D",
            str(data),
            "-U",
            "postgres",
            "--auth=trust",
            "-E",
            "UTF8",
            "--no-sync",
        )
        if result.returncode != 0:
            raise RuntimeError(f"initdb failed: {result.stderr.strip()}")
        options = (
            f"-c listen_addresses=127.0.0.1 -p {port} "
            f"-c unix_socket_directories={root} -c fsync=off"
        )
        result = run(
            str(bin_dir / "pg_ctl"),
            "-D",
            str(data),
            "-l",
            str(log),
            "-o",
            options,
            "-w",
            "-t",
            "60",
            "start",
        )
        if result.returncode != 0:
            text = log.read_text() if log.is_file() else ""
            raise RuntimeError(f"pg_ctl start failed: {result.stderr.strip()}\n{text}")
        try:
            yield PostgresServer(root, port)
        finally:
            run(str(bin_dir / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop")
    finally:
        shutil.rmtree(root, ignore_errors=True)
