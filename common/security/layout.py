"""Where each piece of a secrets folder is (``tandem certs``): read by every secure session
and router, without the cryptography library that makes the folder (:mod:`.certs`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Secrets:
    """Where each piece of a secrets folder is."""

    root: Path

    @property
    def ca(self) -> Path:
        return self.root / "ca.pem"

    @property
    def ca_key(self) -> Path:
        return self.root / "ca.key"

    def host_cert(self, host: str) -> Path:
        return self.root / "hosts" / f"{host}.pem"

    def host_key(self, host: str) -> Path:
        return self.root / "hosts" / f"{host}.key"

    def password_file(self, user: str) -> Path:
        return self.root / "users" / f"{user}.password"

    def password(self, user: str) -> str:
        """The user's password; FileNotFoundError naming the file if it has none."""
        return self.password_file(user).read_text().strip()

    @property
    def dictionary(self) -> Path:
        return self.root / "router" / "passwords"

    def logins(self) -> dict[str, str]:
        """The router's password dictionary: user → password."""
        lines = self.dictionary.read_text().splitlines()
        return dict(line.split(":", 1) for line in lines if line)
